"""Seed 003's RBF networks, trained on the expert rubric's labels or on the simulator's.

Dini & Failli 2000, section 6.1 and Table 5: the example families of
:mod:`jaxgrasp.compose.labels` give potential grasps and their parameters p1..p12; each is
labelled by one of two sources, reported separately:

* ``"rubric"`` (the default, the paper's procedure): the written-down expert judgement of
  :mod:`jaxgrasp.planners.industrial.rubric` from p1..p12 and the class (no simulation);
  the networks take p1..p12, as the paper's;
* ``"physics"``: the measured oracle of :func:`~jaxgrasp.compose.labels.simulate_labels`
  (success rate under pose perturbations in MuJoCo C, binned). Its labels follow absolute
  size and mass, which the per-object normalised p's hide, so its networks take
  :func:`~jaxgrasp.compose.labels.physics_inputs`: p1..p12 and three absolute inputs
  (sqrt(A), the jaw opening u, the part's mass);
* or a user's CSV (``labels_csv``), on p1..p12.

A test split (``heldout``) is held out per class and never seen in training; one network
per gripper class (all five: Table 5's two-jaw, magnetic and vacuum and the three-jaw and
expandable ones it leaves out "for brevity") is trained with Fig. 7's procedure
(:func:`~jaxgrasp.planners.industrial.rbf.train_network`). Host-side and impure (the physics
source simulates); ``experiments/seed003_case_study.py`` and ``python -m jaxgrasp.data.build``
both call :func:`train_networks`.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import numpy as np

from jaxgrasp.compose import labels as examples
from jaxgrasp.planners.industrial import rbf
from jaxgrasp.planners.industrial.config import load_planner_config
from jaxgrasp.planners.industrial.rules import GRIPPER_CLASSES

__all__ = ["DEFAULT_CONFIG", "GRIPPERS", "LABEL_SOURCES", "PAPER_TABLE5", "TrainedNetworks",
           "select_spread", "train_and_score", "train_networks"]

GRIPPERS = GRIPPER_CLASSES
LABEL_SOURCES = ("rubric", "physics")
PAPER_TABLE5 = {  # gripper: (training set size, error goal, neuron limit, neurons reached)
    "two_jaw": (326, 4.0, 250, 191),
    "magnetic": (80, 1.0, 150, 64),
    "vacuum": (100, 1.0, 150, 85),
    "three_jaw": (None, None, None, None),   # not in Table 5 ("for brevity")
    "expandable": (None, None, None, None),
}
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "planners" / "industrial.yaml"


@dataclasses.dataclass(frozen=True)
class TrainedNetworks:
    """What :func:`train_networks` made.

    Attributes:
      networks: ``{gripper class: RBFParams}``.
      table5: per class the training report next to the paper's Table 5 figures (no timings:
        the values depend only on the inputs).
      heldout: per class the held-out accuracy and the majority baseline.
      labels_source: how the labels were made (one line).
      source: ``"rubric"``, ``"physics"`` or ``"csv"``.
      inputs: per class the network inputs ``[N, D]`` of ``examples`` (D = 12, or 15 for
        the physics source).
      success_rates: ``{(example_id, gripper): rate}`` when the physics source ran, else {}.
      num_examples: examples labelled over all classes.
      train_seconds: per class wall-clock training time (kept apart from ``table5``).
      splits: per class ``(test, pool)`` example indices.
      examples: per class the examples used, in training order.
      levels: per class the label levels ``[N]``.
    """

    networks: dict
    table5: dict
    heldout: dict
    labels_source: str
    num_examples: int
    train_seconds: dict
    splits: dict
    examples: dict
    levels: dict
    source: str = "rubric"
    inputs: dict = dataclasses.field(default_factory=dict)
    success_rates: dict = dataclasses.field(default_factory=dict)


def train_and_score(key, x, y, pool, test, *, config: rbf.TrainConfig):
    """Trains on ``x[pool]``; returns (params, report, exact accuracy, within-one accuracy)."""
    params, report = rbf.train_network(key, x[pool], y[pool], config=config)
    if len(test) == 0:
        return params, report, float("nan"), float("nan")
    _, pred, _ = rbf.predict(params, x[test])
    pred = np.asarray(pred)
    exact = float(np.mean(pred == y[test]))
    within = float(np.mean(np.abs(pred - y[test]) <= 1))
    return params, report, exact, within


def _spread_rank(score, require_goal: bool):
    """Ranking key of one spread's ``(inner exact, neurons, goal reached)``."""
    exact, neurons, goal = score
    return (goal, exact, -neurons) if require_goal else (exact, -neurons)


def select_spread(key, x, y, pool, *, config: rbf.TrainConfig, spreads: tuple[float, ...],
                  fraction: float, require_goal: bool = True) -> tuple[rbf.TrainConfig, dict]:
    """The spread with the best exact accuracy on an inner validation split of ``pool``.

    The paper gives no spread. The pool (never the held-out test split) is split once:
    ``fraction`` of it validates, the rest trains with Fig. 7's procedure. With
    ``require_goal`` (the default, Table 5's termination) a spread whose network reaches the
    error goal comes first, then the inner exact accuracy, then fewer neurons; without it
    the inner accuracy alone decides (the wide spreads that generalise best stop on the
    neuron supply, above the goal: measured in README's seed 003 section).

    Returns:
      ``(config with the chosen spread, {spread: (inner exact, neurons, goal reached)})``.
    """
    pool = np.asarray(pool)
    order = np.asarray(jax.random.permutation(key, len(pool)))
    n_val = max(1, int(round(fraction * len(pool))))
    inner_val, inner_train = pool[order[:n_val]], pool[order[n_val:]]
    scores = {}
    for spread in spreads:
        cfg = dataclasses.replace(config, spread=float(spread),
                                  max_neurons=max(1, min(config.max_neurons, len(inner_train))))
        _, report, exact, _ = train_and_score(key, x, y, inner_train, inner_val, config=cfg)
        scores[float(spread)] = (exact, report.neurons, bool(report.goal_reached))
    # Table 5's error goal first, then inner accuracy, then fewer neurons
    best = max(scores, key=lambda s: _spread_rank(scores[s], require_goal))
    return dataclasses.replace(config, spread=best), {str(k): v for k, v in scores.items()}


def train_networks(*, seed: int = 0, labels: str = "rubric", quick: bool = False,
                   num_perturbations: int = 8, grippers: tuple[str, ...] = GRIPPERS,
                   heldout: float = 0.2, labels_csv: str | Path | None = None,
                   cache: str | Path | None = None, workers: int = 1,
                   config_path: str | Path = DEFAULT_CONFIG, max_examples: int | None = None,
                   choose_spread: bool = True, progress=None,
                   trained: dict | None = None) -> TrainedNetworks:
    """The Table 5 networks of every class, from the rubric, the simulator or a user's CSV.

    Args:
      labels: ``"rubric"`` (default) or ``"physics"``; ignored when ``labels_csv`` is given.
      grippers: the classes to train (default all five).
      seed: seeds everything: the examples' subsampling, the quick subsample
        (``np.random.default_rng(seed)``), the labels' perturbations and the training key
        ``jax.random.key(seed)`` (split per class into the held-out split and training).
      quick: fewer examples per class (120 two-jaw, 60 for the others) and at most 4
        perturbations.
      num_perturbations: rollouts per example for the simulated labels.
      heldout: test fraction per class (never seen in training).
      labels_csv: a user's labels (``example_id,gripper,label``) instead of the simulator.
      cache: labels cache CSV (simulated labels are read from and added to it); None = none.
      workers: simulator processes for the labels.
      config_path: ``configs/planners/industrial.yaml`` (Table 5's training settings).
      max_examples: a cap per class after ``quick`` (small builds for tests).
      choose_spread: choose each class's neuron spread among the YAML's
        ``training.selection.spreads`` on an inner split of the training pool
        (:func:`select_spread`); False: the YAML's ``spread``.
      progress: optional ``(done, total)`` callback while simulating.
      trained: ``{gripper: (RBFParams, metadata)}`` of networks made before by this function
        with the same arguments (``save_network``'s files): nothing is trained; the same
        held-out split is rebuilt and scored, and Table 5 comes from each file's recorded
        ``table5`` (so the held-out rank correlation can be reported without retraining).
    Returns:
      :class:`TrainedNetworks`.
    """
    if not 0.0 <= heldout < 1.0:
        raise ValueError(f"heldout must be in [0, 1), got {heldout}")
    if labels not in LABEL_SOURCES:
        raise ValueError(f"labels: unknown source {labels!r}; known: {LABEL_SOURCES}")
    unknown = sorted(set(grippers) - set(GRIPPER_CLASSES))
    if unknown or not grippers:
        raise ValueError(f"grippers: unknown or no classes {unknown}; known: {GRIPPER_CLASSES}")
    objects = examples.example_objects()
    all_examples = examples.build_examples(objects, seed=seed)
    rng = np.random.default_rng(seed)
    chosen = []
    for g in grippers:
        pool = [e for e in all_examples if e.gripper == g]
        caps = [len(pool)]
        if quick:
            caps.append(120 if g == "two_jaw" else 60)
        if max_examples is not None:
            caps.append(int(max_examples))
        cap = min(caps)
        if cap < len(pool):
            pool = [pool[i] for i in sorted(rng.choice(len(pool), cap, replace=False))]
        chosen.extend(pool)
    perturbations = min(4, num_perturbations) if quick else num_perturbations
    rates: dict = {}
    by_name = {o.name: o for o in objects}
    if labels_csv is not None:
        level_of = examples.load_labels_csv(labels_csv)
        chosen = [e for e in chosen if (e.example_id, e.gripper) in level_of]
        source = f"user CSV {Path(labels_csv).name}"
        kind = "csv"
    elif labels == "rubric":
        level_of = examples.rubric_labels(chosen)
        source = ("expert rubric (jaxgrasp.planners.industrial.rubric: the criteria of "
                  "sections 4-6 as a geometric-mean compromise times p12, nine levels)")
        kind = "rubric"
    else:
        # families without simulator primitives (our additions) have no physics label
        chosen = [e for e in chosen if by_name[e.object_name].geoms]
        options = dict(num_perturbations=perturbations, seed=seed, workers=workers,
                       progress=progress)
        if cache is not None:
            level_of, rates = examples.cached_labels(chosen, objects, path=cache,
                                                     with_rates=True, **options)
        else:
            level_of, rates = examples.simulate_labels(chosen, objects, **options)
        source = (f"physics oracle: success rate of {perturbations} perturbed rollouts per "
                  "example (jaxgrasp.sim.evaluate, MuJoCo C), binned by "
                  "jaxgrasp.compose.labels.BINS; inputs p1..p12 + sqrt(A), u, mass")
        kind = "physics"
    training = load_planner_config(config_path)["training"]
    key = jax.random.key(seed)
    table5, held, nets, seconds, splits, used, levels = {}, {}, {}, {}, {}, {}, {}
    inputs = {}
    for g in grippers:
        exs = [e for e in chosen if e.gripper == g]
        if len(exs) < 2:
            raise ValueError(f"labels: class {g!r} has {len(exs)} labelled examples, need 2")
        if kind == "physics":
            x = np.array([examples.physics_inputs(e, by_name[e.object_name]) for e in exs],
                         np.float32)
        else:
            x = np.array([e.parameters for e in exs], np.float32)
        y = np.array([level_of[(e.example_id, e.gripper)] for e in exs])
        key, k_split, k_train = jax.random.split(key, 3)
        order = np.asarray(jax.random.permutation(k_split, len(exs)))
        n_test = int(round(heldout * len(exs)))
        test, pool = order[:n_test], order[n_test:]
        cfg = rbf.TrainConfig(**{**training.get("common", {}), **training[g]})
        cfg = dataclasses.replace(cfg, max_neurons=max(1, min(cfg.max_neurons, len(pool))))
        t1 = time.perf_counter()
        selection = training.get("selection") or {}
        require_goal = bool(selection.get("require_goal", True))
        spread_scores = {}
        if choose_spread and selection.get("spreads") and len(pool) >= 10:
            key, k_sel = jax.random.split(key)  # drawn either way: the same later keys
        if trained is not None:
            params, meta = trained[g]
            _, pred, _ = rbf.predict(params, x[test])
            pred = np.asarray(pred)
            exact = float(np.mean(pred == y[test])) if n_test else float("nan")
            within = float(np.mean(np.abs(pred - y[test]) <= 1)) if n_test else float("nan")
            recorded = meta.get("heldout", {})
            cfg = dataclasses.replace(cfg, spread=float(recorded.get("spread", cfg.spread)))
            report = rbf.TrainReport(**{k: meta["table5"][k] for k in (
                "training_set_size", "neurons", "sse", "sse_refined", "goal_reached",
                "rounds")}, validation_errors=tuple(meta["table5"]["validation_errors"]),
                validation_sizes=(), refined_kept=bool(meta["table5"].get("refined_kept")))
            spread_scores = recorded.get("spread_selection", {})
        elif choose_spread and selection.get("spreads") and len(pool) >= 10:
            cfg, spread_scores = select_spread(k_sel, x, y, pool, config=cfg,
                                               spreads=tuple(selection["spreads"]),
                                               fraction=float(selection["inner_fraction"]),
                                               require_goal=require_goal)
        if trained is None:
            params, report, exact, within = train_and_score(k_train, x, y, pool, test,
                                                            config=cfg)
        # the final training must reach Table 5's goal: else the next spread in the inner
        # ranking (a training-set criterion; the test split decides nothing)
        ranking = [] if trained is not None or not require_goal else sorted(
            spread_scores, key=lambda k: _spread_rank(spread_scores[k], True), reverse=True)
        for alt in ranking[1:]:
            if report.goal_reached:
                break
            alt_cfg = dataclasses.replace(cfg, spread=float(alt))
            alt_out = train_and_score(k_train, x, y, pool, test, config=alt_cfg)
            if alt_out[1].goal_reached:
                cfg, (params, report, exact, within) = alt_cfg, alt_out
        seconds[g] = time.perf_counter() - t1
        counts = np.bincount(y, minlength=9)[::2].tolist()[::-1]
        paper = PAPER_TABLE5[g]
        table5[g] = dict(pool=len(pool), training_set_size=report.training_set_size,
                         error_goal=cfg.error_goal, max_neurons=cfg.max_neurons,
                         neurons=report.neurons, sse=report.sse, sse_refined=report.sse_refined,
                         goal_reached=report.goal_reached, rounds=report.rounds,
                         refined_kept=bool(report.refined_kept),
                         validation_errors=list(report.validation_errors),
                         label_counts_optimum_to_bad=counts,
                         paper=dict(zip(("training_set_size", "error_goal", "max_neurons",
                                         "neurons"), paper)))
        majority = int(np.bincount(y[pool], minlength=9).argmax())
        baseline = float(np.mean(y[test] == majority)) if n_test else float("nan")
        base_within = (float(np.mean(np.abs(y[test] - majority) <= 1)) if n_test
                       else float("nan"))
        balanced = float("nan")
        if n_test:
            # the mean over the test split's classes of the exact rate: the commonest-class
            # answer scores 1 / (classes present), whatever the imbalance
            _, pred, _ = rbf.predict(params, x[test])
            pred, truth = np.asarray(pred), y[test]
            balanced = float(np.mean([np.mean(pred[truth == c] == c) for c in np.unique(truth)]))
        held[g] = dict(test_examples=n_test, exact=exact, within_one_level=within,
                       balanced_exact=balanced,
                       balanced_majority=1.0 / len(np.unique(y[test])) if n_test else float("nan"),
                       majority_baseline=baseline, majority_within_one=base_within,
                       majority_label=rbf.JUDGEMENTS[majority],
                       spread=(cfg.spread if trained is None
                               else trained[g][1].get("heldout", {}).get("spread")),
                       spread_selection=spread_scores,
                       neurons_per_example=report.neurons / max(report.training_set_size, 1),
                       goal_reached=report.goal_reached)
        nets[g] = params
        splits[g] = (test, pool)
        used[g] = exs
        levels[g] = y
        inputs[g] = x
    return TrainedNetworks(networks=nets, table5=table5, heldout=held, labels_source=source,
                           num_examples=len(chosen), train_seconds=seconds, splits=splits,
                           examples=used, levels=levels, source=kind, inputs=inputs,
                           success_rates=rates)
