"""``jaxgrasp tune``: tune a planner's cost weights against simulated outcomes.

    jaxgrasp tune --planner planar_slices --scenes single:32 --gripper pr2 --steps 100

Samples the scenes of ``--scenes`` (``PATH.yaml[:N]`` or a ``configs/scenes`` name with a
count), renders them, plans K candidates with the paper's weights, simulates each once in
MuJoCo C, and runs :func:`jaxgrasp.compose.tune.tune` (softmax selection, expected success,
early stopping on a validation split, candidates refreshed every ``--refresh-every`` steps).
Writes ``OUT/weights.yaml`` (what ``jaxgrasp plan --params`` reads), ``OUT/history.json``
and ``OUT/learning_curve.png``; prints a JSON summary on stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

_PLANNERS = ("planar_slices", "quadtree", "templates")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tune", help="tune a planner's cost weights by gradient against simulated outcomes",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--planner", required=True, choices=_PLANNERS)
    p.add_argument("--scenes", required=True,
                   help="PATH.yaml[:N] or NAME[:N] (configs/scenes/NAME.yaml): N scenes with "
                        "seeds from the config's seed on")
    p.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    p.add_argument("--steps", type=int, default=100, help="most optimisation steps")
    p.add_argument("--num-grasps", type=int, default=16, help="K candidates per scene")
    p.add_argument("--rule", default="paper", choices=["paper", "strict"],
                   help="the success rule the objective counts")
    p.add_argument("--learning-rate", type=float, default=0.05)
    p.add_argument("--temperature", type=float, default=0.3,
                   help="softmax temperature on standardised scores")
    p.add_argument("--regularization", type=float, default=0.01,
                   help="pull towards the paper's weights")
    p.add_argument("--validation-fraction", type=float, default=0.25)
    p.add_argument("--refresh-every", type=int, default=25,
                   help="re-plan and simulate new candidates every this many steps (0: never)")
    p.add_argument("--params", default=None,
                   help="start from these tuned weights (a weights.yaml) instead of the paper's")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed (split, planning)")
    p.add_argument("--out", default=None, help="output folder (default out/tune/PLANNER)")
    p.set_defaults(func=run)


def _check(args) -> None:
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if args.learning_rate <= 0:
        raise ValueError(f"--learning-rate must be > 0, got {args.learning_rate}")
    if args.refresh_every < 0:
        raise ValueError(f"--refresh-every must be >= 0, got {args.refresh_every}")


def learning_curve_png(path: str | Path, history, *, title: str) -> Path:
    """Writes the objective and the validation success against steps (atomic PNG)."""
    import io as _io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxgrasp import io

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.plot(history.step, history.expected_success, label="train expected success (objective)")
    ax.plot(history.eval_step, history.val_top_success, "o-", ms=3,
            label="validation top-grasp success")
    ax.plot(history.eval_step, history.train_top_success, "--", lw=1,
            label="train top-grasp success")
    ax.axvline(history.best_step, color="grey", lw=0.8, ls=":", label="weights kept")
    for step in history.refreshes:
        ax.axvline(step, color="tab:red", lw=0.5, alpha=0.4)
    ax.set_xlabel("step")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    buffer = _io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return io.atomic_write_bytes(path, buffer.getvalue())


def history_dict(history) -> dict:
    """A TuneHistory as JSON-ready lists."""
    out = {}
    for name, value in history._asdict().items():
        out[name] = value.tolist() if hasattr(value, "tolist") else (
            list(value) if isinstance(value, tuple) else value)
    return out


def run(args) -> int:
    import jax
    import numpy as np

    from jaxgrasp import io
    from jaxgrasp.compose import tune as tn
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners import check_num_grasps, protocol
    from jaxgrasp.runtime import progress

    _check(args)
    num_grasps = check_num_grasps(args.num_grasps)
    gripper = load_gripper(args.gripper)
    entry = protocol.get_planner(args.planner)
    if gripper.kind.value not in entry.gripper_kinds:
        raise ValueError(f"--gripper: {args.planner} plans for {', '.join(entry.gripper_kinds)}"
                         f", not {gripper.kind.value!r}")
    planner = entry.make(entry.default_config(num_grasps))
    paper = planner.init_params()
    start = paper if args.params is None else tn.apply_weights(planner, paper, args.params)
    out = Path(args.out) if args.out else Path("out/tune") / args.planner
    key = jax.random.key(args.seed)
    key_plan, key_tune = jax.random.split(key)

    scenes = tn.scene_set(args.scenes)
    inputs = tn.prepare_scenes(planner, scenes, gripper=gripper)
    cache = tn.OutcomeCache()
    refresh = tn.make_refresher(planner, inputs, scenes, gripper=gripper, rule=args.rule,
                                cache=cache)
    candidates, success = refresh(start, key_plan)
    bar = progress(range(args.steps), total=args.steps, desc=f"tune {args.planner}",
                   unit="step")

    def callback(step, metrics):
        bar.update(1)
        bar.set_postfix(objective=f"{metrics['expected_success']:.3f}", refresh=False)

    tuned, history = tn.tune(
        planner, start, candidates, success, steps=args.steps, key=key_tune, rule=args.rule,
        optimizer=tn.default_optimizer(args.steps, learning_rate=args.learning_rate),
        temperature=args.temperature, regularization=args.regularization,
        validation_fraction=args.validation_fraction,
        refresh=refresh if args.refresh_every else None, refresh_every=args.refresh_every,
        callback=callback)
    bar.close()
    spec = tn.tuning_spec(planner)
    to_plain = lambda p: {k: np.asarray(v).tolist() for k, v in spec.tunable(p).items()}  # noqa: E731
    metadata = {"gripper": gripper.name, "scenes": args.scenes, "steps_run": len(history.step),
                "best_step": history.best_step, "rule": args.rule, "seed": args.seed,
                "num_grasps": num_grasps,
                "val_top_success_start": float(history.val_top_success[0]),
                "val_top_success_kept": float(np.max(history.val_top_success)),
                "paper_weights": to_plain(paper)}
    weights_path = tn.save_weights(out / "weights.yaml", planner, tuned, metadata=metadata)
    io.atomic_write_text(out / "history.json", json.dumps(
        {"format_version": tn.FORMAT_VERSION, **history_dict(history)}, indent=1))
    curve = learning_curve_png(out / "learning_curve.png", history,
                               title=f"{args.planner} / {gripper.name} / {args.scenes}")
    summary = {"planner": args.planner, "gripper": gripper.name, "scenes": len(scenes),
               "steps_run": len(history.step), "best_step": history.best_step,
               "stopped_early": history.stopped_early,
               "simulated_candidates": len(cache), "cache_hits": cache.hits,
               "paper_weights": to_plain(paper), "tuned_weights": to_plain(tuned),
               "val_top_success_start": float(history.val_top_success[0]),
               "val_top_success_kept": float(np.max(history.val_top_success)),
               "wrote": [str(weights_path), str(out / "history.json"), str(curve)]}
    print(json.dumps(summary, indent=2))
    return 0
