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

# Transitional (issue 12): the depth planners whose packages do not register yet keep their
# module-level ``plan_from_depth``. A name leaves this table as soon as its package registers
# (the registry wins), so once all five are converted it is empty and can be deleted.
_UNCONVERTED: dict[str, tuple[Any, dict[str, Any]]] = {
    name: (module, fixed)
    for name, (module, fixed) in {
        "planar_slices": (planar_slices, {}),
        "templates": (templates, {}),
        "quadtree": (quadtree, {}),
        "pca": (baselines, {"planner": "pca"}),
        "antipodal": (baselines, {"planner": "antipodal"}),
    }.items()
    if name not in REGISTRY
}

DEPTH_PLANNERS: tuple[str, ...] = tuple(sorted(
    {name for name, entry in REGISTRY.items() if entry.input_kind == InputKind.DEPTH}
    | set(_UNCONVERTED)))
"""Names of the planners :func:`plan_from_depth` takes (registered DEPTH entries)."""


def plan_from_depth(name: str, batch: Any, *, gripper: Any, key: Any, num_grasps: int = 16,
                    **config_overrides: Any) -> Any:
    """Plans with planner ``name``: :func:`protocol.plan_from_depth` over the registry.

    Every planner applies the same rule to bad depth (:mod:`jaxgrasp.perception.validate`):
    +-inf, negative or not-metres depth and a bad camera raise the same ValueError; a depth
    map with no reading returns ``Status.BAD_INPUT`` with ``Reason.EMPTY_DEPTH``.
    ``num_grasps`` must be in [1, :data:`MAX_NUM_GRASPS`] (checked before any allocation).

    ``config_overrides`` (keyword options, e.g. a smaller grid in tests) replace fields of
    the entry's default config (``dataclasses.replace``; an unknown field is a ValueError
    naming it); without them this is exactly ``protocol.plan_from_depth``.
    """
    if name in _UNCONVERTED and name not in REGISTRY:
        num_grasps = check_num_grasps(num_grasps)
        module, fixed = _UNCONVERTED[name]
        return module.plan_from_depth(batch, gripper=gripper, key=key, num_grasps=num_grasps,
                                      **fixed, **config_overrides)
    if not config_overrides:
        return protocol.plan_from_depth(name, batch, gripper=gripper, key=key,
                                        num_grasps=num_grasps)
    entry = get_planner(name)
    num_grasps = check_num_grasps(num_grasps)
    config = entry.default_config(num_grasps)
    fields = {f.name for f in dataclasses.fields(config)} if dataclasses.is_dataclass(
        config) else set()
    unknown = sorted(set(config_overrides) - fields)
    if unknown:
        raise ValueError(f"{unknown[0]}: not a field of {name}'s config "
                         f"({type(config).__name__}); fields: {', '.join(sorted(fields))}")
    planner = entry.make(dataclasses.replace(config, **config_overrides))
    inputs = planner.prepare(batch, gripper=gripper)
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
