"""Grasp heightmaps (paper section 2.3): tiles, extraction, the hand box and its envelope."""

from __future__ import annotations

import enum
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import pytree_dataclass

# a size that arrives as a Python float or as a 0-d array (the template width and height
# range of TemplateInputs are arrays: traced inside plan)
Scalar = float | np.floating | Float[HostOrDeviceArray, ""]

__all__ = [
    "Heightmap",
    "TileType",
    "apply_envelope",
    "extract_heightmap",
    "extract_heightmap_jit",
    "extract_heightmaps",
    "hand_box",
    "hand_envelope",
    "tile_centres",
]

_BIG = 1e30


class TileType(enum.IntEnum):
    """Region type of a heightmap tile (the paper's s, v, o, b)."""

    SURFACE = 0
    VOID = 1
    OCCLUSION = 2
    BACKGROUND = 3



@pytree_dataclass
class Heightmap:
    """Grasp heightmaps, flattened row-major (row i along the frame's y, column j along x).

    Attributes:
      heights: ``[*batch, n*n]`` metres along the height axis (outwards positive).
      types: ``[*batch, n*n]`` int32 :class:`TileType`.
    """

    heights: Float[HostOrDeviceArray, "*batch T"]
    types: Int[HostOrDeviceArray, "*batch T"]



# ----------------------------------------------------------------------------- geometry


def hand_box(gripper: GripperSpec) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Axis-aligned bounding box of the open hand in the grasp frame (min corner, max corner).

    x spans the open fingers (max_width / 2 + finger_thickness), y the larger of the pads and
    the palm, z from the back of the palm (-(finger_depth + palm z)) to the fingertips
    (+pad_height / 2 beyond the contact point).
    """
    hx = 0.5 * gripper.max_width + gripper.finger_thickness
    hy = 0.5 * max(gripper.pad_width, gripper.palm_size[1])
    z0 = -(gripper.finger_depth + gripper.palm_size[2])
    z1 = 0.5 * gripper.pad_height
    return (-hx, -hy, z0), (hx, hy, z1)


def tile_centres(num_tiles: int, width: Scalar) -> Float[Array, "T 2"]:
    """(x, y) of every tile centre in the template plane, row-major (row = y)."""
    step = width / num_tiles
    c = (jnp.arange(num_tiles, dtype=jnp.float32) + 0.5) * step - 0.5 * width
    yy, xx = jnp.meshgrid(c, c, indexing="ij")
    return jnp.stack([xx.ravel(), yy.ravel()], -1)



# ----------------------------------------------------------------------------- extraction


def _scatter_max(index: Array, values: Array, size: int) -> Array:
    """Per-bin maximum of ``values`` (bins ``[0, size)``, index == size is dropped)."""
    return jnp.full((size + 1,), -jnp.inf, values.dtype).at[index].max(values)[:size]


def _tile_index(local: Array, num_tiles: int, width: Scalar) -> Array:
    """Flat tile index of local points (``n*n`` for points outside the grid)."""
    step = width / num_tiles
    col = jnp.floor((local[:, 0] + 0.5 * width) / step).astype(jnp.int32)
    row = jnp.floor((local[:, 1] + 0.5 * width) / step).astype(jnp.int32)
    inside = (col >= 0) & (col < num_tiles) & (row >= 0) & (row < num_tiles)
    return jnp.where(inside, row * num_tiles + col, num_tiles * num_tiles)


def extract_heightmap(
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    world_from_template: Float[Array, "4 4"],
    viewpoint: Float[Array, " 3"],
    table_normal: Float[Array, " 3"],
    table_offset: Float[Array, ""],
    *,
    num_tiles: int,
    width: Scalar,
    height_range: tuple[Scalar, Scalar],
    occlusion_threshold: float = 0.5,
    background_points: Float[Array, "B 3"] | None = None,
    background_valid: Bool[Array, " B"] | None = None,
) -> Heightmap:
    """One grasp heightmap (paper section 2.3); vmap it over frames.

    Args:
      points: ``[N, 3]`` object points (world); valid: ``[N]``.
      world_from_template: ``[4, 4]`` template frame (z = height axis, outwards).
      viewpoint: ``[3]`` camera centre.
      table_normal, table_offset: the table plane ``normal . x = offset``.
      num_tiles: n (static); width: template side (static, metres).
      height_range: (low, high) clip (static, metres).
      occlusion_threshold: tiles; a sight line closer than this to a tile centre occludes.
      background_points, background_valid: other objects' points ``[B, 3]`` (optional).
    Returns:
      :class:`Heightmap` with ``[n*n]`` heights and types.
    """
    low, high = height_range
    t = num_tiles * num_tiles
    rot = world_from_template[:3, :3]
    origin = world_from_template[:3, 3]
    local = (points - origin[None, :]) @ rot
    h = local[:, 2]
    idx = jnp.where(valid, _tile_index(local, num_tiles, width), t)
    surface = _scatter_max(idx, h, t)
    is_surface = surface > -jnp.inf

    # Occlusion: the sight line v->p, projected along the height axis, beyond p (t > 1).
    q = tile_centres(num_tiles, width)  # [T, 2]
    v = (viewpoint - origin) @ rot
    d = local[:, :2] - v[None, :2]  # [N, 2]
    dd = jnp.sum(d * d, -1)
    ok = valid & (dd > 1e-12)
    inv = jnp.where(ok, 1.0 / jnp.where(ok, dd, 1.0), 0.0)
    rel_x = (q[:, 0] - v[0])[:, None]  # [T, 1]
    rel_y = (q[:, 1] - v[1])[:, None]
    dx, dy = d[None, :, 0], d[None, :, 1]  # [1, N]
    # One fused elementwise expression and one reduction over the points (no matmul).
    along = (rel_x * dx + rel_y * dy) * inv[None, :]  # [T, N]
    cross = rel_x * dy - rel_y * dx
    thr = occlusion_threshold * width / num_tiles
    occludes = ok[None, :] & (along > 1.0) & (cross * cross * inv[None, :] < thr * thr)
    shadow = v[2] + along * (h[None, :] - v[2])
    occlusion = jnp.max(jnp.where(occludes, shadow, -jnp.inf), axis=1)
    is_occ = ~is_surface & (occlusion > -jnp.inf)

    heights = jnp.where(is_surface, surface, jnp.where(is_occ, occlusion, low))
    types = jnp.where(
        is_surface, TileType.SURFACE, jnp.where(is_occ, TileType.OCCLUSION, TileType.VOID)
    ).astype(jnp.int32)

    # Background: the table's intersection with each tile's line S, and other objects.
    n_local = rot.T @ table_normal
    off_local = table_offset - jnp.sum(table_normal * origin)
    nz = n_local[2]
    hits = jnp.abs(nz) > 1e-6
    safe_nz = jnp.where(hits, nz, 1.0)
    table_h = jnp.where(hits, (off_local - q @ n_local[:2]) / safe_nz, -jnp.inf)
    # A frame tilted towards the table (nz < 0) meets it in front of the plane; beyond the
    # map that is ignored. Tilted up (nz > 0), the column below table_h is inside the table.
    table_h = jnp.where((table_h > high) & (nz < 0), -jnp.inf, table_h)
    background = table_h
    if background_points is not None:
        blocal = (background_points - origin[None, :]) @ rot
        bidx = jnp.where(background_valid, _tile_index(blocal, num_tiles, width), t)
        background = jnp.maximum(background, _scatter_max(bidx, blocal[:, 2], t))
    over = background > heights
    heights = jnp.where(over, background, heights)
    types = jnp.where(over, TileType.BACKGROUND, types).astype(jnp.int32)
    return Heightmap(heights=jnp.clip(heights, low, high), types=types)


extract_heightmap_jit = jax.jit(
    extract_heightmap, static_argnames=("num_tiles", "width", "height_range",
                                        "occlusion_threshold")
)


def extract_heightmaps(
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    frames: Float[Array, "C 4 4"],
    viewpoint: Float[Array, " 3"],
    table_normal: Float[Array, " 3"],
    table_offset: Float[Array, ""],
    *,
    num_tiles: int,
    width: Scalar,
    height_range: tuple[Scalar, Scalar],
    occlusion_threshold: float = 0.5,
    batch_size: int = 16,
) -> Heightmap:
    """:func:`extract_heightmap` for C frames of one object (``lax.map`` in vmapped chunks)."""
    fn = functools.partial(
        extract_heightmap, num_tiles=num_tiles, width=width, height_range=height_range,
        occlusion_threshold=occlusion_threshold,
    )
    return jax.lax.map(
        lambda f: fn(points, valid, f, viewpoint, table_normal, table_offset),
        frames, batch_size=batch_size,
    )



def hand_envelope(
    template_from_grasp: Float[Array, "4 4"],
    box: tuple[tuple[float, float, float], tuple[float, float, float]],
    *,
    num_tiles: int,
    width: Scalar,
    height_range: tuple[Scalar, Scalar],
) -> Float[Array, " T"]:
    """Lowest height of the hand box over each tile's line S (``high`` where S misses it).

    The box is given in the grasp frame and placed by ``template_from_grasp``; the line of
    tile q is (q_x, q_y, h) in the template frame (slab intersection).
    """
    low, high = height_range
    q = tile_centres(num_tiles, width)
    rot = template_from_grasp[:3, :3]
    trans = template_from_grasp[:3, 3]
    base = jnp.concatenate([q, jnp.zeros((q.shape[0], 1), q.dtype)], -1)
    o = (base - trans[None, :]) @ rot  # line origins in the grasp frame [T, 3]
    d = rot[2, :]  # template z in the grasp frame
    b0 = jnp.asarray(box[0], jnp.float32)
    b1 = jnp.asarray(box[1], jnp.float32)
    par = jnp.abs(d) < 1e-9
    safe_d = jnp.where(par, 1.0, d)
    t0 = (b0[None, :] - o) / safe_d[None, :]
    t1 = (b1[None, :] - o) / safe_d[None, :]
    lo = jnp.where(par[None, :], -_BIG, jnp.minimum(t0, t1))
    hi = jnp.where(par[None, :], _BIG, jnp.maximum(t0, t1))
    inside = (o >= b0[None, :]) & (o <= b1[None, :])
    ok_par = jnp.all(jnp.where(par[None, :], inside, True), -1)
    enter = jnp.max(lo, -1)
    leave = jnp.min(hi, -1)
    hit = ok_par & (enter <= leave)
    return jnp.clip(jnp.where(hit, enter, high), low, high)


def apply_envelope(hm: Heightmap, envelope: Float[Array, "*b T"]) -> Heightmap:
    """Void tiles and tiles below the hand envelope become void at the envelope height."""
    void = (hm.types == TileType.VOID) | (hm.heights < envelope)
    return Heightmap(
        heights=jnp.where(void, envelope, hm.heights),
        types=jnp.where(void, TileType.VOID, hm.types).astype(jnp.int32),
    )


