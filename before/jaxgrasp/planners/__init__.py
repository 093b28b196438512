"""Grasp planners, one package per paper, each a :class:`~protocol.Planner` value.

Importing ``jaxgrasp.planners`` imports every planner package, and each registers itself in
:data:`protocol.REGISTRY`; :func:`plan_from_depth` (``protocol.plan_from_depth``) plans with
any registered depth planner by name:

    result = plan_from_depth("planar_slices", batch, gripper=gripper, key=key, num_grasps=16)

Frames: with a camera pose (``batch.camera.pose_known``) grasps come back in the world frame;
without one the planner's ``prepare`` finds the support plane and builds a gravity-aligned
planning frame on it, and grasps come back in the camera frame (status BAD_INPUT, reason
NO_SUPPORT_PLANE where no plane is found).

``DEPTH_PLANNERS`` and ``get_depth_planner`` are kept for older callers, over the registry.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from jaxgrasp.planners import protocol

# Defined before the planner packages are imported: they import these from here.
from jaxgrasp.planners.protocol import (
    MAX_NUM_GRASPS,
    REGISTRY,
    InputKind,
    Planner,
    PlannerEntry,
    batched,
    check_num_grasps,
    get_planner,
    plan_images,
)

# isort: split
# Each planner package registers its entries when imported (the registry is full after this).
from jaxgrasp.planners import baselines, industrial, planar_slices, quadtree, templates  # noqa: F401

__all__ = [
    "DEPTH_PLANNERS",
    "MAX_NUM_GRASPS",
    "REGISTRY",
    "InputKind",
    "Planner",
    "PlannerEntry",
    "batched",
    "check_num_grasps",
    "get_depth_planner",
    "get_planner",
    "plan_from_depth",
    "plan_images",
    "protocol",
]

DEPTH_PLANNERS: tuple[str, ...] = tuple(sorted(
    name for name, entry in REGISTRY.items() if entry.input_kind == InputKind.DEPTH))
"""Names of the planners :func:`plan_from_depth` takes (registered DEPTH entries)."""


def plan_from_depth(name: str, batch: Any, *, gripper: Any, key: Any, num_grasps: int = 16,
                    **options: Any) -> Any:
    """Plans with planner ``name``: :func:`protocol.plan_from_depth` over the registry.

    Every planner applies the same rule to bad depth (:mod:`jaxgrasp.perception.validate`):
    +-inf, negative or not-metres depth and a bad camera raise the same ValueError; a depth
    map with no reading returns ``Status.BAD_INPUT`` with ``Reason.EMPTY_DEPTH``.
    ``num_grasps`` must be in [1, :data:`MAX_NUM_GRASPS`] (checked before any allocation).

    ``options`` that name fields of the entry's default config replace them
    (``dataclasses.replace``, e.g. a smaller grid in tests); the others go to the planner's
    ``prepare`` (e.g. ``library=`` for templates), which names any it does not take. Without
    options this is exactly ``protocol.plan_from_depth``.
    """
    if not options:
        return protocol.plan_from_depth(name, batch, gripper=gripper, key=key,
                                        num_grasps=num_grasps)
    entry = get_planner(name)
    num_grasps = check_num_grasps(num_grasps)
    config = entry.default_config(num_grasps)
    fields = {f.name for f in dataclasses.fields(config)} if dataclasses.is_dataclass(
        config) else set()
    overrides = {k: v for k, v in options.items() if k in fields}
    prepare_options = {k: v for k, v in options.items() if k not in fields}
    planner = entry.make(dataclasses.replace(config, **overrides))
    try:
        inputs = planner.prepare(batch, gripper=gripper, **prepare_options)
    except TypeError as e:
        if prepare_options and "unexpected keyword" in str(e):
            unknown = sorted(prepare_options)[0]
            raise ValueError(f"{unknown}: neither a field of {name}'s config "
                             f"({type(config).__name__}: {', '.join(sorted(fields))}) nor an "
                             f"option of its prepare") from e
        raise
    return batched(planner)(planner.init_params(), inputs, key)


def get_depth_planner(name: str):
    """``plan_from_depth`` bound to planner ``name`` (older callers; ValueError if unknown)."""
    if name not in DEPTH_PLANNERS:
        raise ValueError(
            f"planner: unknown planner {name!r}; known: {', '.join(DEPTH_PLANNERS)}")

    def planner(batch: Any, *, gripper: Any, key: Any, num_grasps: int = 16,
                **config_overrides: Any) -> Any:
        return plan_from_depth(name, batch, gripper=gripper, key=key, num_grasps=num_grasps,
                               **config_overrides)

    planner.__name__ = f"plan_from_depth[{name}]"
    return planner
