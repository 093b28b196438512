"""jaxgrasp.io: depth and intrinsics files, grasps JSON, GraspNet arrays."""

import json
import os

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxgrasp import io
from jaxgrasp.geometry import grasp_frame, matrix_to_quat, quat_to_matrix
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.types import Camera, Grasps


def _camera(**kw):
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    pose[:3, 3] = [0.1, -0.2, 0.6]
    args = dict(fx=300.0, fy=310.0, cx=79.5, cy=59.5, height=120, width=160,
                world_from_camera=pose)
    args.update(kw)
    return Camera.create(**args)


def _random_grasps(shape, seed=0, fingers=False):
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=(*shape, 4))  # NumPy: no eager JAX compilation per shape
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    quat *= np.where(quat[..., :1] < 0, -1.0, 1.0)
    return Grasps(
        position=jnp.asarray(rng.normal(size=(*shape, 3)) * 0.1, jnp.float32),
        quaternion=jnp.asarray(quat, jnp.float32),
        width=jnp.asarray(rng.uniform(0.01, 0.08, shape), jnp.float32),
        score=jnp.asarray(rng.normal(size=shape), jnp.float32),
        valid=jnp.asarray(rng.uniform(size=shape) > 0.3),
        fingers=jnp.asarray(rng.uniform(size=(*shape, 2)), jnp.float32) if fingers else None,
    )


def _no_temp_files(folder):
    return not [p for p in os.listdir(folder) if p.endswith(".tmp")]


# ---------------------------------------------------------------------------------------------
# Depth


def test_depth_round_trips_npy_and_png(tmp_path):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 1.5, (12, 17)).astype(np.float32)
    depth[2, 3] = 0.0
    io.write_depth(tmp_path / "d.npy", depth)
    np.testing.assert_array_equal(io.read_depth(tmp_path / "d.npy"), depth)
    io.write_depth(tmp_path / "d.png", depth)
    raw = cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw[2, 3] == 0
    back = io.read_depth(tmp_path / "d.png")
    np.testing.assert_allclose(back, depth, atol=0.0005 + 1e-7)
    assert back.dtype == np.float32 and back[2, 3] == 0.0
    # integer .npy is millimetres; scale overrides
    np.save(tmp_path / "mm.npy", raw)
    np.testing.assert_allclose(io.read_depth(tmp_path / "mm.npy"), back, atol=1e-7)
    np.testing.assert_allclose(io.read_depth(tmp_path / "d.png", scale=1e-4), back / 10,
                               atol=1e-7)
    assert _no_temp_files(tmp_path)


def test_depth_nan_is_a_hole_unless_refused(tmp_path):
    depth = np.full((4, 5), 0.8, np.float32)
    depth[1, 1] = np.nan
    np.save(tmp_path / "nan.npy", depth)
    out = io.read_depth(tmp_path / "nan.npy")
    assert out[1, 1] == 0.0 and np.isfinite(out).all()
    with pytest.raises(ValueError, match="NaN"):
        io.read_depth(tmp_path / "nan.npy", allow_nan=False)


@pytest.mark.parametrize("case, match", [
    ("negative", "negative"), ("inf", "infinite"), ("empty", "empty"), ("3d", "single-channel"),
    ("bool", "dtype"), ("png8", "16-bit"), ("suffix", "unknown depth format"),
    ("missing", "does not exist"), ("corrupt", "not a readable"), ("scale", "scale"),
])
def test_read_depth_rejects_bad_files(tmp_path, case, match):
    path = tmp_path / "d.npy"
    kwargs = {}
    if case == "negative":
        np.save(path, np.array([[0.5, -0.1]], np.float32))
    elif case == "inf":
        np.save(path, np.array([[0.5, np.inf]], np.float32))
    elif case == "empty":
        np.save(path, np.zeros((0, 4), np.float32))
    elif case == "3d":
        np.save(path, np.zeros((2, 3, 3), np.float32))
    elif case == "bool":
        np.save(path, np.zeros((2, 3), bool))
    elif case == "png8":
        path = tmp_path / "d.png"
        cv2.imwrite(str(path), np.zeros((4, 4), np.uint8))
    elif case == "suffix":
        path = tmp_path / "d.txt"
        path.write_text("1 2 3")
    elif case == "missing":
        path = tmp_path / "nope.npy"
    elif case == "corrupt":
        path.write_bytes(b"not an npy file")
    elif case == "scale":
        np.save(path, np.ones((2, 2), np.float32))
        kwargs["scale"] = 0.0
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        io.read_depth(path, **kwargs)


# ---------------------------------------------------------------------------------------------
# Intrinsics and DepthBatch


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_intrinsics_round_trip(tmp_path, suffix):
    cam = _camera()
    io.write_intrinsics(tmp_path / f"cam{suffix}", cam)
    back = io.read_intrinsics(tmp_path / f"cam{suffix}")
    for k in ("fx", "fy", "cx", "cy", "world_from_camera"):
        np.testing.assert_allclose(np.asarray(getattr(back, k)), np.asarray(getattr(cam, k)),
                                   atol=1e-6)
    assert (back.height, back.width) == (120, 160)
    # a plain file from another tool (no format key, no pose) is accepted
    (tmp_path / "plain.yaml").write_text("fx: 10\nfy: 10\ncx: 4\ncy: 3\nwidth: 8\nheight: 6\n")
    plain = io.read_intrinsics(tmp_path / "plain.yaml")
    np.testing.assert_array_equal(np.asarray(plain.world_from_camera), np.eye(4))
    assert not plain.pose_known and back.pose_known
    # a camera without a pose is written without one, and read back without one
    io.write_intrinsics(tmp_path / f"nopose{suffix}", plain)
    assert not io.read_intrinsics(tmp_path / f"nopose{suffix}").pose_known


def test_intrinsics_as_k_matrix(tmp_path):
    k = [[300.0, 0.0, 79.5], [0.0, 310.0, 59.5], [0.0, 0.0, 1.0]]
    (tmp_path / "k.json").write_text(json.dumps({"K": k, "width": 160, "height": 120}))
    cam = io.read_intrinsics(tmp_path / "k.json")
    np.testing.assert_allclose(np.asarray(cam.intrinsics), k)
    assert not cam.pose_known
    for bad, match in (({"K": [[300, 0, 1], [0, 300, 1]]}, "3x3"),
                       ({"K": [[300, 5, 1], [0, 300, 1], [0, 0, 1]]}, "skew"),
                       ({"K": [[-3, 0, 1], [0, 300, 1], [0, 0, 1]]}, "fx"),
                       ({"K": k, "fx": 300.0}, "not both")):
        (tmp_path / "bad.json").write_text(json.dumps({**bad, "width": 160, "height": 120}))
        with pytest.raises(ValueError, match=match):
            io.read_intrinsics(tmp_path / "bad.json")


@pytest.mark.parametrize("layout", ["bare.json", "mapping.json", "bare.yaml", "mapping.yml"])
def test_read_camera_pose(tmp_path, layout):
    pose = np.asarray(_camera().world_from_camera, np.float64)
    data = pose.tolist() if layout.startswith("bare") else {"world_from_camera": pose.tolist(),
                                                             "note": "from calibration"}
    path = tmp_path / layout
    path.write_text(json.dumps(data) if layout.endswith(".json") else yaml.safe_dump(data))
    np.testing.assert_allclose(io.read_camera_pose(path), pose)


def test_read_camera_pose_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.json"):
        io.read_camera_pose(tmp_path / "missing.json")
    cases = {"nokey.json": {"pose": np.eye(4).tolist()}, "shape.json": np.eye(3).tolist(),
             "scaled.json": (2 * np.eye(4)).tolist(), "corrupt.json": None}
    for name, data in cases.items():
        (tmp_path / name).write_text("{oops" if data is None else json.dumps(data))
        with pytest.raises(ValueError, match=name):
            io.read_camera_pose(tmp_path / name)


@settings(max_examples=30, deadline=None)
@given(field=st.sampled_from(["fx", "fy", "cx", "width", "height", "pose", "missing",
                              "format"]),
       value=st.sampled_from([0.0, -1.0, float("nan"), "abc", 2.5, None]))
def test_read_intrinsics_names_the_bad_field(tmp_path_factory, field, value):
    data = dict(fx=100.0, fy=100.0, cx=40.0, cy=30.0, width=80, height=60)
    if field == "missing":
        del data["fy"]
        expect = "fy"
    elif field == "pose":
        data["world_from_camera"] = [[2.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        expect = "world_from_camera"
    elif field == "format":
        data["format"] = "someone.else"
        expect = "format"
    else:
        if field == "cx" and value in (0.0, -1.0):
            value = float("nan")  # any finite principal point is allowed
        if field in ("width", "height") and value == 2.5:
            value = 0
        if field in ("fx", "fy", "cx") and value == 2.5:
            value = None  # 2.5 is a fine focal length or principal point
        data[field] = value
        expect = field
    path = tmp_path_factory.mktemp("cam") / "cam.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=expect):
        io.read_intrinsics(path)


def test_read_intrinsics_corrupt_and_focal_message(tmp_path):
    (tmp_path / "bad.yaml").write_text("fx: [1, 2\n")
    with pytest.raises(ValueError, match="corrupt"):
        io.read_intrinsics(tmp_path / "bad.yaml")
    (tmp_path / "zero.yaml").write_text(yaml.safe_dump(dict(fx=0, fy=1, cx=0, cy=0, width=2,
                                                            height=2)))
    with pytest.raises(ValueError, match="focal length fx must be > 0"):
        io.read_intrinsics(tmp_path / "zero.yaml")


def test_make_depth_batch_validates_against_camera():
    cam = _camera(height=6, width=8)
    depth = np.full((6, 8), 0.7, np.float32)
    depth[0, 0] = np.nan
    batch = io.make_depth_batch(depth, cam)
    assert float(batch.depth[0, 0]) == 0.0 and batch.depth.dtype == jnp.float32
    seg = np.zeros((2, 6, 8), np.int64)
    b2 = io.make_depth_batch(np.stack([depth, depth]), cam, segmentation=seg)
    assert b2.segmentation.dtype == jnp.int32 and b2.batch_shape == (2,)
    bad = [
        (dict(depth=depth[:, :7]), ValueError, "depth"),
        (dict(depth=depth.astype(np.int32)), TypeError, "depth"),
        (dict(depth=depth[0]), ValueError, "depth"),
        (dict(depth=-depth), ValueError, "negative"),
        (dict(depth=np.where(np.isnan(depth), np.inf, depth)), ValueError, "infinite"),
        (dict(segmentation=np.zeros((6, 7), np.int32)), ValueError, "segmentation"),
        (dict(segmentation=np.zeros((6, 8), np.float32)), TypeError, "segmentation"),
        (dict(camera=cam.replace(fx=jnp.asarray(0.0))), ValueError, "fx"),
        (dict(camera="cam"), TypeError, "camera"),
        # intrinsics [3] with a pose [4, 4] (tree.map: Camera's own type check would refuse it)
        (dict(camera=jax.tree.map(lambda x: jnp.ones(3) if x.ndim == 0 else x, cam)),
         ValueError, "camera"),
    ]
    for kw, err, match in bad:
        args = dict(depth=depth, camera=cam, segmentation=None)
        args.update(kw)
        with pytest.raises(err, match=match):
            io.make_depth_batch(args["depth"], args["camera"], segmentation=args["segmentation"])


# ---------------------------------------------------------------------------------------------
# Grasps JSON


@pytest.mark.parametrize("shape, fingers", [((5,), False), ((3, 2, 4), True)])
def test_grasps_json_round_trip(tmp_path, shape, fingers):
    g = _random_grasps(shape, fingers=fingers)
    g = g.replace(score=g.score.at[(0,) * len(shape)].set(-jnp.inf))
    path = io.write_grasps_json(tmp_path / "g.json", g, gripper=pr2_gripper(),
                                status=np.zeros(shape[:-1], np.int32),
                                metadata={"planner": "pca"})
    doc = json.loads(path.read_text())
    assert doc["format"] == "jaxgrasp.grasps" and doc["version"] == 2
    assert doc["gripper"]["name"] == "pr2" and doc["metadata"] == {"planner": "pca"}
    back = io.read_grasps_json(path)
    for k in ("position", "quaternion", "width", "score", "valid") + (("fingers",) if fingers
                                                                        else ()):
        np.testing.assert_array_equal(np.asarray(getattr(back, k)), np.asarray(getattr(g, k)))
    assert (back.fingers is None) == (not fingers)
    assert _no_temp_files(tmp_path)


def test_grasps_json_records_frame_and_pose(tmp_path):
    g = _random_grasps((2, 3))
    pose = np.asarray(_camera().world_from_camera)
    path = io.write_grasps_json(tmp_path / "g.json", g, frame="camera",
                                world_from_camera=np.stack([pose, pose]))
    doc = json.loads(path.read_text())
    assert doc["frame"] == "camera" and np.asarray(doc["world_from_camera"]).shape == (2, 4, 4)
    back, frame = io.read_grasps_json(path, with_frame=True)
    assert frame.frame == "camera"
    np.testing.assert_allclose(frame.world_from_camera[1], pose, atol=1e-12)
    np.testing.assert_array_equal(np.asarray(back.position), np.asarray(g.position))
    # the default is the world frame without a pose; version 1 files read as world frame
    _, plain = io.read_grasps_json(io.write_grasps_json(tmp_path / "w.json", g),
                                   with_frame=True)
    assert plain == io.GraspsFrame("world", None)
    doc.update(version=1)
    del doc["frame"], doc["world_from_camera"]
    (tmp_path / "v1.json").write_text(json.dumps(doc))
    assert io.read_grasps_json(tmp_path / "v1.json", with_frame=True)[1].frame == "world"
    with pytest.raises(ValueError, match="frame"):
        io.write_grasps_json(tmp_path / "x.json", g, frame="table")
    with pytest.raises(ValueError, match="world_from_camera"):
        io.write_grasps_json(tmp_path / "x.json", g, world_from_camera=np.diag([1, 1, 2, 1.0]))
    doc.update(version=2, frame="robot")
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="frame"):
        io.read_grasps_json(tmp_path / "bad.json")


def test_read_grasps_json_rejects_foreign_and_corrupt_files(tmp_path):
    g = _random_grasps((3,))
    good = io.write_grasps_json(tmp_path / "g.json", g)
    doc = json.loads(good.read_text())
    cases = {
        "foreign.json": json.dumps({"format": "graspnet", "grasps": []}),
        "list.json": json.dumps([1, 2, 3]),
        "notjson.json": "{this is not json",
        "version.json": json.dumps({**doc, "version": 99}),
        "count.json": json.dumps({**doc, "num_grasps": 4}),
        "field.json": json.dumps({**doc, "grasps": [{**doc["grasps"][0], "position": [1, 2]}]
                                  + doc["grasps"][1:]}),
        "type.json": json.dumps({**doc, "grasps": [{**doc["grasps"][0], "width": "wide"}]
                                 + doc["grasps"][1:]}),
    }
    messages = {"foreign.json": "not a jaxgrasp grasps file", "list.json": "not a jaxgrasp",
                "notjson.json": "corrupt", "version.json": "version", "count.json": "corrupt",
                "field.json": "grasp 0", "type.json": "grasp 0"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=messages[name]):
            io.read_grasps_json(tmp_path / name)
    with pytest.raises(FileNotFoundError):
        io.read_grasps_json(tmp_path / "missing.json")


def test_failed_write_leaves_the_old_file(tmp_path):
    path = io.write_grasps_json(tmp_path / "g.json", _random_grasps((2,)))
    before = path.read_bytes()
    with pytest.raises(TypeError, match="metadata"):
        io.write_grasps_json(path, _random_grasps((2,), seed=1), metadata={"x": object()})
    with pytest.raises(TypeError, match="grasps"):
        io.write_grasps_json(path, "not grasps")
    assert path.read_bytes() == before and _no_temp_files(tmp_path)


# ---------------------------------------------------------------------------------------------
# GraspNet arrays


def test_graspnet_round_trip_with_translation_offset():
    g = _random_grasps((20,), seed=3).replace(valid=jnp.ones(20, bool))
    depth = np.linspace(0.01, 0.04, 20)
    arr = io.to_graspnet_array(g, height=0.02, depth=depth, object_id=7)
    assert arr.shape == (20, 17) and arr.dtype == np.float32
    rot = np.asarray(quat_to_matrix(g.quaternion), np.float64)
    # translation = position - depth * approach (approach = jaxgrasp z = GraspNet column 0)
    np.testing.assert_allclose(arr[:, 13:16],
                               np.asarray(g.position) - depth[:, None] * rot[:, :, 2], atol=1e-6)
    back = io.from_graspnet_array(arr)
    np.testing.assert_allclose(np.asarray(back.position), np.asarray(g.position), atol=1e-6)
    np.testing.assert_allclose(np.asarray(quat_to_matrix(back.quaternion)), rot, atol=1e-6)
    np.testing.assert_allclose(np.asarray(back.width), np.asarray(g.width), atol=1e-7)
    np.testing.assert_allclose(np.asarray(back.score), np.asarray(g.score), atol=1e-7)
    assert np.asarray(back.valid).all()
    np.testing.assert_array_equal(arr[:, 16], 7)
    np.testing.assert_allclose(arr[:, 2], 0.02)


def test_graspnet_axis_mapping_matches_graspnet_gripper_frame():
    # A top-down grasp closing along world y, 5 cm wide, origin at z = 0.03.
    rot = np.asarray(grasp_frame(jnp.array([0.0, 0.0, -1.0]), jnp.array([0.0, 1.0, 0.0])))
    g = Grasps(position=jnp.array([[0.1, 0.2, 0.03]]),
               quaternion=matrix_to_quat(jnp.asarray(rot))[None],
               width=jnp.array([0.05]), score=jnp.array([0.9]), valid=jnp.array([True]))
    arr = io.to_graspnet_array(g, height=0.02, depth=0.02, object_id=0)[0]
    r_gn = arr[4:13].reshape(3, 3)
    np.testing.assert_allclose(r_gn[:, 0], [0, 0, -1], atol=1e-6)  # approach
    np.testing.assert_allclose(r_gn[:, 1], [0, 1, 0], atol=1e-6)  # binormal = closing
    np.testing.assert_allclose(np.linalg.det(r_gn), 1.0, atol=1e-6)
    t = arr[13:16]
    np.testing.assert_allclose(t, [0.1, 0.2, 0.05], atol=1e-6)
    # graspnetAPI's evaluation frame: target = R^T (p - t); fingers at y = +-width/2 and the
    # Dex-Net contact line at x = depth.
    contacts = np.array([[0.1, 0.175, 0.03], [0.1, 0.225, 0.03]])
    target = (contacts - t) @ r_gn
    np.testing.assert_allclose(target, [[0.02, -0.025, 0.0], [0.02, 0.025, 0.0]], atol=1e-6)


def test_graspnet_rows_in_the_camera_frame():
    g = _random_grasps((4,))
    cam = _camera()
    pose = np.asarray(cam.world_from_camera, np.float64)
    rows = io.to_graspnet_array(g, camera=cam, depth=0.0)
    valid = np.asarray(g.valid)
    # translation (= position with depth 0) is the camera-frame point
    want = (np.asarray(g.position, np.float64)[valid] - pose[:3, 3]) @ pose[:3, :3]
    np.testing.assert_allclose(rows[:, 13:16], want, atol=1e-5)
    rot_world = np.asarray(quat_to_matrix(g.quaternion))[valid]
    approach_cam = (pose[:3, :3].T @ rot_world[:, :, 2].T).T
    np.testing.assert_allclose(rows[:, 4:13].reshape(-1, 3, 3)[:, :, 0], approach_cam,
                               atol=1e-5)
    # without a pose the grasps are already in the camera frame: written as they are
    no_pose = Camera.create(fx=300.0, fy=310.0, cx=79.5, cy=59.5, height=120, width=160)
    np.testing.assert_array_equal(io.to_graspnet_array(g, camera=no_pose),
                                  io.to_graspnet_array(g))
    with pytest.raises(TypeError, match="camera"):
        io.to_graspnet_array(g, camera="kinect")


def test_graspnet_export_options_and_errors():
    g = _random_grasps((6,), seed=5)
    n_valid = int(np.asarray(g.valid).sum())
    assert io.to_graspnet_array(g).shape == (n_valid, 17)
    assert io.to_graspnet_array(g, only_valid=False).shape == (6, 17)
    assert io.to_graspnet_array(_random_grasps((2, 3))).shape[1] == 17
    with pytest.raises(ValueError, match="depth"):
        io.to_graspnet_array(g, depth=np.ones(n_valid + 1))
    with pytest.raises(ValueError, match="17"):
        io.from_graspnet_array(np.zeros((3, 16)))
    with pytest.raises(TypeError, match="numbers"):
        io.from_graspnet_array(np.array([["a"] * 17]))
    rows = io.to_graspnet_array(g, only_valid=False)
    rows[1, 5] = np.nan
    back = io.from_graspnet_array(rows)
    assert not bool(back.valid[1]) and bool(back.valid[0])
