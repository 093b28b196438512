"""Stages 2 and 3, the paper's section III: quadtree sampling, features, cost, collision.

Written for one image (the final image of :mod:`.represent` and its solid mask). Gripper sizes
arrive as traced pixel counts (:class:`HandPixels`, from the gripper's geometry and the pixel
size); the loops are laid out for the config's static maxima and masked to those counts.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from jaxgrasp.geometry import safe_norm
from jaxgrasp.grippers import GripperGeometry
from jaxgrasp.planners.quadtree.config import QuadtreeConfig, QuadtreeParams
from jaxgrasp.planners.quadtree.represent import (
    COS2_LUT,
    FIX,
    NX_LUT,
    NY_LUT,
    SIN2_LUT,
    THETA_LUT,
    suffix_min,
)
from jaxgrasp.types import pytree_dataclass

__all__ = ["HandPixels", "grasp_cost", "hand_pixels", "search"]

_FIX = FIX
_HALF = 2048  # fixed-point scale of half-pixel steps along a unit direction
_BIG = 1 << 20

@pytree_dataclass
class HandPixels:
    """The gripper's sizes in pixels of one image (traced int32 scalars).

    Attributes:
      max_opening: the stroke (the paper's maximum grip length), at most
        ``config.max_stroke_px``.
      min_opening: the smallest opening.
      finger_thickness: finger size along the closing axis, at most
        ``config.max_finger_thickness_px``.
      pad_width: pad size across the closing axis, at most ``config.max_pad_width_px``.
      clipped: whether a size was cut to the config's maximum (bool).
    """

    max_opening: Int[Array, ""]
    min_opening: Int[Array, ""]
    finger_thickness: Int[Array, ""]
    pad_width: Int[Array, ""]
    clipped: Array


def hand_pixels(gripper: GripperGeometry, pixel_size: Float[Array, ""], *,
                config: QuadtreeConfig) -> HandPixels:
    """The gripper's stroke, finger and pad sizes in pixels (traced; one image).

    Stroke ``floor(max_width / pixel_size)`` (at least 1), smallest opening
    ``ceil(min_width / pixel_size)``, finger thickness and pad width ``ceil(size /
    pixel_size)`` (at least 1), each cut to the config's maximum.
    """
    ps = jnp.asarray(pixel_size, jnp.float32)
    px = lambda v, rnd: rnd(jnp.asarray(v, jnp.float32) / ps).astype(jnp.int32)  # noqa: E731
    stroke = jnp.maximum(px(gripper.max_width, jnp.floor), 1)
    thickness = jnp.maximum(px(gripper.finger_thickness, jnp.ceil), 1)
    pad = jnp.maximum(px(gripper.pad_width, jnp.ceil), 1)
    clipped = ((stroke > config.max_stroke_px) | (thickness > config.max_finger_thickness_px)
               | (pad > config.max_pad_width_px))
    return HandPixels(max_opening=jnp.minimum(stroke, config.max_stroke_px),
                      min_opening=jnp.maximum(px(gripper.min_width, jnp.ceil), 0),
                      finger_thickness=jnp.minimum(thickness, config.max_finger_thickness_px),
                      pad_width=jnp.minimum(pad, config.max_pad_width_px), clipped=clipped)


def _lookup(table: np.ndarray, grey):
    """Gathers a 256-entry numpy table at uint8 grey levels."""
    return jnp.asarray(table)[grey.astype(jnp.int32)]


@pytree_dataclass
class _Tables:
    """Per-image look-up structures of the sampler (all fixed shape).

    The images may be a crop ``[h, w]`` of the full ``[H, W]`` image at ``origin`` (what
    ``prepare`` passes: every pixel outside the crop is exterior, 0). Every position the
    search sees (rows, columns, ``bbox``, ``centre``) is in the FULL image's pixels, and
    every look-up below answers as the full image's table would, so a crop changes no
    result (tests/test_quadtree.py checks crop against full image).
    """

    final: Array  # [h, w] uint8
    flat: Array  # [h*w] int32 grey levels
    count_sat: Array  # [h+1, w+1] int32 summed-area table of shell pixels
    cos_sat: Array  # [h+1, w+1] int32 of cos(2 o) * 4096 on the shell
    sin_sat: Array  # [h+1, w+1] int32 of sin(2 o) * 4096 on the shell
    next_down: Array  # [h, w] first shell row >= r in column c (full H if none)
    next_right: Array  # [h, w] first shell column >= c in row r (full W if none)
    bbox: Array  # [4] int32 (row0, col0, height, width) of the solid
    centre: Array  # [2] float32 (row, col) centre of area
    size: Array  # float32 half-diagonal of the bounding box
    area: Array  # int32 number of solid pixels
    origin: Array  # [2] int32 (row, col) of the crop's first pixel in the full image
    full_shape: Array  # [2] int32 (H, W) of the full image


def _sat(x):
    """Summed-area table with a leading zero row and column."""
    s = jnp.cumsum(jnp.cumsum(x, 0), 1)
    return jnp.pad(s, ((1, 0), (1, 0)))


def _tables(final, solid, origin=None, full_shape=None) -> _Tables:
    """Builds the sampler's tables from the final image and the solid mask.

    ``origin`` ``[2]`` and ``full_shape`` ``[2]`` (int32) place a crop in the full image
    (default: the image is the full image).
    """
    height, width = final.shape
    origin = (jnp.zeros(2, jnp.int32) if origin is None
              else jnp.asarray(origin, jnp.int32).reshape(2))
    full_shape = (jnp.asarray([height, width], jnp.int32) if full_shape is None
                  else jnp.asarray(full_shape, jnp.int32).reshape(2))
    grey = final.astype(jnp.int32)
    shell = (grey >= 1) & (grey <= 254)
    local_rows = jnp.arange(height, dtype=jnp.int32)
    local_cols = jnp.arange(width, dtype=jnp.int32)
    rows = (local_rows + origin[0])[:, None]  # full-image positions
    cols = (local_cols + origin[1])[None, :]
    next_down = suffix_min(jnp.where(shell, rows, full_shape[0]), 0)
    next_right = suffix_min(jnp.where(shell, cols, full_shape[1]), 1)
    row_any = jnp.any(solid, 1)
    col_any = jnp.any(solid, 0)
    r0 = jnp.min(jnp.where(row_any, local_rows, height))
    r1 = jnp.max(jnp.where(row_any, local_rows, -1)) + 1
    c0 = jnp.min(jnp.where(col_any, local_cols, width))
    c1 = jnp.max(jnp.where(col_any, local_cols, -1)) + 1
    empty = r1 <= r0
    bbox = jnp.where(empty, jnp.zeros(4, jnp.int32),
                     jnp.stack([r0 + origin[0], c0 + origin[1], r1 - r0, c1 - c0]
                               ).astype(jnp.int32))
    area = jnp.sum(solid.astype(jnp.int32))
    safe_area = jnp.maximum(area, 1).astype(jnp.float32)
    # integer sums (exact), so a crop gives the full image's centre to the last bit
    row_sum = (jnp.sum(jnp.where(solid, local_rows[:, None], 0))
               + area * origin[0]).astype(jnp.float32)
    col_sum = (jnp.sum(jnp.where(solid, local_cols[None, :], 0))
               + area * origin[1]).astype(jnp.float32)
    centre = jnp.stack([row_sum / safe_area, col_sum / safe_area])
    hb = bbox[2].astype(jnp.float32)
    wb = bbox[3].astype(jnp.float32)
    size = jnp.maximum(0.5 * jnp.sqrt(hb * hb + wb * wb), 0.5)
    return _Tables(
        final=final, flat=grey.reshape(-1),
        count_sat=_sat(shell.astype(jnp.int32)),
        cos_sat=_sat(_lookup(COS2_LUT, final)),
        sin_sat=_sat(_lookup(SIN2_LUT, final)),
        next_down=next_down, next_right=next_right, bbox=bbox, centre=centre, size=size,
        area=area, origin=origin, full_shape=full_shape,
    )


def _window_bounds(tables: _Tables, ij, level):
    """(r0, r1, c0, c1) of windows ``ij`` [..., 2] at ``level`` of the bounding box."""
    row0, col0, hb, wb = tables.bbox[0], tables.bbox[1], tables.bbox[2], tables.bbox[3]
    i, j = ij[..., 0], ij[..., 1]
    r0 = row0 + jnp.right_shift(i * hb, level)
    r1 = row0 + jnp.right_shift((i + 1) * hb, level)
    c0 = col0 + jnp.right_shift(j * wb, level)
    c1 = col0 + jnp.right_shift((j + 1) * wb, level)
    return r0, r1, c0, c1


def _window_sum(tables: _Tables, sat, r0, r1, c0, c1):
    """Sum over windows [r0, r1) x [c0, c1) (full-image pixels) from a summed-area table."""
    height, width = tables.final.shape
    r0, r1 = (jnp.clip(r - tables.origin[0], 0, height) for r in (r0, r1))
    c0, c1 = (jnp.clip(c - tables.origin[1], 0, width) for c in (c0, c1))
    return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]


def _expand(tables: _Tables, nodes, node_valid, level, max_nodes):
    """Children at ``level`` of the kept nodes, those with shell pixels, compacted."""
    child = jnp.array([[0, 0], [0, 1], [1, 0], [1, 1]], jnp.int32)
    ij = (2 * nodes[:, None, :] + child[None, :, :]).reshape(-1, 2)
    parent_ok = jnp.repeat(node_valid, 4)
    r0, r1, c0, c1 = _window_bounds(tables, ij, level)
    count = _window_sum(tables, tables.count_sat, r0, r1, c0, c1)
    keep = parent_ok & (count > 0)
    total = jnp.sum(keep.astype(jnp.int32))
    (index,) = jnp.nonzero(keep, size=max_nodes, fill_value=0)
    valid = jnp.arange(max_nodes) < total
    return ij[index], valid, total, total > max_nodes


def _gather(tables: _Tables, row, col):
    """Grey level at full-image pixels (row, col); 0 outside the image (or the crop)."""
    height, width = tables.final.shape
    row = row - tables.origin[0]
    col = col - tables.origin[1]
    inside = (row >= 0) & (row < height) & (col >= 0) & (col < width)
    flat = jnp.clip(row, 0, height - 1) * width + jnp.clip(col, 0, width - 1)
    return jnp.where(inside, tables.flat[flat], 0)


def _next_shell(tables: _Tables, table, row, col, *, along: int):
    """``table`` (``next_down``, along 0, or ``next_right``, along 1) at full-image pixels
    (row, col) clipped into the full image, as the full image's table would answer: before
    the crop along the scan the crop's first entry, beside or after it "none"."""
    height, width = tables.final.shape
    full_h, full_w = tables.full_shape[0], tables.full_shape[1]
    r = jnp.clip(row, 0, full_h - 1) - tables.origin[0]
    c = jnp.clip(col, 0, full_w - 1) - tables.origin[1]
    if along == 0:
        outside, none = (r >= height) | (c < 0) | (c >= width), full_h
    else:
        outside, none = (c >= width) | (r < 0) | (r >= height), full_w
    value = table[jnp.clip(r, 0, height - 1), jnp.clip(c, 0, width - 1)]
    return jnp.where(outside, none, value)


def _first(mask, axis=-1):
    """Index of the first True along ``axis`` (a large number when none)."""
    n = mask.shape[axis]
    idx = lax.broadcasted_iota(jnp.int32, mask.shape, mask.ndim - 1 if axis == -1 else axis)
    return jnp.min(jnp.where(mask, idx, _BIG + n), axis=axis)


def _sample_points(tables: _Tables, nodes, node_valid, level):
    """The x- and y-midline boundary points of each node: (rows, cols, ok, sigma_g) [2M]."""
    r0, r1, c0, c1 = _window_bounds(tables, nodes, level)
    nonempty = node_valid & (r1 > r0) & (c1 > c0)
    mid_col = (c0 + c1 - 1) // 2
    mid_row = (r0 + r1 - 1) // 2
    x_row = _next_shell(tables, tables.next_down, r0, mid_col, along=0)
    x_ok = nonempty & (x_row < r1)
    y_col = _next_shell(tables, tables.next_right, mid_row, c0, along=1)
    y_ok = nonempty & (y_col < c1)
    count = _window_sum(tables, tables.count_sat, r0, r1, c0, c1).astype(jnp.float32)
    sum_cos = _window_sum(tables, tables.cos_sat, r0, r1, c0, c1).astype(jnp.float32)
    sum_sin = _window_sum(tables, tables.sin_sat, r0, r1, c0, c1).astype(jnp.float32)
    denom = jnp.maximum(count, 1.0) * _FIX
    resultant = jnp.minimum(jnp.sqrt(sum_cos * sum_cos + sum_sin * sum_sin) / denom, 1.0)
    sigma = 0.5 * jnp.sqrt(2.0 * (1.0 - resultant))
    rows = jnp.stack([x_row, mid_row], 1).reshape(-1)
    cols = jnp.stack([mid_col, y_col], 1).reshape(-1)
    ok = jnp.stack([x_ok, y_ok], 1).reshape(-1)
    sigma2 = jnp.stack([sigma, sigma], 1).reshape(-1)
    return rows, cols, ok, sigma2


def _march(tables: _Tables, row, col, nx, ny, steps: int):
    """Pixels at (row, col) + k * (ny, nx) / 4096 for k in [0, steps): (rows, cols, grey)."""
    k = jnp.arange(steps, dtype=jnp.int32)
    y = row[:, None] * _FIX + k[None, :] * ny[:, None]
    x = col[:, None] * _FIX + k[None, :] * nx[:, None]
    rows = jnp.right_shift(y + _HALF, 12)
    cols = jnp.right_shift(x + _HALF, 12)
    return rows, cols, _gather(tables, rows, cols)


def _opposite(tables: _Tables, row, col, ok, hand: HandPixels, config: QuadtreeConfig):
    """Inward sense, opposite contact and its grey level of each sampled point.

    The march has ``config.march_steps`` steps (static); an exit counts only within the
    actual stroke's ``hand.max_opening + probe_steps + 4`` steps.
    """
    grey1 = _gather(tables, row, col)
    nx = _lookup(NX_LUT, grey1)
    ny = _lookup(NY_LUT, grey1)
    probe = config.probe_steps
    _, _, plus = _march(tables, row, col, nx, ny, probe)
    _, _, minus = _march(tables, row, col, -nx, -ny, probe)
    in_plus, out_plus = _first(plus == 255), _first(plus == 0)
    in_minus, out_minus = _first(minus == 255), _first(minus == 0)
    ok_plus = in_plus < out_plus
    ok_minus = in_minus < out_minus
    use_plus = ok_plus & (~ok_minus | (in_plus <= in_minus))
    sense = jnp.where(use_plus, 1, -1).astype(jnp.int32)
    dir_ok = ok_plus | ok_minus
    steps = config.march_steps
    rows, cols, vals = _march(tables, row, col, sense * nx, sense * ny, steps)
    interior = vals == 255
    k_in = _first(interior)
    k = jnp.arange(steps, dtype=jnp.int32)[None, :]
    k_out = _first(~interior & (k > k_in[:, None]))
    found = ok & dir_ok & (k_out < hand.max_opening + probe + 4)
    k_out_c = jnp.clip(k_out, 1, steps - 1)
    take = lambda a, kk: jnp.take_along_axis(a, kk[:, None], 1)[:, 0]
    row2, col2, val2 = take(rows, k_out_c), take(cols, k_out_c), take(vals, k_out_c)
    prev_row, prev_col = take(rows, k_out_c - 1), take(cols, k_out_c - 1)
    side_a = _gather(tables, prev_row, col2)
    side_b = _gather(tables, row2, prev_col)
    shell = lambda v: (v >= 1) & (v <= 254)
    grey2 = jnp.where(shell(val2), val2, jnp.where(shell(side_a), side_a, side_b))
    found = found & shell(grey2)
    return row2, col2, grey1, grey2, found


def _rect_hits(tables: _Tables, row, col, ux, uy, sign, hand: HandPixels,
               config: QuadtreeConfig):
    """Whether the finger rectangle outside contact (row, col) along sign * u holds object.

    The rectangle's samples are laid out for the config's largest finger and pad; those
    beyond the hand's actual thickness and half pad width are masked out.
    """
    clearance = config.finger_clearance_px
    along = jnp.arange(clearance, clearance + config.max_finger_thickness_px + 1,
                       dtype=jnp.int32)
    half_pad_max = config.max_pad_width_px // 2
    across = jnp.arange(-half_pad_max, half_pad_max + 1, dtype=jnp.int32)
    a = jnp.repeat(along, across.shape[0])[None, :]
    b = jnp.tile(across, along.shape[0])[None, :]
    inside = (a <= clearance + hand.finger_thickness) & (jnp.abs(b) <= hand.pad_width // 2)
    y = row[:, None] * _FIX + 2 * (sign * a * uy[:, None] + b * ux[:, None])
    x = col[:, None] * _FIX + 2 * (sign * a * ux[:, None] - b * uy[:, None])
    rows = jnp.right_shift(y + _HALF, 12)
    cols = jnp.right_shift(x + _HALF, 12)
    return jnp.any(inside & (_gather(tables, rows, cols) != 0), axis=1)


def _collides(tables: _Tables, row1, col1, row2, col2, hand: HandPixels,
              config: QuadtreeConfig):
    """The paper's linear finger model: rectangles outside both contacts touch the object."""
    d_row = (row2 - row1).astype(jnp.float32)
    d_col = (col2 - col1).astype(jnp.float32)
    norm = jnp.sqrt(d_row * d_row + d_col * d_col)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    uy = jnp.floor(d_row * inv * _HALF + 0.5).astype(jnp.int32)
    ux = jnp.floor(d_col * inv * _HALF + 0.5).astype(jnp.int32)
    hit1 = _rect_hits(tables, row1, col1, ux, uy, -1, hand, config)
    hit2 = _rect_hits(tables, row2, col2, ux, uy, 1, hand, config)
    return hit1 | hit2


def _features(tables: _Tables, row1, col1, row2, col2, grey1, grey2):
    """theta_n, d_cm and the opening (pixels) of contact pairs."""
    theta1 = _lookup(THETA_LUT.astype(np.float32), grey1)
    theta2 = _lookup(THETA_LUT.astype(np.float32), grey2)
    diff = jnp.abs(theta1 - theta2)
    theta_n = jnp.minimum(diff, jnp.float32(np.pi) - diff)
    d_row = (row2 - row1).astype(jnp.float32)
    d_col = (col2 - col1).astype(jnp.float32)
    opening = safe_norm(jnp.stack([d_row, d_col], -1))
    e_row = tables.centre[0] - row1.astype(jnp.float32)
    e_col = tables.centre[1] - col1.astype(jnp.float32)
    cross = jnp.abs(d_col * e_row - d_row * e_col)
    dist = jnp.where(opening > 0, cross / jnp.where(opening > 0, opening, 1.0),
                     jnp.sqrt(e_row * e_row + e_col * e_col))
    return theta_n, dist / tables.size, opening


def _candidates(params: QuadtreeParams, tables: _Tables, nodes, node_valid, level,
                hand: HandPixels, config: QuadtreeConfig):
    """Every candidate of a level: dict of [2M] arrays (cost inf where not feasible)."""
    row1, col1, ok, sigma = _sample_points(tables, nodes, node_valid, level)
    row2, col2, grey1, grey2, found = _opposite(tables, row1, col1, ok, hand, config)
    theta_n, d_cm, opening = _features(tables, row1, col1, row2, col2, grey1, grey2)
    cost = grasp_cost(params, sigma, theta_n, d_cm)
    in_cone = theta_n <= jnp.float32(math.atan(config.mu))
    in_stroke = (opening <= hand.max_opening) & (opening >= hand.min_opening)
    feasible = found & in_cone & in_stroke
    return dict(row1=row1, col1=col1, row2=row2, col2=col2, sigma_g=sigma, theta_n=theta_n,
                d_cm=d_cm, opening_px=opening, cost=cost, sampled=ok, found=found,
                feasible=feasible)


_CARRY_KEYS = ("row1", "col1", "row2", "col2", "sigma_g", "theta_n", "d_cm", "opening_px",
               "cost", "level")


def _select(cand: dict, mask, count: int):
    """The ``count`` cheapest candidates under ``mask`` (cost inf elsewhere), best first."""
    masked = jnp.where(mask, cand["cost"], jnp.inf)
    count = min(count, masked.shape[0])
    neg, index = lax.top_k(-masked, count)
    picked = {key: value[index] for key, value in cand.items()}
    picked["cost"] = -neg
    return picked, jnp.isfinite(neg)


def _evaluate_level(params, tables, nodes, node_valid, level, hand, config):
    """Candidates of one level, the collision check on the cheapest, stats."""
    cand = _candidates(params, tables, nodes, node_valid, level, hand, config)
    cand["level"] = jnp.full_like(cand["row1"], level)
    top, top_ok = _select(cand, cand["feasible"], config.collision_candidates)
    hits = _collides(tables, top["row1"], top["col1"], top["row2"], top["col2"], hand, config)
    ok = top_ok & ~hits
    cost = jnp.where(ok, top["cost"], jnp.inf)
    stats = dict(
        points=jnp.sum(cand["sampled"].astype(jnp.int32)),
        opposite_found=jnp.sum(cand["found"].astype(jnp.int32)),
        feasible=jnp.sum(cand["feasible"].astype(jnp.int32)),
        collision_free=jnp.sum(ok.astype(jnp.int32)),
        best_cost=jnp.min(cost),
    )
    top = {key: top[key] for key in _CARRY_KEYS}
    top["cost"] = cost
    return top, stats


def _merge(best: dict, new: dict, count: int):
    """Keeps the ``count`` cheapest of two candidate sets."""
    both = {key: jnp.concatenate([best[key], new[key]]) for key in _CARRY_KEYS}
    picked, _ = _select(both, jnp.isfinite(both["cost"]), count)
    return picked


def node_stages(config: QuadtreeConfig) -> tuple[tuple[int, int], ...]:
    """(last level, node capacity) of each stage of the breadth-first search.

    Level l has at most 4^l nodes, so levels 1-3 run with 64 node slots before the loop with
    ``config.max_nodes`` slots takes the deeper levels: the same nodes in the same order
    (nothing is dropped where 4^l fits), so the same result, with the early levels (where
    most searches stop) sized for what they can hold instead of ``max_nodes``. One early
    stage only: each stage is one more copy of the level's program to compile.
    """
    stages = [(last, cap) for last, cap in ((3, 64),)
              if cap < config.max_nodes and last < config.max_levels]
    return (*stages, (config.max_levels, config.max_nodes))


def grasp_cost(params: QuadtreeParams, sigma_g, theta_n, d_cm):
    """The paper's cost a * sigma_g + b * theta_n + c * d_cm (differentiable in params).

    Args:
      params: weights a, b, c.
      sigma_g, theta_n, d_cm: features, any (equal) shapes, e.g. ``PlanResult.info``'s.
    Returns:
      cost, the features' shape.
    """
    return params.a * sigma_g + params.b * theta_n + params.c * d_cm


def search(params: QuadtreeParams, final: Array, solid: Array, hand: HandPixels, *,
           config: QuadtreeConfig, origin: Array | None = None,
           full_shape: Array | None = None) -> tuple[dict, Array, dict]:
    """Stages 2-3 on one final image: the quadtree search (the paper's planning time).

    The search (a while loop, not reverse-differentiable) runs on stopped-gradient weights;
    the returned costs are recomputed from the features so they are differentiable in params.

    Args:
      params: cost weights.
      final: ``[H, W]`` uint8 final image; solid: ``[H, W]`` bool.
      hand: the gripper in pixels (:func:`hand_pixels`).
      config: static settings.
      origin, full_shape: ``[2]`` int32, where ``final`` and ``solid`` lie when they are a
        crop of a larger image (every pixel outside the crop exterior): positions in the
        result are the full image's, and equal to a search on the full image.
    Returns:
      (best, valid, info): ``best`` the K cheapest candidates (contact pixels, features,
      cost; best first), ``valid`` ``[K]`` (cost below ``max_cost``), ``info`` the per-level
      and stage counts and the per-grasp fields documented in :func:`..planner.plan`.
    """
    search_params = jax.tree_util.tree_map(lax.stop_gradient, params)
    tables = _tables(final, solid, origin, full_shape)
    levels = config.max_levels
    k = config.num_grasps
    pixel_level = jnp.maximum(tables.bbox[2], tables.bbox[3])
    best = {key: jnp.zeros((k,), jnp.int32) for key in ("row1", "col1", "row2", "col2", "level")}
    best.update({key: jnp.zeros((k,), jnp.float32)
                 for key in ("sigma_g", "theta_n", "d_cm", "opening_px")})
    best["cost"] = jnp.full((k,), jnp.inf, jnp.float32)
    stats0 = dict(
        nodes=jnp.zeros((levels,), jnp.int32),
        points=jnp.zeros((levels,), jnp.int32),
        opposite_found=jnp.zeros((levels,), jnp.int32),
        feasible=jnp.zeros((levels,), jnp.int32),
        collision_free=jnp.zeros((levels,), jnp.int32),
        best_cost=jnp.full((levels,), jnp.inf, jnp.float32),
    )
    stages = node_stages(config)
    nodes0 = jnp.zeros((stages[0][1], 2), jnp.int32)
    valid0 = (jnp.arange(stages[0][1]) == 0) & (tables.area > 0)
    state = dict(level=jnp.int32(0), nodes=nodes0, valid=valid0, best=best, stats=stats0,
                 done=tables.area == 0, truncated=jnp.array(False))

    def body(state, capacity):
        level = state["level"] + 1
        nodes, valid, total, truncated = _expand(tables, state["nodes"], state["valid"], level,
                                                 capacity)
        top, level_stats = _evaluate_level(search_params, tables, nodes, valid, level, hand,
                                           config)
        stats = dict(state["stats"])
        stats["nodes"] = stats["nodes"].at[level - 1].set(jnp.minimum(total, config.max_nodes))
        for key, value in level_stats.items():
            stats[key] = stats[key].at[level - 1].set(value)
        merged = _merge(state["best"], top, k)
        at_pixels = jnp.left_shift(1, level) >= pixel_level
        done = ((level_stats["best_cost"] < config.max_cost) | at_pixels | (level >= levels)
                | (total == 0))
        return dict(level=level, nodes=nodes, valid=valid, best=merged, stats=stats, done=done,
                    truncated=state["truncated"] | truncated)

    for index, (last_level, capacity) in enumerate(stages):
        if index:  # the kept nodes, padded to this stage's capacity
            grow = capacity - state["nodes"].shape[0]
            state = dict(state, nodes=jnp.pad(state["nodes"], ((0, grow), (0, 0))),
                         valid=jnp.pad(state["valid"], (0, grow)))
        state = lax.while_loop(
            lambda s, last=last_level: ~s["done"] & (s["level"] < last),
            functools.partial(body, capacity=capacity), state)
    best = dict(state["best"])
    found = jnp.isfinite(best["cost"])
    best["cost"] = jnp.where(found, grasp_cost(params, best["sigma_g"], best["theta_n"],
                                               best["d_cm"]), jnp.inf)
    valid = jnp.isfinite(best["cost"]) & (best["cost"] < config.max_cost)
    stats = state["stats"]
    info = dict(stats)
    info.update(
        # stage counts over the levels run: boundary points on the window midlines, pairs
        # (an opposite point found), feasible pairs (opening, friction cone), collision-free
        # pairs (the check runs on the collision_candidates cheapest per level)
        num_boundary_points=jnp.sum(stats["points"]),
        num_pairs=jnp.sum(stats["opposite_found"]),
        num_feasible=jnp.sum(stats["feasible"]),
        num_collision_free=jnp.sum(stats["collision_free"]),
        num_valid=jnp.sum(valid).astype(jnp.int32),
        stop_level=state["level"], truncated=state["truncated"],
        bbox=tables.bbox, centre=tables.centre, area=tables.area,
        contacts=jnp.stack([jnp.stack([best["row1"], best["col1"]], -1),
                            jnp.stack([best["row2"], best["col2"]], -1)], -2),
        axis_angle=jnp.arctan2((best["row2"] - best["row1"]).astype(jnp.float32),
                               (best["col2"] - best["col1"]).astype(jnp.float32)),
        opening_px=best["opening_px"],
        cost=best["cost"], sigma_g=best["sigma_g"], theta_n=best["theta_n"],
        d_cm=best["d_cm"], grasp_level=best["level"], stroke_clipped=hand.clipped,
    )
    return best, valid, info
