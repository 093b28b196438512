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

import numpy as np

__all__ = ["DEPTH_PLANNERS", "MAX_NUM_GRASPS", "check_num_grasps", "get_depth_planner",
           "plan_from_depth"]

MAX_NUM_GRASPS = 4096
"""The most grasps (K) any planner's public entry point returns per scene.

Checked (:func:`check_num_grasps`) before anything is allocated, by every ``plan_from_depth``,
the dispatcher and ``jaxgrasp plan --num-grasps``. Chosen from the memory that the biggest
planner needs at 640x480, measured with XLA's compiled memory analysis (the planner is
compiled, not run; ``experiments/bench_num_grasps_memory.py``, CPU backend, one scene):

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


# The planner packages register themselves (protocol.REGISTRY) when imported; imported last,
# since they use check_num_grasps above.
from jaxgrasp.planners import baselines, industrial  # noqa: E402, F401
