"""Seed 004: grasp selection by shape-template heightmaps (Herzog et al. 2014).

Pipeline (paper section 2, Fig. 2):

1. Segment the table and the objects (:mod:`jaxgrasp.planners.segmentation`).
2. Candidate frames (2.2): the convex hull of each object's points (scipy, outside jit,
   padded to ``max_facets`` with a mask); facets whose outward normal faces the viewpoint
   give a height axis at their centre; ``num_rotations`` (the paper's r) rotations about it.
3. Heightmaps (2.3, :func:`extract_heightmap`, jitted and vmapped over all frames): an
   n x n grid of side ``template_width`` in the plane Z through the facet centre, heights
   measured along the height axis (outwards positive, so object points are <= 0):

   - surface: the highest object point projecting into the tile;
   - occlusion: otherwise, if an object point p lies between the viewpoint v and the tile's
     line S (the sight line v->p, projected along the height axis onto Z, passes within
     ``occlusion_threshold`` of the tile centre, beyond p), the height where the sight line
     through p meets S; the highest such value;
   - void: otherwise; height = the lower height bound (the hand box clamps it later);
   - background: the table plane's intersection with S (and points of other objects); it
     overwrites a tile whose current height is lower. A table intersection above the upper
     height bound in front of a plane tilted towards the table is ignored, as in the
     authors' code (``HeightmapSampling::addTable`` skips ``z > max_z_value``; we keep it
     where the plane is tilted up, since there the whole column lies inside the table).

   Heights are clipped to ``height_range``.
4. Matching (2.5, 2.6): for library entry l, the hand's bounding box (``hand_box``, placed
   by the entry's hand pose) gives a lower envelope per tile; in both c and l every tile
   below it, and every void tile, becomes void at the envelope height ("tiles with exceeding
   values are set to type void"). Distances A (eqs. 1-4) or B (eq. 5) of the masked pair;
   beta and gamma over the failure pool; matching cost m (eq. 6). The |C| x |L| matrix and
   beta over all failures are batched computations (:func:`match_costs`).
5. Ranking: each candidate takes its cheapest feasible entry; the hand pose of that entry is
   moved into the candidate frame (world ``Grasps``); approaches from below the table and
   hand positions outside the workspace box are infeasible; with the gripper known
   (``hand_corners``), a hand that would enter the table is moved back along its approach by
   up to ``max_retreat`` until every box of the open hand clears it, else infeasible (the
   paper's robots executed "the best [grasp] that was reachable"); ``lax.top_k`` gives K.

Reconstructions (the extracted text lost or left open these; see also the module report):

- eq. (1) is used as a mean: ``s_sigma = (1/n^2) sum_i W_i |c_i - l_i|`` (the authors' code,
  ``TemplateDissimilarity::getScore`` of the first version, divides the weighted sum by the
  number of tiles); without it beta and gamma are O(100) and ``f_3``/``f_10`` of eq. (6) would
  be 1 for every failure, so feedback would have no effect.
- eq. (3): when no surface tile overlaps, ``o_sigma`` is capped at 1000 (the code's 0.001
  floor of the overlap ratio); when neither map has a surface tile, too.
- eq. (6): each factor ``1 - exp(-k x^2)`` is floored at 1e-4 (as in the code) so that m
  stays finite; an empty failure set gives the factor 1 (``beta = gamma = inf``).
- A candidate (or template) with no surface tile left inside the hand envelope gets
  sigma = inf (not in the paper: with distance A, s_sigma = 0 between two all-void maps
  would otherwise beat every real match despite the o_sigma cap).
- Heights in metres. The hand box and the envelope follow ``DismatchMeasure::computeMask``:
  outside the hand's footprint every tile is void (nothing there can touch the hand).
- A library hand pose is the world-from-grasp pose of the demonstrated grasp in the jaxgrasp
  grasp frame (+z approach, +x closing), stored relative to its template frame.
- Background: a table intersection above the upper height bound in front of a facet tilted
  towards the table is ignored (the authors' ``addTable``); without this such a facet saw
  only "background".
- Not in the paper: the table check and the retreat of step 5 (``table_clearance``,
  ``max_retreat``), and (in ``template_library.add_demonstration``) the demonstration's facet
  is the closest to the palm among those facing the hand.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.data import DATA_DIR, template_library_path
from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.grippers import GripperSpec
from jaxgrasp.perception.frames import plans_in_support_frame
from jaxgrasp.perception.validate import check_depth_batch, depth_status, plan_status
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import DepthBatch, Grasps, PlanResult, Reason, Status, pytree_dataclass

if TYPE_CHECKING:  # pragma: no cover
    from jaxgrasp.planners.template_library import TemplateLibrary

__all__ = [
    "DEFAULT_LIBRARY_DIR",
    "Heightmap",
    "TemplateConfig",
    "TemplateInputs",
    "TemplateParams",
    "TileType",
    "apply_envelope",
    "candidate_frames",
    "default_library_path",
    "default_params",
    "distance_a",
    "distance_b",
    "extract_heightmap",
    "extract_heightmap_jit",
    "extract_heightmaps",
    "facet_frames",
    "failure_gamma",
    "frame_from_facet",
    "hand_box",
    "hand_envelope",
    "library_hand_corners",
    "match_costs",
    "matching_cost",
    "pair_distance",
    "plan",
    "plan_from_depth",
    "prepare_inputs",
    "rotation_frames",
    "tile_centres",
]

DEFAULT_LIBRARY_DIR = DATA_DIR / "templates"  # the packaged libraries (jaxgrasp/data)
_BIG = 1e30
_MIN_RETREAT_RISE = 0.3


class TileType(enum.IntEnum):
    """Region type of a heightmap tile (the paper's s, v, o, b)."""

    SURFACE = 0
    VOID = 1
    OCCLUSION = 2
    BACKGROUND = 3


@dataclasses.dataclass(frozen=True)
class TemplateConfig:
    """Static settings of the template planner (paper defaults).

    Attributes:
      num_tiles: the paper's n (heightmaps are n x n), 30.
      template_width: side of a heightmap in metres (0.15 PR2, 0.25 Barrett); None takes
        ``GripperSpec.template_width``.
      num_rotations: the paper's r, rotations about each height axis, 16.
      max_facets: hull facets kept per object (16; the paper sets no number), the largest
        first, near-duplicates (same normal within 10 degrees, centres within 1.5 tiles)
        dropped.
      max_objects: object clusters planned on.
      num_object_points: object points per cluster used for heightmaps (padded subsample,
        256).
      occlusion_threshold: distance (tiles) of a sight line from a tile centre below which it
        occludes the tile's line S (the paper's threshold on the distance to conv({v} u S)).
      height_range: (low, high) clip of the heights in metres; None takes
        (-template_width, template_width / 2).
      distance: "A" (eq. 4) or "B" (eq. 5); the paper prefers B.
      max_approach_up: a grasp whose approach direction has a component along the table
        normal above this approaches from below the table and is infeasible.
      min_grasp_height: lowest height of the grasp origin above the table (metres).
      table_clearance: a grasp whose open hand (every gripper box, at the grasp and at the
        pre-grasp, :func:`jaxgrasp.sim.grippers_mjcf.hand_corners`) comes closer than this
        to the table plane (metres) is infeasible; checked where ``TemplateInputs`` carries
        ``hand_corners`` (:func:`plan_from_depth` does). Not in the paper's text: its robots
        executed "the best [grasp] that was reachable", with the PR2 pipeline's collision
        check against the table; this is that check for the table.
      max_retreat: a grasp whose hand would come closer than ``table_clearance`` to the
        table is first moved back along its approach until it clears it, by at most this
        (metres, 0.03: the PR2-like jaw's finger reach; 0 disables), provided the approach
        descends (rises at least 0.3 m per metre of retreat). Not in the paper: a
        planner-side stand-in for the compliant approach of its WAM ("a desired force of
        -1 N along the approaching direction") and the stop at the table; without it a
        grasp learned on a taller object puts the fingers into the table under a low one
        (a lying marker).
      workspace_min, workspace_max: box (world frame) the grasp origin must lie in.
      chunk_size: candidates per chunk of the |C| x |L| computation (None: about 2^25 tile
        pairs per chunk).
    """

    num_tiles: int = 30
    template_width: float | None = None
    num_rotations: int = 16
    max_facets: int = 16
    max_objects: int = 4
    num_object_points: int = 256
    occlusion_threshold: float = 0.5
    height_range: tuple[float, float] | None = None
    distance: str = "B"
    max_approach_up: float = 0.2
    min_grasp_height: float = 0.0
    table_clearance: float = 0.002
    max_retreat: float = 0.03
    workspace_min: tuple[float, float, float] = (-0.6, -0.6, -0.05)
    workspace_max: tuple[float, float, float] = (0.6, 0.6, 0.8)
    chunk_size: int | None = None

    def __post_init__(self):
        if self.num_tiles < 2:
            raise ValueError(f"TemplateConfig.num_tiles must be >= 2, got {self.num_tiles}")
        if self.num_rotations < 1:
            raise ValueError(f"TemplateConfig.num_rotations must be >= 1, got {self.num_rotations}")
        if self.distance not in ("A", "B"):
            raise ValueError(f"TemplateConfig.distance must be 'A' or 'B', got {self.distance!r}")
        if self.template_width is not None and not self.template_width > 0:
            raise ValueError(
                f"TemplateConfig.template_width must be > 0, got {self.template_width}"
            )
        if self.height_range is not None:
            object.__setattr__(self, "height_range", tuple(float(v) for v in self.height_range))
        for name in ("workspace_min", "workspace_max"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))

    def width(self) -> float:
        """The template width (metres); requires it to be set."""
        if self.template_width is None:
            raise ValueError("TemplateConfig.template_width is None; use for_gripper()")
        return float(self.template_width)

    def heights(self) -> tuple[float, float]:
        """(low, high) height clip in metres."""
        if self.height_range is not None:
            return self.height_range
        w = self.width()
        return (-w, 0.5 * w)

    def for_gripper(self, gripper: GripperSpec) -> TemplateConfig:
        """This config with the template width taken from the gripper where unset."""
        if self.template_width is not None:
            return self
        return dataclasses.replace(self, template_width=float(gripper.template_width))


@pytree_dataclass
class TemplateParams:
    """Differentiable weights of the distances and the matching cost.

    Attributes:
      w1, w2: distance A weights (surface-surface, other), the paper's w1 = 50, w2 = 12.
      k_surface, k_void, k_occlusion, k_background: distance B region weights, the paper's
        k_s = 2, k_v = 1, k_o = 0, k_b = 1.
      k0: distance B shape weight, the paper's k0 = 500.
      k1, k2: matching-cost shapes for beta and gamma (eq. 6): 3 and 10 with A, 1 and 1 with B.
    """

    w1: Float[Array, ""]
    w2: Float[Array, ""]
    k_surface: Float[Array, ""]
    k_void: Float[Array, ""]
    k_occlusion: Float[Array, ""]
    k_background: Float[Array, ""]
    k0: Float[Array, ""]
    k1: Float[Array, ""]
    k2: Float[Array, ""]


def default_params(distance: str) -> TemplateParams:
    """The paper's weights (section 3.1.3) for distance "A" or "B"."""
    if distance not in ("A", "B"):
        raise ValueError(f"distance must be 'A' or 'B', got {distance!r}")
    k1, k2 = (3.0, 10.0) if distance == "A" else (1.0, 1.0)
    f = lambda v: jnp.asarray(v, jnp.float32)
    return TemplateParams(
        w1=f(50.0), w2=f(12.0), k_surface=f(2.0), k_void=f(1.0), k_occlusion=f(0.0),
        k_background=f(1.0), k0=f(500.0), k1=f(k1), k2=f(k2),
    )


@functools.lru_cache(maxsize=2)
def _cached_default_params(distance: str) -> TemplateParams:
    """default_params, made once per distance (its arrays are immutable)."""
    return default_params(distance)


@pytree_dataclass
class Heightmap:
    """Grasp heightmaps, flattened row-major (row i along the frame's y, column j along x).

    Attributes:
      heights: ``[*batch, n*n]`` metres along the height axis (outwards positive).
      types: ``[*batch, n*n]`` int32 :class:`TileType`.
    """

    heights: Float[Array, "*batch T"]
    types: Int[Array, "*batch T"]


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


def tile_centres(num_tiles: int, width: float) -> Float[Array, "T 2"]:
    """(x, y) of every tile centre in the template plane, row-major (row = y)."""
    step = width / num_tiles
    c = (jnp.arange(num_tiles, dtype=jnp.float32) + 0.5) * step - 0.5 * width
    yy, xx = jnp.meshgrid(c, c, indexing="ij")
    return jnp.stack([xx.ravel(), yy.ravel()], -1)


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


def frame_from_facet(centre: np.ndarray, normal: np.ndarray) -> np.ndarray:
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


# ----------------------------------------------------------------------------- extraction


def _scatter_max(index: Array, values: Array, size: int) -> Array:
    """Per-bin maximum of ``values`` (bins ``[0, size)``, index == size is dropped)."""
    return jnp.full((size + 1,), -jnp.inf, values.dtype).at[index].max(values)[:size]


def _tile_index(local: Array, num_tiles: int, width: float) -> Array:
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
    width: float,
    height_range: tuple[float, float],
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
    width: float,
    height_range: tuple[float, float],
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


# ----------------------------------------------------------------------------- matching


def hand_envelope(
    template_from_grasp: Float[Array, "4 4"],
    box: tuple[tuple[float, float, float], tuple[float, float, float]],
    *,
    num_tiles: int,
    width: float,
    height_range: tuple[float, float],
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


def distance_a(c: Heightmap, l: Heightmap, params: TemplateParams) -> Float[Array, "*b"]:
    """Distance A, sigma = o_sigma * s_sigma (eqs. 1-4) of masked heightmaps (broadcasts).

    s_sigma = (1/n^2) sum_i W_i |c_i - l_i| with W = w1 where both tiles are surface, else w2;
    o_sigma = max(#s(c), #s(l)) / #s(c, l), capped at 1000.
    """
    t = c.heights.shape[-1]
    cs = c.types == TileType.SURFACE
    ls = l.types == TileType.SURFACE
    both = cs & ls
    diff = jnp.abs(c.heights - l.heights)
    s_sigma = jnp.sum(jnp.where(both, params.w1, params.w2) * diff, -1) / t
    n_c = jnp.sum(cs, -1).astype(jnp.float32)
    n_l = jnp.sum(ls, -1).astype(jnp.float32)
    n_cl = jnp.sum(both, -1).astype(jnp.float32)
    most = jnp.maximum(n_c, n_l)
    ratio = jnp.where(most > 0, n_cl / jnp.where(most > 0, most, 1.0), 0.0)
    o_sigma = 1.0 / jnp.clip(ratio, 1e-3, 1.0)
    return o_sigma * s_sigma


def distance_b(c: Heightmap, l: Heightmap, params: TemplateParams) -> Float[Array, "*b"]:
    """Distance B, kappa = k0 s_kappa + o_kappa (eq. 5) of masked heightmaps (broadcasts).

    o_kappa = (1/n^2) sum_j k_j (max{#j(c), #j(l)} - #j(c, l)); s_kappa = (1/n^2) sum |c - l|.
    """
    t = c.heights.shape[-1]
    weights = (params.k_surface, params.k_void, params.k_occlusion, params.k_background)
    o_kappa = 0.0
    for tile_type, k in zip(TileType, weights):
        cj = c.types == tile_type
        lj = l.types == tile_type
        n_c = jnp.sum(cj, -1).astype(jnp.float32)
        n_l = jnp.sum(lj, -1).astype(jnp.float32)
        n_cl = jnp.sum(cj & lj, -1).astype(jnp.float32)
        o_kappa = o_kappa + k * (jnp.maximum(n_c, n_l) - n_cl)
    s_kappa = jnp.sum(jnp.abs(c.heights - l.heights), -1) / t
    return params.k0 * s_kappa + o_kappa / t


def pair_distance(
    c: Heightmap, l: Heightmap, envelope: Array, params: TemplateParams, *, distance: str
) -> Array:
    """Distance of c and l after both are masked with the hand envelope (broadcasts)."""
    fn = distance_a if distance == "A" else distance_b
    return fn(apply_envelope(c, envelope), apply_envelope(l, envelope), params)


def _feedback_factor(x: Array, k: Array) -> Array:
    """1 - exp(-k x^2), floored at 1e-4; 1 for x = inf (no failures)."""
    finite = jnp.isfinite(x)
    xs = jnp.where(finite, x, 0.0)
    return jnp.where(finite, jnp.maximum(1.0 - jnp.exp(-k * xs * xs), 1e-4), 1.0)


def matching_cost(sigma: Array, beta: Array, gamma: Array, params: TemplateParams) -> Array:
    """m = sigma / ([1 - exp(-k1 beta^2)] [1 - exp(-k2 gamma^2)]) (eq. 6)."""
    return sigma / (_feedback_factor(beta, params.k1) * _feedback_factor(gamma, params.k2))


_CODE_SHIFT = {TileType.SURFACE: 0, TileType.OCCLUSION: 10, TileType.BACKGROUND: 20}


def _candidate_terms(hm: Heightmap) -> tuple[Array, Array, Array]:
    """Void heights pushed to -1e9 (so max(h, envelope) masks them) and packed type codes."""
    void = hm.types == TileType.VOID
    heights = jnp.where(void, -1e9, hm.heights)
    code = jnp.zeros(hm.types.shape, jnp.int32)
    for tile_type, shift in _CODE_SHIFT.items():
        code = jnp.where(hm.types == tile_type, jnp.int32(1 << shift), code)
    return heights, hm.types, code


def _type_counts(types: Array) -> Array:
    """``[..., 4]`` number of tiles of each TileType."""
    return jnp.stack([jnp.sum(types == t, -1) for t in TileType], -1).astype(jnp.float32)


def _unpack(packed: Array) -> list[Array]:
    """Three 10-bit counts (surface, occlusion, background) from a packed int32 sum."""
    return [((packed >> shift) & 1023).astype(jnp.float32) for shift in (0, 10, 20)]


def _fast_distance(
    c: tuple[Array, Array, Array], envelope: Array, lib: Heightmap, lib_counts: Array,
    params: TemplateParams, distance: str,
) -> Array:
    """Distance of candidate terms c against masked templates ``lib`` (broadcasting).

    Equal to ``pair_distance`` where both masked maps have a surface tile (inf otherwise:
    a hand region without object surface cannot hold a grasp), written as a few fused
    reductions over the tiles: masked type counts and overlaps are packed three 10-bit counts
    per int32.
    """
    ch, ct, code = c
    t = ch.shape[-1]
    keep = ch >= envelope  # candidate tile survives the hand mask (void tiles never do)
    same = keep & (ct == lib.types)
    diff = jnp.abs(jnp.maximum(ch, envelope) - lib.heights)
    n_c = _unpack(jnp.sum(jnp.where(keep, code, 0), -1))
    n_cl = _unpack(jnp.sum(jnp.where(same, code, 0), -1))
    n_l = [lib_counts[..., int(j)] for j in (TileType.SURFACE, TileType.OCCLUSION,
                                             TileType.BACKGROUND)]
    # A hand region without object surface (in either map) is no grasp: distance inf.
    has_surface = (n_c[0] > 0) & (n_l[0] > 0)
    if distance == "A":
        both = jnp.sum(jnp.where(same & (ct == TileType.SURFACE), diff, 0.0), -1)
        s_sigma = (params.w2 * jnp.sum(diff, -1) + (params.w1 - params.w2) * both) / t
        most = jnp.maximum(n_c[0], n_l[0])
        ratio = jnp.where(most > 0, n_cl[0] / jnp.where(most > 0, most, 1.0), 0.0)
        return jnp.where(has_surface, s_sigma / jnp.clip(ratio, 1e-3, 1.0), jnp.inf)
    void_cl = jnp.sum(((~keep) & (lib.types == TileType.VOID)).astype(jnp.int32), -1)
    n_c_void = t - (n_c[0] + n_c[1] + n_c[2])
    o_kappa = (
        params.k_surface * (jnp.maximum(n_c[0], n_l[0]) - n_cl[0])
        + params.k_occlusion * (jnp.maximum(n_c[1], n_l[1]) - n_cl[1])
        + params.k_background * (jnp.maximum(n_c[2], n_l[2]) - n_cl[2])
        + params.k_void * (jnp.maximum(n_c_void, lib_counts[..., int(TileType.VOID)])
                           - void_cl.astype(jnp.float32))
    )
    return jnp.where(has_surface, params.k0 * jnp.sum(diff, -1) / t + o_kappa / t, jnp.inf)


def match_costs(
    candidates: Heightmap,
    library: TemplateLibrary,
    params: TemplateParams,
    *,
    distance: str = "B",
    chunk_size: int | None = None,
) -> tuple[Array, Array, Array, Array]:
    """The |C| x |L| matching costs with feedback, batched.

    sigma is one ``[C, L]`` computation, beta one ``[C, P]`` computation over the whole
    failure pool reduced per owning entry (scatter-min), gamma one ``[P]`` computation.

    Args:
      candidates: ``[C, T]`` heightmaps.
      library: a :class:`~jaxgrasp.planners.template_library.TemplateLibrary` with L entries
        and a failure pool of P slots (``failure_entry`` names the owning entry).
      params: weights; distance: "A" or "B" (static); chunk_size: candidates per chunk
        (static; None: chunks of about 2^25 tile pairs).
    Returns:
      (m ``[C, L]``, sigma ``[C, L]``, beta ``[C, L]``, gamma ``[L]``); beta/gamma are inf
      for an entry without failures.
    """
    env = library.envelope  # [L, T]
    lib = apply_envelope(Heightmap(library.heights, library.types), env)
    lib_counts = _type_counts(lib.types)
    owner = library.failure_entry
    fvalid = library.failure_valid
    fail_env = env[owner]  # [P, T]
    fails = apply_envelope(Heightmap(library.failure_heights, library.failure_types), fail_env)
    fail_counts = _type_counts(fails.types)
    num_entries = env.shape[0]

    def per_chunk(c: Heightmap):
        terms = tuple(a[:, None, :] for a in _candidate_terms(c))  # [B, 1, T]
        sigma = _fast_distance(terms, env[None], Heightmap(lib.heights[None], lib.types[None]),
                               lib_counts[None], params, distance)  # [B, L]
        dist_f = _fast_distance(terms, fail_env[None],
                                Heightmap(fails.heights[None], fails.types[None]),
                                fail_counts[None], params, distance)  # [B, P]
        dist_f = jnp.where(fvalid[None, :], dist_f, jnp.inf)
        beta = jnp.full((c.heights.shape[0], num_entries), jnp.inf).at[:, owner].min(dist_f)
        return sigma, beta

    num, t = candidates.heights.shape
    if chunk_size is None:  # chunks of about 2^25 tile pairs
        chunk_size = max(1, min(num, (1 << 25) // max(1, t * (num_entries + owner.shape[0]))))
    pad = (-num) % chunk_size
    padded = jax.tree_util.tree_map(
        lambda a: jnp.concatenate([a, jnp.repeat(a[:1], pad, 0)]), candidates
    )
    chunks = jax.tree_util.tree_map(
        lambda a: a.reshape(-1, chunk_size, a.shape[-1]), padded
    )
    sigma, beta = jax.lax.map(per_chunk, chunks)
    sigma = sigma.reshape(-1, num_entries)[:num]
    beta = beta.reshape(-1, num_entries)[:num]
    gamma = failure_gamma(library, params, distance=distance)
    m = matching_cost(sigma, beta, gamma[None, :], params)
    return m, sigma, beta, gamma


def failure_gamma(library: TemplateLibrary, params: TemplateParams, *, distance: str) -> Array:
    """gamma(l, F_l) = min over the failures of entry l of the distance to l, ``[L]``."""
    env = library.envelope
    num_entries = env.shape[0]
    owner = jnp.clip(library.failure_entry, 0, max(num_entries - 1, 0))
    fail_env = env[owner]
    fails = apply_envelope(Heightmap(library.failure_heights, library.failure_types), fail_env)
    lib_of_fail = apply_envelope(Heightmap(library.heights[owner], library.types[owner]),
                                 fail_env)
    gamma_f = _fast_distance(_candidate_terms(lib_of_fail), fail_env, fails,
                             _type_counts(fails.types), params, distance)
    gamma_f = jnp.where(library.failure_valid, gamma_f, jnp.inf)
    return jnp.full((num_entries,), jnp.inf).at[owner].min(gamma_f)


# ----------------------------------------------------------------------------- planner


@pytree_dataclass
class TemplateInputs:
    """Everything the jitted planner needs for one scene.

    Attributes:
      object_points: ``[K, N, 3]`` world points of K object clusters; object_valid ``[K, N]``
        (prepare_inputs keeps the clusters with points, K padded to a power of two).
      frames: ``[F, 4, 4]`` world-from-template facet frames (rotation 0); prepare_inputs
        puts the valid ones first and pads F to a power of two (at least 4, at most
        ``max_objects * max_facets``).
      frame_object: ``[F]`` int32 cluster of each frame; frame_valid ``[F]``.
      viewpoint: ``[3]`` camera centre.
      table_normal: ``[3]`` (up); table_offset: ``[]``.
      library: the template library.
      hand_corners: ``[L, 2, M, 3]`` corners of the open hand of each library entry in the
        grasp frame, at the grasp and at the pre-grasp (or None: no table check). Only the
        open hand is checked: closing fingers (a Barrett-like finger bent outwards sweeps
        lower as it closes) may still touch the table after the approach.
    """

    object_points: Float[Array, "K N 3"]
    object_valid: Bool[Array, "K N"]
    frames: Float[Array, "F 4 4"]
    frame_object: Int[Array, " F"]
    frame_valid: Bool[Array, " F"]
    viewpoint: Float[Array, " 3"]
    table_normal: Float[Array, " 3"]
    table_offset: Float[Array, ""]
    library: Any
    hand_corners: Float[Array, "L 2 M 3"] | None = None


def _candidate_heightmaps(inputs: TemplateInputs, config: TemplateConfig):
    """World-from-template frames ``[C, 4, 4]``, validity ``[C]`` and heightmaps ``[C, T]``."""
    r = config.num_rotations
    frames = jax.vmap(lambda f: rotation_frames(f, r))(inputs.frames)  # [F, R, 4, 4]
    num_frames = frames.shape[0]
    frames = frames.reshape(num_frames * r, 4, 4)
    obj = jnp.repeat(inputs.frame_object, r)
    valid = jnp.repeat(inputs.frame_valid, r)
    k, n = inputs.object_valid.shape
    flat_points = inputs.object_points.reshape(k * n, 3)
    flat_valid = inputs.object_valid.reshape(k * n)
    owner = jnp.repeat(jnp.arange(k), n)

    def one(frame, o):
        return extract_heightmap(
            inputs.object_points[o], inputs.object_valid[o], frame, inputs.viewpoint,
            inputs.table_normal, inputs.table_offset, num_tiles=config.num_tiles,
            width=config.width(), height_range=config.heights(),
            occlusion_threshold=config.occlusion_threshold,
            background_points=flat_points if k > 1 else None,
            background_valid=flat_valid & (owner != o) if k > 1 else None,
        )

    hms = jax.lax.map(lambda a: one(*a), (frames, obj), batch_size=16)
    return frames, valid, hms


def plan(
    params: TemplateParams, inputs: TemplateInputs, *, config: TemplateConfig, key: Array,
    num_grasps: int = 16,
) -> PlanResult:
    """Template-matching grasp planner (jit with ``config`` and ``num_grasps`` static).

    Args:
      params: :class:`TemplateParams`.
      inputs: :class:`TemplateInputs` (clusters, facet frames, table, library).
      config: :class:`TemplateConfig` with ``template_width`` set.
      key: PRNG key (unused: the planner is deterministic given its inputs; kept for the
        common planner signature).
      num_grasps: K.
    Returns:
      PlanResult with K world-frame grasps, best (lowest matching cost m) first, score = -m;
      ``info`` holds per grasp ``entry`` (library index), ``candidate_heights`` and
      ``candidate_types`` (for :func:`~jaxgrasp.planners.template_library.record_failure`),
      ``matching_cost``, ``sigma``, ``beta``, ``gamma`` and ``template_frame``, and the
      stage counts ``num_candidates`` (candidate heightmaps), ``num_matched``,
      ``num_feasible`` and ``num_valid``. Status NO_GRASP_FOUND with reason NO_CANDIDATES
      when there is no candidate heightmap, ALL_REJECTED when every one was rejected.
    """
    del key
    lib = inputs.library
    frames, cand_valid, hms = _candidate_heightmaps(inputs, config)
    m, sigma, beta, gamma = match_costs(
        hms, lib, params, distance=config.distance, chunk_size=config.chunk_size
    )
    world_from_grasp = jnp.einsum("cij,ljk->clik", frames, lib.template_from_grasp)
    approach = world_from_grasp[..., :3, 2]
    pos = world_from_grasp[..., :3, 3]
    up = inputs.table_normal[None, None, :]
    rise = -jnp.sum(approach * up, -1)  # height gained per metre of retreat
    from_below = -rise > config.max_approach_up
    height = jnp.sum(pos * up, -1) - inputs.table_offset
    clear_table = jnp.ones_like(from_below)
    if inputs.hand_corners is not None:  # the open hand stays above the table
        corners = inputs.hand_corners.reshape(inputs.hand_corners.shape[0], -1, 3)  # [L, M, 3]
        n_rot = jnp.einsum("d,clde->cle", inputs.table_normal, world_from_grasp[..., :3, :3])
        lowest = jnp.min(jnp.einsum("cle,lme->clm", n_rot, corners), -1) + height
        # Retreat along the approach until the hand clears the table, by at most
        # max_retreat; a grasp that would need more is infeasible.
        need = config.table_clearance - lowest
        steep = rise > _MIN_RETREAT_RISE
        retreat = jnp.where((need > 0) & steep, need / jnp.where(steep, rise, 1.0), 0.0)
        clear_table = (need <= 0) | (steep & (retreat <= config.max_retreat))
        pos = pos - retreat[..., None] * approach
        world_from_grasp = world_from_grasp.at[..., :3, 3].set(pos)
        height = jnp.sum(pos * up, -1) - inputs.table_offset
    lo = jnp.asarray(config.workspace_min, jnp.float32)
    hi = jnp.asarray(config.workspace_max, jnp.float32)
    in_box = jnp.all((pos >= lo[None, None, :]) & (pos <= hi[None, None, :]), -1)
    feasible = (
        ~from_below & (height >= config.min_grasp_height) & in_box & cand_valid[:, None]
        & jnp.isfinite(m) & clear_table
    )
    cost = jnp.where(feasible, m, jnp.inf)
    best_entry = jnp.argmin(cost, 1)
    best_cost = jnp.take_along_axis(cost, best_entry[:, None], 1)[:, 0]
    k = min(num_grasps, best_cost.shape[0])
    neg, order = jax.lax.top_k(-best_cost, k)
    entry = best_entry[order]
    pose = world_from_grasp[order, entry]
    valid = jnp.isfinite(neg)
    grasps = Grasps(
        position=pose[:, :3, 3],
        quaternion=matrix_to_quat(pose[:, :3, :3]),
        width=lib.fingers[entry, 0],
        score=jnp.where(valid, neg, -jnp.inf),
        valid=valid,
        fingers=lib.fingers[entry, 1:],
    )
    if k < num_grasps:
        pad = num_grasps - k
        grasps = jax.tree_util.tree_map(
            lambda a: jnp.concatenate([a, jnp.repeat(a[:1], pad, 0)]), grasps
        )
        grasps = grasps.replace(valid=grasps.valid.at[k:].set(False))
        order = jnp.concatenate([order, jnp.repeat(order[:1], pad)])
        entry = jnp.concatenate([entry, jnp.repeat(entry[:1], pad)])
    grasps = grasps.sanitized()
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {
        "entry": entry.astype(jnp.int32),
        "candidate_heights": hms.heights[order],
        "candidate_types": hms.types[order],
        "template_frame": frames[order],
        "matching_cost": m[order, entry],
        "sigma": sigma[order, entry],
        "beta": beta[order, entry],
        "gamma": gamma[entry],
        # stage counts: candidate heightmaps (facet frames x rotations), matched (a finite
        # matching cost m with some entry), feasible (approach, table, workspace), kept
        "num_candidates": count(cand_valid),
        "num_matched": count(jnp.any(jnp.isfinite(m), 1) & cand_valid),
        "num_feasible": count(jnp.any(feasible, 1)),
        "num_valid": count(grasps.valid),
    }
    # no candidate heightmap (no object cluster with a facet): NO_CANDIDATES
    status, reason = plan_status(False, Reason.NONE, info["num_candidates"],
                                 jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


_plan_jit = jax.jit(plan, static_argnames=("config", "num_grasps"))


@functools.partial(jax.jit, static_argnames=("num_points", "max_clusters", "num_object_points"))
def _segment_and_sample(key, points, valid, viewpoint, *, num_points, max_clusters,
                        num_object_points):
    """Segmentation plus a per-cluster subsample of ``num_object_points`` points."""
    from jaxgrasp.planners.segmentation import segment_scene, subsample

    k_seg, k_sub = jax.random.split(key)
    seg = segment_scene(k_seg, points, valid, viewpoint, num_points=num_points,
                        max_clusters=max_clusters)
    keys = jax.random.split(k_sub, max_clusters)

    def per_cluster(kk, c):
        idx, ok = subsample(kk, (seg.labels == c) & seg.valid, num_object_points)
        return seg.points[idx], ok & seg.cluster_valid[c]

    obj, ok = jax.vmap(per_cluster)(keys, jnp.arange(max_clusters))
    return seg, obj, ok


def prepare_inputs(
    key: Array,
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    viewpoint: Float[Array, " 3"],
    library: TemplateLibrary,
    *,
    config: TemplateConfig,
    segment_points: int = 1024,
    gripper: GripperSpec | None = None,
) -> TemplateInputs:
    """Segmentation (jitted), hulls and facet frames (NumPy) -> :class:`TemplateInputs`.

    Args:
      key: PRNG key (RANSAC and subsampling).
      points: ``[N, 3]`` world points of one depth image; valid ``[N]``.
      viewpoint: ``[3]`` camera centre.
      library: the template library.
      config: planner config with ``template_width`` set.
      segment_points: padded size of the segmentation subsample.
      gripper: the library's gripper; when given, the open hand's corners of every entry
        (``hand_corners``) let the planner skip grasps whose hand would enter the table.
    """
    seg, obj, ok = _segment_and_sample(
        key, points, valid, viewpoint, num_points=segment_points,
        max_clusters=config.max_objects, num_object_points=config.num_object_points,
    )
    obj_np, ok_np = np.asarray(obj), np.asarray(ok)
    # Clusters with points first, padded to a power of two: a one-object scene plans on
    # one cluster (and needs no other objects' points as background).
    keep = np.flatnonzero(ok_np.any(1))
    num_clusters = 1 << max(len(keep) - 1, 0).bit_length()
    take = np.r_[keep, np.zeros(num_clusters - len(keep), np.int64)].astype(np.int32)
    obj_np = obj_np[take]
    ok_np = ok_np[take] & (np.arange(num_clusters) < len(keep))[:, None]
    vp = np.asarray(viewpoint, np.float64)
    tile = config.width() / config.num_tiles
    frames, fobj = [], []
    for c in range(len(keep)):
        f, v = candidate_frames(obj_np[c][ok_np[c]], vp, max_facets=config.max_facets, tile=tile)
        frames.append(f[v])
        fobj.append(np.full(int(v.sum()), c, np.int32))
    frames.append(np.zeros((0, 4, 4), np.float32))
    fobj.append(np.zeros(0, np.int32))
    frames_np = np.concatenate(frames)
    fobj_np = np.concatenate(fobj)
    # Valid frames first, padded to a bucket (a power of two, at least 4) so that scenes
    # with few objects do not pay for empty cluster slots; one compilation per bucket.
    num = frames_np.shape[0]
    size = min(max(4, 1 << max(num - 1, 0).bit_length()),
               config.max_objects * config.max_facets)
    pad = size - num
    fvalid_np = np.r_[np.ones(num, bool), np.zeros(pad, bool)]
    frames_np = np.concatenate([frames_np, np.tile(np.eye(4, dtype=np.float32), (pad, 1, 1))])
    fobj_np = np.r_[fobj_np, np.zeros(pad, np.int32)]
    return TemplateInputs(
        object_points=jnp.asarray(obj_np), object_valid=jnp.asarray(ok_np),
        frames=jnp.asarray(frames_np),
        frame_object=jnp.asarray(fobj_np),
        frame_valid=jnp.asarray(fvalid_np),
        viewpoint=jnp.asarray(viewpoint, jnp.float32),
        table_normal=seg.table.normal, table_offset=seg.table.offset, library=library,
        hand_corners=None if gripper is None else library_hand_corners(library, gripper=gripper),
    )


@functools.lru_cache(maxsize=64)
def _hand_corners_cached(gripper: GripperSpec, fingers: bytes, shape: tuple[int, int]):
    from jaxgrasp.sim.grippers_mjcf import hand_corners

    f = np.frombuffer(fingers, np.float32).reshape(shape)
    at_grasp, at_pregrasp = hand_corners(f[:, 0], f[:, 1:] if shape[1] > 1 else None,
                                         gripper=gripper)
    return np.stack([at_grasp, at_pregrasp], 1).astype(np.float32)


def library_hand_corners(library: TemplateLibrary, *, gripper: GripperSpec) -> Array:
    """``[L, 2, M, 3]`` open-hand corners of every library entry (grasp frame; cached).

    Row 0 at the grasp, row 1 at the pre-grasp (see
    :func:`jaxgrasp.sim.grippers_mjcf.hand_corners`), posed by the default rollout
    protocol (``SimConfig()``: finger clearance and pre-grasp offset).

    Raises:
      ValueError: the library was built for another gripper (by name).
    """
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if gripper.name != library.gripper:
        raise ValueError(f"gripper: the library was built for {library.gripper!r}, got "
                         f"{gripper.name!r}")
    fingers = np.ascontiguousarray(np.asarray(library.fingers, np.float32))
    if fingers.shape[0] == 0:
        raise ValueError("library: the template library has no entries")
    return jnp.asarray(_hand_corners_cached(gripper, fingers.tobytes(), fingers.shape))


@jax.jit
def _world_points(batch: DepthBatch) -> tuple[Array, Array]:
    """World points ``[H*W, 3]`` and validity of one depth image (no normals)."""
    from jaxgrasp.geometry import deproject

    pts = deproject(batch.depth, batch.camera, world=True)
    return pts.reshape(-1, 3), batch.valid.reshape(-1)


def default_library_path(gripper: GripperSpec) -> Path:
    """Where :func:`plan_from_depth` looks for a library when none is given.

    ``$JAXGRASP_TEMPLATE_LIBRARY`` if set, else the library shipped with the package for the
    gripper (``jaxgrasp/data/templates/<gripper.name>.npz``, built by ``python -m
    jaxgrasp.data.build``; see :func:`jaxgrasp.data.template_library_path`).

    Raises:
      ValueError: no library is packaged for this gripper (the message lists those that are).
    """
    env = os.environ.get("JAXGRASP_TEMPLATE_LIBRARY")
    if env:
        return Path(env)
    return template_library_path(gripper.name)


@plans_in_support_frame
def plan_from_depth(
    batch: DepthBatch,
    *,
    gripper: GripperSpec,
    key: Array,
    num_grasps: int = 16,
    library: TemplateLibrary | str | os.PathLike | None = None,
    distance: str | None = None,
    params: TemplateParams | None = None,
    config: TemplateConfig | None = None,
    **options: Any,
) -> PlanResult:
    """Plans template grasps on one depth image (the un-jitted convenience entry point).

    Args:
      batch: a DepthBatch with batch shape ``()`` (one image).
      gripper: the gripper; its ``template_width`` sets the heightmap size.
      key: PRNG key.
      num_grasps: K.
      library: a TemplateLibrary, a path to one, or None for the packaged library of the
        gripper (:func:`default_library_path`).
      distance: "A" or "B" (default: the config's, "B").
      params: weights (default: the paper's for the distance).
      config: a TemplateConfig; other ``options`` override its fields.
    Returns:
      PlanResult with ``[K]`` grasps (see :func:`plan`): in the world frame with a camera
      pose (``batch.camera.pose_known``), else in the camera frame, planned in a frame built
      on the support plane found in the depth (:mod:`jaxgrasp.perception.frames`; status
      BAD_INPUT with reason NO_SUPPORT_PLANE where none is found); BAD_INPUT with
      ``Reason.EMPTY_DEPTH`` for a depth map without any reading.
    Raises:
      ValueError: bad options, an empty library, or a library built for another gripper
        or another heightmap size; the shared depth rule of
        :mod:`jaxgrasp.perception.validate` (inf, negative, not-metres depth, bad camera);
        ``num_grasps`` outside [1, ``MAX_NUM_GRASPS``].
    """
    from jaxgrasp.planners.template_library import (
        TemplateLibrary,
        compact_failures,
        load_library,
    )

    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    if batch.batch_shape != ():
        raise ValueError(f"batch: expected one depth image (batch shape ()), got "
                         f"{batch.batch_shape}")
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    num_grasps = check_num_grasps(num_grasps)
    check_depth_batch(batch)  # the shared rule: inf / negative / not metres / bad camera
    config = config or TemplateConfig()
    known = {f.name for f in dataclasses.fields(TemplateConfig)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ValueError(f"options: unknown template planner options {unknown}")
    if distance is not None:
        options["distance"] = distance
    config = dataclasses.replace(config, **options).for_gripper(gripper)
    if library is None:
        path = default_library_path(gripper)
        if not path.exists():
            raise FileNotFoundError(
                f"library: no template library given and none at {str(path)!r}; build one "
                "with `python experiments/make_demos.py` (or `python -m jaxgrasp.data.build`)"
                " or pass library=PATH (or set JAXGRASP_TEMPLATE_LIBRARY)"
            )
        library = load_library(path)
    elif not isinstance(library, TemplateLibrary):
        library = load_library(library)
    if library.num_entries == 0:
        raise ValueError("library: the template library has no entries")
    if library.num_tiles != config.num_tiles or abs(library.template_width - config.width()) > 1e-9:
        raise ValueError(
            f"library: built for {library.num_tiles} tiles of width {library.template_width} m,"
            f" but the planner uses {config.num_tiles} tiles of width {config.width()} m"
        )
    config = dataclasses.replace(config, height_range=tuple(library.height_range))
    library = compact_failures(library)
    params = params or _cached_default_params(config.distance)
    points, valid = _world_points(batch)
    viewpoint = batch.camera.world_from_camera[:3, 3]
    k_prep, k_plan = jax.random.split(key)
    inputs = prepare_inputs(k_prep, points, valid, viewpoint, library,
                            config=config, gripper=gripper)
    result = _plan_jit(params, inputs, config=config, key=k_plan, num_grasps=num_grasps)
    bad, bad_reason = depth_status(batch.depth, batch.camera)  # here: NONE or EMPTY_DEPTH
    grasps = result.grasps.replace(valid=result.grasps.valid & ~bad)
    return result.replace(
        grasps=grasps, info={**result.info, "num_valid": jnp.sum(grasps.valid).astype(jnp.int32)},
        status=jnp.where(bad, Status.BAD_INPUT, result.status).astype(jnp.int32),
        reason=jnp.where(bad, bad_reason, result.reason).astype(jnp.int32))
