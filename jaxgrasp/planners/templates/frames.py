"""Candidate frames (paper section 2.2): hull facets facing the viewpoint, height axes and
the r rotations about each."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

__all__ = ["candidate_frames", "facet_frames", "frame_from_facet", "rotation_frames"]


def _reference_axis(normal: np.ndarray) -> np.ndarray:
    """World x (or y when the normal is near x) made orthogonal to ``normal``."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    ref = ref - ref.dot(normal) * normal
    return ref / np.linalg.norm(ref)


def facet_frames(
    points: np.ndarray, viewpoint: np.ndarray, *, max_facets: int, tile: float = 0.005
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hull facets facing the viewpoint, largest first (NumPy/scipy, outside jit).

    Args:
      points: ``[N, 3]`` object points (valid ones only).
      viewpoint: ``[3]``.
      max_facets: F, the padded size.
      tile: tile size; facets with a normal within 10 degrees of a kept one and a centre
        within 1.5 tiles of it are dropped as duplicates.
    Returns:
      (centres ``[F, 3]``, outward normals ``[F, 3]``, valid ``[F]``).
    """
    from scipy.spatial import ConvexHull, QhullError

    centres = np.zeros((max_facets, 3))
    normals = np.tile(np.array([0.0, 0.0, 1.0]), (max_facets, 1))
    valid = np.zeros(max_facets, bool)
    pts = np.asarray(points, np.float64)
    pts = pts[np.all(np.isfinite(pts), 1)]
    if len(pts) < 4:
        return centres, normals, valid
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return centres, normals, valid
    tri = pts[hull.simplices]  # [S, 3, 3]
    cen = tri.mean(1)
    nrm = hull.equations[:, :3]  # outward unit normals
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    facing = np.sum(nrm * (np.asarray(viewpoint)[None] - cen), 1) > 0
    order = [i for i in np.argsort(-area) if facing[i]]
    kept: list[int] = []
    for i in order:
        dup = any(
            nrm[i].dot(nrm[j]) > np.cos(np.deg2rad(10.0))
            and np.linalg.norm(cen[i] - cen[j]) < 1.5 * tile
            for j in kept
        )
        if not dup:
            kept.append(i)
        if len(kept) == max_facets:
            break
    k = len(kept)
    centres[:k] = cen[kept]
    normals[:k] = nrm[kept]
    valid[:k] = True
    return centres, normals, valid


def candidate_frames(
    points: np.ndarray, viewpoint: np.ndarray, *, max_facets: int, tile: float = 0.005
) -> tuple[np.ndarray, np.ndarray]:
    """World-from-template frames (rotation 0) of the facets facing the viewpoint.

    Returns:
      (frames ``[F, 4, 4]``, valid ``[F]``); z of each frame is the outward facet normal,
      x the world x (or y) axis made orthogonal to it.
    """
    centres, normals, valid = facet_frames(points, viewpoint, max_facets=max_facets, tile=tile)
    frames = np.stack([frame_from_facet(c, n) for c, n in zip(centres, normals)])
    return frames.astype(np.float32), valid


def frame_from_facet(centre: np.ndarray | Sequence[float], normal: np.ndarray | Sequence[float]
                     ) -> np.ndarray:
    """World-from-template ``[4, 4]`` at ``centre`` with z = ``normal`` (rotation 0)."""
    z = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    x = _reference_axis(z)
    frame = np.eye(4)
    frame[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    frame[:3, 3] = centre
    return frame


def rotation_frames(frame: Float[Array, "4 4"], num_rotations: int) -> Float[Array, "R 4 4"]:
    """The ``num_rotations`` frames rotated about the frame's z axis by 2 pi k / r."""
    angles = 2.0 * jnp.pi * jnp.arange(num_rotations, dtype=jnp.float32) / num_rotations
    c, s = jnp.cos(angles), jnp.sin(angles)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    rz = jnp.stack(
        [jnp.stack([c, -s, zero], -1), jnp.stack([s, c, zero], -1),
         jnp.stack([zero, zero, one], -1)], -2,
    )  # [R, 3, 3]
    rot = jnp.einsum("ij,rjk->rik", frame[:3, :3], rz)
    out = jnp.zeros((num_rotations, 4, 4), frame.dtype).at[:, :3, :3].set(rot)
    out = out.at[:, :3, 3].set(jnp.broadcast_to(frame[:3, 3], (num_rotations, 3)))
    return out.at[:, 3, 3].set(1.0)


