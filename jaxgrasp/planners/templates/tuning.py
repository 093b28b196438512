"""What gradient tuning needs from the template planner (seed 004): m from features.

The matching cost of a candidate heightmap c and its library entry l (Herzog et al. 2014,
eq. 6) is m = sigma / ([1 - exp(-k1 beta^2)] [1 - exp(-k2 gamma^2)]). With the tile types
held fixed, both distances are LINEAR in their weights:

- distance A (eqs. 1-4): sigma = o_sigma (w1 S_both + w2 (S_all - S_both)) / n^2, linear in
  (w1, w2) (o_sigma depends on the types only);
- distance B (eq. 5): kappa = k0 s_kappa + (k_s o_s + k_v o_v + k_o o_o + k_b o_b) / n^2,
  linear in (k_s, k_v, k_o, k_b, k0).

So each distance is ``phi . w`` with ``phi`` its value for the unit weight vectors
(computed once, with the planner's own distance code, :func:`candidate_features`), and
sigma, beta (the min over the entry's failures F_l of the candidate-failure distance) and
gamma (the min over F_l of the entry-failure distance) are smooth in w (beta and gamma
piecewise: a min). :func:`candidate_scores` gives -m, the planner's score, for new
weights; k1 and k2 move only where an entry has failures (else beta = gamma = inf and the
feedback factors are 1).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from jaxgrasp.planners import protocol
from jaxgrasp.planners.templates.config import TemplateConfig, TemplateParams
from jaxgrasp.planners.templates.distances import (
    _candidate_terms,
    _fast_distance,
    _feedback_factor,
    _type_counts,
)
from jaxgrasp.planners.templates.heightmap import Heightmap, apply_envelope
from jaxgrasp.planners.templates.plan import TemplateInputs, plan
from jaxgrasp.types import PlanResult

__all__ = [
    "DISTANCE_WEIGHTS",
    "TUNED_FIELDS",
    "MatchFeatures",
    "candidate_features",
    "candidate_scores",
    "plan_with_features",
    "project",
    "tunable",
    "with_tunable",
]

DISTANCE_WEIGHTS = {"A": ("w1", "w2"),
                    "B": ("k_surface", "k_void", "k_occlusion", "k_background", "k0")}
"""The weights each distance is linear in (the basis of :class:`MatchFeatures`)."""

TUNED_FIELDS = ("w1", "w2", "k_surface", "k_void", "k_occlusion", "k_background", "k0", "k1",
                "k2")
"""Every :class:`TemplateParams` weight (those of the unused distance get no gradient)."""


class MatchFeatures(NamedTuple):
    """Cost features of K candidates (their chosen entries), P failure slots.

    Attributes:
      sigma: ``[K, W]`` the candidate-entry distance at each unit weight (W = the distance's
        weights, :data:`DISTANCE_WEIGHTS`); inf rows: no surface in common.
      beta: ``[K, P, W]`` the candidate-failure distances at each unit weight.
      gamma: ``[K, P, W]`` the entry-failure distances at each unit weight.
      owned: ``[K, P]`` the failure slot is valid and belongs to the candidate's entry.
    """

    sigma: Float[Array, "K W"]
    beta: Float[Array, "K P W"]
    gamma: Float[Array, "K P W"]
    owned: Bool[Array, "K P"]


def tunable(params: TemplateParams) -> dict[str, Array]:
    """The tuned weights as a flat dict of float32 scalars."""
    return protocol.weights_of(params, TUNED_FIELDS)


def with_tunable(params: TemplateParams, weights: dict[str, Array]) -> TemplateParams:
    """``params`` with the tuned weights replaced."""
    return protocol.with_weights(params, TUNED_FIELDS, weights)


def project(weights: dict[str, Array]) -> dict[str, Array]:
    """Weights are non-negative (the paper's are); k1, k2 at least 1e-3."""
    out = {k: jnp.maximum(v, 0.0) for k, v in weights.items()}
    out["k1"] = jnp.maximum(out["k1"], 1e-3)
    out["k2"] = jnp.maximum(out["k2"], 1e-3)
    return out


def _basis(distance: str) -> list[TemplateParams]:
    """TemplateParams with one of the distance's weights 1 and every other weight 0."""
    zero = {k: jnp.float32(0.0) for k in TUNED_FIELDS}
    return [TemplateParams(**{**zero, name: jnp.float32(1.0)})
            for name in DISTANCE_WEIGHTS[distance]]


def candidate_features(inputs: TemplateInputs, result: PlanResult, *, distance: str
                       ) -> MatchFeatures:
    """The features of ONE scene's K planned candidates (``result`` from :func:`..plan.plan`).

    Uses ``result.info``'s ``candidate_heights``, ``candidate_types`` and ``entry`` and the
    library carried in ``inputs``; the distances are the planner's own
    (:func:`~jaxgrasp.planners.templates.distances._fast_distance`).
    """
    lib = inputs.library
    entry = result.info["entry"]
    cand = Heightmap(result.info["candidate_heights"], result.info["candidate_types"])
    env = lib.envelope
    masked = apply_envelope(Heightmap(lib.heights, lib.types), env)
    counts = _type_counts(masked.types)
    owner = lib.failure_entry
    fail_env = env[owner]  # [P, T]
    fails = apply_envelope(Heightmap(lib.failure_heights, lib.failure_types), fail_env)
    fail_counts = _type_counts(fails.types)
    terms = _candidate_terms(cand)  # [K, T]
    terms_kp = tuple(a[:, None, :] for a in terms)
    lib_of_fail = apply_envelope(Heightmap(lib.heights[owner], lib.types[owner]), fail_env)
    lib_terms = _candidate_terms(lib_of_fail)
    sig, bet, gam = [], [], []
    for basis in _basis(distance):
        sig.append(_fast_distance(terms, env[entry], Heightmap(masked.heights[entry],
                                                               masked.types[entry]),
                                  counts[entry], basis, distance))
        bet.append(_fast_distance(terms_kp, fail_env[None], Heightmap(fails.heights[None],
                                                                      fails.types[None]),
                                  fail_counts[None], basis, distance))
        gam.append(_fast_distance(lib_terms, fail_env, fails, fail_counts, basis, distance))
    gamma = jnp.broadcast_to(jnp.stack(gam, -1)[None], (*entry.shape, *owner.shape,
                                                        len(gam)))
    owned = lib.failure_valid[None, :] & (owner[None, :] == entry[:, None])
    return MatchFeatures(sigma=jnp.stack(sig, -1), beta=jnp.stack(bet, -1), gamma=gamma,
                         owned=owned)


def _min_distance(phi, owned, w):
    """min over the owned failure slots of phi . w (inf where none)."""
    finite = jnp.all(jnp.isfinite(phi), -1) & owned
    d = jnp.einsum("...pw,w->...p", jnp.where(finite[..., None], phi, 0.0), w)
    return jnp.min(jnp.where(finite, d, jnp.inf), -1)


def candidate_scores(weights: dict[str, Array], features: MatchFeatures, *, distance: str
                     ) -> Float[Array, "*b K"]:
    """-m ``[K]`` for the weights (-inf where sigma is inf: no grasp)."""
    w = jnp.stack([weights[name] for name in DISTANCE_WEIGHTS[distance]])
    finite = jnp.all(jnp.isfinite(features.sigma), -1)
    sigma = jnp.einsum("...w,w->...", jnp.where(finite[..., None], features.sigma, 0.0), w)
    beta = _min_distance(features.beta, features.owned, w)
    gamma = _min_distance(features.gamma, features.owned, w)
    m = sigma / (_feedback_factor(beta, weights["k1"]) * _feedback_factor(gamma, weights["k2"]))
    return jnp.where(finite, -m, -jnp.inf)


def plan_with_features(params: TemplateParams, inputs: TemplateInputs, key, *,
                       config: TemplateConfig) -> tuple[PlanResult, MatchFeatures]:
    """:func:`..plan.plan` and the features of its K candidates (pure, one scene)."""
    result = plan(params, inputs, key, config=config)
    return result, candidate_features(inputs, result, distance=config.distance)


