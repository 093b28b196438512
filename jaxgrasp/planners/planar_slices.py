"""Seed 002 planner: planar grasps in rotated depth-map slices, 6-DoF grasps from pairs.

Klingbeil, Rao, Carpenter, Ganapathi, Ng, Khatib, "Grasping with Application to an
Autonomous Checkout Robot", ICRA 2011, section III-A. One pure function per stage, each
written for one depth map and batched with ``vmap`` in :func:`plan`:

1. Dense depth (:func:`jaxgrasp.planners.depth_fill.dense_depth`): downsample by
   ``config.downsample``, fill holes by neighbour averaging, Gaussian smoothing. The mask of
   measured pixels is kept; contacts are only ever placed on measured pixels.
2. Rotated slices (:func:`rotate_maps`): for each search angle the dense depth, its 3D points
   and normals (camera frame, computed once on the unrotated map) are resampled (nearest
   neighbour) on a square canvas of side ``ceil(hypot(h, w))`` that holds any rotation of the
   image. Canvas column direction at angle a is (cos a, sin a) in (row, column) of the image,
   so 0 degrees searches down the image columns and 90 degrees along the rows, as in Fig. 5.
3. Planar grasps (:func:`planar_search`): along every canvas column, every pixel pair
   (i, j = i + k), 1 <= k <= ``config.band`` (the static band B), is scored with the paper's
   f = [min(-n_i.c, n_j.c), min(delta/delta_des, delta_des/delta), min(s/s_des, s_des/s)] and
   J_g = theta.f subject to delta <= delta_max and s <= s_max. The search is a ``lax.scan`` over
   the B offsets of whole [A, D, D] canvases and keeps, for every start pixel i, its best
   partner j. The top ``planar_per_angle`` start pixels per angle are kept (fixed n, mask).
4. Robust grasps (:func:`sample_pairs`, :func:`score_pairs`): ``num_samples`` pairs
   (g^mu, g^eta) are drawn with ``jax.random.categorical``: g^mu from all planar grasps with
   probability proportional to J_g, g^eta from the planar grasps of the same search angle that
   are similar (|delta difference|, |s difference| within tolerances) and whose centre is
   pad_width + pad_margin (+- separation_tolerance) away, again proportional to J_g. Each pair
   is scored by J_G over S_int and S_ext with the paper's discounts, turned into a pose, and
   the top ``num_grasps`` distinct grasps survive a greedy non-maximum suppression.

Reconstructions (the paper gives the quantities in words and figures only):

* grasp-depth delta of the planar grasp (i, j): the part of the column's profile between the
  two contacts that both fingers enclose, measured along the optical axis (the planar grasp's
  approach is the viewing direction): ``delta = min(z_i, z_j) - min_{i<m<j} z_m``. A pair with
  nothing between the fingers (delta < ``min_grasp_depth``) is not a planar grasp; neither is
  k = 1 (no interior). Interior pixels that were holes are allowed up to
  ``max_hole_fraction`` of the interior (their depth comes from the filled map).
* spread s = |p_j - p_i| (3D, camera frame); s >= ``min_spread`` as well as s <= s_max.
* normals are oriented towards the camera (outwards from the visible surface); the smoothing
  turns depth discontinuities at silhouettes into slopes whose normals face outwards, which
  is what the first feature rewards. ``min_normal_alignment`` (default 0.5, our addition)
  drops pairs whose contact normals are more than 60 degrees off the closing axis (chords
  that cut the corner of a wide object otherwise pass the paper's constraints).
* S_int: planar grasps on the line between g^mu and g^eta, S_ext: on the line extending
  ``exterior_length`` metres past each end. Both are sampled at ``num_interior`` (t in [0, 1],
  the pair itself included) and 2 x ``num_exterior`` positions of the pair model: at
  parameter t the model planar grasp lies on canvas column round(lerp(col_mu, col_eta, t))
  between rows round(lerp(i_mu, i_eta, t)) and round(lerp(j_mu, j_eta, t)). The planar grasp
  evaluated there "exists" when both contacts are measured, in the band, delta >= min and
  s >= min; it breaks the constraints when it exists and delta > delta_max or s > s_max.
* Delta of a neighbour g: the sum of the differences between g and the pair model (linear
  interpolation of the pair's values at t) in the two contact depths, the grasp-depth and the
  spread, divided by ``params.discount_scale`` (metres; a differentiable parameter):
  ``Delta = (|z_i - z^_i| + |z_j - z^_j| + |delta - delta^| + |s - s^|) / discount_scale``.
  discount = 0 when g does not exist, 1/(1 + Delta) otherwise; an S_int member that breaks the
  constraints makes J_G = -inf (the pair is invalid) instead of multiplying by -inf.
* Orientation: the paper's c (contact i to contact j) is the grasp frame's +x (closing axis,
  the mean of the two pairs' c); its u (normal of the plane of the four contacts,
  cross(c, v)) is +z (the approach), oriented away from the camera; its v (p^eta - p^mu,
  along the pads) is +y up to orthogonalisation. s = mean spread.
* Position (``placement="enclose"``, the default): the paper's grasp-depth is "the length of
  the portion of the object that the gripper would grab along the grasp orientation", so the
  fingers must enclose about delta_des of the object below its top, not end at the measured
  contacts (which, on a smoothed silhouette, lie wherever the slope's normal turns outwards,
  often just under the rim). Along the view axis (depth z):
  ``top = min over {mu, eta} of (min(z_i, z_j) - delta)`` (the highest point between the
  contacts); ``floor_f`` = the nearest surface under the fingers (column pixels
  ``finger_gap .. finger_reach`` outside each contact of both planar grasps: where the
  opened fingers descend); ``floor_p`` = the nearest surface within ``palm_reach`` outside the
  contacts (the palm is delta_max = finger_depth behind the fingertips);
  ``tip = min(top + delta_des, floor_f - floor_margin, floor_p + delta_max - floor_margin)``.
  The pair is invalid when ``tip - top < min_enclosed``. The fingertips go to the pair centre
  moved along the view axis to depth ``tip``; the origin (pad centre) is ``pad_standoff`` =
  pad_height / 2 back along the approach. ``width = spread + 2 width_margin`` (the measured
  contacts lie inside the true edge after smoothing; the simulator adds its own clearance
  when opening). ``placement="contacts"`` is the previous rule: origin = pair centre moved
  back by ``pad_standoff`` (fingertips at the contacts).
* Top view (``view="top"``, the default): the camera's world points binned on a grid, height
  = highest point per cell. Unseen cells (inside cavities, behind silhouettes, between sparse
  points) take the lowest height among their seen 3x3 neighbours, repeated
  ``fill_iterations`` times (``top_fill="lowest"``), instead of the average that bridged a
  mug's wall top and the table into a smooth ghost slope (``top_fill="average"``).

Defaults (why they differ from the paper's camera-view search): the PR2 searched its own
camera image and approached along u; here the camera looks 32 degrees off vertical, so u
(ill-conditioned when the four contacts are nearly coplanar with the ray) tilted the grasps
along the line of sight and the fingers met the table or the object's flank. The defaults
search a virtual top-down map (``view="top"``), whose view axis is the approach
(``approach="vertical"``: +z = world down, +x the horizontal part of c, width the horizontal
contact distance), so delta, the fingertip depth and the approach are measured along the
same axis, as in the paper's planar grasp. ``view="camera", approach="contacts"`` is the
paper's literal setting.

Deviations: planar grasps are kept per start pixel (its best partner) before the top-n
selection, so the n grasps of an angle are n different start pixels; grasp pairs are taken
within one search angle.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.geometry import (
    deproject,
    grasp_frame,
    matrix_to_quat,
    normals_from_depth,
    safe_norm,
    safe_normalize,
)
from jaxgrasp.grippers import GripperKind, GripperSpec, config_dir
from jaxgrasp.perception.frames import plans_in_support_frame
from jaxgrasp.perception.validate import check_depth_batch, depth_status, plan_status
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.planners.depth_fill import dense_depth, working_camera
from jaxgrasp.types import Camera, DepthBatch, Grasps, PlanResult, pytree_dataclass

__all__ = [
    "Canvas",
    "PlanarGrasp",
    "PlanarSlicesConfig",
    "PlanarSlicesParams",
    "auto_band",
    "canvas_size",
    "evaluate_planar",
    "load_config",
    "plan",
    "plan_from_depth",
    "planar_search",
    "prepare",
    "prepare_top",
    "rotate_maps",
    "sample_pairs",
    "score_pairs",
    "surrogate_score",
    "top_planar",
]

FORMAT_VERSION = 1


@dataclasses.dataclass(frozen=True)
class PlanarSlicesConfig:
    """Static settings of the planar-slices planner (hashable; lengths in metres).

    Attributes:
      angles: search angles in degrees (the paper: 0, 45, 90, 135).
      view: ``"top"`` (default) searches a virtual top-down orthographic depth map of the
        scene (the world points binned on a ``grid_size``^2 grid of ``grid_resolution`` metres
        per cell around their centroid, height = highest point per cell; world +z must be the
        table normal), ``"camera"`` searches the camera's own depth map.
      grid_size, grid_resolution: the top view's grid (cells, metres per cell).
      approach: ``"vertical"`` (default, for tabletop scenes: +z is world down, +x the
        horizontal part of c, width the horizontal contact distance) or ``"contacts"`` (the
        paper: +z is u, the normal of the plane of the four contacts).
      band: B, the largest pixel separation k = j - i along a canvas column (static); choose
        it so that B pixels at the nearest depth span s_max (:func:`auto_band`).
      downsample: integer block size applied to the depth map before searching.
      fill_iterations: hole-filling passes (neighbour averaging).
      smooth_sigma, smooth_radius: Gaussian smoothing of the dense map (pixels).
      max_spread: the paper's s_max (gripper's largest opening).
      min_spread: smallest spread of a planar grasp.
      desired_spread: the paper's s_des.
      max_grasp_depth: the paper's delta_max (fingertip to palm).
      min_grasp_depth: smallest grasp-depth of a planar grasp (something between the fingers).
      desired_grasp_depth: the paper's delta_des.
      min_normal_alignment: smallest first feature min(-n_i.c, n_j.c) of a planar grasp.
      max_hole_fraction: largest fraction of a planar grasp's interior that may be holes.
      planar_per_angle: the paper's n for planar grasps, kept per search angle.
      num_samples: number of sampled planar-grasp pairs (the RANSAC-like iterations).
      pad_width: fingertip pad width; pairs are pad_width + pad_margin apart.
      pad_margin: the paper's "slightly larger than the pad width" margin.
      separation_tolerance: allowed deviation of a pair's separation from its target.
      similar_grasp_depth, similar_spread: "similar planar grasps" tolerances.
      max_pair_cosine: largest |cos| between the pair direction v and the closing axis c.
      num_interior: samples of the pair model between the pair (S_int, ends included).
      num_exterior: samples of the pair model past each end (S_ext).
      exterior_length: how far S_ext extends past each end of the pair.
      num_grasps: K, grasps returned per scene (the paper's top n distinct grasps).
      nms_pool: best pairs that enter the non-maximum suppression.
      nms_distance: grasps closer than this (and within nms_angle) are duplicates.
      nms_angle: degrees between closing axes (and approach axes) of duplicates.
      pad_standoff: the grasp origin is this far back (along -z) from the mean contact point,
        so that the fingertips, which reach pad_height / 2 past the origin (the simulator's
        convention), end at the measured contacts; ``plan_from_depth`` uses
        ``gripper.pad_height / 2``.
      placement: ``"enclose"`` (default: fingertips delta_des below the top, above the
        floor, see the module docstring) or ``"contacts"`` (fingertips at the contacts).
      top_fill: top view hole filling, ``"lowest"`` (default: lowest seen 3x3 neighbour) or
        ``"average"`` (neighbour averaging of :func:`dense_depth`).
      width_margin: width = spread + 2 x width_margin (capped below s_max).
      finger_gap, finger_reach: canvas pixels this far outside each contact are under the
        descending finger (``plan_from_depth``: reach = 1 cm clearance + finger thickness).
      palm_reach: pixels up to this far outside each contact are under the palm.
      finger_pixels: static number of pixels scanned outside each contact.
      floor_margin: fingertips (and palm) stay this far above the surfaces below them.
      min_enclosed: smallest enclosed length ``tip - top`` of a valid grasp.
      surrogate_temperature: softmax temperature of :func:`surrogate_score`.
    """

    angles: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0)
    view: str = "top"
    approach: str = "vertical"
    grid_size: int = 128
    grid_resolution: float = 0.006
    band: int = 32
    downsample: int = 1
    fill_iterations: int = 16
    smooth_sigma: float = 1.0
    smooth_radius: int = 2
    max_spread: float = 0.09
    min_spread: float = 0.005
    desired_spread: float = 0.05
    max_grasp_depth: float = 0.045
    min_grasp_depth: float = 0.005
    desired_grasp_depth: float = 0.03
    min_normal_alignment: float = 0.5
    max_hole_fraction: float = 0.25
    planar_per_angle: int = 128
    num_samples: int = 256
    pad_width: float = 0.022
    pad_margin: float = 0.008
    separation_tolerance: float = 0.008
    similar_grasp_depth: float = 0.01
    similar_spread: float = 0.01
    max_pair_cosine: float = 0.5
    num_interior: int = 7
    num_exterior: int = 4
    exterior_length: float = 0.03
    num_grasps: int = 16
    nms_pool: int = 64
    nms_distance: float = 0.02
    nms_angle: float = 30.0
    pad_standoff: float = 0.015
    placement: str = "enclose"
    top_fill: str = "lowest"
    width_margin: float = 0.005
    finger_gap: float = 0.0075
    finger_reach: float = 0.02
    palm_reach: float = 0.04
    finger_pixels: int = 12
    floor_margin: float = 0.005
    min_enclosed: float = 0.005
    surrogate_temperature: float = 0.1

    def __post_init__(self):
        angles = tuple(float(a) for a in np.atleast_1d(np.asarray(self.angles, float)))
        if not angles or not all(math.isfinite(a) for a in angles):
            raise ValueError(f"PlanarSlicesConfig.angles must be finite numbers, got {angles}")
        object.__setattr__(self, "angles", angles)
        if self.view not in ("top", "camera"):
            raise ValueError(f"PlanarSlicesConfig.view must be 'top' or 'camera', got "
                             f"{self.view!r}")
        if self.approach not in ("contacts", "vertical"):
            raise ValueError(f"PlanarSlicesConfig.approach must be 'contacts' or 'vertical', "
                             f"got {self.approach!r}")
        if self.top_fill not in ("lowest", "average"):
            raise ValueError(f"PlanarSlicesConfig.top_fill must be 'lowest' or 'average', "
                             f"got {self.top_fill!r}")
        if self.placement not in ("enclose", "contacts"):
            raise ValueError(f"PlanarSlicesConfig.placement must be 'enclose' or 'contacts', "
                             f"got {self.placement!r}")
        ints = ["grid_size", "band", "downsample", "planar_per_angle", "num_samples",
                "num_interior", "num_grasps", "nms_pool", "finger_pixels"]
        for name in ints:
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"PlanarSlicesConfig.{name} must be an integer >= 1, "
                                 f"got {value!r}")
            object.__setattr__(self, name, int(value))
        check_num_grasps(self.num_grasps)
        for name in ["fill_iterations", "smooth_radius", "num_exterior"]:
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"PlanarSlicesConfig.{name} must be an integer >= 0, "
                                 f"got {value!r}")
            object.__setattr__(self, name, int(value))
        positive = ["grid_resolution", "max_spread", "desired_spread", "max_grasp_depth",
                    "desired_grasp_depth", "pad_width", "separation_tolerance",
                    "similar_grasp_depth",
                    "similar_spread", "nms_distance", "surrogate_temperature"]
        floats = positive + ["smooth_sigma", "min_spread", "min_grasp_depth",
                             "min_normal_alignment", "max_hole_fraction", "pad_margin",
                             "max_pair_cosine", "exterior_length", "nms_angle",
                             "pad_standoff", "width_margin", "finger_gap", "finger_reach",
                             "palm_reach", "floor_margin", "min_enclosed"]
        for name in floats:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ValueError(f"PlanarSlicesConfig.{name} must be a number, got {value!r}")
            if not math.isfinite(float(value)):
                raise ValueError(f"PlanarSlicesConfig.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"PlanarSlicesConfig.{name} must be > 0, "
                                 f"got {getattr(self, name)!r}")
        for name in ["smooth_sigma", "min_spread", "min_grasp_depth", "pad_margin",
                     "exterior_length", "max_hole_fraction", "pad_standoff", "width_margin",
                     "finger_gap", "finger_reach", "palm_reach", "floor_margin", "min_enclosed"]:
            if getattr(self, name) < 0:
                raise ValueError(f"PlanarSlicesConfig.{name} must be >= 0, "
                                 f"got {getattr(self, name)!r}")
        if self.min_spread >= self.max_spread:
            raise ValueError("PlanarSlicesConfig.min_spread must be < max_spread")
        if self.min_grasp_depth >= self.max_grasp_depth:
            raise ValueError("PlanarSlicesConfig.min_grasp_depth must be < max_grasp_depth")
        if self.nms_pool < self.num_grasps:
            raise ValueError(f"PlanarSlicesConfig.nms_pool ({self.nms_pool}) must be >= "
                             f"num_grasps ({self.num_grasps})")
        if self.num_samples < self.nms_pool:
            raise ValueError(f"PlanarSlicesConfig.num_samples ({self.num_samples}) must be >= "
                             f"nms_pool ({self.nms_pool})")


@pytree_dataclass
class PlanarSlicesParams:
    """Differentiable weights of the planar-slices planner.

    Attributes:
      theta: the paper's theta, weights of the planar-grasp features ``[3]``
        (normal alignment, grasp-depth, spread).
      discount_scale: length (metres) that makes the paper's Delta dimensionless, ``[]``:
        discount = 1 / (1 + Delta / discount_scale).
    """

    theta: Float[Array, "3"]
    discount_scale: Float[Array, ""]

    @classmethod
    def create(cls, *, theta: Sequence[float] = (1.0, 1.0, 1.0),
               discount_scale: float = 0.01) -> PlanarSlicesParams:
        """Params from Python numbers (defaults: theta = (1, 1, 1), discount_scale = 1 cm)."""
        theta = np.asarray(theta, np.float32)
        if theta.shape != (3,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be 3 finite numbers, got {theta!r}")
        if not (np.isfinite(discount_scale) and discount_scale > 0):
            raise ValueError(f"discount_scale must be > 0, got {discount_scale!r}")
        return cls(jnp.asarray(theta), jnp.asarray(discount_scale, jnp.float32))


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
    exists: Bool[Array, "..."]
    feasible: Bool[Array, "..."]

    @property
    def centre(self) -> Float[Array, "... 3"]:
        return 0.5 * (self.point_i + self.point_j)


# ----------------------------------------------------------------------------- stage 1-2


def canvas_size(height: int, width: int) -> int:
    """Side of the square canvas that holds any rotation of an ``height x width`` image."""
    return int(math.ceil(math.hypot(height, width)))


def prepare(depth: Float[Array, "H W"], camera: Camera, *, config: PlanarSlicesConfig):
    """Dense depth, points, normals and masks of one scene at the working resolution.

    Returns:
      (dense ``[h, w]``, points ``[h, w, 3]``, normals ``[h, w, 3]`` (camera frame, towards the
      camera), contact mask ``[h, w]``, measured mask ``[h, w]``, working camera).
    """
    dense, measured, known = dense_depth(
        depth, factor=config.downsample, iterations=config.fill_iterations,
        sigma=config.smooth_sigma, radius=config.smooth_radius)
    h, w = dense.shape
    cam = working_camera(camera, config.downsample, h, w)
    dense = jnp.where(known, dense, jnp.max(dense))
    points = deproject(dense, cam)
    normals, normal_ok = normals_from_depth(dense, cam)
    contact = measured & normal_ok
    return dense, points, normals, contact, measured, cam


def prepare_top(depth: Float[Array, "H W"], camera: Camera, *, config: PlanarSlicesConfig):
    """:func:`prepare` for the top view: a virtual orthographic camera looking down.

    The world points are binned on the grid (highest point per cell; cells without a point
    are holes), then filled and smoothed like a depth map. The virtual camera frame has
    x_v = world x, y_v = -world y, z_v = depth below a plane above the highest point, so the
    planner's "depth" is height measured downwards.

    Returns:
      (dense ``[G, G]``, points ``[G, G, 3]`` and normals (virtual frame, normals up),
      contact mask, measured mask, world-from-virtual pose ``[4, 4]``).
    """
    size, res = config.grid_size, config.grid_resolution
    valid = jnp.isfinite(depth) & (depth > 0)
    pts = deproject(jnp.where(valid, depth, 0.0), camera, world=True)
    weight = valid.astype(pts.dtype)
    count = jnp.maximum(jnp.sum(weight), 1.0)
    centre_x = jnp.sum(weight * pts[..., 0]) / count
    centre_y = jnp.sum(weight * pts[..., 1]) / count
    x0 = centre_x - 0.5 * size * res
    y_top = centre_y + 0.5 * size * res
    col = jnp.floor((pts[..., 0] - x0) / res).astype(jnp.int32)
    row = jnp.floor((y_top - pts[..., 1]) / res).astype(jnp.int32)
    inside = valid & (row >= 0) & (row < size) & (col >= 0) & (col < size)
    flat = jnp.where(inside, row * size + col, size * size)
    height = jnp.full(size * size + 1, -jnp.inf).at[flat.reshape(-1)].max(
        jnp.where(inside, pts[..., 2], -jnp.inf).reshape(-1))[:-1].reshape(size, size)
    measured = jnp.isfinite(height)
    top = jnp.max(jnp.where(measured, height, -1e3)) + 0.1
    raw = jnp.where(measured, top - height, 0.0)
    if config.top_fill == "lowest":
        raw, filled = _fill_lowest(raw, measured, config.fill_iterations)
        raw = jnp.where(filled, raw, 0.0)
    dense, _, known = dense_depth(raw, factor=1, iterations=config.fill_iterations,
                                  sigma=config.smooth_sigma, radius=config.smooth_radius)
    dense = jnp.where(known, dense, jnp.max(dense))
    rows, cols = jnp.meshgrid(jnp.arange(size), jnp.arange(size), indexing="ij")
    xv = x0 + (cols.astype(jnp.float32) + 0.5) * res
    yv = -(y_top - (rows.astype(jnp.float32) + 0.5) * res)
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
    pose = jnp.array([[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0],
                      [0.0, 0.0, 0.0, 1.0]], jnp.float32).at[2, 3].set(top)
    return dense, points, normal, measured & normal_ok, measured, pose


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
      :class:`Canvas` with arrays ``[A, D, D, ...]``, D = :func:`canvas_size`.
    """
    h, w = dense.shape
    size = canvas_size(h, w)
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


# ----------------------------------------------------------------------------- stage 3


def _features(params: PlanarSlicesParams, config: PlanarSlicesConfig, point_i, normal_i,
              point_j, normal_j, interior_min, holes, offset, contact_ok):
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
    spread_ok = spread >= config.min_spread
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
    feasible = exists & (grasp_depth <= config.max_grasp_depth) & (spread <= config.max_spread)
    return features, score, grasp_depth, spread, closing, exists, feasible


def planar_search(params: PlanarSlicesParams, canvas: Canvas, *, config: PlanarSlicesConfig):
    """Banded column search: the best partner j = i + k (1 <= k <= B) of every start pixel.

    A ``lax.scan`` over the B offsets; each step scores the pairs (i, i + k) of all canvas
    pixels at once and keeps the best feasible J_g per start pixel. Any number of canvases
    ``[C, D, D]`` (the scenes x angles of a batch) are searched at once.

    Returns:
      (best J_g ``[C, D, D]`` (-inf where no feasible partner), best offset k ``[C, D, D]``).
    """
    return _search(params, canvas, config=config)


def _search(params: PlanarSlicesParams, canvas: Canvas, *, config: PlanarSlicesConfig):
    """:func:`planar_search` on canvases ``[C, D, D]`` at once."""
    band = config.band
    num_angles, size, _ = canvas.depth.shape
    pad3 = ((0, 0), (0, band), (0, 0), (0, 0))
    pad2 = ((0, 0), (0, band), (0, 0))
    points = jnp.pad(canvas.points, pad3)
    normals = jnp.pad(canvas.normals, pad3)
    contact = jnp.pad(canvas.contact, pad2)
    depth = jnp.pad(canvas.depth, pad2, constant_values=jnp.inf)
    hole = jnp.pad(canvas.hole, pad2).astype(jnp.float32)

    def shifted(x, k):
        return jax.lax.dynamic_slice_in_dim(x, k, size, axis=1)

    def step(carry, k):
        interior_min, holes, best, best_k = carry
        grow = k >= 2
        interior_min = jnp.where(grow, jnp.minimum(interior_min, shifted(depth, k - 1)),
                                 interior_min)
        holes = jnp.where(grow, holes + shifted(hole, k - 1), holes)
        ok = canvas.contact & shifted(contact, k)
        _, score, _, _, _, _, feasible = _features(
            params, config, canvas.points, canvas.normals, shifted(points, k),
            shifted(normals, k), interior_min, holes, k, ok)
        better = feasible & (score > best)
        best = jnp.where(better, score, best)
        best_k = jnp.where(better, k, best_k)
        return (interior_min, holes, best, best_k), None

    shape = (num_angles, size, size)
    init = (jnp.full(shape, jnp.inf), jnp.zeros(shape), jnp.full(shape, -jnp.inf),
            jnp.zeros(shape, jnp.int32))
    (_, _, best, best_k), _ = jax.lax.scan(step, init, jnp.arange(1, band + 1))
    return best, best_k


def evaluate_planar(params: PlanarSlicesParams, canvas: Canvas, angle, column, row_i, row_j,
                    *, config: PlanarSlicesConfig) -> PlanarGrasp:
    """Evaluates the planar grasps (canvas ``angle``, ``column``, rows ``row_i`` < ``row_j``).

    Any index shape; indices outside the canvas or the band give grasps that do not exist.
    Matches :func:`planar_search` on the pairs it visits.
    """
    band = config.band
    size = canvas.depth.shape[1]
    offset = row_j - row_i
    in_range = ((row_i >= 0) & (row_j < size) & (column >= 0) & (column < size)
                & (offset >= 1) & (offset <= band))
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
        params, config, point_i, canvas.normals[a, ri, q], point_j, canvas.normals[a, rj, q],
        interior_min, holes, offset, ok)
    return PlanarGrasp(angle=angle, column=column, row_i=row_i, row_j=row_j,
                       point_i=point_i, point_j=point_j, closing=closing, features=features,
                       score=score, grasp_depth=grasp_depth, spread=spread, exists=exists,
                       feasible=feasible)


def top_planar(params: PlanarSlicesParams, canvas: Canvas, best, best_k, *,
               config: PlanarSlicesConfig) -> PlanarGrasp:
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
                             config=config)
    return planar._replace(feasible=planar.feasible & found, exists=planar.exists & found)


# ----------------------------------------------------------------------------- stage 4


def _log_weight(score, mask):
    """log(J_g) where ``mask`` and J_g > 0, else -inf (the sampling weights)."""
    ok = mask & (score > 0)
    return jnp.where(ok, jnp.log(jnp.where(ok, score, 1.0)), -jnp.inf)


def sample_pairs(key, planar: PlanarGrasp, *, config: PlanarSlicesConfig):
    """Draws ``num_samples`` pairs (mu, eta) of similar planar grasps, weighted by J_g.

    Args:
      key: PRNG key.
      planar: planar grasps with flat index shape ``[N]``.
    Returns:
      (mu ``[S]``, eta ``[S]`` indices into ``planar``, ok ``[S]``: a compatible partner exists).
    """
    key_mu, key_eta = jax.random.split(key)
    score = jax.lax.stop_gradient(planar.score)
    weight = _log_weight(score, planar.feasible)
    mu = jax.random.categorical(key_mu, weight, shape=(config.num_samples,))
    centre = jax.lax.stop_gradient(planar.centre)
    sep_vec = centre[None, :, :] - centre[mu][:, None, :]
    sep = safe_norm(sep_vec)
    direction = safe_normalize(sep_vec)
    cosine = jnp.abs(jnp.sum(direction * planar.closing[mu][:, None, :], -1))
    target = config.pad_width + config.pad_margin
    n = score.shape[0]
    compatible = (
        planar.feasible[None, :]
        & (planar.angle[None, :] == planar.angle[mu][:, None])
        & (jnp.arange(n)[None, :] != mu[:, None])
        & (jnp.abs(planar.grasp_depth[None, :] - planar.grasp_depth[mu][:, None])
           <= config.similar_grasp_depth)
        & (jnp.abs(planar.spread[None, :] - planar.spread[mu][:, None]) <= config.similar_spread)
        & (jnp.abs(sep - target) <= config.separation_tolerance)
        & (cosine <= config.max_pair_cosine)
    )
    eta_weight = jnp.where(compatible, jnp.broadcast_to(weight[None, :], compatible.shape),
                           -jnp.inf)
    eta = jax.random.categorical(key_eta, eta_weight, axis=-1)
    ok = jnp.isfinite(weight[mu]) & jnp.any(compatible & jnp.isfinite(eta_weight), -1)
    ok = ok & compatible[jnp.arange(config.num_samples), eta]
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
                *, config: PlanarSlicesConfig, up=None):
    """J_G of each sampled pair and its pose (camera frame).

    Args:
      planar: planar grasps with flat index shape ``[N]``; mu, eta, ok: ``[S]``.
      up: world +z in the searched view's frame ``[3]`` (needed for ``approach="vertical"``).
    Returns:
      dict with ``score`` J_G ``[S]`` (-inf where invalid), ``valid`` ``[S]``,
      ``position`` ``[S, 3]``, ``rotation`` ``[S, 3, 3]`` (camera-from-grasp), ``width`` ``[S]``.
    """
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
    nb = evaluate_planar(params, canvas, angle, col, ri, rj, config=config)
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
    if config.placement == "enclose":
        tip, enclosed = _enclose_depth(canvas, g_mu, g_eta, config=config)
        # the fingertips' target: the pair centre moved along the view axis to depth ``tip``
        target = centre.at[..., 2].set(tip)
        position = target - config.pad_standoff * rotation[..., :, 2]
        width = jnp.minimum(width + 2.0 * config.width_margin, config.max_spread - 1e-4)
        valid = valid & (enclosed >= config.min_enclosed)
        score = jnp.where(valid, score, -jnp.inf)
    else:
        position = centre - config.pad_standoff * rotation[..., :, 2]
    return dict(score=score, valid=valid, position=position, rotation=rotation, width=width,
                raw_score=total)


def _enclose_depth(canvas: Canvas, g_mu: PlanarGrasp, g_eta: PlanarGrasp, *,
                   config: PlanarSlicesConfig):
    """Fingertip depth ``[S]`` (view axis) and the object length enclosed above it ``[S]``.

    top = min over the pair of (min(z_i, z_j) - delta), the highest point between the
    contacts; floor = the nearest surface under the fingers (canvas pixels up to
    ``finger_reach`` metres outside each contact of both planar grasps, along their column);
    tip = min(top + delta_des, floor - floor_margin); enclosed = tip - top.
    """
    size = canvas.depth.shape[1]

    def floor_of(g: PlanarGrasp):
        offset = jnp.maximum(g.row_j - g.row_i, 1).astype(jnp.float32)
        pixel = g.spread / offset  # metres per canvas pixel along this column
        m = jnp.arange(1, config.finger_pixels + 1)  # pixels outside the contact
        dist = m[None, :].astype(jnp.float32) * pixel[:, None]
        finger = (dist >= config.finger_gap) & (dist - pixel[:, None] <= config.finger_reach)
        palm = dist - pixel[:, None] <= config.palm_reach
        rows = jnp.concatenate([g.row_i[:, None] - m[None, :], g.row_j[:, None] + m[None, :]],
                               -1)
        inside = (rows >= 0) & (rows < size)
        a = jnp.broadcast_to(g.angle[:, None], rows.shape)
        q = jnp.broadcast_to(g.column[:, None], rows.shape)
        d = canvas.depth[a, jnp.clip(rows, 0, size - 1), q]
        d = jnp.where(inside & (d > 0), d, jnp.inf)
        under_finger = jnp.min(jnp.where(jnp.concatenate([finger, finger], -1), d, jnp.inf), -1)
        under_palm = jnp.min(jnp.where(jnp.concatenate([palm, palm], -1), d, jnp.inf), -1)
        # the palm is finger_depth behind the fingertips
        return jnp.minimum(under_finger, under_palm + config.max_grasp_depth)

    def top_of(g: PlanarGrasp):
        return jnp.minimum(g.point_i[:, 2], g.point_j[:, 2]) - g.grasp_depth

    top = jnp.minimum(top_of(g_mu), top_of(g_eta))
    floor = jnp.minimum(floor_of(g_mu), floor_of(g_eta))
    tip = jnp.minimum(top + config.desired_grasp_depth, floor - config.floor_margin)
    return tip, tip - top


# ----------------------------------------------------------------------------- stage 5


def _nms(score, valid, position, rotation, *, config: PlanarSlicesConfig):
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


def _vmap(fn):
    """``jax.vmap(fn)`` over the leading axis, or a plain call when that axis has size 1.

    Works around wrong results seen with jax 0.10.2 on CPU for a batch of one (a gathered
    [P, 3, 3] array whose pairwise products under vmap came out broadcast from row 0).
    """

    def run(*args):
        if jax.tree.leaves(args)[0].shape[0] == 1:
            out = fn(*jax.tree.map(lambda x: x[0], args))
            return jax.tree.map(lambda x: x[None], out)
        return jax.vmap(fn)(*args)

    return run


def _pairs_batch(params, depth, camera, keys, config: PlanarSlicesConfig):
    """Planar grasps and scored pairs of n scenes: depth ``[n, H, W]``, camera/keys ``[n]``.

    Batching at the edge: the dense maps and canvases are vmapped, the banded search runs on
    the flattened ``[n * A, D, D]`` canvases directly (a vmapped scan is much slower on CPU),
    and the per-scene sampling and scoring are vmapped again.
    """

    def canvases(d, c):
        if config.view == "top":
            dense, points, normals, contact, measured, pose = prepare_top(d, c, config=config)
        else:
            dense, points, normals, contact, measured, _ = prepare(d, c, config=config)
            pose = c.world_from_camera
        return rotate_maps(dense, points, normals, contact, measured, config=config), pose

    canvas, frames = _vmap(canvases)(depth, camera)
    n, num_angles = canvas.depth.shape[:2]
    flat_canvas = jax.tree.map(lambda x: x.reshape(n * num_angles, *x.shape[2:]), canvas)
    best, best_k = planar_search(jax.lax.stop_gradient(params), flat_canvas, config=config)
    best = best.reshape(n, num_angles, *best.shape[1:])
    best_k = best_k.reshape(n, num_angles, *best_k.shape[1:])

    def rest(cv, b, bk, key, frame):
        planar = top_planar(params, cv, b, bk, config=config)
        flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), planar)
        mu, eta, ok = sample_pairs(key, flat, config=config)
        up = frame[2, :3]  # world z in the view frame (rows of the world-from-view rotation)
        pairs = score_pairs(params, cv, flat, mu, eta, ok, config=config, up=up)
        return planar, {**pairs, "sampled": ok}

    planar, pairs = _vmap(rest)(canvas, best, best_k, keys, frames)
    return canvas, planar, pairs, frames


def _finish_one(planar: PlanarGrasp, pairs, depth, camera, frame, config: PlanarSlicesConfig
                ) -> PlanResult:
    """NMS, world frame and status of one scene's scored pairs."""
    index, keep = _nms(pairs["score"], pairs["valid"], pairs["position"], pairs["rotation"],
                       config=config)
    pose = frame  # world from the searched view (the camera, or the virtual top view)
    rot_cam = pairs["rotation"][index]
    rot_world = jnp.einsum("ij,kjl->kil", pose[:3, :3], rot_cam)
    pos_world = jnp.einsum("ij,kj->ki", pose[:3, :3], pairs["position"][index]) + pose[None, :3, 3]
    bad, bad_reason = depth_status(depth, camera)
    keep = keep & ~bad
    quat = matrix_to_quat(rot_world)
    identity = jnp.zeros_like(quat).at[:, 0].set(1.0)
    grasps = Grasps(
        position=jnp.where(keep[:, None], pos_world, 0.0),
        quaternion=jnp.where(keep[:, None], quat, identity),
        width=jnp.where(keep, pairs["width"][index], 0.0),
        score=jnp.where(keep, pairs["score"][index], -jnp.inf),
        valid=keep,
    ).sanitized()
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {
        "num_planar": jnp.sum(planar.feasible, -1).astype(jnp.int32),
        "num_pairs": count(pairs["valid"]),
        # stage counts (module docstring): planar grasps (J_g, feasible), pairs sampled
        # (a compatible partner found), pairs valid (J_G), grasps kept after NMS
        "num_planar_candidates": count(planar.feasible),
        "num_pairs_sampled": count(pairs["sampled"]),
        "num_pairs_valid": count(pairs["valid"]),
        "num_valid": count(grasps.valid),
    }
    status, reason = plan_status(bad, bad_reason, info["num_planar_candidates"],
                                 jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


def _flatten_batch(batch: DepthBatch):
    """Depth ``[n, H, W]``, camera with batch ``[n]``, and the batch shape."""
    depth = batch.depth
    batch_shape = depth.shape[:-2]
    height, width = depth.shape[-2:]
    n = int(np.prod(batch_shape)) if batch_shape else 1
    cam = batch.camera

    def bcast(x, tail):
        return jnp.broadcast_to(x, (*batch_shape, *tail)).reshape(n, *tail)

    camera = Camera(fx=bcast(cam.fx, ()), fy=bcast(cam.fy, ()), cx=bcast(cam.cx, ()),
                    cy=bcast(cam.cy, ()), world_from_camera=bcast(cam.world_from_camera, (4, 4)),
                    height=cam.height, width=cam.width, pose_known=cam.pose_known)
    return depth.reshape(n, height, width).astype(jnp.float32), camera, batch_shape


@functools.partial(jax.jit, static_argnames=("config",))
def plan(params: PlanarSlicesParams, inputs: DepthBatch, *, config: PlanarSlicesConfig,
         key) -> PlanResult:
    """Plans parallel-jaw grasps on a batch of depth maps (Klingbeil et al. 2011).

    Jitted (``config`` static) and vmapped over the leading batch axes of the depth.

    Args:
      params: :class:`PlanarSlicesParams` (theta, discount scale), not batched.
      inputs: :class:`DepthBatch`, depth ``[*b, H, W]`` metres (0/NaN = no reading), camera
        with batch shape broadcastable to ``*b``.
      config: :class:`PlanarSlicesConfig` (static).
      key: PRNG key (split once per scene).
    Returns:
      :class:`PlanResult` with grasps ``[*b, K]`` (K = ``config.num_grasps``, best first, WORLD
      frame, width = mean spread, score = J_G), status and reason ``[*b]`` (BAD_INPUT with
      the :func:`~jaxgrasp.perception.validate.depth_status` reason; NO_GRASP_FOUND with
      NO_CANDIDATES when no planar grasp is feasible, else ALL_REJECTED), and info
      ``num_planar`` ``[*b, A]`` (feasible planar grasps kept per angle), ``num_pairs``
      ``[*b]``, and the stage counts ``[*b]``: ``num_planar_candidates`` (feasible planar
      grasps), ``num_pairs_sampled`` (pairs with a compatible partner), ``num_pairs_valid``
      (pairs with a valid J_G) and ``num_valid`` (grasps kept after NMS).
    """
    depth, camera, batch_shape = _flatten_batch(inputs)
    keys = jax.random.split(key, depth.shape[0])
    _, planar, pairs, frames = _pairs_batch(params, depth, camera, keys, config)
    result = _vmap(lambda p, q, d, c, f: _finish_one(p, q, d, c, f, config))(
        planar, pairs, depth, camera, frames)
    return jax.tree.map(lambda x: x.reshape(*batch_shape, *x.shape[1:]), result)


@functools.partial(jax.jit, static_argnames=("config",))
def surrogate_score(params: PlanarSlicesParams, batch: DepthBatch, *,
                    config: PlanarSlicesConfig, key) -> Float[Array, ""]:
    """A smooth surrogate of the planner's final score, for ``jax.grad`` w.r.t. ``params``.

    Per scene: the softmax-weighted mean of J_G over the valid sampled pairs (temperature
    ``config.surrogate_temperature``) instead of the top-k; 0 for a scene without a valid
    pair. Returns the mean over the batch. The sampling and the discrete selections are held
    fixed (no gradient), so the gradient flows through J_g and the discounts.

    Args:
      params: :class:`PlanarSlicesParams`.
      batch: :class:`DepthBatch` ``[*b, H, W]``.
      config: static config.
      key: PRNG key.
    Returns:
      scalar.
    """
    depth, camera, _ = _flatten_batch(batch)
    keys = jax.random.split(key, depth.shape[0])

    _, _, pairs, _ = _pairs_batch(params, depth, camera, keys, config)

    def one(pairs):
        valid = pairs["valid"]
        raw = jnp.where(valid, pairs["raw_score"], 0.0)
        logits = jnp.where(valid, raw / config.surrogate_temperature, -jnp.inf)
        any_valid = jnp.any(valid)
        logits = jnp.where(any_valid, logits, 0.0)
        weight = jax.nn.softmax(logits)
        return jnp.where(any_valid, jnp.sum(weight * raw), 0.0)

    return jnp.mean(_vmap(one)(pairs))


# ----------------------------------------------------------------------------- public helpers


def auto_band(max_spread: float, focal: float, near_depth: float, *, multiple: int = 4) -> int:
    """Static band B: pixels spanned by s_max at ``near_depth``, rounded up to ``multiple``."""
    if not (focal > 0 and near_depth > 0 and max_spread > 0):
        raise ValueError("auto_band needs focal, near_depth and max_spread > 0")
    band = int(math.ceil(max_spread * focal / near_depth))
    return max(multiple, int(math.ceil(band / multiple)) * multiple)


_CONFIG_FIELDS = {f.name for f in dataclasses.fields(PlanarSlicesConfig)}
_PARAM_FIELDS = {"theta", "discount_scale"}


def load_config(*, path: str | Path | None = None, **overrides: Any
                ) -> tuple[PlanarSlicesConfig, PlanarSlicesParams]:
    """Config and params from ``configs/planners/planar_slices.yaml`` (or ``path``).

    The YAML holds ``format_version``, a ``config`` mapping (PlanarSlicesConfig fields) and a
    ``params`` mapping (theta, discount_scale); keyword overrides go to either.

    Raises:
      ValueError: unknown keys or bad values.
    """
    if path is None:
        path = config_dir() / "planners" / "planar_slices.yaml"
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"path: no such file {str(path)!r}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"path: {str(path)!r} must hold a mapping")
    version = data.get("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise ValueError(f"path: {str(path)!r} has format_version {version!r}, "
                         f"expected {FORMAT_VERSION}")
    cfg = dict(data.get("config") or {})
    prm = dict(data.get("params") or {})
    unknown = sorted(set(cfg) - _CONFIG_FIELDS) + sorted(set(prm) - _PARAM_FIELDS)
    unknown += sorted(set(data) - {"format_version", "config", "params"})
    if unknown:
        raise ValueError(f"path: {str(path)!r} has unknown keys {unknown}")
    for name, value in overrides.items():
        if name in _CONFIG_FIELDS:
            cfg[name] = value
        elif name in _PARAM_FIELDS:
            prm[name] = value
        else:
            raise ValueError(f"{name}: unknown planar_slices option; known: "
                             f"{sorted(_CONFIG_FIELDS | _PARAM_FIELDS)}")
    if "angles" in cfg:
        cfg["angles"] = tuple(cfg["angles"])
    return PlanarSlicesConfig(**cfg), PlanarSlicesParams.create(**prm)


@plans_in_support_frame
def plan_from_depth(batch: DepthBatch, *, gripper: GripperSpec, key, num_grasps: int = 16,
                    **options: Any) -> PlanResult:
    """Validates a depth batch, builds config and params, and runs :func:`plan`.

    Defaults come from ``configs/planners/planar_slices.yaml`` and the gripper (s_max =
    ``gripper.max_width``, delta_max = ``gripper.finger_depth``, pad width =
    ``gripper.pad_width``). Unless given in ``options``: in the top view ``grid_resolution``
    is 1.3 pixel footprints at the median depth (at least 5 mm) and ``band`` covers s_max; in
    the camera view ``downsample`` brings the working image to at most about 160 pixels wide
    and ``band`` is :func:`auto_band` at the nearest valid depth (2nd percentile).

    Args:
      batch: :class:`DepthBatch` with depth ``[*b, H, W]``.
      gripper: a parallel-jaw :class:`GripperSpec`.
      key: PRNG key.
      num_grasps: K.
      **options: any PlanarSlicesConfig field, ``theta`` or ``discount_scale``.
    Returns:
      :class:`PlanResult` with grasps ``[*b, K]``: in the world frame with a camera pose
      (``batch.camera.pose_known``), else in the camera frame, planned in a frame built on
      the support plane found in the depth (:mod:`jaxgrasp.perception.frames`; status
      BAD_INPUT with reason NO_SUPPORT_PLANE where none is found). A scene without any
      reading gives BAD_INPUT with ``Reason.EMPTY_DEPTH`` (see :func:`plan`).
    Raises:
      TypeError / ValueError naming the bad argument: the shared depth rule of
      :mod:`jaxgrasp.perception.validate` (inf, negative, not-metres depth, bad camera), and
      ``num_grasps`` outside [1, ``MAX_NUM_GRASPS``].
    """
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if gripper.kind != GripperKind.PARALLEL_JAW:
        raise ValueError(f"gripper: planar_slices plans for a parallel jaw, got "
                         f"{gripper.kind.value!r}")
    num_grasps = check_num_grasps(num_grasps)
    if key is None:
        raise TypeError("key must be a jax PRNG key, got None")
    depth = np.asarray(batch.depth)
    if depth.ndim < 2 or depth.shape[-1] < 3 or depth.shape[-2] < 3:
        raise ValueError(f"batch.depth must be [*b, H, W] with H, W >= 3, got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"batch.depth must be floating point metres, got {depth.dtype}")
    height, width = depth.shape[-2:]
    cam = batch.camera
    if (cam.height, cam.width) != (height, width):
        raise ValueError(f"batch.camera is {cam.height}x{cam.width} but batch.depth is "
                         f"{height}x{width}")
    try:
        np.broadcast_shapes(np.shape(cam.fx), depth.shape[:-2])
    except ValueError as e:
        raise ValueError(f"batch.camera batch shape {np.shape(cam.fx)} does not broadcast to "
                         f"the depth batch shape {depth.shape[:-2]}") from e
    check_depth_batch(batch)  # raises for inf / negative / not metres / bad camera
    valid = np.isfinite(depth) & (depth > 0)
    # a batch with no reading at all plans on a placeholder reading (the planner answers
    # BAD_INPUT with EMPTY_DEPTH); the sizes below need one
    readings = depth[valid] if valid.any() else np.ones(1, depth.dtype)
    opts = dict(options)
    unknown = sorted(set(opts) - _CONFIG_FIELDS - _PARAM_FIELDS)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown planar_slices option; known: "
                         f"{sorted(_CONFIG_FIELDS | _PARAM_FIELDS)}")
    opts.setdefault("max_spread", gripper.max_width)
    opts.setdefault("min_spread", max(gripper.min_width, 0.005))
    opts.setdefault("max_grasp_depth", gripper.finger_depth)
    opts.setdefault("pad_width", gripper.pad_width)
    opts.setdefault("pad_standoff", gripper.pad_height / 2)
    opts.setdefault("finger_reach", 0.01 + gripper.finger_thickness)
    opts["num_grasps"] = int(num_grasps)
    opts.setdefault("nms_pool", max(64, 4 * int(num_grasps)))
    opts.setdefault("num_samples", max(256, opts["nms_pool"]))
    view = opts.get("view", PlanarSlicesConfig.view)
    if view == "top" and "grid_resolution" not in opts:
        # 1.3 pixel footprints at the median depth (so that most cells get a point), >= 5 mm.
        footprint = float(np.median(readings)) / float(np.max(np.asarray(cam.fy, float)))
        opts["grid_resolution"] = max(0.005, round(1.3 * footprint / 0.0005) * 0.0005)
    if view == "camera" and "downsample" not in opts:
        opts["downsample"] = max(1, int(round(width / 160)))
    if "band" not in opts:
        if view == "camera":
            near = float(np.percentile(readings, 2))
            focal = float(np.max(np.asarray(cam.fy, float))) / opts["downsample"]
            opts["band"] = auto_band(opts["max_spread"], focal, max(near, 0.05))
        else:
            resolution = opts.get("grid_resolution", PlanarSlicesConfig.grid_resolution)
            opts["band"] = auto_band(opts["max_spread"], 1.0 / resolution, 1.0)
    config, params = load_config(**opts)
    batch = DepthBatch(depth=jnp.asarray(depth, jnp.float32), camera=cam,
                       segmentation=batch.segmentation)
    return plan(params, batch, config=config, key=key)
