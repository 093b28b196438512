"""Candidate height axes inside jit: a fixed-size convex hull (paper section 2.2).

The paper takes height axes from the convex hull facets of each object's points that face
the viewpoint. :func:`jaxgrasp.planners.templates.frames.facet_frames` computes them with
scipy (Qhull) outside jit; :func:`hull_facets` computes the same facets as a pure, jittable
and vmappable function of fixed shapes, so that ``prepare`` needs no Python loop over the
objects and no host round trip:

1. Hull vertices from support points: for ``num_directions`` fixed unit directions d (a
   Fibonacci sphere) the point maximising ``p . d`` is a hull vertex; the ``max_vertices``
   points that are the support point of the most directions are kept (``lax.top_k``).
   Then, ``refinements`` times, as quickhull does: the farthest point beyond each facet
   that steps 2-3 rank but that is not one of all the points (below) is made a vertex
   (a vertex can have a normal cone too narrow for any sampled direction).
2. Facets by brute force over the kept vertices: a triangle (i, j, k) of them is a facet of
   their hull when every kept vertex lies on one side of its plane (within a relative
   tolerance); its outward normal points away from them. All ``C(M, 3)`` triangles are
   tested at once; the ``num_ranked`` largest facing ones are then checked against every
   point (a vertex that step 1 missed would lie beyond a false facet) and dropped if one
   lies beyond.
3. As :func:`facet_frames`: facets whose outward normal faces the viewpoint (``n . (v - c) >
   0``), largest area first, dropping a facet whose normal is within 10 degrees of a kept
   one's and whose centre lies within 1.5 tiles of it, at most ``max_facets`` of them.

Exactness (tested against scipy.spatial.ConvexHull in tests/test_templates_hull.py): the
result is scipy's whenever the hull has at most ``max_vertices`` vertices, each the support
point of at least one sampled direction, and no four vertices are coplanar. Otherwise it is
a subset of the true facets (every facet returned is one of the points' hull: a facet
with a missed vertex is missing, and such vertices have normal cones narrower than the
directions' spacing, about 4.5 degrees for 2048 directions), and on a
coplanar face (a box's top) the triangles of every triangulation of its vertices pass the
test where Qhull keeps one triangulation: the area ranking then sees the face's largest
triangles, and the duplicate rule keeps those more than 1.5 tiles apart. The ranking looks
at the ``num_ranked`` largest facing triangles (at least ``4 * max_facets``).
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Bool, Float

__all__ = ["HULL_DIRECTIONS", "HULL_VERTICES", "hull_facets", "hull_frames"]

HULL_DIRECTIONS = 2048
"""Sampled directions of the support-point step (about 4.5 degrees apart)."""
HULL_VERTICES = 48
"""Hull vertices kept (``C(48, 3)`` = 17296 triangles tested)."""
_DUPLICATE_COS = float(np.cos(np.deg2rad(10.0)))
_RELATIVE_TOLERANCE = 1e-5  # side test: |n . (p - a)| <= 1e-5 |n| (object extent)


@functools.cache
def _fibonacci_sphere(n: int) -> np.ndarray:
    """``[n, 3]`` unit vectors spread evenly over the sphere (float32)."""
    i = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1).astype(np.float32)


@functools.cache
def _triangles(m: int) -> np.ndarray:
    """``[C(m, 3), 3]`` int32 index triples i < j < k."""
    return np.asarray(list(itertools.combinations(range(m), 3)), np.int32).reshape(-1, 3)


def hull_facets(
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    viewpoint: Float[Array, " 3"],
    *,
    max_facets: int,
    tile: float | Array = 0.005,
    num_directions: int = HULL_DIRECTIONS,
    max_vertices: int = HULL_VERTICES,
    num_ranked: int | None = None,
    refinements: int = 2,
) -> tuple[Float[Array, "F 3"], Float[Array, "F 3"], Bool[Array, " F"]]:
    """Hull facets facing the viewpoint, largest first (pure; see the module docstring).

    Args:
      points: ``[N, 3]`` object points; valid ``[N]`` (non-finite points count as invalid).
      viewpoint: ``[3]``.
      max_facets: F, the padded size (static).
      tile: tile size of the duplicate rule (a scalar, traced or not).
      num_directions, max_vertices, num_ranked, refinements: the sizes of steps 1-3
        (static).
    Returns:
      (centres ``[F, 3]``, outward unit normals ``[F, 3]``, valid ``[F]``), as
      :func:`~jaxgrasp.planners.templates.frames.facet_frames`: zero centres and +z normals
      in the padding; nothing valid for fewer than 4 points or a flat point set (where
      Qhull fails).
    """
    points = jnp.asarray(points, jnp.float32)
    valid = jnp.asarray(valid, bool) & jnp.all(jnp.isfinite(points), -1)
    points = jnp.where(valid[:, None], points, 0.0)
    n_points = points.shape[0]
    m = min(max_vertices, n_points)
    count = jnp.sum(valid)
    centre = jnp.sum(points, 0) / jnp.maximum(count, 1).astype(jnp.float32)
    local = jnp.where(valid[:, None], points - centre[None, :], 0.0)
    # 1. support points of the sampled directions
    dirs = jnp.asarray(_fibonacci_sphere(num_directions))
    proj = jnp.where(valid[:, None], local @ dirs.T, -jnp.inf)  # [N, S]
    support = jnp.argmax(proj, 0)
    hits = jnp.zeros((n_points,), jnp.int32).at[support].add(1)
    hits = jnp.where(valid, hits, 0)
    vp_local = jnp.asarray(viewpoint, jnp.float32) - centre
    ranked = min(len(_triangles(m)), num_ranked or max(64, 4 * max_facets))
    rank = functools.partial(_ranked_facets, local, valid, vp_local, count, m=m,
                             ranked=ranked)
    for _ in range(refinements):  # quickhull's step: a point beyond a facet is a vertex
        score, index = lax.top_k(hits, m)
        _, _, _, far, missed = rank(index, score > 0)
        hits = hits.at[far].add(jnp.where(missed, n_points * num_directions, 0))
    score, index = lax.top_k(hits, m)
    cand_c, cand_n, cand_ok, _, _ = rank(index, score > 0)
    cand_c = cand_c + centre[None, :]
    tile = jnp.asarray(tile, jnp.float32)

    def step(i, state):
        kept_c, kept_n, kept_ok, num = state
        near = ((kept_n @ cand_n[i] > _DUPLICATE_COS)
                & (jnp.sqrt(jnp.sum((kept_c - cand_c[i][None, :]) ** 2, -1)) < 1.5 * tile))
        take = cand_ok[i] & ~jnp.any(kept_ok & near) & (num < max_facets)
        slot = jnp.minimum(num, max_facets - 1)
        kept_c = jnp.where(take, kept_c.at[slot].set(cand_c[i]), kept_c)
        kept_n = jnp.where(take, kept_n.at[slot].set(cand_n[i]), kept_n)
        kept_ok = jnp.where(take, kept_ok.at[slot].set(True), kept_ok)
        return kept_c, kept_n, kept_ok, num + take.astype(jnp.int32)

    init = (jnp.zeros((max_facets, 3), jnp.float32),
            jnp.tile(jnp.array([0.0, 0.0, 1.0], jnp.float32), (max_facets, 1)),
            jnp.zeros((max_facets,), bool), jnp.int32(0))
    kept_c, kept_n, kept_ok, _ = lax.fori_loop(0, ranked, step, init)
    return kept_c, kept_n, kept_ok


def _ranked_facets(local, valid, vp_local, count, index, vertex_ok, *, m: int, ranked: int):
    """Steps 2 and 3a on vertices ``local[index]``: the ``ranked`` largest facing facets of
    their hull (centres and outward normals in the centred frame), whether each is a facet
    of all the points, and the farthest point beyond each that is not."""
    v = local[index]  # [M, 3]
    tri = jnp.asarray(_triangles(m))
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    normal = jnp.cross(b - a, c - a)  # [T, 3], |normal| = twice the area
    norm = jnp.sqrt(jnp.sum(normal * normal, -1))
    extent = jnp.max(jnp.where(valid[:, None], jnp.abs(local), 0.0))
    tol = _RELATIVE_TOLERANCE * norm * jnp.maximum(extent, 1e-9)
    side = v @ normal.T - jnp.sum(normal * a, -1)[None, :]  # [M, T]
    above = jnp.any(vertex_ok[:, None] & (side > tol[None, :]), 0)
    below = jnp.any(vertex_ok[:, None] & (side < -tol[None, :]), 0)
    tri_ok = (vertex_ok[tri[:, 0]] & vertex_ok[tri[:, 1]] & vertex_ok[tri[:, 2]]
              & (norm > 1e-12))
    solid = jnp.any(tri_ok & (above | below)) & (count >= 4)  # not flat: Qhull succeeds
    is_facet = tri_ok & ~(above & below) & solid
    safe = jnp.where(norm > 0, norm, 1.0)[:, None]
    outward = jnp.where(above[:, None], -normal, normal) / safe
    centres = (a + b + c) / 3.0
    facing = jnp.sum(outward * (vp_local[None, :] - centres), -1) > 0
    key = jnp.where(is_facet & facing, 0.5 * norm, -1.0)  # the area
    top, order = lax.top_k(key, ranked)
    cand_c, cand_n = centres[order], outward[order]
    dist = local @ cand_n.T - jnp.sum(cand_n * cand_c, -1)[None, :]  # [N, R]
    dist = jnp.where(valid[:, None], dist, -jnp.inf)
    beyond = jnp.any(dist > _RELATIVE_TOLERANCE * jnp.maximum(extent, 1e-9), 0)
    return cand_c, cand_n, (top >= 0) & ~beyond, jnp.argmax(dist, 0), (top >= 0) & beyond


def _frame_from_facet(centre: Float[Array, " 3"], normal: Float[Array, " 3"]
                      ) -> Float[Array, "4 4"]:
    """:func:`~jaxgrasp.planners.templates.frames.frame_from_facet` in jax.numpy."""
    z = normal / jnp.maximum(jnp.linalg.norm(normal), 1e-12)
    ref = jnp.where(jnp.abs(z[0]) < 0.9, jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0]))
    x = ref - jnp.dot(ref, z) * z
    x = x / jnp.maximum(jnp.linalg.norm(x), 1e-12)
    rot = jnp.stack([x, jnp.cross(z, x), z], 1)
    top = jnp.concatenate([rot, centre[:, None]], 1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]])], 0)


def hull_frames(points: Float[Array, "N 3"], valid: Bool[Array, " N"],
                viewpoint: Float[Array, " 3"], *, max_facets: int, tile: float | Array = 0.005,
                **sizes) -> tuple[Float[Array, "F 4 4"], Bool[Array, " F"]]:
    """World-from-template frames (rotation 0) of :func:`hull_facets` (pure).

    As :func:`~jaxgrasp.planners.templates.frames.candidate_frames`: z the outward facet
    normal, x the world x (or y when the normal is within about 26 degrees of x) made
    orthogonal to it; ``[F, 4, 4]`` float32 and valid ``[F]``.
    """
    centres, normals, ok = hull_facets(points, valid, viewpoint, max_facets=max_facets,
                                       tile=tile, **sizes)
    return jax.vmap(_frame_from_facet)(centres, normals), ok
