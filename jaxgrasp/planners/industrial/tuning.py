"""What gradient tuning needs from the industrial planner (seed 003): the weighted score.

Post-processing (Dini & Failli 2000, section 3 (d)) multiplies each grasp's network score
by the task's weight of its gripper class, ``weighted = raw * task_weights[class]``; the
planner returns both ``raw_score`` and ``gripper`` per grasp in ``PlanResult.info``. The
tuned weights are the five class weights (the RBF networks stay as trained);
:func:`candidate_scores` is the weighted score for new class weights.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial.config import PlannerParams
from jaxgrasp.types import PlanResult

__all__ = [
    "TUNED_FIELDS",
    "PostFeatures",
    "candidate_scores",
    "features_of",
    "project",
    "tunable",
    "with_tunable",
]

TUNED_FIELDS = ("task_weights",)
"""The post-processing weight per gripper class ``[5]`` (GRIPPER_CLASSES order)."""


class PostFeatures(NamedTuple):
    """K grasps' network score (``raw``, ``[K]``) and gripper class (``gripper``, ``[K]``)."""

    raw: Float[Array, "*b K"]
    gripper: Int[Array, "*b K"]


def tunable(params: PlannerParams) -> dict[str, Array]:
    """The class weights as ``{"task_weights": [5]}``."""
    return protocol.weights_of(params, TUNED_FIELDS)


def with_tunable(params: PlannerParams, weights: dict[str, Array]) -> PlannerParams:
    """``params`` with the class weights replaced."""
    return protocol.with_weights(params, TUNED_FIELDS, weights)


def project(weights: dict[str, Array]) -> dict[str, Array]:
    """Class weights stay in [0.01, 10] (a zero weight would tie every grasp of a class)."""
    return {"task_weights": jnp.clip(weights["task_weights"], 0.01, 10.0)}


def features_of(result: PlanResult) -> PostFeatures:
    """The features the planner put in ``result.info`` (any leading axes)."""
    info: dict[str, Any] = result.info
    return PostFeatures(raw=info["raw_score"], gripper=info["gripper"].astype(jnp.int32))


def candidate_scores(weights: dict[str, Array], features: PostFeatures) -> Float[Array, "*b K"]:
    """The weighted score ``[K]`` for the class weights."""
    return features.raw * weights["task_weights"][features.gripper]
