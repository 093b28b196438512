"""Planning frames for depth maps without a camera pose.

Most users have intrinsics but no camera pose. Then the depth planners must not take the
camera frame for the world (its +z is the optical axis, so "from above" would mean "from the
camera's far side"). Instead:

1. :func:`estimate_support_frame` finds the support plane in the depth map (the one RANSAC,
   :func:`jaxgrasp.perception.plane.fit_plane`, on a strided subsample of the deprojected
   pixels, camera frame; found when at least 20 % of the pixels lie on it and at most 30 %
   beyond it) and builds a gravity-aligned planning frame on it:

   - +z: the plane normal, pointing to the camera's side of the plane (up);
   - origin: the centroid of the plane's inliers, projected onto the plane;
   - +x: the camera's +x axis (image right) projected onto the plane, or the camera's +y
     axis (image down) projected when +x is within 0.06 rad of the normal;
   - +y = z x x.

   The planning frame plays the world: ``world_from_camera`` is the camera's pose in it.
2. The planner runs with that pose (as if it had been given).
3. :func:`result_in_camera_frame` re-expresses the grasps in the camera frame (the frame the
   caller gave); where no plane was found the status is ``BAD_INPUT`` with
   ``Reason.NO_SUPPORT_PLANE`` and no grasp is valid.

Each depth planner runs step 1 in its ``prepare`` (host side, once) and step 3 at the end of
its pure ``plan``; :class:`PlanningFrame` (:func:`prepare_planning_frame`,
:func:`result_in_output_frame`) packages the two for a planner's inputs. With a pose
(``camera.pose_known``) grasps come back in the world frame.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxgrasp.geometry import deproject, matrix_to_quat, quat_multiply, safe_normalize
from jaxgrasp.perception.plane import Plane, fit_plane
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import Camera, DepthBatch, Grasps, PlanResult, Reason, Status, pytree_dataclass

__all__ = [
    "PlanningFrame",
    "SupportFrame",
    "estimate_support_frame",
    "invert_pose",
    "planning_frame_of_pose",
    "prepare_planning_frame",
    "result_in_camera_frame",
    "result_in_output_frame",
    "support_planning_frame",
    "transform_grasps",
]

# fold_in tag that derives the plane-fit key from the planner's key (the planner keeps its key)
_FRAME_KEY_TAG = 0x5F2A
# bad-input reasons about the depth or camera themselves, kept over NO_SUPPORT_PLANE
_INPUT_REASONS = (Reason.EMPTY_DEPTH, Reason.NON_FINITE_DEPTH, Reason.NEGATIVE_DEPTH,
                  Reason.DEPTH_NOT_METRES, Reason.BAD_CAMERA)
MAX_PLANE_POINTS = 16384  # the RANSAC works on a strided subsample of at most about this many


@pytree_dataclass
class SupportFrame:
    """A planning frame estimated from a depth map.

    Attributes:
      world_from_camera: the camera's pose in the planning frame, ``[*batch, 4, 4]``
        (identity where no plane was found).
      plane: the support plane in the camera frame (``normal`` towards the camera),
        ``found`` ``[*batch]``.
    """

    world_from_camera: Float[Array, "*batch 4 4"]
    plane: Plane


def invert_pose(pose: Float[Array, "*b 4 4"]) -> Float[Array, "*b 4 4"]:
    """Inverse of rigid homogeneous poses ``[*b, 4, 4]``."""
    rot_t = jnp.swapaxes(pose[..., :3, :3], -1, -2)
    trans = -jnp.einsum("...ij,...j->...i", rot_t, pose[..., :3, 3])
    top = jnp.concatenate([rot_t, trans[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], pose.dtype), (*pose.shape[:-2], 1, 4))
    return jnp.concatenate([top, bottom], -2)


def _frame_on_plane(normal, offset, inlier_centroid):
    """Camera-from-planning pose of the frame described in the module docstring."""
    origin = inlier_centroid - (jnp.dot(normal, inlier_centroid) - offset) * normal
    ex = jnp.array([1.0, 0.0, 0.0], normal.dtype)
    ey = jnp.array([0.0, 1.0, 0.0], normal.dtype)
    x_from_ex = ex - jnp.dot(ex, normal) * normal
    x_from_ey = ey - jnp.dot(ey, normal) * normal
    use_ex = jnp.sum(x_from_ex * x_from_ex) > 3.6e-3  # |sin| > 0.06
    x = safe_normalize(jnp.where(use_ex, x_from_ex, x_from_ey))
    y = jnp.cross(normal, x)
    rot = jnp.stack([x, y, normal], -1)
    top = jnp.concatenate([rot, origin[:, None]], -1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]], normal.dtype)], 0)


def _stride(height: int, width: int) -> int:
    """Pixel stride of the RANSAC subsample (static)."""
    return max(1, int(np.ceil(np.sqrt(height * width / MAX_PLANE_POINTS))))


@functools.partial(jax.jit, static_argnames=("num_iterations", "inlier_threshold",
                                              "min_inlier_fraction", "max_below_fraction"))
def estimate_support_frame(
    key: Array,
    depth: Float[Array, "*batch H W"],
    camera: Camera,
    *,
    num_iterations: int = 128,
    inlier_threshold: float = 0.01,
    min_inlier_fraction: float = 0.2,
    max_below_fraction: float = 0.3,
) -> SupportFrame:
    """The support plane of each depth map and the planning frame built on it.

    Args:
      key: PRNG key (split over the batch).
      depth: ``[*batch, H, W]`` metres, 0 or NaN = no reading.
      camera: intrinsics with batch shape ``()`` or ``*batch`` (the pose is ignored).
      num_iterations: RANSAC hypotheses (static).
      inlier_threshold: inlier distance from the plane, metres (static).
      min_inlier_fraction: a plane is found when at least this fraction of the sampled
        valid pixels lie on it (static)...
      max_below_fraction: ...and at most this fraction lie beyond it (farther than
        ``inlier_threshold`` on the side away from the camera; static).
    Returns:
      :class:`SupportFrame` with batch shape ``*batch``.
    """
    batch_shape = depth.shape[:-2]
    height, width = depth.shape[-2:]
    stride = _stride(height, width)
    dtype = jnp.float32
    depth = jnp.asarray(depth, dtype)
    flat = depth.reshape(-1, height, width)
    n = flat.shape[0]

    def intrinsic(name):
        return jnp.broadcast_to(jnp.asarray(getattr(camera, name), dtype), batch_shape).reshape(n)

    fx, fy, cx, cy = (intrinsic(k) for k in ("fx", "fy", "cx", "cy"))
    keys = jax.random.split(key, n)

    def single(k, d, fx, fy, cx, cy):
        cam = Camera(fx=fx, fy=fy, cx=cx, cy=cy, world_from_camera=jnp.eye(4, dtype=dtype),
                     height=height, width=width, pose_known=False)
        points = deproject(d, cam)[::stride, ::stride].reshape(-1, 3)
        dd = d[::stride, ::stride].reshape(-1)
        valid = jnp.isfinite(dd) & (dd > 0) & jnp.all(jnp.isfinite(points), -1)
        plane, inliers = fit_plane(k, points, valid, num_iterations=num_iterations,
                                   inlier_threshold=inlier_threshold,
                                   viewpoint=jnp.zeros(3, dtype),
                                   min_inlier_fraction=min_inlier_fraction, min_inliers=16)
        # a support plane carries the scene: few points lie beyond it (a curved surface's best
        # plane, such as a sphere's cap, has most of the rest behind it)
        below = valid & (points @ plane.normal - plane.offset < -inlier_threshold)
        below_fraction = jnp.sum(below) / jnp.maximum(jnp.sum(valid), 1).astype(dtype)
        plane = plane.replace(found=plane.found & (below_fraction <= max_below_fraction))
        w = inliers.astype(dtype)
        centroid = jnp.sum(jnp.where(inliers[:, None], points, 0.0), 0) / jnp.maximum(
            jnp.sum(w), 1.0)
        camera_from_planning = _frame_on_plane(plane.normal, plane.offset, centroid)
        pose = invert_pose(camera_from_planning)
        ok = plane.found & jnp.all(jnp.isfinite(pose))
        pose = jnp.where(ok, pose, jnp.eye(4, dtype=dtype))
        return pose, plane.replace(found=ok)

    pose, plane = jax.vmap(single)(keys, flat, fx, fy, cx, cy)
    unflat = lambda x: x.reshape(*batch_shape, *x.shape[1:])
    return SupportFrame(world_from_camera=unflat(pose), plane=jax.tree.map(unflat, plane))


def transform_grasps(grasps: Grasps, pose: Float[Array, "*batch 4 4"]) -> Grasps:
    """Re-expresses grasps ``[*batch, K]`` through ``pose`` (new frame from the old one)."""
    rot = pose[..., :3, :3]
    position = (jnp.einsum("...ij,...kj->...ki", rot, grasps.position)
                + pose[..., None, :3, 3])
    rot_quat = jnp.broadcast_to(matrix_to_quat(rot)[..., None, :], grasps.quaternion.shape)
    return grasps.replace(position=position, quaternion=quat_multiply(rot_quat,
                                                                      grasps.quaternion))


@jax.jit
def result_in_camera_frame(result: PlanResult, frame: SupportFrame) -> PlanResult:
    """A planning-frame PlanResult in the camera frame (:func:`result_in_output_frame` of the
    :class:`PlanningFrame` of ``frame``); BAD_INPUT where no plane was found."""
    return result_in_output_frame(result, PlanningFrame.from_support(frame))


def _checkable(batch: Any) -> bool:
    """Whether ``batch`` is a DepthBatch whose depth can be deprojected with its camera."""
    if not isinstance(batch, DepthBatch) or not isinstance(batch.camera, Camera):
        return False
    depth = batch.depth
    return (hasattr(depth, "shape") and len(depth.shape) >= 2 and depth.size > 0
            and jnp.issubdtype(depth.dtype, jnp.floating)
            and tuple(depth.shape[-2:]) == (batch.camera.height, batch.camera.width))


@pytree_dataclass
class PlanningFrame:
    """How a planner's grasps get from its planning frame to the frame the caller gave.

    Made by :func:`prepare_planning_frame` (host side) and carried in a planner's prepared
    inputs; :func:`result_in_output_frame` applies it inside ``plan`` (pure).

    Attributes:
      output_from_planning: ``[*batch, 4, 4]``; identity with a known camera pose (grasps in
        the world frame), the camera from the estimated planning frame without one.
      found: ``[*batch]`` bool; False where no support plane was found (the planner's answer
        becomes BAD_INPUT with NO_SUPPORT_PLANE, unless the depth itself was bad).
      planning_from_camera: ``[*batch, 4, 4]``, the camera pose the planner used (the given
        one, or the estimated one in the planning frame).
      plane: the support plane in the camera frame (zero normal with a known pose: not
        looked for).
    """

    output_from_planning: Float[HostOrDeviceArray, "*batch 4 4"]
    found: Bool[HostOrDeviceArray, "*batch"]
    planning_from_camera: Float[HostOrDeviceArray, "*batch 4 4"]
    plane: Plane

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.found)

    @classmethod
    def from_support(cls, frame: SupportFrame) -> PlanningFrame:
        """The frame of an estimated support plane: camera frame out."""
        return cls(output_from_planning=invert_pose(frame.world_from_camera),
                   found=frame.plane.found, planning_from_camera=frame.world_from_camera,
                   plane=frame.plane)

    @classmethod
    def identity(cls, world_from_camera: Float[Array, "*batch 4 4"]) -> PlanningFrame:
        """The frame of a known camera pose: world frame out, no plane looked for."""
        shape = jnp.shape(world_from_camera)[:-2]
        zeros = jnp.zeros(shape, jnp.float32)
        return cls(output_from_planning=jnp.broadcast_to(jnp.eye(4, dtype=jnp.float32),
                                                         (*shape, 4, 4)),
                   found=jnp.ones(shape, bool),
                   planning_from_camera=jnp.asarray(world_from_camera, jnp.float32),
                   plane=Plane(normal=jnp.zeros((*shape, 3), jnp.float32), offset=zeros,
                               inlier_fraction=zeros, found=jnp.ones(shape, bool)))


def planning_frame_of_pose(world_from_camera: Any, *, device: bool = True) -> PlanningFrame:
    """:meth:`PlanningFrame.identity` of a known pose ``[*batch, 4, 4]`` built in NumPy on
    the host and put on the device in one transfer (host side, for ``prepare``); with
    ``device=False`` the NumPy frame itself (for a caller that transfers its inputs at
    once)."""
    pose = np.asarray(world_from_camera, np.float32)
    shape = pose.shape[:-2]
    zeros = np.zeros(shape, np.float32)
    frame = PlanningFrame(
        output_from_planning=np.broadcast_to(np.eye(4, dtype=np.float32), (*shape, 4, 4)),
        found=np.ones(shape, bool), planning_from_camera=pose,
        plane=Plane(normal=np.zeros((*shape, 3), np.float32), offset=zeros,
                    inlier_fraction=zeros, found=np.ones(shape, bool)))
    return jax.device_put(frame) if device else frame


@jax.jit
def support_planning_frame(key: Array, depth: Array, camera: Camera
                           ) -> tuple[Array, PlanningFrame]:
    """:func:`estimate_support_frame` and its :class:`PlanningFrame` in one jitted call:
    (``world_from_camera`` ``[*batch, 4, 4]``, the frame)."""
    frame = estimate_support_frame(key, depth, camera)
    return frame.world_from_camera, PlanningFrame.from_support(frame)


def prepare_planning_frame(batch: DepthBatch) -> tuple[Camera, PlanningFrame]:
    """The camera to plan with and the :class:`PlanningFrame`; host side, for ``prepare``.

    With ``batch.camera.pose_known`` the camera is returned as given and the frame is the
    identity. Without, :func:`estimate_support_frame` runs once here (a fixed key,
    ``jax.random.key(_FRAME_KEY_TAG)``: ``prepare`` takes no key, and the same depth gives the
    same frame), the camera gets the estimated pose (``pose_known=True``) and the frame
    takes the grasps back to the camera frame. With a pose the frame's leaves are NumPy
    arrays (the caller puts its inputs on the device in one transfer); without, they are
    the device arrays of the one jitted call. Either way the returned camera has
    ``pose_known=True``, so the two cases share one compiled planner.
    """
    camera = batch.camera
    batch_shape = tuple(np.shape(batch.depth)[:-2])
    if camera.pose_known:
        pose = np.broadcast_to(np.asarray(camera.world_from_camera, np.float32),
                               (*batch_shape, 4, 4))
        return camera, planning_frame_of_pose(pose, device=False)
    pose, frame = support_planning_frame(_frame_key(), batch.depth, camera)
    return camera.replace(world_from_camera=pose, pose_known=True), frame


@functools.cache
def _frame_key() -> Array:
    """``jax.random.key(_FRAME_KEY_TAG)``, made once (a key is immutable)."""
    return jax.random.key(_FRAME_KEY_TAG)


def result_in_output_frame(result: PlanResult, frame: PlanningFrame) -> PlanResult:
    """A planning-frame PlanResult in the caller's frame (pure; any batch shape, ``()`` too).

    Grasps go through ``frame.output_from_planning``; where ``frame.found`` is False no grasp
    is valid and the status is BAD_INPUT with NO_SUPPORT_PLANE, unless the planner already
    reported a problem with the depth or the camera (EMPTY_DEPTH, NON_FINITE_DEPTH,
    NEGATIVE_DEPTH, DEPTH_NOT_METRES, BAD_CAMERA), which is kept.

    ``info`` gains ``world_from_camera`` (the pose used: planning frame from camera),
    ``support_plane_found``, ``support_plane_normal`` and ``support_plane_offset`` (camera
    frame) and ``support_plane_inlier_fraction``; the planner's own ``info`` arrays stay in
    the planning frame.
    """
    status = jnp.asarray(result.status, jnp.int32)
    found = jnp.broadcast_to(frame.found, status.shape)
    reason = (jnp.zeros_like(status) if result.reason is None
              else jnp.asarray(result.reason, jnp.int32))
    depth_problem = (status == Status.BAD_INPUT) & jnp.isin(reason, jnp.asarray(
        [int(r) for r in _INPUT_REASONS], jnp.int32))
    no_plane = ~found & ~depth_problem
    grasps = transform_grasps(result.grasps, frame.output_from_planning)
    grasps = grasps.replace(valid=grasps.valid & found[..., None],
                            score=jnp.where(found[..., None], grasps.score, -jnp.inf))
    info = dict(result.info or {})
    info.update(world_from_camera=frame.planning_from_camera, support_plane_found=found,
                support_plane_normal=frame.plane.normal, support_plane_offset=frame.plane.offset,
                support_plane_inlier_fraction=frame.plane.inlier_fraction)
    if "num_valid" in info:
        info["num_valid"] = jnp.sum(grasps.valid, -1).astype(jnp.int32)
    return result.replace(
        grasps=grasps.sanitized(),
        status=jnp.where(no_plane, jnp.int32(Status.BAD_INPUT), status),
        reason=jnp.where(no_plane, jnp.int32(Reason.NO_SUPPORT_PLANE), reason),
        info=info,
    )
