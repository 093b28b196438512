"""jaxgrasp: grasp planners as pure JAX functions, checked in MuJoCo MJX.

The top level re-exports the shared types and the gripper descriptions; planners, the scene
tools and the simulator live in their sub-packages (``jaxgrasp.planners``,
``jaxgrasp.scene``, ``jaxgrasp.sim``) so that ``import jaxgrasp`` stays light.

The re-exports are resolved on first use (PEP 562 ``__getattr__``): ``import jaxgrasp`` (and
so ``jaxgrasp --help``, whose parser lives in ``jaxgrasp.cli``) imports neither JAX nor
NumPy; ``from jaxgrasp import Camera`` imports ``jaxgrasp.types`` then, as before.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# name -> the module that defines it (the explicit re-exports; nothing else is resolved)
_EXPORTS = {
    "Camera": "jaxgrasp.types",
    "DepthBatch": "jaxgrasp.types",
    "Failure": "jaxgrasp.types",
    "GripperKind": "jaxgrasp.grippers",
    "GripperSpec": "jaxgrasp.grippers",
    "Grasps": "jaxgrasp.types",
    "Outcomes": "jaxgrasp.types",
    "PlanResult": "jaxgrasp.types",
    "PointCloud": "jaxgrasp.types",
    "Status": "jaxgrasp.types",
    "load_gripper": "jaxgrasp.grippers",
}

_SUBMODULES = ("grippers", "types")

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

if TYPE_CHECKING:  # what static tools (and readers) see: the same names, imported eagerly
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


def __getattr__(name: str) -> Any:
    """A re-exported name, imported from its module on first use (then cached here)."""
    if name in _SUBMODULES:  # imported by ``import jaxgrasp`` before the re-exports were lazy
        return importlib.import_module(f"jaxgrasp.{name}")
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxgrasp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
