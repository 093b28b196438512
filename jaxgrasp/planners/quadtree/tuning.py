"""What gradient tuning needs from the quadtree planner (seed 000): the cost from features.

The paper's cost of a candidate is linear in its weights, cost = a sigma_g + b theta_n +
c d_cm (:func:`..search.grasp_cost`), and the planner already returns the three features
of its K candidates in ``PlanResult.info`` (``sigma_g``, ``theta_n``, ``d_cm``).
:func:`candidate_scores` is the planner's score, -cost, for new weights.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxgrasp.planners import protocol
from jaxgrasp.planners.quadtree.config import QuadtreeParams
from jaxgrasp.planners.quadtree.search import grasp_cost
from jaxgrasp.types import PlanResult

__all__ = [
    "TUNED_FIELDS",
    "CostFeatures",
    "candidate_scores",
    "features_of",
    "project",
    "tunable",
    "with_tunable",
]

TUNED_FIELDS = ("a", "b", "c")
"""The paper's a (curvature), b (parallelism), c (centre distance)."""


class CostFeatures(NamedTuple):
    """The paper's features of K candidates, each ``[K]``: sigma_g, theta_n, d_cm."""

    sigma_g: Float[Array, "*b K"]
    theta_n: Float[Array, "*b K"]
    d_cm: Float[Array, "*b K"]


def tunable(params: QuadtreeParams) -> dict[str, Array]:
    """a, b, c as a flat dict of float32 scalars."""
    return protocol.weights_of(params, TUNED_FIELDS)


def with_tunable(params: QuadtreeParams, weights: dict[str, Array]) -> QuadtreeParams:
    """``params`` with a, b, c replaced."""
    return protocol.with_weights(params, TUNED_FIELDS, weights)


def project(weights: dict[str, Array]) -> dict[str, Array]:
    """a, b, c are non-negative (the paper's friction-cone argument needs a, c >= 0)."""
    return {k: jnp.maximum(v, 0.0) for k, v in weights.items()}


def features_of(result: PlanResult) -> CostFeatures:
    """The features the planner put in ``result.info`` (any leading axes)."""
    info: dict[str, Any] = result.info
    return CostFeatures(sigma_g=info["sigma_g"], theta_n=info["theta_n"], d_cm=info["d_cm"])


def candidate_scores(weights: dict[str, Array], features: CostFeatures) -> Float[Array, "*b K"]:
    """-cost ``[K]`` for the weights."""
    params = QuadtreeParams(a=weights["a"], b=weights["b"], c=weights["c"])
    return -grasp_cost(params, features.sigma_g, features.theta_n, features.d_cm)
