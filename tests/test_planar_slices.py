"""Tests of the seed 002 planner (planar grasps in rotated depth-map slices)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

import tests.reference_planar_slices as ref
from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import pr2_gripper, vacuum_cup
from jaxgrasp.perception import depth_fill
from jaxgrasp.planners import planar_slices as ps
from jaxgrasp.planners import protocol
from jaxgrasp.planners.planar_slices import views
from jaxgrasp.types import Camera, DepthBatch, Status

# ----------------------------------------------------------------------------- scenes


def top_camera(height, width, *, cam_height=0.5, fovy=20.0):
    """A camera looking straight down at the table plane z = 0 from ``cam_height``."""
    f = 0.5 * height / np.tan(np.deg2rad(fovy) / 2)
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[2, 3] = cam_height
    return Camera.create(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, height=height,
                         width=width, world_from_camera=pose)


def lying_cylinder_depth(camera, radius, half_length):
    """Analytic depth of a cylinder lying on the plane z = 0 along world x (axis at z = r)."""
    h, w = camera.height, camera.width
    fx, fy, cx, cy = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    pose = np.asarray(camera.world_from_camera, float)
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    ray = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((h, w))], -1) @ pose[:3, :3].T
    origin = pose[:3, 3]
    depth = np.where(ray[..., 2] < 0, -origin[2] / ray[..., 2], np.inf)
    oy, oz = origin[1], origin[2] - radius  # the circle in (y, z) about the axis
    a = ray[..., 1] ** 2 + ray[..., 2] ** 2
    b = 2 * (oy * ray[..., 1] + oz * ray[..., 2])
    c = oy ** 2 + oz ** 2 - radius ** 2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    x = origin[0] + t * ray[..., 0]
    hit = (disc >= 0) & (t > 0) & (np.abs(x) <= half_length) & (t < depth)
    return np.where(hit, t, depth).astype(np.float32)


def box_depth(camera, boxes):
    """Analytic depth of boxes (cx, cy, hx, hy, hz, yaw) standing on the plane z = 0."""
    h, w = camera.height, camera.width
    fx, fy, cx, cy = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    pose = np.asarray(camera.world_from_camera, float)
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    ray = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((h, w))], -1) @ pose[:3, :3].T
    origin = pose[:3, 3]
    depth = np.where(ray[..., 2] < 0, -origin[2] / ray[..., 2], np.inf)
    for bx, by, hx, hy, hz, yaw in boxes:
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        o = (origin - np.array([bx, by, hz])) @ rot
        d = ray @ rot
        half = np.array([hx, hy, hz])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - o) / d, (half - o) / d
        tmin = np.nanmax(np.minimum(t1, t2), -1)
        tmax = np.nanmin(np.maximum(t1, t2), -1)
        hit = (tmax >= tmin) & (tmin > 0) & (tmin < depth)
        depth = np.where(hit, tmin, depth)
    return depth.astype(np.float32)


def batch_of(camera, depth):
    return DepthBatch(depth=jnp.asarray(depth), camera=camera)


def assert_distinct(grasps):
    """Non-maximum suppression: no two valid grasps are duplicates in position and angle."""
    valid = np.asarray(grasps.valid)
    pos = np.asarray(grasps.position)[valid]
    rots = np.asarray(quat_to_matrix(grasps.quaternion))[valid]
    cos = np.cos(np.deg2rad(CFG.nms_angle))
    for a in range(len(pos)):
        for b in range(a):
            same = (np.linalg.norm(pos[a] - pos[b]) < CFG.nms_distance
                    and abs(rots[a, :, 0] @ rots[b, :, 0]) >= cos
                    and rots[a, :, 2] @ rots[b, :, 2] >= cos)
            assert not same, (a, b)


def small_config(**kw):
    # the kernel tests search the camera view with the paper's approach u (the reference
    # works in the camera frame); the top view and vertical approach are tested below
    # at the paper's four angles (the default has eight since session 7)
    base = dict(band=24, planar_per_angle=48, num_samples=96, nms_pool=32, num_grasps=8,
                view="camera", approach="contacts", downsample=1, angles=(0.0, 45.0, 90.0, 135.0))
    base.update(kw)
    return ps.PlanarSlicesConfig(**base)


CAM = top_camera(40, 48)
# A 4 x 10 cm box, 5 cm tall, yawed by 0.3 rad: its short side is along (cos 0.3, sin 0.3).
BOX = (0.0, 0.0, 0.02, 0.05, 0.025, 0.3)
CFG = small_config()
PARAMS = ps.PlanarSlicesParams.create()


def canvas_of(depth, cfg=CFG, camera=CAM):
    dense, points, normals, contact, measured, _ = ps.camera_view(jnp.asarray(depth), camera,
                                                                  config=cfg)
    return ps.rotate_maps(dense, points, normals, contact, measured, config=cfg)


def ref_canvas(depth, cfg=CFG, camera=CAM):
    prepared = ref.prepare(np.asarray(depth, np.float64), float(camera.fx), float(camera.fy),
                           float(camera.cx), float(camera.cy), cfg)
    return ref.rotate(*prepared, cfg.angles, cfg.canvas_kind())


@jax.jit
def _stages(depth, key):
    """Every stage of the planner on one scene, compiled once for the kernel tests."""
    canvas = canvas_of(depth)
    best, best_k = ps.planar_search(PARAMS, canvas, config=CFG)
    planar = ps.top_planar(PARAMS, canvas, best, best_k, config=CFG)
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), planar)
    mu, eta, ok = ps.sample_pairs(key, flat, config=CFG)
    pairs = ps.score_pairs(PARAMS, canvas, flat, mu, eta, ok, config=CFG)
    return dict(canvas=canvas, best=best, best_k=best_k, planar=planar, flat=flat, mu=mu,
                eta=eta, ok=ok, pairs=pairs)


@pytest.fixture(scope="module")
def box_scene():
    depth = box_depth(CAM, [BOX])
    stages = _stages(jnp.asarray(depth), jax.random.key(3))
    return depth, stages, ref_canvas(depth)


@pytest.fixture(scope="module")
def plan_jit():
    return ps.plan


# ----------------------------------------------------------------------------- kernels


def test_dense_depth_matches_reference():
    rng = np.random.default_rng(0)
    depth = box_depth(top_camera(37, 46), [BOX]) + rng.normal(0, 0.002, (37, 46))
    depth = depth.astype(np.float32)
    depth[rng.random(depth.shape) < 0.15] = 0.0
    depth[10:16, 5:12] = np.nan
    for factor in (1, 2):
        dense, measured, known = jax.jit(
            lambda d, f=factor: depth_fill.dense_depth(d, factor=f, iterations=3, sigma=1.0,
                                                       radius=2))(jnp.asarray(depth))
        r_dense, r_measured, r_known = ref.dense_depth(depth, factor, 3, 1.0, 2)
        np.testing.assert_array_equal(np.asarray(measured), r_measured)
        np.testing.assert_array_equal(np.asarray(known), r_known)
        np.testing.assert_allclose(np.asarray(dense), r_dense, rtol=0, atol=2e-5)
    # A fill with enough passes leaves nothing unknown.
    _, _, known = depth_fill.dense_depth(jnp.asarray(depth), factor=1, iterations=10,
                                         sigma=1.0, radius=2)
    assert bool(jnp.all(known))


def test_canvas_matches_reference(box_scene):
    _, stages, r_canvas = box_scene
    canvas = stages["canvas"]
    side = ps.canvas_size(40, 48, canvas=CFG.canvas_kind())
    assert CFG.canvas_kind() == "full" and side == 63  # the camera view's default
    assert canvas.depth.shape == (4, side, side)
    np.testing.assert_array_equal(np.asarray(canvas.contact), r_canvas["contact"])
    np.testing.assert_array_equal(np.asarray(canvas.hole), r_canvas["hole"])
    np.testing.assert_allclose(np.asarray(canvas.depth), r_canvas["depth"], atol=2e-5)
    np.testing.assert_allclose(np.asarray(canvas.points), r_canvas["points"], atol=2e-5)
    np.testing.assert_allclose(np.asarray(canvas.normals), r_canvas["normals"], atol=2e-3)
    # 0 degrees is the image itself (columns searched top to bottom).
    size = canvas.depth.shape[1]
    r0, c0 = (size - 40) // 2, (size - 48) // 2
    dense = ref.dense_depth(box_scene[0], 1, CFG.fill_iterations, CFG.smooth_sigma,
                            CFG.smooth_radius)[0]
    np.testing.assert_allclose(np.asarray(canvas.depth[0, r0:r0 + 40, c0:c0 + 48]), dense,
                               atol=2e-5)


def test_inscribed_canvas_matches_reference_jit_vmap(box_scene):
    """The top view's default canvas (max(h, w)): the reference's, under jit and vmap."""
    depth = box_scene[0]
    cfg = CFG.replace(canvas="inscribed")
    assert cfg.canvas_kind() == "inscribed" and CFG.replace(view="top").canvas_kind() == \
        "inscribed"
    r_canvas = ref_canvas(depth, cfg)
    one = jax.jit(lambda d: canvas_of(d, cfg))(jnp.asarray(depth))
    two = jax.jit(jax.vmap(lambda d: canvas_of(d, cfg)))(jnp.stack([jnp.asarray(depth)] * 2))
    assert one.depth.shape == (4, 48, 48)
    for canvas in (one, jax.tree.map(lambda x: x[1], two)):
        np.testing.assert_array_equal(np.asarray(canvas.contact), r_canvas["contact"])
        np.testing.assert_array_equal(np.asarray(canvas.hole), r_canvas["hole"])
        np.testing.assert_allclose(np.asarray(canvas.depth), r_canvas["depth"], atol=2e-5)
        np.testing.assert_allclose(np.asarray(canvas.points), r_canvas["points"], atol=2e-5)
    # 0 degrees keeps the whole image; at 45 degrees only the central disc is on the canvas.
    assert int(r_canvas["contact"][0].sum()) >= int(r_canvas["contact"][1].sum())
    dense = ref.dense_depth(depth, 1, cfg.fill_iterations, cfg.smooth_sigma,
                            cfg.smooth_radius)[0]
    np.testing.assert_allclose(np.asarray(one.depth[0, 4:44, :]), dense, atol=2e-5)
    best, best_k = jax.jit(lambda c: ps.planar_search(PARAMS, c, config=cfg))(one)
    r_best, _ = ref.planar_search(np.ones(3), r_canvas, cfg)
    assert (np.isfinite(np.asarray(best)) != np.isfinite(r_best)).mean() < 2e-3


def test_pair_sampler_matches_reference_jit_vmap():
    """The inverse-CDF draw of sample_pairs: the NumPy reference's indices (same uniforms),
    frequencies in proportion to the weights, never an entry of weight 0."""
    from jaxgrasp.planners.planar_slices.pairs import _draw

    rng = np.random.default_rng(1)
    w = rng.uniform(0.1, 2.0, 40)
    w[rng.random(40) < 0.4] = 0.0
    lw = np.where(w > 0, np.log(np.where(w > 0, w, 1.0)), -np.inf).astype(np.float32)
    key = jax.random.key(5)
    u = np.asarray(jax.random.uniform(key, (4000,), minval=1e-7, maxval=1.0))
    one = np.asarray(jax.jit(lambda k, x: _draw(k, x, (4000,)))(key, jnp.asarray(lw)))
    np.testing.assert_array_equal(one, ref.inverse_cdf_draw(lw, u))
    assert np.all(w[one] > 0)
    freq = np.bincount(one, minlength=40) / 4000
    np.testing.assert_allclose(freq, w / w.sum(), atol=0.025)
    # one distribution per row, and under vmap over keys and weights
    rows = np.stack([lw, lw[::-1], np.full(40, -np.inf, np.float32)])
    per_row = np.asarray(jax.jit(lambda k, x: _draw(k, x, (3,)))(key, jnp.asarray(rows)))
    u3 = np.asarray(jax.random.uniform(key, (3,), minval=1e-7, maxval=1.0))
    np.testing.assert_array_equal(per_row, ref.inverse_cdf_draw(rows, u3))
    keys = jax.random.split(key, 2)
    batched = np.asarray(jax.jit(jax.vmap(lambda k, x: _draw(k, x, (50,))))(
        keys, jnp.stack([jnp.asarray(lw)] * 2)))
    for b in range(2):
        ub = np.asarray(jax.random.uniform(keys[b], (50,), minval=1e-7, maxval=1.0))
        np.testing.assert_array_equal(batched[b], ref.inverse_cdf_draw(lw, ub))


def test_planar_search_matches_reference(box_scene):
    _, stages, r_canvas = box_scene
    best, best_k = stages["best"], stages["best_k"]
    r_best, r_k = ref.planar_search(np.ones(3), r_canvas, CFG)
    best, best_k = np.asarray(best), np.asarray(best_k)
    found, r_found = np.isfinite(best), np.isfinite(r_best)
    assert r_found.sum() > 50  # the box gives planar grasps
    assert (found != r_found).mean() < 2e-3
    both = found & r_found
    np.testing.assert_allclose(best[both], r_best[both], atol=2e-3)
    assert (best_k[both] == r_k[both]).mean() > 0.98


def test_evaluate_planar_consistent_with_search_and_reference(box_scene):
    _, stages, r_canvas = box_scene
    best, planar = stages["best"], stages["planar"]
    assert planar.score.shape == (4, CFG.planar_per_angle)
    feas = np.asarray(planar.feasible)
    assert feas.sum() > 20
    a, q, i = np.asarray(planar.angle), np.asarray(planar.column), np.asarray(planar.row_i)
    np.testing.assert_allclose(np.asarray(planar.score)[feas],
                               np.asarray(best)[a, i, q][feas], atol=1e-5)
    # Scores come out best first within each angle.
    s = np.where(feas, np.asarray(planar.score), -1e9)
    assert np.all(np.diff(s, axis=1) <= 1e-6)
    for idx in zip(*np.nonzero(feas)):
        idx = idx[:2]
        if idx[1] > 5:
            continue
        r = ref.evaluate_planar(np.ones(3), r_canvas, CFG, int(a[idx]), int(q[idx]),
                                int(i[idx]), int(np.asarray(planar.row_j)[idx]))
        assert bool(r["feasible"])
        np.testing.assert_allclose(np.asarray(planar.features)[idx], r["features"], atol=2e-3)
        np.testing.assert_allclose(float(planar.grasp_depth[idx]), r["grasp_depth"], atol=1e-4)
        np.testing.assert_allclose(float(planar.spread[idx]), r["spread"], atol=1e-4)


def test_pair_scores_match_reference(box_scene):
    _, stages, r_canvas = box_scene
    flat, pairs = stages["flat"], stages["pairs"]
    mu, eta, ok = stages["mu"], stages["eta"], stages["ok"]
    ok, mu, eta = np.asarray(ok), np.asarray(mu), np.asarray(eta)
    assert ok.sum() >= 5
    fields = {k: np.asarray(v) for k, v in flat._asdict().items()}
    # Every sampled pair respects the similarity and separation rules.
    centre = 0.5 * (fields["point_i"] + fields["point_j"])
    sep = np.linalg.norm(centre[eta[ok]] - centre[mu[ok]], axis=-1)
    assert np.all(np.abs(sep - (CFG.pad_width + CFG.pad_margin)) <= CFG.separation_tolerance
                  + 1e-6)
    assert np.all(fields["angle"][eta[ok]] == fields["angle"][mu[ok]])
    assert np.all(np.abs(fields["spread"][eta[ok]] - fields["spread"][mu[ok]])
                  <= CFG.similar_spread + 1e-6)
    checked = 0
    for s in np.nonzero(ok)[0][:12]:
        g_mu = {k: v[mu[s]] for k, v in fields.items()}
        g_eta = {k: v[eta[s]] for k, v in fields.items()}
        r = ref.score_pair(np.ones(3), 0.01, r_canvas, CFG, g_mu, g_eta)
        np.testing.assert_allclose(float(pairs["raw_score"][s]), r["raw"], rtol=2e-3, atol=2e-3)
        assert np.isfinite(float(pairs["score"][s])) == np.isfinite(r["score"])
        if np.isfinite(r["score"]):  # J_G with the shortfall discount
            np.testing.assert_allclose(float(pairs["score"][s]), r["score"], rtol=2e-3,
                                       atol=2e-3)
        np.testing.assert_allclose(np.asarray(pairs["position"][s]), r["position"], atol=1e-5)
        np.testing.assert_allclose(np.asarray(pairs["rotation"][s]), r["rotation"], atol=1e-4)
        np.testing.assert_allclose(float(pairs["width"][s]), r["width"], atol=1e-5)
        checked += 1
    assert checked >= 5


# ----------------------------------------------------------------------------- planner


def test_box_from_above_grasped_across_short_side(plan_jit):
    result = plan_jit(PARAMS, batch_of(CAM, box_depth(CAM, [BOX])), config=CFG,
                      key=jax.random.key(0))
    assert int(result.status) == Status.OK
    g = result.grasps
    assert bool(g.valid[0])
    rot = np.asarray(quat_to_matrix(g.quaternion[0]))
    short = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    # The closing axis is within the angle step (22.5 degrees) of the short side, the approach
    # points down, the grasp lies on the box and the opening fits it.
    assert abs(rot[:, 0] @ short) > np.cos(np.deg2rad(25))
    assert rot[2, 2] < -0.9
    pos = np.asarray(g.position[0])
    assert np.hypot(pos[0], pos[1]) < 0.05 and 0.0 <= pos[2] <= 0.05
    assert 0.035 < float(g.width[0]) <= CFG.max_spread
    # Every valid grasp closes nearer the short side than the long one (which exceeds s_max).
    valid = np.asarray(g.valid)
    rots = np.asarray(quat_to_matrix(g.quaternion))[valid]
    long = np.array([-np.sin(0.3), np.cos(0.3), 0.0])
    assert np.all(np.abs(rots[:, :, 0] @ short) > np.abs(rots[:, :, 0] @ long))
    assert np.all(np.asarray(g.width)[valid] <= CFG.max_spread + 1e-6)
    assert np.all(np.diff(np.asarray(g.score)[valid]) <= 1e-6)
    assert_distinct(g)


def test_object_wider_than_max_spread_gives_no_grasp(plan_jit):
    wide = box_depth(CAM, [(0.0, 0.0, 0.07, 0.07, 0.025, 0.2)])
    result = plan_jit(PARAMS, batch_of(CAM, wide), config=CFG, key=jax.random.key(0))
    assert int(result.status) == Status.NO_GRASP_FOUND
    assert not bool(jnp.any(result.grasps.valid))
    assert np.all(np.asarray(result.grasps.score) == -np.inf)


def test_holes_never_give_grasps(plan_jit, box_scene):
    depth = box_depth(CAM, [BOX])
    holed = depth.copy()
    v, u = np.meshgrid(np.arange(40), np.arange(48), indexing="ij")
    holed[(v - 19.5) ** 2 + (u - 23.5) ** 2 < 14 ** 2] = 0.0  # the whole box is missing
    result = plan_jit(PARAMS, batch_of(CAM, holed), config=CFG, key=jax.random.key(0))
    assert int(result.status) == Status.NO_GRASP_FOUND
    # Scattered dropouts: no planar-grasp contact is ever on a missing pixel.
    rng = np.random.default_rng(1)
    dropped = depth.copy()
    dropped[rng.random(depth.shape) < 0.1] = np.nan
    stages = _stages(jnp.asarray(dropped), jax.random.key(3))
    canvas, planar = stages["canvas"], stages["planar"]
    feas = np.asarray(planar.feasible)
    assert feas.sum() > 0
    hole = np.asarray(canvas.hole)
    a, q = np.asarray(planar.angle)[feas], np.asarray(planar.column)[feas]
    assert not hole[a, np.asarray(planar.row_i)[feas], q].any()
    assert not hole[a, np.asarray(planar.row_j)[feas], q].any()
    result = plan_jit(PARAMS, batch_of(CAM, dropped), config=CFG, key=jax.random.key(0))
    assert int(result.status) == Status.OK


def test_jit_vmap_batch_shapes_and_no_recompile(plan_jit):
    depth = box_depth(CAM, [BOX])
    key = jax.random.key(7)
    single = plan_jit(PARAMS, batch_of(CAM, depth), config=CFG, key=key)
    assert single.grasps.position.shape == (8, 3) and single.status.shape == ()
    one = plan_jit(PARAMS, batch_of(CAM, depth[None]), config=CFG, key=key)
    assert one.grasps.position.shape == (1, 8, 3) and one.status.shape == (1,)
    # A batch of one is the same scene with the same key.
    np.testing.assert_allclose(np.asarray(one.grasps.position[0]),
                               np.asarray(single.grasps.position), atol=1e-6)
    other = box_depth(CAM, [(0.01, 0.0, 0.025, 0.06, 0.02, 1.2)])
    stack = np.stack([depth, other, depth, other, depth, other]).reshape(3, 2, 40, 48)
    many = plan_jit(PARAMS, batch_of(CAM, stack), config=CFG, key=key)
    assert many.grasps.quaternion.shape == (3, 2, 8, 4)
    assert many.grasps.valid.shape == (3, 2, 8) and many.status.shape == (3, 2)
    assert many.info["num_planar"].shape == (3, 2, 4)
    assert np.all(np.asarray(many.status) == Status.OK)
    # The vmapped path gives the same kind of answer: distinct grasps, the box's best grasp
    # across its short side.
    short = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    for index in [(0, 0), (1, 0), (2, 0)]:
        g = jax.tree.map(lambda x, index=index: x[index], many.grasps)
        assert_distinct(g)
        rot = np.asarray(quat_to_matrix(g.quaternion[0]))
        assert abs(rot[:, 0] @ short) > np.cos(np.deg2rad(25))
    assert np.asarray(many.grasps.valid)[1, 0].any()
    # No recompilation on a second same-shaped call.
    run = protocol.batched(ps.make_planar_slices(CFG))
    size = run._cache_size()
    again = plan_jit(PARAMS, batch_of(CAM, stack + 0.001), config=CFG, key=jax.random.key(8))
    jax.block_until_ready(again)
    assert run._cache_size() == size


def test_same_key_same_grasps(plan_jit):
    batch = batch_of(CAM, box_depth(CAM, [BOX]))
    a = plan_jit(PARAMS, batch, config=CFG, key=jax.random.key(11))
    b = plan_jit(PARAMS, batch, config=CFG, key=jax.random.key(11))
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_bad_input_status_inside_jit(plan_jit):
    nothing = np.full((40, 48), np.nan, np.float32)
    result = plan_jit(PARAMS, batch_of(CAM, nothing), config=CFG, key=jax.random.key(0))
    assert int(result.status) == Status.BAD_INPUT
    assert not bool(jnp.any(result.grasps.valid))


def test_surrogate_gradient_reaches_params():
    batch = batch_of(CAM, box_depth(CAM, [BOX]))
    grad = jax.grad(lambda p: ps.surrogate_score(p, batch, config=CFG, key=jax.random.key(0)))(
        PARAMS)
    theta = np.asarray(grad.theta)
    assert np.all(np.isfinite(theta)) and np.any(np.abs(theta) > 1e-6)
    assert np.isfinite(float(grad.discount_scale)) and abs(float(grad.discount_scale)) > 0


# ----------------------------------------------------------------------------- public API


def test_plan_from_depth_and_errors():
    batch = batch_of(CAM, box_depth(CAM, [BOX]))
    gripper = pr2_gripper()
    key = jax.random.key(0)
    opts = dict(planar_per_angle=48, num_samples=96, nms_pool=32, band=24)
    result = ps.plan_from_depth(batch, gripper=gripper, key=key, num_grasps=8, **opts)
    assert result.grasps.valid.shape == (8,) and int(result.status) == Status.OK
    with pytest.raises(TypeError, match="batch"):
        ps.plan_from_depth(np.zeros((40, 48)), gripper=gripper, key=key)
    with pytest.raises(TypeError, match="gripper"):
        ps.plan_from_depth(batch, gripper="pr2", key=key)
    with pytest.raises(ValueError, match="gripper"):
        ps.plan_from_depth(batch, gripper=vacuum_cup(), key=key)
    with pytest.raises(ValueError, match="num_grasps"):
        ps.plan_from_depth(batch, gripper=gripper, key=key, num_grasps=0)
    # an all-zero depth map: BAD_INPUT / EMPTY_DEPTH, not an error (tests/test_bad_input.py)
    with pytest.raises(ValueError, match="camera"):
        ps.plan_from_depth(batch_of(top_camera(30, 48), box_depth(CAM, [BOX])),
                           gripper=gripper, key=key)
    with pytest.raises(ValueError, match="bogus"):
        ps.plan_from_depth(batch, gripper=gripper, key=key, bogus=1)
    with pytest.raises(ValueError, match="band"):
        ps.PlanarSlicesConfig(band=0)
    with pytest.raises(ValueError, match="theta"):
        ps.PlanarSlicesParams.create(theta=(1.0, 2.0))


def test_yaml_defaults_equal_dataclass_defaults():
    path = Path(__file__).resolve().parent.parent / "configs" / "planners" / "planar_slices.yaml"
    data = yaml.safe_load(path.read_text())
    assert data["format_version"] == ps.FORMAT_VERSION
    config, params = ps.load_config(path=path)
    assert config == ps.PlanarSlicesConfig()
    np.testing.assert_allclose(np.asarray(params.theta), np.asarray(ps.PlanarSlicesParams
                                                                    .create().theta))
    assert set(data["config"]) == {f.name for f in dataclasses.fields(ps.PlanarSlicesConfig)}
    with pytest.raises(ValueError, match="unknown"):
        ps.load_config(path=path, not_a_field=3)


def test_top_view_and_vertical_approach(plan_jit):
    """The top view (virtual orthographic map) with the vertical approach on the box."""
    cfg = small_config(view="top", approach="vertical", grid_size=32, grid_resolution=0.005,
                       band=18)
    result = plan_jit(PARAMS, batch_of(CAM, box_depth(CAM, [BOX])), config=cfg,
                      key=jax.random.key(0))
    assert int(result.status) == Status.OK
    g = result.grasps
    valid = np.asarray(g.valid)
    rots = np.asarray(quat_to_matrix(g.quaternion))[valid]
    np.testing.assert_allclose(rots[:, :, 2], np.tile([0.0, 0.0, -1.0], (len(rots), 1)),
                               atol=1e-5)
    short = np.array([np.cos(0.3), np.sin(0.3), 0.0])
    assert abs(rots[0, :, 0] @ short) > np.cos(np.deg2rad(25))
    assert 0.03 < float(g.width[0]) <= cfg.max_spread
    pos = np.asarray(g.position)[valid]
    assert np.all(np.hypot(pos[:, 0], pos[:, 1]) < 0.06)


def test_fill_lowest_matches_reference_jit_vmap():
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.1, 0.3, (3, 9, 11)).astype(np.float32)
    known = rng.uniform(size=(3, 9, 11)) < 0.3
    fill = jax.jit(views._fill_lowest, static_argnums=2)
    batched = jax.vmap(lambda d, k: views._fill_lowest(d, k, 2))(jnp.asarray(depth),
                                                              jnp.asarray(known))
    for b in range(3):
        r_d, r_k = ref.fill_lowest(depth[b], known[b], 2)
        d, k = fill(jnp.asarray(depth[b]), jnp.asarray(known[b]), 2)
        np.testing.assert_array_equal(np.asarray(k), r_k)
        np.testing.assert_allclose(np.asarray(d)[r_k], r_d[r_k], atol=1e-6)
        np.testing.assert_array_equal(np.asarray(batched[1][b]), r_k)
        np.testing.assert_allclose(np.asarray(batched[0][b])[r_k], r_d[r_k], atol=1e-6)


def test_shadow_top_matches_reference_jit_vmap():
    rng = np.random.default_rng(7)
    size, res = 12, 0.006
    depth = rng.uniform(0.05, 0.12, (3, size, size)).astype(np.float32)
    measured = rng.uniform(size=(3, size, size)) < 0.6
    eyes = np.array([[0.03, -0.3, -0.5], [0.2, 0.04, -0.4], [0.036, 0.036, -0.6]], np.float32)
    fn = jax.jit(views.shadow_top, static_argnames="steps")
    batched = jax.vmap(lambda d, m, e: views.shadow_top(d, m, e, res, steps=10))(
        jnp.asarray(depth), jnp.asarray(measured), jnp.asarray(eyes))
    for b in range(3):
        want = ref.shadow_top(depth[b], measured[b], eyes[b], res, 10)
        got = np.asarray(fn(jnp.asarray(depth[b]), jnp.asarray(measured[b]),
                            jnp.asarray(eyes[b]), res, steps=10))
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
        np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-5)
        np.testing.assert_allclose(np.asarray(batched[b])[np.isfinite(want)],
                                   want[np.isfinite(want)], rtol=1e-5)
        assert np.isfinite(want).any() and not np.isfinite(want).all()


def test_shadow_top_of_a_step_is_the_grazing_ray():
    # A 5 cm step (depth 0.05 below the plane, the floor at 0.10) at columns 0-4, the camera
    # far to the -x side, 45 degrees up from the step's edge: the shadow behind the step
    # slopes down one cell of depth per cell of distance.
    size, res = 10, 0.01
    depth = np.full((size, size), 0.10, np.float32)
    depth[:, :5] = 0.05
    measured = np.ones((size, size), bool)
    measured[:, 5:8] = False  # the shadow
    eye = np.array([0.05 - 100.0, 0.055, 0.05 - 100.0], np.float32)
    got = np.asarray(views.shadow_top(jnp.asarray(depth), jnp.asarray(measured),
                                      jnp.asarray(eye), res, steps=6))
    # cell 5's centre is 0.5 cells past the edge cell's centre... the nearest blocking cell
    # is column 4 (centre 0.045): z* = 0.05 + (0.055 - 0.045) = 0.06, then 0.07, 0.08
    np.testing.assert_allclose(got[5, 5:8], [0.06, 0.07, 0.08], atol=2e-4)


def test_enclose_placement_fingers_reach_below_the_top(plan_jit):
    """The fingertips go delta_des past the box top (5 cm) and stay above the table."""
    cfg = small_config(view="top", approach="vertical", grid_size=32, grid_resolution=0.005,
                       band=18, placement="enclose")
    result = plan_jit(PARAMS, batch_of(CAM, box_depth(CAM, [BOX])), config=cfg,
                      key=jax.random.key(0))
    g = result.grasps
    assert bool(g.valid[0])
    tips = np.asarray(g.position)[np.asarray(g.valid), 2] - cfg.pad_standoff
    assert np.all(tips <= 0.05 - 0.015) and np.all(tips >= cfg.floor_margin - 1e-3)
    np.testing.assert_allclose(tips[0], 0.05 - cfg.desired_grasp_depth, atol=0.01)
    # the pads (pad_height tall, centred on the origin) then cover the top delta_des of the box
    assert np.all(tips + 2 * cfg.pad_standoff >= 0.05 - 1e-3)
    with pytest.raises(ValueError, match="placement"):
        small_config(placement="deep")
    with pytest.raises(ValueError, match="top_fill"):
        small_config(top_fill="median")


def test_wrap_placement_closes_under_a_lying_cylinders_axis(plan_jit):
    """A 4 cm cylinder lying along x (the link's shaft): "wrap" puts the fingertips below its
    axis (z = r), where closing lifts it instead of pushing it down, and never higher than
    "enclose" does (the same scene and key give the same pairs)."""
    radius = 0.02
    depth = lying_cylinder_depth(CAM, radius, 0.06)
    tips = {}
    for placement in ("wrap", "enclose"):
        cfg = small_config(view="top", approach="vertical", grid_size=32,
                           grid_resolution=0.005, band=18, placement=placement)
        g = plan_jit(PARAMS, batch_of(CAM, depth), config=cfg, key=jax.random.key(0)).grasps
        valid = np.asarray(g.valid)
        across = np.abs(np.asarray(quat_to_matrix(g.quaternion))[:, 1, 0]) > 0.9  # x along y
        assert (valid & across).any(), placement
        tips[placement] = np.asarray(g.position)[valid & across, 2] - cfg.pad_standoff
    assert np.all(tips["wrap"] < radius - 0.002), tips["wrap"]
    assert np.all(tips["wrap"] >= 0.0), tips["wrap"]
    assert tips["wrap"].max() <= tips["enclose"].max() + 1e-6, tips


def test_deep_contacts_and_filled_shadow_contacts_options():
    """A box taller than the fingers is graspable only as a wall (``deep_contacts="wall"``)."""
    tall = (0.0, 0.0, 0.02, 0.05, 0.04, 0.3)  # 8 cm tall, fingers 4.5 cm
    cfg = small_config(view="top", approach="vertical", grid_size=32, grid_resolution=0.005,
                       band=18)
    depth = batch_of(CAM, box_depth(CAM, [tall]))
    wall = ps.plan(PARAMS, depth, config=cfg, key=jax.random.key(0))
    reject = ps.plan(PARAMS, depth, config=cfg.replace(deep_contacts="reject"),
                     key=jax.random.key(0))
    # the walls of a box taller than the fingers give feasible planar grasps only as walls
    assert (int(wall.info["num_planar_candidates"])
            > int(reject.info["num_planar_candidates"])), (wall.info, reject.info)
    assert bool(np.asarray(wall.grasps.valid).any())
    with pytest.raises(ValueError, match="deep_contacts"):
        small_config(deep_contacts="deep")
    with pytest.raises(ValueError, match="top_contacts"):
        small_config(top_contacts="any")


def test_no_recompile_across_distances_grippers_and_calls():
    """The registry path compiles once: four camera distances (other grid resolutions and
    bands), three parallel jaws and a second same-shaped call reuse one executable."""
    planner = protocol.get_planner("planar_slices")
    run = protocol.batched(planner.make(planner.default_config(4)))
    grippers = [pr2_gripper(), pr2_gripper(name="narrow", max_width=0.07),
                pr2_gripper(name="wide", max_width=0.12, pad_width=0.03, finger_depth=0.06)]
    sizes, results = [], []
    for cam_height in (0.5, 0.8, 1.1, 1.4):
        cam = top_camera(60, 80, cam_height=cam_height)
        batch = batch_of(cam, box_depth(cam, [BOX]))
        for gripper in grippers:
            prepared = ps.make_planar_slices(planner.default_config(4)).prepare(
                batch, gripper=gripper)
            sizes.append((float(prepared.sizes.grid_resolution), int(prepared.sizes.band)))
            results.append(protocol.plan_from_depth("planar_slices", batch, gripper=gripper,
                                                    key=jax.random.key(0), num_grasps=4))
            if len(results) == 1:
                compiled = run._cache_size()
    again = protocol.plan_from_depth("planar_slices", batch, gripper=grippers[0],
                                     key=jax.random.key(1), num_grasps=4)
    jax.block_until_ready(again)
    assert run._cache_size() == compiled == 1
    # the sizes really changed (else the test would prove nothing)
    assert len({s[0] for s in sizes}) >= 3 and len({s[1] for s in sizes}) >= 3
    assert all(int(r.status) in (Status.OK, Status.NO_GRASP_FOUND) for r in results)
    assert int(results[0].status) == Status.OK


# ----------------------------------------------------------------------------- tilted views


@pytest.mark.parametrize("tilt,azimuth", [(0.0, 0.0), (35.0, 0.0), (35.0, 90.0), (60.0, 225.0),
                                          (90.0, 180.0)])
def test_view_rotation_matches_reference(tilt, azimuth):
    r = views.view_rotation(tilt, azimuth)
    np.testing.assert_allclose(r, ref.view_rotation(tilt, azimuth), atol=1e-12)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) > 0
    b, a = np.deg2rad(tilt), np.deg2rad(azimuth)
    np.testing.assert_allclose(r[:, 2], [np.cos(a) * np.sin(b), np.sin(a) * np.sin(b),
                                         -np.cos(b)], atol=1e-12)


def test_bin_view_matches_reference_jit_vmap():
    """The tilted views' binning kernel against the NumPy loops, under jit and vmap."""
    rng = np.random.default_rng(13)
    size, res = 12, 0.01
    pts = rng.uniform(-0.05, 0.05, (3, 7, 9, 3)).astype(np.float32)
    pts[..., 2] += 0.05
    valid = rng.uniform(size=(3, 7, 9)) < 0.8
    rots = [views.view_rotation(t, a) for t, a in ((0, 0), (35, 90), (60, 200))]

    def kernel(p, v, rot):
        q = views._view_points_of(p, jnp.asarray(rot, jnp.float32))
        return views.bin_view(q, v, res, size)

    jitted = jax.jit(kernel)
    batched = jax.jit(jax.vmap(kernel))(jnp.asarray(pts), jnp.asarray(valid),
                                        jnp.asarray(np.stack(rots), jnp.float32))
    for b in range(3):
        r_raw, r_meas, r_x0, r_y0, r_near = ref.bin_view(pts[b], valid[b], rots[b], res, size)
        for out in (jitted(jnp.asarray(pts[b]), jnp.asarray(valid[b]), rots[b]),
                    jax.tree.map(lambda x, b=b: x[b], batched)):
            raw, meas, x0, y0, near = (np.asarray(x) for x in out)
            np.testing.assert_array_equal(meas, r_meas)
            np.testing.assert_allclose(raw, r_raw, atol=1e-5)
            np.testing.assert_allclose([x0, y0, near], [r_x0, r_y0, r_near], atol=1e-5)


def test_top_view_is_the_untilted_view():
    """``rotation=view_rotation(0, 0)`` is the top view; a tilted view of a table looks at a
    plane that rises along the azimuth (its depth grows towards it)."""
    cam = top_camera(48, 64, cam_height=0.5, fovy=40.0)
    depth = jnp.asarray(box_depth(cam, [BOX]))
    cfg = small_config(view="top", grid_size=32, grid_resolution=0.005)
    a = views.top_view(depth, cam, jnp.float32(0.005), config=cfg)
    b = views.top_view(depth, cam, jnp.float32(0.005), config=cfg,
                       rotation=views.view_rotation(0.0, 0.0))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    tilted = views.top_view(depth, cam, jnp.float32(0.005), config=cfg,
                            rotation=views.view_rotation(35.0, 0.0))
    pose = np.asarray(tilted[5])
    np.testing.assert_allclose(pose[:3, 2], views.view_rotation(35.0, 0.0)[:, 2], atol=1e-6)
    # view-frame points map back onto the scene: every measured cell lies on the table or box
    pts = np.asarray(tilted[1])[np.asarray(tilted[4])]
    world = pts @ pose[:3, :3].T + pose[:3, 3]
    assert world[:, 2].min() > -0.01 and world[:, 2].max() < 0.06


def test_tilted_views_approach_along_their_axes(plan_jit):
    """With ``view_azimuths`` the grasps come from the top view and the tilted views, each
    approaching along its view axis (world frame), and the result keeps its shapes."""
    cam = top_camera(48, 64, cam_height=0.5, fovy=40.0)
    cfg = small_config(view="top", approach="vertical", grid_size=32, grid_resolution=0.005,
                       band=18, view_tilt=35.0, view_azimuths=(0.0, 90.0, 180.0, 270.0))
    result = plan_jit(PARAMS, batch_of(cam, box_depth(cam, [BOX])), config=cfg,
                      key=jax.random.key(0))
    assert int(result.status) == Status.OK
    assert result.info["num_planar"].shape == (len(cfg.angles),)
    g = result.grasps
    valid = np.asarray(g.valid)
    assert valid.shape == (cfg.num_grasps,) and valid.any()
    axes = np.stack([views.view_rotation(0.0, 0.0)[:, 2]]
                    + [views.view_rotation(35.0, a)[:, 2] for a in cfg.view_azimuths])
    approach = np.asarray(quat_to_matrix(g.quaternion))[valid][:, :, 2]
    best = np.max(approach @ axes.T, 1)
    np.testing.assert_allclose(best, 1.0, atol=1e-4)
    pos = np.asarray(g.position)[valid]
    assert np.all(np.hypot(pos[:, 0], pos[:, 1]) < 0.1) and np.all(pos[:, 2] > -0.01)
    with pytest.raises(ValueError, match="view_tilt"):
        small_config(view_tilt=0.0)
    with pytest.raises(ValueError, match="view_azimuths"):
        small_config(view_azimuths=(float("nan"),))


# ----------------------------------------------------------------------------- wrap_fraction


CFG_WF = small_config(wrap_fraction=0.5)


def _pairs_of(depth, key, cfg):
    canvas = canvas_of(depth, cfg)
    best, best_k = ps.planar_search(PARAMS, canvas, config=cfg)
    planar = ps.top_planar(PARAMS, canvas, best, best_k, config=cfg)
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), planar)
    mu, eta, ok = ps.sample_pairs(key, flat, config=cfg)
    return flat, mu, eta, ok, ps.score_pairs(PARAMS, canvas, flat, mu, eta, ok, config=cfg)


def test_wrap_fraction_pairs_match_reference_jit_vmap():
    """The pose with ``wrap_fraction`` (tips half-way from the top to the support beside the
    object) against the NumPy reference, under jit and under vmap over two keys."""
    depth = jnp.asarray(box_depth(CAM, [BOX]))
    one = jax.jit(lambda d, k: _pairs_of(d, k, CFG_WF))
    many = jax.jit(jax.vmap(lambda d, k: _pairs_of(d, k, CFG_WF), in_axes=(None, 0)))
    keys = jax.random.split(jax.random.key(7), 2)
    batched = many(depth, keys)
    r_canvas = ref_canvas(np.asarray(depth), CFG_WF)
    checked = 0
    for b in range(2):
        for out in (one(depth, keys[b]), jax.tree.map(lambda x, b=b: x[b], batched)):
            flat, mu, eta, ok, pairs = out
            fields = {k: np.asarray(v) for k, v in flat._asdict().items()}
            mu, eta, ok = np.asarray(mu), np.asarray(eta), np.asarray(ok)
            for s in np.nonzero(ok)[0][:6]:
                r = ref.score_pair(np.ones(3), 0.01, r_canvas, CFG_WF,
                                   {k: v[mu[s]] for k, v in fields.items()},
                                   {k: v[eta[s]] for k, v in fields.items()})
                assert np.isfinite(float(pairs["score"][s])) == np.isfinite(r["score"])
                np.testing.assert_allclose(np.asarray(pairs["position"][s]), r["position"],
                                           atol=1e-5)
                checked += 1
    assert checked >= 8


def test_wrap_fraction_closes_under_a_large_lying_cylinders_axis(plan_jit):
    """A 7 cm lying cylinder (a lying cup): its smoothed silhouette hides the equator, the
    support beside it does not; wrap_fraction 1/2 puts the tips below its axis (z = r)."""
    radius = 0.035
    depth = lying_cylinder_depth(CAM, radius, 0.05)
    cfg = small_config(view="top", approach="vertical", grid_size=40, grid_resolution=0.005,
                       band=20, wrap_fraction=0.5)
    g = plan_jit(PARAMS, batch_of(CAM, depth), config=cfg, key=jax.random.key(0)).grasps
    valid = np.asarray(g.valid)
    across = np.abs(np.asarray(quat_to_matrix(g.quaternion))[:, 1, 0]) > 0.9  # x along y
    assert (valid & across).any()
    tips = np.asarray(g.position)[valid & across, 2] - cfg.pad_standoff
    assert np.all(tips < radius), tips
    assert np.all(tips >= 0.0), tips


# ----------------------------------------------------------------------------- shortfall


def test_shortfall_discount_matches_reference_jit_vmap():
    """A 5 cm box with an 8 cm box 1.5 cm beside its long side: the fingers closing across
    the short side are stopped above their target by the tall neighbour (a floor under one
    finger that is not the support), and J_G is divided by 1 + shortfall / shortfall_scale.
    Kernel against the NumPy reference (score, pose), under jit and under vmap over keys;
    with ``shortfall_scale: 0`` the same pairs keep their undiscounted J_G."""
    neighbour = (-0.055 * np.sin(0.3), 0.055 * np.cos(0.3), 0.02, 0.05, 0.04, 0.3)
    depth = jnp.asarray(box_depth(CAM, [BOX, neighbour]))
    cfg = small_config(shortfall_scale=0.01)
    one = jax.jit(lambda d, k: _pairs_of(d, k, cfg))
    many = jax.jit(jax.vmap(lambda d, k: _pairs_of(d, k, cfg), in_axes=(None, 0)))
    keys = jax.random.split(jax.random.key(3), 2)
    batched = many(depth, keys)
    r_canvas = ref_canvas(np.asarray(depth), cfg)
    short = checked = 0
    for b in range(2):
        for out in (one(depth, keys[b]), jax.tree.map(lambda x, b=b: x[b], batched)):
            flat, mu, eta, ok, pairs = out
            fields = {k: np.asarray(v) for k, v in flat._asdict().items()}
            mu, eta, ok = np.asarray(mu), np.asarray(eta), np.asarray(ok)
            for s in np.nonzero(ok)[0][:24]:
                r = ref.score_pair(np.ones(3), 0.01, r_canvas, cfg,
                                   {k: v[mu[s]] for k, v in fields.items()},
                                   {k: v[eta[s]] for k, v in fields.items()})
                assert np.isfinite(float(pairs["score"][s])) == np.isfinite(r["score"])
                if not np.isfinite(r["score"]):
                    continue
                np.testing.assert_allclose(float(pairs["score"][s]), r["score"], rtol=2e-3,
                                           atol=2e-3)
                np.testing.assert_allclose(np.asarray(pairs["position"][s]), r["position"],
                                           atol=1e-5)
                checked += 1
                if r["shortfall"] > 0.002:
                    short += 1
                    assert float(pairs["score"][s]) < float(pairs["raw_score"][s]) - 1e-4
    assert checked >= 8 and short >= 2, (checked, short)
    off = small_config(shortfall_scale=0.0)
    flat, mu, eta, ok, pairs = _pairs_of(depth, keys[0], off)
    finite = np.isfinite(np.asarray(pairs["score"]))
    np.testing.assert_allclose(np.asarray(pairs["score"])[finite],
                               np.asarray(pairs["raw_score"])[finite], rtol=1e-6)
