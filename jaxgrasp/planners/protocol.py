"""The planner protocol: a planner is a value.

In the style of optax's ``GradientTransformation``: a factory takes a planner's static
config and returns a :class:`Planner`, a NamedTuple of three functions,

- ``init_params()``: the paper's cost weights as a pytree of arrays (the differentiable
  leaves);
- ``prepare(data, *, gripper)``: the one host-side step, labelled as such: validation once,
  support plane, data-derived sizes as arrays, buckets chosen explicitly. It returns the
  planner's *inputs*, a pytree whose leaves all carry the same leading batch axes
  ``inputs.batch_shape`` (the gripper's geometry included, as arrays);
- ``plan(params, inputs, key) -> PlanResult``: pure, written for ONE example (no batch
  axes), traceable, never raises (a status and a reason instead).

:func:`batched` is the only jit + vmap in the library: it maps ``plan`` over any leading
axes of the inputs (scenes, grippers, both) with one compile per input shape.
:func:`plan_from_depth` is defined once, on top of a typed :data:`REGISTRY`.

Factories are cached on their (hashable) config, so the same config gives the same
``Planner`` value and :func:`batched` the same jitted function: calling a planner in a loop
never compiles again.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import jax
import jax.numpy as jnp

from jaxgrasp.types import PlanResult

__all__ = [
    "REGISTRY",
    "InputKind",
    "Planner",
    "PlannerEntry",
    "batched",
    "get_planner",
    "plan_from_depth",
    "register",
]


class Inputs(Protocol):
    """What ``prepare`` returns: a pytree with a ``batch_shape`` shared by every leaf."""

    @property
    def batch_shape(self) -> tuple[int, ...]: ...


class Planner(NamedTuple):
    """A grasp planner as a value (see the module docstring).

    Attributes:
      name: registry name, e.g. ``"planar_slices"``.
      init_params: ``() -> params``, the paper's weights as a pytree of arrays.
      prepare: ``(data, *, gripper) -> inputs``; host side, un-jitted, validates once and
        raises ``ValueError`` naming the bad argument.
      plan: ``(params, inputs, key) -> PlanResult`` for one example; pure.
      config: the static config the planner was made from (hashable).
    """

    name: str
    init_params: Callable[[], Any]
    prepare: Callable[..., Any]
    plan: Callable[[Any, Any, jax.Array], PlanResult]
    config: Any


class InputKind(enum.StrEnum):
    """What a planner plans on (what ``prepare`` takes)."""

    DEPTH = "depth"  # a DepthBatch
    BINARY_IMAGE = "binary_image"  # [*b, H, W] uint8 / bool images
    SURFACES = "surfaces"  # an industrial part description


@dataclasses.dataclass(frozen=True)
class PlannerEntry:
    """One registered planner.

    Attributes:
      name: registry name.
      make: factory ``(config) -> Planner``.
      default_config: ``(num_grasps) -> config``, the paper's defaults (configs/planners/).
      input_kind: what ``prepare`` takes.
      gripper_kinds: the :class:`~jaxgrasp.grippers.GripperKind` values it plans for.
      paper: one line naming the source.
    """

    name: str
    make: Callable[[Any], Planner]
    default_config: Callable[[int], Any]
    input_kind: InputKind
    gripper_kinds: tuple[str, ...]
    paper: str


REGISTRY: dict[str, PlannerEntry] = {}


def register(entry: PlannerEntry) -> PlannerEntry:
    """Adds ``entry`` to :data:`REGISTRY` (a second entry of the same name is an error)."""
    if entry.name in REGISTRY and REGISTRY[entry.name] != entry:
        raise ValueError(f"name: a planner named {entry.name!r} is already registered")
    REGISTRY[entry.name] = entry
    return entry


def get_planner(name: str) -> PlannerEntry:
    """The registry entry of ``name``; a ValueError lists the known names."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise ValueError(f"planner: unknown planner {name!r}; known: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[name]


def _flatten(x: jax.Array, batch_rank: int, n: int) -> jax.Array:
    return jnp.reshape(x, (n, *jnp.shape(x)[batch_rank:]))


@functools.cache
def batched(planner: Planner) -> Callable[[Any, Any, jax.Array], PlanResult]:
    """``jit(vmap(planner.plan))`` over every leading axis of the inputs.

    The returned function takes ``(params, inputs, key)``: ``params`` un-batched (shared by
    every example), ``inputs`` with batch shape ``inputs.batch_shape`` (any rank, ``()``
    included), one key split over the examples. Results have the inputs' batch shape.
    Cached per planner value, so repeated calls reuse the compiled function.
    """

    def run(params, inputs, key):
        shape = tuple(inputs.batch_shape)
        n = math.prod(shape)
        flat = jax.tree.map(lambda x: _flatten(x, len(shape), n), inputs)
        keys = jax.random.split(key, n)
        out = jax.vmap(planner.plan, in_axes=(None, 0, 0))(params, flat, keys)
        return jax.tree.map(lambda x: jnp.reshape(x, (*shape, *jnp.shape(x)[1:])), out)

    run.__name__ = f"batched[{planner.name}]"
    return jax.jit(run)


def plan_from_depth(name: str, batch, *, gripper, key: jax.Array, num_grasps: int = 16
                    ) -> PlanResult:
    """Plans with registered planner ``name`` on a DepthBatch: make, prepare, batched plan."""
    entry = get_planner(name)
    planner = entry.make(entry.default_config(num_grasps))
    inputs = planner.prepare(batch, gripper=gripper)
    return batched(planner)(planner.init_params(), inputs, key)
