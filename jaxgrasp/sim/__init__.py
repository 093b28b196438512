"""Physics evaluation of grasps: gripper models, the rollout protocol on MuJoCo C and MJX,
and analytic grasp metrics.

Entry points: :func:`evaluate` (outcomes of K grasps on a scene), :func:`make_evaluator`
(an MJX evaluator compiled once per scene topology and gripper), :class:`SimConfig`.
"""

from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.evaluate import BACKENDS, evaluate

__all__ = ["BACKENDS", "SimConfig", "evaluate"]
