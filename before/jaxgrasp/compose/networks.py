"""Seed 003's RBF networks trained on labels from the simulator (a composition).

Dini & Failli 2000, section 6.1 and Table 5: the example families of
:mod:`jaxgrasp.compose.labels` give potential grasps and their parameters
p1..p12; each is labelled (a user's CSV, or by default the measured expert of
:func:`~jaxgrasp.compose.labels.simulate_labels`: success rate under pose
perturbations in MuJoCo C, binned), a test split is held out, and one network per gripper
class of Table 5 (two-jaw, magnetic, vacuum) is trained with Fig. 7's procedure
(:func:`~jaxgrasp.planners.industrial.rbf.train_network`). Host-side and impure (simulation);
``experiments/seed003_case_study.py`` and ``python -m jaxgrasp.data.build`` both call
:func:`train_networks`.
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

__all__ = ["DEFAULT_CONFIG", "GRIPPERS", "PAPER_TABLE5", "TrainedNetworks", "train_and_score",
           "train_networks"]

GRIPPERS = ("two_jaw", "magnetic", "vacuum")
PAPER_TABLE5 = {  # gripper: (training set size, error goal, neuron limit, neurons reached)
    "two_jaw": (326, 4.0, 250, 191),
    "magnetic": (80, 1.0, 150, 64),
    "vacuum": (100, 1.0, 150, 85),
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


def train_networks(*, seed: int = 0, quick: bool = False, num_perturbations: int = 8,
                   heldout: float = 0.2, labels_csv: str | Path | None = None,
                   cache: str | Path | None = None, workers: int = 1,
                   config_path: str | Path = DEFAULT_CONFIG, max_examples: int | None = None,
                   progress=None) -> TrainedNetworks:
    """The Table 5 networks, from labels by simulation (or from a user's CSV).

    Args:
      seed: seeds everything: the examples' subsampling, the quick subsample
        (``np.random.default_rng(seed)``), the labels' perturbations and the training key
        ``jax.random.key(seed)`` (split per class into the held-out split and training).
      quick: fewer examples per class (120 two-jaw, 60 magnetic and vacuum) and at most 4
        perturbations.
      num_perturbations: rollouts per example for the simulated labels.
      heldout: test fraction per class (never seen in training).
      labels_csv: a user's labels (``example_id,gripper,label``) instead of the simulator.
      cache: labels cache CSV (simulated labels are read from and added to it); None = none.
      workers: simulator processes for the labels.
      config_path: ``configs/planners/industrial.yaml`` (Table 5's training settings).
      max_examples: a cap per class after ``quick`` (small builds for tests).
      progress: optional ``(done, total)`` callback while simulating.
    Returns:
      :class:`TrainedNetworks`.
    """
    if not 0.0 <= heldout < 1.0:
        raise ValueError(f"heldout must be in [0, 1), got {heldout}")
    objects = examples.example_objects()
    all_examples = examples.build_examples(objects, seed=seed)
    rng = np.random.default_rng(seed)
    chosen = []
    for g in GRIPPERS:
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
    if labels_csv is not None:
        labels = examples.load_labels_csv(labels_csv)
        chosen = [e for e in chosen if (e.example_id, e.gripper) in labels]
        source = f"user CSV {Path(labels_csv).name}"
    else:
        options = dict(num_perturbations=perturbations, seed=seed, workers=workers,
                       progress=progress)
        if cache is not None:
            labels = examples.cached_labels(chosen, objects, path=cache, **options)
        else:
            labels, _ = examples.simulate_labels(chosen, objects, **options)
        source = (f"simulator: success rate of {perturbations} perturbed rollouts per example "
                  "(jaxgrasp.sim.evaluate, MuJoCo C), binned by "
                  "jaxgrasp.compose.labels.BINS")
    training = load_planner_config(config_path)["training"]
    key = jax.random.key(seed)
    table5, held, nets, seconds, splits, used, levels = {}, {}, {}, {}, {}, {}, {}
    for g in GRIPPERS:
        exs = [e for e in chosen if e.gripper == g]
        if len(exs) < 2:
            raise ValueError(f"labels: class {g!r} has {len(exs)} labelled examples, need 2")
        x = np.array([e.parameters for e in exs], np.float32)
        y = np.array([labels[(e.example_id, e.gripper)] for e in exs])
        key, k_split, k_train = jax.random.split(key, 3)
        order = np.asarray(jax.random.permutation(k_split, len(exs)))
        n_test = int(round(heldout * len(exs)))
        test, pool = order[:n_test], order[n_test:]
        cfg = rbf.TrainConfig(**{**training.get("common", {}), **training[g]})
        cfg = dataclasses.replace(cfg, max_neurons=min(cfg.max_neurons, len(pool)))
        t1 = time.perf_counter()
        params, report, exact, within = train_and_score(k_train, x, y, pool, test, config=cfg)
        seconds[g] = time.perf_counter() - t1
        counts = np.bincount(y, minlength=9)[::2].tolist()[::-1]
        paper = PAPER_TABLE5[g]
        table5[g] = dict(pool=len(pool), training_set_size=report.training_set_size,
                         error_goal=cfg.error_goal, max_neurons=cfg.max_neurons,
                         neurons=report.neurons, sse=report.sse, sse_refined=report.sse_refined,
                         goal_reached=report.goal_reached, rounds=report.rounds,
                         validation_errors=list(report.validation_errors),
                         label_counts_optimum_to_bad=counts,
                         paper=dict(zip(("training_set_size", "error_goal", "max_neurons",
                                         "neurons"), paper)))
        majority = int(np.bincount(y[pool], minlength=9).argmax())
        baseline = float(np.mean(y[test] == majority)) if n_test else float("nan")
        held[g] = dict(test_examples=n_test, exact=exact, within_one_level=within,
                       majority_baseline=baseline, majority_label=rbf.JUDGEMENTS[majority],
                       spread=cfg.spread)
        nets[g] = params
        splits[g] = (test, pool)
        used[g] = exs
        levels[g] = y
    return TrainedNetworks(networks=nets, table5=table5, heldout=held, labels_source=source,
                           num_examples=len(chosen), train_seconds=seconds, splits=splits,
                           examples=used, levels=levels)
