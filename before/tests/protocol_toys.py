"""Test helpers for the planner protocol: a compile counter, toy planners, synthetic scenes.

- :class:`CompileCounter` counts real XLA compilations (JAX's backend-compile monitoring
  event, one per executable built; the persistent compilation cache is off in tests, see
  conftest.py, so a cache hit cannot hide a compile);
- ``toy_depth`` is a correct DEPTH planner (pixel size and gripper sizes are arrays in its
  inputs, so a new camera distance or gripper never compiles again); ``toy_static`` is the
  same planner with the pixel size as static metadata, which recompiles for every camera
  distance: the recompile test must catch it;
- :func:`tabletop` is a synthetic tabletop depth map (a box on a table) at any camera
  distance, with a known camera pose.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.grippers import GripperGeometry, GripperKind, GripperSpec, barrett_hand, pr2_gripper
from jaxgrasp.planners import protocol
from jaxgrasp.types import (
    Camera,
    DepthBatch,
    Grasps,
    PlanResult,
    Reason,
    Status,
    pytree_dataclass,
    static_field,
)

BACKEND_COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


class CompileCounter:
    """Context manager counting XLA backend compilations (``.count``, ``.names``)."""

    def __init__(self):
        self.names: list[str] = []

    @property
    def count(self) -> int:
        return len(self.names)

    def _listener(self, event, duration, **kwargs):
        if event == BACKEND_COMPILE_EVENT:
            self.names.append(str(kwargs.get("fun_name", "?")))

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._listener)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._listener)
        return False


# ---------------------------------------------------------------------------------------------
# A synthetic tabletop


def tabletop(distance: float, *, height: int = 120, width: int = 160,
             batch_shape: tuple[int, ...] = ()) -> DepthBatch:
    """A 6 cm box on a table seen from straight above at ``distance`` metres (pose known).

    The camera looks down -z of the world (OpenCV axes: x right, y down, z forward); the
    table is the world plane z = 0, so the depth of the table is ``distance``.
    """
    fx = fy = 0.8 * width
    cx, cy = (width - 1) / 2, (height - 1) / 2
    pose = np.array([[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, distance], [0, 0, 0, 1]],
                    np.float64)
    camera = Camera.create(fx=fx, fy=fy, cx=cx, cy=cy, height=height, width=width,
                           world_from_camera=pose)
    v, u = np.mgrid[:height, :width]
    x = (u - cx) / fx * distance
    y = (v - cy) / fy * distance
    depth = np.full((height, width), distance, np.float32)
    box = (np.abs(x) < 0.03) & (np.abs(y) < 0.04)
    depth[box] = distance - 0.06
    depth = np.broadcast_to(depth, (*batch_shape, height, width))
    camera = jax.tree.map(lambda a: jnp.broadcast_to(a, (*batch_shape, *jnp.shape(a))), camera)
    return DepthBatch(depth=jnp.asarray(depth), camera=camera)


def jaws() -> list[GripperSpec]:
    """Three parallel jaws: the PR2's, a narrow one and a wide one."""
    return [pr2_gripper(), pr2_gripper(name="narrow", max_width=0.05),
            pr2_gripper(name="wide", max_width=0.14, pad_width=0.03)]


def hands() -> list[GripperSpec]:
    """Three three-finger hands: the Barrett-like default, a smaller and a larger one."""
    return [barrett_hand(), barrett_hand(name="small", max_width=0.12),
            barrett_hand(name="large", max_width=0.22)]


GRIPPERS_OF_KIND = {GripperKind.PARALLEL_JAW.value: jaws, GripperKind.THREE_FINGER.value: hands}
"""Three grippers of one kind (the first the default), for the kinds depth planners plan for."""


# ---------------------------------------------------------------------------------------------
# Toy depth planners


@dataclasses.dataclass(frozen=True)
class ToyConfig:
    num_grasps: int = 4


@pytree_dataclass
class ToyInputs:
    depth: jax.Array  # [*b, H, W] metres
    pixel_size: jax.Array  # [*b] metres per pixel at the table
    geometry: GripperGeometry  # [*b]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.depth.shape[:-2])


@pytree_dataclass
class StaticToyInputs:
    depth: jax.Array  # [*b, H, W]
    geometry: GripperGeometry  # [*b]
    pixel_size_mm: int = static_field()  # the mistake: a data-derived static value

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.depth.shape[:-2])


def _toy_prepare(batch, *, gripper):
    """Host side: validation, the pixel size at the median depth, the gripper as arrays."""
    if not isinstance(batch, DepthBatch):
        raise ValueError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    if not isinstance(gripper, GripperSpec) or gripper.kind != GripperKind.PARALLEL_JAW:
        raise ValueError("gripper must be a parallel-jaw GripperSpec")
    shape = tuple(batch.batch_shape)
    depth = jnp.asarray(batch.depth, jnp.float32)
    median = jnp.median(jnp.where(depth > 0, depth, jnp.nan).reshape(*shape, -1), axis=-1)
    pixel_size = jnp.broadcast_to(median / batch.camera.fx, shape)
    geometry = jax.tree.map(lambda x: jnp.broadcast_to(x, (*shape, *jnp.shape(x))),
                            GripperGeometry.of(gripper))
    return depth, pixel_size, geometry


def _toy_plan(num_grasps, params, depth, pixel_size, geometry, key):
    """K highest points (lowest depth), jittered by ``key``; width = object size capped."""
    score = -params["height_weight"] * depth.ravel()
    score = score + 1e-6 * jax.random.uniform(key, score.shape)
    valid_pixel = depth.ravel() > 0
    top, index = jax.lax.top_k(jnp.where(valid_pixel, score, -jnp.inf), num_grasps)
    width = jnp.minimum(20.0 * pixel_size, geometry.max_width)
    valid = jnp.isfinite(top) & (width > geometry.min_width)
    grasps = Grasps.empty(num_grasps).replace(
        score=jnp.where(valid, top, -jnp.inf), valid=valid,
        width=jnp.broadcast_to(width, (num_grasps,)),
        position=jnp.stack([index % depth.shape[1], index // depth.shape[1],
                            jnp.zeros_like(index)], -1).astype(jnp.float32) * pixel_size)
    ok = jnp.any(valid)
    return PlanResult(grasps=grasps,
                      status=jnp.where(ok, Status.OK, Status.NO_GRASP_FOUND).astype(jnp.int32),
                      reason=jnp.where(ok, Reason.NONE, Reason.ALL_REJECTED).astype(jnp.int32),
                      info={"num_valid": jnp.sum(valid).astype(jnp.int32)})


def _init_params():
    return {"height_weight": jnp.float32(1.0)}


@functools.cache
def make_toy(config: ToyConfig) -> protocol.Planner:
    """The correct toy: sizes from data are arrays in the inputs."""

    def prepare(batch, *, gripper):
        """Host side (un-jitted): validation once, pixel size and gripper as arrays."""
        return ToyInputs(*_toy_prepare(batch, gripper=gripper))

    def plan(params, inputs, key):
        return _toy_plan(config.num_grasps, params, inputs.depth, inputs.pixel_size,
                         inputs.geometry, key)

    return protocol.Planner("toy_depth", _init_params, prepare, plan, config)


@functools.cache
def make_static_toy(config: ToyConfig) -> protocol.Planner:
    """The broken toy: the pixel size (millimetres, rounded) is static, so it recompiles."""

    def prepare(batch, *, gripper):
        """Host side (un-jitted): the pixel size becomes a static int (the mistake)."""
        depth, pixel_size, geometry = _toy_prepare(batch, gripper=gripper)
        return StaticToyInputs(depth, geometry, int(round(float(np.max(pixel_size)) * 1e4)))

    def plan(params, inputs, key):
        return _toy_plan(config.num_grasps, params, inputs.depth,
                         jnp.float32(inputs.pixel_size_mm * 1e-4), inputs.geometry, key)

    return protocol.Planner("toy_static", _init_params, prepare, plan, config)


TOY_DEPTH = protocol.PlannerEntry(
    name="toy_depth", make=make_toy, default_config=lambda num_grasps: ToyConfig(num_grasps),
    input_kind=protocol.InputKind.DEPTH, gripper_kinds=(GripperKind.PARALLEL_JAW.value,),
    paper="none: a toy planner of the protocol tests")

TOY_STATIC = dataclasses.replace(TOY_DEPTH, name="toy_static", make=make_static_toy)
