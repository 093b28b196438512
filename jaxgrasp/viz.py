"""Pictures of grasps: a PNG of a depth map with grasps drawn, and a GLB 3D scene (trimesh).

Both functions are plain NumPy/OpenCV/trimesh at the boundary (no JAX tracing) and write
their file atomically (temp file in the same folder, fsync, ``os.replace``).

Drawing conventions (``draw_grasps_png``): the depth map is colour-mapped with
``cv2.applyColorMap`` (near = warm, far = cool, no reading = black). Each valid grasp among the
``top`` best is drawn with its two contacts (origin +- width/2 along the grasp x axis,
projected through the camera), the closing-axis line between them, a tick from the approach
side (origin - ``approach_tick`` along z) to the origin, and its score as text. The best grasp
is drawn thicker in white; the others in a colour from red (low score) to green (high).

GLB scene (``write_scene_glb``): the objects of a :class:`~jaxgrasp.scene.spec.SceneSpec`
(boxes, spheres, capsules, cylinders and convex mesh pieces, placed by their
``PlacedObject`` pose), the table, any extra meshes, and a gripper marker per valid grasp: two
finger boxes, a palm box and an approach stick, coloured by score (red low, green high), in
the gripper convention of the baselines (pads centred on the origin along z, palm
``finger_depth`` behind the fingertips).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.io import atomic_write_bytes
from jaxgrasp.scene.build import TABLE_THICKNESS
from jaxgrasp.types import Camera, Grasps

__all__ = ["colorize_depth", "draw_grasps_png", "gripper_marker", "project_points",
           "write_scene_glb"]


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[N, 3, 3]`` of quaternions ``[N, 4]`` (w, x, y, z)."""
    q = np.asarray(q, np.float64).reshape(-1, 4)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(norm > 1e-12, q / np.maximum(norm, 1e-12), [1.0, 0.0, 0.0, 0.0])
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _grasps_arrays(grasps: Grasps) -> dict[str, np.ndarray]:
    """Un-batched grasp fields as NumPy (``[K, ...]``), with a clear error for batches."""
    if not isinstance(grasps, Grasps):
        raise TypeError(f"grasps must be a Grasps, got {type(grasps).__name__}")
    valid = np.asarray(grasps.valid, bool)
    if valid.ndim != 1:
        raise ValueError(f"grasps must be un-batched ([K]), got valid shape {valid.shape}")
    out = {
        "position": np.asarray(grasps.position, np.float64).reshape(-1, 3),
        "rotation": _quat_to_matrix(np.asarray(grasps.quaternion)),
        "width": np.asarray(grasps.width, np.float64).reshape(-1),
        "score": np.asarray(grasps.score, np.float64).reshape(-1),
    }
    finite = (np.all(np.isfinite(out["position"]), -1) & np.isfinite(out["width"])
              & np.all(np.isfinite(np.asarray(grasps.quaternion, np.float64)), -1))
    out["valid"] = valid & finite
    return out


def colorize_depth(depth: Any) -> np.ndarray:
    """BGR uint8 image ``[H, W, 3]`` of a depth map (near warm, far cool, holes black)."""
    import cv2

    depth = np.asarray(depth, np.float64)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth must be a non-empty [H, W] array, got shape {depth.shape}")
    ok = np.isfinite(depth) & (depth > 0)
    img = np.zeros((*depth.shape, 3), np.uint8)
    if ok.any():
        lo, hi = depth[ok].min(), depth[ok].max()
        scaled = (hi - np.where(ok, depth, hi)) / max(hi - lo, 1e-9)  # near -> 1
        grey = np.clip(scaled * 255.0, 0, 255).astype(np.uint8)
        img = cv2.applyColorMap(grey, cv2.COLORMAP_JET)
        img[~ok] = 0
    return img


def project_points(points: Any, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``[N, 2]`` (u, v) of world points, and whether each is in front."""
    pose = np.asarray(camera.world_from_camera, np.float64)
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    cam = (pts - pose[:3, 3]) @ pose[:3, :3]  # R^T (p - t)
    front = cam[:, 2] > 1e-6
    z = np.where(front, cam[:, 2], 1.0)
    u = float(camera.fx) * cam[:, 0] / z + float(camera.cx)
    v = float(camera.fy) * cam[:, 1] / z + float(camera.cy)
    return np.stack([u, v], -1), front


def _score_colour(t: float) -> tuple[int, int, int]:
    """BGR from red (t = 0) to green (t = 1)."""
    t = float(np.clip(t, 0.0, 1.0))
    return (0, int(255 * t), int(255 * (1 - t)))


def _normalised_scores(score: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Scores of valid grasps mapped to [0, 1] (1 for a single or constant score)."""
    out = np.ones_like(score)
    s = score[valid & np.isfinite(score)]
    if s.size and s.max() > s.min():
        out = (score - s.min()) / (s.max() - s.min())
    return np.where(np.isfinite(out), out, 0.0)


def draw_grasps_png(
    path: str | os.PathLike,
    depth: Any,
    camera: Camera,
    grasps: Grasps,
    *,
    top: int = 10,
    approach_tick: float = 0.03,
    scale: int | None = None,
) -> np.ndarray:
    """Draws the best valid grasps over the colour-mapped depth map and writes a PNG.

    Args:
      path: output ``.png``.
      depth: ``[H, W]`` metres (0/NaN = no reading).
      camera: the un-batched camera of the depth map (grasps are in its world frame).
      grasps: un-batched ``Grasps`` ``[K]`` in the world frame.
      top: how many of the best valid grasps to draw.
      approach_tick: length (m) of the approach tick behind the grasp origin.
      scale: integer up-scaling of the image before drawing (default: so that the short side
        is at least 480 pixels).
    Returns:
      The BGR image ``[H * scale, W * scale, 3]`` that was written.
    """
    import cv2

    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if np.shape(camera.fx) != ():
        raise ValueError(f"camera must be un-batched, got batch shape {np.shape(camera.fx)}")
    depth = np.asarray(depth)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth: shape {depth.shape} does not match camera (height, width) "
                         f"({camera.height}, {camera.width})")
    if isinstance(top, bool) or not isinstance(top, int) or top < 0:
        raise ValueError(f"top must be an int >= 0, got {top!r}")
    g = _grasps_arrays(grasps)
    img = colorize_depth(depth)
    if scale is None:
        scale = max(1, int(np.ceil(480 / min(depth.shape))))
    if scale != 1:
        img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale),
                         interpolation=cv2.INTER_NEAREST)
    order = [i for i in np.argsort(-np.where(g["valid"], g["score"], -np.inf), kind="stable")
             if g["valid"][i]][:top]
    norm = _normalised_scores(g["score"], g["valid"])

    def px(p):
        return (int(round((p[0] + 0.5) * scale - 0.5)), int(round((p[1] + 0.5) * scale - 0.5)))

    for rank in reversed(range(len(order))):  # best drawn last, on top
        i = order[rank]
        rot, pos, w = g["rotation"][i], g["position"][i], g["width"][i]
        pts3 = np.stack([pos - 0.5 * w * rot[:, 0], pos + 0.5 * w * rot[:, 0],
                         pos - approach_tick * rot[:, 2], pos])
        uv, front = project_points(pts3, camera)
        if not front.all():
            continue
        best = rank == 0
        colour = (255, 255, 255) if best else _score_colour(norm[i])
        thick = 3 if best else 1
        c1, c2, back, origin = (px(p) for p in uv)
        cv2.line(img, c1, c2, colour, thick, cv2.LINE_AA)
        cv2.line(img, back, origin, colour, thick, cv2.LINE_AA)
        for c in (c1, c2):
            cv2.circle(img, c, 3 + thick, colour, -1 if best else thick, cv2.LINE_AA)
        cv2.putText(img, f"{g['score'][i]:.2f}", (origin[0] + 6, origin[1] - 6),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    ok, data = cv2.imencode(".png", img)
    if not ok:
        raise ValueError(f"could not encode {str(path)!r} as PNG")
    atomic_write_bytes(path, data.tobytes())
    return img


# ---------------------------------------------------------------------------------------------
# GLB scene


def _pose_matrix(pos, quat) -> np.ndarray:
    """4x4 pose from a position and a (w, x, y, z) quaternion."""
    m = np.eye(4)
    m[:3, :3] = _quat_to_matrix(np.asarray(quat, np.float64))[0]
    m[:3, 3] = pos
    return m


def _geom_mesh(geom):
    """A trimesh of one GeomSpec in its geom frame."""
    import trimesh

    s = geom.size
    if geom.kind == "box":
        return trimesh.creation.box(extents=[2 * s[0], 2 * s[1], 2 * s[2]])
    if geom.kind == "sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=s[0])
    if geom.kind == "capsule":
        return trimesh.creation.capsule(height=2 * s[1], radius=s[0], count=[16, 16])
    if geom.kind == "cylinder":
        return trimesh.creation.cylinder(radius=s[0], height=2 * s[1], sections=24)
    if geom.kind == "mesh":
        return trimesh.convex.convex_hull(np.asarray(geom.vertices, np.float64))
    raise ValueError(f"unknown geom kind {geom.kind!r}")


def _coloured(mesh, rgba):
    """Sets a uniform face colour (RGBA in [0, 1])."""
    mesh.visual.face_colors = np.clip(np.asarray(rgba, np.float64) * 255, 0, 255).astype(
        np.uint8)
    return mesh


def gripper_marker(gripper: GripperSpec, width: float, *, rgba) -> list:
    """Finger, palm and approach-stick boxes of a parallel-jaw marker in the grasp frame."""
    import trimesh

    t, pw, depth = gripper.finger_thickness, gripper.pad_width, gripper.finger_depth
    z_tip = gripper.pad_height / 2
    parts = []
    for sign in (-1.0, 1.0):
        finger = trimesh.creation.box(extents=[t, pw, depth])
        finger.apply_translation([sign * (width / 2 + t / 2), 0.0, z_tip - depth / 2])
        parts.append(finger)
    palm_x = max(gripper.palm_size[0], width + 2 * t)
    palm_z = gripper.palm_size[2]
    palm = trimesh.creation.box(extents=[palm_x, gripper.palm_size[1], palm_z])
    palm.apply_translation([0.0, 0.0, z_tip - depth - palm_z / 2])
    parts.append(palm)
    stick_len = 0.06
    stick = trimesh.creation.box(extents=[0.006, 0.006, stick_len])
    stick.apply_translation([0.0, 0.0, z_tip - depth - palm_z - stick_len / 2])
    parts.append(stick)
    return [_coloured(p, rgba) for p in parts]


def write_scene_glb(
    path: str | os.PathLike,
    scene: Any,
    grasps: Grasps,
    *,
    gripper: GripperSpec,
    object_meshes: Iterable[Any] | None = None,
    top: int | None = None,
) -> Path:
    """Writes a GLB of the scene with a gripper marker at each valid grasp.

    Args:
      path: output ``.glb``.
      scene: a :class:`~jaxgrasp.scene.spec.SceneSpec` (objects and table) or None.
      grasps: un-batched ``Grasps`` ``[K]`` in the world frame.
      gripper: the parallel-jaw gripper whose markers are drawn.
      object_meshes: extra ``trimesh.Trimesh`` objects (world frame) to include.
      top: draw only the ``top`` best valid grasps (default all valid).
    Returns:
      The path written.
    """
    import trimesh

    from jaxgrasp.scene.spec import SceneSpec

    if scene is not None and not isinstance(scene, SceneSpec):
        raise TypeError(f"scene must be a SceneSpec or None, got {type(scene).__name__}")
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    g = _grasps_arrays(grasps)
    out = trimesh.Scene()
    if scene is not None:
        hx, hy = scene.table_half_size
        table = trimesh.creation.box(extents=[2 * hx, 2 * hy, TABLE_THICKNESS])
        table.apply_translation([0.0, 0.0, scene.table_height - TABLE_THICKNESS / 2])
        out.add_geometry(_coloured(table, (0.6, 0.6, 0.6, 1.0)), node_name="table",
                         geom_name="table")
        for i, placed in enumerate(scene.objects):
            body = _pose_matrix(placed.pos, placed.quat)
            for j, geom in enumerate(placed.spec.geoms):
                mesh = _coloured(_geom_mesh(geom), placed.spec.rgba)
                mesh.apply_transform(body @ _pose_matrix(geom.pos, geom.quat))
                name = f"object{i}_geom{j}"
                out.add_geometry(mesh, node_name=name, geom_name=name)
    for k, mesh in enumerate(object_meshes or ()):
        if not isinstance(mesh, trimesh.Trimesh):
            raise TypeError(f"object_meshes[{k}] must be a trimesh.Trimesh, got "
                            f"{type(mesh).__name__}")
        out.add_geometry(mesh.copy(), node_name=f"mesh{k}", geom_name=f"mesh{k}")
    order = [i for i in np.argsort(-np.where(g["valid"], g["score"], -np.inf), kind="stable")
             if g["valid"][i]]
    if top is not None:
        order = order[:top]
    norm = _normalised_scores(g["score"], g["valid"])
    for rank, i in enumerate(order):
        t = norm[i]
        pose = np.eye(4)
        pose[:3, :3] = g["rotation"][i]
        pose[:3, 3] = g["position"][i]
        parts = gripper_marker(gripper, float(g["width"][i]), rgba=(1.0 - t, t, 0.1, 1.0))
        marker = trimesh.util.concatenate(parts)
        marker.apply_transform(pose)
        out.add_geometry(marker, node_name=f"grasp{rank}", geom_name=f"grasp{rank}")
    if len(out.geometry) == 0:  # an empty GLB is not loadable by most viewers
        out.add_geometry(trimesh.creation.box(extents=[1e-3] * 3), node_name="origin",
                         geom_name="origin")
    data = out.export(file_type="glb")
    return atomic_write_bytes(path, data)
