"""Baseline planners: seed 004's PCA planner and a Dex-Net-style antipodal sampler.

Both follow ``plan(params, inputs, *, config, gripper, key) -> PlanResult`` with a frozen
config (static) and a params pytree (differentiable weights); both are jitted, accept any
leading batch axes (vmapped inside) and return exactly K candidates with a ``valid`` mask,
best first ("sample K, score, mask, lax.top_k").

PCA planner (seed 004, Sec. 4: "We perform a principle component analysis on the object point
cloud and pick the axis with the largest principle component. We place the desired gripper
pose such that it encloses this axis at its center. We generate 32 grasps by rotating the
grasp pose around the axis. Poses for which fingers are not colliding with the table are
ranked higher."). Reconstruction of the details the text leaves open:
  - principal axis ``a`` = eigenvector of the largest eigenvalue of the covariance of the
    object points; its sign makes its largest-magnitude component positive.
  - "encloses this axis": ``a`` lies between the fingers along the pad-width direction, so the
    grasp frame is ``y = a``, approach ``z_i`` perpendicular to ``a`` and closing
    ``x_i = a x z_i``. Rotation 0 is the approach closest to "down" (minus the table normal);
    rotation i turns it by ``2 pi i / R`` about ``a``.
  - "at its center": the origin is the middle of the points' extent along ``x_i`` and along
    ``z_i``, moved towards the palm if needed so that the palm (``finger_depth`` behind the
    fingertips) does not enter the object, and for approaches from above (``z_i . -n > 0.1``)
    so that the fingertips stay ``table_clearance`` above the table. With
    ``complete_to_table`` each visible point is assumed to extend down to the table (its
    projection on the table is added for the extents), the usual single-view assumption.
  - width = extent along ``x_i`` (the opening at contact); infeasible when
    ``width + width_margin > gripper.max_width``.
  - table collision: the gripper's bounding box (fingers opened to ``width + width_margin``,
    fingertips ``pad_height / 2`` beyond the origin, palm behind) against the table plane.
    score = 1 (box clear of the table) or 0, plus ``params.top_down_weight * (z_i . -n)``, a
    tie-breaker (< 1) that prefers approaching from above among equally clear poses (the seed
    does not rank within the two groups); colliding poses stay valid but rank lower (the seed's
    wording), unless ``reject_table_collisions``.

Antipodal sampler (Dex-Net 2.0 / gqcnn ``AntipodalDepthImageGraspSampler``): depth edges are
pixels whose depth jumps by more than ``depth_jump_threshold`` one pixel further along the
depth gradient (the near, object side of a discontinuity; the analogue of gqcnn's
``depth_grad_thresh``); the outward 2D normal is the depth gradient direction. ``K * M`` edge
pixels are drawn without replacement (Gumbel top-k, explicit key); from each one the sampler
marches inwards (against the normal) for at most ``max_march_steps`` pixels to the first
other edge pixel; the pair is kept if both normals lie inside the friction cone of half-angle
``atan(friction_coef)`` about the contact line (gqcnn's ``force_closure``, in the image plane)
and the 3D width is within the gripper's stroke. The approach is the optical axis (top-down
in the camera, like gqcnn's ``Grasp2D``); the grasp origin goes ``grasp_depth`` below the
deeper contact, limited so that the fingertips stay ``finger_clearance`` above the surface seen
just outside each contact. Score = ``params.antipodality_weight * (alpha - max(beta1, beta2)) /
alpha - params.width_weight * width / max_width`` (the antipodality margin). On a
``PointCloud`` the sampler casts a line from each sampled point along its inward normal and
takes the point with normal facing back that is nearest to the line; the approach is
``config.approach`` made perpendicular to the closing axis.

Table plane (for :func:`plan_from_depth`): without a segmentation the table is the dominant
plane found by a fixed-iteration RANSAC (explicit key) refined by least squares on its inliers;
object points are those more than ``above_table`` above it. With a segmentation the table
points (id 0) are fitted by least squares (without table pixels: the plane facing the camera
through the farthest point) and the object is the given id (default: the id with the most
pixels). A fuller segmentation lives in ``perception/segmentation.py``.

Gripper convention used for the collision checks: pads centred on the grasp origin along z,
fingertips ``pad_height / 2`` beyond it, palm face ``finger_depth`` behind the fingertips.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxgrasp.geometry import (
    deproject,
    grasp_frame,
    matrix_to_quat,
    safe_norm,
    safe_normalize,
)
from jaxgrasp.grippers import GripperKind, GripperSpec, pr2_gripper
from jaxgrasp.perception.frames import plans_in_support_frame
from jaxgrasp.perception.plane import fit_plane, least_squares_plane, ransac_samples
from jaxgrasp.perception.validate import check_depth_batch, depth_status, plan_status
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import (
    DepthBatch,
    Grasps,
    PlanResult,
    PointCloud,
    Reason,
    Status,
    pytree_dataclass,
)

__all__ = [
    "PLANNERS",
    "AntipodalConfig",
    "AntipodalParams",
    "PCAConfig",
    "PCAParams",
    "antipodal_plan",
    "depth_edges",
    "fit_table_plane",
    "gripper_box_corners",
    "pca_plan",
    "pca_plan_depth",
    "plan_from_depth",
    "ransac_samples",
]

PLANNERS = ("pca", "antipodal")
_DEFAULT_GRIPPER = pr2_gripper()
_BIG = 1e9


# ---------------------------------------------------------------------------------------------
# Configs and params


@dataclasses.dataclass(frozen=True)
class PCAConfig:
    """Static settings of the PCA planner (seed 004's baseline).

    Attributes:
      num_rotations: grasps generated about the principal axis (seed 004: 32).
      num_grasps: K returned, best first (<= num_rotations).
      width_margin: extra opening (m) needed around the object's extent for the approach
        (0.02: 1 cm each side, the simulator's pre-grasp ``finger_clearance``).
      min_points: fewer valid points than this gives NO_GRASP_FOUND.
      complete_to_table: assume each visible point extends down to the table (single view).
      table_clearance: gap (m) kept between the fingertips and the table for approaches
        from above (the origin is raised if needed).
      reject_table_collisions: mark table-colliding poses invalid instead of ranking them lower.
      angle_jitter: start the rotations at a random angle in [0, 2 pi / R) drawn from the key.
    """

    num_rotations: int = 32
    num_grasps: int = 32
    width_margin: float = 0.02
    min_points: int = 10
    complete_to_table: bool = True
    table_clearance: float = 0.005
    reject_table_collisions: bool = False
    angle_jitter: bool = False

    def __post_init__(self):
        check_num_grasps(self.num_grasps)
        if self.num_rotations < 1:
            raise ValueError(f"PCAConfig.num_rotations must be >= 1, got {self.num_rotations}")
        if not 1 <= self.num_grasps <= self.num_rotations:
            raise ValueError(f"PCAConfig.num_grasps must be in [1, num_rotations="
                             f"{self.num_rotations}], got {self.num_grasps}")
        if self.width_margin < 0:
            raise ValueError(f"PCAConfig.width_margin must be >= 0, got {self.width_margin}")
        if self.min_points < 1:
            raise ValueError(f"PCAConfig.min_points must be >= 1, got {self.min_points}")


@pytree_dataclass
class PCAParams:
    """Differentiable weights of the PCA planner.

    Attributes:
      top_down_weight: weight of the approach's alignment with "down" (-table normal) in the
        score, a tie-breaker below the table-collision term (scalar, |weight| < 0.5).
    """

    top_down_weight: Float[Array, ""]

    @classmethod
    def default(cls) -> PCAParams:
        return cls(top_down_weight=jnp.asarray(0.1, jnp.float32))


@dataclasses.dataclass(frozen=True)
class AntipodalConfig:
    """Static settings of the antipodal sampler (Dex-Net 2.0 style).

    Attributes:
      num_grasps: K returned, best first.
      samples_per_grasp: M; K * M surface points are sampled and scored.
      friction_coef: mu; friction cone half-angle alpha = atan(mu) (gqcnn ``friction_coef``).
      depth_jump_threshold: depth step (m) to the next pixel along the gradient that makes an
        edge pixel (gqcnn ``depth_grad_thresh``).
      max_march_steps: pixels marched inwards from a sampled edge pixel (static bound).
      min_march_pixels: the opposite edge must be at least this many pixels away.
      normal_window: radius (pixels) of the window over which edge normals are averaged
        (the analogue of gqcnn's ``depth_grad_gaussian_sigma`` smoothing).
      grasp_depth: how far (m) below the deeper contact the grasp origin goes.
      min_grasp_depth: the origin must get at least this far below the deeper contact.
      finger_clearance: gap (m) kept between the fingertips and the surface beside a contact.
      line_radius: point-cloud path: largest distance (m) of the opposite point from the line.
      approach: point-cloud path: preferred approach direction (made perpendicular to the
        closing axis); default straight down.
      width_margin: extra opening (m) the fingers need around the contacts on the approach;
        feasible when ``width + width_margin <= max_width``. The fingers' centres land
        ``width_margin / 2 + finger_thickness / 2`` outside each contact, where the depth is
        checked.
    """

    num_grasps: int = 16
    samples_per_grasp: int = 8
    friction_coef: float = 0.5
    depth_jump_threshold: float = 0.01
    max_march_steps: int = 64
    min_march_pixels: int = 2
    normal_window: int = 2
    grasp_depth: float = 0.015
    min_grasp_depth: float = 0.005
    finger_clearance: float = 0.003
    line_radius: float = 0.004
    approach: tuple[float, float, float] = (0.0, 0.0, -1.0)
    width_margin: float = 0.02

    def __post_init__(self):
        object.__setattr__(self, "approach", tuple(float(v) for v in self.approach))
        check_num_grasps(self.num_grasps)
        if self.num_grasps < 1 or self.samples_per_grasp < 1:
            raise ValueError("AntipodalConfig.num_grasps and samples_per_grasp must be >= 1")
        if not self.friction_coef > 0:
            raise ValueError(f"AntipodalConfig.friction_coef must be > 0, got "
                             f"{self.friction_coef}")
        if not self.depth_jump_threshold > 0:
            raise ValueError("AntipodalConfig.depth_jump_threshold must be > 0")
        if self.max_march_steps < 1 or self.min_march_pixels < 1:
            raise ValueError("AntipodalConfig.max_march_steps and min_march_pixels must be >= 1")
        if len(self.approach) != 3 or not np.linalg.norm(self.approach) > 0:
            raise ValueError(f"AntipodalConfig.approach must be a non-zero 3-vector, got "
                             f"{self.approach}")
        if self.line_radius <= 0:
            raise ValueError("AntipodalConfig.line_radius must be > 0")
        if self.width_margin < 0:
            raise ValueError("AntipodalConfig.width_margin must be >= 0")

    @property
    def num_candidates(self) -> int:
        return self.num_grasps * self.samples_per_grasp

    @property
    def cone_half_angle(self) -> float:
        return math.atan(self.friction_coef)


@pytree_dataclass
class AntipodalParams:
    """Differentiable weights of the antipodal sampler's score.

    Attributes:
      antipodality_weight: weight of the normalised friction-cone margin (scalar).
      width_weight: penalty on width / max_width (scalar).
    """

    antipodality_weight: Float[Array, ""]
    width_weight: Float[Array, ""]

    @classmethod
    def default(cls) -> AntipodalParams:
        return cls(jnp.asarray(1.0, jnp.float32), jnp.asarray(0.0, jnp.float32))


# ---------------------------------------------------------------------------------------------
# Shared helpers


def gripper_box_corners(gripper: GripperSpec, open_width: Array) -> Array:
    """Corners ``[..., 8, 3]`` (grasp frame) of the gripper's bounding box opened to a width."""
    half_x = jnp.maximum(open_width / 2 + gripper.finger_thickness, gripper.palm_size[0] / 2)
    half_y = jnp.full_like(half_x, max(gripper.pad_width, gripper.palm_size[1]) / 2)
    z_tip = gripper.pad_height / 2
    z_back = z_tip - gripper.finger_depth - gripper.palm_size[2]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)],
                     np.float32)
    lead = (1,) * jnp.ndim(half_x)
    x = half_x[..., None] * jnp.asarray(signs[:, 0]).reshape(*lead, 8)
    y = half_y[..., None] * jnp.asarray(signs[:, 1]).reshape(*lead, 8)
    z = jnp.broadcast_to(jnp.asarray(np.where(signs[:, 2] > 0, z_tip, z_back), x.dtype),
                         x.shape)
    return jnp.stack([x, y, z], -1)


def _topk_grasps(score, valid, position, rotation, width, k):
    """Keeps the K best valid candidates (invalid ones get -inf and sink)."""
    score = jnp.where(valid, score, -jnp.inf)
    top, idx = jax.lax.top_k(score, k)
    grasps = Grasps(
        position=position[idx],
        quaternion=matrix_to_quat(rotation[idx]),
        width=width[idx],
        score=top,
        valid=valid[idx],
    )
    return grasps.sanitized(), idx


def _result(grasps, bad, info, depth_bad=None, depth_reason=None) -> PlanResult:
    """PlanResult of batched single-scene outputs: bad inputs blanked, status and reason.

    ``bad`` ``[*b]``: a non-finite valid point of a cloud (``Reason.NON_FINITE_DEPTH``);
    ``depth_bad``/``depth_reason``: :func:`~jaxgrasp.perception.validate.depth_status` of
    the depth maps (it takes precedence). NO_CANDIDATES when ``info["num_candidates"]`` is 0.
    """
    reason = jnp.full(jnp.shape(bad), Reason.NON_FINITE_DEPTH, jnp.int32)
    if depth_bad is not None:
        reason = jnp.where(depth_bad, depth_reason, reason)
        bad = bad | depth_bad
    grasps = grasps.replace(valid=grasps.valid & ~bad[..., None])
    info = dict(info)
    info["num_valid"] = jnp.sum(grasps.valid, -1).astype(jnp.int32)
    status, reason = plan_status(bad, reason, info["num_candidates"], jnp.any(grasps.valid, -1))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


def _blank_on_bad(grasps, bad):
    """All candidates invalid when the input was bad."""
    return grasps.replace(valid=grasps.valid & ~bad)


def _batched(single, batch_shape, args, *, key):
    """Maps ``single(*args, key)`` over flattened leading axes and restores them.

    ``jax.vmap`` on accelerators; on the CPU backend a ``lax.map`` (one scene at a time),
    which measured 2-5x faster there (the vmapped reductions over [B, N] blocks fall out of
    cache on 2 cores). Both give the same results; an outer ``jax.vmap`` works either way.
    """
    n = int(np.prod(batch_shape, dtype=np.int64)) if batch_shape else 1
    if not batch_shape:
        return single(*args, key)
    flat = jax.tree.map(lambda a: a.reshape(n, *a.shape[len(batch_shape):]), args)
    keys = jax.random.split(key, n)
    if jax.default_backend() == "cpu":
        out = jax.lax.map(lambda xs: single(*xs), (*flat, keys))
    else:
        out = jax.vmap(single)(*flat, keys)
    return jax.tree.map(lambda a: a.reshape(*batch_shape, *a.shape[1:]), out)


def _gumbel_topk_indices(key, mask, k):
    """k distinct indices drawn uniformly among True entries of ``mask`` (and their ok flag)."""
    n = mask.shape[0]
    noise = jax.random.gumbel(key, mask.shape)
    logits = jnp.where(mask, noise, -jnp.inf)
    if k > n:  # fewer entries than draws: pad with impossible ones
        logits = jnp.concatenate([logits, jnp.full((k - n,), -jnp.inf, logits.dtype)])
    top, idx = jax.lax.top_k(logits, k)
    return jnp.minimum(idx, n - 1), jnp.isfinite(top)


# ---------------------------------------------------------------------------------------------
# PCA planner


def _pca_single(params, points, valid, normal, height, padding, key, *, config, gripper):
    """PCA planner on one cloud ``[N, 3]``."""
    finite = jnp.all(jnp.isfinite(points), -1)
    bad = jnp.any(valid & ~finite) | ~jnp.all(jnp.isfinite(normal)) | ~jnp.isfinite(height)
    valid = valid & finite
    normal = safe_normalize(jnp.where(jnp.isfinite(normal), normal, 0.0))
    height = jnp.where(jnp.isfinite(height), height, 0.0)
    pts = jnp.where(valid[:, None], points, 0.0)
    count = jnp.sum(valid)
    weight = valid.astype(pts.dtype)
    centroid = jnp.sum(pts * weight[:, None], 0) / jnp.maximum(count, 1)
    centred = jnp.where(valid[:, None], pts - centroid[None, :], 0.0)
    cov = centred.T @ centred / jnp.maximum(count, 1)
    _, evecs = jnp.linalg.eigh(cov)
    axis = evecs[:, 2]
    lead = axis[jnp.argmax(jnp.abs(axis))]
    axis = axis * jnp.where(lead < 0, -1.0, 1.0)

    # Rotation 0: the approach closest to "down" (-normal) in the plane perpendicular to axis.
    down = -normal
    u = down - jnp.dot(down, axis) * axis
    ex = jnp.array([1.0, 0.0, 0.0], pts.dtype)
    ey = jnp.array([0.0, 1.0, 0.0], pts.dtype)
    helper = jnp.where(jnp.abs(axis[0]) > 0.9, ey, ex)
    alt = jnp.cross(axis, helper)
    u = safe_normalize(jnp.where(jnp.sum(u * u) < 1e-8, alt, u))
    w = jnp.cross(axis, u)
    r = config.num_rotations
    theta0 = jnp.where(config.angle_jitter,
                       jax.random.uniform(key, (), pts.dtype) * (2 * jnp.pi / r), 0.0)
    theta = theta0 + jnp.arange(r, dtype=pts.dtype) * (2 * jnp.pi / r)
    approach = jnp.cos(theta)[:, None] * u[None, :] + jnp.sin(theta)[:, None] * w[None, :]
    closing = jnp.cross(jnp.broadcast_to(axis, approach.shape), approach)  # x = a x z
    rotation = jnp.stack([closing, jnp.broadcast_to(axis, approach.shape), approach], -1)

    # Extents along closing and approach, over the points (and their table shadows). With
    # z_i = cos u + sin w and x_i = a x z_i = cos w - sin u, projections only need p.u, p.w.
    pu, pw = centred @ u, centred @ w
    if config.complete_to_table:
        above = jnp.maximum(centred @ normal + (jnp.dot(centroid, normal) - height), 0.0)
        pu = jnp.concatenate([pu, pu - above * jnp.dot(normal, u)])
        pw = jnp.concatenate([pw, pw - above * jnp.dot(normal, w)])
        mask = jnp.concatenate([valid, valid])
    else:
        mask = valid

    def extents(angle):
        """Min and max of the projections on x_i and z_i for one rotation angle."""
        proj_x = jnp.cos(angle) * pw - jnp.sin(angle) * pu
        proj_z = jnp.cos(angle) * pu + jnp.sin(angle) * pw
        return (jnp.min(jnp.where(mask, proj_x, _BIG)), jnp.max(jnp.where(mask, proj_x, -_BIG)),
                jnp.min(jnp.where(mask, proj_z, _BIG)), jnp.max(jnp.where(mask, proj_z, -_BIG)))

    # lax.map over the R angles: one fused pass over the points each (a [N, R] broadcast is
    # ~10x slower under vmap on CPU, measured).
    lo_x, hi_x, lo_z, hi_z = jax.lax.map(extents, theta)
    width = jnp.maximum(hi_x - lo_x, 0.0) + padding
    base = centroid[None, :] + (0.5 * (lo_x + hi_x))[:, None] * closing  # [R, 3]
    descent = approach @ down  # > 0 when approaching from above
    z_tip = gripper.pad_height / 2
    lift = ((base @ normal - height - config.table_clearance) / jnp.where(descent > 0.1,
                                                                           descent, 1.0) - z_tip)
    along = jnp.minimum(0.5 * (lo_z + hi_z), lo_z + gripper.finger_depth - z_tip)
    along = jnp.where(descent > 0.1, jnp.minimum(along, lift), along)
    position = base + along[:, None] * approach

    open_width = width + config.width_margin
    corners = gripper_box_corners(gripper, open_width)  # [R, 8, 3]
    world = jnp.einsum("rij,rkj->rki", rotation, corners) + position[:, None, :]
    clearance = jnp.min(world @ normal, -1) - height
    clear = clearance >= 0
    score = clear.astype(pts.dtype) + params.top_down_weight * (approach @ down)
    ok = ((open_width <= gripper.max_width) & (width >= gripper.min_width)
          & (count >= config.min_points) & ~bad)
    if config.reject_table_collisions:
        ok = ok & clear
    grasps, idx = _topk_grasps(score, ok, position, rotation, width, config.num_grasps)
    grasps = _blank_on_bad(grasps, bad)
    enough = count >= config.min_points
    fits = (open_width <= gripper.max_width) & (width >= gripper.min_width) & enough
    info = {"principal_axis": axis, "centroid": centroid, "num_points": count,
            "table_clearance": clearance[idx],
            # stage counts: approach rotations about the principal axis (none for a cloud of
            # fewer than min_points), those whose width fits the gripper, those kept
            "num_candidates": jnp.where(enough, r, 0).astype(jnp.int32),
            "num_width_ok": jnp.sum(fits).astype(jnp.int32),
            "num_feasible": jnp.sum(ok).astype(jnp.int32)}
    return grasps, bad, info


@functools.partial(jax.jit, static_argnames=("config", "gripper"))
def pca_plan(
    params: PCAParams,
    cloud: PointCloud,
    *,
    config: PCAConfig = PCAConfig(),
    gripper: GripperSpec = _DEFAULT_GRIPPER,
    key: Array,
    table_height: Any = 0.0,
    table_normal: Any = (0.0, 0.0, 1.0),
    extent_padding: Any = 0.0,
) -> PlanResult:
    """Seed 004's PCA planner on object point clouds (jitted, any batch shape).

    Args:
      params: :class:`PCAParams` (score weights).
      cloud: object points ``[*batch, N, 3]`` with ``valid [*batch, N]`` (normals unused), in
        the frame of the table plane.
      config: :class:`PCAConfig` (static).
      gripper: parallel-jaw :class:`GripperSpec` (static).
      key: PRNG key (used by ``angle_jitter``; split over the batch).
      table_height: plane offset h, ``n . p = h`` on the table, scalar or ``[*batch]``.
      table_normal: unit normal n of the table pointing up, ``[3]`` or ``[*batch, 3]``.
      extent_padding: added to the measured extent (m), scalar or ``[*batch]``; for points
        sampled from pixels, one pixel footprint (the extent of pixel centres falls short of
        the object by about one pixel).
    Returns:
      PlanResult with ``config.num_grasps`` grasps ``[*batch, K]`` best first, status and
      reason ``[*batch]`` (BAD_INPUT with NON_FINITE_DEPTH for NaN valid points;
      NO_GRASP_FOUND with NO_CANDIDATES for a cloud of fewer than ``min_points`` points, else
      ALL_REJECTED) and info (principal_axis, centroid, num_points, table_clearance, and the
      stage counts num_candidates, num_width_ok, num_feasible, num_valid).
    """
    batch_shape = cloud.valid.shape[:-1]
    dtype = cloud.points.dtype
    height = jnp.broadcast_to(jnp.asarray(table_height, dtype), batch_shape)
    normal = jnp.broadcast_to(jnp.asarray(table_normal, dtype), (*batch_shape, 3))
    padding = jnp.broadcast_to(jnp.asarray(extent_padding, dtype), batch_shape)
    single = functools.partial(_pca_single, params, config=config, gripper=gripper)
    grasps, bad, info = _batched(
        single, batch_shape, (cloud.points, cloud.valid, normal, height, padding), key=key)
    return _result(grasps, bad, info)


# ---------------------------------------------------------------------------------------------
# Antipodal sampler: depth image path


def depth_edges(
    depth: Array, *, threshold: float, normal_window: int = 2
) -> tuple[Array, Array, Array]:
    """Near-side depth edges of one image ``[H, W]`` and their smoothed outward normals.

    An edge pixel has a reading, four neighbours with readings, and a depth jump above
    ``threshold`` to the pixel one step along its central-difference gradient. Its outward
    normal is the mean of the unit gradients of the edge pixels within ``normal_window``
    pixels (a box filter), which removes the staircase quantisation of diagonal boundaries
    (gqcnn smooths the depth image for the same reason); where that mean disagrees with the
    pixel's own gradient by more than 60 degrees (opposite edges of a thin part inside the
    window) the pixel keeps its own gradient direction.

    Returns:
      (edge ``[H, W]`` bool, outward 2D normal ``[H, W, 2]`` as (dv, du), valid-reading mask).
    """
    h, w = depth.shape
    ok = jnp.isfinite(depth) & (depth > 0)
    d = jnp.where(ok, depth, 0.0)
    pd = jnp.pad(d, 1, mode="edge")
    pok = jnp.pad(ok, 1, constant_values=False)
    gu = 0.5 * (pd[1:-1, 2:] - pd[1:-1, :-2])
    gv = 0.5 * (pd[2:, 1:-1] - pd[:-2, 1:-1])
    neigh = ok & pok[1:-1, 2:] & pok[1:-1, :-2] & pok[2:, 1:-1] & pok[:-2, 1:-1]
    grad = jnp.stack([gv, gu], -1)
    normal = safe_normalize(grad)
    # The pixel one step along the gradient, by selecting among the 8 shifted images (no
    # gather: gathers are slow under vmap on CPU); outside the image counts as no reading.
    sv = jnp.round(normal[..., 0]).astype(jnp.int32)
    su = jnp.round(normal[..., 1]).astype(jnp.int32)
    d_next = jnp.zeros_like(d)
    ok_next = jnp.zeros_like(ok)
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            pick = (sv == a) & (su == b)
            d_next = jnp.where(pick, pd[1 + a:1 + a + h, 1 + b:1 + b + w], d_next)
            ok_next = jnp.where(pick, pok[1 + a:1 + a + h, 1 + b:1 + b + w], ok_next)
    jump = d_next - d
    edge = neigh & ok_next & (jump > threshold) & (safe_norm(grad) > 0)
    unit = jnp.where(edge[..., None], normal, 0.0)
    r = int(normal_window)
    total = jax.lax.reduce_window(unit, 0.0, jax.lax.add, (2 * r + 1, 1, 1), (1, 1, 1), "SAME")
    total = jax.lax.reduce_window(total, 0.0, jax.lax.add, (1, 2 * r + 1, 1), (1, 1, 1),
                                  "SAME")  # separable box sum
    smooth = safe_normalize(total)
    # opposite edges closer than the window cancel: keep the raw normal there
    agree = jnp.sum(smooth * unit, -1, keepdims=True) >= 0.5
    smooth = jnp.where(agree, smooth, unit)
    return edge, jnp.where(edge[..., None], smooth, 0.0), ok


def _antipodal_depth_single(params, depth, seg, fx, fy, cx, cy, pose, key, *, config,
                            gripper):
    """Antipodal sampler on one depth image; grasps in the world frame."""
    h, w = depth.shape
    bad = jnp.bool_(False)  # bad depth: depth_status in antipodal_plan
    edge, normal, ok = depth_edges(depth, threshold=config.depth_jump_threshold,
                                   normal_window=config.normal_window)
    d = jnp.where(ok, depth, 0.0)
    if seg is not None:
        edge = edge & (seg >= 1)
    kk = config.num_candidates
    flat_idx, drawn = _gumbel_topk_indices(key, edge.reshape(-1), kk)
    v1 = flat_idx // w
    u1 = flat_idx % w
    n1 = normal[v1, u1]  # [KK, 2] outward
    d1 = d[v1, u1]
    f = 0.5 * (fx + fy)

    # March inwards (against n1) to the first other edge pixel.
    steps = jnp.arange(1, config.max_march_steps + 1, dtype=depth.dtype)  # [S]
    pv = v1[:, None].astype(depth.dtype) - steps[None, :] * n1[:, None, 0]
    pu = u1[:, None].astype(depth.dtype) - steps[None, :] * n1[:, None, 1]
    iv = jnp.round(pv).astype(jnp.int32)
    iu = jnp.round(pu).astype(jnp.int32)
    inside = (iv >= 0) & (iv < h) & (iu >= 0) & (iu < w)
    iv_c = jnp.clip(iv, 0, h - 1)
    iu_c = jnp.clip(iu, 0, w - 1)
    max_px = gripper.max_width * f / jnp.maximum(d1, 1e-6) + 2.0
    hit = (inside & edge[iv_c, iu_c] & (steps[None, :] >= config.min_march_pixels)
           & (steps[None, :] <= max_px[:, None]))
    first = jnp.argmax(hit, -1)
    found = jnp.any(hit, -1)
    rows = jnp.arange(kk)
    v2 = iv_c[rows, first]
    u2 = iu_c[rows, first]
    n2 = normal[v2, u2]
    d2 = d[v2, u2]

    # Friction cone in the image plane (gqcnn's force_closure).
    line = jnp.stack([(v1 - v2).astype(depth.dtype), (u1 - u2).astype(depth.dtype)], -1)
    line = safe_normalize(line)
    cos1 = jnp.sum(n1 * line, -1)
    cos2 = -jnp.sum(n2 * line, -1)
    alpha = config.cone_half_angle
    beta1 = jnp.arccos(jnp.clip(cos1, -1.0 + 1e-6, 1.0 - 1e-6))
    beta2 = jnp.arccos(jnp.clip(cos2, -1.0 + 1e-6, 1.0 - 1e-6))
    in_cone = (beta1 <= alpha) & (beta2 <= alpha)
    margin = (alpha - jnp.maximum(beta1, beta2)) / alpha

    # 3D contacts in the camera frame; approach = optical axis.
    def point(v, u, dd):
        return jnp.stack([(u.astype(dd.dtype) - cx) * dd / fx,
                          (v.astype(dd.dtype) - cy) * dd / fy, dd], -1)

    x1 = point(v1, u1, d1)
    x2 = point(v2, u2, d2)
    closing = x2 - x1
    width = safe_norm(closing[:, :2]) + 0.5 * (d1 + d2) / f  # + one pixel footprint

    # Depth of the grasp origin: below the deeper contact, fingertips above the surroundings.
    def outside(v, u, n, dd):
        reach = 1.0 + jnp.round((0.5 * config.width_margin + 0.5 * gripper.finger_thickness)
                                * f / jnp.maximum(dd, 1e-6))
        ov = jnp.round(v.astype(dd.dtype) + reach * n[:, 0]).astype(jnp.int32)
        ou = jnp.round(u.astype(dd.dtype) + reach * n[:, 1]).astype(jnp.int32)
        ins = (ov >= 0) & (ov < h) & (ou >= 0) & (ou < w)
        ov = jnp.clip(ov, 0, h - 1)
        ou = jnp.clip(ou, 0, w - 1)
        return jnp.where(ok[ov, ou], d[ov, ou], _BIG), ins

    out1, ins1 = outside(v1, u1, n1, d1)
    out2, ins2 = outside(v2, u2, n2, d2)
    deeper = jnp.maximum(d1, d2)
    z_c = jnp.minimum(deeper + config.grasp_depth,
                      jnp.minimum(out1, out2) - config.finger_clearance
                      - gripper.pad_height / 2)
    mid = 0.5 * (x1 + x2)
    position_c = jnp.stack([mid[:, 0], mid[:, 1], z_c], -1)
    approach_c = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], depth.dtype), closing.shape)
    rotation_c = grasp_frame(approach_c, closing)

    valid = (drawn & found & in_cone & ins1 & ins2 & (d2 > 0)
             & (width + config.width_margin <= gripper.max_width)
             & (width >= gripper.min_width)
             & (z_c >= deeper + config.min_grasp_depth) & ~bad)
    score = (params.antipodality_weight * margin
             - params.width_weight * width / gripper.max_width)
    rot_w = pose[:3, :3]
    position = position_c @ rot_w.T + pose[None, :3, 3]
    rotation = jnp.einsum("ij,kjl->kil", rot_w, rotation_c)
    grasps, idx = _topk_grasps(score, valid, position, rotation, width, config.num_grasps)
    grasps = _blank_on_bad(grasps, bad)
    contacts = jnp.stack([jnp.stack([v1, u1], -1), jnp.stack([v2, u2], -1)], -2)[idx]
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {"num_edges": jnp.sum(edge), "num_valid_candidates": jnp.sum(valid),
            "contact_pixels": contacts,
            # stage counts: edge pixels drawn as first contacts, an opposite edge found by
            # the inward march, the pair inside both friction cones, valid (width, depth)
            "num_candidates": count(drawn), "num_pairs": count(drawn & found),
            "num_in_cone": count(drawn & found & in_cone)}
    return grasps, bad, info


# ---------------------------------------------------------------------------------------------
# Antipodal sampler: point cloud path


def _antipodal_cloud_single(params, points, normals, valid, key, *, config, gripper):
    """Antipodal sampler on one cloud ``[N, 3]`` with outward normals."""
    finite = jnp.all(jnp.isfinite(points), -1) & jnp.all(jnp.isfinite(normals), -1)
    bad = jnp.any(valid & ~finite)
    nrm_ok = jnp.sum(jnp.where(finite[:, None], normals, 0.0) ** 2, -1) > 0.5
    usable = valid & finite & nrm_ok
    pts = jnp.where(usable[:, None], points, 0.0)
    nrm = jnp.where(usable[:, None], safe_normalize(jnp.where(finite[:, None], normals, 0.0)),
                    0.0)
    kk = config.num_candidates
    idx1, drawn = _gumbel_topk_indices(key, usable, kk)
    p1 = pts[idx1]
    n1 = nrm[idx1]
    rel = pts[None, :, :] - p1[:, None, :]  # [KK, N, 3]
    t = -jnp.einsum("knc,kc->kn", rel, n1)  # distance along the inward normal
    perp = safe_norm(rel + t[..., None] * n1[:, None, :])
    facing = jnp.einsum("nc,kc->kn", nrm, n1) < 0
    cand = (usable[None, :] & facing & (t > 1e-4) & (t <= gripper.max_width + config.line_radius)
            & (perp <= config.line_radius))
    idx2 = jnp.argmin(jnp.where(cand, perp, jnp.inf), -1)
    found = jnp.any(cand, -1)
    p2 = pts[idx2]
    n2 = nrm[idx2]
    closing = p2 - p1
    line = safe_normalize(p1 - p2)
    cos1 = jnp.sum(n1 * line, -1)
    cos2 = -jnp.sum(n2 * line, -1)
    alpha = config.cone_half_angle
    beta1 = jnp.arccos(jnp.clip(cos1, -1.0 + 1e-6, 1.0 - 1e-6))
    beta2 = jnp.arccos(jnp.clip(cos2, -1.0 + 1e-6, 1.0 - 1e-6))
    in_cone = (beta1 <= alpha) & (beta2 <= alpha)
    margin = (alpha - jnp.maximum(beta1, beta2)) / alpha
    width = safe_norm(closing)
    approach = jnp.broadcast_to(jnp.asarray(config.approach, pts.dtype), closing.shape)
    # grasp_frame orthogonalises the closing axis against the approach; here the closing axis
    # is the contact line, so the approach is made orthogonal to it instead.
    xdir = safe_normalize(closing)
    zdir = approach - jnp.sum(approach * xdir, -1, keepdims=True) * xdir
    rotation = grasp_frame(zdir, xdir)
    rotation = jnp.where(jnp.sum(zdir * zdir, -1)[:, None, None] > 1e-8, rotation,
                         grasp_frame(jnp.cross(xdir, jnp.broadcast_to(
                             jnp.array([0.0, 1.0, 0.0], pts.dtype), xdir.shape)), xdir))
    position = 0.5 * (p1 + p2)
    ok = (drawn & found & in_cone & (width + config.width_margin <= gripper.max_width)
          & (width >= gripper.min_width) & ~bad)
    score = (params.antipodality_weight * margin
             - params.width_weight * width / gripper.max_width)
    grasps, idx = _topk_grasps(score, ok, position, rotation, width, config.num_grasps)
    grasps = _blank_on_bad(grasps, bad)
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {"num_valid_candidates": jnp.sum(ok),
            "contact_indices": jnp.stack([idx1, idx2], -1)[idx],
            "num_candidates": count(drawn), "num_pairs": count(drawn & found),
            "num_in_cone": count(drawn & found & in_cone)}
    return grasps, bad, info


@functools.partial(jax.jit, static_argnames=("config", "gripper"))
def antipodal_plan(
    params: AntipodalParams,
    inputs: DepthBatch | PointCloud,
    *,
    config: AntipodalConfig = AntipodalConfig(),
    gripper: GripperSpec = _DEFAULT_GRIPPER,
    key: Array,
) -> PlanResult:
    """Dex-Net-style antipodal grasp sampler (jitted, any batch shape).

    Args:
      params: :class:`AntipodalParams` (score weights).
      inputs: a :class:`DepthBatch` (depth ``[*batch, H, W]``; with a segmentation, only
        edges on objects (id >= 1) are sampled) or a :class:`PointCloud` (points, outward unit
        normals, valid, ``[*batch, N, ...]``).
      config: :class:`AntipodalConfig` (static).
      gripper: parallel-jaw :class:`GripperSpec` (static).
      key: PRNG key (split over the batch).
    Returns:
      PlanResult with ``config.num_grasps`` grasps ``[*batch, K]`` best first: in the world
      frame (``camera.world_from_camera``) for a DepthBatch, in the cloud's frame for a
      PointCloud; status and reason ``[*batch]`` (BAD_INPUT with the
      :func:`~jaxgrasp.perception.validate.depth_status` reason, or NON_FINITE_DEPTH for a
      cloud's non-finite valid point; NO_GRASP_FOUND with NO_CANDIDATES when no first
      contact was drawn, else ALL_REJECTED); info (contact pixels / indices and the stage
      counts num_candidates, num_pairs, num_in_cone, num_valid_candidates, num_valid).
    """
    depth_bad = depth_reason = None
    if isinstance(inputs, DepthBatch):
        batch_shape = inputs.depth.shape[:-2]
        cam = inputs.camera
        depth_bad, depth_reason = depth_status(inputs.depth, cam)
        dtype = inputs.depth.dtype
        fields = [jnp.broadcast_to(jnp.asarray(getattr(cam, k), dtype), batch_shape)
                  for k in ("fx", "fy", "cx", "cy")]
        pose = jnp.broadcast_to(jnp.asarray(cam.world_from_camera, dtype), (*batch_shape, 4, 4))
        seg = inputs.segmentation
        if seg is None:
            def single(depth, fx, fy, cx, cy, pose, key):
                return _antipodal_depth_single(params, depth, None, fx, fy, cx, cy, pose, key,
                                               config=config, gripper=gripper)
            args = (inputs.depth, *fields, pose)
        else:
            single = functools.partial(_antipodal_depth_single, params, config=config,
                                       gripper=gripper)
            args = (inputs.depth, seg, *fields, pose)
    elif isinstance(inputs, PointCloud):
        batch_shape = inputs.valid.shape[:-1]
        single = functools.partial(_antipodal_cloud_single, params, config=config,
                                   gripper=gripper)
        args = (inputs.points, inputs.normals, inputs.valid)
    else:
        raise TypeError(f"inputs must be a DepthBatch or a PointCloud, got "
                        f"{type(inputs).__name__}")
    grasps, bad, info = _batched(single, batch_shape, args, key=key)
    return _result(grasps, bad, info, depth_bad, depth_reason)


# ---------------------------------------------------------------------------------------------
# Table plane and plan_from_depth


def _plane_from_points(points, weight):
    """Least-squares plane (unit normal, offset) through weighted points ``[N, 3]``."""
    normal, offset, _ = least_squares_plane(points, weight)
    return normal, offset


@functools.partial(jax.jit, static_argnames=("iterations", "inlier_threshold"))
def fit_table_plane(
    points: Array, valid: Array, *, key: Array, iterations: int = 64,
    inlier_threshold: float = 0.005, up_hint: Array | None = None,
) -> tuple[Array, Array, Array]:
    """The table plane: :func:`jaxgrasp.perception.plane.fit_plane` with the baselines' defaults.

    Args:
      points: ``[N, 3]``; valid: ``[N]``.
      key: PRNG key for the point triples.
      iterations: RANSAC hypotheses (static).
      inlier_threshold: distance (m) of an inlier from the plane.
      up_hint: ``[3]``; the normal is oriented to have a positive dot product with it (for
        example the camera centre minus the table centroid); default +z.
    Returns:
      (unit normal ``[3]``, offset ``h`` with ``n . p = h`` on the plane, inlier mask ``[N]``).
    """
    plane, inliers = fit_plane(key, points, valid, num_iterations=iterations,
                               inlier_threshold=inlier_threshold, refine_iterations=1,
                               up_hint=up_hint)
    return plane.normal, plane.offset, inliers


def _segment_single(points, valid, seg, cam_pose, key, *, object_id, above_table, iterations,
                    inlier_threshold, has_seg):
    """Object mask and table plane of one deprojected depth image (world frame)."""
    centroid = jnp.sum(jnp.where(valid[:, None], points, 0.0), 0) / jnp.maximum(
        jnp.sum(valid), 1)
    hint = cam_pose[:3, 3] - centroid
    if not has_seg:
        normal, offset, _ = fit_table_plane(points, valid, key=key, iterations=iterations,
                                            inlier_threshold=inlier_threshold, up_hint=hint)
        height_above = points @ normal - offset
        return valid & (height_above > above_table), normal, offset
    table = valid & (seg == 0)
    normal_s, offset_s = _plane_from_points(jnp.where(table[:, None], points, 0.0),
                                            table.astype(points.dtype))
    flip = jnp.dot(normal_s, hint) < 0
    normal_s = jnp.where(flip, -normal_s, normal_s)
    offset_s = jnp.where(flip, -offset_s, offset_s)
    # no table pixels: the plane facing the camera through the farthest point
    normal_f = -cam_pose[:3, 2]
    offset_f = jnp.min(jnp.where(valid, points @ normal_f, _BIG))
    offset_f = jnp.where(jnp.any(valid), offset_f, 0.0)
    use_seg_plane = jnp.sum(table) >= 3
    normal = jnp.where(use_seg_plane, normal_s, normal_f)
    offset = jnp.where(use_seg_plane, offset_s, offset_f)
    if object_id is None:
        counts = jnp.bincount(jnp.where(valid & (seg >= 1), seg, 0), length=256)
        target = jnp.argmax(counts.at[0].set(0))
    else:
        target = object_id
    return valid & (seg == target), normal, offset


@functools.partial(jax.jit, static_argnames=("config", "gripper", "object_id", "above_table",
                                              "iterations", "inlier_threshold", "max_points"))
def pca_plan_depth(
    params: PCAParams,
    batch: DepthBatch,
    *,
    config: PCAConfig = PCAConfig(),
    gripper: GripperSpec = _DEFAULT_GRIPPER,
    key: Array,
    object_id: int | None = None,
    above_table: float = 0.005,
    iterations: int = 64,
    inlier_threshold: float = 0.005,
    max_points: int = 8192,
) -> PlanResult:
    """The PCA planner on depth maps (jitted): deproject, segment, fit the table, plan.

    Args:
      params, config, gripper, key: as in :func:`pca_plan`.
      batch: depth ``[*batch, H, W]`` with camera and optional segmentation.
      object_id: segmentation id to grasp (default: the id with the most pixels); ignored
        without a segmentation.
      above_table: without a segmentation, object points lie this far (m) above the table.
      iterations, inlier_threshold: RANSAC settings of :func:`fit_table_plane`.
      max_points: for images of more than ``4 * max_points`` pixels, the object's pixels are
        gathered into a cloud of at most this many points (static) before the PCA planner
        runs (an object with more pixels keeps every ceil(count / max_points)-th one in raster
        order); smaller images go to the planner whole (masked).
    Returns:
      PlanResult ``[*batch, K]`` in the world frame (status and reason as :func:`pca_plan`,
      bad depth first: :func:`~jaxgrasp.perception.validate.depth_status`); info adds
      table_normal, table_offset.
    """
    batch_shape = batch.depth.shape[:-2]
    h, w = batch.depth.shape[-2:]
    n = h * w
    points = deproject(batch.depth, batch.camera, world=True).reshape(*batch_shape, n, 3)
    cloud = PointCloud(points, jnp.zeros_like(points), batch.valid.reshape(*batch_shape, n))
    seg = None if batch.segmentation is None else batch.segmentation.reshape(*batch_shape, n)
    cam_pose = jnp.broadcast_to(batch.camera.world_from_camera, (*batch_shape, 4, 4))
    key_seg, key_plan = jax.random.split(key)
    opts = dict(object_id=object_id, above_table=above_table, iterations=iterations,
                inlier_threshold=inlier_threshold, has_seg=seg is not None)
    if seg is None:
        def seg_single(p, v, c, k):
            return _segment_single(p, v, None, c, k, **opts)
        obj, normal, offset = _batched(seg_single, batch_shape, (cloud.points, cloud.valid,
                                                                 cam_pose), key=key_seg)
    else:
        seg_single = functools.partial(_segment_single, **opts)
        obj, normal, offset = _batched(seg_single, batch_shape, (cloud.points, cloud.valid, seg,
                                                                 cam_pose), key=key_seg)
    # one pixel footprint at the object's mean depth pads the extent of the pixel centres
    depth_flat = batch.depth.reshape(*batch_shape, n)
    obj_depth = jnp.sum(jnp.where(obj, depth_flat, 0.0), -1) / jnp.maximum(jnp.sum(obj, -1), 1)
    focal = 0.5 * (batch.camera.fx + batch.camera.fy)
    padding = obj_depth / jnp.broadcast_to(focal, batch_shape)
    obj_cloud = cloud.replace(valid=obj)
    if n > 4 * int(max_points):  # large images: gather the object's pixels first
        m = int(max_points)

        def gather(p, o):
            """At most m object points (every stride-th in raster order), padded."""
            stride = jnp.maximum((jnp.sum(o) + m - 1) // m, 1)
            keep = o & ((jnp.cumsum(o) - 1) % stride == 0)
            (idx,) = jnp.nonzero(keep, size=m, fill_value=0)
            return p[idx], jnp.arange(m) < jnp.sum(keep)

        obj_points, obj_valid = jax.vmap(gather)(points.reshape(-1, n, 3), obj.reshape(-1, n))
        obj_points = obj_points.reshape(*batch_shape, m, 3)
        obj_cloud = PointCloud(obj_points, jnp.zeros_like(obj_points),
                               obj_valid.reshape(*batch_shape, m))
    result = pca_plan(params, obj_cloud, config=config, gripper=gripper,
                      key=key_plan, table_height=offset, table_normal=normal,
                      extent_padding=padding)
    info = dict(result.info)
    info["table_normal"] = normal
    info["table_offset"] = offset
    bad, reason = depth_status(batch.depth, batch.camera)
    grasps = result.grasps.replace(valid=result.grasps.valid & ~bad[..., None])
    info["num_valid"] = jnp.sum(grasps.valid, -1).astype(jnp.int32)
    return result.replace(
        grasps=grasps, info=info,
        status=jnp.where(bad, Status.BAD_INPUT, result.status).astype(jnp.int32),
        reason=jnp.where(bad, reason, result.reason).astype(jnp.int32))


def _split_options(options, config_cls, params_cls, extra):
    """Sorts keyword options into config fields, params fields and planner extras."""
    config_names = {f.name for f in dataclasses.fields(config_cls)}
    params_names = {f.name for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(options) - config_names - params_names - set(extra))
    if unknown:
        raise ValueError(f"options: unknown option(s) {unknown}; known: "
                         f"{sorted(config_names | params_names | set(extra))}")
    config_kw = {k: v for k, v in options.items() if k in config_names}
    params_kw = {k: v for k, v in options.items() if k in params_names}
    extra_kw = {k: options.get(k, default) for k, default in extra.items()}
    return config_kw, params_kw, extra_kw


def _validate_batch(batch: DepthBatch) -> None:
    """Un-jitted checks of a DepthBatch (clear errors naming the argument)."""
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    depth = np.asarray(batch.depth)
    if depth.dtype == bool or not np.issubdtype(depth.dtype, np.floating):
        raise TypeError(f"batch.depth must be a float array, got dtype {depth.dtype}")
    if depth.ndim < 2 or depth.size == 0:
        raise ValueError(f"batch.depth must be a non-empty [*batch, H, W], got {depth.shape}")
    cam = batch.camera
    if depth.shape[-2:] != (cam.height, cam.width):
        raise ValueError(f"batch.depth: image size {depth.shape[-2:]} does not match the camera "
                         f"({cam.height}, {cam.width})")
    if np.asarray(cam.fx).shape not in ((), depth.shape[:-2]):
        raise ValueError(f"batch.camera: batch shape {np.asarray(cam.fx).shape} must be () or "
                         f"{depth.shape[:-2]}")
    check_depth_batch(batch)  # the shared rule: inf / negative / not metres / bad camera
    if batch.segmentation is not None:
        seg = np.asarray(batch.segmentation)
        if seg.shape != depth.shape or not np.issubdtype(seg.dtype, np.integer):
            raise ValueError(f"batch.segmentation must be an integer array of shape "
                             f"{depth.shape}, got {seg.dtype} {seg.shape}")


@plans_in_support_frame
def plan_from_depth(
    batch: DepthBatch,
    *,
    gripper: GripperSpec,
    key: Array,
    num_grasps: int = 16,
    planner: str = "pca",
    **options: Any,
) -> PlanResult:
    """Plans grasps on depth maps with a baseline planner (un-jitted convenience).

    Args:
      batch: depth ``[*batch, H, W]`` metres with camera (and optional segmentation).
      gripper: a parallel-jaw :class:`GripperSpec`.
      key: PRNG key.
      num_grasps: K.
      planner: ``"pca"`` or ``"antipodal"``.
      **options: config fields (:class:`PCAConfig` / :class:`AntipodalConfig`), params fields
        (:class:`PCAParams` / :class:`AntipodalParams`), and for ``pca``: ``object_id``
        (segmentation id to grasp; default the largest object), ``above_table`` (m, object
        points must be this far above the fitted table, default 0.005), ``plane_iterations``
        (RANSAC hypotheses, default 64), ``plane_inlier_threshold`` (m, default 0.005),
        ``max_points`` (see :func:`pca_plan_depth`, default 8192).
    Returns:
      PlanResult with K grasps per image, best first: in the world frame with a camera pose
      (``batch.camera.pose_known``), else in the camera frame, planned in a frame built on
      the support plane found in the depth (:mod:`jaxgrasp.perception.frames`; status
      BAD_INPUT with reason NO_SUPPORT_PLANE where none is found).
    Raises:
      TypeError / ValueError naming the bad argument.
    """
    num_grasps = check_num_grasps(num_grasps)
    _validate_batch(batch)
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if gripper.kind != GripperKind.PARALLEL_JAW:
        raise ValueError(f"gripper: the baseline planners need a parallel-jaw gripper, got "
                         f"{gripper.kind.value!r}")
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    if planner == "pca":
        extra = {"object_id": None, "above_table": 0.005, "plane_iterations": 64,
                 "plane_inlier_threshold": 0.005, "max_points": 8192}
        config_kw, params_kw, extra_kw = _split_options(options, PCAConfig, PCAParams, extra)
        config_kw.setdefault("num_rotations", max(32, num_grasps))
        config = PCAConfig(num_grasps=num_grasps, **config_kw)
        params = PCAParams.default().replace(
            **{k: jnp.asarray(v, jnp.float32) for k, v in params_kw.items()})
        object_id = extra_kw["object_id"]
        if object_id is not None and (isinstance(object_id, bool)
                                      or not isinstance(object_id, int) or object_id < 1):
            raise ValueError(f"object_id must be an int >= 1, got {object_id!r}")
        return pca_plan_depth(
            params, batch, key=key, config=config, gripper=gripper, object_id=object_id,
            above_table=float(extra_kw["above_table"]),
            iterations=int(extra_kw["plane_iterations"]),
            inlier_threshold=float(extra_kw["plane_inlier_threshold"]),
            max_points=int(extra_kw["max_points"]))
    config_kw, params_kw, _ = _split_options(options, AntipodalConfig, AntipodalParams, {})
    config = AntipodalConfig(num_grasps=num_grasps, **config_kw)
    params = AntipodalParams.default().replace(
        **{k: jnp.asarray(v, jnp.float32) for k, v in params_kw.items()})
    return antipodal_plan(params, batch, config=config, gripper=gripper, key=key)
