"""Physics evaluation of grasps: gripper models, the rollout protocol on MuJoCo C and MJX,
and analytic grasp metrics.

Entry points: :func:`evaluate` (outcomes of K grasps on a scene, either backend),
:func:`make_evaluator` (an MJX evaluator compiled once per scene topology and gripper),
:class:`SimConfig` (the protocol, defaults in ``configs/sim.yaml``), and the metrics
:func:`force_closure` and :func:`ferrari_canny`.
"""

from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.evaluate import BACKENDS, evaluate
from jaxgrasp.sim.metrics import (
    epsilon_from_facets,
    epsilon_support,
    ferrari_canny,
    force_closure,
    hull_facets,
    primitive_wrenches,
)
from jaxgrasp.sim.mjx_backend import Evaluator, make_evaluator

__all__ = [
    "BACKENDS",
    "Evaluator",
    "SimConfig",
    "epsilon_from_facets",
    "epsilon_support",
    "evaluate",
    "ferrari_canny",
    "force_closure",
    "hull_facets",
    "make_evaluator",
    "primitive_wrenches",
]
