"""Seed 004, Fig. 8 in simulation: improvement over time with feedback from failures.

Trials in a row on one object (paper section 3.4): the parallel jaw on a marker-like thin
cylinder (34 trials) and the 3-finger hand on a rock-like shape (40 trials); and, not in the
paper, the parallel jaw on the rock (40 trials). After each
trial the planner is told the outcome (a failure adds the matched candidate to F_l of the
entry used, ``record_failure``) and the object is put in a new random stable pose. The
success rate over the previous 10 trials is plotted against the trial number, with the
paper's rise (+30 percentage points over the run) for comparison, and a control run on the
same poses without feedback.

Usage:  python experiments/seed004_fig8.py [--quick] [--out out/seed004]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_demos import render_depth  # noqa: E402
from seed004_table1 import attempt, template_planner  # noqa: E402

from jaxgrasp.grippers import barrett_hand, pr2_gripper  # noqa: E402
from jaxgrasp.planners import templates as tp  # noqa: E402
from jaxgrasp.planners.templates import library as tl  # noqa: E402
from jaxgrasp.runtime import enable_compilation_cache, progress  # noqa: E402
from jaxgrasp.scene.sampler import sample_scene  # noqa: E402

RUNS = {  # name: (gripper factory, library file, family, trials, paper start/end rate)
    "marker_pr2": (pr2_gripper, "pr2.npz", "marker", 34, None),
    "rock_barrett": (barrett_hand, "barrett.npz", "rock", 40, (0.3, 0.6)),
    # Not in the paper: the rock with the parallel jaw (a second object for the PR2-like
    # gripper, whose simulated grasps are more reliable than the 3-finger hand's).
    "rock_pr2": (pr2_gripper, "pr2.npz", "rock", 40, None),
}


def run(library, gripper, family, trials, *, feedback: bool, seed: int, distance: str):
    """Outcomes (1 success / 0 otherwise) of ``trials`` attempts, a new pose each time."""
    results = []
    for trial in progress(range(trials), desc=family, unit="trial"):
        scene = sample_scene(jax.random.key(seed + trial), layout="single", families=[family])
        batch = render_depth(scene)
        outcome, res = attempt(scene, batch, template_planner(library, distance), gripper,
                               jax.random.key(trial))
        results.append(1 if outcome == "success" else 0)
        if feedback and outcome == "fail":
            library = tl.record_failure(
                library, tp.Heightmap(res.info["candidate_heights"][0],
                                      res.info["candidate_types"][0]),
                int(res.info["entry"][0]))
    return results, library


def window_rate(results, window=10):
    """Success rate over the previous ``window`` trials, from trial ``window`` on."""
    r = np.asarray(results, float)
    return [float(r[i - window:i].mean()) for i in range(window, len(r) + 1)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="12 trials per run")
    parser.add_argument("--libraries", default="out/templates")
    parser.add_argument("--out", default="out/seed004")
    parser.add_argument("--distance", default="B", choices=["A", "B"])
    parser.add_argument("--seed", type=int, default=8000)
    parser.add_argument("--runs", default=",".join(RUNS))
    args = parser.parse_args(argv)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    for name in args.runs.split(","):
        factory, lib_file, family, trials, paper = RUNS[name]
        trials = 12 if args.quick else trials
        gripper = factory()
        library = tl.load_library(Path(args.libraries) / lib_file)
        t0 = time.perf_counter()
        with_fb, final = run(library, gripper, family, trials, feedback=True, seed=args.seed,
                             distance=args.distance)
        without, _ = run(library, gripper, family, trials, feedback=False, seed=args.seed,
                         distance=args.distance)
        summary[name] = {
            "family": family, "gripper": gripper.name, "trials": trials,
            "distance": args.distance, "with_feedback": with_fb, "without_feedback": without,
            "window_with": window_rate(with_fb), "window_without": window_rate(without),
            "failures_recorded": int(final.failure_count),
            "paper_rise_points": 30, "paper_start_end": paper,
            "seconds": round(time.perf_counter() - t0, 1),
        }
        s = summary[name]
        ww = s["window_with"]
        print(f"{name}: with feedback {sum(with_fb)}/{trials} (first 10: {ww[0]:.2f}, last 10: "
              f"{ww[-1]:.2f}); without {sum(without)}/{trials} "
              f"(last 10: {s['window_without'][-1]:.2f}) [{s['seconds']} s]", flush=True)
    (out / "fig8.json").write_text(json.dumps(summary, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(summary), figsize=(5 * len(summary), 3.6), squeeze=False)
    for ax, s in zip(axes[0], summary.values()):
        x = np.arange(10, s["trials"] + 1)
        ax.plot(x, s["window_with"], "o-", label="with feedback (ours)")
        ax.plot(x, s["window_without"], "s--", color="grey", label="no feedback (control)")
        start = s["paper_start_end"][0] if s["paper_start_end"] else s["window_with"][0]
        ax.plot([x[0], x[-1]], [start, min(1.0, start + 0.3)], ":", color="red",
                label="paper: +30 points")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("trial")
        ax.set_ylabel("success rate, last 10 trials")
        ax.set_title(f"{s['family']} ({s['gripper']}, distance {s['distance']})")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig8.png", dpi=120)
    print(f"wrote {out / 'fig8.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
