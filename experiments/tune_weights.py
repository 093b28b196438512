"""Paper weights against tuned weights: top-grasp success on held-out scenes (issue 16).

For each (planner, gripper) pair: N training scenes (seeds from the scene config's seed)
are rendered, planned with the paper's weights and every candidate simulated once in
MuJoCo C; :func:`jaxgrasp.compose.tune.tune` tunes the weights (validation split, early
stopping, candidates re-planned and new ones simulated every ``--refresh-every`` steps);
then M held-out scenes (seeds from ``seed + 1000``, never seen in tuning) are planned with
the paper's and the tuned weights and each one's top grasp (highest score among the valid)
is simulated. Reported under both success rules (the papers': lifted and held; strict: no
touch on the approach, no slip), each with a 95 % Wilson interval, and the paired
difference tuned - paper with a 95 % paired-bootstrap interval (the same scenes). A scene
where a planner returns no valid grasp counts as a failure.

The bad-weight run starts planar_slices from theta_0 (the normal-alignment weight) x 10
and tunes without the pull towards the paper's weights (regularization 0), so that only
the outcomes can bring it back. (Scaling all of theta by 10 changes nothing: J_G's ranking
and the J_g-proportional pair sampling are invariant to a common scale.)

The industrial planner (seed 003) is tunable (its class weights, ``tests/test_tune.py``),
but the repository holds one part description (the valve housing) and no sampler of
parts, so there is no held-out set to report for it here.

    python experiments/tune_weights.py --out out/tune_weights [--train 24 --test 24]
    python experiments/tune_weights.py --smoke
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from pathlib import Path

import jax
import numpy as np

from jaxgrasp import io
from jaxgrasp.commands.tune import history_dict, learning_curve_png
from jaxgrasp.compose import tune as tn
from jaxgrasp.grippers import load_gripper
from jaxgrasp.planners import protocol
from jaxgrasp.types import Grasps

RUNS = {  # name: (planner, gripper, start)
    "planar_slices/pr2": ("planar_slices", "pr2", "paper"),
    "planar_slices/pr2/theta0x10": ("planar_slices", "pr2", "theta0x10"),
    "planar_slices/narrow_jaw": ("planar_slices", "configs/tune/narrow_jaw.yaml", "paper"),
    "quadtree/pr2": ("quadtree", "pr2", "paper"),
    "templates/pr2": ("templates", "pr2", "paper"),
    "templates/barrett": ("templates", "barrett", "paper"),
}
HELD_OUT_OFFSET = 1000


@functools.cache
def scenes_and_depth(spec: str, offset: int):
    """The scenes of ``spec`` from seed offset ``offset`` and their depth (shared by runs)."""
    scenes = tn.scene_set(spec, offset=offset)
    return scenes, tn.render_batch(scenes)


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(centre - half), float(centre + half))


def paired_interval(a: np.ndarray, b: np.ndarray, *, seed: int = 0, draws: int = 4000):
    """Mean of b - a and its 95 % paired-bootstrap interval."""
    diff = b.astype(np.float64) - a.astype(np.float64)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, diff.size, (draws, diff.size))
    means = diff[idx].mean(1)
    return float(diff.mean()), (float(np.percentile(means, 2.5)),
                                float(np.percentile(means, 97.5)))


def top_grasps(candidates: tn.CandidateSet) -> Grasps:
    """Each scene's top valid grasp ``[S, 1]`` (invalid where the scene has none)."""
    grasps = jax.tree.map(np.asarray, candidates.grasps)
    valid = np.asarray(candidates.valid)
    score = np.where(valid, grasps.score, -np.inf)
    best = np.argmax(score, -1)
    pick = lambda x: np.take_along_axis(x, best.reshape(-1, *([1] * (x.ndim - 1))), 1)  # noqa: E731
    top = jax.tree.map(pick, grasps)
    return top.replace(valid=np.any(valid, -1)[:, None])


def held_out_success(planner, params, inputs, scenes, gripper, key, cache):
    """(paper rule, strict rule) success ``[S]`` of each held-out scene's top grasp."""
    candidates, _ = tn.collect_candidates(planner, params, inputs, key=key)
    top = top_grasps(candidates)
    one = tn.CandidateSet(features=None, valid=top.valid, grasps=top)
    paper, strict = tn.simulate_candidates(scenes, one, gripper=gripper, cache=cache)
    return paper[:, 0], strict[:, 0]


def run_one(name, planner_name, gripper_name, start, args, out: Path) -> dict:
    t0 = time.perf_counter()
    gripper = load_gripper(gripper_name)
    entry = protocol.get_planner(planner_name)
    planner = entry.make(entry.default_config(args.num_grasps))
    paper = planner.init_params()
    params0 = paper
    regularization = args.regularization
    if start == "theta0x10":
        params0 = paper.replace(theta=paper.theta.at[0].multiply(10.0))
        regularization = 0.0
    spec = f"{args.layout}:{args.train}"
    train_scenes, train_batch = scenes_and_depth(spec, 0)
    test_scenes, test_batch = scenes_and_depth(f"{args.layout}:{args.test}", HELD_OUT_OFFSET)
    train_inputs = planner.prepare(train_batch, gripper=gripper)
    test_inputs = planner.prepare(test_batch, gripper=gripper)
    key = jax.random.key(args.seed)
    k_plan, k_tune, k_test = jax.random.split(key, 3)
    cache = tn.OutcomeCache()
    refresh = tn.make_refresher(planner, train_inputs, train_scenes, gripper=gripper,
                                rule=args.rule, cache=cache)
    candidates, success = refresh(params0, k_plan)
    tuned, history = tn.tune(
        planner, params0, candidates, success, steps=args.steps, key=k_tune, rule=args.rule,
        optimizer=tn.default_optimizer(args.steps, learning_rate=args.learning_rate),
        regularization=regularization, refresh=refresh if args.refresh_every else None,
        refresh_every=args.refresh_every, eval_every=args.eval_every, patience=args.patience)
    t_tune = time.perf_counter() - t0
    test_cache = tn.OutcomeCache()
    rows = {}
    variants = {"paper": paper, "tuned": tuned}
    if start != "paper":
        variants = {"paper": paper, "start": params0, "tuned": tuned}
    for label, params in variants.items():
        rows[label] = held_out_success(planner, params, test_inputs, test_scenes, gripper,
                                       k_test, test_cache)
    n = len(test_scenes)
    table = {}
    for label, (sp, ss) in rows.items():
        table[label] = {
            "weights": {k: np.asarray(v).tolist() for k, v in spec_of(planner).tunable(
                variants[label]).items()},
            "paper_rule": {"rate": float(sp.mean()), "ci95": wilson(int(sp.sum()), n)},
            "strict_rule": {"rate": float(ss.mean()), "ci95": wilson(int(ss.sum()), n)}}
    diffs = {}
    for rule, i in (("paper_rule", 0), ("strict_rule", 1)):
        mean, ci = paired_interval(rows["paper"][i], rows["tuned"][i])
        diffs[rule] = {"tuned_minus_paper": mean, "ci95": ci}
    folder = out / name.replace("/", "_")
    tn.save_weights(folder / "weights.yaml", planner, tuned,
                    metadata={"run": name, "gripper": gripper.name, "scenes": spec})
    learning_curve_png(folder / "learning_curve.png", history,
                       title=f"{name} ({args.train} train scenes, rule {args.rule})")
    io.atomic_write_text(folder / "history.json", json.dumps(history_dict(history), indent=1))
    return {"run": name, "planner": planner_name, "gripper": gripper.name, "start": start,
            "train_scenes": args.train, "test_scenes": n, "layout": args.layout,
            "num_grasps": args.num_grasps, "steps_run": len(history.step),
            "best_step": history.best_step, "stopped_early": history.stopped_early,
            "refreshes": list(history.refreshes), "simulated_train_candidates": len(cache),
            "cache_hits": cache.hits, "regularization": regularization,
            "train_valid_per_scene": float(np.asarray(candidates.valid).sum(1).mean()),
            "held_out": table, "difference": diffs, "seconds": time.perf_counter() - t0,
            "seconds_tuning": t_tune}


def spec_of(planner):
    return tn.tuning_spec(planner)


def fmt(cell) -> str:
    lo, hi = cell["ci95"]
    return f"{100 * cell['rate']:.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"


def markdown(results: list[dict]) -> str:
    lines = ["| run | weights | paper rule % [95% CI] | strict rule % [95% CI] |",
             "| --- | --- | --- | --- |"]
    for r in results:
        for label, row in r["held_out"].items():
            lines.append(f"| {r['run']} | {label} | {fmt(row['paper_rule'])} | "
                         f"{fmt(row['strict_rule'])} |")
        d = r["difference"]
        lines.append(
            f"| {r['run']} | tuned - paper | "
            f"{100 * d['paper_rule']['tuned_minus_paper']:+.1f} "
            f"[{100 * d['paper_rule']['ci95'][0]:+.0f}, {100 * d['paper_rule']['ci95'][1]:+.0f}] | "
            f"{100 * d['strict_rule']['tuned_minus_paper']:+.1f} "
            f"[{100 * d['strict_rule']['ci95'][0]:+.0f}, {100 * d['strict_rule']['ci95'][1]:+.0f}]"
            " |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="*", default=list(RUNS), choices=list(RUNS))
    parser.add_argument("--layout", default="single", help="configs/scenes name")
    parser.add_argument("--train", type=int, default=24)
    parser.add_argument("--test", type=int, default=24)
    parser.add_argument("--num-grasps", type=int, default=16)
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--eval-every", type=int, default=2)
    parser.add_argument("--patience", type=int, default=15)
    parser.add_argument("--refresh-every", type=int, default=20)
    parser.add_argument("--learning-rate", type=float, default=0.05)
    parser.add_argument("--regularization", type=float, default=0.01)
    parser.add_argument("--rule", default="paper", choices=["paper", "strict"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--smoke", action="store_true",
                        help="planar_slices only, 1 train + 1 held-out scene, 3 steps")
    parser.add_argument("--out", default="out/tune_weights")
    args = parser.parse_args()
    if args.smoke:
        args.runs, args.train, args.test, args.steps = ["planar_slices/pr2"], 1, 1, 3
        args.refresh_every, args.eval_every, args.num_grasps = 2, 1, 4
    out = Path(args.out)
    results = []
    for name in args.runs:
        planner_name, gripper_name, start = RUNS[name]
        result = run_one(name, planner_name, gripper_name, start, args, out)
        results.append(result)
        print(json.dumps({k: result[k] for k in ("run", "held_out", "difference",
                                                   "seconds")}), flush=True)
        payload = {"format_version": 1, "machine": "see README: 2-core CPU unless stated",
                   "backend": jax.default_backend(), "args": vars(args), "results": results}
        io.atomic_write_text(out / "results.json", json.dumps(payload, indent=1))
        io.atomic_write_text(out / "results.md", markdown(results) + "\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
