"""Grasp planners. Each depth-based planner module exposes ``plan_from_depth``.

``plan_from_depth(name, batch, *, gripper, key, num_grasps)`` dispatches by name; the
planner modules are imported on first use so that importing jaxgrasp stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

__all__ = ["DEPTH_PLANNERS", "MAX_NUM_GRASPS", "check_num_grasps", "get_depth_planner",
           "plan_from_depth"]

MAX_NUM_GRASPS = 4096
"""The most grasps (K) any planner's public entry point returns per scene.

Checked (:func:`check_num_grasps`) before anything is allocated, by every ``plan_from_depth``,
the dispatcher and ``jaxgrasp plan --num-grasps``. Chosen from the memory that the biggest
planner needs per grasp at 640x480 (planar_slices, whose NMS pool of 4 K pairs and its pair
sampling grow with K; measured with XLA's compiled memory analysis on CPU, see
``experiments/bench_num_grasps_memory.py``): MEASURED_NOTE.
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
    """Plans with planner ``name``: ``plan_from_depth(batch, gripper=, key=, num_grasps=)``.

    Every planner applies the same rule to bad depth (:mod:`jaxgrasp.perception.validate`):
    +-inf, negative or not-metres depth and a bad camera raise the same ValueError; a depth
    map with no reading returns ``Status.BAD_INPUT`` with ``Reason.EMPTY_DEPTH``.
    ``num_grasps`` must be in [1, :data:`MAX_NUM_GRASPS`].
    """
    if "num_grasps" in kwargs:
        check_num_grasps(kwargs["num_grasps"])
    return get_depth_planner(name)(batch, **kwargs)
