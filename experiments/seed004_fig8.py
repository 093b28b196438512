"""Seed 004, Fig. 8 in simulation: improvement over time with feedback from failures.

Trials in a row on one object (paper section 3.4): the parallel jaw on a marker-like thin
cylinder (34 trials) and the 3-finger hand on a rock-like shape (40 trials); and, not in the
paper, the parallel jaw on the rock (40 trials). After each
trial the planner is told the outcome (a failure adds the matched candidate to F_l of the
entry used, ``record_failure``) and the object is put in a new random stable pose. The
success rate over the previous 10 trials is plotted against the trial number, with the
paper's rise (+30 percentage points over the run) for comparison, and a control run on the
same poses without feedback.

Both success rules are recorded per trial; the curves and the feedback follow the papers'
rule (lifted and held), and the strict rule's rates are printed beside them. Writes under
``--out DIR`` (default ``out/seed004``): ``fig8.json``, ``fig8.png``, ``fig8_failures.md``
(object x failure class under both rules, per run and feedback setting) and
``fig8_<run>.png`` (contact sheets of the feedback run's trials).

Development runs (how the eq. 6 shapes were chosen, on families that are none of the
paper's test objects): ``--dev egg,hex_prism,mug,banana [--dev-trials 30]`` runs the same
protocol with the 3-finger hand on those families instead, and ``--feedback-k K1,K2``
replaces the default k1, k2 of eq. 6.

Usage:  python experiments/seed004_fig8.py [--smoke | --quick] [--out DIR]
        python experiments/seed004_fig8.py --dev FAMILY[,FAMILY] [--feedback-k K1,K2]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from seed004_table1 import attempt, template_planner  # noqa: E402

from jaxgrasp.compose import report  # noqa: E402
from jaxgrasp.compose.demos import render_depth  # noqa: E402
from jaxgrasp.grippers import barrett_hand, pr2_gripper  # noqa: E402
from jaxgrasp.io import atomic_write_bytes, atomic_write_text  # noqa: E402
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


def run(library, gripper, family, trials, *, feedback: bool, seed: int, distance: str,
        log: list, tiles: list | None = None, params=None):
    """Outcomes (1 success under the papers' rule / 0 otherwise) of ``trials`` attempts, a
    new pose each time; per-trial records (both rules) are appended to ``log``."""
    results = []
    for trial in progress(range(trials), desc=family, unit="trial"):
        scene = sample_scene(jax.random.key(seed + trial), layout="single", families=[family])
        batch = render_depth(scene)
        outcome, res, record = attempt(scene, batch, template_planner(library, distance, params),
                                       gripper, jax.random.key(trial))
        results.append(1 if outcome == "success" else 0)
        entry = (res.info or {}).get("entry")
        log.append({"object": f"{family} ({'feedback' if feedback else 'no feedback'})",
                    "trial": trial, "outcome": outcome, **record,
                    "entry": None if entry is None or outcome == "infeasible"
                    else library.names[int(np.asarray(entry)[0])]})
        if tiles is not None:
            tiles.append(report.Tile(
                depth=np.asarray(batch.depth), camera=batch.camera, grasps=res.grasps,
                gripper=gripper, failure=record["failure"],
                failure_paper=record["failure_paper"],
                chosen=0 if bool(np.asarray(res.grasps.valid)[0]) else None,
                title=f"{family} trial {trial}"))
        if feedback and outcome == "fail":
            library = tl.record_failure(
                library, tp.Heightmap(res.info["candidate_heights"][0],
                                      res.info["candidate_types"][0]),
                int(res.info["entry"][0]))
    return results, library


def window_rate(results, window=10):
    """Success rate over the previous ``window`` trials, from trial ``window`` on (over all
    trials when there are fewer)."""
    r = np.asarray(results, float)
    window = min(window, len(r))
    return [float(r[i - window:i].mean()) for i in range(window, len(r) + 1)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--smoke", action="store_true",
                        help="2 trials of the rock run (CI: the script runs end to end)")
    parser.add_argument("--quick", action="store_true", help="12 trials per run")
    parser.add_argument("--libraries", default=None,
                        help="folder with pr2.npz / barrett.npz (default: the packaged ones)")
    parser.add_argument("--out", default="out/seed004", help="output folder")
    parser.add_argument("--distance", default="B", choices=["A", "B"])
    parser.add_argument("--seed", type=int, default=8000)
    parser.add_argument("--runs", default=",".join(RUNS))
    parser.add_argument("--dev", default=None, metavar="FAMILY[,FAMILY]",
                        help="development runs instead: the 3-finger hand on these families "
                             "(never the paper's test objects), --dev-trials trials each")
    parser.add_argument("--dev-trials", type=int, default=30)
    parser.add_argument("--feedback-k", default=None, metavar="K1,K2",
                        help="eq. 6 shapes k1, k2 instead of the defaults (development)")
    args = parser.parse_args(argv)
    if args.dev:
        for family in args.dev.split(","):
            RUNS[f"dev_{family}_barrett"] = (barrett_hand, "barrett.npz", family,
                                             args.dev_trials, None)
        args.runs = ",".join(f"dev_{family}_barrett" for family in args.dev.split(","))
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    lib_dir = Path(args.libraries) if args.libraries else tp.DEFAULT_LIBRARY_DIR
    runs = ["rock_barrett"] if args.smoke else args.runs.split(",")
    params = None
    if args.feedback_k:
        k1, k2 = (float(v) for v in args.feedback_k.split(","))
        params = tp.default_params(args.distance).replace(k1=jnp.float32(k1),
                                                          k2=jnp.float32(k2))
    logs: dict[str, list] = {}
    for name in runs:
        if name not in RUNS:
            raise ValueError(f"--runs: unknown run {name!r}; known: {', '.join(RUNS)}")
        factory, lib_file, family, trials, paper = RUNS[name]
        trials = 2 if args.smoke else 12 if args.quick else trials
        gripper = factory()
        library = tl.load_library(lib_dir / lib_file)
        t0 = time.perf_counter()
        log: list = []
        tiles: list = []
        with_fb, final = run(library, gripper, family, trials, feedback=True, seed=args.seed,
                             distance=args.distance, log=log, tiles=tiles, params=params)
        without, _ = run(library, gripper, family, trials, feedback=False, seed=args.seed,
                         distance=args.distance, log=log)
        logs[name] = log
        strict_with = [int(r["success_strict"]) for r in log[:trials]]
        strict_without = [int(r["success_strict"]) for r in log[trials:]]
        report.write_contact_sheet(out / f"fig8_{name}.png", tiles, columns=10, tile_size=160,
                                   title=f"seed 004 Fig. 8, {name}, with feedback")
        summary[name] = {
            "family": family, "gripper": gripper.name, "trials": trials,
            "distance": args.distance, "with_feedback": with_fb, "without_feedback": without,
            "window_with": window_rate(with_fb), "window_without": window_rate(without),
            "strict_with_feedback": strict_with, "strict_without_feedback": strict_without,
            "records": log,
            "failures_recorded": int(final.failure_count),
            "paper_rise_points": 30, "paper_start_end": paper,
            "seconds": round(time.perf_counter() - t0, 1),
        }
        s = summary[name]
        ww = s["window_with"]
        print(f"{name}: papers' rule: with feedback {sum(with_fb)}/{trials} (first 10: "
              f"{ww[0]:.2f}, last 10: {ww[-1]:.2f}); without {sum(without)}/{trials} "
              f"(first 10: {s['window_without'][0]:.2f}, last 10: "
              f"{s['window_without'][-1]:.2f}) | strict rule: with {sum(strict_with)}/{trials},"
              f" without {sum(strict_without)}/{trials} [{s['seconds']} s]", flush=True)
    atomic_write_text(out / "fig8.json", json.dumps(
        {"format": "jaxgrasp.seed004_fig8/1", "smoke": args.smoke, "quick": args.quick,
         "runs": summary}, indent=1))
    atomic_write_text(out / "fig8_failures.md", f"<!-- format: {report.FAILURE_TABLE_FORMAT} "
                      "-->\n\n" + "\n".join(report.failure_table(log, row_key="object",
                                                                   title=name)
                                              for name, log in logs.items()))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(summary), figsize=(5 * len(summary), 3.6), squeeze=False)
    for ax, s in zip(axes[0], summary.values()):
        x = np.arange(len(s["window_with"])) + min(10, s["trials"])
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
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"format": "jaxgrasp.seed004_fig8/1"})
    atomic_write_bytes(out / "fig8.png", buf.getvalue())
    print(f"wrote {out / 'fig8.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
