"""The shared pytrees: registration, batch shapes, sanitising, no recompilation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.types import Camera, DepthBatch, Failure, Grasps, Outcomes, PlanResult, Status

BATCH_SHAPES = [(), (1,), (3, 2)]


def _grasps(shape, k=4):
    g = Grasps.empty(k, shape)
    return g.replace(valid=jnp.ones((*shape, k), bool), score=jnp.zeros((*shape, k)))


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_grasps_batch_shapes_and_tree_round_trip(shape):
    g = _grasps(shape)
    assert g.batch_shape == shape and g.num_grasps == 4
    leaves, tree = jax.tree_util.tree_flatten(g)
    assert len(leaves) == 5  # fingers=None is not a leaf
    back = jax.tree_util.tree_unflatten(tree, leaves)
    np.testing.assert_array_equal(np.asarray(back.quaternion), np.asarray(g.quaternion))


def test_camera_static_fields_are_metadata():
    cam = Camera.create(fx=500.0, fy=500.0, cx=319.5, cy=239.5, height=480, width=640)
    leaves = jax.tree_util.tree_leaves(cam)
    assert len(leaves) == 5
    k = np.asarray(cam.intrinsics)
    np.testing.assert_allclose(k, [[500, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), cam, cam)
    assert stacked.batch_shape == (2,) and stacked.height == 480


def test_sanitized_marks_nan_and_zero_quaternion_invalid():
    g = _grasps((), k=4)
    g = g.replace(
        position=g.position.at[1, 0].set(jnp.nan),
        quaternion=g.quaternion.at[2].set(0.0),
        width=g.width.at[3].set(jnp.inf),
    )
    np.testing.assert_array_equal(np.asarray(g.sanitized().valid), [True, False, False, False])


def test_types_pass_through_jit_vmap_without_recompiling():
    traces = []

    @jax.jit
    def f(batch: DepthBatch) -> PlanResult:
        traces.append(1)
        g = Grasps.empty(3, batch.batch_shape)
        status = jnp.where(jnp.any(batch.valid, (-1, -2)), Status.OK, Status.NO_GRASP_FOUND)
        return PlanResult(g, status.astype(jnp.int32))

    cam = Camera.create(fx=10.0, fy=10.0, cx=3.5, cy=3.5, height=8, width=8)
    cams = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), cam)
    depth = jnp.stack([jnp.ones((8, 8)), jnp.zeros((8, 8))])
    out = f(DepthBatch(depth, cams))
    np.testing.assert_array_equal(np.asarray(out.status), [Status.OK, Status.NO_GRASP_FOUND])
    f(DepthBatch(depth + 1.0, cams))
    assert len(traces) == 1
    vm = jax.vmap(lambda b: f(b).status)(DepthBatch(depth, cams))
    np.testing.assert_array_equal(np.asarray(vm), [Status.OK, Status.NO_GRASP_FOUND])


def test_outcomes_and_enums():
    o = Outcomes(
        success_paper=jnp.array([True, True]),
        success_strict=jnp.array([True, False]),
        failure=jnp.array([Failure.NONE, Failure.SLIP], jnp.int32),
        failure_paper=jnp.array([Failure.NONE, Failure.NONE], jnp.int32),
        lift_height=jnp.array([0.15, 0.0]),
        slip=jnp.array([0.0, 0.05]),
        num_lifted=jnp.array([1, 0], jnp.int32),
    )
    assert o.batch_shape == (2,)
    assert Failure(int(o.failure[1])) is Failure.SLIP
    assert [s.name for s in Status] == ["OK", "NO_GRASP_FOUND", "BAD_INPUT"]


def test_types_are_frozen():
    g = _grasps(())
    with pytest.raises(AttributeError):
        g.width = jnp.zeros(4)
