"""What gradient tuning needs from the planar-slices planner (seed 002): J_G from features.

J_G of a 6-DoF candidate (Klingbeil et al. 2011, section III-A, as :func:`..pairs.score_pairs`
computes it) is a sum over the pair model's points m (S_int, then S_ext):

    J_G = sum_m exists_m * (theta . f_m) / (1 + Delta_m / discount_scale)

with f_m the planar-grasp features of model point m, Delta_m its difference from the
pair's interpolation and ``exists_m`` whether a planar grasp exists there. Given the
features ``(f, Delta, exists)`` of a candidate, J_G is a smooth function of the weights
theta (``[3]``) and the discount scale (the paper's 1/(1 + Delta), made dimensionless by
``discount_scale``): :func:`candidate_scores`. :func:`plan_with_features` is the planner's
own ``plan`` that also returns the features of the K grasps it kept, so that a tuner can
rescore those candidates for new weights without planning again.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from jaxgrasp.perception.frames import result_in_camera_frame
from jaxgrasp.planners import protocol
from jaxgrasp.planners.planar_slices.config import PlanarSlicesConfig, PlanarSlicesParams
from jaxgrasp.planners.planar_slices.pairs import nms
from jaxgrasp.planners.planar_slices.plan import PlanarSlicesInputs, _finish_one, _pairs_one
from jaxgrasp.types import PlanResult

__all__ = [
    "TUNED_FIELDS",
    "PairFeatures",
    "candidate_scores",
    "plan_with_features",
    "project",
    "tunable",
    "with_tunable",
]

TUNED_FIELDS = ("theta", "discount_scale")
"""The weights gradient tuning moves: theta (``[3]``) and the discount scale (``[]``)."""

_MIN_DISCOUNT_SCALE = 1e-4  # metres: the planner floors the scale at 1e-6, tuning keeps it sane


class PairFeatures(NamedTuple):
    """The cost features of K candidates (pair model of M points each).

    Attributes:
      planar: ``[K, M, 3]`` planar-grasp features f at each model point.
      delta: ``[K, M]`` the paper's Delta (metres) at each model point.
      exists: ``[K, M]`` a planar grasp exists at the model point.
    """

    planar: Float[Array, "K M 3"]
    delta: Float[Array, "K M"]
    exists: Bool[Array, "K M"]


def tunable(params: PlanarSlicesParams) -> dict[str, Array]:
    """The tuned weights of ``params`` as a flat dict of float32 arrays."""
    return protocol.weights_of(params, TUNED_FIELDS)


def with_tunable(params: PlanarSlicesParams, weights: dict[str, Array]) -> PlanarSlicesParams:
    """``params`` with the tuned weights replaced."""
    return protocol.with_weights(params, TUNED_FIELDS, weights)


def project(weights: dict[str, Array]) -> dict[str, Array]:
    """Keeps the weights feasible: discount scale at least 0.1 mm (theta is free)."""
    return {**weights, "discount_scale": jnp.maximum(weights["discount_scale"],
                                                     _MIN_DISCOUNT_SCALE)}


def candidate_scores(weights: dict[str, Array], features: PairFeatures) -> Float[Array, "*b K"]:
    """J_G ``[K]`` of the candidates for the weights (any leading axes on the features)."""
    theta = weights["theta"]
    scale = jnp.maximum(weights["discount_scale"], 1e-6)
    ex = features.exists
    delta = jnp.where(ex, features.delta, 0.0)
    planar = jnp.where(ex[..., None], features.planar, 0.0)
    discount = jnp.where(ex, 1.0 / (1.0 + delta / scale), 0.0)
    return jnp.sum(jnp.einsum("...mf,f->...m", planar, theta) * discount, -1)


def plan_with_features(params: PlanarSlicesParams, inputs: PlanarSlicesInputs, key, *,
                       config: PlanarSlicesConfig) -> tuple[PlanResult, PairFeatures]:
    """:func:`..plan.plan_one` (the same grasps, bit for bit) and the kept grasps' features.

    Pure, one scene. ``candidate_scores(tunable(params), features)`` equals the returned
    grasps' scores where they are valid.
    """
    planar, pairs, frame = _pairs_one(params, inputs, key, config)
    result = _finish_one(planar, pairs, inputs.depth, inputs.camera, frame, config)
    if inputs.support is not None:
        result = result_in_camera_frame(result, inputs.support)
    index, _ = nms(pairs["score"], pairs["valid"], pairs["position"], pairs["rotation"],
                   config=config)
    features = PairFeatures(planar=pairs["model_features"][index],
                            delta=pairs["model_delta"][index],
                            exists=pairs["model_exists"][index])
    return result, features
