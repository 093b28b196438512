"""Pytrees shared by every part of jaxgrasp.

Every type is a frozen dataclass registered with ``jax.tree_util.register_dataclass``:
array fields are pytree leaves, sizes and enums are static metadata (the MJX rule), so the
types pass through ``jit``, ``vmap`` and ``lax.scan``. Every type accepts any number of
leading batch axes (``*batch``); shapes are given as jaxtyping annotations.

Grasp frame (the one convention for all planners and the simulator): origin midway between
the fingertip contact points; +z is the approach direction (palm towards the object); +x is
the closing axis (finger 1 to finger 2); +y = z x x. ``width`` is the opening at contact.

Camera frame: OpenCV convention, +x right, +y down, +z along the optical axis; a pixel
(row v, column u) with depth d deprojects to ((u - cx) d / fx, (v - cy) d / fy, d).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any, TypeVar

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Bool, Float, Int

# Fields hold jax arrays inside transformations and NumPy arrays on the host: both are valid
# leaves (the jaxtyping annotations below are checked at runtime under pytest).
Array = jax.Array | np.ndarray

__all__ = [
    "Camera",
    "DepthBatch",
    "Failure",
    "Grasps",
    "Outcomes",
    "PlanResult",
    "PointCloud",
    "Reason",
    "Status",
    "check_pose",
    "pytree_dataclass",
    "static_field",
]

T = TypeVar("T")


def static_field(**kwargs: Any) -> Any:
    """A dataclass field that is static pytree metadata (hashable, not traced)."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree_dataclass(cls: type[T]) -> type[T]:
    """Freeze ``cls`` as a dataclass and register it as a pytree.

    Fields created with :func:`static_field` are metadata, every other field is a leaf.
    Adds ``replace(**changes)`` like MJX types.
    """
    cls = dataclasses.dataclass(frozen=True, eq=False)(cls)
    fields = dataclasses.fields(cls)
    meta = tuple(f.name for f in fields if f.metadata.get("static", False))
    data = tuple(f.name for f in fields if not f.metadata.get("static", False))
    keys = tuple(jax.tree_util.GetAttrKey(name) for name in data)

    def flatten_with_keys(obj):
        return (tuple(zip(keys, (getattr(obj, n) for n in data))),
                tuple(getattr(obj, n) for n in meta))

    def flatten(obj):
        return tuple(getattr(obj, n) for n in data), tuple(getattr(obj, n) for n in meta)

    def unflatten(static, leaves):
        # Not through __init__: transformations rebuild the type with leaves that are not
        # arrays (tracers' avals, None, vmap axes), which the runtime type checks of the test
        # suite (jaxtyping, tests/conftest.py) would reject. Constructing one checks its fields.
        obj = object.__new__(cls)
        for name, value in zip(data, leaves):
            object.__setattr__(obj, name, value)
        for name, value in zip(meta, static):
            object.__setattr__(obj, name, value)
        return obj

    jax.tree_util.register_pytree_with_keys(cls, flatten_with_keys, unflatten, flatten)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    cls.replace = replace
    return cls


class Status(enum.IntEnum):
    """Planner status codes (a planner inside jit returns one, it never raises)."""

    OK = 0
    NO_GRASP_FOUND = 1
    BAD_INPUT = 2


class Reason(enum.IntEnum):
    """Why a planner returned its status: one code per scene, NONE with ``Status.OK``.

    Codes below 100 go with ``Status.BAD_INPUT``, codes from 100 with
    ``Status.NO_GRASP_FOUND``. Every planner uses the same code for the same bad input;
    the per-stage candidate counts behind a ``NO_GRASP_FOUND`` are in ``PlanResult.info``.
    """

    NONE = 0
    # bad_input
    EMPTY_DEPTH = 1  # no pixel with a reading (all zero or NaN)
    NON_FINITE_DEPTH = 2  # +-inf in the depth map
    NEGATIVE_DEPTH = 3  # a reading below zero
    DEPTH_NOT_METRES = 4  # readings far beyond any tabletop range: millimetres stored as float?
    BAD_CAMERA = 5  # non-finite or non-positive intrinsics, or a pose that is not rigid
    NO_SUPPORT_PLANE = 6  # no pose given and no support plane found in the depth map
    BAD_IMAGE = 7  # a binary image with no object, or of the wrong kind
    BAD_SURFACES = 8  # an industrial part description with no usable surface
    # no_grasp_found
    NO_CANDIDATES = 100  # the first stage produced no candidate
    ALL_REJECTED = 101  # candidates were produced, every one was rejected by a later stage


class Failure(enum.IntEnum):
    """Why a simulated grasp did not succeed (NONE for a success)."""

    NONE = 0
    INFEASIBLE = 1  # width or reach outside the gripper, NaN pose, zero quaternion
    PREMATURE_CONTACT = 2  # gripper hit the object or the table on the approach
    NO_CONTACT = 3  # fingers closed on nothing
    SLIP = 4  # object moved in the hand beyond tolerance but was still held
    DROPPED = 5  # object not lifted with the gripper
    SIM_UNSTABLE = 6  # NaN or exploding state; never a success


@pytree_dataclass
class Camera:
    """A pinhole camera.

    Attributes:
      fx, fy: focal lengths in pixels, ``[*batch]``.
      cx, cy: principal point in pixels, ``[*batch]``.
      world_from_camera: homogeneous pose of the camera in the world, ``[*batch, 4, 4]``
        (OpenCV camera axes: +x right, +y down, +z forward). Identity when the pose is not
        known (``pose_known`` False).
      height, width: image size in pixels (static).
      pose_known: whether ``world_from_camera`` is a real pose (static). Without one, the 3D
        planners find the support plane in the depth map, plan in a gravity-aligned frame
        built on it, and return grasps in the camera frame.
    """

    fx: Float[Array, "*batch"]
    fy: Float[Array, "*batch"]
    cx: Float[Array, "*batch"]
    cy: Float[Array, "*batch"]
    world_from_camera: Float[Array, "*batch 4 4"]
    height: int = static_field()
    width: int = static_field()
    pose_known: bool = static_field(default=True)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.fx)

    @property
    def intrinsics(self) -> Float[Array, "*batch 3 3"]:
        """The 3x3 intrinsic matrix K."""
        zero = jnp.zeros_like(self.fx)
        one = jnp.ones_like(self.fx)
        rows = [
            jnp.stack([self.fx, zero, self.cx], -1),
            jnp.stack([zero, self.fy, self.cy], -1),
            jnp.stack([zero, zero, one], -1),
        ]
        return jnp.stack(rows, -2)

    @classmethod
    def create(
        cls,
        *,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        height: int,
        width: int,
        world_from_camera: Any = None,
    ) -> Camera:
        """Builds an un-batched camera from Python numbers.

        Without ``world_from_camera`` the pose is unknown (``pose_known=False``, identity
        placeholder): the planners then find the support plane themselves.

        Raises:
          ValueError naming the argument: fx or fy not finite and > 0, cx or cy not finite,
          height or width not a positive integer, or a pose that is not rigid
          (:func:`check_pose`).
        """
        values = {}
        for name, value in (("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)):
            try:
                values[name] = float(value)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name} must be a finite number, got {value!r}") from e
            if not math.isfinite(values[name]):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        for name in ("fx", "fy"):
            if values[name] <= 0:
                raise ValueError(f"{name}: focal length must be > 0, got {values[name]!r}")
        for name, value in (("height", height), ("width", width)):
            if (isinstance(value, bool) or not isinstance(value, int | np.integer)
                    or value <= 0):
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if world_from_camera is None:
            pose = jnp.eye(4)
        else:
            pose = jnp.asarray(check_pose(world_from_camera, "world_from_camera"))
        f32 = lambda v: jnp.asarray(v, jnp.float32)
        return cls(f32(values["fx"]), f32(values["fy"]), f32(values["cx"]), f32(values["cy"]),
                   f32(pose), int(height), int(width), pose_known=world_from_camera is not None)


def check_pose(pose: Any, name: str, *, atol: float = 1e-4) -> np.ndarray:
    """A finite rigid homogeneous pose ``[*batch, 4, 4]`` as float64, or a ValueError.

    Rigid: the 3x3 block R has R^T R = I and det R = +1 (no scale, no reflection) within
    ``atol``, and the bottom row is [0, 0, 0, 1]. The error names ``name``.
    """
    try:
        arr = np.asarray(pose, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be a 4x4 matrix of numbers") from e
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise ValueError(f"{name} must be 4x4 (or [*batch, 4, 4]), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    rot = arr[..., :3, :3]
    gram = np.swapaxes(rot, -1, -2) @ rot
    if not np.allclose(gram, np.eye(3), atol=atol):
        raise ValueError(f"{name}: the 3x3 block must be a rotation (R^T R = I: no scale or "
                         f"shear), got R^T R = {gram.reshape(-1, 3, 3)[0].round(4).tolist()}")
    if np.any(np.linalg.det(rot) < 0):
        raise ValueError(f"{name}: the 3x3 block must be a rotation (det +1), not a reflection")
    if not np.allclose(arr[..., 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
        raise ValueError(f"{name}: the last row must be [0, 0, 0, 1], got "
                         f"{arr.reshape(-1, 4, 4)[0, 3].tolist()}")
    return arr


@pytree_dataclass
class DepthBatch:
    """Depth maps with their camera.

    Attributes:
      depth: metres along the optical axis, ``[*batch, H, W]``; 0 or NaN means no reading.
      camera: the camera, with batch shape ``*batch`` (or broadcastable to it).
      segmentation: optional object id per pixel, ``[*batch, H, W]`` int32
        (-1 = no object, 0 = table, i >= 1 = object i).
    """

    depth: Float[Array, "*batch H W"]
    camera: Camera
    segmentation: Int[Array, "*batch H W"] | None = None

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.depth)[:-2]

    @property
    def valid(self) -> Bool[Array, "*batch H W"]:
        """Pixels with a reading: finite and > 0."""
        return jnp.isfinite(self.depth) & (self.depth > 0)


@pytree_dataclass
class PointCloud:
    """A padded point cloud.

    Attributes:
      points: ``[*batch, N, 3]`` metres.
      normals: unit normals ``[*batch, N, 3]`` (zeros where unknown).
      valid: ``[*batch, N]`` mask; invalid points are padding and must be ignored.
    """

    points: Float[Array, "*batch N 3"]
    normals: Float[Array, "*batch N 3"]
    valid: Bool[Array, "*batch N"]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.valid)[:-1]


@pytree_dataclass
class Grasps:
    """K grasp candidates per scene, in the grasp frame described in the module docstring.

    Attributes:
      position: grasp-frame origin in the world, ``[*batch, K, 3]`` metres.
      quaternion: world-from-grasp rotation, ``[*batch, K, 4]`` (w, x, y, z).
      width: opening at contact, ``[*batch, K]`` metres.
      score: planner score, higher is better, ``[*batch, K]``.
      valid: ``[*batch, K]``; a NaN grasp is never valid.
      fingers: optional finger configuration, ``[*batch, K, F]`` (for example the spread
        angle of a 3-finger hand); None for grippers without one.
    """

    position: Float[Array, "*batch K 3"]
    quaternion: Float[Array, "*batch K 4"]
    width: Float[Array, "*batch K"]
    score: Float[Array, "*batch K"]
    valid: Bool[Array, "*batch K"]
    fingers: Float[Array, "*batch K F"] | None = None

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.valid)[:-1]

    @property
    def num_grasps(self) -> int:
        return jnp.shape(self.valid)[-1]

    def sanitized(self) -> Grasps:
        """Marks grasps with any non-finite field (or a zero quaternion) as invalid."""
        finite = (
            jnp.all(jnp.isfinite(self.position), -1)
            & jnp.all(jnp.isfinite(self.quaternion), -1)
            & jnp.isfinite(self.width)
            & jnp.isfinite(self.score)
            & (
                jnp.sum(jnp.where(jnp.isfinite(self.quaternion), self.quaternion, 0.0) ** 2, -1)
                > 1e-12
            )
        )
        return self.replace(valid=self.valid & finite)

    @classmethod
    def empty(cls, num_grasps: int, batch_shape: tuple[int, ...] = ()) -> Grasps:
        """K invalid grasps (identity rotation, zero width, -inf score)."""
        shape = (*batch_shape, num_grasps)
        quat = jnp.zeros((*shape, 4)).at[..., 0].set(1.0)
        return cls(
            position=jnp.zeros((*shape, 3)),
            quaternion=quat,
            width=jnp.zeros(shape),
            score=jnp.full(shape, -jnp.inf),
            valid=jnp.zeros(shape, bool),
        )


@pytree_dataclass
class PlanResult:
    """A planner's answer.

    Attributes:
      grasps: K candidates, best first.
      status: ``[*batch]`` int32 :class:`Status` code.
      info: optional dict of named diagnostic arrays (per-level statistics, candidates
        rejected per stage and the like).
      reason: ``[*batch]`` int32 :class:`Reason` code (NONE with OK).
    """

    grasps: Grasps
    status: Int[Array, "*batch"]
    info: dict[str, Any] | None = None
    reason: Int[Array, "*batch"] | None = None


@pytree_dataclass
class Outcomes:
    """Simulated outcome per rollout, under two success rules reported side by side.

    - the papers' rule (``success_paper``): the object was lifted (at least
      ``SimConfig.min_lift_fraction`` of the 15 cm lift) and held through the hold phase on a
      feasible, stable rollout; a touch during the (compliant) approach and slip in the hand
      are allowed, as the papers counted a lift and hold;
    - the strict rule (``success_strict``): the same, and no gripper geom touched anything
      during the approach and the object moved at most ``SimConfig.slip_tolerance`` in the
      hand.

    A strict success is always a paper success. There is deliberately no plain ``success``
    field: a caller says which rule it reports.

    Attributes:
      success_paper: ``[*batch]`` bool, the papers' rule; never True when unstable.
      success_strict: ``[*batch]`` bool, the strict rule; never True when unstable.
      failure: ``[*batch]`` int32 :class:`Failure` code under the strict rule (NONE exactly
        when ``success_strict``; PREMATURE_CONTACT and SLIP are strict-only classes).
      failure_paper: ``[*batch]`` int32 :class:`Failure` code under the papers' rule (NONE
        exactly when ``success_paper``; one of INFEASIBLE, SIM_UNSTABLE, NO_CONTACT, DROPPED
        otherwise).
      lift_height: how far the object rose, ``[*batch]`` metres.
      slip: displacement of the object relative to the gripper between grasp closure and the
        end of the hold, ``[*batch]`` metres.
      num_lifted: how many objects of the scene were lifted with the gripper, ``[*batch]``
        (more than 1 in clutter means a double pick).
    """

    success_paper: Bool[Array, "*batch"]
    success_strict: Bool[Array, "*batch"]
    failure: Int[Array, "*batch"]
    failure_paper: Int[Array, "*batch"]
    lift_height: Float[Array, "*batch"]
    slip: Float[Array, "*batch"]
    num_lifted: Int[Array, "*batch"]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.success_strict)
