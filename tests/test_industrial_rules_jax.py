"""The JAX rules (flat pairs, clipping, inclination) against shapely, under jit and vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_industrial import convex_intersection_shapely, random_convex_polygon

from jaxgrasp.compose.labels import box_object, hex_prism_object
from jaxgrasp.planners.industrial import load_object_yaml, potential_grasps, rules
from jaxgrasp.planners.industrial.rules_jax import (
    clip_convex,
    pack_surfaces,
    part_rules,
    polygon_area_perimeter_centroid,
)

GRAVITY = jnp.array([0.0, 0.0, -1.0])


def _clip_measures(a, na, b, nb):
    ring, n = clip_convex(a, na, b, nb)
    area, perimeter, centroid = polygon_area_perimeter_centroid(ring, n)
    return jnp.where(n >= 3, area, 0.0), jnp.where(n >= 3, perimeter, 0.0), centroid


def _random_pairs(seed, count, size=8):
    rng = np.random.default_rng(seed)
    a = np.zeros((count, size, 2), np.float32)
    b = np.zeros((count, size, 2), np.float32)
    na, nb = rng.integers(3, size + 1, count), rng.integers(3, size + 1, count)
    for k in range(count):
        pa = random_convex_polygon(rng, na[k])
        pb = random_convex_polygon(rng, nb[k], centre=rng.uniform(-1.5, 1.5, 2))
        if k % 2:  # clockwise input is accepted
            pb = pb[::-1]
        a[k, : na[k]], b[k, : nb[k]] = pa, pb
    return a, na.astype(np.int32), b, nb.astype(np.int32)


def test_clip_convex_matches_shapely_jit_and_vmap():
    a, na, b, nb = _random_pairs(0, 40)
    batched = jax.jit(jax.vmap(_clip_measures))(a, na, b, nb)
    single = jax.jit(_clip_measures)
    for k in range(len(a)):
        area, perimeter, centroid = convex_intersection_shapely(a[k, : na[k]], b[k, : nb[k]])
        np.testing.assert_allclose(float(batched[0][k]), area, atol=1e-5)
        np.testing.assert_allclose(float(batched[1][k]), perimeter, atol=1e-4)
        if area > 1e-3:
            np.testing.assert_allclose(np.asarray(batched[2][k]), centroid, atol=1e-4)
        one = single(a[k], na[k], b[k], nb[k])
        np.testing.assert_allclose(float(one[0]), float(batched[0][k]), atol=1e-6)
    assert np.sum(np.asarray(batched[0]) == 0.0) > 0  # some pairs are disjoint
    assert np.sum(np.asarray(batched[0]) > 0.1) > 0   # and some overlap


def _check_against_reference(obj, pairs, singles, fs):
    flats = [s for s in obj.surfaces if s.kind == "flat"]
    approx = np.asarray(fs.approximate)
    ok = np.asarray(pairs.ok)
    checked = 0
    for i, s1 in enumerate(flats):
        for j, s2 in enumerate(flats):
            if j <= i or approx[i] or approx[j] or not (s1.accessible and s2.accessible):
                continue
            ref = rules.two_jaw_pair(s1, s2, gravity=(0, 0, -1))
            assert (ref is not None) == bool(ok[i, j]), (obj.name, s1.id, s2.id)
            if ref is None:
                continue
            checked += 1
            np.testing.assert_allclose(float(pairs.area[i, j]), ref.area, rtol=1e-4, atol=1e-9)
            np.testing.assert_allclose(float(pairs.perimeter[i, j]), ref.perimeter, rtol=1e-4)
            np.testing.assert_allclose(np.asarray(pairs.contact_1[i, j]), ref.contact_1,
                                       atol=1e-5)
            np.testing.assert_allclose(np.asarray(pairs.contact_2[i, j]), ref.contact_2,
                                       atol=1e-5)
            assert bool(pairs.external[i, j]) == ref.external
    by_class = {(g.gripper, g.surfaces[0]) for g in potential_grasps(obj)
                if g.gripper in ("magnetic", "vacuum")}
    for cls, flags in (("magnetic", singles.magnetic), ("vacuum", singles.vacuum)):
        got = {int(fs.surface_id[i]) for i in np.flatnonzero(np.asarray(flags))}
        want = {sid for c, sid in by_class if c == cls
                and next(s for s in obj.surfaces if s.id == sid).kind == "flat"}
        assert got == want, (obj.name, cls)
    return checked


def _parts():
    return [load_object_yaml("configs/objects/valve_housing.yaml"),
            box_object(0.06, 0.02, 0.06, name="box_a").description,
            box_object(0.09, 0.05, 0.02, name="box_b").description,
            hex_prism_object(0.04, 0.06, axis="horizontal", name="hex_h").description,
            hex_prism_object(0.02, 0.02, axis="vertical", name="hex_v").description]


def test_part_rules_match_shapely_rules_jit():
    rule = jax.jit(part_rules)
    checked = 0
    for obj in _parts():
        fs = pack_surfaces(obj, max_surfaces=24, max_vertices=12)
        pairs, singles = rule(fs, GRAVITY)
        checked += _check_against_reference(obj, pairs, singles, fs)
    assert checked >= 10


def test_part_rules_vmapped_over_parts_equal_one_by_one():
    parts = _parts()
    packed = [pack_surfaces(o, max_surfaces=24, max_vertices=12) for o in parts]
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *packed)
    pairs, singles = jax.jit(jax.vmap(part_rules, in_axes=(0, None)))(batch, GRAVITY)
    for k, fs in enumerate(packed):
        one, one_single = part_rules(fs, GRAVITY)
        np.testing.assert_array_equal(np.asarray(pairs.ok[k]), np.asarray(one.ok))
        np.testing.assert_allclose(np.asarray(pairs.area[k]), np.asarray(one.area), atol=1e-9)
        np.testing.assert_array_equal(np.asarray(singles.vacuum[k]), np.asarray(one_single.vacuum))
    assert int(jnp.sum(pairs.ok)) > 0


def test_pack_surfaces_bad_sizes_name_the_argument():
    obj = load_object_yaml("configs/objects/valve_housing.yaml")
    with pytest.raises(ValueError, match="max_surfaces"):
        pack_surfaces(obj, max_surfaces=3, max_vertices=12)
    with pytest.raises(ValueError, match="max_vertices"):
        pack_surfaces(obj, max_surfaces=24, max_vertices=4)


def _candidates_numpy(fs, max_deg):
    """Pairs that reach the visibility test, in plain NumPy (eq. (1), i < j, usable)."""
    n = np.asarray(fs.normal, float)
    usable = np.asarray(fs.valid) & np.asarray(fs.accessible)
    theta = np.degrees(np.arccos(np.clip(n @ n.T, -1.0, 1.0)))
    upper = np.triu(np.ones(theta.shape, bool), 1)
    return (np.abs(180.0 - theta) <= max_deg + 1e-6) & upper & usable[:, None] & usable[None, :]


def test_candidate_slots_count_and_overflow():
    obj = load_object_yaml("configs/objects/valve_housing.yaml")
    fs = pack_surfaces(obj, max_surfaces=24, max_vertices=12)
    want = _candidates_numpy(fs, rules.RuleConfig().max_jaw_misalignment_deg)
    full, _ = jax.jit(part_rules)(fs, GRAVITY)
    assert int(full.candidates) == int(want.sum()) > 4
    assert not bool(full.overflow)
    assert not np.any(np.asarray(full.ok) & ~want)
    few = int(want.sum()) - 3
    part, _ = jax.jit(lambda f, g: part_rules(f, g, max_pairs=few))(fs, GRAVITY)
    assert bool(part.overflow) and int(part.candidates) == int(want.sum())
    ok_full, ok_part = np.asarray(full.ok), np.asarray(part.ok)
    assert not np.any(ok_part & ~ok_full)  # overflow misses grasps, never invents one
    evaluated = np.zeros_like(want)
    evaluated[tuple(np.transpose(np.argwhere(want)[:few]))] = True  # row-major order
    np.testing.assert_array_equal(ok_part, ok_full & evaluated)
    np.testing.assert_allclose(np.asarray(part.area)[evaluated],
                               np.asarray(full.area)[evaluated], atol=1e-9)
    with pytest.raises(ValueError, match="max_pairs"):
        part_rules(fs, GRAVITY, max_pairs=0)
