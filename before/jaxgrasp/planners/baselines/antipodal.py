"""A Dex-Net-style antipodal grasp sampler (gqcnn's ``AntipodalDepthImageGraspSampler``).

Depth edges are pixels whose depth jumps by more than ``depth_jump_threshold`` one pixel
further along the depth gradient (the near, object side of a discontinuity; the analogue of
gqcnn's ``depth_grad_thresh``); the outward 2D normal is the depth gradient direction.
``K * M`` edge pixels are drawn without replacement (Gumbel top-k, explicit key); from each
one the sampler marches inwards (against the normal) for at most ``max_march_steps`` pixels to
the first other edge pixel; the pair is kept if both normals lie inside the friction cone of
half-angle ``atan(friction_coef)`` about the contact line (gqcnn's ``force_closure``, in the
image plane) and the 3D width is within the gripper's stroke. The approach is the optical axis
(top-down in the camera, like gqcnn's ``Grasp2D``); the grasp origin goes ``grasp_depth`` below
the deeper contact, limited so that the fingertips stay ``finger_clearance`` above the surface
seen just outside each contact. Score = ``params.antipodality_weight * (alpha - max(beta1,
beta2)) / alpha - params.width_weight * width / max_width`` (the antipodality margin). With a
segmentation, only edges on objects (id >= 1) are sampled.

On a point cloud the sampler casts a line from each sampled point along its inward normal and
takes the point with normal facing back that is nearest to the line; the approach is
``config.approach`` made perpendicular to the closing axis.

Gripper convention used for the checks: pads centred on the grasp origin along z, fingertips
``pad_height / 2`` beyond it (:func:`jaxgrasp.grippers.open_hand_box`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jaxtyping import Array

from jaxgrasp.geometry import grasp_frame, safe_norm, safe_normalize
from jaxgrasp.grippers import GripperGeometry
from jaxgrasp.perception.frames import result_in_output_frame
from jaxgrasp.perception.validate import depth_status
from jaxgrasp.planners import protocol
from jaxgrasp.planners.baselines.config import AntipodalConfig, AntipodalParams
from jaxgrasp.planners.baselines.prepare import (
    BIG,
    CloudInputs,
    DepthInputs,
    finish,
    gumbel_topk_indices,
    prepare_cloud,
    prepare_depth,
    topk_grasps,
)
from jaxgrasp.types import PlanResult, Reason

__all__ = ["depth_edges", "make_antipodal", "make_antipodal_cloud", "plan_cloud", "plan_depth"]


def _friction_cone(n1: Array, n2: Array, line: Array, alpha: float) -> tuple[Array, Array]:
    """Both contacts inside the friction cone of half-angle ``alpha`` (gqcnn's force_closure),
    and the margin ``(alpha - max angle) / alpha``, for unit normals and the unit line from
    contact 2 to contact 1."""
    beta1 = jnp.arccos(jnp.clip(jnp.sum(n1 * line, -1), -1.0 + 1e-6, 1.0 - 1e-6))
    beta2 = jnp.arccos(jnp.clip(-jnp.sum(n2 * line, -1), -1.0 + 1e-6, 1.0 - 1e-6))
    return (beta1 <= alpha) & (beta2 <= alpha), (alpha - jnp.maximum(beta1, beta2)) / alpha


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


def _sample_depth(params, depth, seg, fx, fy, cx, cy, pose, key, *, config: AntipodalConfig,
                  gripper: GripperGeometry):
    """Antipodal sampler on one depth image: (grasps ``[K]`` in the planning frame, info)."""
    h, w = depth.shape
    edge, normal, ok = depth_edges(depth, threshold=config.depth_jump_threshold,
                                   normal_window=config.normal_window)
    d = jnp.where(ok, depth, 0.0)
    if seg is not None:
        edge = edge & (seg >= 1)
    kk = config.num_candidates
    flat_idx, drawn = gumbel_topk_indices(key, edge.reshape(-1), kk)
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
    in_cone, margin = _friction_cone(n1, n2, line, config.cone_half_angle)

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
        return jnp.where(ok[ov, ou], d[ov, ou], BIG), ins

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
             & (z_c >= deeper + config.min_grasp_depth))
    score = (params.antipodality_weight * margin
             - params.width_weight * width / gripper.max_width)
    rot_w = pose[:3, :3]
    position = position_c @ rot_w.T + pose[None, :3, 3]
    rotation = jnp.einsum("ij,kjl->kil", rot_w, rotation_c)
    grasps, idx = topk_grasps(score, valid, position, rotation, width, config.num_grasps)
    contacts = jnp.stack([jnp.stack([v1, u1], -1), jnp.stack([v2, u2], -1)], -2)[idx]
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {"num_edges": jnp.sum(edge), "num_valid_candidates": jnp.sum(valid),
            "contact_pixels": contacts,
            # stage counts: edge pixels drawn as first contacts, an opposite edge found by
            # the inward march, the pair inside both friction cones, valid (width, depth)
            "num_candidates": count(drawn), "num_pairs": count(drawn & found),
            "num_in_cone": count(drawn & found & in_cone)}
    return grasps, info


def _sample_cloud(params, points, normals, valid, key, *, config: AntipodalConfig,
                  gripper: GripperGeometry):
    """Antipodal sampler on one cloud ``[N, 3]`` with outward normals: (grasps, bad, info)."""
    finite = jnp.all(jnp.isfinite(points), -1) & jnp.all(jnp.isfinite(normals), -1)
    bad = jnp.any(valid & ~finite)
    nrm_ok = jnp.sum(jnp.where(finite[:, None], normals, 0.0) ** 2, -1) > 0.5
    usable = valid & finite & nrm_ok
    pts = jnp.where(usable[:, None], points, 0.0)
    nrm = jnp.where(usable[:, None], safe_normalize(jnp.where(finite[:, None], normals, 0.0)),
                    0.0)
    kk = config.num_candidates
    idx1, drawn = gumbel_topk_indices(key, usable, kk)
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
    in_cone, margin = _friction_cone(n1, n2, line, config.cone_half_angle)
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
    grasps, idx = topk_grasps(score, ok, position, rotation, width, config.num_grasps)
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {"num_valid_candidates": jnp.sum(ok),
            "contact_indices": jnp.stack([idx1, idx2], -1)[idx],
            "num_candidates": count(drawn), "num_pairs": count(drawn & found),
            "num_in_cone": count(drawn & found & in_cone)}
    return grasps, bad, info


def plan_depth(params: AntipodalParams, inputs: DepthInputs, key, *,
               config: AntipodalConfig) -> PlanResult:
    """The antipodal sampler on ONE prepared depth map (no batch axes; pure, never raises).

    Returns:
      PlanResult with ``config.num_grasps`` grasps best first in the caller's frame (world
      with a camera pose, else camera); status and reason (BAD_INPUT with the
      :func:`~jaxgrasp.perception.validate.depth_status` reason; NO_GRASP_FOUND with
      NO_CANDIDATES when no first contact was drawn, else ALL_REJECTED); info (contact_pixels
      and the stage counts num_candidates, num_pairs, num_in_cone, num_valid_candidates,
      num_valid; support_plane_found).
    """
    cam = inputs.camera
    grasps, info = _sample_depth(params, inputs.depth, inputs.segmentation, cam.fx, cam.fy,
                                 cam.cx, cam.cy, cam.world_from_camera, key, config=config,
                                 gripper=inputs.gripper)
    bad, reason = depth_status(inputs.depth, cam)
    return result_in_output_frame(finish(grasps, bad, reason, info), inputs.frame)


def plan_cloud(params: AntipodalParams, inputs: CloudInputs, key, *,
               config: AntipodalConfig) -> PlanResult:
    """The antipodal sampler on ONE prepared cloud (no batch axes; pure, never raises).

    Returns:
      PlanResult in the cloud's frame; BAD_INPUT with NON_FINITE_DEPTH for a non-finite
      valid point; info (contact_indices and the stage counts as :func:`plan_depth`).
    """
    grasps, bad, info = _sample_cloud(params, inputs.points, inputs.normals, inputs.valid, key,
                                      config=config, gripper=inputs.gripper)
    return finish(grasps, bad, jnp.int32(Reason.NON_FINITE_DEPTH), info)


@functools.cache
def make_antipodal(config: AntipodalConfig) -> protocol.Planner:
    """The antipodal sampler on depth maps as a :class:`~jaxgrasp.planners.protocol.Planner`.

    ``prepare`` is :func:`~jaxgrasp.planners.baselines.prepare.prepare_depth` (host side),
    ``plan`` :func:`plan_depth`, ``init_params`` :meth:`AntipodalParams.default`. Cached on
    the config.
    """
    if not isinstance(config, AntipodalConfig):
        raise TypeError(f"config must be an AntipodalConfig, got {type(config).__name__}")
    return protocol.Planner(name="antipodal", init_params=AntipodalParams.default,
                            prepare=prepare_depth,
                            plan=functools.partial(plan_depth, config=config), config=config)


@functools.cache
def make_antipodal_cloud(config: AntipodalConfig) -> protocol.Planner:
    """The antipodal sampler on point clouds with outward normals (``prepare``:
    :func:`~jaxgrasp.planners.baselines.prepare.prepare_cloud`, ``plan``: :func:`plan_cloud`).
    """
    if not isinstance(config, AntipodalConfig):
        raise TypeError(f"config must be an AntipodalConfig, got {type(config).__name__}")
    return protocol.Planner(name="antipodal_cloud", init_params=AntipodalParams.default,
                            prepare=prepare_cloud,
                            plan=functools.partial(plan_cloud, config=config), config=config)
