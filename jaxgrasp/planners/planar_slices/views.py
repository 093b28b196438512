"""Stages 1-2 of seed 002: the dense depth map and its rotated slices (one scene).

Klingbeil et al. 2011, section III-A: the depth map is made dense (downsample, fill, smooth:
:func:`jaxgrasp.perception.depth_fill.dense_depth`), deprojected with normals, and resampled
on one square canvas per search angle (:func:`rotate_maps`). :func:`camera_view` prepares the
camera's own map; :func:`top_view` a virtual top-down orthographic map of the scene (the
default view, see the package docstring). Every function works on one scene.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxgrasp.geometry import deproject, normals_from_depth, safe_normalize
from jaxgrasp.perception.depth_fill import dense_depth, working_camera
from jaxgrasp.planners.planar_slices.config import PlanarSlicesConfig
from jaxgrasp.types import Camera

__all__ = [
    "Canvas",
    "camera_view",
    "canvas_size",
    "downsample_factor",
    "rotate_maps",
    "bin_view",
    "top_view",
    "view_rotation",
]


class Canvas(NamedTuple):
    """Rotated maps of one scene: one square canvas per search angle.

    depth ``[A, D, D]`` (dense, smoothed), points/normals ``[A, D, D, 3]`` (camera frame),
    contact ``[A, D, D]`` (a contact may go there: measured, normal valid, inside the image),
    hole ``[A, D, D]`` (inside the image but not measured).
    """

    depth: Float[Array, "A D D"]
    points: Float[Array, "A D D 3"]
    normals: Float[Array, "A D D 3"]
    contact: Bool[Array, "A D D"]
    hole: Bool[Array, "A D D"]



# ----------------------------------------------------------------------------- stage 1-2


def canvas_size(height: int, width: int, *, canvas: str = "full") -> int:
    """Side of the square canvas of an ``height x width`` image.

    ``canvas="full"``: ``ceil(hypot(h, w))``, which holds any rotation of the whole image;
    ``"inscribed"``: ``max(h, w)``, which holds every rotation of the disc of diameter
    ``max(h, w)`` about the image centre (the image's corners outside that disc are searched
    only at the angles that keep them on the canvas: 0 and 90 degrees for a square).
    """
    if canvas == "full":
        return int(math.ceil(math.hypot(height, width)))
    if canvas == "inscribed":
        return int(max(height, width))
    raise ValueError(f"canvas must be 'full' or 'inscribed', got {canvas!r}")


def downsample_factor(config: PlanarSlicesConfig, width: int) -> int:
    """The camera view's block size: ``config.downsample``, or ``max(1, round(W / 160))`` for 0."""
    return config.downsample or max(1, int(round(width / 160)))


def camera_view(depth: Float[Array, "H W"], camera: Camera, *, config: PlanarSlicesConfig):
    """Dense depth, points, normals and masks of one scene at the working resolution.

    Returns:
      (dense ``[h, w]``, points ``[h, w, 3]``, normals ``[h, w, 3]`` (camera frame, towards the
      camera), contact mask ``[h, w]``, measured mask ``[h, w]``, working camera).
    """
    factor = downsample_factor(config, depth.shape[-1])
    dense, measured, known = dense_depth(
        depth, factor=factor, iterations=config.fill_iterations,
        sigma=config.smooth_sigma, radius=config.smooth_radius)
    h, w = dense.shape
    cam = working_camera(camera, factor, h, w)
    dense = jnp.where(known, dense, jnp.max(dense))
    points = deproject(dense, cam)
    normals, normal_ok = normals_from_depth(dense, cam)
    contact = measured & normal_ok
    return dense, points, normals, contact, measured, cam


def view_rotation(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """World-from-view rotation ``[3, 3]`` of a virtual orthographic view (NumPy, static).

    Tilt 0 is the top view (x_v = world x, y_v = -world y, z_v = world down); a tilt of beta
    degrees turns the view axis z_v by beta away from world down towards the horizontal
    direction ``(cos az, sin az, 0)``: the virtual camera looks down and along ``az``, so a
    grasp approaching along z_v comes from the side opposite ``az``, beta off the vertical.
    """
    top = np.diag([1.0, -1.0, -1.0])
    b, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    k = np.array([math.sin(a), -math.cos(a), 0.0])  # rotation axis (horizontal)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    turn = np.eye(3) + math.sin(b) * kx + (1.0 - math.cos(b)) * kx @ kx
    if tilt_deg == 0.0:
        turn = np.eye(3)
    return turn @ top


def top_view(depth: Float[Array, "H W"], camera: Camera, grid_resolution: Float[Array, ""], *,
             config: PlanarSlicesConfig, rotation=None):
    """:func:`camera_view` for the top view: a virtual orthographic camera looking down.

    ``grid_resolution`` (metres per cell) is traced: a new camera distance reuses the compiled
    planner; the grid's side ``config.grid_size`` is static. ``rotation`` (world-from-view
    ``[3, 3]``, :func:`view_rotation`; default the top view) turns the virtual camera: a
    tilted view (``config.view_azimuths``) searches the same points seen along an oblique axis.

    The world points are binned on the grid (nearest point to the virtual camera per cell,
    the highest in the top view; cells without a point are holes), then filled and smoothed
    like a depth map. Contacts may go on measured cells,
    or also (``config.top_contacts="filled"``, with ``top_fill="lowest"``) on unseen cells
    filled from their lowest seen neighbour: the table in a wall's shadow, behind the far
    side of an object, where the finger that closes on that wall goes down. The virtual camera
    frame has (top view) x_v = world x, y_v = -world y, z_v = depth below a plane 10 cm above
    the nearest point, so the planner's "depth" is height measured downwards.

    Returns:
      (dense ``[G, G]``, points ``[G, G, 3]`` and normals (virtual frame, normals up),
      contact mask, measured mask, world-from-virtual pose ``[4, 4]``).
    """
    size, res = config.grid_size, grid_resolution
    rot = jnp.asarray(view_rotation(0.0, 0.0) if rotation is None else rotation, jnp.float32)
    valid = jnp.isfinite(depth) & (depth > 0)
    pts = _view_points(jnp.where(valid, depth, 0.0), camera, rot)
    raw, measured, x0, y0, near = bin_view(pts, valid, res, size)
    seen = measured
    if config.top_fill in ("shadow", "lowest"):
        fill_from = measured
        if config.top_fill == "shadow":
            # holes in the camera's shadow take the top of the volume the camera cannot see;
            # the rest, as with "lowest", their lowest known neighbour
            eye = _view_points_of(camera.world_from_camera[:3, 3], rot)
            occ = shadow_top(raw, measured, eye - jnp.stack([x0, y0, near]), res,
                             steps=config.shadow_steps)
            raw = jnp.where(measured, raw, jnp.where(jnp.isfinite(occ), occ, 0.0))
            fill_from = measured | jnp.isfinite(occ)
        raw, filled = _fill_lowest(raw, fill_from, config.fill_iterations)
        raw = jnp.where(filled, raw, 0.0)
        if config.top_contacts == "filled":
            seen = filled
    dense, _, known = dense_depth(raw, factor=1, iterations=config.fill_iterations,
                                  sigma=config.smooth_sigma, radius=config.smooth_radius)
    dense = jnp.where(known, dense, jnp.max(dense))
    rows, cols = jnp.meshgrid(jnp.arange(size), jnp.arange(size), indexing="ij")
    xv = x0 + (cols.astype(jnp.float32) + 0.5) * res
    yv = y0 + (rows.astype(jnp.float32) + 0.5) * res
    points = jnp.stack([xv, yv, dense], -1)
    pad = jnp.pad(points, ((1, 1), (1, 1), (0, 0)), mode="edge")
    du = pad[1:-1, 2:] - pad[1:-1, :-2]
    dv = pad[2:, 1:-1] - pad[:-2, 1:-1]
    normal = jnp.cross(du, dv)
    normal = jnp.where(normal[..., 2:] > 0, -normal, normal)  # towards the virtual camera
    normal = safe_normalize(normal)
    border = (rows > 0) & (rows < size - 1) & (cols > 0) & (cols < size - 1)
    normal_ok = border & known & (jnp.sum(normal * normal, -1) > 0.5)
    normal = jnp.where(normal_ok[..., None], normal, 0.0)
    pose = jnp.eye(4, dtype=jnp.float32).at[:3, :3].set(rot).at[:3, 3].set(rot[:, 2] * near)
    return dense, points, normal, seen & normal_ok, measured, pose


def _view_points(depth, camera: Camera, rot):
    """The camera's world points in the view frame (``R^T p``), ``[H, W, 3]``."""
    return _view_points_of(deproject(depth, camera, world=True), rot)


def _view_points_of(pts, rot):
    """World points ``[..., 3]`` in the frame of world-from-view ``rot``: ``R^T p``."""
    return jnp.stack([pts[..., 0] * rot[0, k] + pts[..., 1] * rot[1, k]
                      + pts[..., 2] * rot[2, k] for k in range(3)], -1)


def bin_view(pts: Float[Array, "H W 3"], valid: Bool[Array, "H W"], res, size: int):
    """Orthographic binning of view-frame points on a ``size x size`` grid of cell ``res``.

    The grid is centred on the valid points' mean (x, y); each cell keeps the smallest z
    (nearest to the virtual camera). Returns (raw ``[G, G]`` = z - near (0 where unseen),
    measured ``[G, G]``, x0, y0 (the grid's corner), near = min z - 0.1 (the view plane)).
    NumPy reference: ``tests/reference_planar_slices.py:bin_view``.
    """
    weight = valid.astype(pts.dtype)
    count = jnp.maximum(jnp.sum(weight), 1.0)
    centre_x = jnp.sum(weight * pts[..., 0]) / count
    centre_y = jnp.sum(weight * pts[..., 1]) / count
    x0 = centre_x - 0.5 * size * res
    y0 = centre_y - 0.5 * size * res
    col = jnp.floor((pts[..., 0] - x0) / res).astype(jnp.int32)
    row = jnp.floor((pts[..., 1] - y0) / res).astype(jnp.int32)
    inside = valid & (row >= 0) & (row < size) & (col >= 0) & (col < size)
    flat = jnp.where(inside, row * size + col, size * size)
    nearest = jnp.full(size * size + 1, jnp.inf).at[flat.reshape(-1)].min(
        jnp.where(inside, pts[..., 2], jnp.inf).reshape(-1))[:-1].reshape(size, size)
    measured = jnp.isfinite(nearest)
    near = jnp.min(jnp.where(measured, nearest, 1e3)) - 0.1
    raw = jnp.where(measured, nearest - near, 0.0)
    return raw, measured, x0, y0, near


def shadow_top(depth: Float[Array, "G G"], measured: Bool[Array, "G G"], eye: Float[Array, " 3"],
               res, *, steps: int) -> Float[Array, "G G"]:
    """The top of the volume the camera cannot see above each cell of a top view (inf where
    a cell's column is not in a shadow), as a depth below the view plane.

    Cell (r, c) has its centre at ((c + 0.5) res, (r + 0.5) res) and the camera is at
    ``eye`` = (x, y, depth) in the same grid frame (its depth negative: above the plane). The
    ray from the cell's column at depth z to the camera passes over the cell at horizontal
    distance s towards the camera at depth z + (z_eye - z) s / D (D: the cell's horizontal
    distance to the camera); a measured cell there of depth d blocks it when d is above
    that, i.e. when z > z*(s) = (d D - z_eye s) / (D - s). The column is hidden below
    min over s of z*(s), s = res, 2 res, ... ``steps`` res (nearest cell; s < D). A surface
    in a shadow may be anywhere below that, so a planner that fills the shadow with it
    assumes the least free space: the far flank of a lying cylinder that an oblique camera
    sees only down to its upper half. Ours (the papers' planner saw a PR2 head camera's
    cloud; they do not say how unseen space was treated). NumPy reference:
    ``tests/reference_planar_slices.py:shadow_top``.
    """
    size = depth.shape[0]
    rows, cols = jnp.meshgrid(jnp.arange(size), jnp.arange(size), indexing="ij")
    x = (cols.astype(jnp.float32) + 0.5) * res
    y = (rows.astype(jnp.float32) + 0.5) * res
    dx, dy = eye[0] - x, eye[1] - y
    dist = jnp.sqrt(dx * dx + dy * dy)
    ux, uy = dx / jnp.maximum(dist, 1e-9), dy / jnp.maximum(dist, 1e-9)

    def one(k):
        s = k.astype(jnp.float32) * res
        c = jnp.floor((x + s * ux) / res).astype(jnp.int32)
        r = jnp.floor((y + s * uy) / res).astype(jnp.int32)
        inside = (r >= 0) & (r < size) & (c >= 0) & (c < size) & (s < dist)
        rc, cc = jnp.clip(r, 0, size - 1), jnp.clip(c, 0, size - 1)
        d = depth[rc, cc]
        ok = inside & measured[rc, cc] & ((r != rows) | (c != cols))
        z = (d * dist - eye[2] * s) / jnp.maximum(dist - s, 1e-9)
        return jnp.where(ok, z, jnp.inf)

    return jnp.min(jax.vmap(one)(jnp.arange(1, steps + 1)), 0)


def _fill_lowest(depth, known, iterations: int):
    """Fills unknown cells with the deepest (lowest) known 3x3 neighbour, ``iterations`` times.

    Unseen cells of the top view (inside cavities, behind silhouettes) are taken to be as low
    as their lowest seen neighbour instead of an average that bridges walls and floor.
    """

    def step(carry, _):
        d, k = carry
        pad_d = jnp.pad(jnp.where(k, d, -jnp.inf), 1, constant_values=-jnp.inf)
        h, w = d.shape
        nb = jnp.stack([pad_d[r:r + h, c:c + w] for r in range(3) for c in range(3)], 0)
        deepest = jnp.max(nb, 0)
        fill = ~k & jnp.isfinite(deepest)
        return (jnp.where(fill, deepest, d), k | fill), None

    (d, k), _ = jax.lax.scan(step, (depth, known), None, length=max(iterations, 1))
    return d, k


def _rotation_indices(height: int, width: int, angle_deg: float, size: int):
    """Nearest source pixel (row, col) and inside-mask of every canvas pixel (NumPy, static)."""
    a = math.radians(angle_deg)
    centre = 0.5 * (size - 1)
    dr, dq = np.meshgrid(np.arange(size) - centre, np.arange(size) - centre, indexing="ij")
    rows = 0.5 * (height - 1) + math.cos(a) * dr - math.sin(a) * dq
    cols = 0.5 * (width - 1) + math.sin(a) * dr + math.cos(a) * dq
    ri = np.floor(rows + 0.5).astype(np.int32)
    ci = np.floor(cols + 0.5).astype(np.int32)
    inside = (ri >= 0) & (ri < height) & (ci >= 0) & (ci < width)
    return np.clip(ri, 0, height - 1), np.clip(ci, 0, width - 1), inside


def rotate_maps(dense, points, normals, contact, measured, *, config: PlanarSlicesConfig):
    """Resamples the maps of one scene on one square canvas per search angle (nearest).

    Returns:
      :class:`Canvas` with arrays ``[A, D, D, ...]``, D = :func:`canvas_size` of
      ``config.canvas`` (:meth:`PlanarSlicesConfig.canvas_kind`).
    """
    h, w = dense.shape
    size = canvas_size(h, w, canvas=config.canvas_kind())
    idx = [_rotation_indices(h, w, a, size) for a in config.angles]
    rows = jnp.asarray(np.stack([i[0] for i in idx]))
    cols = jnp.asarray(np.stack([i[1] for i in idx]))
    inside = jnp.asarray(np.stack([i[2] for i in idx]))
    return Canvas(
        depth=jnp.where(inside, dense[rows, cols], 0.0),
        points=jnp.where(inside[..., None], points[rows, cols], 0.0),
        normals=jnp.where(inside[..., None], normals[rows, cols], 0.0),
        contact=inside & contact[rows, cols],
        hole=inside & ~measured[rows, cols],
    )
