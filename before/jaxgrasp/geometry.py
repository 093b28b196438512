"""Rotations (quaternions are w, x, y, z), grasp frames, deprojection and normals.

All functions are pure and broadcast over any leading batch axes; divisions and
normalisations use the double ``jnp.where`` so that gradients stay finite at singular points.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxgrasp.types import Camera, DepthBatch, PointCloud

XArray = Array | np.ndarray
"""The array types these functions take and give: each works on NumPy (host) or JAX arrays
(``_xp``); arguments may also be nested sequences (a quaternion tuple), read as NumPy."""

__all__ = [
    "axis_angle_to_quat",
    "deproject",
    "depth_to_pointcloud",
    "grasp_frame",
    "matrix_to_quat",
    "normals_from_depth",
    "quat_conjugate",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_matrix",
    "rotation_about_axis",
    "safe_norm",
    "safe_normalize",
    "transform_points",
]

_EPS = 1e-12


def _xp(*arrays):
    """NumPy for host arrays (NumPy or Python numbers), jax.numpy for anything else.

    The rotation helpers below are the library's only copy: they run on float64 NumPy
    arrays for scene building and the MuJoCo C path, and traced under jit for the planners.
    """
    host = all(isinstance(a, np.ndarray | np.generic | float | int | list | tuple)
               for a in arrays)
    return np if host else jnp


def safe_norm(
    x: Float[XArray, "*b n"] | Sequence, *, axis: int = -1, keepdims: bool = False
) -> XArray:
    """Euclidean norm with a finite gradient at 0 (double where)."""
    xp = _xp(x)
    x = xp.asarray(x)
    sq = xp.sum(x * x, axis=axis, keepdims=keepdims)
    nonzero = sq > _EPS
    return xp.where(nonzero, xp.sqrt(xp.where(nonzero, sq, 1.0)), 0.0)


def safe_normalize(x: Float[XArray, "*b n"] | Sequence, *, axis: int = -1) -> Float[XArray, "*b n"]:
    """x / |x|, returning 0 for a zero vector, with finite gradients."""
    xp = _xp(x)
    x = xp.asarray(x)
    sq = xp.sum(x * x, axis=axis, keepdims=True)
    nonzero = sq > _EPS
    inv = xp.where(nonzero, 1.0 / xp.sqrt(xp.where(nonzero, sq, 1.0)), 0.0)
    return x * inv


def _identity_quat_like(q):
    xp = _xp(q)
    return xp.concatenate([xp.ones_like(q[..., :1]), xp.zeros_like(q[..., 1:])], -1)


def quat_normalize(q: Float[XArray, "*b 4"] | Sequence) -> Float[XArray, "*b 4"]:
    """Unit quaternion; a zero quaternion becomes the identity."""
    xp = _xp(q)
    q = xp.asarray(q)
    unit = safe_normalize(q)
    is_zero = xp.sum(q * q, -1, keepdims=True) <= _EPS
    return xp.where(is_zero, _identity_quat_like(q), unit)


def quat_conjugate(q: Float[XArray, "*b 4"] | Sequence) -> Float[XArray, "*b 4"]:
    """Conjugate (the inverse of a unit quaternion)."""
    xp = _xp(q)
    q = xp.asarray(q)
    return q * xp.asarray([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_multiply(
    a: Float[XArray, "*b 4"] | Sequence, b: Float[XArray, "*b 4"] | Sequence
) -> Float[XArray, "*b 4"]:
    """Hamilton product a * b (apply b first, then a)."""
    xp = _xp(a, b)
    aw, ax, ay, az = xp.moveaxis(xp.asarray(a), -1, 0)
    bw, bx, by, bz = xp.moveaxis(xp.asarray(b), -1, 0)
    return xp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def quat_to_matrix(q: Float[XArray, "*b 4"] | Sequence) -> Float[XArray, "*b 3 3"]:
    """Rotation matrix of a (not necessarily unit) quaternion; normalised first."""
    xp = _xp(q)
    w, x, y, z = xp.moveaxis(quat_normalize(q), -1, 0)
    return xp.stack(
        [
            xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(r: Float[XArray, "*b 3 3"] | Sequence) -> Float[XArray, "*b 4"]:
    """Unit quaternion (w >= 0) of a rotation matrix (Shepperd's method, branch-free)."""
    xp = _xp(r)
    r = xp.asarray(r)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    cands = xp.stack(
        [
            xp.stack(
                [
                    1 + trace,
                    r[..., 2, 1] - r[..., 1, 2],
                    r[..., 0, 2] - r[..., 2, 0],
                    r[..., 1, 0] - r[..., 0, 1],
                ],
                -1,
            ),
            xp.stack(
                [
                    r[..., 2, 1] - r[..., 1, 2],
                    1 + m00 - m11 - m22,
                    r[..., 0, 1] + r[..., 1, 0],
                    r[..., 0, 2] + r[..., 2, 0],
                ],
                -1,
            ),
            xp.stack(
                [
                    r[..., 0, 2] - r[..., 2, 0],
                    r[..., 0, 1] + r[..., 1, 0],
                    1 - m00 + m11 - m22,
                    r[..., 1, 2] + r[..., 2, 1],
                ],
                -1,
            ),
            xp.stack(
                [
                    r[..., 1, 0] - r[..., 0, 1],
                    r[..., 0, 2] + r[..., 2, 0],
                    r[..., 1, 2] + r[..., 2, 1],
                    1 - m00 - m11 + m22,
                ],
                -1,
            ),
        ],
        -2,
    )  # [*b, 4, 4]: row k is 4*q_k*q (unnormalised), best conditioned where q_k is largest
    diag = xp.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = xp.argmax(diag, -1)
    q = xp.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = safe_normalize(q)
    return xp.where(q[..., :1] < 0, -q, q)


def quat_rotate(
    q: Float[XArray, "*b 4"] | Sequence, v: Float[XArray, "*b 3"] | Sequence
) -> Float[XArray, "*b 3"]:
    """Rotates vector(s) v by quaternion q."""
    xp = _xp(q, v)
    return xp.einsum("...ij,...j->...i", quat_to_matrix(q), xp.asarray(v))


def axis_angle_to_quat(
    axis: Float[XArray, "*b 3"] | Sequence, angle: Float[XArray, "*b"] | Sequence
) -> XArray:
    """Quaternion of a rotation by ``angle`` (radians) about ``axis`` (normalised here)."""
    xp = _xp(axis, angle)
    axis = safe_normalize(xp.asarray(axis, dtype=float) if xp is np else axis)
    half = 0.5 * xp.asarray(angle)
    return xp.concatenate([xp.cos(half)[..., None], xp.sin(half)[..., None] * axis], -1)


def rotation_about_axis(
    axis: Float[XArray, "*b 3"] | Sequence, angle: Float[XArray, "*b"] | Sequence
) -> XArray:
    """3x3 rotation by ``angle`` about ``axis``."""
    return quat_to_matrix(axis_angle_to_quat(axis, angle))


def grasp_frame(
    approach: Float[XArray, "*b 3"] | Sequence, closing: Float[XArray, "*b 3"] | Sequence
) -> Float[XArray, "*b 3 3"]:
    """World-from-grasp rotation whose columns are (x, y, z) of the grasp frame.

    z is the approach direction; x is the closing axis made orthogonal to z (Gram-Schmidt);
    y = z x x. When ``closing`` is parallel to ``approach`` a fallback axis orthogonal to z is
    used, so the result is always a proper rotation.

    Args:
      approach: ``[*b, 3]`` approach direction (palm towards object), any length.
      closing: ``[*b, 3]`` closing axis (finger 1 to finger 2), any length.
    Returns:
      ``[*b, 3, 3]`` rotation matrix.
    """
    z = safe_normalize(approach)
    x = closing - jnp.sum(closing * z, -1, keepdims=True) * z
    degenerate = jnp.sum(x * x, -1, keepdims=True) < 1e-10
    # Fallback: world x, or world y when z is close to world x.
    ex = jnp.broadcast_to(jnp.array([1.0, 0.0, 0.0], z.dtype), z.shape)
    ey = jnp.broadcast_to(jnp.array([0.0, 1.0, 0.0], z.dtype), z.shape)
    alt = jnp.where(jnp.abs(z[..., :1]) > 0.9, ey, ex)
    alt = alt - jnp.sum(alt * z, -1, keepdims=True) * z
    x = safe_normalize(jnp.where(degenerate, alt, x))
    y = jnp.cross(z, x)
    return jnp.stack([x, y, z], -1)


def transform_points(
    pose: Float[XArray, "*b 4 4"] | Sequence, points: Float[XArray, "*b N 3"] | Sequence
) -> XArray:
    """Applies a homogeneous pose to points ``[*b, N, 3]``."""
    rot = pose[..., None, :3, :3]
    return jnp.einsum("...ij,...j->...i", rot, points) + pose[..., None, :3, 3]


def _pixel_grid(height: int, width: int) -> tuple[Array, Array]:
    rows, cols = jnp.meshgrid(jnp.arange(height), jnp.arange(width), indexing="ij")
    return rows.astype(jnp.float32), cols.astype(jnp.float32)


def deproject(
    depth: Float[XArray, "*b H W"] | Sequence, camera: Camera, *, world: bool = False
) -> Float[XArray, "*b H W 3"]:
    """3D point of every pixel (camera frame, or world frame with ``world=True``).

    Pixels without a reading (0 or NaN) give the point at depth 0 (the camera centre);
    use :func:`depth_valid` or ``DepthBatch.valid`` to mask them.
    """
    height, width = depth.shape[-2:]
    rows, cols = _pixel_grid(height, width)
    rows = jnp.broadcast_to(rows, depth.shape)
    cols = jnp.broadcast_to(cols, depth.shape)
    d = jnp.where(jnp.isfinite(depth) & (depth > 0), depth, 0.0)
    fx = camera.fx[..., None, None]
    fy = camera.fy[..., None, None]
    cx = camera.cx[..., None, None]
    cy = camera.cy[..., None, None]
    x = (cols - cx) * d / fx
    y = (rows - cy) * d / fy
    pts = jnp.stack([x, y, d], -1)
    if world:
        pose = camera.world_from_camera
        pts = jnp.einsum("...ij,...hwj->...hwi", pose[..., :3, :3], pts)
        pts = pts + pose[..., None, None, :3, 3]
    return pts


def depth_valid(depth: Float[XArray, "*b H W"] | Sequence) -> Bool[XArray, "*b H W"]:
    """Pixels with a reading: finite and > 0."""
    return jnp.isfinite(depth) & (depth > 0)


def normals_from_depth(
    depth: Float[XArray, "*b H W"] | Sequence, camera: Camera, *, world: bool = False
) -> tuple[Float[XArray, "*b H W 3"], Bool[XArray, "*b H W"]]:
    """Unit surface normals from central differences of the deprojected points.

    n = (P[v, u+1] - P[v, u-1]) x (P[v+1, u] - P[v-1, u]), oriented towards the camera.
    A normal is valid only where the pixel and its four neighbours have readings.

    Returns:
      (normals ``[*b, H, W, 3]``, valid ``[*b, H, W]``); invalid normals are 0.
    """
    pts = deproject(depth, camera)
    ok = depth_valid(depth)
    pad_pts = jnp.pad(pts, [(0, 0)] * (pts.ndim - 3) + [(1, 1), (1, 1), (0, 0)], mode="edge")
    pad_ok = jnp.pad(ok, [(0, 0)] * (ok.ndim - 2) + [(1, 1), (1, 1)], constant_values=False)
    du = pad_pts[..., 1:-1, 2:, :] - pad_pts[..., 1:-1, :-2, :]
    dv = pad_pts[..., 2:, 1:-1, :] - pad_pts[..., :-2, 1:-1, :]
    n = jnp.cross(du, dv)
    # Orient towards the camera: n . (0 - P) >= 0.
    facing = jnp.sum(n * pts, -1, keepdims=True) > 0
    n = jnp.where(facing, -n, n)
    n = safe_normalize(n)
    neigh_ok = (
        ok
        & pad_ok[..., 1:-1, 2:]
        & pad_ok[..., 1:-1, :-2]
        & pad_ok[..., 2:, 1:-1]
        & pad_ok[..., :-2, 1:-1]
    )
    valid = neigh_ok & (jnp.sum(n * n, -1) > 0.5)
    n = jnp.where(valid[..., None], n, 0.0)
    if world:
        rot = camera.world_from_camera[..., :3, :3]
        n = jnp.einsum("...ij,...hwj->...hwi", rot, n)
    return n, valid


def depth_to_pointcloud(batch: DepthBatch, *, world: bool = True) -> PointCloud:
    """Flattens a depth batch to a padded point cloud of N = H*W points with normals.

    Args:
      batch: depth ``[*b, H, W]`` and camera.
      world: points and normals in the world frame (default) or the camera frame.
    Returns:
      PointCloud with points/normals ``[*b, H*W, 3]`` and valid ``[*b, H*W]``.
    """
    pts = deproject(batch.depth, batch.camera, world=world)
    normals, nvalid = normals_from_depth(batch.depth, batch.camera, world=world)
    valid = batch.valid
    shape = batch.depth.shape
    n = shape[-2] * shape[-1]
    return PointCloud(
        points=pts.reshape(*shape[:-2], n, 3),
        normals=jnp.where(nvalid[..., None], normals, 0.0).reshape(*shape[:-2], n, 3),
        valid=valid.reshape(*shape[:-2], n),
    )
