"""From the image plane to 3D: contact pixels to grasps (the paper's planar grasps, lifted).

Image-plane frame: x = column * pixel_size, y = row * pixel_size, z = 0 on the part's top face
and +z into the image (for a top-down camera, the viewing direction: the approach). A grasp's
closing axis (+x of the grasp frame) runs from contact 1 (the sampled point) to contact 2.

For depth maps seen from above, :func:`camera_grasps` deprojects the two contact pixels at the
depth of the part's mid-height and places the grasp there in the (planning) world, approach
world -z. Every function here is pure and written for any leading axes.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from jaxgrasp.geometry import grasp_frame, matrix_to_quat, safe_norm
from jaxgrasp.types import Grasps, PlanResult

__all__ = ["camera_grasps", "grasps_from_contacts", "image_plane_grasps", "lift_to_3d"]


def grasps_from_contacts(p1, p2, approach, cost, valid) -> Grasps:
    """Grasps with origin midway between contacts, +x from p1 to p2, +z the approach."""
    quat = matrix_to_quat(grasp_frame(approach, p2 - p1))
    width = safe_norm(p2 - p1)
    score = jnp.where(jnp.isfinite(cost), -cost, -jnp.inf)
    grasps = Grasps(position=0.5 * (p1 + p2), quaternion=quat, width=width, score=score,
                    valid=valid & jnp.isfinite(cost))
    return grasps.sanitized()


def image_plane_grasps(contacts: Int[Array, "*k 2 2"], cost: Float[Array, "*k"], valid,
                       pixel_size: Float[Array, ""]) -> Grasps:
    """Grasps in the image-plane frame (x = col, y = row, metres; +z into the image)."""
    c = contacts.astype(jnp.float32) * jnp.asarray(pixel_size, jnp.float32)
    zeros = jnp.zeros(c.shape[:-2] + (1,), jnp.float32)
    p1 = jnp.concatenate([c[..., 0, ::-1], zeros], -1)  # (col, row, 0)
    p2 = jnp.concatenate([c[..., 1, ::-1], zeros], -1)
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], jnp.float32), p1.shape)
    return grasps_from_contacts(p1, p2, approach, cost, valid)


def camera_grasps(contacts: Int[Array, "K 2 2"], cost: Float[Array, " K"], valid, *,
                  fx, fy, cx, cy, world_from_camera: Float[Array, "4 4"],
                  mid_depth: Float[Array, ""]) -> Grasps:
    """Contact pixels of one image deprojected at ``mid_depth``: world grasps, approach -z."""
    contacts = contacts.astype(jnp.float32)
    u, v = contacts[..., 1], contacts[..., 0]
    xc = (u - cx) * mid_depth / fx
    yc = (v - cy) * mid_depth / fy
    pc = jnp.stack([xc, yc, jnp.broadcast_to(mid_depth, xc.shape)], -1)  # [K, 2, 3]
    pose = jnp.asarray(world_from_camera, jnp.float32)
    pw = pc @ pose[:3, :3].T + pose[None, None, :3, 3]
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, -1.0], jnp.float32), pw[..., 0, :].shape)
    return grasps_from_contacts(pw[..., 0, :], pw[..., 1, :], approach, cost, valid)


def lift_to_3d(result: PlanResult, *, pixel_size: float, origin: Any, thickness: float,
               table_height: float = 0.0, grasp_height: float | None = None) -> Grasps:
    """Top-down 3D grasps for a prismatic part of known thickness resting on the table.

    The image is assumed to be a top-down view aligned with the world: column -> +x,
    row -> -y (image up is world +y), so the image-plane frame's +z is world -z (the
    approach). ``origin`` is the world (x, y) of the centre of pixel (row 0, col 0).

    Args:
      result: the image planner's result, batch shape ``*batch``.
      pixel_size: metres per pixel.
      origin: ``[*batch, 2]`` (or ``[2]``) world (x, y) of pixel (0, 0).
      thickness: the part's thickness (its prism height), metres.
      table_height: z of the table top.
      grasp_height: height of the grasp origin above the table (default: thickness / 2).
    Returns:
      Grasps ``[*batch, K, ...]`` in the world: approach -z, closing axis in the table plane
      from contact 1 to contact 2, width = the opening at contact.
    """
    if result.info is None or "contacts" not in result.info:
        raise ValueError("result must come from the quadtree planner (info['contacts'] is "
                         "missing)")
    if not pixel_size > 0:
        raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
    if not thickness > 0:
        raise ValueError(f"thickness must be > 0, got {thickness!r}")
    origin = jnp.asarray(origin, jnp.float32)
    if origin.ndim < 1 or origin.shape[-1] != 2:
        raise ValueError(f"origin must have shape [*batch, 2], got {origin.shape}")
    height = thickness / 2 if grasp_height is None else grasp_height
    contacts = jnp.asarray(result.info["contacts"]).astype(jnp.float32)  # [*b, K, 2, 2]
    origin = origin[..., None, None, :]
    x = origin[..., 0] + contacts[..., 1] * pixel_size
    y = origin[..., 1] - contacts[..., 0] * pixel_size
    shape = jnp.broadcast_shapes(x.shape, y.shape)
    z = jnp.full(shape, table_height + height, jnp.float32)
    points = jnp.stack([jnp.broadcast_to(x, shape), jnp.broadcast_to(y, shape), z], -1)
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, -1.0], jnp.float32), points[..., 0, :].shape)
    return grasps_from_contacts(points[..., 0, :], points[..., 1, :], approach,
                                result.info["cost"], result.grasps.valid)
