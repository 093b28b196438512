"""Pictures of grasps: a PNG of a depth map with grasps drawn, and a GLB 3D scene (trimesh).

Both are plain NumPy/OpenCV/Pillow/trimesh at the boundary (no JAX tracing) and write their
file atomically (temp file in the same folder, fsync, ``os.replace``).

The grasps picture (:func:`draw_grasps_png`), laid out for a reader who has not seen one:
  - a header band: planner, status (and the reason when not OK), how many grasps are valid,
    the gripper, and the simulated outcomes when there are any;
  - the depth map as a grey ramp (:func:`shade_depth`): far (the table) light, near (the
    objects) dark, depth edges darker still, no reading black; grey so that it never clashes
    with the grasp colours;
  - each of the ``top`` best valid grasps projected through the camera: its two finger pads
    (filled boxes of ``finger_thickness`` x ``pad_width``), the closing line between the
    contacts, and the approach marker (a tick from ``approach_tick`` behind the origin to a
    ring on the origin), its rank number beside it; every shape outlined in black;
  - a legend panel: one row per drawn grasp (rank, score, width, outcome) and a key to the
    shapes and colours.
Colours come from the Okabe-Ito palette, readable with the common colour-vision deficiencies:
without simulation the colour tells the grasps apart (by rank, the rank number is printed
too); with simulation it is the outcome under the strict rule (the ``failure`` codes are
``Outcomes.failure``; the papers' rule, ``Outcomes.success_paper``, is not drawn): sky blue
for a success, vermillion for a failure (its class printed in the label), white for a grasp
that was not simulated. Never red
against green alone.

GLB scene (:func:`write_scene_glb`): the objects of a :class:`~jaxgrasp.scene.spec.SceneSpec`
(boxes, spheres, capsules, cylinders and convex mesh pieces, placed by their
``PlacedObject`` pose), the table, any extra meshes (such as :func:`depth_mesh`, the depth
map as a surface when there is no scene), and a gripper marker per valid grasp: two finger
boxes, a palm box and an approach stick, coloured as in the PNG, in the gripper convention
of the baselines (pads centred on the origin along z, palm ``finger_depth`` behind the
fingertips).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.io import atomic_write_bytes
from jaxgrasp.scene.build import TABLE_THICKNESS
from jaxgrasp.types import Camera, Failure, Grasps, Reason, Status

__all__ = [
    "FAILURE_RGB", "NOT_SIMULATED", "NOT_SIMULATED_RGB", "PALETTE_RGB", "PANEL_WIDTH",
    "SUCCESS_RGB", "colorize_depth", "depth_mesh", "draw_grasps_png", "grasp_colour",
    "gripper_marker", "header_height", "header_lines", "key_lines", "legend_rows",
    "project_points", "shade_depth", "write_scene_glb",
]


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


# Okabe-Ito colours (RGB), safe for the common colour-vision deficiencies.
PALETTE_RGB: tuple[tuple[int, int, int], ...] = (
    (230, 159, 0),  # orange
    (86, 180, 233),  # sky blue
    (0, 158, 115),  # bluish green
    (240, 228, 66),  # yellow
    (204, 121, 167),  # reddish purple
    (0, 114, 178),  # blue
    (213, 94, 0),  # vermillion
)
SUCCESS_RGB: tuple[int, int, int] = (86, 180, 233)  # sky blue
FAILURE_RGB: tuple[int, int, int] = (213, 94, 0)  # vermillion
NOT_SIMULATED_RGB = (255, 255, 255)
NOT_SIMULATED = -1
"""``failure`` value of a grasp that was not simulated."""

_HEADER_BG, _PANEL_BG = (32, 32, 32), (246, 246, 246)
PANEL_WIDTH = 400
"""Width in pixels of the legend panel right of the depth picture."""
_FONT_SIZE = 15
_LINE = 20


def _support_height(depth: np.ndarray, ok: np.ndarray) -> np.ndarray | None:
    """``[H, W]`` how far each reading lies in front of the dominant plane, as a fraction of
    its depth (0 on the plane, > 0 nearer the camera); None when no plane dominates.

    Shading only: a plane seen through a pinhole camera has an inverse depth linear in the
    pixel coordinates, so a trimmed least-squares fit of ``1/d = a u + b v + c`` (five
    rounds, keeping the readings within 1.5 % of the fit) finds the table, and the fit's
    residual ``1 - d / d_plane`` tells objects from it. The planners' support plane is
    :mod:`jaxgrasp.perception`'s; this does not replace it.
    """
    v, u = np.nonzero(ok)
    inv = 1.0 / depth[ok]
    design = np.stack([u, v, np.ones_like(u)], -1).astype(np.float64)
    keep = np.ones(inv.shape, bool)
    for _ in range(5):
        if keep.sum() < 3:
            return None
        coef, *_ = np.linalg.lstsq(design[keep], inv[keep], rcond=None)
        keep = np.abs(design @ coef / inv - 1.0) < 0.015
    if keep.mean() < 0.3:
        return None
    rows, cols = np.indices(depth.shape)
    plane_inv = coef[0] * cols + coef[1] * rows + coef[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok & (plane_inv > 0), depth * plane_inv - 1.0, 0.0) * -1.0


def shade_depth(depth: Any) -> np.ndarray:
    """RGB uint8 image ``[H, W, 3]`` of a depth map as a grey ramp.

    Where a support plane dominates the view (the table, see :func:`_support_height`) the
    grey follows the height in front of it: the table light (grey 225), objects darker the
    more they stand out (down to grey 70 at the 99th percentile). Otherwise it follows the
    depth: far light, near dark, over the 1st-99th percentile of the readings. No reading
    (0 or NaN) is white (255), lighter than any reading.
    """
    depth = np.asarray(depth, np.float64)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth must be a non-empty [H, W] array, got shape {depth.shape}")
    ok = np.isfinite(depth) & (depth > 0)
    img = np.full((*depth.shape, 3), 255, np.uint8)
    if not ok.any():
        return img
    height = _support_height(depth, ok)
    if height is not None:
        top = max(float(np.percentile(height[ok], 99.0)), 0.02)
        t = 1.0 - np.clip(height / top, 0.0, 1.0)  # table -> 1, tallest -> 0
        t = np.where(height > 0.01, 0.8 * t, 1.0)  # a clear step from the table to objects
    else:
        lo, hi = np.percentile(depth[ok], [1.0, 99.0])
        t = np.clip((np.where(ok, depth, hi) - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    grey = 70.0 + 155.0 * t
    img[...] = np.clip(grey, 0, 255).astype(np.uint8)[..., None]
    img[~ok] = 255
    return img


def colorize_depth(depth: Any) -> np.ndarray:
    """BGR uint8 image ``[H, W, 3]`` of a depth map: :func:`shade_depth` (grey, so the same
    in BGR and RGB)."""
    return shade_depth(depth)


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


def _best_first(score: np.ndarray, valid: np.ndarray) -> list[int]:
    """Indices of the valid grasps, best score first (stable)."""
    return [int(i) for i in np.argsort(-np.where(valid, score, -np.inf), kind="stable")
            if valid[i]]


def _failure_name(code: int) -> str:
    """``success``, a failure class (``slip``...), or ``not simulated``."""
    if code == NOT_SIMULATED:
        return "not simulated"
    if code == Failure.NONE:
        return "success"
    try:
        return Failure(code).name.lower().replace("_", " ")
    except ValueError:
        return f"failure {code}"


def grasp_colour(rank: int, *, failure: int | None = None) -> tuple[int, int, int]:
    """RGB of a drawn grasp: by outcome when it was simulated (``failure`` a Failure code or
    :data:`NOT_SIMULATED`), else by rank (palette cycled)."""
    if failure is None:
        return PALETTE_RGB[rank % len(PALETTE_RGB)]
    if failure == NOT_SIMULATED:
        return NOT_SIMULATED_RGB
    return SUCCESS_RGB if failure == Failure.NONE else FAILURE_RGB


def _enum_name(enum_type, value) -> str | None:
    """The enum member's name, ``code N`` for an unknown code, None for None."""
    if value is None:
        return None
    value = int(np.asarray(value).reshape(()))
    try:
        return enum_type(value).name
    except ValueError:
        return f"code {value}"


_REASON_TEXT = {
    "EMPTY_DEPTH": "no pixel of the depth map has a reading",
    "NON_FINITE_DEPTH": "the depth map holds +-inf",
    "NEGATIVE_DEPTH": "the depth map holds readings below zero",
    "DEPTH_NOT_METRES": "readings far beyond a tabletop: millimetres stored as metres?",
    "BAD_CAMERA": "non-finite or non-positive intrinsics, or a pose that is not rigid",
    "NO_SUPPORT_PLANE": "no camera pose given and no support plane found",
    "BAD_IMAGE": "the binary image holds no object",
    "BAD_SURFACES": "the part description has no usable surface",
    "NO_CANDIDATES": "the planner's first stage produced no candidate",
    "ALL_REJECTED": "every candidate was rejected by a later stage",
}


def header_lines(*, planner: str | None, status: Any, reason: Any, num_valid: int,
                 num_grasps: int, gripper: str | None = None,
                 failure: Sequence[int] | None = None) -> list[str]:
    """The header text of the grasps picture (one string per line).

    Args:
      planner: planner name (None: not shown).
      status: :class:`~jaxgrasp.types.Status` or its int code (None: not shown).
      reason: :class:`~jaxgrasp.types.Reason` or its int code (None or NONE: not shown).
      num_valid, num_grasps: valid grasps out of all returned.
      gripper: gripper name.
      failure: Failure codes of the drawn grasps (:data:`NOT_SIMULATED` where not simulated);
        None when nothing was simulated.
    """
    first = []
    if planner:
        first.append(f"planner {planner}")
    name = _enum_name(Status, status)
    if name is not None:
        first.append(f"status {name}")
    first.append(f"{num_valid} valid of {num_grasps} grasps")
    if gripper:
        first.append(f"gripper {gripper}")
    lines = ["  |  ".join(first)]
    why = _enum_name(Reason, reason)
    if why is not None and why != "NONE":
        text = _REASON_TEXT.get(why, why.lower().replace("_", " "))
        lines.append(f"reason {why}: {text}")
    if failure is not None:
        codes = [int(f) for f in failure if int(f) != NOT_SIMULATED]
        if codes:
            ok = sum(c == Failure.NONE for c in codes)
            kinds: dict[str, int] = {}
            for c in codes:
                if c != Failure.NONE:
                    kinds[_failure_name(c)] = kinds.get(_failure_name(c), 0) + 1
            detail = "".join(f", {n} {k}" for k, n in sorted(kinds.items()))
            lines.append(f"simulated {len(codes)} of the drawn grasps: {ok} success"
                         f"{detail}")
    if num_valid == 0:
        lines.append("no valid grasp to draw")
    return lines


def legend_rows(order: Sequence[int], score: Any, width: Any, *,
                failure: Sequence[int] | None = None) -> list[tuple[tuple[int, int, int], str]]:
    """(RGB colour, text) of each drawn grasp, best first: rank, score, width, outcome.

    Args:
      order: indices of the drawn grasps, best first.
      score, width: ``[K]`` of all grasps.
      failure: ``[K]`` Failure code per grasp (:data:`NOT_SIMULATED` where not simulated), or
        None when nothing was simulated.
    """
    score, width = np.asarray(score, np.float64), np.asarray(width, np.float64)
    rows = []
    for rank, i in enumerate(order):
        f = None if failure is None else int(failure[i])
        text = f"#{rank + 1}  score {score[i]:.3g}  width {100 * width[i]:.1f} cm"
        if f is not None:
            text += f"  {_failure_name(f)}"
        rows.append((grasp_colour(rank, failure=f), text))
    return rows


def key_lines(*, simulated: bool) -> list[str]:
    """The fixed part of the legend: what the shapes, colours and greys mean."""
    lines = ["boxes: the two finger pads", "line: closing axis (contact to contact)",
             "ring + tick: grasp centre, approach", "  comes from the tick's end",
             "number: rank (1 = best score)"]
    if simulated:
        lines += ["colour (strict rule): sky blue", "  = success, vermillion = failure",
                  "  (class named),",
                  "  white = not simulated"]
    else:
        lines += ["colour: one per grasp (by rank)"]
    lines += ["depth: light = table, darker = higher", "  above it, white = no reading"]
    return lines


def _font(size: int):
    """Pillow's scalable default font."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def draw_grasps_png(
    path: str | os.PathLike,
    depth: Any,
    camera: Camera,
    grasps: Grasps,
    *,
    gripper: GripperSpec,
    top: int = len(PALETTE_RGB),
    planner: str | None = None,
    status: Any = None,
    reason: Any = None,
    failure: Any = None,
    approach_tick: float = 0.03,
    scale: int | None = None,
) -> np.ndarray:
    """Draws the best valid grasps over the shaded depth map, with header and legend; a PNG.

    Args:
      path: output ``.png``.
      depth: ``[H, W]`` metres (0/NaN = no reading).
      camera: the un-batched camera of the depth map (grasps are in its world frame; with no
        known pose that is the camera frame).
      grasps: un-batched ``Grasps`` ``[K]``, in the camera's world frame.
      gripper: the gripper (pad sizes of the drawn fingers; its name in the header).
      top: how many of the best valid grasps to draw (default 7: one colour each).
      planner, status, reason: shown in the header (status / reason: enum or int code).
      failure: ``[K]`` :class:`~jaxgrasp.types.Failure` code per grasp from a simulation,
        :data:`NOT_SIMULATED` (-1) where a grasp was not simulated; None: no simulation.
      approach_tick: length (m) of the approach tick behind the grasp origin.
      scale: integer up-scaling of the depth map before drawing (default: so that its short
        side is at least 480 pixels).
    Returns:
      The BGR image that was written: a header band of ``header_height(...)`` rows above the
      ``[H * scale, W * scale]`` depth picture and a legend panel to its right.
    """
    import cv2
    from PIL import Image, ImageDraw

    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if np.shape(camera.fx) != ():
        raise ValueError(f"camera must be un-batched, got batch shape {np.shape(camera.fx)}")
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    depth = np.asarray(depth)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth: shape {depth.shape} does not match camera (height, width) "
                         f"({camera.height}, {camera.width})")
    if isinstance(top, bool) or not isinstance(top, int) or top < 0:
        raise ValueError(f"top must be an int >= 0, got {top!r}")
    g = _grasps_arrays(grasps)
    k = g["valid"].shape[0]
    if failure is not None:
        failure = np.asarray(failure).reshape(-1)
        if failure.shape != (k,) or not np.issubdtype(failure.dtype, np.integer):
            raise ValueError(f"failure must be [K] = [{k}] integer Failure codes (-1 = not "
                             f"simulated), got shape {failure.shape} dtype {failure.dtype}")
    if scale is None:
        scale = max(1, int(np.ceil(480 / min(depth.shape))))
    if isinstance(scale, bool) or not isinstance(scale, int) or scale < 1:
        raise ValueError(f"scale must be an int >= 1, got {scale!r}")

    img = shade_depth(depth)
    if scale != 1:
        img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale),
                         interpolation=cv2.INTER_NEAREST)
    order = _best_first(g["score"], g["valid"])[:top]

    def px(p):
        return (int(round((p[0] + 0.5) * scale - 0.5)), int(round((p[1] + 0.5) * scale - 0.5)))

    t, pw = gripper.finger_thickness, gripper.pad_width
    labels = []
    for rank in reversed(range(len(order))):  # best drawn last, on top
        i = order[rank]
        rot, pos, w = g["rotation"][i], g["position"][i], g["width"][i]
        x, y, z = rot[:, 0], rot[:, 1], rot[:, 2]
        pads = [pos + s * (w / 2 + t / 2) * x + a * (t / 2) * x + b * (pw / 2) * y
                for s in (-1.0, 1.0) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        pts3 = np.stack([*pads, pos - 0.5 * w * x, pos + 0.5 * w * x,
                         pos - approach_tick * z, pos])
        uv, front = project_points(pts3, camera)
        if not front.all():
            continue
        colour = grasp_colour(rank, failure=None if failure is None else int(failure[i]))
        best = rank == 0
        line = 3 if best else 2
        quads = [np.array([px(p) for p in uv[j:j + 4]], np.int32) for j in (0, 4)]
        c1, c2, back, origin = (px(p) for p in uv[8:])
        for col, extra in (((0, 0, 0), 2), (colour, 0)):  # black outline, then colour
            cv2.line(img, c1, c2, col, line + extra, cv2.LINE_AA)
            cv2.line(img, back, origin, col, line + extra, cv2.LINE_AA)
            for quad in quads:
                if extra:
                    cv2.polylines(img, [quad], True, col, 1 + extra, cv2.LINE_AA)
                else:
                    cv2.fillConvexPoly(img, quad, col, cv2.LINE_AA)
            cv2.circle(img, origin, 5 + (1 if best else 0), col, line + extra, cv2.LINE_AA)
        tip, other = (c2, c1) if c2[0] >= c1[0] else (c1, c2)  # label beyond the right pad
        out_dir = np.subtract(tip, other, dtype=np.float64)
        out_dir /= max(float(np.linalg.norm(out_dir)), 1e-9)
        labels.append((rank, colour, (int(tip[0] + 12 * out_dir[0]),
                                      int(tip[1] + 12 * out_dir[1]))))

    simulated = failure is not None
    head = header_lines(planner=planner, status=status, reason=reason,
                        num_valid=int(g["valid"].sum()), num_grasps=k, gripper=gripper.name,
                        failure=None if failure is None else [failure[i] for i in order])
    rows = legend_rows(order, g["score"], g["width"], failure=failure)
    keys = key_lines(simulated=simulated)
    panel_w = PANEL_WIDTH
    head_h = header_height(len(head))
    h_img, w_img = img.shape[:2]
    panel_h = 16 + _LINE * (len(rows) + len(keys) + 3)
    canvas = np.zeros((head_h + max(h_img, panel_h), w_img + panel_w, 3), np.uint8)
    canvas[:head_h] = _HEADER_BG
    canvas[head_h:, w_img:] = _PANEL_BG
    canvas[head_h:head_h + h_img, :w_img] = img
    canvas[head_h + h_img:, :w_img] = _PANEL_BG

    pil = Image.fromarray(canvas)
    draw = ImageDraw.Draw(pil)
    font, bold = _font(_FONT_SIZE), _font(_FONT_SIZE + 3)
    for n, text in enumerate(head):
        draw.text((10, 6 + _LINE * n), text, fill=(255, 255, 255), font=font)
    for rank, colour, (u, v) in reversed(labels):
        draw.text((u, head_h + v), str(rank + 1), fill=colour, font=bold, anchor="lm",
                  stroke_width=2, stroke_fill=(0, 0, 0))
    x0, y = w_img + 12, head_h + 10
    draw.text((x0, y), "grasps, best first" if rows else "no grasp drawn", fill=(0, 0, 0),
              font=font)
    y += _LINE
    for colour, text in rows:
        draw.rectangle((x0, y + 3, x0 + 14, y + 15), fill=colour, outline=(0, 0, 0))
        draw.text((x0 + 22, y), text, fill=(0, 0, 0), font=font)
        y += _LINE
    y += _LINE
    for text in keys:
        draw.text((x0, y), text, fill=(60, 60, 60), font=font)
        y += _LINE
    out = cv2.cvtColor(np.asarray(pil), cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", out)
    if not ok:
        raise ValueError(f"could not encode {str(path)!r} as PNG")
    atomic_write_bytes(path, data.tobytes())
    return out


def header_height(num_lines: int) -> int:
    """Rows of the header band of a picture with ``num_lines`` header lines."""
    return 12 + _LINE * num_lines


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


def depth_mesh(depth: Any, camera: Camera, *, max_side: int = 320,
               edge_jump: float = 0.03):
    """The depth map as a grey triangle mesh in the camera's world frame (trimesh).

    Pixels are taken every ``ceil(max(H, W) / max_side)`` rows and columns; two triangles
    join each 2x2 block of valid readings unless their depths differ by more than
    ``edge_jump`` times the nearest one (a depth edge, not a surface). Vertex greys follow
    :func:`shade_depth` (far light, near dark).

    Args:
      depth: ``[H, W]`` metres (0/NaN = no reading).
      camera: the un-batched camera of the depth map.
    Returns:
      ``trimesh.Trimesh`` (empty when there is no reading).
    """
    import trimesh

    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    depth = np.asarray(depth, np.float64)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth: shape {depth.shape} does not match camera (height, width) "
                         f"({camera.height}, {camera.width})")
    step = max(1, int(np.ceil(max(depth.shape) / max_side)))
    rows, cols = np.arange(0, depth.shape[0], step), np.arange(0, depth.shape[1], step)
    d = depth[np.ix_(rows, cols)]
    ok = np.isfinite(d) & (d > 0)
    v, u = np.meshgrid(rows.astype(np.float64), cols.astype(np.float64), indexing="ij")
    z = np.where(ok, d, 0.0)
    cam = np.stack([(u - float(camera.cx)) * z / float(camera.fx),
                    (v - float(camera.cy)) * z / float(camera.fy), z], -1).reshape(-1, 3)
    pose = np.asarray(camera.world_from_camera, np.float64)
    verts = cam @ pose[:3, :3].T + pose[:3, 3]
    h, w = d.shape
    idx = np.arange(h * w).reshape(h, w)
    a, b, c, e = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    quad = np.stack([d[:-1, :-1], d[:-1, 1:], d[1:, :-1], d[1:, 1:]], -1)
    quad_ok = ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:]
    with np.errstate(invalid="ignore"):
        smooth = (np.nanmax(quad, -1) - np.nanmin(quad, -1)) <= edge_jump * np.nanmin(quad, -1)
    keep = (quad_ok & smooth).reshape(-1)
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3)[keep],
                            np.stack([b, c, e], -1).reshape(-1, 3)[keep]])
    grey = shade_depth(d).reshape(-1, 3)
    colours = np.concatenate([grey, np.full((grey.shape[0], 1), 255, np.uint8)], -1)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, vertex_colors=colours, process=False)
    mesh.remove_unreferenced_vertices()
    return mesh


def write_scene_glb(
    path: str | os.PathLike,
    scene: Any,
    grasps: Grasps,
    *,
    gripper: GripperSpec,
    object_meshes: Iterable[Any] | None = None,
    top: int | None = None,
    failure: Any = None,
) -> Path:
    """Writes a GLB of the scene with a gripper marker at each valid grasp.

    Args:
      path: output ``.glb``.
      scene: a :class:`~jaxgrasp.scene.spec.SceneSpec` (objects and table) or None.
      grasps: un-batched ``Grasps`` ``[K]`` in the world frame.
      gripper: the parallel-jaw gripper whose markers are drawn.
      object_meshes: extra ``trimesh.Trimesh`` objects (world frame) to include.
      top: draw only the ``top`` best valid grasps (default all valid).
      failure: ``[K]`` Failure codes from a simulation (:data:`NOT_SIMULATED` where not
        simulated) to colour the markers by outcome; None: coloured by rank, as in the PNG.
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
    if failure is not None:
        failure = np.asarray(failure).reshape(-1)
        if failure.shape != g["valid"].shape or not np.issubdtype(failure.dtype, np.integer):
            raise ValueError(f"failure must be [K] = [{g['valid'].shape[0]}] integer Failure "
                             f"codes, got shape {failure.shape} dtype {failure.dtype}")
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
        if len(mesh.faces):  # an empty mesh (a depth map with no reading) adds nothing
            out.add_geometry(mesh.copy(), node_name=f"mesh{k}", geom_name=f"mesh{k}")
    order = _best_first(g["score"], g["valid"])
    if top is not None:
        order = order[:top]
    for rank, i in enumerate(order):
        pose = np.eye(4)
        pose[:3, :3] = g["rotation"][i]
        pose[:3, 3] = g["position"][i]
        rgb = grasp_colour(rank, failure=None if failure is None else int(failure[i]))
        parts = gripper_marker(gripper, float(g["width"][i]),
                               rgba=(*(c / 255.0 for c in rgb), 1.0))
        marker = trimesh.util.concatenate(parts)
        marker.apply_transform(pose)
        out.add_geometry(marker, node_name=f"grasp{rank}", geom_name=f"grasp{rank}")
    if len(out.geometry) == 0:  # an empty GLB is not loadable by most viewers
        out.add_geometry(trimesh.creation.box(extents=[1e-3] * 3), node_name="origin",
                         geom_name="origin")
    data = out.export(file_type="glb")
    return atomic_write_bytes(path, data)
