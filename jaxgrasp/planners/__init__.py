"""Grasp planners. Each depth-based planner module exposes ``plan_from_depth``.

``plan_from_depth(name, batch, *, gripper, key, num_grasps)`` dispatches by name; the
planner modules are imported on first use so that importing jaxgrasp stays cheap.

Frames: every module-level ``plan_from_depth`` is wrapped once by
:func:`jaxgrasp.perception.frames.plans_in_support_frame`, so this dispatcher and the module
functions behave the same: with a camera pose (``batch.camera.pose_known``) grasps come back
in the world frame; without one the planner plans in a gravity-aligned frame built on the
support plane found in the depth and grasps come back in the camera frame (status BAD_INPUT,
reason NO_SUPPORT_PLANE where no plane is found).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["DEPTH_PLANNERS", "get_depth_planner", "plan_from_depth"]

# name -> (module, fixed keyword arguments)
DEPTH_PLANNERS: dict[str, tuple[str, dict[str, Any]]] = {
    "planar_slices": ("jaxgrasp.planners.planar_slices", {}),
    "templates": ("jaxgrasp.planners.templates", {}),
    "quadtree": ("jaxgrasp.planners.quadtree", {}),
    "pca": ("jaxgrasp.planners.baselines", {"planner": "pca"}),
    "antipodal": ("jaxgrasp.planners.baselines", {"planner": "antipodal"}),
}


def get_depth_planner(name: str):
    """The ``plan_from_depth`` function of planner ``name`` (fixed options bound)."""
    if name not in DEPTH_PLANNERS:
        raise ValueError(
            f"planner: unknown planner {name!r}; known: {', '.join(sorted(DEPTH_PLANNERS))}"
        )
    module_name, fixed = DEPTH_PLANNERS[name]
    module = importlib.import_module(module_name)

    def planner(batch, **kwargs):
        return module.plan_from_depth(batch, **fixed, **kwargs)

    planner.__name__ = f"plan_from_depth[{name}]"
    return planner


def plan_from_depth(name: str, batch, **kwargs):
    """Plans with planner ``name``: ``plan_from_depth(batch, gripper=, key=, num_grasps=)``."""
    return get_depth_planner(name)(batch, **kwargs)
