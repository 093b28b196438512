"""Stage 3 of seed 002: planar grasps along the columns of the rotated slices, J_g.

Klingbeil et al. 2011, section III-A: along every canvas column, every pixel pair (i, j =
i + k), 1 <= k <= B, is scored with f = [min(-n_i.c, n_j.c), min(delta/delta_des,
delta_des/delta), min(s/s_des, s_des/s)] and J_g = theta.f, subject to delta <= delta_max
and s <= s_max (with ``deep_contacts="wall"``, the default, a contact deeper than delta_max
below the interior's top is the foot of a wall: delta = min(delta, delta_max), see the
package docstring) (:func:`planar_search`, :func:`evaluate_planar`); the top n per search angle
are kept (:func:`top_planar`). The band B and the gripper's limits are traced
(:class:`~jaxgrasp.planners.planar_slices.config.Sizes`); only the band's maximum is static.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.planners.planar_slices.config import PlanarSlicesConfig, PlanarSlicesParams, Sizes
from jaxgrasp.planners.planar_slices.views import Canvas

__all__ = [
    "PlanarGrasp",
    "evaluate_planar",
    "planar_search",
    "top_planar",
]


class PlanarGrasp(NamedTuple):
    """Planar grasps g^{i,j} (any index shape ``[...]``) with their canvas indices."""

    angle: Int[Array, "..."]
    column: Int[Array, "..."]
    row_i: Int[Array, "..."]
    row_j: Int[Array, "..."]
    point_i: Float[Array, "... 3"]
    point_j: Float[Array, "... 3"]
    closing: Float[Array, "... 3"]
    features: Float[Array, "... 3"]
    score: Float[Array, "..."]
    grasp_depth: Float[Array, "..."]
    spread: Float[Array, "..."]
    top: Float[Array, "..."]
    exists: Bool[Array, "..."]
    feasible: Bool[Array, "..."]

    @property
    def centre(self) -> Float[Array, "... 3"]:
        return 0.5 * (self.point_i + self.point_j)



def _features(params: PlanarSlicesParams, config: PlanarSlicesConfig, sizes: Sizes, point_i,
              normal_i, point_j, normal_j, interior_min, holes, offset, contact_ok):
    """Features, J_g, grasp-depth, spread, exists and feasible of planar grasps (broadcast)."""
    diff = point_j - point_i
    square = jnp.sum(diff * diff, -1)
    nonzero = square > 1e-12
    inverse = jnp.where(nonzero, jax.lax.rsqrt(jnp.where(nonzero, square, 1.0)), 0.0)
    spread = square * inverse
    closing = diff * inverse[..., None]
    align = jnp.minimum(-jnp.sum(normal_i * diff, -1), jnp.sum(normal_j * diff, -1)) * inverse
    finite_min = jnp.isfinite(interior_min)
    depth_i, depth_j = point_i[..., 2], point_j[..., 2]
    grasp_depth = jnp.where(finite_min,
                            jnp.minimum(depth_i, depth_j) - jnp.where(finite_min, interior_min,
                                                                      0.0),
                            -1.0)
    depth_ok = grasp_depth >= config.min_grasp_depth
    if config.deep_contacts == "wall":  # a contact past delta_max is the foot of a wall
        grasp_depth = jnp.minimum(grasp_depth, sizes.max_grasp_depth)
    spread_ok = spread >= sizes.min_spread
    d_des, s_des = config.desired_grasp_depth, config.desired_spread
    gd = jnp.where(depth_ok & (grasp_depth > 0), grasp_depth, d_des)
    f_depth = jnp.where(depth_ok, jnp.minimum(gd * (1.0 / d_des), d_des / gd), 0.0)
    f_spread = jnp.where(spread_ok, jnp.minimum(spread * (1.0 / s_des), s_des * inverse), 0.0)
    features = jnp.stack([align, f_depth, f_spread], -1)
    theta = params.theta
    score = theta[0] * align + theta[1] * f_depth + theta[2] * f_spread
    interior = jnp.maximum(offset - 1, 0)
    hole_ok = holes <= config.max_hole_fraction * interior
    exists = (contact_ok & depth_ok & spread_ok & hole_ok
              & (align >= config.min_normal_alignment))
    feasible = exists & (grasp_depth <= sizes.max_grasp_depth) & (spread <= sizes.max_spread)
    return features, score, grasp_depth, spread, closing, exists, feasible


def planar_search(params: PlanarSlicesParams, canvas: Canvas, *, config: PlanarSlicesConfig,
                  sizes: Sizes | None = None):
    """Banded column search: the best partner j = i + k (1 <= k <= B) of every start pixel.

    A ``lax.scan`` over the static bucket's offsets 1..``config.band`` (B_max); offsets past
    the scene's band B (``sizes.band``, traced) are masked. Each step scores the pairs
    (i, i + k) of all canvas pixels at once and keeps the best feasible J_g per start pixel.
    The canvases ``[C, D, D]`` (the angles of one scene) are searched at once; under ``vmap``
    the scenes' canvases are flattened into one ``[n C, D, D]`` stack (a custom batching
    rule), because XLA on CPU ran the vmapped scan 4-5x slower than the flat one (measured
    on the 640x480 benchmark scene). A traced trip count (``fori_loop`` to B) was slower
    still under ``vmap``: its counter becomes a batched index and every shifted slice a
    gather. No gradient flows through the search (its results are indices and a selection
    score).

    Returns:
      (best J_g ``[C, D, D]`` (-inf where no feasible partner), best offset k ``[C, D, D]``).
    """
    sizes = Sizes.of_config(config) if sizes is None else sizes
    num = canvas.depth.shape[0]
    per_canvas = jax.tree.map(lambda x: jnp.broadcast_to(x, (num,)), sizes)
    return _search_fn(config)(jax.lax.stop_gradient(params), canvas, per_canvas)


@functools.cache
def _search_fn(config: PlanarSlicesConfig):
    """The search of canvases ``[C, D, D]`` with sizes ``[C]``, flattening vmapped scenes."""

    @jax.custom_batching.custom_vmap
    def search(params, canvas, sizes):
        return _search_canvases(params, canvas, sizes, config)

    @search.def_vmap
    def search_batched(axis_size, in_batched, params, canvas, sizes):
        params_batched, canvas_batched, sizes_batched = in_batched
        if any(jax.tree.leaves(params_batched)):  # weights per scene: no flat stack
            batched_axes = jax.tree.map(lambda b: 0 if b else None, tuple(in_batched))
            out = jax.vmap(search, in_axes=batched_axes)(params, canvas, sizes)
            return out, (True, True)

        def flat(x, batched):
            x = x if batched else jnp.broadcast_to(x, (axis_size, *x.shape))
            return x.reshape(-1, *x.shape[2:])

        canvas = jax.tree.map(flat, canvas, canvas_batched)
        sizes = jax.tree.map(flat, sizes, sizes_batched)
        best, best_k = search(params, canvas, sizes)
        unflat = lambda x: x.reshape(axis_size, -1, *x.shape[1:])
        return (unflat(best), unflat(best_k)), (True, True)

    return search


def _search_canvases(params: PlanarSlicesParams, canvas: Canvas, sizes: Sizes,
                     config: PlanarSlicesConfig):
    """:func:`planar_search` on canvases ``[C, D, D]``, sizes ``[C]`` (one per canvas)."""
    band = config.band
    num_angles, size, _ = canvas.depth.shape
    sizes = jax.tree.map(lambda x: x[:, None, None], sizes)  # [C, 1, 1] against [C, D, D]
    pad3 = ((0, 0), (0, band), (0, 0), (0, 0))
    pad2 = ((0, 0), (0, band), (0, 0))
    points = jnp.pad(canvas.points, pad3)
    normals = jnp.pad(canvas.normals, pad3)
    contact = jnp.pad(canvas.contact, pad2)
    depth = jnp.pad(canvas.depth, pad2, constant_values=jnp.inf)
    hole = jnp.pad(canvas.hole, pad2).astype(jnp.float32)

    def shifted(x, k):
        return jax.lax.dynamic_slice_in_dim(x, k, size, axis=1)

    limit = jnp.minimum(sizes.band, band)

    def step(carry, k):
        interior_min, holes, best, best_k = carry
        grow = k >= 2
        interior_min = jnp.where(grow, jnp.minimum(interior_min, shifted(depth, k - 1)),
                                 interior_min)
        holes = jnp.where(grow, holes + shifted(hole, k - 1), holes)
        ok = canvas.contact & shifted(contact, k)
        _, score, _, _, _, _, feasible = _features(
            params, config, sizes, canvas.points, canvas.normals, shifted(points, k),
            shifted(normals, k), interior_min, holes, k, ok)
        better = feasible & (score > best) & (k <= limit)
        best = jnp.where(better, score, best)
        best_k = jnp.where(better, k, best_k)
        return (interior_min, holes, best, best_k), None

    shape = (num_angles, size, size)
    init = (jnp.full(shape, jnp.inf), jnp.zeros(shape), jnp.full(shape, -jnp.inf),
            jnp.zeros(shape, jnp.int32))
    (_, _, best, best_k), _ = jax.lax.scan(step, init, jnp.arange(1, band + 1))
    return best, best_k


def evaluate_planar(params: PlanarSlicesParams, canvas: Canvas, angle, column, row_i, row_j,
                    *, config: PlanarSlicesConfig, sizes: Sizes | None = None) -> PlanarGrasp:
    """Evaluates the planar grasps (canvas ``angle``, ``column``, rows ``row_i`` < ``row_j``).

    Any index shape; indices outside the canvas or the band give grasps that do not exist.
    Matches :func:`planar_search` on the pairs it visits. The interior is gathered over the
    static ``config.band`` and masked at the traced ``sizes.band``.
    """
    sizes = Sizes.of_config(config) if sizes is None else sizes
    band = config.band
    size = canvas.depth.shape[1]
    offset = row_j - row_i
    in_range = ((row_i >= 0) & (row_j < size) & (column >= 0) & (column < size)
                & (offset >= 1) & (offset <= jnp.minimum(sizes.band, band)))
    a = jnp.clip(angle, 0, canvas.depth.shape[0] - 1)
    q = jnp.clip(column, 0, size - 1)
    ri = jnp.clip(row_i, 0, size - 1)
    rj = jnp.clip(row_j, 0, size - 1)
    m = jnp.arange(band + 1).reshape((1,) * ri.ndim + (band + 1,))
    rows = jnp.clip(ri[..., None] + m, 0, size - 1)
    inner = (m >= 1) & (m <= offset[..., None] - 1) & (ri[..., None] + m < size)
    column_depth = canvas.depth[a[..., None], rows, q[..., None]]
    column_hole = canvas.hole[a[..., None], rows, q[..., None]]
    interior_min = jnp.min(jnp.where(inner, column_depth, jnp.inf), -1)
    holes = jnp.sum(jnp.where(inner, column_hole, False), -1).astype(jnp.float32)
    point_i = canvas.points[a, ri, q]
    point_j = canvas.points[a, rj, q]
    ok = in_range & canvas.contact[a, ri, q] & canvas.contact[a, rj, q]
    features, score, grasp_depth, spread, closing, exists, feasible = _features(
        params, config, sizes, point_i, canvas.normals[a, ri, q], point_j, canvas.normals[a, rj, q],
        interior_min, holes, offset, ok)
    return PlanarGrasp(angle=angle, column=column, row_i=row_i, row_j=row_j,
                       point_i=point_i, point_j=point_j, closing=closing, features=features,
                       score=score, grasp_depth=grasp_depth, spread=spread,
                       top=jnp.where(jnp.isfinite(interior_min), interior_min, 0.0),
                       exists=exists,
                       feasible=feasible)


def top_planar(params: PlanarSlicesParams, canvas: Canvas, best, best_k, *,
               config: PlanarSlicesConfig, sizes: Sizes | None = None) -> PlanarGrasp:
    """The top ``planar_per_angle`` planar grasps of each search angle, ``[A, n]``."""
    num_angles, size, _ = best.shape
    n = min(config.planar_per_angle, size * size)
    flat = jax.lax.stop_gradient(best.reshape(num_angles, size * size))
    _, index = jax.lax.top_k(flat, n)
    row_i, column = index // size, index % size
    offset = jnp.take_along_axis(best_k.reshape(num_angles, -1), index, axis=1)
    angle = jnp.broadcast_to(jnp.arange(num_angles)[:, None], index.shape)
    found = jnp.take_along_axis(flat, index, axis=1) > -jnp.inf
    planar = evaluate_planar(params, canvas, angle, column, row_i, row_i + offset,
                             config=config, sizes=sizes)
    return planar._replace(feasible=planar.feasible & found, exists=planar.exists & found)
