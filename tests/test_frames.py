"""Camera frames: the one support-plane RANSAC, the planning frame without a pose, poses.

Scenes are rendered by MuJoCo's own OpenGL renderer (``mujoco.Renderer`` with depth
rendering, EGL), and the OpenCV camera pose is read back from MuJoCo's camera (-z forward,
+y up) independently of jaxgrasp's scene code.
"""

from __future__ import annotations

import json
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import reference_plane as ref

from jaxgrasp import io
from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.perception import (
    estimate_support_frame,
    fit_plane,
    invert_pose,
    ransac_samples,
    transform_grasps,
)
from jaxgrasp.perception.plane import score_stride
from jaxgrasp.planners import plan_from_depth
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.scene.build import build_model
from jaxgrasp.scene.sampler import sample_scene
from jaxgrasp.scene.spec import CameraSpec
from jaxgrasp.types import Camera, DepthBatch, Grasps, Reason, Status

os.environ.setdefault("MUJOCO_GL", "egl")
H, W = 240, 320
TABLE_Z = 0.0


# ---------------------------------------------------------------------------------------------
# The plane fit against its NumPy reference


def _plane_cloud(rng, normal, offset, n_plane=300, n_out=120):
    """Points on a plane (1 mm noise) plus clutter above it, and a valid mask."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [0.3, 0.1, 0.9])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ab = rng.uniform(-0.3, 0.3, (n_plane, 2))
    plane = offset * normal + ab[:, :1] * u + ab[:, 1:] * v
    plane += 0.001 * rng.normal(size=plane.shape) * normal
    clutter = offset * normal + rng.uniform(0.02, 0.1, (n_out, 1)) * normal \
        + rng.uniform(-0.1, 0.1, (n_out, 2)) @ np.stack([u, v])
    pts = np.concatenate([plane, clutter]).astype(np.float32)
    valid = rng.uniform(size=len(pts)) > 0.1
    return pts, valid


@pytest.mark.parametrize("refine", [1, 2])
def test_fit_plane_matches_reference_under_jit(refine):
    rng = np.random.default_rng(refine)
    pts, valid = _plane_cloud(rng, [0.1, -0.2, 1.0], 0.4)
    pts[~valid] = np.nan
    key = jax.random.key(7)
    fit = jax.jit(lambda k, p, v: fit_plane(k, p, v, num_iterations=24, inlier_threshold=0.005,
                                            refine_iterations=refine,
                                            viewpoint=jnp.zeros(3),
                                            min_inlier_fraction=0.3))
    plane, inliers = fit(key, jnp.asarray(pts), jnp.asarray(valid))
    triples = np.asarray(ransac_samples(key, jnp.asarray(valid), iterations=24))
    n, h, inl, frac, found = ref.fit_plane(pts, valid, triples, inlier_threshold=0.005,
                                           refine_iterations=refine, viewpoint=np.zeros(3),
                                           min_inlier_fraction=0.3)
    np.testing.assert_allclose(np.asarray(plane.normal), n, atol=1e-4)
    assert float(plane.offset) == pytest.approx(h, abs=1e-4)
    assert abs(int(np.asarray(inliers).sum()) - int(inl.sum())) <= 1
    assert float(plane.inlier_fraction) == pytest.approx(frac, abs=2e-3)
    assert bool(plane.found) and bool(found)
    # the normal points to the viewpoint's side (the origin, below this plane): offset < 0
    assert float(plane.offset) < 0
    true = -np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    assert float(np.dot(np.asarray(plane.normal), true)) > 0.999


@pytest.mark.parametrize("score_points", [140, 60])
def test_strided_scoring_matches_reference_under_jit_and_vmap(score_points):
    """``score_points``: the hypotheses are scored on a fixed stride (3 and 7 of 420 points
    here), the winner refitted on every point, as in the NumPy reference."""
    rng = np.random.default_rng(5)
    clouds = [_plane_cloud(rng, nrm, off) for nrm, off in
              (([0.1, -0.2, 1.0], 0.4), ([0.3, 0, 1.0], 0.5), ([0, 0.2, -1.0], 0.6))]
    pts = np.stack([c[0] for c in clouds])
    valid = np.stack([c[1] for c in clouds])
    pts[~valid] = np.nan
    keys = jax.random.split(jax.random.key(11), 3)
    stride = score_stride(pts.shape[1], score_points)
    assert stride == -(-420 // score_points) > 1

    def one(k, p, v):
        return fit_plane(k, p, v, num_iterations=24, inlier_threshold=0.005,
                         viewpoint=jnp.zeros(3), min_inlier_fraction=0.3,
                         score_points=score_points)

    batched, batched_inl = jax.jit(jax.vmap(one))(keys, jnp.asarray(pts), jnp.asarray(valid))
    for i in range(3):
        single, single_inl = jax.jit(one)(keys[i], jnp.asarray(pts[i]), jnp.asarray(valid[i]))
        np.testing.assert_allclose(np.asarray(batched.normal[i]), np.asarray(single.normal),
                                   atol=1e-5)
        np.testing.assert_array_equal(np.asarray(batched_inl[i]), np.asarray(single_inl))
        triples = np.asarray(ransac_samples(keys[i], jnp.asarray(valid[i]), iterations=24))
        n, h, inl, frac, found = ref.fit_plane(pts[i], valid[i], triples,
                                               inlier_threshold=0.005, refine_iterations=2,
                                               viewpoint=np.zeros(3), min_inlier_fraction=0.3,
                                               score_stride=stride)
        np.testing.assert_allclose(np.asarray(single.normal), n, atol=1e-4)
        assert float(single.offset) == pytest.approx(h, abs=1e-4)
        assert abs(int(np.asarray(single_inl).sum()) - int(inl.sum())) <= 1
        assert bool(single.found) and found
        # on a clean plane the strided scoring ends at the plane of the full scoring
        full, _ = jax.jit(lambda k, p, v: fit_plane(
            k, p, v, num_iterations=24, inlier_threshold=0.005, viewpoint=jnp.zeros(3)))(
            keys[i], jnp.asarray(pts[i]), jnp.asarray(valid[i]))
        np.testing.assert_allclose(np.asarray(single.normal), np.asarray(full.normal),
                                   atol=1e-4)
    with pytest.raises(ValueError, match="score_points"):
        score_stride(420, 0)


def test_fit_plane_vmap_equals_loop_and_rejects_clutter():
    rng = np.random.default_rng(3)
    clouds = [_plane_cloud(rng, nrm, off) for nrm, off in
              (([0, 0, 1.0], 0.7), ([0.3, 0, 1.0], 0.5), ([0, 0.2, -1.0], 0.6))]
    noise = rng.uniform(-0.5, 0.5, (420, 3)).astype(np.float32)
    pts = jnp.asarray(np.stack([c[0] for c in clouds] + [noise]))
    valid = jnp.asarray(np.stack([c[1] for c in clouds] + [np.ones(420, bool)]))
    keys = jax.random.split(jax.random.key(0), 4)

    def one(k, p, v):
        return fit_plane(k, p, v, num_iterations=32, inlier_threshold=0.005,
                         up_hint=jnp.array([0.0, 0.0, 1.0]), min_inlier_fraction=0.3)

    batched, batched_inl = jax.jit(jax.vmap(one))(keys, pts, valid)
    for i in range(4):
        single, single_inl = jax.jit(one)(keys[i], pts[i], valid[i])
        np.testing.assert_allclose(np.asarray(batched.normal[i]), np.asarray(single.normal),
                                   atol=1e-5)
        np.testing.assert_array_equal(np.asarray(batched_inl[i]), np.asarray(single_inl))
        triples = np.asarray(ransac_samples(keys[i], valid[i], iterations=32))
        n, h, _, _, found = ref.fit_plane(np.asarray(pts[i]), np.asarray(valid[i]), triples,
                                          inlier_threshold=0.005, refine_iterations=2,
                                          min_inlier_fraction=0.3)
        np.testing.assert_allclose(np.asarray(single.normal), n, atol=1e-4)
        assert bool(single.found) == found
    assert np.asarray(batched.found).tolist() == [True, True, True, False]
    assert np.all(np.asarray(batched.normal)[:, 2] > 0)  # up_hint +z


# ---------------------------------------------------------------------------------------------
# Rendered scenes (MuJoCo's own renderer)


def _render(scene):
    """Depth from mujoco.Renderer and the OpenCV pose of MuJoCo's camera, read from MuJoCo."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, height=H, width=W)
    try:
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="depth_camera")
        depth = renderer.render().astype(np.float32)
    finally:
        renderer.close()
    depth[depth >= 0.999 * model.vis.map.zfar * model.stat.extent] = 0.0
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "depth_camera")
    r_mj = data.cam_xmat[cam_id].reshape(3, 3)
    pose = np.eye(4)
    pose[:3, :3] = r_mj @ np.diag([1.0, -1.0, -1.0])  # MuJoCo (-z forward, +y up) -> OpenCV
    pose[:3, 3] = data.cam_xpos[cam_id]
    f = 0.5 * H / np.tan(np.deg2rad(model.cam_fovy[cam_id]) / 2)
    intrinsics = dict(fx=f, fy=f, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W)
    return depth, pose, intrinsics


def _object_points(depth, pose, intrinsics):
    """World points of the rendered object (more than 5 mm above the table)."""
    cam = Camera.create(world_from_camera=pose, **intrinsics)
    v, u = np.nonzero(depth > 0)
    d = depth[v, u]
    pc = np.stack([(u - float(cam.cx)) * d / float(cam.fx), (v - float(cam.cy)) * d /
                   float(cam.fy), d], -1)
    pw = pc @ pose[:3, :3].T + pose[:3, 3]
    return pw[pw[:, 2] > TABLE_Z + 0.005]


CAMERAS = {
    "near": CameraSpec(height=H, width=W, fovy=45.0, pos=(0.08, -0.42, 0.48)),
    "far": CameraSpec(height=H, width=W, fovy=30.0, pos=(-0.25, -0.75, 0.9)),  # 1.2 m
    "top": CameraSpec(height=H, width=W, fovy=45.0, pos=(0.0, 0.0, 0.55), up=(0.0, 1.0, 0.0)),
}


class _Scenes:
    """Renders (view, family) scenes on first use: one object of the family on the table."""

    def __init__(self):
        self._cache = {}

    def __getitem__(self, item):
        view, family = item if isinstance(item, tuple) else (item, "box")
        if (view, family) not in self._cache:
            scene = sample_scene(jax.random.key(5), layout="single", families=[family],
                                 camera=CAMERAS[view])
            depth, pose, intrinsics = _render(scene)
            self._cache[view, family] = dict(depth=depth, pose=pose, intrinsics=intrinsics,
                                             object=_object_points(depth, pose, intrinsics))
        return self._cache[view, family]


@pytest.fixture(scope="session")
def rendered():
    """Scenes seen by the cameras of CAMERAS (the far one 1.2 m from the table centre)."""
    scenes = _Scenes()
    assert np.linalg.norm(scenes["far"]["pose"][:3, 3]) == pytest.approx(1.2, abs=0.02)
    return scenes


@pytest.fixture(scope="session")
def library(rendered):
    """A one-entry template library: a top-down demonstration on the rendered box."""
    r = rendered["near"]
    obj = r["object"]
    hand = np.eye(4)
    hand[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach down, close along world x
    top = obj[:, 2].max()
    hand[:3, 3] = [*np.median(obj[:, :2], 0), top - 0.015]
    lib = tl.new_library(pr2_gripper())
    return tl.add_demonstration(lib, obj, r["pose"][:3, 3], hand, [0.08],
                                table=(np.array([0.0, 0.0, 1.0]), TABLE_Z))


PLANNER_OPTIONS = {
    "planar_slices": {},
    "pca": {},
    "antipodal": {},
    "templates": dict(max_facets=6, num_rotations=4, num_object_points=128, max_objects=1),
    "quadtree": {},
}
OBLIQUE = ["planar_slices", "pca", "antipodal", "templates"]
# the object each planner is tested on per view: one it finds grasps on with the true pose
# (at 320x240 antipodal finds none on the box, planar_slices none on the box 1.2 m away)
FAMILY = {("antipodal", "near"): "cube", ("antipodal", "far"): "cube",
          ("planar_slices", "far"): "cylinder"}


def _plan(name, depth, camera, library):
    opts = dict(PLANNER_OPTIONS[name])
    if name == "templates":
        opts["library"] = library
    batch = DepthBatch(depth=jnp.asarray(depth), camera=camera)
    return plan_from_depth(name, batch, gripper=pr2_gripper(), key=jax.random.key(0),
                           num_grasps=8, **opts)


def _world_grasps(result, pose_for_camera_frame):
    """Positions and approach axes in the world frame of the top (up to 3) valid grasps."""
    valid = np.asarray(result.grasps.valid)
    assert valid.any(), f"no valid grasp (status {int(result.status)})"
    idx = np.flatnonzero(valid)[:3]
    pos = np.asarray(result.grasps.position)[idx]
    rot = np.asarray(quat_to_matrix(result.grasps.quaternion))[idx]
    if pose_for_camera_frame is not None:
        p = pose_for_camera_frame
        pos = pos @ p[:3, :3].T + p[:3, 3]
        rot = p[:3, :3] @ rot
    return pos, rot[:, :, 2]


def _assert_from_above_on_object(pos, approach, obj, *, side_grasps=False):
    """Never from below the table; one of the top three from above (PCA and antipodal also
    plan horizontal side grasps: for them none may come from below)."""
    assert np.all(approach[:, 2] < 0.05), f"approach from below: {approach.round(2)}"
    if not side_grasps:
        assert np.min(approach[:, 2]) < -0.3, f"no approach from above: {approach.round(2)}"
    gap = np.min(np.linalg.norm(pos[:, None, :] - obj[None, :, :], axis=-1), axis=1)
    assert np.all(gap < 0.04), f"grasps {gap.round(3)} m from the object"
    assert np.all(pos[:, 2] > TABLE_Z - 0.005)


CASES = [(p, v) for v in ("near", "far") for p in OBLIQUE] + [("quadtree", "top")]


@pytest.mark.parametrize("name,view", CASES)
def test_intrinsics_only_plans_from_above_in_the_camera_frame(rendered, library, name, view):
    r = rendered[view, FAMILY.get((name, view), "box")]
    result = _plan(name, r["depth"], Camera.create(**r["intrinsics"]), library)
    assert int(result.status) == Status.OK
    assert int(result.reason) == Reason.NONE
    pos, approach = _world_grasps(result, r["pose"])  # camera frame -> world by the true pose
    _assert_from_above_on_object(pos, approach, r["object"],
                                 side_grasps=name in ("pca", "antipodal"))
    # the estimated support plane is the table: its normal is the world's +z in the camera frame
    normal = np.asarray(result.info["support_plane_normal"])
    assert float(normal @ r["pose"][2, :3]) > 0.995


@pytest.mark.parametrize("name,view", [("planar_slices", "near"), ("pca", "far"),
                                       ("templates", "near"), ("quadtree", "top")])
def test_with_pose_grasps_are_in_the_world_frame(rendered, library, name, view):
    r = rendered[view]
    result = _plan(name, r["depth"], Camera.create(world_from_camera=r["pose"],
                                                   **r["intrinsics"]), library)
    assert int(result.status) == Status.OK
    info = result.info or {}
    if "support_plane_normal" in info:  # one compile for both cases: no plane was looked for
        np.testing.assert_allclose(np.asarray(info["support_plane_normal"]), 0.0)
        np.testing.assert_allclose(np.asarray(info["world_from_camera"]), r["pose"], atol=1e-5)
    pos, approach = _world_grasps(result, None)
    _assert_from_above_on_object(pos, approach, r["object"], side_grasps=name == "pca")


def test_estimated_frame_is_gravity_aligned(rendered):
    r = rendered["far"]
    depth = jnp.asarray(np.stack([rendered[v]["depth"] for v in ("near", "far")]))
    cam = Camera.create(**r["intrinsics"])
    frame = estimate_support_frame(jax.random.key(1), depth, cam)
    assert frame.world_from_camera.shape == (2, 4, 4)
    pose = np.asarray(frame.world_from_camera[1])
    rot = pose[:3, :3]
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-5)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-5)
    # the estimated world z (camera frame) is the true world z; the camera is 0.9 m above it
    np.testing.assert_allclose(rot[2], r["pose"][2, :3], atol=0.01)
    assert pose[2, 3] == pytest.approx(r["pose"][2, 3] - TABLE_Z, abs=0.01)
    # x is the image right axis projected onto the plane: no component along camera -x
    assert rot[0, 0] > 0
    single = estimate_support_frame(jax.random.key(1), depth[1], cam)
    assert bool(single.plane.found)


@pytest.fixture(scope="session")
def no_plane_depths(rendered):
    """A random depth field and a sphere filling the image (no support plane)."""
    rng = np.random.default_rng(0)
    field = rng.uniform(0.4, 1.2, (H, W)).astype(np.float32)
    intr = rendered["near"]["intrinsics"]
    v, u = np.mgrid[:H, :W]
    x = (u - intr["cx"]) / intr["fx"]
    y = (v - intr["cy"]) / intr["fy"]
    # ray (x, y, 1) t hits the sphere of radius 0.5 centred 0.8 m ahead
    a = x * x + y * y + 1.0
    b = -2.0 * 0.8
    c = 0.8 ** 2 - 0.5 ** 2
    disc = b * b - 4 * a * c
    sphere = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
    assert (sphere > 0).mean() == 1.0
    return {"field": field, "sphere": sphere.astype(np.float32)}


@pytest.mark.parametrize("name", OBLIQUE + ["quadtree"])
@pytest.mark.parametrize("kind", ["field", "sphere"])
def test_no_plane_is_bad_input_for_every_planner(rendered, library, no_plane_depths, name, kind):
    r = rendered["near"]
    result = _plan(name, no_plane_depths[kind], Camera.create(**r["intrinsics"]), library)
    assert int(result.status) == Status.BAD_INPUT
    assert int(result.reason) == Reason.NO_SUPPORT_PLANE
    assert not np.asarray(result.grasps.valid).any()
    assert not bool(result.info["support_plane_found"])


def test_transform_grasps_round_trip_and_batched():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(2, 5, 4)).astype(np.float32)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    g = Grasps(position=jnp.asarray(rng.normal(size=(2, 5, 3)), jnp.float32),
               quaternion=jnp.asarray(q), width=jnp.ones((2, 5)), score=jnp.zeros((2, 5)),
               valid=jnp.ones((2, 5), bool))
    pose = np.stack([np.eye(4)] * 2)
    angle = 0.7
    pose[1, :3, :3] = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                       [0, 0, 1]]
    pose[:, :3, 3] = [[0.1, 0.2, 0.3], [-0.4, 0.0, 1.0]]
    pose = jnp.asarray(pose, jnp.float32)
    moved = jax.jit(transform_grasps)(g, pose)
    rot = np.asarray(quat_to_matrix(moved.quaternion))
    want = np.asarray(pose[:, None, :3, :3]) @ np.asarray(quat_to_matrix(g.quaternion))
    np.testing.assert_allclose(rot, want, atol=1e-5)
    np.testing.assert_allclose(np.asarray(moved.position[1, 0]),
                               np.asarray(pose[1, :3, :3]) @ np.asarray(g.position[1, 0])
                               + np.asarray(pose[1, :3, 3]), atol=1e-5)
    back = transform_grasps(moved, invert_pose(pose))
    np.testing.assert_allclose(np.asarray(back.position), np.asarray(g.position), atol=1e-5)


# ---------------------------------------------------------------------------------------------
# Poses that are not rigid


BAD_POSES = {
    "scaled": np.diag([2.0, 2.0, 2.0, 1.0]),
    "reflection": np.diag([1.0, -1.0, 1.0, 1.0]),
    "sheared": np.array([[1, 0.2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
    "bottom_row": np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0.5, 1.0]]),
    "non_finite": np.where(np.eye(4) > 0, np.eye(4), np.nan),
}


@pytest.mark.parametrize("kind", sorted(BAD_POSES))
def test_non_rigid_poses_are_rejected_everywhere(tmp_path, kind):
    pose = BAD_POSES[kind]
    intr = dict(fx=100.0, fy=100.0, cx=15.5, cy=11.5, height=24, width=32)
    with pytest.raises(ValueError, match="world_from_camera"):
        Camera.create(world_from_camera=pose, **intr)
    cam = Camera.create(world_from_camera=np.eye(4), **intr)
    with pytest.raises(ValueError, match="world_from_camera"):
        io.make_depth_batch(np.ones((24, 32), np.float32),
                            cam.replace(world_from_camera=jnp.asarray(pose, jnp.float32)))
    path = tmp_path / "pose.json"
    path.write_text(json.dumps(np.where(np.isfinite(pose), pose, 0.0).tolist()
                               if kind != "non_finite" else [[1, 0, 0, 0]] * 3 + [["x"] * 4]))
    with pytest.raises(ValueError, match="pose.json"):
        io.read_camera_pose(path)


def test_cli_plan_records_the_frame(rendered, tmp_path):
    from jaxgrasp.cli import main

    r = rendered["near"]
    np.save(tmp_path / "depth.npy", r["depth"])
    (tmp_path / "cam.json").write_text(json.dumps(r["intrinsics"]))
    (tmp_path / "pose.yaml").write_text(json.dumps({"world_from_camera": r["pose"].tolist()}))
    base = ["plan", "--depth", str(tmp_path / "depth.npy"), "--intrinsics",
            str(tmp_path / "cam.json"), "--planner", "pca", "--num-grasps", "4"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--camera-pose", str(tmp_path / "pose.yaml"),
                 "--out", str(tmp_path / "b")]) == 0
    cam_grasps, cam_frame = io.read_grasps_json(tmp_path / "a" / "grasps.json", with_frame=True)
    world_grasps, world_frame = io.read_grasps_json(tmp_path / "b" / "grasps.json",
                                                    with_frame=True)
    assert cam_frame.frame == "camera" and world_frame.frame == "world"
    np.testing.assert_allclose(world_frame.world_from_camera, r["pose"], atol=1e-6)
    # the estimated pose is the camera's pose in the support-plane frame: height above table
    assert cam_frame.world_from_camera[2, 3] == pytest.approx(r["pose"][2, 3], abs=0.01)
    mapped = transform_grasps(cam_grasps, jnp.asarray(r["pose"], jnp.float32))
    ok = np.asarray(cam_grasps.valid)
    assert ok.any()
    np.testing.assert_allclose(np.asarray(mapped.position)[ok],
                               np.asarray(world_grasps.position)[ok], atol=0.01)
