"""Stage 4-5 of seed 002: 6-DoF grasps from pairs of planar grasps, J_G, top n distinct.

Klingbeil et al. 2011, section III-A: pairs (g^mu, g^eta) of similar planar grasps a little
more than a pad width apart are sampled in proportion to J_g (:func:`sample_pairs`), scored
by J_G over the interior and exterior sets with the 1/(1 + Delta) discounts and turned into
a pose (:func:`score_pairs`); a greedy non-maximum suppression keeps the top n distinct
grasps (:func:`nms`). Reconstructions are listed in the package docstring.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from jaxgrasp.geometry import grasp_frame, safe_norm, safe_normalize
from jaxgrasp.planners.planar_slices.config import PlanarSlicesConfig, PlanarSlicesParams, Sizes
from jaxgrasp.planners.planar_slices.planar import PlanarGrasp, evaluate_planar
from jaxgrasp.planners.planar_slices.views import Canvas

__all__ = [
    "nms",
    "sample_pairs",
    "score_pairs",
]


def _log_weight(score, mask):
    """log(J_g) where ``mask`` and J_g > 0, else -inf (the sampling weights)."""
    ok = mask & (score > 0)
    return jnp.where(ok, jnp.log(jnp.where(ok, score, 1.0)), -jnp.inf)


def _draw(key, log_weight, shape: tuple[int]):
    """Indices into the last axis of ``log_weight`` drawn in proportion to exp(log_weight).

    Inverse-CDF sampling: one uniform per draw against the cumulative weights (the count of
    cumulative sums below it), instead of ``jax.random.categorical``'s Gumbel noise for every
    (draw, entry) pair, which dominated the pair stage on CPU. ``log_weight`` ``[n]`` gives
    ``shape`` = ``[S]`` draws from one distribution; ``[S, n]`` one draw per row (``shape``
    = ``[S]``). Entries of weight 0 are never drawn while some
    weight is positive; with none the index is arbitrary (callers mask it).
    """
    finite = jnp.isfinite(log_weight)
    top = jnp.max(jnp.where(finite, log_weight, -1e30), -1, keepdims=True)
    w = jnp.where(finite, jnp.exp(jnp.where(finite, log_weight, 0.0) - top), 0.0)
    cdf = jnp.cumsum(w, -1)
    total = cdf[..., -1:]
    u = jax.random.uniform(key, shape, minval=1e-7, maxval=1.0)
    if cdf.ndim == 1:  # one distribution for every draw
        index = jnp.sum(cdf[None, :] < u[:, None] * total[None, :], -1)
    else:  # one distribution per row
        index = jnp.sum(cdf < u[:, None] * total, -1)
    return jnp.minimum(index, log_weight.shape[-1] - 1).astype(jnp.int32)


def sample_pairs(key, planar: PlanarGrasp, *, config: PlanarSlicesConfig,
                 sizes: Sizes | None = None):
    """Draws ``num_samples`` pairs (mu, eta) of similar planar grasps, weighted by J_g.

    g^eta is drawn among the planar grasps of g^mu's search angle: ``planar`` is laid out
    angle-major as :func:`~jaxgrasp.planners.planar_slices.planar.top_planar` flattens it
    (N = A n, the n grasps of angle a at ``a n .. a n + n - 1``), so each draw looks at the
    n grasps of one block instead of all N (A times less work and fewer random numbers than
    the [S, N] draw it replaces; the same distribution). A flat array of any other length is
    searched whole (one block).

    Args:
      key: PRNG key.
      planar: planar grasps with flat index shape ``[N]``.
    Returns:
      (mu ``[S]``, eta ``[S]`` indices into ``planar``, ok ``[S]``: a compatible partner exists).
    """
    sizes = Sizes.of_config(config) if sizes is None else sizes
    key_mu, key_eta = jax.random.split(key)
    score = jax.lax.stop_gradient(planar.score)
    weight = _log_weight(score, planar.feasible)
    mu = _draw(key_mu, weight, (config.num_samples,))
    n = score.shape[0]
    num_angles = len(config.angles)
    block = n // num_angles if n % num_angles == 0 else n
    cand = (mu // block * block)[:, None] + jnp.arange(block)[None, :]  # [S, n]
    centre = jax.lax.stop_gradient(planar.centre)
    sep_vec = centre[cand] - centre[mu][:, None, :]
    sep = safe_norm(sep_vec)
    direction = safe_normalize(sep_vec)
    cosine = jnp.abs(jnp.sum(direction * planar.closing[mu][:, None, :], -1))
    target = sizes.pad_width + config.pad_margin
    compatible = (
        planar.feasible[cand]
        & (planar.angle[cand] == planar.angle[mu][:, None])
        & (cand != mu[:, None])
        & (jnp.abs(planar.grasp_depth[cand] - planar.grasp_depth[mu][:, None])
           <= config.similar_grasp_depth)
        & (jnp.abs(planar.spread[cand] - planar.spread[mu][:, None]) <= config.similar_spread)
        & (jnp.abs(sep - target) <= config.separation_tolerance)
        & (cosine <= config.max_pair_cosine)
    )
    eta_weight = jnp.where(compatible, weight[cand], -jnp.inf)
    local = _draw(key_eta, eta_weight, (config.num_samples,))
    eta = jnp.take_along_axis(cand, local[:, None], axis=1)[:, 0]
    ok = jnp.isfinite(weight[mu]) & jnp.any(compatible & jnp.isfinite(eta_weight), -1)
    ok = ok & jnp.take_along_axis(compatible, local[:, None], axis=1)[:, 0]
    return mu, eta, ok


def _pair_model_t(sep, config: PlanarSlicesConfig):
    """Model parameters t ``[S, M]``: S_int in [0, 1], then S_ext past both ends."""
    num = sep.shape[0]
    t_int = jnp.broadcast_to(jnp.linspace(0.0, 1.0, config.num_interior)[None, :],
                             (num, config.num_interior))
    if config.num_exterior == 0:
        return t_int
    ext = config.exterior_length / jnp.where(sep > 1e-6, sep, 1.0)
    frac = jnp.arange(1, config.num_exterior + 1, dtype=jnp.float32) / config.num_exterior
    after = 1.0 + ext[:, None] * frac[None, :]
    before = -ext[:, None] * frac[None, :]
    return jnp.concatenate([t_int, after, before], -1)


def score_pairs(params: PlanarSlicesParams, canvas: Canvas, planar: PlanarGrasp, mu, eta, ok,
                *, config: PlanarSlicesConfig, sizes: Sizes | None = None, up=None):
    """J_G of each sampled pair and its pose (camera frame).

    Args:
      planar: planar grasps with flat index shape ``[N]``; mu, eta, ok: ``[S]``.
      up: world +z in the searched view's frame ``[3]`` (needed for ``approach="vertical"``).
    Returns:
      dict with ``score`` J_G ``[S]`` (-inf where invalid), ``valid`` ``[S]``,
      ``position`` ``[S, 3]``, ``rotation`` ``[S, 3, 3]`` (camera-from-grasp), ``width`` ``[S]``.
    """
    sizes = Sizes.of_config(config) if sizes is None else sizes
    g_mu = jax.tree.map(lambda x: x[mu], planar)
    g_eta = jax.tree.map(lambda x: x[eta], planar)
    c_mu, c_eta = g_mu.centre, g_eta.centre
    sep = jax.lax.stop_gradient(safe_norm(c_eta - c_mu))
    t = _pair_model_t(sep, config)  # [S, M]

    def lerp(x_mu, x_eta):
        return x_mu[:, None] + t * (x_eta - x_mu)[:, None]

    def iround(x):
        return jnp.floor(x + 0.5).astype(jnp.int32)

    col = iround(lerp(g_mu.column.astype(jnp.float32), g_eta.column.astype(jnp.float32)))
    ri = iround(lerp(g_mu.row_i.astype(jnp.float32), g_eta.row_i.astype(jnp.float32)))
    rj = iround(lerp(g_mu.row_j.astype(jnp.float32), g_eta.row_j.astype(jnp.float32)))
    angle = jnp.broadcast_to(g_mu.angle[:, None], col.shape)
    nb = evaluate_planar(params, canvas, angle, col, ri, rj, config=config, sizes=sizes)
    exp_zi = lerp(g_mu.point_i[:, 2], g_eta.point_i[:, 2])
    exp_zj = lerp(g_mu.point_j[:, 2], g_eta.point_j[:, 2])
    exp_gd = lerp(g_mu.grasp_depth, g_eta.grasp_depth)
    exp_sp = lerp(g_mu.spread, g_eta.spread)
    ex = nb.exists
    diff = (jnp.abs(jnp.where(ex, nb.point_i[..., 2], exp_zi) - exp_zi)
            + jnp.abs(jnp.where(ex, nb.point_j[..., 2], exp_zj) - exp_zj)
            + jnp.abs(jnp.where(ex, nb.grasp_depth, exp_gd) - exp_gd)
            + jnp.abs(jnp.where(ex, nb.spread, exp_sp) - exp_sp))
    scale = jnp.maximum(params.discount_scale, 1e-6)
    discount = jnp.where(ex, 1.0 / (1.0 + diff / scale), 0.0)
    total = jnp.sum(jnp.where(ex, nb.score, 0.0) * discount, -1)
    broken = jnp.any((ex & ~nb.feasible)[:, : config.num_interior], -1)
    valid = ok & ~broken & g_mu.feasible & g_eta.feasible & jnp.isfinite(total)
    score = jnp.where(valid, total, -jnp.inf)

    centre = 0.5 * (c_mu + c_eta)
    closing = safe_normalize(g_mu.closing + g_eta.closing)
    along = c_eta - c_mu
    normal = safe_normalize(jnp.cross(closing, along))
    if config.view == "top":  # orthographic: away from the virtual camera is +z
        away = normal[..., 2:] >= 0
    else:
        away = jnp.sum(normal * centre, -1, keepdims=True) >= 0
    approach = jnp.where(away, normal, -normal)
    width = 0.5 * (g_mu.spread + g_eta.spread)
    if config.approach == "vertical":
        down = jnp.broadcast_to(-up, approach.shape)
        approach = down
        flat = safe_normalize(closing - jnp.sum(closing * down, -1, keepdims=True) * down)
        closing = flat
        width = 0.5 * (jnp.abs(jnp.sum((g_mu.point_j - g_mu.point_i) * flat, -1))
                       + jnp.abs(jnp.sum((g_eta.point_j - g_eta.point_i) * flat, -1)))
    rotation = grasp_frame(approach, closing)
    if config.placement in ("enclose", "wrap"):
        tip, enclosed, shortfall = _enclose_depth(canvas, g_mu, g_eta, config=config,
                                                  sizes=sizes)
        # the fingertips' target: the pair centre moved along the view axis to depth ``tip``
        target = centre.at[..., 2].set(tip)
        position = target - sizes.pad_standoff * rotation[..., :, 2]
        # the object's width at the smoothed contacts is about width + 2 width_margin; what
        # of it the opening cannot take (the fingers land on the object's flank)
        overwidth = jnp.maximum(width + 2.0 * config.width_margin - sizes.max_spread, 0.0)
        width = jnp.minimum(width + 2.0 * config.width_margin, sizes.max_spread - 1e-4)
        valid = valid & (enclosed >= config.min_enclosed)
        if config.shortfall_scale > 0:  # fingers stopped above their target: J_G discounted
            score = score / (1.0 + jax.lax.stop_gradient(shortfall) / config.shortfall_scale)
        if config.overwidth_scale > 0:  # an object as wide as the opening: J_G discounted
            score = score / (1.0 + jax.lax.stop_gradient(overwidth) / config.overwidth_scale)
        score = jnp.where(valid, score, -jnp.inf)
    else:
        position = centre - sizes.pad_standoff * rotation[..., :, 2]
    return dict(score=score, valid=valid, position=position, rotation=rotation, width=width,
                raw_score=total,  # and J_G per model point, for planar_slices.tuning
                model_features=nb.features, model_delta=diff, model_exists=ex)


def _enclose_depth(canvas: Canvas, g_mu: PlanarGrasp, g_eta: PlanarGrasp, *,
                   config: PlanarSlicesConfig, sizes: Sizes):
    """Fingertip depth ``[S]`` (view axis), the object length enclosed above it ``[S]`` and
    the shortfall ``[S]``: how far the fingertips stop above their target.

    top = min over the pair of the highest point between the contacts (``PlanarGrasp.top``);
    floor = the nearest surface under the fingers (canvas pixels up to
    ``finger_reach`` metres outside each contact of both planar grasps, along their column);
    with ``placement="wrap"`` the fingertips also go ``wrap_margin`` below the deeper of the
    interior pixels next to the contacts (the widest point seen from above: a lying
    cylinder's equator, so that the fingers close under it instead of pushing on its upper
    half) and, with ``wrap_fraction`` f > 0, at least ``wrap_margin`` below top + f (lowest -
    top), lowest = the deepest pixel within ``palm_reach`` outside the contacts (the support
    beside the object: f = 1/2 is a lying cylinder's axis, which the smoothed silhouette
    hides); tip = min(max(top + delta_des, edge + wrap_margin), top + delta_max -
    palm_margin, floor - floor_margin); enclosed = tip - top. The shortfall is
    max(0, min(want, lowest - floor_margin) - tip): the fingers stopped higher than the target
    by something other than the support beside the object (the object's own flank where the
    chord is too wide to go round it, a mug's handle, a neighbour) or by the palm.
    """
    size = canvas.depth.shape[1]

    def floor_of(g: PlanarGrasp):
        offset = jnp.maximum(g.row_j - g.row_i, 1).astype(jnp.float32)
        pixel = g.spread / offset  # metres per canvas pixel along this column
        m = jnp.arange(1, config.finger_pixels + 1)  # pixels outside the contact
        dist = m[None, :].astype(jnp.float32) * pixel[:, None]
        finger = (dist >= config.finger_gap) & (dist - pixel[:, None] <= sizes.finger_reach)
        palm = dist - pixel[:, None] <= config.palm_reach
        rows = jnp.concatenate([g.row_i[:, None] - m[None, :], g.row_j[:, None] + m[None, :]],
                               -1)
        inside = (rows >= 0) & (rows < size)
        a = jnp.broadcast_to(g.angle[:, None], rows.shape)
        q = jnp.broadcast_to(g.column[:, None], rows.shape)
        d = canvas.depth[a, jnp.clip(rows, 0, size - 1), q]
        d = jnp.where(inside & (d > 0), d, jnp.inf)
        under_finger = jnp.min(jnp.where(jnp.concatenate([finger, finger], -1), d, jnp.inf), -1)
        palm2 = jnp.concatenate([palm, palm], -1)
        under_palm = jnp.min(jnp.where(palm2, d, jnp.inf), -1)
        # the lowest surface next to the object (its support, seen beside it)
        lowest = jnp.max(jnp.where(palm2 & jnp.isfinite(d), d, -jnp.inf), -1)
        # the palm is finger_depth behind the fingertips
        return jnp.minimum(under_finger, under_palm + sizes.max_grasp_depth), lowest

    def edge_of(g: PlanarGrasp):
        # the deeper of the two interior pixels next to the contacts: the object's widest
        # point as seen from above (a box's top edge, a lying cylinder's equator)
        inner_i = jnp.clip(g.row_i + 1, 0, size - 1)
        inner_j = jnp.clip(g.row_j - 1, 0, size - 1)
        return jnp.maximum(canvas.depth[g.angle, inner_i, g.column],
                           canvas.depth[g.angle, inner_j, g.column])

    top = jnp.minimum(g_mu.top, g_eta.top)
    (floor_mu, low_mu), (floor_eta, low_eta) = floor_of(g_mu), floor_of(g_eta)
    floor = jnp.minimum(floor_mu, floor_eta)
    want = top + config.desired_grasp_depth
    if config.placement == "wrap":
        want = jnp.maximum(want, jnp.maximum(edge_of(g_mu), edge_of(g_eta)) + config.wrap_margin)
        if config.wrap_fraction > 0:
            # a lying cylinder's axis is half-way between its top and its support: the
            # smoothed silhouette hides the widest point, this does not
            lowest = jnp.maximum(low_mu, low_eta)
            middle = top + config.wrap_fraction * (lowest - top) + config.wrap_margin
            want = jnp.maximum(want, jnp.where(jnp.isfinite(lowest), middle, want))
    palm = top + sizes.max_grasp_depth - config.palm_margin  # the palm stays above the top
    tip = jnp.minimum(jnp.minimum(want, palm), floor - config.floor_margin)
    support = jnp.maximum(low_mu, low_eta)  # the deepest surface seen beside the pair
    reachable = jnp.where(jnp.isfinite(support),
                          jnp.minimum(want, support - config.floor_margin), want)
    shortfall = jnp.maximum(reachable - tip, 0.0)
    return tip, tip - top, shortfall


# ----------------------------------------------------------------------------- stage 5


def nms(score, valid, position, rotation, *, config: PlanarSlicesConfig):
    """Greedy non-maximum suppression; returns the indices ``[K]`` and validity ``[K]``."""
    pool = config.nms_pool
    s, idx = jax.lax.top_k(jnp.where(valid, score, -jnp.inf), pool)
    ok = valid[idx] & jnp.isfinite(s)
    pos = position[idx]
    x_axis = rotation[idx][..., :, 0]
    z_axis = rotation[idx][..., :, 2]
    dist = safe_norm(pos[:, None, :] - pos[None, :, :])
    cos_lim = math.cos(math.radians(config.nms_angle))
    same_x = jnp.abs(jnp.einsum("id,jd->ij", x_axis, x_axis)) >= cos_lim
    same_z = jnp.einsum("id,jd->ij", z_axis, z_axis) >= cos_lim
    duplicate = (dist < config.nms_distance) & same_x & same_z
    earlier = jnp.arange(pool)[None, :] < jnp.arange(pool)[:, None]

    slots = jnp.arange(pool)

    def step(keep, m):
        row = slots == m
        suppressed = jnp.any(keep & jnp.any(row[:, None] & duplicate & earlier, 0))
        keep_m = jnp.any(row & ok) & ~suppressed
        return jnp.where(row, keep_m, keep), None

    keep, _ = jax.lax.scan(step, jnp.zeros(pool, bool), jnp.arange(pool))
    kept_score = jnp.where(keep, s, -jnp.inf)
    _, order = jax.lax.top_k(kept_score, config.num_grasps)
    return idx[order], keep[order]
