"""Seed 004, Table 1 in simulation: success / fail / infeasible of the template planner.

Rows (paper, Herzog et al. 2014, Table 1; our setting in brackets). Every row reports the
papers' success rule (lifted and held, ``Outcomes.success_paper``) and the strict rule
(``success_strict``) side by side; the feedback rows act on the papers' rule (what the robot
saw), or on the strict one with ``--rule strict``.

a) parallel jaw, distance A, no feedback, 95 attempts on 38 household objects [95 attempts
   cycling over ``ROW_A_FAMILIES``, random stable poses];
b) parallel jaw, distance A, no feedback, a harder set [63 attempts over ``HARD_FAMILIES``,
   other families than row a, not the same ones reordered];
c) as b) with distance B [the same 63 scenes];
d) Hsiao et al. [not available here: the antipodal baseline of ``jaxgrasp.planners.baselines``
   stands in, on the scenes of b)];
e) 3-finger hand, distance A, with feedback: 5 trials on each of 10 test objects; after a
   failure the same pose is tried again, after a success a new pose [``BARRETT_TEST``];
f) 3-finger hand, distance B, with feedback: 4 trials on each of 6 objects, same protocol
   [``BARRETT_SMALL``];
g) the PCA planner with the 3-finger hand on the objects of f) [PCA plans a two-contact pinch
   (closing axis, width) for a parallel-jaw description of the hand's aperture,
   ``barrett_pinch()``; the Barrett hand executes it, thumb against two fingers, spread 0].

Test sets, chosen from the families' descriptions and size ranges before any run (never
from measured outcomes) and disjoint from the demonstrations' training families:
- ``ROW_A_FAMILIES``: household objects (kitchen, office, toys, hand tools) whose narrow
  horizontal side is at most 7 cm at the largest size drawn (the 9 cm jaw with 1 cm on each
  side) and that stand at least 1.2 cm off the table: what the paper's test objects were.
- ``HARD_FAMILIES``: big, flat, thin-walled, ring-shaped or branched objects: bowls, dishes,
  trays, books, plates, wide cylinders, a dome, a torus, brackets, a beam, a dumbbell...
  (rows b/c: the paper's harder set "with big objects").
- ``BARRETT_TEST`` / ``BARRETT_SMALL``: the 3-finger hand's test objects, handle-like ones
  (hammer, spatula) among them; the hand's demonstrations include a flashlight
  (``jaxgrasp.compose.demos.BARRETT_TRAINING``).

Per attempt the planner's best grasp is simulated on MuJoCo C (``jaxgrasp.sim.evaluate``,
target = the object). "infeasible": the planner returned no valid grasp, or the simulator
found the pose infeasible. Libraries: the packaged ones (``jaxgrasp/data/templates``, built
by ``python -m jaxgrasp.data.build``), or ``--libraries DIR`` (``experiments/make_demos.py``).

Writes under ``--out DIR`` (default ``out/seed004``): ``table1.json`` (rows and per-trial
records), ``table1_failures.md`` (object x failure class under both rules, per row,
:func:`jaxgrasp.compose.report.failure_table`) and ``table1_<row>.png`` (contact sheets).

Usage:  python experiments/seed004_table1.py [--smoke | --quick] [--rows abcdefg] [--out DIR]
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

from jaxgrasp.compose import report  # noqa: E402
from jaxgrasp.compose.demos import render_depth  # noqa: E402
from jaxgrasp.grippers import barrett_hand, pr2_gripper  # noqa: E402
from jaxgrasp.io import atomic_write_text  # noqa: E402
from jaxgrasp.planners import templates as tp  # noqa: E402
from jaxgrasp.planners.templates import library as tl  # noqa: E402
from jaxgrasp.runtime import enable_compilation_cache, progress  # noqa: E402
from jaxgrasp.scene.sampler import sample_scene  # noqa: E402
from jaxgrasp.types import Failure, Status  # noqa: E402

FORMAT = "jaxgrasp.seed004_table1/1"
PAPER = {  # success, fail, infeasible (None where the extracted table left it blank)
    "a": (83, 12, None), "b": (44, 17, 2), "c": (43, 11, 6), "d": (37, 11, 12),
    "e": (41, 9, None), "f": (20, 4, 0), "g": (17, 7, 0),
}
LABELS = {
    "a": "parallel jaw, distance A, no feedback", "b": "parallel jaw, distance A (hard set)",
    "c": "parallel jaw, distance B (hard set)", "d": "antipodal baseline (for Hsiao)",
    "e": "3-finger, distance A, with feedback", "f": "3-finger, distance B, with feedback",
    "g": "PCA planner, 3-finger hand",
}
ROW_A_FAMILIES = ["banana", "can", "capsule", "cone", "cube", "egg", "hammer", "marker", "mug",
                  "peg", "pyramid", "remote", "rock", "screwdriver", "small_cylinder",
                  "spatula", "sphere", "step_block", "tri_prism", "wedge"]
HARD_FAMILIES = ["bowl", "book", "cross", "dish", "dome", "dumbbell", "flat_box", "flat_plate",
                 "gear", "h_beam", "l_bracket", "large_cylinder", "rolling_pin", "torus",
                 "tray", "tube", "u_bracket"]
BARRETT_TEST = ["can", "pipe_elbow", "tube", "spatula", "remote", "gear", "flat_box",
                "large_cylinder", "hammer", "cup"]
BARRETT_SMALL = ["can", "tube", "remote", "gear", "flat_box", "large_cylinder"]
SUCCESS_RULE = ["paper"]  # which rule the feedback rows act on: "paper" or "strict"


def barrett_pinch():
    """A parallel-jaw description of the Barrett hand's pinch for the PCA baseline (row g):
    the hand's aperture and finger sizes, the rest as the parallel jaw."""
    hand = barrett_hand()
    return pr2_gripper(name="barrett_pinch", max_width=hand.max_width,
                       pad_width=hand.pad_width, finger_thickness=hand.finger_thickness,
                       friction=hand.friction)


def attempt(scene, batch, planner, gripper, key, *, sim_gripper=None):
    """Plans on one image and simulates the best grasp.

    Returns ``(outcome, res, record)``: outcome ``success`` / ``fail`` / ``infeasible``
    under ``SUCCESS_RULE``; the PlanResult; the record with both rules' failure codes
    (None when the planner found nothing) and the chosen grasp's index.
    """
    from jaxgrasp.sim import evaluate

    res = planner(batch, gripper=gripper, key=key)
    valid = np.asarray(res.grasps.valid)
    record = {"failure": None, "failure_paper": None, "success_paper": False,
              "success_strict": False, "lift": 0.0}
    if int(res.status) != Status.OK or not valid[0]:
        return "infeasible", res, record
    best = jax.tree.map(lambda x: x[:1] if x is not None else None, res.grasps)
    out = evaluate(scene, best, gripper=sim_gripper or gripper, backend="mujoco", target=0)
    record = {"failure": int(out.failure[0]), "failure_paper": int(out.failure_paper[0]),
              "success_paper": bool(out.success_paper[0]),
              "success_strict": bool(out.success_strict[0]),
              "lift": round(float(out.lift_height[0]), 4)}
    if record[f"success_{SUCCESS_RULE[0]}"]:
        return "success", res, record
    if record["failure_paper"] == Failure.INFEASIBLE:
        return "infeasible", res, record
    return "fail", res, record


def template_planner(library, distance, params=None):
    def plan(batch, *, gripper, key):
        return tp.plan_from_depth(batch, gripper=gripper, key=key, library=library,
                                  distance=distance, params=params)
    plan.library = library
    return plan


def baseline_planner(name):
    from jaxgrasp.planners.baselines import plan_from_depth

    def plan(batch, *, gripper, key):
        return plan_from_depth(batch, gripper=gripper, key=key, planner=name)
    return plan


def _entry_name(res, library):
    entry = (res.info or {}).get("entry")
    if library is None or entry is None:
        return None
    return library.names[int(np.asarray(entry)[0])]


def _tile(batch, res, record, gripper, title):
    return report.Tile(depth=np.asarray(batch.depth), camera=batch.camera,
                       grasps=jax.tree.map(lambda x: x, res.grasps), gripper=gripper,
                       failure=record["failure"], failure_paper=record["failure_paper"],
                       chosen=0 if bool(np.asarray(res.grasps.valid)[0]) else None,
                       title=title)


def run_open_loop(planner, gripper, families, attempts, seed, log, tiles, *,
                  sim_gripper=None):
    """No feedback: one attempt per (family, pose)."""
    for i in progress(range(attempts), desc="open loop", unit="attempt"):
        family = families[i % len(families)]
        scene = sample_scene(jax.random.key(seed + i), layout="single", families=[family])
        batch = render_depth(scene)
        outcome, res, record = attempt(scene, batch, planner, gripper, jax.random.key(i),
                                       sim_gripper=sim_gripper)
        log.append({"object": family, "trial": i, "outcome": outcome, **record,
                    "entry": _entry_name(res, getattr(planner, "library", None))})
        tiles.append(_tile(batch, res, record, sim_gripper or gripper, f"{family} #{i}"))


def run_feedback(library, distance, gripper, families, trials, seed, log, tiles, params=None):
    """With feedback: after a failure the same pose again (library updated), else a new pose."""
    pose = 0
    for f_index, family in progress(enumerate(families), total=len(families), desc="feedback",
                                    unit="object"):
        scene = None
        for trial in range(trials):
            if scene is None:
                pose += 1
                scene = sample_scene(jax.random.key(seed + 100 * f_index + pose),
                                     layout="single", families=[family])
                batch = render_depth(scene)
            planner = template_planner(library, distance, params)
            outcome, res, record = attempt(scene, batch, planner, gripper,
                                           jax.random.key(trial))
            log.append({"object": family, "trial": trial, "outcome": outcome, **record,
                        "entry": _entry_name(res, library)})
            tiles.append(_tile(batch, res, record, gripper, f"{family} t{trial}"))
            if outcome == "fail":
                library = tl.record_failure(
                    library, tp.Heightmap(res.info["candidate_heights"][0],
                                          res.info["candidate_types"][0]),
                    int(res.info["entry"][0]))
            else:
                scene = None  # new pose after a success (or when nothing was found)


def _counts(log):
    """success / fail / infeasible under each rule."""
    out = {}
    for rule in ("paper", "strict"):
        ok = sum(r[f"success_{rule}"] for r in log)
        infeasible = sum(r["failure_paper"] in (None, int(Failure.INFEASIBLE)) for r in log)
        out[rule] = {"success": ok, "fail": len(log) - ok - infeasible,
                     "infeasible": infeasible, "rate": ok / max(len(log), 1)}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--smoke", action="store_true",
                        help="one attempt of rows a and e (CI: the script runs end to end)")
    parser.add_argument("--quick", action="store_true", help="few attempts per row")
    parser.add_argument("--rows", default="abcdefg")
    parser.add_argument("--libraries", default=None,
                        help="folder with pr2.npz / barrett.npz (default: the packaged ones)")
    parser.add_argument("--out", default="out/seed004", help="output folder")
    parser.add_argument("--seed", type=int, default=4000)
    parser.add_argument("--rule", choices=("paper", "strict"), default="paper",
                        help="the rule the feedback rows act on (both are reported)")
    parser.add_argument("--feedback-k1", default=None, metavar="A_K1,B_K1",
                        help="eq. 6 k1 for distance A (row e) and B (row f) instead of the "
                             "defaults (development; use with a development --seed)")
    args = parser.parse_args(argv)
    SUCCESS_RULE[0] = args.rule
    fb_params = {"A": None, "B": None}
    if args.feedback_k1:
        for dist, k1 in zip("AB", (float(v) for v in args.feedback_k1.split(","))):
            fb_params[dist] = tp.default_params(dist).replace(
                k1=jax.numpy.asarray(k1, jax.numpy.float32))
    rows_wanted = "ae" if args.smoke else args.rows
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    pr2, barrett = pr2_gripper(), barrett_hand()
    lib_dir = Path(args.libraries) if args.libraries else tp.DEFAULT_LIBRARY_DIR
    lib_pr2 = tl.load_library(lib_dir / "pr2.npz") if set(rows_wanted) & set("abc") else None
    lib_bar = tl.load_library(lib_dir / "barrett.npz") if set(rows_wanted) & set("ef") \
        else None
    if args.smoke:
        n_a, n_b, n_e_obj, n_e, n_f_obj, n_f = 1, 1, 1, 1, 1, 1
    elif args.quick:
        n_a, n_b, n_e_obj, n_e, n_f_obj, n_f = 20, 17, 5, 3, 3, 3
    else:
        n_a, n_b, n_e_obj, n_e, n_f_obj, n_f = 95, 63, 10, 5, 6, 4
    out = Path(args.out)
    print(f"feedback acts on the {args.rule} rule; both rules reported", flush=True)
    print(f"{'row':<4}{'method':<40}{'n':>4} | {'paper rule: ok fail inf':>24} | "
          f"{'strict: ok':>11} | paper's table", flush=True)
    rows, logs, sheets = {}, {}, {}
    for row in rows_wanted:
        t0 = time.perf_counter()
        log: list = []
        tiles: list = []
        if row == "a":
            run_open_loop(template_planner(lib_pr2, "A"), pr2, ROW_A_FAMILIES, n_a, args.seed,
                          log, tiles)
        elif row in "bcd":
            planner = {"b": lambda: template_planner(lib_pr2, "A"),
                       "c": lambda: template_planner(lib_pr2, "B"),
                       "d": lambda: baseline_planner("antipodal")}[row]()
            run_open_loop(planner, pr2, HARD_FAMILIES, n_b, args.seed + 5000, log, tiles)
        elif row == "e":
            run_feedback(lib_bar, "A", barrett, BARRETT_TEST[:n_e_obj], n_e, args.seed + 7000,
                         log, tiles, fb_params["A"])
        elif row == "f":
            run_feedback(lib_bar, "B", barrett, BARRETT_SMALL[:n_f_obj], n_f, args.seed + 8000,
                         log, tiles, fb_params["B"])
        elif row == "g":
            fams = [f for f in BARRETT_SMALL[:n_f_obj] for _ in range(n_f)]
            run_open_loop(baseline_planner("pca"), barrett_pinch(), fams, len(fams),
                          args.seed + 8000, log, tiles, sim_gripper=barrett)
        else:
            raise ValueError(f"--rows: unknown row {row!r}")
        counts = _counts(log)
        paper = PAPER[row]
        rows[row] = {"method": LABELS[row], "attempts": len(log), **counts,
                     "paper_table": {"success": paper[0], "fail": paper[1],
                                     "infeasible": paper[2],
                                     "rate": paper[0] / sum(v or 0 for v in paper)},
                     "seconds": round(time.perf_counter() - t0, 1)}
        logs[row] = log
        p, s = counts["paper"], counts["strict"]
        print(f"{row + ')':<4}{LABELS[row]:<40}{len(log):>4} | {p['success']:>4} "
              f"({100 * p['rate']:3.0f}%) {p['fail']:>3} {p['infeasible']:>3} | "
              f"{s['success']:>3} ({100 * s['rate']:3.0f}%) | {paper[0]} "
              f"({100 * rows[row]['paper_table']['rate']:.0f}%) {paper[1]} {paper[2]} "
              f"[{rows[row]['seconds']} s]", flush=True)
        sheet = out / f"table1_{row}.png"
        report.write_contact_sheet(sheet, tiles, columns=10, tile_size=160,
                                   title=f"seed 004 Table 1 row {row}: {LABELS[row]}")
        sheets[row] = str(sheet)
        # written after every row, so a long run keeps what it has
        atomic_write_text(out / "table1.json", json.dumps(
            {"format": FORMAT, "rows": rows, "logs": logs, "smoke": args.smoke,
             "quick": args.quick, "feedback_rule": args.rule, "contact_sheets": sheets,
             "backend": "mujoco"}, indent=1))
        tables = [report.failure_table(logs[r], row_key="object",
                                       title=f"row {r}) {LABELS[r]}") for r in logs]
        atomic_write_text(out / "table1_failures.md",
                          f"<!-- format: {report.FAILURE_TABLE_FORMAT} -->\n\n"
                          + "\n".join(tables))
    print(f"wrote {out / 'table1.json'}, {out / 'table1_failures.md'} and the contact sheets",
          flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
