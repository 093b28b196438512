"""Tests of the seed 004 template planner (jaxgrasp.planners.templates)."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference_templates as ref

from jaxgrasp.geometry import depth_to_pointcloud, quat_to_matrix
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.planners import templates as tp
from jaxgrasp.planners.templates import Heightmap, TileType
from jaxgrasp.planners.templates import config as tpc
from jaxgrasp.planners.templates import library as tl

N_TILES, WIDTH, HRANGE = 8, 0.08, (-0.08, 0.04)
S, V, O, B = (int(t) for t in TileType)


def _random_frame(rng, centre):
    z = rng.normal(size=3)
    z[2] = abs(z[2]) + 1.0
    z /= np.linalg.norm(z)
    f = tp.frame_from_facet(centre, z)
    angle = rng.uniform(0, 2 * np.pi)
    c, s = np.cos(angle), np.sin(angle)
    f[:3, :3] = f[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return f


@pytest.fixture(scope="module")
def small_cloud():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(40, 3)) * [0.015, 0.01, 0.01] + [0.0, 0.0, 0.03]
    bg = rng.normal(size=(10, 3)) * 0.01 + [0.03, 0.02, 0.02]
    frames = np.stack([_random_frame(rng, [0.0, 0.0, 0.045]) for _ in range(3)])
    return pts, bg, frames


@pytest.fixture(scope="module")
def extract_jit():
    return jax.jit(jax.vmap(
        lambda p, bg, f: tp.extract_heightmap(
            p, jnp.ones(p.shape[0], bool), f, jnp.array([0.0, -0.3, 0.4]),
            jnp.array([0.0, 0.0, 1.0]), jnp.float32(0.0), num_tiles=N_TILES, width=WIDTH,
            height_range=HRANGE, background_points=bg,
            background_valid=jnp.ones(bg.shape[0], bool),
        ),
        in_axes=(None, None, 0),
    ))


def test_extraction_matches_reference_under_jit_and_vmap(small_cloud, extract_jit):
    pts, bg, frames = small_cloud
    hm = extract_jit(jnp.asarray(pts, jnp.float32), jnp.asarray(bg, jnp.float32),
                     jnp.asarray(frames, jnp.float32))
    for k in range(frames.shape[0]):
        h_ref, t_ref = ref.extract_heightmap(
            pts, frames[k], [0.0, -0.3, 0.4], [0.0, 0.0, 1.0], 0.0, n=N_TILES, width=WIDTH,
            height_range=HRANGE, background_points=bg,
        )
        types = np.asarray(hm.types[k])
        agree = types == t_ref
        assert agree.mean() > 0.97, (types.reshape(8, 8), t_ref.reshape(8, 8))
        np.testing.assert_allclose(np.asarray(hm.heights[k])[agree], h_ref[agree], atol=1e-4)
        assert {S, V, O, B} & set(types.tolist()) >= {S, B}


def test_extraction_single_equals_vmapped(small_cloud, extract_jit):
    pts, bg, frames = small_cloud
    one = tp.extract_heightmap_jit(
        jnp.asarray(pts, jnp.float32), jnp.ones(len(pts), bool), jnp.asarray(frames[1]),
        jnp.array([0.0, -0.3, 0.4]), jnp.array([0.0, 0.0, 1.0]), jnp.float32(0.0),
        num_tiles=N_TILES, width=WIDTH, height_range=HRANGE,
        background_points=jnp.asarray(bg, jnp.float32), background_valid=jnp.ones(len(bg), bool),
    )
    many = extract_jit(jnp.asarray(pts, jnp.float32), jnp.asarray(bg, jnp.float32),
                       jnp.asarray(frames, jnp.float32))
    np.testing.assert_array_equal(np.asarray(one.types), np.asarray(many.types[1]))
    np.testing.assert_allclose(np.asarray(one.heights), np.asarray(many.heights[1]), atol=1e-6)


def test_tile_types_on_box_seen_from_known_viewpoint():
    batch, _ = ref.box_scene_depth(height=90, width=120)
    cloud = depth_to_pointcloud(batch)
    pts, ok = np.asarray(cloud.points), np.asarray(cloud.valid)
    obj = jnp.asarray(pts[ok & (pts[:, 2] > 0.005)])
    vp = batch.camera.world_from_camera[:3, 3]  # camera at -y, above
    n = 20

    def extract(top_height):
        frame = jnp.eye(4).at[2, 3].set(top_height)  # height axis up
        hm = tp.extract_heightmap_jit(
            obj, jnp.ones(obj.shape[0], bool), frame, vp, jnp.array([0.0, 0.0, 1.0]),
            jnp.float32(0.0), num_tiles=n, width=0.15, height_range=(-0.15, 0.05))
        return np.asarray(hm.types).reshape(n, n), np.asarray(hm.heights).reshape(n, n)

    # Frame on the top face of the 8 cm high box.
    types, heights = extract(0.08)
    assert types[10, 10] == S and abs(heights[10, 10]) < 0.003  # centre of the top face
    # Camera side (-y, low rows) beyond the box: the table, 8 cm down.
    assert types[1, 10] == B and heights[1, 10] == pytest.approx(-0.08, abs=1e-4)
    # Behind the box (+y, high rows): hidden from the camera by the box: occlusion, between
    # the top face and the table.
    assert types[18, 10] == O and -0.08 < heights[18, 10] < 0.0
    # Frame 10 cm above the top face: the table (-18 cm) is below the clip (-15 cm): void.
    types, heights = extract(0.18)
    assert types[10, 10] == S and heights[10, 10] == pytest.approx(-0.1, abs=0.003)
    assert types[1, 10] == V and heights[1, 10] == pytest.approx(-0.15)
    assert types[10, 1] == V


def test_distances_and_matching_cost_hand_computed():
    c = Heightmap(jnp.array([0.0, -0.01, -0.02, -0.05]), jnp.array([S, S, O, V]))
    l = Heightmap(jnp.array([-0.01, -0.01, -0.05, -0.05]), jnp.array([S, O, B, V]))
    pa, pb = tp.default_params("A"), tp.default_params("B")
    # A: s = (50 * 0.01 + 12 * 0 + 12 * 0.03 + 12 * 0) / 4 = 0.215; o = max(2, 1) / 1 = 2.
    assert float(tp.distance_a(c, l, pa)) == pytest.approx(0.43, rel=1e-5)
    # B: o = (2 (2 - 1) + 1 (1 - 1) + 0 (1 - 0) + 1 (1 - 0)) / 4 = 0.75; s = 0.04 / 4.
    assert float(tp.distance_b(c, l, pb)) == pytest.approx(500 * 0.01 + 0.75, rel=1e-5)
    # eq. 6: sigma / (1 - exp(-k1 beta^2)) when F_l gives gamma = inf.
    m = tp.matching_cost(jnp.float32(0.43), jnp.float32(0.05), jnp.float32(jnp.inf), pa)
    ka = tpc.A_FEEDBACK_K1
    assert float(m) == pytest.approx(0.43 / (1 - np.exp(-ka * 0.05 ** 2)), rel=1e-5)
    m2 = tp.matching_cost(jnp.float32(1.0), jnp.float32(2.0), jnp.float32(1.0), pb)
    k1, k2 = tpc.B_FEEDBACK_K1, tpc.B_FEEDBACK_K2
    assert float(m2) == pytest.approx(1 / ((1 - np.exp(-4 * k1)) * (1 - np.exp(-k2))), rel=1e-4)
    assert float(tp.matching_cost(jnp.float32(1.0), jnp.float32(0.0), jnp.inf, pb)) == 1e4
    # No surface overlap: o_sigma capped at 1000.
    c0 = Heightmap(jnp.zeros(4), jnp.array([S, V, V, V]))
    l0 = Heightmap(jnp.zeros(4) + 0.01, jnp.array([V, S, V, V]))
    assert float(tp.distance_a(c0, l0, pa)) == pytest.approx(1000 * 12 * 0.04 / 4, rel=1e-5)
    # References agree.
    assert ref.distance_a([0, -0.01, -0.02, -0.05], [S, S, O, V], [-0.01, -0.01, -0.05, -0.05],
                          [S, O, B, V]) == pytest.approx(0.43)


def _random_heightmaps(rng, count, t):
    heights = rng.uniform(HRANGE[0], HRANGE[1], size=(count, t)).astype(np.float32)
    types = rng.integers(0, 4, size=(count, t))
    heights[types == V] = HRANGE[0]
    return heights, types


def test_hand_envelope_matches_reference():
    box = tp.hand_box(pr2_gripper())
    rng = np.random.default_rng(3)
    for _ in range(2):
        pose = _random_frame(rng, rng.normal(size=3) * 0.02 + [0, 0, 0.03])
        env = tp.hand_envelope(jnp.asarray(pose, jnp.float32), box, num_tiles=N_TILES,
                               width=WIDTH, height_range=HRANGE)
        env_ref = ref.hand_envelope(pose, box, n=N_TILES, width=WIDTH, height_range=HRANGE)
        np.testing.assert_allclose(np.asarray(env), env_ref, atol=2e-4)


def _tiny_library(rng, num_entries=3, failures=((0, 1), (2,))):
    g = pr2_gripper()
    lib = tl.new_library(g, num_tiles=N_TILES, template_width=WIDTH, height_range=HRANGE,
                         failure_capacity=4)
    heights, types = _random_heightmaps(rng, num_entries, N_TILES ** 2)
    for k in range(num_entries):
        pose = np.eye(4)
        pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
        pose[2, 3] = 0.04 + 0.01 * k
        lib = tl.add_entry(lib, Heightmap(heights[k], types[k]), pose, [0.08], name=f"e{k}")
    fh, ft = _random_heightmaps(rng, 3, N_TILES ** 2)
    owners = [e for group in failures for e in group]
    for i, e in enumerate(owners[:3]):
        lib = tl.record_failure(lib, Heightmap(fh[i], ft[i]), e)
    return lib


@pytest.mark.parametrize("distance", ["A", "B"])
def test_match_costs_match_reference_loops(distance):
    rng = np.random.default_rng(5)
    lib = _tiny_library(rng, failures=((0, 0), (2,)))
    ch, ct = _random_heightmaps(rng, 5, N_TILES ** 2)
    params = tp.default_params(distance)
    fn = jax.jit(lambda c, l: tp.match_costs(c, l, params, distance=distance, chunk_size=2))
    m, sigma, beta, gamma = fn(Heightmap(jnp.asarray(ch), jnp.asarray(ct)), lib)
    base = ref.distance_a if distance == "A" else ref.distance_b

    def dist(ch_, ct_, lh_, lt_):  # no surface in the hand region of either map: no grasp
        if S not in list(ct_) or S not in list(lt_):
            return np.inf
        return base(ch_, ct_, lh_, lt_)

    k1, k2 = ((tpc.A_FEEDBACK_K1, tpc.A_FEEDBACK_K2) if distance == "A"
              else (tpc.B_FEEDBACK_K1, tpc.B_FEEDBACK_K2))
    env = np.asarray(lib.envelope)
    fvalid = np.asarray(lib.failure_valid)
    owner = np.asarray(lib.failure_entry)
    finite = 0
    for li in range(lib.num_entries):
        lh, lt = ref.apply_envelope(np.asarray(lib.heights[li]), np.asarray(lib.types[li]),
                                    env[li])
        fails = [
            ref.apply_envelope(np.asarray(lib.failure_heights[p]),
                               np.asarray(lib.failure_types[p]), env[li])
            for p in range(len(fvalid)) if fvalid[p] and owner[p] == li
        ]
        g_ref = min((dist(lh, lt, fh, ft) for fh, ft in fails), default=np.inf)
        assert float(gamma[li]) == pytest.approx(g_ref, rel=1e-4)
        if distance == lib.distance:  # the stored gamma uses the library's distance
            assert float(lib.gamma[li]) == pytest.approx(g_ref, rel=1e-4)
        for ci in range(len(ch)):
            cm = ref.apply_envelope(ch[ci], ct[ci], env[li])
            s_ref = dist(*cm, lh, lt)
            b_ref = min((dist(*cm, fh, ft) for fh, ft in fails), default=np.inf)
            assert float(sigma[ci, li]) == pytest.approx(s_ref, rel=1e-4)
            assert float(beta[ci, li]) == pytest.approx(b_ref, rel=1e-4)
            m_ref = ref.matching_cost(s_ref, b_ref, g_ref, k1=k1, k2=k2)
            assert float(m[ci, li]) == pytest.approx(m_ref, rel=1e-3)
            finite += np.isfinite(s_ref)
    # The plain (un-packed) distance agrees with the fast path.
    direct = jax.jit(lambda c, l, e: tp.pair_distance(c, l, e, params, distance=distance))(
        Heightmap(jnp.asarray(ch)[:, None], jnp.asarray(ct)[:, None]),
        Heightmap(lib.heights[None], lib.types[None]), lib.envelope[None])
    ok = np.isfinite(np.asarray(sigma))
    np.testing.assert_allclose(np.asarray(direct)[ok], np.asarray(sigma)[ok], rtol=1e-4)
    assert finite >= 5  # most pairs are real matches


@pytest.fixture(scope="module")
def box_plan():
    """A library with one top-down demonstration on a box, and the box's depth image."""
    batch, _ = ref.box_scene_depth(height=60, width=80)
    g = pr2_gripper()
    cloud = depth_to_pointcloud(batch)
    vp = batch.camera.world_from_camera[:3, 3]
    pts, ok = np.asarray(cloud.points), np.asarray(cloud.valid)
    obj = pts[ok & (pts[:, 2] > 0.005)]  # the demonstrator knows the object
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach down, close along world x
    pose[:3, 3] = [0.0, 0.0, 0.065]
    lib = tl.new_library(g)
    lib = tl.add_demonstration(lib, obj, np.asarray(vp), pose, [0.08],
                               table=(np.array([0.0, 0.0, 1.0]), 0.0))
    cfg = dict(max_facets=6, num_rotations=4, num_object_points=128, max_objects=1)
    res = tp.plan_from_depth(batch, gripper=g, key=jax.random.key(1), library=lib,
                             num_grasps=4, **cfg)
    return batch, g, lib, cfg, res


def test_plan_from_depth_on_box(box_plan):
    batch, g, lib, cfg, res = box_plan
    assert int(res.status) == 0
    assert res.grasps.position.shape == (4, 3)
    assert bool(res.grasps.valid[0])
    rot = np.asarray(quat_to_matrix(res.grasps.quaternion[0]))
    assert rot[2, 2] < -0.9  # approach from above, like the demonstration
    assert np.all(np.diff(np.asarray(res.grasps.score)[np.asarray(res.grasps.valid)]) <= 1e-6)
    assert float(res.grasps.width[0]) == pytest.approx(0.08)
    assert res.info["candidate_heights"].shape == (4, 900)
    again = tp.plan_from_depth(batch, gripper=g, key=jax.random.key(1), library=lib,
                               num_grasps=4, **cfg)
    np.testing.assert_array_equal(np.asarray(res.grasps.position),
                                  np.asarray(again.grasps.position))


def test_feedback_moves_the_failed_grasp_down_the_ranking(box_plan):
    batch, g, lib, cfg, res = box_plan
    first = np.asarray(res.grasps.position[0])
    lib2 = tl.record_failure(lib, Heightmap(res.info["candidate_heights"][0],
                                            res.info["candidate_types"][0]),
                             int(res.info["entry"][0]))
    res2 = tp.plan_from_depth(batch, gripper=g, key=jax.random.key(1), library=lib2,
                              num_grasps=4, **cfg)
    assert float(res2.info["beta"][0]) > 0.0
    assert float(res2.grasps.score[0]) < float(res.grasps.score[0])
    assert not np.allclose(np.asarray(res2.grasps.position[0]), first) or (
        float(res2.info["matching_cost"][0]) > float(res.info["matching_cost"][0]))


def test_plan_from_depth_rejects_bad_input(box_plan, tmp_path, monkeypatch):
    batch, g, lib, cfg, _ = box_plan
    with pytest.raises(TypeError, match="batch"):
        tp.plan_from_depth(np.zeros((4, 4)), gripper=g, key=jax.random.key(0), library=lib)
    with pytest.raises(ValueError, match="num_grasps"):
        tp.plan_from_depth(batch, gripper=g, key=jax.random.key(0), library=lib, num_grasps=0)
    with pytest.raises(ValueError, match="unknown template planner options"):
        tp.plan_from_depth(batch, gripper=g, key=jax.random.key(0), library=lib, bogus=1)
    monkeypatch.setenv("JAXGRASP_TEMPLATE_LIBRARY", str(tmp_path / "none.npz"))
    with pytest.raises(FileNotFoundError, match="make_demos"):
        tp.plan_from_depth(batch, gripper=g, key=jax.random.key(0))
    with pytest.raises(ValueError, match="distance"):
        tp.TemplateConfig(distance="C")
    wrong = dataclasses.replace(tp.TemplateConfig(), num_tiles=20)
    with pytest.raises(ValueError, match="tiles"):
        tp.plan_from_depth(batch, gripper=g, key=jax.random.key(0), library=lib, config=wrong)


def test_rotation_frames_and_candidate_frames():
    f = jnp.asarray(tp.frame_from_facet(np.array([0.1, 0.0, 0.2]), np.array([0.0, 0.6, 0.8])),
                    jnp.float32)
    rs = tp.rotation_frames(f, 4)
    np.testing.assert_allclose(np.asarray(rs[:, :3, 2]), np.tile([0.0, 0.6, 0.8], (4, 1)),
                               atol=1e-6)
    np.testing.assert_allclose(np.asarray(rs[1, :3, 0]), np.asarray(f[:3, 1]), atol=1e-6)
    for r in np.asarray(rs):
        np.testing.assert_allclose(r[:3, :3] @ r[:3, :3].T, np.eye(3), atol=1e-5)
    cube = np.array([[x, y, z] for x in (0, 0.05) for y in (0, 0.05) for z in (0, 0.05)])
    frames, valid = tp.candidate_frames(cube, np.array([0.025, -1.0, 1.0]), max_facets=8, tile=0.02)
    assert frames.shape == (8, 4, 4) and valid.shape == (8,)
    normals = frames[valid][:, :3, 2]
    # Only the top (+z) and front (-y) faces face the viewpoint; two triangles each merge.
    assert len(normals) == 2
    assert {tuple(np.round(n).astype(int)) for n in normals} == {(0, 0, 1), (0, -1, 0)}


def test_hand_corners_are_the_open_gripper_boxes():
    from jaxgrasp.sim import SimConfig
    from jaxgrasp.sim.grippers_mjcf import hand_corners

    g, cfg = pr2_gripper(), SimConfig()
    at, pre = hand_corners(np.array([0.06, 0.02]), None, gripper=g, config=cfg)
    assert at.shape == (2, 24, 3)  # palm and two fingers, 8 corners each
    np.testing.assert_allclose(pre, at - [0.0, 0.0, cfg.pregrasp_offset], atol=1e-12)
    # Grasp frame: fingertips pad_height / 2 beyond the contact point, palm behind them.
    np.testing.assert_allclose(at[0, :, 2].max(), 0.5 * g.pad_height, atol=1e-9)
    np.testing.assert_allclose(at[0, :, 2].min(),
                               0.5 * g.pad_height - g.finger_depth - g.palm_size[2], atol=1e-9)
    for k, w in enumerate((0.06, 0.02)):
        inner = w / 2 + cfg.finger_clearance  # the fingers open by the clearance
        xs = np.unique(np.round(np.abs(at[k, 8:, 0]), 9))
        np.testing.assert_allclose(xs, [inner, inner + g.finger_thickness], atol=1e-9)


def test_table_check_skips_grasps_whose_hand_enters_the_table():
    batch, _ = ref.box_scene_depth(half=(0.03, 0.05, 0.015), centre=(0.0, 0.0, 0.015),
                                   height=60, width=80)
    g = pr2_gripper()
    cloud = depth_to_pointcloud(batch)
    vp = batch.camera.world_from_camera[:3, 3]
    pts, ok = np.asarray(cloud.points), np.asarray(cloud.valid)
    obj = pts[ok & (pts[:, 2] > 0.005)]
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [0.0, 0.0, 0.005]  # 2.5 cm below the top: the fingertips pass z = 0
    lib = tl.add_demonstration(tl.new_library(g), obj, np.asarray(vp), pose, [0.08],
                               table=(np.array([0.0, 0.0, 1.0]), 0.0))
    cfg = dataclasses.replace(
        tp.TemplateConfig(max_facets=6, num_rotations=4, num_object_points=128,
                          max_objects=1).for_gripper(g), height_range=lib.height_range)
    params = tp.default_params(cfg.distance)
    lowest = {}
    # "unchecked": a clearance far below the table lets every hand through
    for name, clearance, retreat in (("unchecked", -1.0, 0.0),
                                     ("checked", cfg.table_clearance, 0.0),
                                     ("retreat", cfg.table_clearance, 0.05)):
        c = dataclasses.replace(cfg, max_retreat=retreat, table_clearance=clearance,
                                num_grasps=24)
        inputs = tp.prepare_inputs(jax.random.key(0), cloud.points, cloud.valid, vp, lib,
                                   config=c, gripper=g)
        res = jax.jit(functools.partial(tp.plan, config=c))(params, inputs, jax.random.key(0))
        valid = np.asarray(res.grasps.valid)
        rot = np.asarray(quat_to_matrix(res.grasps.quaternion))[valid]
        pos = np.asarray(res.grasps.position)[valid]
        corners = np.asarray(tp.library_hand_corners(lib, gripper=g))[0].reshape(-1, 3)  # [M, 3]
        lowest[name] = np.min(np.einsum("kij,mj->kmi", rot, corners)[..., 2], 1) + pos[:, 2]
    assert np.any(lowest["unchecked"] < 0.0)  # the unchecked planner sends hands into it
    assert len(lowest["checked"]) < len(lowest["unchecked"])
    assert np.all(lowest["checked"] >= cfg.table_clearance - 1e-5)
    # Moving back along the approach (up to 5 cm) makes more grasps clear the table, and
    # the moved ones stop at the clearance.
    assert len(lowest["retreat"]) > len(lowest["checked"])
    assert np.all(lowest["retreat"] >= cfg.table_clearance - 1e-5)
    assert np.any(np.abs(lowest["retreat"] - cfg.table_clearance) < 1e-4)
    with pytest.raises(ValueError, match="gripper"):
        tp.library_hand_corners(lib, gripper=dataclasses.replace(g, name="other"))


def test_yaml_matches_dataclass_defaults():
    import yaml

    from jaxgrasp.sim.config import default_config_path

    path = default_config_path().parent / "planners" / "templates.yaml"
    doc = yaml.safe_load(path.read_text())
    defaults = tp.TemplateConfig()
    fields = {f.name for f in dataclasses.fields(tp.TemplateConfig)}
    assert set(doc["config"]) == fields
    for name, value in doc["config"].items():
        want = getattr(defaults, name)
        got = tuple(value) if isinstance(value, list) else value
        assert got == want, name
    for distance in ("A", "B"):
        params = tp.default_params(distance)
        for name, value in doc["params"][distance].items():
            assert float(getattr(params, name)) == pytest.approx(value), (distance, name)


def test_protocol_path_does_not_compile_again(box_plan):
    """Four camera distances, two parallel jaws and a second same-shaped batch: one compile.

    Also: the registry's plan_from_depth path (make, prepare, batched) gives the module
    function's grasps, and a batch of two scenes plans each as alone.
    """
    from jaxgrasp.planners import protocol

    _, g, lib, cfg, single = box_plan
    entry = protocol.get_planner("templates")
    config = dataclasses.replace(entry.default_config(4), **cfg)
    planner = entry.make(config)
    assert entry.make(config) is planner
    run = protocol.batched(planner)
    params = planner.init_params()
    wide = pr2_gripper(name="pr2_wide", max_width=0.1, finger_thickness=0.012)
    batches = [ref.box_scene_depth(height=60, width=80, pos=(0.0, -d, 0.45))[0]
               for d in (0.3, 0.35, 0.4, 0.45)]
    results, sizes = [], []
    k_prep, _ = jax.random.split(jax.random.key(1))  # as box_plan's plan_from_depth splits
    for gripper in (g, wide):
        for batch in batches:
            inputs = planner.prepare(batch, gripper=gripper, library=lib, key=k_prep)
            results.append(run(params, inputs, jax.random.key(0)))
            sizes.append(run._cache_size())
    stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *batches[:2])
    for _ in range(2):
        inputs = planner.prepare(stacked, gripper=g, library=lib, key=k_prep)
        both = run(params, inputs, jax.random.key(0))
        sizes.append(run._cache_size())
    assert sizes[1:8] == [sizes[0]] * 7  # no compile after the first scene
    assert sizes[9] == sizes[8]  # the second same-shaped batch does not compile
    assert all(int(r.status) == 0 for r in results)
    np.testing.assert_allclose(results[1].grasps.position, single.grasps.position, atol=1e-5)
    for i in range(2):  # each scene of the batch, planned alone
        alone = run(params, jax.tree.map(lambda x, i=i: x[i], inputs), jax.random.key(0))
        np.testing.assert_allclose(both.grasps.position[i], alone.grasps.position, atol=1e-5)
        np.testing.assert_array_equal(both.grasps.valid[i], alone.grasps.valid)


def test_prepare_names_bad_arguments(box_plan):
    batch, g, lib, cfg, _ = box_plan
    planner = tp.make_templates(tp.TemplateConfig(**cfg))
    from jaxgrasp.grippers import vacuum_cup

    with pytest.raises(ValueError, match="gripper"):
        planner.prepare(batch, gripper=vacuum_cup(), library=lib)
    with pytest.raises(ValueError, match="library"):
        planner.prepare(batch, gripper=pr2_gripper(template_width=0.2), library=lib)
    with pytest.raises(TypeError, match="data"):
        planner.prepare(np.zeros((4, 4)), gripper=g, library=lib)


def test_hand_pose_settings_are_the_rollout_protocols():
    from jaxgrasp.sim.config import SimConfig

    sim, cfg = SimConfig(), tp.TemplateConfig()
    assert (cfg.finger_clearance, cfg.pregrasp_offset) == (sim.finger_clearance,
                                                           sim.pregrasp_offset)
