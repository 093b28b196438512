"""Seed 003 grasp parameters p1..p12: a box by hand, the NumPy reference, jit and vmap."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_industrial import axis_terms_np, slenderness_np

from jaxgrasp.compose.labels import box_object
from jaxgrasp.planners.industrial import features, rules


@pytest.fixture(scope="module")
def box_case():
    obj = box_object(0.1, 0.06, 0.04, cog_shift=0.25).description
    grasps = rules.potential_grasps(obj)
    params = features.parameters_of(obj, grasps)
    return obj, grasps, {(g.gripper, g.label): p for g, p in zip(grasps, params)}


def test_box_parameters_by_hand(box_case):
    _, _, p = box_case
    # Box 100 x 60 x 40 mm, centre of gravity shifted 25 mm along +x, assembly axis centred.
    a_y, a_x, a_top = 0.1 * 0.04, 0.06 * 0.04, 0.1 * 0.06
    expected_13 = [0.4, 1.0, 4 * math.pi * a_y / 0.28 ** 2, 0.6, 1.0, 1.0,
                   0.1 * math.sqrt(a_y) / 0.025, 0.0, 1.0, 1.0, 0.6, 1.0]
    expected_24 = [0.4, a_x / a_y, 4 * math.pi * a_x / 0.2 ** 2, 1.0, 1.0, 1.0,
                   0.1 * math.sqrt(a_x) / 0.025, 1.0, 1.0, 1.0, 0.6, 1.0]
    expected_top = [0.0, 1.0, 4 * math.pi * a_top / 0.32 ** 2, 0.0, 0.0, 0.0,
                    0.1 * math.sqrt(a_top) / 0.025, 1.0, 1.0, 1.0, 0.6, 1.0]
    np.testing.assert_allclose(p[("two_jaw", "1-3")], expected_13, atol=1e-5)
    np.testing.assert_allclose(p[("two_jaw", "2-4")], expected_24, atol=1e-5)
    np.testing.assert_allclose(p[("magnetic", "5")], expected_top, atol=1e-5)
    np.testing.assert_allclose(p[("vacuum", "5")], expected_top, atol=1e-5)


def test_against_numpy_reference():
    obj = box_object(0.06, 0.05, 0.03, cog_shift=0.5, assembly_shift=0.5).description
    grasps = rules.potential_grasps(obj)
    got = features.parameters_of(obj, grasps)
    for g, p in zip(grasps, got):
        single = g.gripper in ("magnetic", "vacuum")
        d7, o8 = axis_terms_np(g.centre, g.closing, obj.centre_of_gravity, obj.gravity,
                               g.area, single)
        d9, o10 = axis_terms_np(g.centre, g.closing, obj.assembly_point,
                                obj.assembly_direction, g.area, single)
        np.testing.assert_allclose(p[[6, 7, 8, 9]], [d7, o8, d9, o10], atol=1e-5)
        np.testing.assert_allclose(p[2], slenderness_np(g.area, g.perimeter), rtol=1e-5)


def test_regularity_table3_reconstruction():
    f = lambda *a: float(features.regularity_parameter(*map(jnp.asarray, a)))
    vacuum, two_jaw = 3, 0
    # vacuum, centred holes, r = 0.16, one hole: f3 = exp(-1.6)
    assert f(vacuum, 1, 0.16, 1.0, 0) == pytest.approx(math.exp(-1.6), rel=1e-5)
    # two-jaw, peripheral holes (f2), three holes: (1 - r)^2 / (1 + 0.05 * 2)
    assert f(two_jaw, 1, 0.2, 3.0, 1) == pytest.approx(0.64 / 1.1, rel=1e-5)
    assert f(vacuum, 0, 0.0, 0.0, 2) == 1.0


def test_jit_and_vmap(box_case):
    obj, grasps, by_label = box_case
    packed = features.pack_grasps(grasps, num_grasps=8)
    ctx = features.object_context(obj)
    jitted = jax.jit(features.grasp_parameters)(packed, ctx)
    for g, row in zip(grasps, np.asarray(jitted)):
        np.testing.assert_allclose(row, by_label[(g.gripper, g.label)], atol=1e-6)
    assert not np.any(np.asarray(jitted[len(grasps):]))  # padding rows are zero
    stacked = jax.tree.map(lambda a: jnp.stack([a, a]), packed)
    ctx2 = jax.tree.map(lambda a: jnp.stack([a, a]), ctx)
    batched = jax.jit(jax.vmap(features.grasp_parameters))(stacked, ctx2)
    assert batched.shape == (2, 8, 12)
    np.testing.assert_allclose(batched[1], jitted, atol=1e-6)
    grads = jax.jit(jax.grad(lambda area: jnp.sum(features.grasp_parameters(
        packed._replace(area=area), ctx))))(packed.area)
    assert np.all(np.isfinite(grads))
