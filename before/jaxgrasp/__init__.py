"""jaxgrasp: grasp planners as pure JAX functions, checked in MuJoCo MJX.

The top level re-exports the shared types and the gripper descriptions; planners, the scene
tools and the simulator live in their sub-packages (``jaxgrasp.planners``,
``jaxgrasp.scene``, ``jaxgrasp.sim``) so that ``import jaxgrasp`` stays light.
"""

from jaxgrasp.grippers import GripperKind, GripperSpec, load_gripper
from jaxgrasp.types import (
    Camera,
    DepthBatch,
    Failure,
    Grasps,
    Outcomes,
    PlanResult,
    PointCloud,
    Status,
)

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "DepthBatch",
    "Failure",
    "GripperKind",
    "GripperSpec",
    "Grasps",
    "Outcomes",
    "PlanResult",
    "PointCloud",
    "Status",
    "__version__",
    "load_gripper",
]
