"""Seed 004's PCA planner (Herzog et al. 2014, Sec. 4, Table 1 g).

"We perform a principle component analysis on the object point cloud and pick the axis with
the largest principle component. We place the desired gripper pose such that it encloses this
axis at its center. We generate 32 grasps by rotating the grasp pose around the axis. Poses
for which fingers are not colliding with the table are ranked higher." Reconstruction of the
details the text leaves open:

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
- table collision: the open hand's bounding box (:func:`jaxgrasp.grippers.open_hand_box`,
  fingers opened to ``width + width_margin``) against the table plane. score = 1 (box clear
  of the table) or 0, plus ``params.top_down_weight * (z_i . -n)``, a tie-breaker (< 1) that
  prefers approaching from above among equally clear poses (the seed does not rank within the
  two groups); colliding poses stay valid but rank lower (the seed's wording), unless
  ``reject_table_collisions``.

Table plane (depth maps): without a segmentation the table is the dominant plane found by the
one RANSAC (:func:`jaxgrasp.perception.plane.fit_plane`, explicit key, one least-squares
refit); object points are those more than ``above_table`` above it. With a segmentation the
table points (id 0) are fitted by least squares (without table pixels: the plane facing the
camera through the farthest point) and the object is ``config.object_id`` (default: the id
with the most pixels).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxgrasp.geometry import deproject, safe_normalize
from jaxgrasp.grippers import GripperGeometry, box_corners, open_hand_box
from jaxgrasp.perception.frames import result_in_output_frame
from jaxgrasp.perception.plane import fit_plane, least_squares_plane
from jaxgrasp.perception.validate import depth_status
from jaxgrasp.planners import protocol
from jaxgrasp.planners.baselines.config import PCAConfig, PCAParams
from jaxgrasp.planners.baselines.prepare import (
    BIG,
    CloudInputs,
    DepthInputs,
    finish,
    prepare_cloud,
    prepare_depth,
    topk_grasps,
)
from jaxgrasp.types import PlanResult, Reason

__all__ = ["make_pca", "make_pca_cloud", "plan_cloud", "plan_depth"]


def _plan_points(params: PCAParams, points, valid, normal, height, padding, key, *,
                 config: PCAConfig, gripper: GripperGeometry):
    """The PCA planner on one cloud ``[N, 3]``: (grasps ``[K]``, bad, info)."""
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
        return (jnp.min(jnp.where(mask, proj_x, BIG)), jnp.max(jnp.where(mask, proj_x, -BIG)),
                jnp.min(jnp.where(mask, proj_z, BIG)), jnp.max(jnp.where(mask, proj_z, -BIG)))

    # lax.map over the R angles: one fused pass over the points each (a [N, R] broadcast is
    # ~10x slower under vmap on CPU, measured). A loop over a static count, not batching.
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
    corners = box_corners(*open_hand_box(gripper, open_width))  # [R, 8, 3]
    world = jnp.einsum("rij,rkj->rki", rotation, corners) + position[:, None, :]
    clearance = jnp.min(world @ normal, -1) - height
    clear = clearance >= 0
    score = clear.astype(pts.dtype) + params.top_down_weight * (approach @ down)
    enough = count >= config.min_points
    fits = (open_width <= gripper.max_width) & (width >= gripper.min_width) & enough
    ok = fits & ~bad
    if config.reject_table_collisions:
        ok = ok & clear
    grasps, idx = topk_grasps(score, ok, position, rotation, width, config.num_grasps)
    info = {"principal_axis": axis, "centroid": centroid, "num_points": count,
            "table_clearance": clearance[idx],
            # stage counts: approach rotations about the principal axis (none for a cloud of
            # fewer than min_points), those whose width fits the gripper, those kept
            "num_candidates": jnp.where(enough, r, 0).astype(jnp.int32),
            "num_width_ok": jnp.sum(fits).astype(jnp.int32),
            "num_feasible": jnp.sum(ok).astype(jnp.int32)}
    return grasps, bad, info


def plan_cloud(params: PCAParams, inputs: CloudInputs, key, *, config: PCAConfig) -> PlanResult:
    """The PCA planner on ONE prepared cloud (no batch axes; pure, never raises).

    Returns:
      PlanResult with ``config.num_grasps`` grasps best first in the cloud's frame; status
      and reason (BAD_INPUT with NON_FINITE_DEPTH for NaN valid points; NO_GRASP_FOUND with
      NO_CANDIDATES for fewer than ``min_points`` points, else ALL_REJECTED) and info
      (principal_axis, centroid, num_points, table_clearance and the stage counts
      num_candidates, num_width_ok, num_feasible, num_valid).
    """
    grasps, bad, info = _plan_points(params, inputs.points, inputs.valid, inputs.table_normal,
                                     inputs.table_height, inputs.extent_padding, key,
                                     config=config, gripper=inputs.gripper)
    return finish(grasps, bad, jnp.int32(Reason.NON_FINITE_DEPTH), info)


def _segment(points, valid, seg, cam_pose, key, *, config: PCAConfig):
    """Object mask ``[N]`` and table plane (normal, offset) of one deprojected depth map."""
    centroid = jnp.sum(jnp.where(valid[:, None], points, 0.0), 0) / jnp.maximum(
        jnp.sum(valid), 1)
    hint = cam_pose[:3, 3] - centroid
    if seg is None:
        plane, _ = fit_plane(key, points, valid, num_iterations=config.plane_iterations,
                             inlier_threshold=config.plane_inlier_threshold,
                             refine_iterations=1, up_hint=hint)
        height_above = points @ plane.normal - plane.offset
        return valid & (height_above > config.above_table), plane.normal, plane.offset
    table = valid & (seg == 0)
    normal_s, offset_s, _ = least_squares_plane(jnp.where(table[:, None], points, 0.0),
                                                table.astype(points.dtype))
    flip = jnp.dot(normal_s, hint) < 0
    normal_s = jnp.where(flip, -normal_s, normal_s)
    offset_s = jnp.where(flip, -offset_s, offset_s)
    # no table pixels: the plane facing the camera through the farthest point
    normal_f = -cam_pose[:3, 2]
    offset_f = jnp.min(jnp.where(valid, points @ normal_f, BIG))
    offset_f = jnp.where(jnp.any(valid), offset_f, 0.0)
    use_seg_plane = jnp.sum(table) >= 3
    normal = jnp.where(use_seg_plane, normal_s, normal_f)
    offset = jnp.where(use_seg_plane, offset_s, offset_f)
    if config.object_id is None:
        counts = jnp.bincount(jnp.where(valid & (seg >= 1), seg, 0), length=256)
        target = jnp.argmax(counts.at[0].set(0))
    else:
        target = config.object_id
    return valid & (seg == target), normal, offset


def plan_depth(params: PCAParams, inputs: DepthInputs, key, *, config: PCAConfig) -> PlanResult:
    """The PCA planner on ONE prepared depth map: deproject, segment, fit the table, plan.

    Pure, no batch axes, never raises. Grasps come back in the caller's frame (world with a
    camera pose, else camera; :func:`~jaxgrasp.perception.frames.result_in_output_frame`);
    status and reason as :func:`plan_cloud`, bad depth first
    (:func:`~jaxgrasp.perception.validate.depth_status`); info adds table_normal and
    table_offset (planning frame) and support_plane_found.
    """
    depth, camera = inputs.depth, inputs.camera
    h, w = depth.shape
    n = h * w
    points = deproject(depth, camera, world=True).reshape(n, 3)
    valid = (jnp.isfinite(depth) & (depth > 0)).reshape(n)
    seg = None if inputs.segmentation is None else inputs.segmentation.reshape(n)
    key_seg, key_plan = jax.random.split(key)
    obj, normal, offset = _segment(points, valid, seg, camera.world_from_camera, key_seg,
                                   config=config)
    # one pixel footprint at the object's mean depth pads the extent of the pixel centres
    depth_flat = jnp.where(valid, depth.reshape(n), 0.0)
    obj_depth = jnp.sum(jnp.where(obj, depth_flat, 0.0)) / jnp.maximum(jnp.sum(obj), 1)
    padding = obj_depth / (0.5 * (camera.fx + camera.fy))
    obj_points, obj_valid = points, obj
    if n > 4 * config.max_points:  # large images (a static shape): gather the object first
        m = config.max_points
        stride = jnp.maximum((jnp.sum(obj) + m - 1) // m, 1)
        keep = obj & ((jnp.cumsum(obj) - 1) % stride == 0)
        (idx,) = jnp.nonzero(keep, size=m, fill_value=0)
        obj_points, obj_valid = points[idx], jnp.arange(m) < jnp.sum(keep)
    grasps, bad, info = _plan_points(params, obj_points, obj_valid, normal, offset, padding,
                                     key_plan, config=config, gripper=inputs.gripper)
    depth_bad, depth_reason = depth_status(depth, camera)
    reason = jnp.where(depth_bad, depth_reason, jnp.int32(Reason.NON_FINITE_DEPTH))
    info["table_normal"] = normal
    info["table_offset"] = offset
    result = finish(grasps, bad | depth_bad, reason, info)
    return result_in_output_frame(result, inputs.frame)


@functools.cache
def make_pca(config: PCAConfig) -> protocol.Planner:
    """The PCA planner on depth maps as a :class:`~jaxgrasp.planners.protocol.Planner`.

    ``prepare`` is :func:`~jaxgrasp.planners.baselines.prepare.prepare_depth` (host side),
    ``plan`` :func:`plan_depth`, ``init_params`` :meth:`PCAParams.default`. Cached on the
    config: the same config gives the same value (and one compile in ``batched``).
    """
    if not isinstance(config, PCAConfig):
        raise TypeError(f"config must be a PCAConfig, got {type(config).__name__}")
    return protocol.Planner(name="pca", init_params=PCAParams.default, prepare=prepare_depth,
                            plan=functools.partial(plan_depth, config=config), config=config)


@functools.cache
def make_pca_cloud(config: PCAConfig) -> protocol.Planner:
    """The PCA planner on object point clouds (``prepare``:
    :func:`~jaxgrasp.planners.baselines.prepare.prepare_cloud`, ``plan``: :func:`plan_cloud`).
    """
    if not isinstance(config, PCAConfig):
        raise TypeError(f"config must be a PCAConfig, got {type(config).__name__}")
    return protocol.Planner(name="pca_cloud", init_params=PCAParams.default,
                            prepare=prepare_cloud,
                            plan=functools.partial(plan_cloud, config=config), config=config)
