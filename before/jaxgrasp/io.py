"""Depth maps and intrinsics in and out; grasps to JSON and to GraspNet-1Billion arrays.

Everything here is plain NumPy at the un-jitted boundary: bad input raises a ``ValueError``
or ``TypeError`` that names the argument. Files are written atomically (temp file in the same
folder, fsync, ``os.replace``) and carry a format name and version.

Depth conventions:
  - ``.npy`` with a floating dtype holds metres; with an integer dtype it holds millimetres
    (like a 16-bit PNG). ``scale`` (metres per stored unit) overrides either.
  - ``.png`` must be 16-bit single channel: millimetres, 0 = no reading.
  - 0 means "no reading". NaN also means "no reading" (DESIGN.md: 0 or NaN = no reading):
    :func:`read_depth` turns NaN into 0 unless ``allow_nan=False``, in which case NaN is an
    error. +-inf and negative values are always errors; an empty image is an error.

GraspNet-1Billion interop (graspnetAPI ``Grasp`` / ``GraspGroup``, 17 floats per grasp:
``[score, width, height, depth, rotation(9, row-major), translation(3), object_id]``).
Checked against graspnetAPI's source (``grasp.py``, ``utils/utils.py``,
``utils/eval_utils.py``):
  - ``rotation_matrix`` columns are ``[approach, binormal, minor]``: column 0 is the approach
    direction (``key_point_2_rotation`` puts the camera's optical axis there for top-down
    rectangle grasps), column 1 the opening (finger-to-finger) direction, column 2 = col0 x
    col1 (the finger "height" direction).
  - In the gripper frame (``R^T (p - translation)``) the fingers occupy x in
    ``[-depth_base, depth]``, y = ``+-width/2``, z = ``+-height/2``: the translation is the
    gripper centre on the approach axis and the fingertips reach ``depth`` beyond it along the
    approach. graspnetAPI's evaluation converts a grasp to Dex-Net's contact model with
    ``center = translation + depth * R[:, 0]`` (the line the jaws close on).
Axis mapping to jaxgrasp's grasp frame (columns x = closing, y = z x x, z = approach; origin
midway between the contacts):
    R_graspnet = [z, x, y] = R_jaxgrasp @ P,  P = [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
    translation = position - depth * z,       position = translation + depth * R_graspnet[:, 0]
    width = width (opening at contact), score = score.
``height`` and ``depth`` are GraspNet-only numbers that the caller supplies on export.
graspnetAPI evaluates each view's grasps in that view's camera frame (OpenCV axes: +x right,
+y down, +z forward, as its ``create_point_cloud_from_depth_image`` deprojects):
``to_graspnet_array(..., camera=)`` maps world-frame grasps there with
``inverse(world_from_camera)`` (grasps planned without a pose are already there).

Frames in grasps.json (version 2): ``frame`` is ``"world"`` when the camera pose was given
and ``"camera"`` when it was not (the planners then plan in a frame built on the support
plane and return camera-frame grasps); ``world_from_camera`` is the pose used, the estimated
one (camera pose in the support-plane frame) in the second case.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import jax.numpy as jnp
import numpy as np
import yaml

from jaxgrasp.geometry import matrix_to_quat, quat_to_matrix
from jaxgrasp.grippers import GripperSpec, gripper_from_mapping
from jaxgrasp.perception.validate import check_depth
from jaxgrasp.types import Camera, DepthBatch, Grasps, check_pose

__all__ = [
    "atomic_write",
    "CAMERA_FORMAT",
    "GRASPNET_ARRAY_LEN",
    "GRASPS_FORMAT",
    "GRASPS_VERSION",
    "GRASP_FRAMES",
    "GraspsFrame",
    "atomic_write_bytes",
    "atomic_write_text",
    "from_graspnet_array",
    "make_depth_batch",
    "npz_bytes",
    "read_depth",
    "read_camera_pose",
    "read_grasps_gripper",
    "read_grasps_json",
    "read_intrinsics",
    "to_graspnet_array",
    "write_depth",
    "write_grasps_json",
    "write_intrinsics",
]

GRASPS_FORMAT = "jaxgrasp.grasps"
GRASPS_VERSION = 2  # 2: adds 'frame' and 'world_from_camera'; version 1 files still read
GRASP_FRAMES = ("world", "camera")
CAMERA_FORMAT = "jaxgrasp.camera"
CAMERA_VERSION = 1
GRASPNET_ARRAY_LEN = 17
_PNG_SCALE = 0.001  # metres per millimetre
# jaxgrasp (x, y, z) columns -> GraspNet (approach, binormal, minor) columns.
_JAX_TO_GRASPNET = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


# ---------------------------------------------------------------------------------------------
# Atomic writes


_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> Path:
    """Writes ``path`` atomically through ``write(binary_file)``.

    The data goes to a temp file in the same folder, is fsynced, then renamed over ``path``
    (``os.replace``) and the folder fsynced, so a crash leaves either the old file or the new
    one, never a mix.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; use the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:  # pragma: no cover - folders cannot be fsync'ed on some systems
        pass
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Writes ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def npz_bytes(arrays: Mapping[str, Any], *, compress: bool = True) -> bytes:
    """The bytes of an ``.npz`` archive of ``arrays`` that depend only on the arrays.

    ``np.savez`` stamps every member with the current time, so two saves of the same arrays
    differ; here members are written in the given order with a fixed timestamp (1980-01-01)
    and fixed permissions, deflated when ``compress``. ``np.load`` reads the result.
    Write it with :func:`atomic_write_bytes`.
    """
    import io as _io
    import zipfile

    buf = _io.BytesIO()
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(buf, "w", compression=method) as zf:
        for name, value in arrays.items():
            member = _io.BytesIO()
            np.lib.format.write_array(member, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue(), compresslevel=9 if compress else None)
    return buf.getvalue()


# ---------------------------------------------------------------------------------------------
# Depth


def _check_depth_values(depth: np.ndarray, name: str, *, allow_nan: bool) -> np.ndarray:
    """Rejects an empty image and NaN (unless allowed), then the shared depth rule of
    :func:`jaxgrasp.perception.validate.check_depth` (+-inf, negative, not metres); NaN
    becomes 0."""
    if depth.size == 0:
        raise ValueError(f"{name}: empty depth image (shape {depth.shape})")
    nan = np.isnan(depth)
    if nan.any() and not allow_nan:
        raise ValueError(f"{name}: {int(nan.sum())} NaN depth values (allow_nan=False)")
    check_depth(depth, name=name)
    return np.where(nan, 0.0, depth).astype(np.float32)


def read_depth(
    path: str | os.PathLike, *, scale: float | None = None, allow_nan: bool = True
) -> np.ndarray:
    """Reads a depth map in metres.

    Args:
      path: a ``.npy`` file (float: metres; integer: millimetres) or a 16-bit ``.png``
        (millimetres, 0 = no reading).
      scale: metres per stored unit, overriding the default (1 for float .npy, 0.001 for
        integer .npy and .png).
      allow_nan: NaN means "no reading" and becomes 0; with False, NaN is an error.
    Returns:
      ``[H, W]`` float32 metres, 0 where there is no reading.
    Raises:
      FileNotFoundError, ValueError (wrong format, dtype, shape, inf/negative values, empty
      image), naming ``path``.
    """
    path = Path(path)
    name = f"depth file {str(path)!r}"
    if not path.exists():
        raise FileNotFoundError(f"{name} does not exist")
    if scale is not None and not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale!r}")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except Exception as e:  # corrupt or pickled file
            raise ValueError(f"{name}: not a readable .npy array ({e})") from e
        if raw.dtype == bool or not (np.issubdtype(raw.dtype, np.floating)
                                     or np.issubdtype(raw.dtype, np.integer)):
            raise ValueError(f"{name}: dtype must be float (metres) or integer (mm), got "
                             f"{raw.dtype}")
        default = 1.0 if np.issubdtype(raw.dtype, np.floating) else _PNG_SCALE
    elif suffix == ".png":
        import cv2

        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"{name}: not a readable PNG image")
        if raw.dtype != np.uint16:
            raise ValueError(f"{name}: depth PNG must be 16-bit (millimetres), got {raw.dtype}")
        default = _PNG_SCALE
    else:
        raise ValueError(f"{name}: unknown depth format {suffix!r}; use .npy or .png")
    if raw.ndim == 3 and raw.shape[-1] == 1:
        raw = raw[..., 0]
    if raw.ndim != 2:
        raise ValueError(f"{name}: depth must be a single-channel [H, W] image, got shape "
                         f"{raw.shape}")
    depth = raw.astype(np.float64) * (default if scale is None else float(scale))
    return _check_depth_values(depth, name, allow_nan=allow_nan)


def write_depth(path: str | os.PathLike, depth: Any) -> Path:
    """Writes a ``[H, W]`` depth map in metres as ``.npy`` (float32) or 16-bit ``.png`` (mm).

    NaN is written as 0 (no reading); values above 65.535 m do not fit a PNG (error).
    """
    path = Path(path)
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth must be [H, W], got shape {depth.shape}")
    depth = _check_depth_values(depth, "depth", allow_nan=True).astype(np.float64)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        import io as _io

        buf = _io.BytesIO()
        np.save(buf, depth.astype(np.float32))
        return atomic_write_bytes(path, buf.getvalue())
    if suffix == ".png":
        import cv2

        mm = np.round(depth / _PNG_SCALE)
        if mm.max() > np.iinfo(np.uint16).max:
            raise ValueError(f"depth: {depth.max():.3f} m does not fit a 16-bit mm PNG")
        ok, data = cv2.imencode(".png", mm.astype(np.uint16))
        if not ok:
            raise ValueError(f"could not encode {str(path)!r} as PNG")
        return atomic_write_bytes(path, data.tobytes())
    raise ValueError(f"path: unknown depth format {suffix!r}; use .npy or .png")


# ---------------------------------------------------------------------------------------------
# Intrinsics


def _load_document(path: Path, where: str) -> Any:
    """Parses a .json, .yaml or .yml file, with errors that start with ``where``."""
    if not path.exists():
        raise FileNotFoundError(f"{where} does not exist")
    text = path.read_text()
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        if path.suffix.lower() in (".yaml", ".yml"):
            return yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        raise ValueError(f"{where} is corrupt: {e}") from e
    raise ValueError(f"{where}: use .json, .yaml or .yml")


def _load_mapping(path: Path, what: str) -> dict:
    """Loads a JSON or YAML mapping, with clear errors."""
    data = _load_document(path, f"{what} file {str(path)!r}")
    if not isinstance(data, dict):
        raise ValueError(f"{what} file {str(path)!r} must hold a mapping")
    return data


def _check_pose(pose: Any, name: str) -> np.ndarray:
    """A finite rigid 4x4 pose (see :func:`jaxgrasp.types.check_pose`)."""
    pose = check_pose(pose, name)
    if pose.shape != (4, 4):
        raise ValueError(f"{name} must be 4x4, got shape {pose.shape}")
    return pose


def _camera_from_mapping(data: Mapping, where: str) -> Camera:
    """Validates fx, fy, cx, cy (or a 3x3 K), width, height (+ optional world_from_camera)."""
    values = {}
    if "K" in data:
        if any(k in data for k in ("fx", "fy", "cx", "cy")):
            raise ValueError(f"{where}: give either K or fx/fy/cx/cy, not both")
        try:
            k_matrix = np.asarray(data["K"], dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: K must be a 3x3 matrix of numbers") from e
        if k_matrix.shape != (3, 3) or not np.all(np.isfinite(k_matrix)):
            raise ValueError(f"{where}: K must be a finite 3x3 matrix, got shape "
                             f"{k_matrix.shape}")
        if not (np.allclose(k_matrix[[1, 2, 2], [0, 0, 1]], 0.0)
                and np.isclose(k_matrix[2, 2], 1.0) and np.isclose(k_matrix[0, 1], 0.0)):
            raise ValueError(f"{where}: K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no "
                             f"skew), got {k_matrix.tolist()}")
        values = {"fx": float(k_matrix[0, 0]), "fy": float(k_matrix[1, 1]),
                  "cx": float(k_matrix[0, 2]), "cy": float(k_matrix[1, 2])}
        required = ("width", "height")
    else:
        required = ("fx", "fy", "cx", "cy", "width", "height")
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"{where}: missing intrinsics fields {missing} (or give a 3x3 K "
                         f"instead of fx/fy/cx/cy)")
    for key in ("fx", "fy", "cx", "cy"):
        v = values.get(key, data.get(key))
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{where}: {key} must be a finite number, got {v!r}")
        values[key] = float(v)
    for key in ("fx", "fy"):
        if values[key] <= 0:
            raise ValueError(f"{where}: focal length {key} must be > 0, got {values[key]!r}")
    for key in ("width", "height"):
        v = data[key]
        if (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                or v != int(v) or v <= 0):
            raise ValueError(f"{where}: {key} must be a positive integer, got {v!r}")
        values[key] = int(v)
    pose = data.get("world_from_camera")
    if pose is not None:
        pose = _check_pose(pose, f"{where}: world_from_camera")
    return Camera.create(world_from_camera=pose, **values)


def read_intrinsics(path: str | os.PathLike) -> Camera:
    """Reads a pinhole camera from JSON or YAML.

    The mapping holds ``fx, fy, cx, cy`` (pixels) or a 3x3 ``K`` (``[[fx, 0, cx], [0, fy,
    cy], [0, 0, 1]]``), ``width, height`` (pixels) and optionally ``world_from_camera`` (4x4,
    OpenCV camera axes). Without ``world_from_camera`` the pose is unknown
    (``pose_known=False``: the planners find the support plane themselves); a pose can also
    come from its own file (:func:`read_camera_pose`). A ``format`` key, when present, must be
    ``jaxgrasp.camera``.

    Returns:
      An un-batched :class:`Camera`.
    Raises:
      FileNotFoundError, ValueError naming the file and the field (zero or negative focal
      length, non-integer size, skewed K, non-rigid pose, ...).
    """
    path = Path(path)
    data = _load_mapping(path, "intrinsics")
    where = f"intrinsics file {str(path)!r}"
    fmt = data.get("format")
    if fmt is not None and fmt != CAMERA_FORMAT:
        raise ValueError(f"{where}: format is {fmt!r}, expected {CAMERA_FORMAT!r}")
    if fmt is not None and data.get("version") != CAMERA_VERSION:
        raise ValueError(f"{where}: unsupported version {data.get('version')!r}")
    return _camera_from_mapping(data, where)


def read_camera_pose(path: str | os.PathLike) -> np.ndarray:
    """Reads a camera pose: the 4x4 ``world_from_camera`` (OpenCV camera axes).

    The file (``.json``, ``.yaml`` or ``.yml``) holds either a bare 4x4 list of rows or a
    mapping with the key ``world_from_camera`` (other keys, such as intrinsics, are ignored).
    The camera axes are OpenCV's: +x image right, +y image down, +z along the optical axis;
    the matrix maps camera coordinates to world coordinates (its last column is the camera
    centre in the world).

    Returns:
      ``[4, 4]`` float64.
    Raises:
      FileNotFoundError; ValueError naming the file for a corrupt file, a missing key, or a
      pose that is not rigid (R^T R != I, det != +1, bottom row not [0, 0, 0, 1], non-finite).
    """
    path = Path(path)
    where = f"camera pose file {str(path)!r}"
    data = _load_document(path, where)
    if isinstance(data, dict):
        if "world_from_camera" not in data:
            raise ValueError(f"{where}: a mapping needs the key 'world_from_camera' (4x4)")
        data = data["world_from_camera"]
    elif not isinstance(data, list):
        raise ValueError(f"{where} must hold a 4x4 list or a mapping with 'world_from_camera'")
    return _check_pose(data, f"{where}: world_from_camera")


def write_intrinsics(path: str | os.PathLike, camera: Camera) -> Path:
    """Writes an un-batched camera as JSON (``.json``) or YAML (``.yaml``/``.yml``)."""
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if np.shape(camera.fx) != ():
        raise ValueError(f"camera must be un-batched, got batch shape {np.shape(camera.fx)}")
    data = {
        "format": CAMERA_FORMAT,
        "version": CAMERA_VERSION,
        "fx": float(camera.fx),
        "fy": float(camera.fy),
        "cx": float(camera.cx),
        "cy": float(camera.cy),
        "width": int(camera.width),
        "height": int(camera.height),
    }
    if camera.pose_known:
        data["world_from_camera"] = np.asarray(camera.world_from_camera, np.float64).tolist()
    path = Path(path)
    if path.suffix.lower() == ".json":
        return atomic_write_text(path, json.dumps(data, indent=2) + "\n")
    if path.suffix.lower() in (".yaml", ".yml"):
        return atomic_write_text(path, yaml.safe_dump(data, sort_keys=False))
    raise ValueError(f"path: use .json, .yaml or .yml, got {str(path)!r}")


def make_depth_batch(depth: Any, camera: Camera, *, segmentation: Any = None) -> DepthBatch:
    """Validates a depth array against a camera and builds a :class:`DepthBatch`.

    Args:
      depth: ``[*batch, H, W]`` metres, float; 0 or NaN = no reading (NaN becomes 0).
      camera: a :class:`Camera` with batch shape ``()`` or ``*batch``; H, W must match.
      segmentation: optional ``[*batch, H, W]`` integer ids (-1 none, 0 table, i >= 1).
    Returns:
      DepthBatch with float32 depth (holes as 0) and int32 segmentation.
    Raises:
      TypeError / ValueError naming ``depth``, ``camera`` or ``segmentation``.
    """

    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if isinstance(depth, list | tuple):
        depth = np.asarray(depth, dtype=np.float64)
    depth = np.asarray(depth)
    if depth.dtype == bool or not np.issubdtype(depth.dtype, np.floating):
        raise TypeError(f"depth must be a float array in metres, got dtype {depth.dtype}")
    if depth.ndim < 2:
        raise ValueError(f"depth must be [*batch, H, W], got shape {depth.shape}")
    if depth.shape[-2:] != (camera.height, camera.width):
        raise ValueError(
            f"depth: image size {depth.shape[-2:]} does not match camera (height, width) = "
            f"({camera.height}, {camera.width})"
        )
    cam_fields = {k: np.asarray(getattr(camera, k)) for k in ("fx", "fy", "cx", "cy")}
    cam_batch = cam_fields["fx"].shape
    if cam_batch not in ((), depth.shape[:-2]):
        raise ValueError(f"camera: batch shape {cam_batch} must be () or the depth batch shape "
                         f"{depth.shape[:-2]}")
    for key in ("fx", "fy"):
        if not np.all(np.isfinite(cam_fields[key]) & (cam_fields[key] > 0)):
            raise ValueError(f"camera: focal length {key} must be finite and > 0")
    for key in ("cx", "cy"):
        if not np.all(np.isfinite(cam_fields[key])):
            raise ValueError(f"camera: {key} must be finite")
    pose = np.asarray(camera.world_from_camera)
    if pose.shape[:-2] not in ((), depth.shape[:-2]):
        raise ValueError(f"camera: world_from_camera batch shape {pose.shape[:-2]} must be () "
                         f"or the depth batch shape {depth.shape[:-2]}")
    check_pose(pose, "camera.world_from_camera")
    depth = _check_depth_values(depth.astype(np.float64), "depth", allow_nan=True)
    seg = None
    if segmentation is not None:
        seg = np.asarray(segmentation)
        if seg.dtype == bool or not np.issubdtype(seg.dtype, np.integer):
            raise TypeError(f"segmentation must be an integer array, got dtype {seg.dtype}")
        if seg.shape != depth.shape:
            raise ValueError(f"segmentation: shape {seg.shape} must equal depth shape "
                             f"{depth.shape}")
        if seg.size and seg.min() < -1:
            raise ValueError(f"segmentation: ids must be >= -1, got {seg.min()}")
        seg = jnp.asarray(seg, jnp.int32)
    return DepthBatch(depth=jnp.asarray(depth), camera=camera, segmentation=seg)


# ---------------------------------------------------------------------------------------------
# Grasps as JSON


def _gripper_to_dict(gripper: GripperSpec) -> dict:
    """A JSON-ready dict of a GripperSpec."""
    out = dataclasses.asdict(gripper)
    out["kind"] = gripper.kind.value
    out["palm_size"] = list(gripper.palm_size)
    return out


def _grasps_numpy(grasps: Grasps) -> dict[str, np.ndarray | None]:
    """The fields of a Grasps as NumPy arrays, validated for consistent shapes."""
    if not isinstance(grasps, Grasps):
        raise TypeError(f"grasps must be a Grasps, got {type(grasps).__name__}")
    out = {
        "position": np.asarray(grasps.position, np.float64),
        "quaternion": np.asarray(grasps.quaternion, np.float64),
        "width": np.asarray(grasps.width, np.float64),
        "score": np.asarray(grasps.score, np.float64),
        "valid": np.asarray(grasps.valid, bool),
        "fingers": None if grasps.fingers is None else np.asarray(grasps.fingers, np.float64),
    }
    shape = out["valid"].shape
    if len(shape) < 1:
        raise ValueError(f"grasps.valid must be [*batch, K], got shape {shape}")
    expected = {"position": (*shape, 3), "quaternion": (*shape, 4), "width": shape,
                "score": shape}
    for key, want in expected.items():
        if out[key].shape != want:
            raise ValueError(f"grasps.{key}: shape {out[key].shape}, expected {want}")
    if out["fingers"] is not None and out["fingers"].shape[:-1] != shape:
        raise ValueError(f"grasps.fingers: shape {out['fingers'].shape}, expected "
                         f"{(*shape, 'F')}")
    return out


def _json_number(x: float) -> float | str:
    """JSON has no NaN/inf: those are written as strings."""
    x = float(x)
    return x if math.isfinite(x) else str(x)


def write_grasps_json(
    path: str | os.PathLike,
    grasps: Grasps,
    *,
    gripper: GripperSpec | None = None,
    status: Any = None,
    metadata: Mapping[str, Any] | None = None,
    frame: str = "world",
    world_from_camera: Any = None,
) -> Path:
    """Writes grasps as versioned JSON, atomically.

    Format: ``{"format": "jaxgrasp.grasps", "version": 2, "frame": "world" | "camera",
    "world_from_camera": [[4x4]] | null, "batch_shape": [...], "num_grasps": K,
    "grasps": [{position, quaternion, width, score, valid, fingers?}, ...],
    "gripper": {...}?, "status": ...?, "metadata": {...}?}``; a batched Grasps is flattened
    in C order (``batch_shape`` restores it). Non-finite numbers are written as strings
    ("nan", "-inf").

    Args:
      path: output file.
      grasps: ``Grasps`` of any batch shape.
      gripper: optional gripper stored with the grasps.
      status: optional status code(s) (int or array of ints).
      metadata: optional JSON-serialisable mapping.
      frame: the frame the grasps are in: ``"world"`` (a camera pose was given) or
        ``"camera"`` (OpenCV camera axes; what the planners return without a pose).
      world_from_camera: the pose used for planning, ``[4, 4]`` or ``[*batch, 4, 4]``: the
        given one, or with ``frame="camera"`` the one estimated from the support plane
        (camera pose in the planning frame, ``result.info["world_from_camera"]``).
    """
    if frame not in GRASP_FRAMES:
        raise ValueError(f"frame must be one of {GRASP_FRAMES}, got {frame!r}")
    pose = None
    if world_from_camera is not None:
        pose = check_pose(world_from_camera, "world_from_camera").tolist()
    fields = _grasps_numpy(grasps)
    batch_shape = fields["valid"].shape[:-1]
    k = fields["valid"].shape[-1]
    flat = {key: (None if v is None else v.reshape(-1, *v.shape[len(batch_shape) + 1:]))
            for key, v in fields.items()}
    records = []
    for i in range(flat["valid"].shape[0]):
        rec = {
            "position": [_json_number(v) for v in flat["position"][i]],
            "quaternion": [_json_number(v) for v in flat["quaternion"][i]],
            "width": _json_number(flat["width"][i]),
            "score": _json_number(flat["score"][i]),
            "valid": bool(flat["valid"][i]),
        }
        if flat["fingers"] is not None:
            rec["fingers"] = [_json_number(v) for v in flat["fingers"][i]]
        records.append(rec)
    doc: dict[str, Any] = {
        "format": GRASPS_FORMAT,
        "version": GRASPS_VERSION,
        "frame": frame,
        "world_from_camera": pose,
        "batch_shape": list(batch_shape),
        "num_grasps": int(k),
        "grasps": records,
    }
    if gripper is not None:
        if not isinstance(gripper, GripperSpec):
            raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
        doc["gripper"] = _gripper_to_dict(gripper)
    if status is not None:
        st = np.asarray(status)
        if not np.issubdtype(st.dtype, np.integer):
            raise TypeError(f"status must be integer code(s), got dtype {st.dtype}")
        doc["status"] = st.tolist()
    if metadata is not None:
        if not isinstance(metadata, Mapping):
            raise TypeError(f"metadata must be a mapping, got {type(metadata).__name__}")
        try:
            json.dumps(metadata)
        except TypeError as e:
            raise TypeError(f"metadata must be JSON-serialisable: {e}") from e
        doc["metadata"] = dict(metadata)
    return atomic_write_text(path, json.dumps(doc, indent=1) + "\n")


def _read_number(x: Any, where: str) -> float:
    """A number or one of the strings written for non-finite values."""
    if isinstance(x, bool):
        raise ValueError(f"{where}: expected a number, got {x!r}")
    if isinstance(x, int | float):
        return float(x)
    if isinstance(x, str) and x in ("nan", "inf", "-inf"):
        return float(x)
    raise ValueError(f"{where}: expected a number, got {x!r}")


@dataclasses.dataclass(frozen=True)
class GraspsFrame:
    """The frame a grasps file is in (see :func:`write_grasps_json`).

    Attributes:
      frame: ``"world"`` or ``"camera"`` (version 1 files: ``"world"``).
      world_from_camera: the pose used for planning, ``[4, 4]`` or ``[*batch, 4, 4]``
        float64, or None when the file has none.
    """

    frame: str
    world_from_camera: np.ndarray | None


def _read_grasps_doc(path: str | os.PathLike) -> tuple[dict, str]:
    """The parsed grasps document (format and version checked) and its name for errors."""
    path = Path(path)
    where = f"grasps file {str(path)!r}"
    if not path.exists():
        raise FileNotFoundError(f"{where} does not exist")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{where} is corrupt (not JSON): {e}") from e
    if not isinstance(doc, dict) or doc.get("format") != GRASPS_FORMAT:
        fmt = doc.get("format") if isinstance(doc, dict) else None
        raise ValueError(f"{where} is not a jaxgrasp grasps file (format {fmt!r}, expected "
                         f"{GRASPS_FORMAT!r})")
    if doc.get("version") not in (1, GRASPS_VERSION):
        raise ValueError(f"{where}: unsupported version {doc.get('version')!r} (this reader "
                         f"knows versions 1 to {GRASPS_VERSION})")
    return doc, where


def read_grasps_json(path: str | os.PathLike, *, with_frame: bool = False
                     ) -> Grasps | tuple[Grasps, GraspsFrame]:
    """Reads grasps written by :func:`write_grasps_json` (versions 1 and 2).

    Args:
      path: the file.
      with_frame: also return the :class:`GraspsFrame` (frame name and pose).
    Returns:
      ``Grasps`` with the stored batch shape, float32 arrays; with ``with_frame``,
      ``(grasps, GraspsFrame)``.
    Raises:
      FileNotFoundError; ValueError for a foreign (wrong ``format``), newer (``version``) or
      corrupt file, naming the file and the first bad record.
    """

    doc, where = _read_grasps_doc(path)
    frame_name = doc.get("frame", "world")
    if frame_name not in GRASP_FRAMES:
        raise ValueError(f"{where} is corrupt: frame {frame_name!r} is not one of "
                         f"{GRASP_FRAMES}")
    pose = doc.get("world_from_camera")
    if pose is not None:
        pose = check_pose(pose, f"{where}: world_from_camera")
    records = doc.get("grasps")
    batch_shape = doc.get("batch_shape", [])
    k = doc.get("num_grasps")
    if (not isinstance(records, list) or not isinstance(batch_shape, list)
            or not isinstance(k, int) or k < 0
            or not all(isinstance(b, int) and b >= 0 for b in batch_shape)):
        raise ValueError(f"{where} is corrupt: needs lists 'grasps', 'batch_shape' and an int "
                         f"'num_grasps'")
    total = int(np.prod(batch_shape, dtype=np.int64)) * k
    if len(records) != total:
        raise ValueError(f"{where} is corrupt: {len(records)} grasps, expected {total} "
                         f"(batch_shape {batch_shape} x {k})")
    pos, quat, width, score, valid, fingers = [], [], [], [], [], []
    has_fingers = bool(records) and isinstance(records[0], dict) and "fingers" in records[0]
    for i, rec in enumerate(records):
        w = f"{where}: grasp {i}"
        if not isinstance(rec, dict):
            raise ValueError(f"{w} is not an object")
        try:
            p = [_read_number(v, f"{w}.position") for v in rec["position"]]
            q = [_read_number(v, f"{w}.quaternion") for v in rec["quaternion"]]
            wd = _read_number(rec["width"], f"{w}.width")
            sc = _read_number(rec["score"], f"{w}.score")
            vl = rec["valid"]
        except (KeyError, TypeError) as e:
            raise ValueError(f"{w} is corrupt: missing or bad field {e}") from e
        if len(p) != 3 or len(q) != 4 or not isinstance(vl, bool):
            raise ValueError(f"{w} is corrupt: position needs 3 numbers, quaternion 4, valid a "
                             f"bool")
        if ("fingers" in rec) != has_fingers:
            raise ValueError(f"{w}: 'fingers' must be present in all grasps or none")
        if has_fingers:
            fingers.append([_read_number(v, f"{w}.fingers") for v in rec["fingers"]])
        pos.append(p)
        quat.append(q)
        width.append(wd)
        score.append(sc)
        valid.append(vl)
    shape = (*batch_shape, k)
    f32 = lambda a, extra=(): jnp.asarray(np.asarray(a, np.float32).reshape(*shape, *extra))
    fingers_arr = None
    if has_fingers:
        nf = {len(f) for f in fingers}
        if len(nf) != 1:
            raise ValueError(f"{where}: all grasps need the same number of finger values")
        fingers_arr = f32(fingers, (nf.pop(),))
    grasps = Grasps(
        position=f32(pos, (3,)),
        quaternion=f32(quat, (4,)),
        width=f32(width),
        score=f32(score),
        valid=jnp.asarray(np.asarray(valid, bool).reshape(shape)),
        fingers=fingers_arr,
    )
    if with_frame:
        return grasps, GraspsFrame(frame=frame_name, world_from_camera=pose)
    return grasps


def read_grasps_gripper(path: str | os.PathLike) -> GripperSpec | None:
    """The gripper stored in a grasps file by :func:`write_grasps_json`, or None if none was.

    Raises:
      FileNotFoundError; ValueError for a file that is not a jaxgrasp grasps file of a known
      version, or whose ``gripper`` entry is not a valid gripper (naming the field, see
      :func:`jaxgrasp.grippers.gripper_from_mapping`).
    """
    doc, where = _read_grasps_doc(path)
    if doc.get("gripper") is None:
        return None
    return gripper_from_mapping(doc["gripper"], source=f"{where}, its 'gripper'")


# ---------------------------------------------------------------------------------------------
# GraspNet-1Billion arrays


def to_graspnet_array(
    grasps: Grasps,
    *,
    height: Any = 0.02,
    depth: Any = 0.02,
    object_id: Any = -1,
    only_valid: bool = True,
    camera: Camera | None = None,
) -> np.ndarray:
    """Exports grasps as GraspNet-1Billion rows (see the module docstring for the mapping).

    graspnetAPI evaluates grasps in the camera frame of each view (OpenCV axes, the frame its
    ``create_point_cloud_from_depth_image`` builds); pass ``camera`` to get those rows.

    Args:
      grasps: ``Grasps`` of any batch shape (flattened in C order).
      camera: the camera the grasps were planned for (batch shape ``()`` or the grasps'
        batch shape). With ``camera.pose_known`` the grasps are taken to be in the world
        frame and are mapped into the camera frame (``inverse(world_from_camera)``); without
        a pose they are already in the camera frame (what the planners return) and are
        written as they are. None: rows in the grasps' own frame.
      height: GraspNet finger height (m), scalar or one per exported grasp.
      depth: GraspNet depth (m): how far the fingertips reach beyond the GraspNet translation
        along the approach; ``translation = position - depth * approach``. Scalar or per grasp.
      object_id: GraspNet object id, scalar or per exported grasp.
      only_valid: export only the valid grasps (default) or all of them.
    Returns:
      ``[N, 17]`` float32: ``[score, width, height, depth, rotation(9), translation(3),
      object_id]``, rotation row-major with columns (approach, binormal, minor).
    """
    f = _grasps_numpy(grasps)
    if camera is not None:
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
        if camera.pose_known:
            batch_shape = f["valid"].shape[:-1]
            world_from_camera = check_pose(camera.world_from_camera, "camera.world_from_camera")
            if world_from_camera.shape[:-2] not in ((), batch_shape):
                raise ValueError(f"camera: batch shape {world_from_camera.shape[:-2]} must be "
                                 f"() or the grasps' batch shape {batch_shape}")
            rot_t = np.swapaxes(world_from_camera[..., :3, :3], -1, -2)  # camera from world
            trans = world_from_camera[..., :3, 3]
            rot_t_k = np.broadcast_to(rot_t[..., None, :, :], (*f["valid"].shape, 3, 3))
            f["position"] = np.einsum("...ij,...j->...i", rot_t_k,
                                      f["position"] - trans[..., None, :])
            rot = np.asarray(quat_to_matrix(jnp.asarray(f["quaternion"])), np.float64)
            f["quaternion"] = np.asarray(matrix_to_quat(jnp.asarray(rot_t_k @ rot, jnp.float32)),
                                         np.float64)
    keep = f["valid"].reshape(-1) if only_valid else np.ones(f["valid"].size, bool)
    pos = f["position"].reshape(-1, 3)[keep]
    quat = f["quaternion"].reshape(-1, 4)[keep]
    n = pos.shape[0]
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))
            and np.all(np.linalg.norm(quat, axis=-1) > 1e-9)):
        raise ValueError("grasps: exported grasps need finite positions and non-zero "
                         "quaternions (pass only_valid=True or sanitise first)")

    def per_grasp(value, name):
        arr = np.asarray(value, np.float64)
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(f"{name} must be a scalar or have one value per exported grasp "
                             f"({n}), got shape {arr.shape}")
        return arr

    height = per_grasp(height, "height")
    depth = per_grasp(depth, "depth")
    object_id = per_grasp(object_id, "object_id")
    if not np.all(np.isfinite(depth)):
        raise ValueError("depth must be finite")
    # columns (z, x, y) = (approach, ...)
    rot = np.asarray(quat_to_matrix(jnp.asarray(quat)), np.float64) @ _JAX_TO_GRASPNET
    translation = pos - depth[:, None] * rot[:, :, 0]
    out = np.concatenate([
        f["score"].reshape(-1)[keep][:, None],
        f["width"].reshape(-1)[keep][:, None],
        height[:, None],
        depth[:, None],
        rot.reshape(n, 9),
        translation,
        object_id[:, None],
    ], axis=1)
    return out.astype(np.float32)


def from_graspnet_array(array: Any) -> Grasps:
    """Imports GraspNet-1Billion rows ``[N, 17]`` as ``Grasps`` with K = N (all valid).

    The rotation is re-orthonormalised (SVD) before conversion; ``position = translation +
    depth * approach``. Rows with non-finite numbers come back invalid.

    Raises:
      ValueError if ``array`` is not ``[N, 17]`` numbers.
    """

    arr = np.asarray(array)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number):
        raise TypeError(f"array must hold numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != GRASPNET_ARRAY_LEN:
        raise ValueError(f"array must be [N, {GRASPNET_ARRAY_LEN}] (GraspNet rows), got "
                         f"shape {arr.shape}")
    arr = arr.astype(np.float64)
    finite = np.all(np.isfinite(arr), axis=1)
    safe = np.where(finite[:, None], arr, 0.0)
    rot_gn = safe[:, 4:13].reshape(-1, 3, 3)
    rot_gn = np.where(finite[:, None, None], rot_gn, np.eye(3))
    u, _, vt = np.linalg.svd(rot_gn)
    rot_gn = u @ vt
    rot = rot_gn @ _JAX_TO_GRASPNET.T  # columns (x, y, z) of jaxgrasp
    det = np.linalg.det(rot)
    finite &= det > 0
    depth = safe[:, 3]
    position = safe[:, 13:16] + depth[:, None] * rot_gn[:, :, 0]
    quat = np.asarray(matrix_to_quat(jnp.asarray(rot, jnp.float32)))
    return Grasps(
        position=jnp.asarray(position, jnp.float32),
        quaternion=jnp.asarray(quat, jnp.float32),
        width=jnp.asarray(safe[:, 1], jnp.float32),
        score=jnp.asarray(safe[:, 0], jnp.float32),
        valid=jnp.asarray(finite),
    )


