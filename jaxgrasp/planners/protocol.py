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
import numpy as np

from jaxgrasp.types import PlanResult

__all__ = [
    "MAX_NUM_GRASPS",
    "REGISTRY",
    "InputKind",
    "Planner",
    "PlannerEntry",
    "batched",
    "check_num_grasps",
    "get_planner",
    "plan_from_depth",
    "plan_images",
    "register",
    "weights_of",
    "with_weights",
]

MAX_NUM_GRASPS = 4096
"""The most grasps (K) any planner's public entry point returns per scene.

Checked (:func:`check_num_grasps`) before anything is allocated, by :func:`plan_from_depth`,
every planner's config and ``jaxgrasp plan --num-grasps``. Chosen from the memory that the
biggest planner needs at 640x480, measured with XLA's compiled memory analysis (the planner
is compiled, not run; ``experiments/bench_num_grasps_memory.py``, CPU backend, one scene):

- planar_slices grows with K squared (its NMS pool holds 4 K pairs and compares every two):
  30 MB at K = 256, 236 MB at 1024, 941 MB at 2048, 3.76 GB at 4096, about 226 K^2 bytes;
  K = 100000 would need about 2.3 TB (the RESOURCE_EXHAUSTED this limit replaces);
- antipodal and pca grow by about 420 and 27 bytes per grasp (19-21 MB up to K = 4096);
  quadtree keeps K grasps per level and templates at most one per candidate heightmap.

4096 keeps the biggest planner's single 640x480 scene under 4 GB, which a laptop or one GPU
holds with room for a batch; more grasps than that per scene are better had by batching
scenes or keys.
"""


def check_num_grasps(num_grasps: Any) -> int:
    """``num_grasps`` as an int in [1, MAX_NUM_GRASPS], else ValueError naming it."""
    if isinstance(num_grasps, bool) or not isinstance(num_grasps, int | np.integer):
        raise ValueError(f"num_grasps must be an integer in [1, {MAX_NUM_GRASPS}], got "
                         f"{num_grasps!r}")
    if not 1 <= num_grasps <= MAX_NUM_GRASPS:
        raise ValueError(f"num_grasps must be in [1, {MAX_NUM_GRASPS}] (MAX_NUM_GRASPS), got "
                         f"{num_grasps}")
    return int(num_grasps)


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


def plan_from_depth(name: str, batch: Any, *, gripper: Any, key: jax.Array,
                    num_grasps: int = 16) -> PlanResult:
    """Plans ``num_grasps`` grasps per scene with the registered planner ``name``.

    The one generic entry point: ``entry.make(entry.default_config(num_grasps))`` (cached,
    so the same ``num_grasps`` gives the same planner value), ``planner.prepare`` on the host
    (validation, support frame, data-derived sizes as arrays), then :func:`batched` with the
    paper's weights. A new camera distance, a new gripper of the same kind or another batch
    of the same shape reuses the compiled function.

    Args:
      name: a registered planner (:data:`REGISTRY`) whose input kind is ``DEPTH``.
      batch: ``DepthBatch`` with depth ``[*b, H, W]`` (metres; 0 or NaN = no reading).
      gripper: the ``GripperSpec`` (one of the entry's ``gripper_kinds``).
      key: PRNG key, split over the scenes.
      num_grasps: K, grasps per scene, in [1, :data:`MAX_NUM_GRASPS`].

    Returns:
      ``PlanResult`` with grasps ``[*b, K]`` and ``status``/``reason`` ``[*b]`` int32.

    Raises:
      ValueError: unknown ``name`` (or not a depth planner), ``num_grasps`` out of range
        (checked before anything is allocated), or what ``prepare`` rejects (named).
    """
    entry = get_planner(name)
    if entry.input_kind != InputKind.DEPTH:
        raise ValueError(f"name: planner {name!r} plans on {entry.input_kind.value}, not on "
                         "depth; call its prepare and batched() directly")
    num_grasps = check_num_grasps(num_grasps)
    planner = entry.make(entry.default_config(num_grasps))
    inputs = planner.prepare(batch, gripper=gripper)
    return batched(planner)(planner.init_params(), inputs, key)


def plan_images(name: str, images: Any, *, gripper: Any, pixel_size: Any, key: jax.Array,
                num_grasps: int = 16) -> PlanResult:
    """Plans with the registered binary-image planner ``name`` (e.g. ``quadtree_image``).

    The same path as :func:`plan_from_depth` for ``InputKind.BINARY_IMAGE`` planners, whose
    ``prepare(images, *, gripper, pixel_size)`` also takes the image's scale.

    Args:
      name: a registered planner whose input kind is ``BINARY_IMAGE``.
      images: ``[*b, H, W]`` uint8 (object where bright) or bool.
      gripper: the ``GripperSpec``.
      pixel_size: metres per pixel, a scalar or ``[*b]`` (an array input: no recompile).
      key: PRNG key, split over the images.
      num_grasps: K, in [1, :data:`MAX_NUM_GRASPS`].

    Returns:
      ``PlanResult`` with grasps ``[*b, K]`` and ``status``/``reason`` ``[*b]`` int32.
    """
    entry = get_planner(name)
    if entry.input_kind != InputKind.BINARY_IMAGE:
        raise ValueError(f"name: planner {name!r} plans on {entry.input_kind.value}, not on "
                         "binary images")
    num_grasps = check_num_grasps(num_grasps)
    planner = entry.make(entry.default_config(num_grasps))
    inputs = planner.prepare(images, gripper=gripper, pixel_size=pixel_size)
    return batched(planner)(planner.init_params(), inputs, key)


def weights_of(params: Any, fields: tuple[str, ...]) -> dict[str, jax.Array]:
    """The named cost weights of a ``params`` pytree as a flat dict of float32 arrays.

    What gradient tuning moves (each planner's ``tuning.TUNED_FIELDS``); ``params`` is any
    planner's parameter value (a pytree dataclass or a NamedTuple).
    """
    return {k: jnp.asarray(getattr(params, k), jnp.float32) for k in fields}


def with_weights(params: Any, fields: tuple[str, ...], weights: dict[str, Any]) -> Any:
    """``params`` with the weights ``fields`` replaced by ``weights`` (float32): the inverse
    of :func:`weights_of`."""
    changes = {k: jnp.asarray(weights[k], jnp.float32) for k in fields}
    if dataclasses.is_dataclass(params):
        return dataclasses.replace(params, **changes)
    return params._replace(**changes)  # NamedTuple params (industrial)
