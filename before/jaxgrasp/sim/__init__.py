"""Physics evaluation of grasps: gripper models, the rollout protocol on MuJoCo C and MJX,
and analytic grasp metrics.

Entry points: :func:`evaluate` (outcomes of K grasps on a scene, either backend),
:func:`make_evaluator` (an MJX evaluator compiled once per scene topology and gripper),
:class:`SimConfig` (the protocol, defaults in ``configs/sim.yaml``), and the metrics
:func:`force_closure` and :func:`ferrari_canny`.

The protocol is the papers' (``configs/sim.yaml``): a compliant approach that stops once the
contact force on the hand exceeds ``SimConfig.approach_force_limit`` (as the PR2's and the
WAM's hands did), a force-limited close, a 15 cm lift and a hold. Every rollout is classified
under two rules reported side by side in :class:`jaxgrasp.types.Outcomes`:
``success_paper`` (lifted and held; a touch on the approach and slip in the hand allowed, as
the papers counted) and ``success_strict`` (also no touch on the approach and no slip beyond
``slip_tolerance``; ``Outcomes.failure`` is this rule's class). There is no plain
``success``: callers name the rule they report. ``SimConfig(compliant_approach=False)`` is
the stiff approach of the protocol before issue 13.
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
