"""Seed 004, Table 1 in simulation: success / fail / infeasible of the template planner.

Rows (paper, Herzog et al. 2014, Table 1; our setting in brackets):

a) parallel jaw, distance A, no feedback, 95 attempts on 38 objects [95 attempts cycling over
   the 42 test families (all of ``FAMILIES`` but the 7 training ones), random stable poses];
b) parallel jaw, distance A, no feedback, a harder set with big objects [63 attempts, the
   test families in new poses, larger size draws where the family allows];
c) as b) with distance B [the same 63 scenes];
d) Hsiao et al. [not available here: the antipodal baseline of ``jaxgrasp.planners.baselines``
   stands in, on the same scenes as b)];
e) 3-finger hand, distance A, with feedback: 5 trials on each of 10 test objects; after a
   failure the same pose is tried again, after a success a new pose;
f) 3-finger hand, distance B, with feedback: 4 trials on each of 6 objects, same protocol;
g) the PCA planner on the objects of f) [``baselines.plan_from_depth(..., planner="pca")`` is
   written for parallel jaws, so it runs with the parallel jaw].

Per attempt the planner's best grasp is simulated on MuJoCo C (``jaxgrasp.sim.evaluate``,
target = the object). "infeasible": the planner returned no valid grasp, or the simulator
found the pose infeasible. Libraries come from ``experiments/make_demos.py``
(``out/templates/pr2.npz``, ``barrett.npz``). Feedback rows update a copy of the library
with ``record_failure`` after each failure.

Usage:  python experiments/seed004_table1.py [--quick] [--rows abcdefg] [--out PATH.json]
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

from make_demos import PR2_TRAINING, render_depth  # noqa: E402

from jaxgrasp.grippers import barrett_hand, pr2_gripper  # noqa: E402
from jaxgrasp.planners import templates as tp  # noqa: E402
from jaxgrasp.planners.templates import library as tl  # noqa: E402
from jaxgrasp.runtime import enable_compilation_cache, progress  # noqa: E402
from jaxgrasp.scene.objects import FAMILIES  # noqa: E402
from jaxgrasp.scene.sampler import sample_scene  # noqa: E402
from jaxgrasp.types import Failure, Status  # noqa: E402

PAPER = {  # success, fail, infeasible (None where the extracted table left it blank)
    "a": (83, 12, None), "b": (44, 17, 2), "c": (43, 11, 6), "d": (37, 11, 12),
    "e": (41, 9, None), "f": (20, 4, 0), "g": (17, 7, 0),
}
LABELS = {
    "a": "PR2-like, distance A, no feedback", "b": "PR2-like, distance A, no feedback (hard)",
    "c": "PR2-like, distance B, no feedback (hard)", "d": "antipodal baseline (for Hsiao)",
    "e": "3-finger, distance A, with feedback", "f": "3-finger, distance B, with feedback",
    "g": "PCA planner (parallel jaw)",
}
BARRETT_TEST = ["can", "pipe_elbow", "tube", "spatula", "remote", "gear", "flat_box",
                "large_cylinder", "hammer", "cup"]
BARRETT_SMALL = ["can", "tube", "remote", "gear", "flat_box", "large_cylinder"]


def test_families() -> list[str]:
    return [f for f in sorted(FAMILIES) if f not in PR2_TRAINING]


SUCCESS_RULE = ["paper"]  # which Outcomes rule counts as a success: "paper" or "strict"


def attempt(scene, batch, planner, gripper, key):
    """Plans on one image and simulates the best grasp: ('success'|'fail'|'infeasible', res).

    A success is ``Outcomes.success_paper`` (the papers' lift and hold) or, with
    ``--rule strict``, ``Outcomes.success_strict``; the log keeps both.
    """
    from jaxgrasp.sim import evaluate

    res = planner(batch, gripper=gripper, key=key)
    valid = np.asarray(res.grasps.valid)
    if int(res.status) != Status.OK or not valid[0]:
        return "infeasible", res
    best = jax.tree.map(lambda x: x[:1] if x is not None else None, res.grasps)
    out = evaluate(scene, best, gripper=gripper, backend="mujoco", target=0)
    res = res.replace(info={**(res.info or {}), "sim_failure": Failure(int(out.failure[0])).name,
                            "success_paper": bool(out.success_paper[0]),
                            "success_strict": bool(out.success_strict[0])})
    if bool(getattr(out, f"success_{SUCCESS_RULE[0]}")[0]):
        return "success", res
    if int(out.failure[0]) == Failure.INFEASIBLE:
        return "infeasible", res
    return "fail", res


def _describe(res, library=None) -> dict:
    """Log fields of an attempt: simulator failure kind and the library entry used."""
    info = res.info or {}
    entry = info.get("entry")
    name = None
    if library is not None and entry is not None:
        name = library.names[int(entry[0])]
    return {"sim_failure": info.get("sim_failure"), "entry": name}


# Fewer hull facets and points than the planner's defaults (32, 384) to keep CPU runs short;
# n = 30 tiles and r = 16 rotations stay the paper's.
PLANNER_OPTIONS = {"max_facets": 16, "num_object_points": 256}


def template_planner(library, distance):
    def plan(batch, *, gripper, key):
        return tp.plan_from_depth(batch, gripper=gripper, key=key, library=library,
                                  distance=distance, **PLANNER_OPTIONS)
    plan.library = library
    return plan


def baseline_planner(name):
    from jaxgrasp.planners.baselines import plan_from_depth

    def plan(batch, *, gripper, key):
        return plan_from_depth(batch, gripper=gripper, key=key, planner=name)
    return plan


def run_open_loop(planner, gripper, families, attempts, seed, log):
    """No feedback: one attempt per (family, pose)."""
    counts = {"success": 0, "fail": 0, "infeasible": 0}
    for i in progress(range(attempts), desc="open loop", unit="attempt"):
        family = families[i % len(families)]
        scene = sample_scene(jax.random.key(seed + i), layout="single", families=[family])
        batch = render_depth(scene)
        outcome, res = attempt(scene, batch, planner, gripper, jax.random.key(i))
        counts[outcome] += 1
        log.append({"family": family, "outcome": outcome,
                    **_describe(res, getattr(planner, "library", None))})
    return counts


def run_feedback(library, distance, gripper, families, trials, seed, log):
    """With feedback: after a failure the same pose again (library updated), else a new pose."""
    counts = {"success": 0, "fail": 0, "infeasible": 0}
    pose = 0
    for f_index, family in progress(enumerate(families), total=len(families), desc="feedback",
                                    unit="object"):
        scene = None
        for trial in range(trials):
            if scene is None:
                pose += 1
                scene = sample_scene(jax.random.key(seed + 100 * f_index + pose), layout="single",
                                     families=[family])
                batch = render_depth(scene)
            planner = template_planner(library, distance)
            outcome, res = attempt(scene, batch, planner, gripper, jax.random.key(trial))
            counts[outcome] += 1
            log.append({"family": family, "trial": trial, "outcome": outcome,
                        **_describe(res, library)})
            if outcome == "fail":
                library = tl.record_failure(
                    library, tp.Heightmap(res.info["candidate_heights"][0],
                                          res.info["candidate_types"][0]),
                    int(res.info["entry"][0]))
            else:
                scene = None  # new pose after a success (or when nothing was found)
    return counts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="few attempts per row")
    parser.add_argument("--rows", default="abcdefg")
    parser.add_argument("--libraries", default="out/templates")
    parser.add_argument("--out", default="out/seed004/table1.json")
    parser.add_argument("--seed", type=int, default=4000)
    parser.add_argument("--rule", choices=("paper", "strict"), default="paper",
                        help="success rule: the papers' lift and hold, or the strict one")
    args = parser.parse_args(argv)
    SUCCESS_RULE[0] = args.rule
    print(f"success rule: {args.rule}", flush=True)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    lib_dir = Path(args.libraries)
    pr2, barrett = pr2_gripper(), barrett_hand()
    lib_pr2 = tl.load_library(lib_dir / "pr2.npz") if set(args.rows) & set("abc") else None
    lib_bar = tl.load_library(lib_dir / "barrett.npz") if set(args.rows) & set("ef") else None
    fams = test_families()
    n_a, n_b = (24, 8) if args.quick else (95, 63)
    n_e_obj, n_e, n_f_obj, n_f = (3, 3, 2, 3) if args.quick else (10, 5, 6, 4)
    rows, logs = {}, {}
    for row in args.rows:
        t0 = time.perf_counter()
        log: list = []
        if row == "a":
            counts = run_open_loop(template_planner(lib_pr2, "A"), pr2, fams, n_a, args.seed, log)
        elif row in "bcd":
            planner = {"b": lambda: template_planner(lib_pr2, "A"),
                       "c": lambda: template_planner(lib_pr2, "B"),
                       "d": lambda: baseline_planner("antipodal")}[row]()
            hard = fams[::-1]  # another order (and other seeds) than row a
            counts = run_open_loop(planner, pr2, hard, n_b, args.seed + 5000, log)
        elif row == "e":
            counts = run_feedback(lib_bar, "A", barrett, BARRETT_TEST[:n_e_obj], n_e,
                                  args.seed + 7000, log)
        elif row == "f":
            counts = run_feedback(lib_bar, "B", barrett, BARRETT_SMALL[:n_f_obj], n_f,
                                  args.seed + 8000, log)
        elif row == "g":
            fam = BARRETT_SMALL[:n_f_obj]
            counts = run_open_loop(baseline_planner("pca"), pr2, [f for f in fam for _ in
                                                                  range(n_f)],
                                   n_f_obj * n_f, args.seed + 8000, log)
        else:
            raise ValueError(f"--rows: unknown row {row!r}")
        total = sum(counts.values())
        paper = PAPER[row]
        rows[row] = {
            "method": LABELS[row], **counts, "attempts": total,
            "success_rate": counts["success"] / max(total, 1),
            "paper": {"success": paper[0], "fail": paper[1], "infeasible": paper[2],
                      "success_rate": paper[0] / sum(v or 0 for v in paper)},
            "seconds": round(time.perf_counter() - t0, 1),
        }
        logs[row] = log
        r = rows[row]
        rate = 100 * r["success_rate"]
        print(f"{row}) {r['method']:<42} success {r['success']:3d} ({rate:3.0f}%)"
              f" fail {r['fail']:3d} infeasible {r['infeasible']:3d} | paper {paper[0]} "
              f"({100 * r['paper']['success_rate']:.0f}%) {paper[1]} {paper[2]} "
              f"[{r['seconds']} s]", flush=True)
        out = Path(args.out)  # written after every row
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"rows": rows, "logs": logs, "quick": args.quick,
                                   "success_rule": args.rule,
                                   "backend": jax.default_backend()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
