"""Gradient tuning of planner cost weights against simulated outcomes (issue 16).

The objective, "the chosen grasp succeeds", made differentiable:

1. Candidates. A planner plans K grasps per scene with the current weights; its
   ``plan_with_features`` (or ``PlanResult.info``) also gives each candidate's cost
   features, from which ``candidate_scores(weights, features)`` (a pure function in
   ``jaxgrasp/planners/<name>/tuning.py``) recomputes the planner's own score for any
   weights: J_G for planar_slices, -(a sigma_g + b theta_n + c d_cm) for quadtree, -m of
   distance A or B for templates, the post-processed score for industrial.
2. Outcomes. Each candidate is simulated ONCE (MuJoCo C, :func:`jaxgrasp.sim.evaluate`)
   and its success (the papers' rule or the strict rule, chosen by ``rule``) is cached by
   the candidate's pose (:class:`OutcomeCache`). As the weights move, the planner's
   candidate set moves: every ``refresh_every`` steps :func:`tune` calls ``refresh`` (from
   :func:`make_refresher`), which plans again with the current weights and simulates only
   the candidates not seen before.
3. Selection. Per scene the valid candidates' scores are standardised (mean 0, standard
   deviation 1 over the valid ones, so that one temperature serves every planner whatever
   the scale of its cost; the weights' overall scale is then free, and the regulariser
   fixes it) and a softmax at ``temperature`` gives the probability of choosing each one.
   The objective is the expected success ``E = sum_k p_k success_k``, averaged over the
   scenes (a scene without a valid candidate counts 0 and gives no gradient).
4. Regulariser. The weights are optimised as ``u = (w - w_paper) / |w_paper|`` (1 in
   place of a zero weight; every weight on one footing: k0 = 500, theta = 1 and the
   discount scale of 1 cm alike), and the loss is
   ``-mean(E) + regularization * mean(u^2)``, which keeps them near the paper's.

:func:`tune` runs an optax optimiser (any ``GradientTransformation``; schedules through
optax) with one jitted step per iteration over all training scenes at once (a ``vmap``
over scenes), projects the weights onto their feasible set after each step (the tuning
modules' ``project``), holds out a validation split (chosen with ``key``) and keeps the
weights of the best validation top-grasp success, stopping early when it has not improved
for ``patience`` evaluations. It is deterministic for a key: no other randomness, full
batches. Divisions and normalisations use the double ``jnp.where``, so gradients are finite
for empty candidate sets, a single candidate and ties.

Tuned weights are written as YAML (:func:`save_weights`, atomic, ``format_version``) and
read back by :func:`load_weights` / :func:`apply_weights` (``jaxgrasp plan --params``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jaxtyping import Bool, Float

from jaxgrasp import io
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial import tuning as industrial_tuning
from jaxgrasp.planners.planar_slices import tuning as planar_tuning
from jaxgrasp.planners.quadtree import tuning as quadtree_tuning
from jaxgrasp.planners.templates import tuning as templates_tuning
from jaxgrasp.types import Array, Grasps, Outcomes, PlanResult, pytree_dataclass

__all__ = [
    "FORMAT_VERSION",
    "RULES",
    "TUNABLE_PLANNERS",
    "CandidateSet",
    "OutcomeCache",
    "TuneHistory",
    "TuningSpec",
    "apply_weights",
    "collect_candidates",
    "default_optimizer",
    "load_weights",
    "make_refresher",
    "objective",
    "parse_scene_spec",
    "plan_with_weights",
    "prepare_scenes",
    "render_batch",
    "save_weights",
    "scene_set",
    "scene_objective",
    "simulate_candidates",
    "top_success",
    "tune",
    "tuning_spec",
]

FORMAT_VERSION = 1
"""Version of the tuned-weights YAML (:func:`save_weights`)."""

RULES = ("paper", "strict")
"""The success rule the objective counts: ``Outcomes.success_paper`` or ``success_strict``."""

_VAR_EPS = 1e-12


# ----------------------------------------------------------------------------- per planner


class TuningSpec(NamedTuple):
    """What tuning needs to know of one planner (from its ``tuning`` module).

    Attributes:
      name: registry name.
      fields: the tuned weights' names.
      tunable: ``params -> {name: array}``.
      with_tunable: ``(params, weights) -> params``.
      project: ``weights -> weights`` onto the feasible set.
      scores: ``(weights, features) -> [K]`` the planner's score (higher is better).
      plan_with_features: ``(params, inputs, key) -> (PlanResult, features)``, one scene.
    """

    name: str
    fields: tuple[str, ...]
    tunable: Callable[[Any], dict]
    with_tunable: Callable[[Any, dict], Any]
    project: Callable[[dict], dict]
    scores: Callable[[dict, Any], Array]
    plan_with_features: Callable[[Any, Any, Any], tuple[PlanResult, Any]]


def _from_info(planner: protocol.Planner, features_of):
    def run(params, inputs, key):
        result = planner.plan(params, inputs, key)
        return result, features_of(result)
    return run


TUNABLE_PLANNERS = ("planar_slices", "quadtree", "quadtree_image", "templates", "industrial")
"""Registry names :func:`tuning_spec` knows (the baselines have no paper cost weights)."""


@functools.cache
def tuning_spec(planner: protocol.Planner) -> TuningSpec:
    """The :class:`TuningSpec` of ``planner`` (a ``Planner`` value); ValueError if it has none."""
    if not isinstance(planner, protocol.Planner):
        raise TypeError(f"planner must be a Planner value, got {type(planner).__name__}")
    name, config = planner.name, planner.config
    if name == "planar_slices":
        return TuningSpec(name, planar_tuning.TUNED_FIELDS, planar_tuning.tunable,
                          planar_tuning.with_tunable, planar_tuning.project,
                          planar_tuning.candidate_scores,
                          functools.partial(planar_tuning.plan_with_features, config=config))
    if name in ("quadtree", "quadtree_image"):
        return TuningSpec(name, quadtree_tuning.TUNED_FIELDS, quadtree_tuning.tunable,
                          quadtree_tuning.with_tunable, quadtree_tuning.project,
                          quadtree_tuning.candidate_scores,
                          _from_info(planner, quadtree_tuning.features_of))
    if name == "templates":
        return TuningSpec(name, templates_tuning.TUNED_FIELDS, templates_tuning.tunable,
                          templates_tuning.with_tunable, templates_tuning.project,
                          functools.partial(templates_tuning.candidate_scores,
                                            distance=config.distance),
                          functools.partial(templates_tuning.plan_with_features,
                                            config=config))
    if name == "industrial":
        return TuningSpec(name, industrial_tuning.TUNED_FIELDS, industrial_tuning.tunable,
                          industrial_tuning.with_tunable, industrial_tuning.project,
                          industrial_tuning.candidate_scores,
                          _from_info(planner, industrial_tuning.features_of))
    raise ValueError(f"planner: {name!r} has no tunable cost weights; tunable: "
                     f"{', '.join(TUNABLE_PLANNERS)}")


# ----------------------------------------------------------------------------- data


@pytree_dataclass
class CandidateSet:
    """K candidates of S scenes, as tuning sees them.

    Attributes:
      features: the planner's feature pytree, leaves ``[S, K, ...]``.
      valid: ``[S, K]`` the planner returned the candidate as valid.
      grasps: the candidates ``[S, K]`` (what the simulator rolls out), or None.
    """

    features: Any
    valid: Bool[Array, "S K"]
    grasps: Grasps | None = None

    @property
    def num_scenes(self) -> int:
        return int(self.valid.shape[0])


def _success_of(outcomes: Outcomes | Array, rule: str) -> Array:
    """Float32 success ``[S, K]`` from Outcomes (under ``rule``) or a 0/1 array."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    if isinstance(outcomes, Outcomes):
        outcomes = outcomes.success_paper if rule == "paper" else outcomes.success_strict
    return jnp.asarray(outcomes, jnp.float32)


# ----------------------------------------------------------------------------- objective


def scene_objective(scores: Float[Array, " K"], valid: Bool[Array, " K"],
                    success: Float[Array, " K"], *, temperature: float) -> Float[Array, ""]:
    """Expected success of one scene under softmax selection (0 without a valid candidate).

    Scores are standardised over the valid candidates (double-where guarded: one valid
    candidate, ties and none all give finite values and gradients), then
    ``p = softmax(z / temperature)`` over the valid ones.
    """
    valid = valid & jnp.isfinite(scores)
    count = jnp.sum(valid)
    any_valid = count > 0
    n = jnp.maximum(count, 1).astype(jnp.float32)
    s = jnp.where(valid, scores, 0.0)
    mean = jnp.sum(s) / n
    centred = jnp.where(valid, s - mean, 0.0)
    var = jnp.sum(centred * centred) / n
    spread = var > _VAR_EPS
    std = jnp.sqrt(jnp.where(spread, var, 1.0))
    z = jnp.where(spread, centred / std, 0.0)
    logits = jnp.where(valid, z / temperature, -jnp.inf)
    logits = jnp.where(any_valid, logits, 0.0)
    p = jax.nn.softmax(logits)
    return jnp.where(any_valid, jnp.sum(jnp.where(valid, p * success, 0.0)), 0.0)


def _scale(anchor: dict) -> dict:
    """|w_paper|, or 1 where the paper's weight is 0 (each weight in its own units)."""
    return {k: jnp.where(jnp.abs(v) > 0, jnp.abs(v), 1.0) for k, v in anchor.items()}


def _to_u(weights: dict, anchor: dict) -> dict:
    scale = _scale(anchor)
    return {k: (weights[k] - anchor[k]) / scale[k] for k in anchor}


def _to_w(u: dict, anchor: dict) -> dict:
    scale = _scale(anchor)
    return {k: anchor[k] + u[k] * scale[k] for k in anchor}


def objective(spec: TuningSpec, weights: dict, anchor: dict, features: Any,
              valid: Array, success: Array, *, temperature: float,
              regularization: float) -> tuple[Array, dict]:
    """The loss ``-mean_s E_s + regularization * mean(u^2)`` and its parts (pure).

    Args:
      spec: the planner's :class:`TuningSpec`.
      weights: the tuned weights (``spec.tunable`` of the params).
      anchor: the paper's weights (the regulariser's centre).
      features: leaves ``[S, K, ...]``; valid ``[S, K]``; success ``[S, K]`` float.
      temperature: softmax temperature on standardised scores.
      regularization: weight of the regulariser.
    Returns:
      (loss, {"expected_success": [], "regularizer": []}).
    """
    scores = jax.vmap(lambda f: spec.scores(weights, f))(features)
    per_scene = jax.vmap(functools.partial(scene_objective, temperature=temperature))(
        scores, valid, success)
    u = _to_u(weights, anchor)
    leaves = [jnp.ravel(v) for v in u.values()]
    reg = jnp.mean(jnp.concatenate(leaves) ** 2)
    expected = jnp.mean(per_scene)
    return -expected + regularization * reg, {"expected_success": expected, "regularizer": reg}


def top_success(spec: TuningSpec, weights: dict, features: Any, valid: Array,
                success: Array) -> Array:
    """Success ``[S]`` of each scene's top-scoring valid candidate (0 without one)."""
    scores = jax.vmap(lambda f: spec.scores(weights, f))(features)
    ok = valid & jnp.isfinite(scores)
    best = jnp.argmax(jnp.where(ok, scores, -jnp.inf), -1)
    hit = jnp.take_along_axis(success, best[:, None], -1)[:, 0]
    return jnp.where(jnp.any(ok, -1), hit, 0.0)


# ----------------------------------------------------------------------------- tune


class TuneHistory(NamedTuple):
    """What :func:`tune` did, one entry per step (numpy arrays) and the choice it made.

    Attributes:
      step: ``[N]`` steps run; loss, expected_success (train, soft), regularizer ``[N]``.
      eval_step: ``[E]`` steps at which validation ran; val_expected_success,
        val_top_success (top-grasp success on the validation scenes' cached outcomes),
        train_top_success ``[E]``.
      best_step: the step whose weights were returned (0: the starting weights).
      stopped_early: the patience ran out before ``steps``.
      refreshes: steps at which the candidates were refreshed.
      num_train, num_val: scenes in each split.
    """

    step: np.ndarray
    loss: np.ndarray
    expected_success: np.ndarray
    regularizer: np.ndarray
    eval_step: np.ndarray
    val_expected_success: np.ndarray
    val_top_success: np.ndarray
    train_top_success: np.ndarray
    best_step: int
    stopped_early: bool
    refreshes: tuple[int, ...]
    num_train: int
    num_val: int


def default_optimizer(steps: int, *, learning_rate: float = 0.05) -> optax.GradientTransformation:
    """Adam with a cosine decay of ``learning_rate`` over ``steps`` (a 5 % linear warm-up)."""
    warmup = max(1, steps // 20)
    schedule = optax.warmup_cosine_decay_schedule(0.0, learning_rate, warmup,
                                                  max(steps, warmup + 1))
    return optax.adam(schedule)


def _split(key, num: int, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Train and validation scene indices (a permutation from ``key``)."""
    num_val = int(round(num * fraction)) if num >= 2 else 0
    num_val = min(max(num_val, 1 if fraction > 0 and num >= 2 else 0), num - 1)
    order = np.asarray(jax.random.permutation(key, num))
    return np.sort(order[num_val:]), np.sort(order[:num_val])


def _take(tree, index):
    return jax.tree.map(lambda x: x[index], tree)


@functools.lru_cache(maxsize=16)
def _step_fns(spec: TuningSpec, optimizer: optax.GradientTransformation, temperature: float,
              regularization: float):
    """The jitted update and evaluation of one planner (cached per settings)."""

    def loss_fn(u, anchor, features, valid, success):
        w = spec.project(_to_w(u, anchor))
        return objective(spec, w, anchor, features, valid, success, temperature=temperature,
                         regularization=regularization)

    @jax.jit
    def step(u, opt_state, anchor, features, valid, success):
        (loss, aux), grad = jax.value_and_grad(loss_fn, has_aux=True)(
            u, anchor, features, valid, success)
        updates, opt_state = optimizer.update(grad, opt_state, u)
        u = optax.apply_updates(u, updates)
        u = _to_u(spec.project(_to_w(u, anchor)), anchor)
        return u, opt_state, loss, aux

    @jax.jit
    def evaluate(u, anchor, features, valid, success):
        w = spec.project(_to_w(u, anchor))
        _, aux = objective(spec, w, anchor, features, valid, success, temperature=temperature,
                           regularization=regularization)
        return aux["expected_success"], jnp.mean(top_success(spec, w, features, valid,
                                                             success))

    return step, evaluate


def _check_data(scenes: CandidateSet, success: Array) -> None:
    if not isinstance(scenes, CandidateSet):
        raise TypeError(f"scenes must be a CandidateSet, got {type(scenes).__name__}")
    if scenes.valid.ndim != 2:
        raise ValueError(f"scenes.valid must be [S, K], got shape {scenes.valid.shape}")
    if success.shape != scenes.valid.shape:
        raise ValueError(f"outcomes must be [S, K] = {tuple(scenes.valid.shape)}, got "
                         f"{tuple(success.shape)}")
    if not bool(jnp.all(jnp.isfinite(success))):
        raise ValueError("outcomes must be finite")


def tune(planner: protocol.Planner, params: Any, scenes: CandidateSet,
         outcomes: Outcomes | Array, *, optimizer: optax.GradientTransformation | None = None,
         steps: int, key: Array, rule: str = "paper", temperature: float = 0.3,
         regularization: float = 0.01, validation_fraction: float = 0.25,
         eval_every: int = 5, patience: int = 10, anchor: Any = None,
         refresh: Callable[[Any, Array], tuple[CandidateSet, Any]] | None = None,
         refresh_every: int = 0, callback: Callable[[int, dict], None] | None = None,
         ) -> tuple[Any, TuneHistory]:
    """Tunes ``planner``'s cost weights for "the chosen grasp succeeds" (module docstring).

    Args:
      planner: a tunable :class:`~jaxgrasp.planners.protocol.Planner` (:func:`tuning_spec`).
      params: the starting params (the planner's pytree; e.g. ``planner.init_params()``).
      scenes: :class:`CandidateSet` of S scenes x K candidates (:func:`collect_candidates`).
      outcomes: the candidates' :class:`~jaxgrasp.types.Outcomes` ``[S, K]`` or a 0/1
        success array ``[S, K]`` (:func:`simulate_candidates`).
      optimizer: an optax optimiser (default :func:`default_optimizer` of ``steps``).
      steps: most optimisation steps (>= 1).
      key: PRNG key (the validation split; passed on to ``refresh``).
      rule: ``"paper"`` or ``"strict"``, the success rule that counts.
      temperature: softmax temperature on standardised scores (> 0).
      regularization: weight of the pull towards the paper's weights (>= 0).
      validation_fraction: share of the scenes held out for early stopping, in [0, 1).
      eval_every: steps between validation evaluations.
      patience: evaluations without improvement before stopping (>= 1).
      anchor: the params the regulariser pulls towards (default ``planner.init_params()``).
      refresh: ``(params, key) -> (CandidateSet, outcomes)`` (:func:`make_refresher`),
        called every ``refresh_every`` steps (0: never) with the current params; the
        candidate set must keep its shape.
      callback: ``(step, metrics) -> None`` after each step (a progress bar).
    Returns:
      (params with the best validation weights, :class:`TuneHistory`).
    """
    spec = tuning_spec(planner)
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    if not (isinstance(temperature, int | float) and temperature > 0):
        raise ValueError(f"temperature must be > 0, got {temperature!r}")
    if not (isinstance(regularization, int | float) and regularization >= 0):
        raise ValueError(f"regularization must be >= 0, got {regularization!r}")
    if not 0 <= validation_fraction < 1:
        raise ValueError(f"validation_fraction must be in [0, 1), got {validation_fraction!r}")
    if eval_every < 1 or patience < 1:
        raise ValueError(f"eval_every and patience must be >= 1, got {eval_every}, {patience}")
    if refresh_every < 0 or (refresh_every and refresh is None):
        raise ValueError("refresh_every: needs a refresh function and must be >= 0")
    success = _success_of(outcomes, rule)
    _check_data(scenes, success)
    optimizer = default_optimizer(steps) if optimizer is None else optimizer
    anchor_w = spec.tunable(planner.init_params() if anchor is None else anchor)
    start_w = spec.project(spec.tunable(params))
    key_split, key_refresh = jax.random.split(key)
    train, val = _split(key_split, scenes.num_scenes, validation_fraction)
    if val.size == 0:
        val = train
    step_fn, eval_fn = _step_fns(spec, optimizer, float(temperature), float(regularization))

    def split_data(data: CandidateSet, succ):
        return ((_take(data.features, train), data.valid[train], succ[train]),
                (_take(data.features, val), data.valid[val], succ[val]))

    train_data, val_data = split_data(scenes, success)
    u = _to_u(start_w, anchor_w)
    opt_state = optimizer.init(u)
    log = {k: [] for k in ("step", "loss", "expected_success", "regularizer")}
    evals = {k: [] for k in ("eval_step", "val_expected_success", "val_top_success",
                             "train_top_success")}

    def run_eval(step, u):
        val_soft, val_top = eval_fn(u, anchor_w, *val_data)
        _, train_top = eval_fn(u, anchor_w, *train_data)
        evals["eval_step"].append(step)
        evals["val_expected_success"].append(float(val_soft))
        evals["val_top_success"].append(float(val_top))
        evals["train_top_success"].append(float(train_top))
        return (float(val_top), float(val_soft))

    best = (run_eval(0, u), 0, u)
    stale, stopped, refreshes = 0, False, []
    for step in range(1, steps + 1):
        if refresh_every and step > 1 and (step - 1) % refresh_every == 0:
            current = spec.with_tunable(params, spec.project(_to_w(u, anchor_w)))
            fresh, fresh_outcomes = refresh(current, jax.random.fold_in(key_refresh, step))
            fresh_success = _success_of(fresh_outcomes, rule)
            _check_data(fresh, fresh_success)
            train_data, val_data = split_data(fresh, fresh_success)
            refreshes.append(step)
            best = (run_eval(step - 1, best[2]), best[1], best[2])  # rescore the best
        u, opt_state, loss, aux = step_fn(u, opt_state, anchor_w, *train_data)
        metrics = {"loss": float(loss), "expected_success": float(aux["expected_success"]),
                   "regularizer": float(aux["regularizer"])}
        if not math.isfinite(metrics["loss"]):
            raise FloatingPointError(f"tune: the loss became {metrics['loss']} at step {step}")
        log["step"].append(step)
        for k, v in metrics.items():
            log[k].append(v)
        if step % eval_every == 0 or step == steps:
            score = run_eval(step, u)
            metrics["val_top_success"] = score[0]
            if score > best[0]:
                best, stale = (score, step, u), 0
            else:
                stale += 1
                if stale >= patience:
                    stopped = True
        if callback is not None:
            callback(step, metrics)
        if stopped:
            break
    best_w = spec.project(_to_w(best[2], anchor_w))
    history = TuneHistory(
        step=np.asarray(log["step"], np.int32), loss=np.asarray(log["loss"]),
        expected_success=np.asarray(log["expected_success"]),
        regularizer=np.asarray(log["regularizer"]),
        eval_step=np.asarray(evals["eval_step"], np.int32),
        val_expected_success=np.asarray(evals["val_expected_success"]),
        val_top_success=np.asarray(evals["val_top_success"]),
        train_top_success=np.asarray(evals["train_top_success"]),
        best_step=int(best[1]), stopped_early=stopped, refreshes=tuple(refreshes),
        num_train=int(train.size), num_val=int(val.size))
    return spec.with_tunable(params, best_w), history


# ----------------------------------------------------------------------------- candidates


@functools.lru_cache(maxsize=16)
def _batched_features(spec: TuningSpec):
    """jit(vmap(plan_with_features)) over a flat scene axis (one key per scene)."""

    def run(params, inputs, key):
        n = inputs.batch_shape[0]
        keys = jax.random.split(key, n)
        return jax.vmap(spec.plan_with_features, in_axes=(None, 0, 0))(params, inputs, keys)

    return jax.jit(run)


def collect_candidates(planner: protocol.Planner, params: Any, inputs: Any, *, key: Array
                       ) -> tuple[CandidateSet, PlanResult]:
    """Plans every scene of ``inputs`` (batch shape ``[S]``) and gathers the features.

    Returns:
      (:class:`CandidateSet` ``[S, K]`` with the grasps, the :class:`PlanResult` ``[S]``).
    """
    spec = tuning_spec(planner)
    if len(inputs.batch_shape) != 1:
        raise ValueError(f"inputs must have one batch axis (scenes), got batch shape "
                         f"{inputs.batch_shape}")
    result, features = _batched_features(spec)(params, inputs, key)
    return CandidateSet(features=features, valid=result.grasps.valid,
                        grasps=result.grasps), result


class OutcomeCache:
    """Simulated success per candidate, keyed by scene and the grasp's pose (1 mm, 1e-3).

    Each candidate is simulated once: a refresh that plans the same grasp again reads its
    outcome here. ``hits`` and ``misses`` count lookups.
    """

    def __init__(self) -> None:
        self._table: dict[tuple, tuple[bool, bool]] = {}
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(scene_index: int, grasps: Grasps, k: int) -> tuple:
        pos = np.round(np.asarray(grasps.position[k], np.float64) * 1000).astype(np.int64)
        quat = np.round(np.asarray(grasps.quaternion[k], np.float64) * 1000).astype(np.int64)
        width = int(round(float(grasps.width[k]) * 1000))
        fingers = () if grasps.fingers is None else tuple(
            np.round(np.asarray(grasps.fingers[k]) * 1000).astype(np.int64).tolist())
        return (scene_index, *pos.tolist(), *quat.tolist(), width, fingers)

    def __len__(self) -> int:
        return len(self._table)

    def get(self, key):
        value = self._table.get(key)
        if value is None:
            self.misses += 1
        else:
            self.hits += 1
        return value

    def put(self, key, value: tuple[bool, bool]) -> None:
        self._table[key] = value


def simulate_candidates(scenes: Sequence[Any], candidates: CandidateSet, *, gripper: Any,
                        cache: OutcomeCache | None = None, sim_config: Any = None,
                        backend: str = "mujoco") -> tuple[np.ndarray, np.ndarray]:
    """Success ``[S, K]`` (papers' rule, strict rule) of every valid candidate (host side).

    Candidates already in ``cache`` are not simulated again; invalid ones count 0. Uses
    :func:`jaxgrasp.sim.evaluate` (MuJoCo C by default), one scene at a time.
    """
    from jaxgrasp.sim import evaluate

    grasps = jax.tree.map(np.asarray, candidates.grasps)
    valid = np.asarray(candidates.valid)
    num, k = valid.shape
    if len(scenes) != num:
        raise ValueError(f"scenes: {len(scenes)} scene specs for {num} candidate sets")
    cache = OutcomeCache() if cache is None else cache
    paper = np.zeros((num, k), bool)
    strict = np.zeros((num, k), bool)
    for s in range(num):
        g = jax.tree.map(lambda x, s=s: x[s], grasps)
        todo = np.zeros(k, bool)
        keys = [None] * k
        for j in range(k):
            if not valid[s, j]:
                continue
            keys[j] = cache.key(s, g, j)
            hit = cache.get(keys[j])
            if hit is None:
                todo[j] = True
            else:
                paper[s, j], strict[s, j] = hit
        if todo.any():
            out = evaluate(scenes[s], g.replace(valid=jnp.asarray(todo)), gripper=gripper,
                           config=sim_config, backend=backend)
            sp, ss = np.asarray(out.success_paper), np.asarray(out.success_strict)
            for j in np.flatnonzero(todo):
                paper[s, j], strict[s, j] = bool(sp[j]), bool(ss[j])
                cache.put(keys[j], (bool(paper[s, j]), bool(strict[s, j])))
    return paper, strict


def make_refresher(planner: protocol.Planner, inputs: Any, scenes: Sequence[Any], *,
                   gripper: Any, rule: str = "paper", cache: OutcomeCache | None = None,
                   sim_config: Any = None) -> Callable[[Any, Array], tuple[CandidateSet, Any]]:
    """``refresh(params, key)`` for :func:`tune`: plan again, simulate only new candidates."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    cache = OutcomeCache() if cache is None else cache

    def refresh(params, key):
        candidates, _ = collect_candidates(planner, params, inputs, key=key)
        paper, strict = simulate_candidates(scenes, candidates, gripper=gripper, cache=cache,
                                            sim_config=sim_config)
        return candidates, (paper if rule == "paper" else strict).astype(np.float32)

    refresh.cache = cache  # type: ignore[attr-defined]
    return refresh


# ----------------------------------------------------------------------------- YAML


def _plain(value: Array) -> float | list:
    arr = np.asarray(value, np.float64)
    return float(arr) if arr.ndim == 0 else arr.tolist()


def save_weights(path: str | Path, planner: protocol.Planner, params: Any, *,
                 metadata: dict | None = None) -> Path:
    """Writes ``planner``'s tuned weights as YAML (atomic, with ``format_version``).

    The file: ``format_version``, ``planner`` (registry name), ``weights`` (name: number or
    list) and ``metadata`` (free-form: gripper, steps, success before and after...).
    """
    import yaml

    spec = tuning_spec(planner)
    weights = spec.tunable(params)
    if not all(bool(np.all(np.isfinite(np.asarray(v)))) for v in weights.values()):
        raise ValueError("params: the weights to save are not all finite")
    data = {"format_version": FORMAT_VERSION, "planner": spec.name,
            "weights": {k: _plain(v) for k, v in weights.items()},
            "metadata": dict(metadata or {})}
    return io.atomic_write_text(path, yaml.safe_dump(data, sort_keys=False))


def load_weights(path: str | Path) -> tuple[str, dict[str, np.ndarray]]:
    """Reads a :func:`save_weights` file: (planner name, weights as float32 arrays)."""
    from jaxgrasp.config import load_yaml

    path = Path(path)
    data = load_yaml(path, what="params")  # the one YAML loader: names the argument and the file
    if "weights" not in data or "planner" not in data:
        raise ValueError(f"params: {path} is not a tuned-weights file (needs planner, weights)")
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"params: {path} has format_version {data.get('format_version')!r}, "
                         f"this jaxgrasp reads {FORMAT_VERSION}")
    weights = {}
    for name, value in dict(data["weights"]).items():
        arr = np.asarray(value, np.float32)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"params: weight {name!r} in {path} is not finite")
        weights[str(name)] = arr
    return str(data["planner"]), weights


def apply_weights(planner: protocol.Planner, params: Any, path: str | Path) -> Any:
    """``params`` with the weights of the YAML at ``path`` (for ``jaxgrasp plan --params``).

    Raises:
      ValueError naming ``params``: the file is for another planner, or its weights are not
      this planner's (a missing or unknown name, a wrong shape).
    """
    spec = tuning_spec(planner)
    name, weights = load_weights(path)
    if name != spec.name:
        raise ValueError(f"params: {path} holds weights for {name!r}, not {spec.name!r}")
    current = spec.tunable(params)
    if set(weights) != set(current):
        raise ValueError(f"params: {path} names weights {sorted(weights)}, {spec.name} tunes "
                         f"{sorted(current)}")
    for k, v in current.items():
        if np.shape(weights[k]) != np.shape(v):
            raise ValueError(f"params: weight {k!r} has shape {np.shape(weights[k])}, "
                             f"expected {np.shape(v)}")
    return spec.with_tunable(params, {k: jnp.asarray(v) for k, v in weights.items()})


# ----------------------------------------------------------------------------- scene sets


def parse_scene_spec(spec: str) -> tuple[Path | str, int]:
    """``"PATH.yaml[:N]"`` or ``"LAYOUT[:N]"`` (a ``configs/scenes`` name) -> (source, N).

    N (default 16) scenes are drawn from the scene config with seeds ``seed, seed + 1, ...``.
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"scenes: expected PATH.yaml[:N] or NAME[:N], got {spec!r}")
    source, _, count = spec.rpartition(":") if ":" in spec else (spec, "", "16")
    try:
        num = int(count)
    except ValueError:
        raise ValueError(f"scenes: the count after ':' must be an integer, got {count!r}") from None
    if num < 1:
        raise ValueError(f"scenes: the count must be >= 1, got {num}")
    return source, num


def scene_set(spec: str, *, offset: int = 0) -> list[Any]:
    """The settled scenes of a scene spec (:func:`parse_scene_spec`), seeds from ``offset``.

    Held-out scenes are the same spec at another ``offset`` (seeds never used in tuning).
    """
    from jaxgrasp.config import config_dir, load_yaml
    from jaxgrasp.scene.sampler import scene_from_config

    source, num = parse_scene_spec(spec)
    path = Path(source)
    if path.suffix not in (".yaml", ".yml"):
        path = config_dir() / "scenes" / f"{source}.yaml"
    config = load_yaml(path, what="scenes")
    if "layout" not in config:
        raise ValueError(f"scenes: {path} must be a sampled scene config (with 'layout')")
    seed = int(config.get("seed", 0))
    return [scene_from_config({**config, "seed": seed + offset + i}) for i in range(num)]


def prepare_scenes(planner: protocol.Planner, scenes: Sequence[Any], *, gripper: Any,
                   renderer: str = "mujoco") -> Any:
    """Renders each scene and runs the planner's ``prepare`` on the stack (depth planners).

    ``renderer="mujoco"`` (default) renders with MuJoCo C's OpenGL depth
    (:func:`~jaxgrasp.scene.render.render_depth_mujoco`, EGL headless; within 1 mm of
    ``mjx.ray``, ``tests/test_render.py``): scenes of different objects are different MJX
    models, and ``mjx.ray`` (``renderer="mjx"``) compiles once per model, which dominated
    a tuning run on 2 CPU cores. Returns the planner's inputs with batch shape ``[S]``.
    """
    return planner.prepare(render_batch(scenes, renderer=renderer), gripper=gripper)


def render_batch(scenes: Sequence[Any], *, renderer: str = "mujoco") -> Any:
    """The scenes' depth maps as one ``DepthBatch`` ``[S, H, W]`` (see :func:`prepare_scenes`)."""
    from jaxgrasp.scene.render import camera_from_spec, render_depth_mujoco, render_scene
    from jaxgrasp.types import DepthBatch

    if renderer not in ("mujoco", "mjx"):
        raise ValueError(f"renderer must be 'mujoco' or 'mjx', got {renderer!r}")
    if renderer == "mjx":
        batches = [render_scene(s).replace(segmentation=None) for s in scenes]
    else:
        batches = [DepthBatch(depth=jnp.asarray(render_depth_mujoco(s)),
                              camera=camera_from_spec(s.camera)) for s in scenes]
    shapes = {tuple(np.shape(b.depth)) for b in batches}
    if len(shapes) != 1:
        raise ValueError(f"scenes: every scene must have the same camera size, got {shapes}")
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *batches)


def plan_with_weights(name: str, path: str | Path, batch: Any, *, gripper: Any, key: Array,
                      num_grasps: int = 16, **options: Any) -> PlanResult:
    """:func:`jaxgrasp.planners.plan_from_depth` with the tuned weights of the YAML ``path``.

    The registry's planner for ``num_grasps`` (``options`` go to its ``prepare``, e.g.
    ``library=`` for templates), its params with :func:`apply_weights`, then ``batched``.
    """
    entry = protocol.get_planner(name)
    planner = entry.make(entry.default_config(protocol.check_num_grasps(num_grasps)))
    params = apply_weights(planner, planner.init_params(), path)
    inputs = planner.prepare(batch, gripper=gripper, **options)
    return protocol.batched(planner)(params, inputs, key)
