"""Baseline planners (PCA, antipodal) against the NumPy references, under jit and vmap."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference_baselines as ref
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import pr2_gripper, vacuum_cup
from jaxgrasp.planners import baselines as bl
from jaxgrasp.planners import protocol
from jaxgrasp.types import Camera, DepthBatch, PointCloud, Reason, Status

BATCH_SHAPES = [(), (1,), (3, 2)]
GRIPPER = pr2_gripper()
H, W, F = 40, 52, 46.0  # small analytic images
PCA_CFG = bl.PCAConfig(num_rotations=16, num_grasps=16)
ANTI_CFG = bl.AntipodalConfig(num_grasps=12, samples_per_grasp=1)
N_POINTS = 96


def _camera(pose=None):
    pose = ref.look_down_pose(0.45) if pose is None else pose
    return Camera.create(fx=F, fy=F, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W,
                         world_from_camera=pose)


def _box_depth(centre=(0.01, -0.005, 0.03), half=(0.055, 0.024, 0.03)):
    pose = ref.look_down_pose(0.45)
    return ref.render_boxes(pose, F, F, (W - 1) / 2, (H - 1) / 2, H, W, [(centre, half)])


def _random_clouds(batch_shape, seed=0):
    """Elongated blobs above the table z = 0, with some padding points."""
    rng = np.random.default_rng(seed)
    n = int(np.prod(batch_shape, dtype=int))
    pts = np.zeros((n, N_POINTS, 3), np.float32)
    valid = np.zeros((n, N_POINTS), bool)
    for i in range(n):
        scale = rng.uniform([0.02, 0.008, 0.008], [0.06, 0.02, 0.02])
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        p = rng.normal(size=(N_POINTS, 3)) * scale @ rot.T
        p[:, 2] += 0.06 + rng.uniform(0, 0.05)
        pts[i] = p
        valid[i] = rng.uniform(size=N_POINTS) > 0.2
    pts[~valid] = np.nan  # padding may hold anything
    return pts.reshape(*batch_shape, N_POINTS, 3), valid.reshape(*batch_shape, N_POINTS)


def _match(rot_a, rot_b):
    """Permutation matching rotation matrices a[i] to b[perm[i]] (asserting a bijection)."""
    d = np.abs(rot_a[:, None] - rot_b[None, :]).max((-1, -2))
    perm = d.argmin(1)
    assert len(set(perm.tolist())) == len(perm)
    return perm, d[np.arange(len(perm)), perm]


def _check_pca(result, pts, valid, cfg=PCA_CFG, theta0=0.0):
    want = ref.pca_plan(pts, valid, (0, 0, 1), 0.0, config=cfg, gripper=GRIPPER, theta0=theta0)
    rot = np.asarray(quat_to_matrix(result.grasps.quaternion))
    perm, dist = _match(rot, want["rotation"])
    assert dist.max() < 2e-4
    np.testing.assert_allclose(np.asarray(result.grasps.position), want["position"][perm],
                               atol=2e-5)
    np.testing.assert_allclose(np.asarray(result.grasps.width), want["width"][perm], atol=2e-5)
    np.testing.assert_array_equal(np.asarray(result.grasps.valid), want["valid"][perm])
    v = want["valid"][perm]
    np.testing.assert_allclose(np.asarray(result.grasps.score)[v], want["score"][perm][v],
                               atol=2e-5)
    assert np.all(np.diff(np.asarray(result.grasps.score)[v]) <= 1e-6)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_pca_matches_reference_for_batch_shapes(shape):
    pts, valid = _random_clouds(shape, seed=len(shape))
    cloud = PointCloud(jnp.asarray(pts), jnp.zeros_like(jnp.asarray(pts)), jnp.asarray(valid))
    res = bl.pca_plan(bl.PCAParams.default(), cloud, config=PCA_CFG, gripper=GRIPPER,
                      key=jax.random.key(0))
    assert res.grasps.valid.shape == (*shape, PCA_CFG.num_grasps)
    assert res.status.shape == shape
    flat = jax.tree.map(lambda a: a.reshape(-1, *a.shape[len(shape):]), res)
    for i, (p, v) in enumerate(zip(pts.reshape(-1, N_POINTS, 3), valid.reshape(-1, N_POINTS))):
        _check_pca(jax.tree.map(lambda a, i=i: a[i], flat), p, v)
    any_valid = np.asarray(res.grasps.valid).any(-1)
    np.testing.assert_array_equal(np.asarray(res.status),
                                  np.where(any_valid, Status.OK, Status.NO_GRASP_FOUND))
    assert any_valid.any()


def test_pca_under_jit_and_vmap_and_no_recompilation():
    pts, valid = _random_clouds((1,), seed=7)
    cloud = PointCloud(jnp.asarray(pts), jnp.zeros_like(jnp.asarray(pts)), jnp.asarray(valid))
    params = bl.PCAParams.default()
    planner = bl.make_pca_cloud(PCA_CFG)
    assert bl.make_pca_cloud(PCA_CFG) is planner  # cached on the config
    inputs = planner.prepare(cloud, gripper=GRIPPER)
    keys = jax.random.split(jax.random.key(1), 1)
    batched = protocol.batched(planner)(params, inputs, jax.random.key(1))
    vmapped = jax.jit(jax.vmap(planner.plan, in_axes=(None, 0, 0)))(params, inputs, keys)
    single = jax.jit(planner.plan)(params, jax.tree.map(lambda a: a[0], inputs), keys[0])
    for got in (vmapped.grasps.position, single.grasps.position[None]):
        np.testing.assert_allclose(np.asarray(got), np.asarray(batched.grasps.position),
                                   atol=1e-6)
    run = protocol.batched(planner)
    size = run._cache_size()
    pts2, valid2 = _random_clouds((1,), seed=8)
    bl.pca_plan(params, PointCloud(jnp.asarray(pts2), jnp.zeros_like(jnp.asarray(pts2)),
                                   jnp.asarray(valid2)),
                config=PCA_CFG, gripper=pr2_gripper(max_width=0.12), key=jax.random.key(2))
    assert run._cache_size() == size


def test_pca_angle_jitter_uses_the_key():
    cfg = bl.PCAConfig(num_rotations=8, num_grasps=8, angle_jitter=True)
    pts, valid = _random_clouds((), seed=3)
    cloud = PointCloud(jnp.asarray(pts), jnp.zeros_like(jnp.asarray(pts)), jnp.asarray(valid))
    run = lambda k: bl.pca_plan(bl.PCAParams.default(), cloud, config=cfg, gripper=GRIPPER,
                                key=jax.random.key(k))
    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(np.asarray(a.grasps.quaternion), np.asarray(b.grasps.quaternion))
    assert not np.allclose(np.asarray(a.grasps.quaternion), np.asarray(c.grasps.quaternion))
    # batched() splits the key over the examples (one here)
    key = jax.random.split(jax.random.key(5), 1)[0]
    theta0 = float(jax.random.uniform(key, (), jnp.float32) * (2 * np.pi / 8))
    _check_pca(a, pts, valid, cfg=cfg, theta0=theta0)


def test_pca_box_on_table_closes_across_short_side():
    depth, seg = _box_depth()
    batch = DepthBatch(jnp.asarray(depth), _camera(), None)
    res = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(0), planner="pca",
                             num_grasps=32)
    assert int(res.status) == Status.OK
    best = np.asarray(quat_to_matrix(res.grasps.quaternion[0]))
    assert abs(best[1, 0]) > 0.99  # closing axis x along world y: the box's short side
    assert best[2, 2] < -0.99  # approach straight down
    pos = np.asarray(res.grasps.position[0])
    np.testing.assert_allclose(pos[:2], [0.01, -0.005], atol=0.006)
    assert 0.0 < pos[2] < 0.06
    assert 0.04 < float(res.grasps.width[0]) < 0.055
    np.testing.assert_allclose(np.asarray(res.info["table_normal"]), [0, 0, 1], atol=1e-3)
    assert abs(float(res.info["table_offset"])) < 1e-3
    # with the segmentation the same grasp comes out
    res_seg = bl.plan_from_depth(DepthBatch(jnp.asarray(depth), _camera(), jnp.asarray(seg)),
                                 gripper=GRIPPER, key=jax.random.key(0), num_grasps=32)
    np.testing.assert_allclose(np.asarray(res_seg.grasps.position[0]), pos, atol=2e-3)
    # a segmentation without table pixels: the plane facing the camera through the far point
    no_table = np.where(seg == 0, -1, seg).astype(np.int32)
    res_nt = bl.plan_from_depth(DepthBatch(jnp.asarray(depth), _camera(), jnp.asarray(no_table)),
                                gripper=GRIPPER, key=jax.random.key(0), num_grasps=32)
    np.testing.assert_allclose(np.asarray(res_nt.info["table_normal"]), [0, 0, 1], atol=1e-6)
    assert abs(float(res_nt.info["table_offset"])) < 1e-4
    np.testing.assert_allclose(np.asarray(res_nt.grasps.position[0]), pos, atol=2e-3)


def test_pca_table_collisions_rank_lower():
    depth, _ = _box_depth()
    batch = DepthBatch(jnp.asarray(depth), _camera(), None)
    res = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(0), planner="pca",
                             num_grasps=32)
    clear = np.asarray(res.info["table_clearance"]) >= 0
    valid = np.asarray(res.grasps.valid)
    assert clear[valid].any() and (~clear[valid]).any()
    first_colliding = np.argmax(~clear & valid)
    assert clear[valid][:first_colliding].all() and not clear[valid][first_colliding:].any()
    # images above 4 * max_points pixels gather the object first: same grasps (stride 1 here)
    gathered = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(0), planner="pca",
                                  num_grasps=32, max_points=H * W // 4 - 1)
    assert int(res.info["num_points"]) < H * W // 4 - 1
    np.testing.assert_allclose(np.asarray(gathered.grasps.position),
                               np.asarray(res.grasps.position), atol=1e-6)
    rej = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(0), planner="pca",
                             num_grasps=32, reject_table_collisions=True)
    assert np.all(np.asarray(rej.info["table_clearance"])[np.asarray(rej.grasps.valid)] >= 0)


# ---------------------------------------------------------------------------------------------
# Antipodal


def _check_antipodal(res, depth, key, pose, seg=None):
    want = ref.antipodal_depth(depth, F, F, (W - 1) / 2, (H - 1) / 2, pose, key,
                               config=ANTI_CFG, gripper=GRIPPER, seg=seg)
    got_px = np.asarray(res.info["contact_pixels"])
    lookup = {tuple(p[0]): i for i, p in enumerate(want["pixels"])}
    perm = np.array([lookup[tuple(p[0])] for p in got_px])
    np.testing.assert_array_equal(got_px, want["pixels"][perm])
    valid = np.asarray(res.grasps.valid)
    np.testing.assert_array_equal(valid, want["valid"][perm])
    assert valid.any()
    np.testing.assert_allclose(np.asarray(res.grasps.position)[valid],
                               want["position"][perm][valid], atol=1e-5)
    np.testing.assert_allclose(np.asarray(quat_to_matrix(res.grasps.quaternion))[valid],
                               want["rotation"][perm][valid], atol=1e-5)
    np.testing.assert_allclose(np.asarray(res.grasps.width)[valid], want["width"][perm][valid],
                               atol=1e-5)
    np.testing.assert_allclose(np.asarray(res.grasps.score)[valid], want["score"][perm][valid],
                               atol=1e-4)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_antipodal_depth_matches_reference_for_batch_shapes(shape):
    n = int(np.prod(shape, dtype=int))
    rng = np.random.default_rng(11)
    depths = []
    for _ in range(n):
        centre = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.03)
        half = (rng.uniform(0.02, 0.06), rng.uniform(0.015, 0.03), 0.03)
        depths.append(_box_depth(centre, half)[0])
    depth = np.stack(depths).reshape(*shape, H, W)
    batch = DepthBatch(jnp.asarray(depth), _camera(), None)
    key = jax.random.key(3)
    res = bl.antipodal_plan(bl.AntipodalParams.default(), batch, config=ANTI_CFG,
                            gripper=GRIPPER, key=key)
    assert res.grasps.valid.shape == (*shape, ANTI_CFG.num_grasps)
    keys = list(jax.random.split(key, n))  # batched() splits the key over the examples
    flat = jax.tree.map(lambda a: a.reshape(-1, *a.shape[len(shape):]), res)
    pose = ref.look_down_pose(0.45)
    for i in range(n):
        _check_antipodal(jax.tree.map(lambda a, i=i: a[i], flat), depth.reshape(-1, H, W)[i],
                         keys[i], pose)


def test_antipodal_box_contacts_on_opposite_faces_and_same_key():
    centre, half = (0.01, -0.005, 0.03), (0.055, 0.024, 0.03)
    depth, seg = _box_depth(centre, half)
    batch = DepthBatch(jnp.asarray(depth), _camera(), jnp.asarray(seg))
    res = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(1), planner="antipodal")
    again = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(1),
                               planner="antipodal")
    other = bl.plan_from_depth(batch, gripper=GRIPPER, key=jax.random.key(2),
                               planner="antipodal")
    np.testing.assert_array_equal(np.asarray(res.grasps.position),
                                  np.asarray(again.grasps.position))
    assert not np.array_equal(np.asarray(res.grasps.position), np.asarray(other.grasps.position))
    valid = np.asarray(res.grasps.valid)
    assert int(res.status) == Status.OK and valid.sum() >= 8
    rot = np.asarray(quat_to_matrix(res.grasps.quaternion))[valid]
    pos = np.asarray(res.grasps.position)[valid]
    width = np.asarray(res.grasps.width)[valid]
    np.testing.assert_allclose(rot[:, 2, 2], -1.0, atol=1e-5)  # top-down approach
    # across the 4.8 cm side (the 11 cm one does not fit the stroke), within the friction cone
    across_y = np.abs(rot[:, 1, 0])
    assert np.all(across_y > math.cos(math.atan(0.5))) and np.mean(across_y > 0.99) > 0.5
    contacts = np.concatenate([pos - rot[:, :, 0] * width[:, None] / 2,
                               pos + rot[:, :, 0] * width[:, None] / 2])
    np.testing.assert_allclose(np.abs(contacts[:, 1] - centre[1]), half[1], atol=0.006)
    assert np.all(np.abs(pos[:, 0] - centre[0]) < half[0])
    assert np.all((pos[:, 2] > 0.03) & (pos[:, 2] < 0.06))


def test_antipodal_cloud_matches_reference_and_finds_opposite_faces():
    centre, half = np.array([0.0, 0.02, 0.04]), np.array([0.05, 0.03, 0.04])
    pts, nrm = ref.box_surface_cloud(centre, half, spacing=0.01)
    valid = np.ones(len(pts), bool)
    valid[::7] = False
    cfg = bl.AntipodalConfig(num_grasps=6, samples_per_grasp=1, line_radius=0.006)
    key = jax.random.key(4)
    cloud = PointCloud(jnp.asarray(pts), jnp.asarray(nrm), jnp.asarray(valid))
    res = bl.antipodal_plan(bl.AntipodalParams.default(), cloud, config=cfg, gripper=GRIPPER,
                            key=key)
    want = ref.antipodal_cloud(pts, nrm, valid, jax.random.split(key, 1)[0], config=cfg,
                               gripper=GRIPPER)  # batched() splits the key over examples
    got_pairs = np.asarray(res.info["contact_indices"])
    lookup = {int(p[0]): i for i, p in enumerate(want["pair"])}
    perm = np.array([lookup[int(p[0])] for p in got_pairs])
    v = np.asarray(res.grasps.valid)
    np.testing.assert_array_equal(v, want["valid"][perm])
    assert v.sum() >= 2
    np.testing.assert_array_equal(got_pairs[v], want["pair"][perm][v])
    np.testing.assert_allclose(np.asarray(res.grasps.position)[v], want["position"][perm][v],
                               atol=1e-5)
    np.testing.assert_allclose(np.asarray(quat_to_matrix(res.grasps.quaternion))[v],
                               want["rotation"][perm][v], atol=1e-4)
    # the pairs lie on opposite faces: normals opposite, width = a box dimension
    n1, n2 = nrm[got_pairs[v, 0]], nrm[got_pairs[v, 1]]
    np.testing.assert_allclose(np.sum(n1 * n2, -1), -1.0, atol=1e-6)
    dims = 2 * half
    assert np.all(np.min(np.abs(np.asarray(res.grasps.width)[v][:, None] - dims[None]), 1) < 0.01)


def test_antipodal_under_vmap_and_no_recompilation():
    depth, _ = _box_depth()
    batch = DepthBatch(jnp.asarray(np.roll(depth, 3, axis=1))[None], _camera(), None)
    keys = jax.random.split(jax.random.key(0), 1)
    params = bl.AntipodalParams.default()
    planner = bl.make_antipodal(ANTI_CFG)
    inputs = planner.prepare(batch, gripper=GRIPPER)
    assert inputs.batch_shape == (1,)
    vm = jax.jit(jax.vmap(planner.plan, in_axes=(None, 0, 0)))(params, inputs, keys)
    one = jax.jit(planner.plan)(params, jax.tree.map(lambda a: a[0], inputs), keys[0])
    batched = protocol.batched(planner)(params, inputs, jax.random.key(0))
    for got in (vm.grasps.position, one.grasps.position[None]):
        np.testing.assert_allclose(np.asarray(got), np.asarray(batched.grasps.position),
                                   atol=1e-6)
    run = protocol.batched(planner)
    size = run._cache_size()
    bl.antipodal_plan(params, DepthBatch(batch.depth + 0.001, batch.camera, None),
                      config=ANTI_CFG, gripper=GRIPPER, key=keys[0])
    assert run._cache_size() == size


def test_depth_holes_never_become_valid_grasps():
    depth, seg = _box_depth()
    holes = depth.copy()
    rng = np.random.default_rng(0)
    holes[rng.uniform(size=depth.shape) < 0.15] = 0.0
    holes[rng.uniform(size=depth.shape) < 0.05] = np.nan
    all_holes = np.full_like(depth, np.nan)
    # same shapes and options as the box tests above (no recompilation)
    runs = [("pca", dict(num_grasps=32), None), ("antipodal", {}, jnp.asarray(seg))]
    for planner, kw, s in runs:
        res = bl.plan_from_depth(DepthBatch(jnp.asarray(holes), _camera(), s), gripper=GRIPPER,
                                 key=jax.random.key(0), planner=planner, **kw)
        g = res.grasps
        v = np.asarray(g.valid)
        assert v.any()
        assert np.all(np.isfinite(np.asarray(g.position)[v]))
        assert np.all(np.isfinite(np.asarray(g.width)[v]))
        res = bl.plan_from_depth(DepthBatch(jnp.asarray(all_holes), _camera(), s),
                                 gripper=GRIPPER, key=jax.random.key(0), planner=planner, **kw)
        assert int(res.status) == Status.BAD_INPUT
        assert int(res.reason) == Reason.EMPTY_DEPTH
        assert not np.asarray(res.grasps.valid).any()


# ---------------------------------------------------------------------------------------------
# Input validation


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(nan_rows=st.lists(st.integers(0, N_POINTS - 1), min_size=1, max_size=5),
       drop=st.floats(0.0, 1.0))
def test_pca_nan_points_and_empty_clouds_give_a_status(nan_rows, drop):
    pts, valid = _random_clouds((), seed=1)
    pts = np.nan_to_num(pts)
    valid = valid.copy()
    n_keep = int(round((1 - drop) * N_POINTS))
    valid[n_keep:] = False
    bad = pts.copy()
    bad[nan_rows] = np.nan
    res = bl.pca_plan(bl.PCAParams.default(), PointCloud(
        jnp.asarray(bad), jnp.zeros_like(jnp.asarray(bad)), jnp.asarray(valid)),
        config=PCA_CFG, gripper=GRIPPER, key=jax.random.key(0))
    nan_valid = valid[nan_rows].any()
    count = valid.sum()
    if nan_valid:
        assert int(res.status) == Status.BAD_INPUT
        assert not np.asarray(res.grasps.valid).any()
    elif count < PCA_CFG.min_points:
        assert int(res.status) == Status.NO_GRASP_FOUND
    assert np.all(np.isfinite(np.asarray(res.grasps.position)[np.asarray(res.grasps.valid)]))


@settings(max_examples=20, deadline=None)
@given(case=st.sampled_from(["1d", "size", "negative", "inf", "int", "seg_shape", "gripper",
                             "planner", "option", "num_grasps", "focal"]))
def test_plan_from_depth_rejects_bad_input(case):
    depth, seg = _box_depth()
    cam = _camera()
    kwargs = dict(gripper=GRIPPER, key=jax.random.key(0))
    d, s = depth, None
    if case == "1d":
        d = depth[0]
    elif case == "size":
        d = depth[:, :-1]
    elif case == "negative":
        d = depth.copy()
        d[3, 4] = -0.1
    elif case == "inf":
        d = depth.copy()
        d[3, 4] = np.inf
    elif case == "int":
        d = (depth * 1000).astype(np.int32)
    elif case == "seg_shape":
        s = seg[:-1]
    elif case == "gripper":
        kwargs["gripper"] = vacuum_cup()
    elif case == "planner":
        kwargs["planner"] = "nope"
    elif case == "option":
        kwargs["bogus_option"] = 1
    elif case == "num_grasps":
        kwargs["num_grasps"] = 0
    elif case == "focal":
        cam = cam.replace(fx=jnp.asarray(-1.0))
    # Under the test suite's jaxtyping hook, DepthBatch's own shape check may reject a bad
    # depth or segmentation first (a TypeError naming the field); either way the argument
    # is named.
    with pytest.raises((ValueError, TypeError)) as info:
        batch = DepthBatch(jnp.asarray(d) if d.ndim else d, cam,
                           None if s is None else jnp.asarray(s))
        bl.plan_from_depth(batch, **kwargs)
    names = {"1d": "depth", "size": "depth", "negative": "depth", "inf": "depth", "int": "depth",
             "seg_shape": "segmentation", "gripper": "gripper", "planner": "planner",
             "option": "bogus_option", "num_grasps": "num_grasps", "focal": "fx"}
    assert names[case] in str(info.value)


def test_configs_validate_and_yaml_defaults_match():
    import yaml

    from jaxgrasp.grippers import config_dir

    with pytest.raises(ValueError, match="num_grasps"):
        bl.PCAConfig(num_rotations=8, num_grasps=9)
    with pytest.raises(ValueError, match="friction_coef"):
        bl.AntipodalConfig(friction_coef=0.0)
    for name, cls in (("pca", bl.PCAConfig), ("antipodal", bl.AntipodalConfig)):
        data = yaml.safe_load((config_dir() / "planners" / f"{name}.yaml").read_text())
        assert cls(**data["config"]) == cls()
    assert math.isclose(bl.AntipodalConfig().cone_half_angle, math.atan(0.5))


# ---------------------------------------------------------------------------------------------
# The planner protocol: registry path, no recompiles, a gripper batch axis


class _CompileCounter:
    """Counts XLA backend compiles (jax.monitoring's backend-compile duration event)."""

    EVENT = "/jax/core/compile/backend_compile_duration"

    def __init__(self):
        self.count = 0
        jax.monitoring.register_event_duration_secs_listener(self._listen)

    def _listen(self, event, duration, **kwargs):
        if event == self.EVENT:
            self.count += 1


_COUNTER = _CompileCounter()


def test_compile_counter_counts_a_recompile():
    f = jax.jit(lambda x: x * 2 + 1)
    a, b = np.zeros(3, np.float32), np.zeros(4, np.float32)
    before = _COUNTER.count
    f(a)
    f(a + 1)
    assert _COUNTER.count - before == 1
    f(b)  # a new shape compiles again
    assert _COUNTER.count - before == 2


@pytest.mark.parametrize("name", bl.PLANNERS)
def test_no_recompile_for_camera_distance_gripper_or_same_shaped_batch(name):
    """Four camera distances, three parallel-jaw grippers, a second same-shaped batch: one
    compile in all (through protocol.plan_from_depth, the registry's path)."""
    assert name in protocol.REGISTRY
    grippers = [GRIPPER, pr2_gripper(max_width=0.06), pr2_gripper(max_width=0.12,
                                                                  finger_depth=0.05)]
    box = ((0.01, -0.005, 0.03), (0.05, 0.024, 0.03))

    def batch_at(distance):
        pose = ref.look_down_pose(distance)
        depth, _ = ref.render_boxes(pose, F, F, (W - 1) / 2, (H - 1) / 2, H, W, [box])
        return DepthBatch(jnp.asarray(depth), _camera(pose), None)

    batches = [batch_at(d) for d in (0.40, 0.45, 0.50, 0.60)]  # made before counting
    two = DepthBatch(np.stack([np.asarray(batches[0].depth), np.asarray(batches[2].depth)]),
                     _camera(), None)
    two_again = DepthBatch(np.asarray(two.depth)[::-1].copy(), _camera(), None)
    keys = [jax.random.key(i) for i in range(3)]
    first = protocol.plan_from_depth(name, batches[1], gripper=GRIPPER, key=keys[0],
                                     num_grasps=8)
    assert int(first.status) == Status.OK
    before = _COUNTER.count
    results = [protocol.plan_from_depth(name, b, gripper=g, key=keys[1], num_grasps=8)
               for b in batches for g in grippers]
    assert _COUNTER.count == before  # 4 distances x 3 grippers: no compile
    protocol.plan_from_depth(name, two, gripper=GRIPPER, key=keys[0], num_grasps=8)
    mid = _COUNTER.count
    protocol.plan_from_depth(name, two_again, gripper=grippers[1], key=keys[2], num_grasps=8)
    assert _COUNTER.count == mid  # a second same-shaped batch: no compile
    assert any(int(r.status) == Status.OK for r in results)
    # the narrow gripper's grasps fit its stroke
    for r, g in zip(results, grippers * 4, strict=True):
        w = np.asarray(r.grasps.width)[np.asarray(r.grasps.valid)]
        assert np.all(w + 0.02 <= g.max_width + 1e-6)


@pytest.mark.parametrize("name", bl.PLANNERS)
def test_a_gripper_axis_matches_one_call_per_gripper(name):
    depth, _ = _box_depth()
    batch = DepthBatch(jnp.asarray(depth), _camera(), None)
    grippers = [GRIPPER, pr2_gripper(max_width=0.06)]
    both = bl.plan_from_depth(batch, gripper=grippers, key=jax.random.key(3), planner=name,
                              num_grasps=8)
    assert both.grasps.valid.shape == (2, 8)
    keys = jax.random.split(jax.random.key(3), 2)
    entry = protocol.get_planner(name)
    planner = entry.make(entry.default_config(8))
    for i, g in enumerate(grippers):
        one = jax.jit(planner.plan)(planner.init_params(), planner.prepare(batch, gripper=g),
                                    keys[i])
        np.testing.assert_allclose(np.asarray(both.grasps.position[i]),
                                   np.asarray(one.grasps.position), atol=1e-5)
        np.testing.assert_array_equal(np.asarray(both.grasps.valid[i]),
                                      np.asarray(one.grasps.valid))


def test_pose_unknown_plans_in_the_support_frame_and_answers_in_the_camera_frame():
    depth, _ = _box_depth()
    pose = ref.look_down_pose(0.45)
    known = protocol.plan_from_depth("pca", DepthBatch(jnp.asarray(depth), _camera(), None),
                                     gripper=GRIPPER, key=jax.random.key(0), num_grasps=8)
    cam = Camera.create(fx=F, fy=F, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W)
    assert not cam.pose_known
    unknown = protocol.plan_from_depth("pca", DepthBatch(jnp.asarray(depth), cam, None),
                                       gripper=GRIPPER, key=jax.random.key(0), num_grasps=8)
    assert int(unknown.status) == Status.OK and bool(unknown.info["support_plane_found"])
    # the best grasp, taken to the world with the true pose, is the known-pose best grasp
    pos_world = pose[:3, :3] @ np.asarray(unknown.grasps.position[0]) + pose[:3, 3]
    np.testing.assert_allclose(pos_world, np.asarray(known.grasps.position[0]), atol=3e-3)
    flat = np.zeros_like(depth)  # nothing seen: EMPTY_DEPTH kept over NO_SUPPORT_PLANE
    res = protocol.plan_from_depth("pca", DepthBatch(jnp.asarray(flat), cam, None),
                                   gripper=GRIPPER, key=jax.random.key(0), num_grasps=8)
    assert int(res.status) == Status.BAD_INPUT and int(res.reason) == Reason.EMPTY_DEPTH
