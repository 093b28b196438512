"""The baselines' one host-side step (``prepare``) and the inputs it builds.

Both baselines plan on a :class:`DepthInputs` (depth maps) or a :class:`CloudInputs`
(point clouds). ``prepare`` validates once (clear errors naming the argument, the shared
rule of :mod:`jaxgrasp.perception.validate`), chooses the planning frame when the camera
pose is unknown (:func:`jaxgrasp.perception.frames.prepare_planning_frame`), and turns the
gripper into :class:`~jaxgrasp.grippers.GripperGeometry` arrays. Every leaf is broadcast to
the same leading batch axes, so :func:`jaxgrasp.planners.protocol.batched` maps ``plan``
over them (scenes, grippers, or both); nothing static is derived from the data, so a new
camera distance or a new parallel-jaw gripper never compiles again.

Helpers shared by the two planners' ``plan`` (one example each) live here too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Bool, Float, Int

from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.grippers import GripperGeometry, GripperKind, GripperSpec
from jaxgrasp.perception.frames import PlanningFrame, prepare_planning_frame
from jaxgrasp.perception.validate import check_depth_batch, plan_status
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import Camera, DepthBatch, Grasps, PlanResult, PointCloud, pytree_dataclass

__all__ = ["CloudInputs", "DepthInputs", "depth_inputs", "gripper_geometry", "prepare_cloud",
           "prepare_depth"]

BIG = 1e9


@pytree_dataclass
class DepthInputs:
    """Prepared depth maps: every leaf has the leading axes ``batch_shape``.

    Attributes:
      depth: ``[*b, H, W]`` float32 metres (0 or NaN = no reading).
      camera: intrinsics ``[*b]`` and the camera's pose in the planning frame
        ``[*b, 4, 4]`` (given, or estimated on the support plane); ``pose_known`` is True.
      segmentation: ``[*b, H, W]`` int32 or None (a different pytree: its own compile).
      gripper: the parallel-jaw hand's sizes ``[*b]``.
      frame: planning frame to the caller's frame ``[*b]``.
    """

    depth: Float[HostOrDeviceArray, "*b H W"]
    camera: Camera
    segmentation: Int[HostOrDeviceArray, "*b H W"] | None
    gripper: GripperGeometry
    frame: PlanningFrame

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(jnp.shape(self.depth)[:-2])


@pytree_dataclass
class CloudInputs:
    """Prepared point clouds: every leaf has the leading axes ``batch_shape``.

    Attributes:
      points, normals: ``[*b, N, 3]`` (normals: outward, unit; the PCA planner ignores them).
      valid: ``[*b, N]``.
      table_normal: unit up normal n of the table ``[*b, 3]`` (PCA planner).
      table_height: plane offset h, ``n . p = h`` on the table, ``[*b]`` (PCA planner).
      extent_padding: added to the measured extent (m) ``[*b]`` (PCA planner).
      gripper: the parallel-jaw hand's sizes ``[*b]``.
    """

    points: Float[HostOrDeviceArray, "*b N 3"]
    normals: Float[HostOrDeviceArray, "*b N 3"]
    valid: Bool[HostOrDeviceArray, "*b N"]
    table_normal: Float[HostOrDeviceArray, "*b 3"]
    table_height: Float[HostOrDeviceArray, "*b"]
    extent_padding: Float[HostOrDeviceArray, "*b"]
    gripper: GripperGeometry

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(jnp.shape(self.valid)[:-1])


def gripper_geometry(gripper: Any) -> GripperGeometry:
    """A parallel-jaw GripperSpec (or a list of them, or a GripperGeometry) as arrays."""
    return jax.device_put(_host_geometry(gripper))


def _host_geometry(gripper: Any) -> GripperGeometry:
    """:func:`gripper_geometry` with float32 NumPy leaves (the cached per-spec host arrays;
    a GripperGeometry given is read back to the host)."""
    if isinstance(gripper, GripperGeometry):
        return jax.tree.map(lambda x: np.asarray(x, np.float32), gripper)
    specs = list(gripper) if isinstance(gripper, Sequence) else [gripper]
    for spec in specs:
        if not isinstance(spec, GripperSpec):
            raise TypeError(f"gripper must be a GripperSpec (or a list of them), got "
                            f"{type(spec).__name__}")
        if spec.kind != GripperKind.PARALLEL_JAW:
            raise ValueError(f"gripper: the baseline planners need a parallel-jaw gripper, got "
                             f"{spec.kind.value!r}")
    if not specs:
        raise ValueError("gripper: an empty list of grippers")
    hosts = [GripperGeometry.host_arrays(spec) for spec in specs]
    if isinstance(gripper, Sequence):
        return GripperGeometry(**{k: np.stack([h[k] for h in hosts]) for k in hosts[0]})
    return GripperGeometry(**hosts[0])


def _broadcast(tree: Any, leaf_rank: Any, batch_shape: tuple[int, ...]) -> Any:
    """Broadcasts every leaf of ``tree`` to ``batch_shape`` + its trailing ``leaf_rank`` axes
    (NumPy leaves with NumPy, on the host; device leaves with jax.numpy)."""
    def one(x, rank):
        if isinstance(x, jax.Array):
            return jnp.broadcast_to(x, (*batch_shape, *x.shape[x.ndim - rank:]))
        x = np.asarray(x)
        return np.broadcast_to(x, (*batch_shape, *x.shape[x.ndim - rank:]))
    return jax.tree.map(one, tree, leaf_rank)


def _geometry_batch(geometry: GripperGeometry) -> tuple[int, ...]:
    return tuple(jnp.shape(geometry.max_width))


def _ranks(tree: Any, **trailing: int) -> Any:
    """``tree`` with each leaf replaced by its trailing rank: 0, or ``trailing[field name]``."""
    return jax.tree_util.tree_map_with_path(
        lambda path, _: trailing.get(getattr(path[-1], "name", None), 0), tree)


def _geometry_ranks(geometry: GripperGeometry) -> GripperGeometry:
    return _ranks(geometry, palm_size=1)


def prepare_depth(batch: DepthBatch, *, gripper: Any) -> DepthInputs:
    """Host side, un-jitted (the protocol's ``prepare``): checks and builds :class:`DepthInputs`.

    Args:
      batch: depth ``[*batch, H, W]`` metres with camera (batch shape ``()`` or ``*batch``)
        and optional integer segmentation of the depth's shape.
      gripper: a parallel-jaw :class:`GripperSpec`, a list of them (a gripper axis ``[G]``)
        or a :class:`GripperGeometry`; its batch shape broadcasts with the depth's.
    Returns:
      :class:`DepthInputs` with batch shape ``broadcast(*batch, gripper batch)``.
    Raises:
      TypeError / ValueError naming the bad argument (``batch.depth``, ``batch.camera``,
      ``batch.segmentation``, ``gripper``).
    """
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    # a device batch stays on its device (checked there); anything else becomes NumPy
    depth = batch.depth if isinstance(batch.depth, jax.Array) else np.asarray(batch.depth)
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
    return depth_inputs(batch, gripper=gripper)


def depth_inputs(batch: DepthBatch, *, gripper: Any) -> DepthInputs:
    """:class:`DepthInputs` of a DepthBatch WITHOUT the value checks of :func:`prepare_depth`.

    For callers that validated already and for tests of the traced path (bad depth then
    gives a status inside ``plan`` instead of an error here). Host side.
    """
    # Every leaf is built on the host (NumPy; a float32 device depth is kept as it is) and
    # the pytree goes to the device in one transfer: no eager device operation per leaf.
    if isinstance(batch.depth, jax.Array) and batch.depth.dtype == jnp.float32:
        depth = batch.depth
    else:
        depth = np.asarray(batch.depth, np.float32)
    geometry = _host_geometry(gripper)
    try:
        batch_shape = tuple(np.broadcast_shapes(depth.shape[:-2], _geometry_batch(geometry)))
    except ValueError:
        raise ValueError(f"gripper: batch shape {_geometry_batch(geometry)} does not broadcast "
                         f"with the depth's {depth.shape[:-2]}") from None
    camera, frame = prepare_planning_frame(batch.replace(depth=depth))
    f32 = lambda v: v if isinstance(v, jax.Array) else np.asarray(v, np.float32)
    camera = Camera(fx=f32(camera.fx), fy=f32(camera.fy), cx=f32(camera.cx), cy=f32(camera.cy),
                    world_from_camera=f32(camera.world_from_camera), height=camera.height,
                    width=camera.width, pose_known=True)
    camera = _broadcast(camera, _ranks(camera, world_from_camera=2), batch_shape)
    frame = _broadcast(frame, _ranks(frame, output_from_planning=2, planning_from_camera=2,
                                     normal=1), batch_shape)
    seg = batch.segmentation
    image_shape = (*batch_shape, *depth.shape[-2:])
    return jax.device_put(DepthInputs(
        depth=_broadcast(depth, 2, batch_shape),
        camera=camera,
        segmentation=None if seg is None else np.broadcast_to(
            np.asarray(seg, np.int32), image_shape),
        gripper=_broadcast(geometry, _geometry_ranks(geometry), batch_shape),
        frame=frame))


def prepare_cloud(cloud: PointCloud, *, gripper: Any, table_height: Any = 0.0,
                  table_normal: Any = (0.0, 0.0, 1.0), extent_padding: Any = 0.0
                  ) -> CloudInputs:
    """Host side, un-jitted: checks a :class:`PointCloud` and builds :class:`CloudInputs`.

    Args:
      cloud: points ``[*batch, N, 3]``, normals, valid ``[*batch, N]``.
      gripper: as :func:`prepare_depth`.
      table_height, table_normal, extent_padding: the PCA planner's table plane and extent
        padding (:class:`CloudInputs`), scalars / ``[3]`` or per example.
    """
    if not isinstance(cloud, PointCloud):
        raise TypeError(f"cloud must be a PointCloud, got {type(cloud).__name__}")
    points = jnp.asarray(cloud.points, jnp.float32)
    valid = jnp.asarray(cloud.valid, bool)
    if points.ndim < 2 or points.shape[-1] != 3 or valid.shape != points.shape[:-1]:
        raise ValueError(f"cloud: points must be [*batch, N, 3] with valid [*batch, N], got "
                         f"{points.shape} and {valid.shape}")
    normals = jnp.asarray(cloud.normals, jnp.float32)
    if normals.shape != points.shape:
        raise ValueError(f"cloud.normals must have the points' shape {points.shape}, got "
                         f"{normals.shape}")
    geometry = gripper_geometry(gripper)
    try:
        batch_shape = tuple(np.broadcast_shapes(valid.shape[:-1], _geometry_batch(geometry),
                                                np.shape(table_height),
                                                np.shape(table_normal)[:-1],
                                                np.shape(extent_padding)))
    except ValueError:
        raise ValueError("gripper / table_height / table_normal / extent_padding: batch shapes "
                         f"do not broadcast with the cloud's {valid.shape[:-1]}") from None
    n = points.shape[-2]
    return CloudInputs(
        points=jnp.broadcast_to(points, (*batch_shape, n, 3)),
        normals=jnp.broadcast_to(normals, (*batch_shape, n, 3)),
        valid=jnp.broadcast_to(valid, (*batch_shape, n)),
        table_normal=jnp.broadcast_to(jnp.asarray(table_normal, jnp.float32), (*batch_shape, 3)),
        table_height=jnp.broadcast_to(jnp.asarray(table_height, jnp.float32), batch_shape),
        extent_padding=jnp.broadcast_to(jnp.asarray(extent_padding, jnp.float32), batch_shape),
        gripper=_broadcast(geometry, _geometry_ranks(geometry), batch_shape))


# ---------------------------------------------------------------------------------------------
# Shared by both planners' plan (one example)


def topk_grasps(score, valid, position, rotation, width, k):
    """Keeps the K best valid candidates (invalid ones get -inf and sink)."""
    score = jnp.where(valid, score, -jnp.inf)
    top, idx = jax.lax.top_k(score, k)
    grasps = Grasps(position=position[idx], quaternion=matrix_to_quat(rotation[idx]),
                    width=width[idx], score=top, valid=valid[idx])
    return grasps.sanitized(), idx


def gumbel_topk_indices(key, mask, k):
    """k distinct indices drawn uniformly among True entries of ``mask`` (and their ok flag)."""
    n = mask.shape[0]
    noise = jax.random.gumbel(key, mask.shape)
    logits = jnp.where(mask, noise, -jnp.inf)
    if k > n:  # fewer entries than draws: pad with impossible ones
        logits = jnp.concatenate([logits, jnp.full((k - n,), -jnp.inf, logits.dtype)])
    top, idx = jax.lax.top_k(logits, k)
    return jnp.minimum(idx, n - 1), jnp.isfinite(top)


def finish(grasps: Grasps, bad, bad_reason, info: dict) -> PlanResult:
    """PlanResult of one example: bad input blanks every grasp; status, reason, num_valid.

    NO_CANDIDATES when ``info["num_candidates"]`` is 0 (:func:`plan_status`).
    """
    grasps = grasps.replace(valid=grasps.valid & ~bad)
    info = dict(info)
    info["num_valid"] = jnp.sum(grasps.valid).astype(jnp.int32)
    status, reason = plan_status(bad, bad_reason, info["num_candidates"], jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)

