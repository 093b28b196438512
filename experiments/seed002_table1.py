"""Seed 002, Table I: grasping novel objects (Klingbeil et al. 2011) in simulation.

Six object kinds like the paper's Table I (mug, helmet-like dome, robot-arm-like link, foam
block, cup, bowl), ``--trials`` single-object scenes each at random poses, rendered with
sensor noise; the top grasp of each planner (planar_slices, the PCA planner and the antipodal
sampler, on the same scenes) is executed in the simulator (MuJoCo C). Also cluttered scenes
(3-6 objects): success of the top grasp and how often more than one object is lifted.

Success is reported under both of the simulator's rules side by side (``Outcomes``): the
papers' (lifted and held; touch on the compliant approach and slip allowed) and the strict
one (no touch on the approach, no slip). ``--compare-stiff`` also executes the same grasps
with the stiff approach of the protocol before issue 13 (``compliant_approach=False``).

The camera renders 640 x 480 by default (``--width``; the planner's top-view grid follows
the camera's pixel footprint). Writes ``OUT/table1.json`` (format_version 3),
``OUT/table1.md``, ``OUT/failures.md`` (object x failure class under both rules, one table
per planner: :func:`jaxgrasp.compose.report.failure_table`) and ``OUT/contact_sheet.png``
(planar_slices' chosen grasp of every trial with its outcome:
:func:`jaxgrasp.compose.report.write_contact_sheet`).

    python experiments/seed002_table1.py --out out/seed002            # 20 trials per object
    python experiments/seed002_table1.py --quick --out out/seed002     # 4 trials, 4 clutter
    python experiments/seed002_table1.py --smoke                       # 1 trial, 160 x 120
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

from jaxgrasp.compose.report import Tile, failure_table, write_contact_sheet
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners import baselines, planar_slices
from jaxgrasp.runtime import enable_compilation_cache
from jaxgrasp.scene.noise import SensorNoise
from jaxgrasp.scene.render import render_scene
from jaxgrasp.scene.sampler import sample_scene
from jaxgrasp.scene.spec import CameraSpec
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.types import Failure, Grasps

FORMAT_VERSION = 3  # 2: success under both rules; 3: failure_paper codes, camera size
OBJECTS = ("mug", "dome", "link", "foam_block", "cup", "bowl")
PAPER_NAMES = {"mug": "Mug", "dome": "Helmet", "link": "Robot arm", "foam_block": "Foam",
               "cup": "Cup", "bowl": "Bowl"}
PAPER = {"mug": 90, "dome": 95, "link": 85, "foam_block": 95, "cup": 90, "bowl": 95}
ALL_PLANNERS = ("planar_slices", "pca", "antipodal")
PLANNERS: list[str] = list(ALL_PLANNERS)  # --planners narrows it (planar_slices first)


PLANAR_OPTIONS: dict = {}
COMPARE_STIFF: list[bool] = [False]
TILES: list[Tile] = []  # planar_slices' chosen grasp per trial, for the contact sheet


def plan_top(name: str, batch, gripper, key) -> Grasps:
    """The top grasp of one planner ([1]); an invalid grasp when the planner found none."""
    if name == "planar_slices":
        result = planar_slices.plan_from_depth(batch, gripper=gripper, key=key, num_grasps=16,
                                               **PLANAR_OPTIONS)
    else:
        result = baselines.plan_from_depth(batch, gripper=gripper, key=key, num_grasps=16,
                                           planner=name)
    return jax.tree.map(lambda x: x[:1], result.grasps), int(result.status)


def concat(grasps: list[Grasps]) -> Grasps:
    g = [x.replace(fingers=None) for x in grasps]
    return jax.tree.map(lambda *xs: jnp.concatenate(xs, 0), *g)


def run_scene(scene, key, gripper, noise, title=""):
    """Renders a scene, plans with every planner, executes each top grasp; per planner dict."""
    k_render, k_plan = jax.random.split(key)
    batch = render_scene(scene, noise=noise, key=k_render)
    tops, statuses, times = [], [], []
    for name in PLANNERS:
        t0 = time.perf_counter()
        g, status = plan_top(name, batch, gripper, k_plan)
        jax.block_until_ready(g)
        times.append(time.perf_counter() - t0)
        tops.append(g)
        statuses.append(status)
    grasps = concat(tops)
    outcomes = evaluate(scene, grasps, gripper=gripper, backend="mujoco")
    stiff = None
    if COMPARE_STIFF[0]:
        stiff = evaluate(scene, grasps, gripper=gripper, backend="mujoco",
                         config=SimConfig.from_yaml(compliant_approach=False))
    rows = {}
    for i, name in enumerate(PLANNERS):
        rows[name] = dict(
            success_paper=bool(outcomes.success_paper[i]),
            success_strict=bool(outcomes.success_strict[i]),
            failure=Failure(int(outcomes.failure[i])).name.lower(),  # strict rule's class
            failure_code=int(outcomes.failure[i]) if bool(tops[i].valid[0]) else None,
            failure_paper_code=(int(outcomes.failure_paper[i]) if bool(tops[i].valid[0])
                                else None),
            num_lifted=int(outcomes.num_lifted[i]),
            found=bool(tops[i].valid[0]),
            status=statuses[i],
            plan_seconds=times[i],
        )
        if stiff is not None:
            rows[name]["stiff"] = dict(success_paper=bool(stiff.success_paper[i]),
                                       success_strict=bool(stiff.success_strict[i]),
                                       failure=Failure(int(stiff.failure[i])).name.lower())
    found = bool(tops[0].valid[0])
    TILES.append(Tile(depth=np.asarray(batch.depth), camera=batch.camera,
                      grasps=jax.tree.map(np.asarray, tops[0]) if found else None,
                      gripper=gripper,
                      failure=rows[PLANNERS[0]]["failure_code"],
                      failure_paper=rows[PLANNERS[0]]["failure_paper_code"],
                      chosen=0 if found else None, title=title))
    return rows


def failure_tables(result: dict) -> str:
    """Object x failure class under both rules, one table per planner (markdown)."""
    parts = ["# Seed 002: failures per object (top grasp of each trial)", "",
             "`no grasp`: the planner returned no valid grasp (not simulated).", ""]
    for p in PLANNERS:
        records = [dict(object=obj, failure=r[p]["failure_code"],
                        failure_paper=r[p]["failure_paper_code"])
                   for obj, rows in result["per_trial"].items() for r in rows]
        if result.get("clutter"):
            records += [dict(object="clutter", failure=r[p]["failure_code"],
                             failure_paper=r[p]["failure_paper_code"])
                        for r in result["clutter"]["per_trial"]]
        if records:
            parts += [failure_table(records, row_key="object", title=p), ""]
    return "\n".join(parts)


def summarise(rows: list[dict]) -> dict:
    out = {}
    rate = lambda v: float(v.mean()) if len(v) else float("nan")  # noqa: E731
    for name in PLANNERS:
        paper = np.array([r[name]["success_paper"] for r in rows], float)
        strict = np.array([r[name]["success_strict"] for r in rows], float)
        lifted = np.array([r[name]["num_lifted"] for r in rows])
        fails: dict[str, int] = {}  # strict rule's failure classes
        for r in rows:
            if not r[name]["success_strict"]:
                fails[r[name]["failure"]] = fails.get(r[name]["failure"], 0) + 1
        out[name] = dict(success_rate_paper=rate(paper), successes_paper=int(paper.sum()),
                         success_rate_strict=rate(strict), successes_strict=int(strict.sum()),
                         trials=len(paper), double_picks=int((lifted > 1).sum()),
                         failures_strict=fails)
        if rows and "stiff" in rows[0][name]:
            sp = np.array([r[name]["stiff"]["success_paper"] for r in rows], float)
            ss = np.array([r[name]["stiff"]["success_strict"] for r in rows], float)
            out[name]["stiff"] = dict(success_rate_paper=rate(sp), success_rate_strict=rate(ss))
    return out


def markdown(result: dict) -> str:
    lines = ["# Seed 002 Table I in simulation (top grasp executed, MuJoCo C)", "",
             f"{result['trials']} trials per object, PR2-like gripper, "
             f"{result['camera'][1]} x {result['camera'][0]} depth, sensor noise on. Each "
             "cell: success under the papers' rule (lifted and held) / the strict rule (no "
             "touch on the approach, no slip).", "",
             "| object | paper (Klingbeil 2011) | " + " | ".join(
                 {"pca": "PCA"}.get(p, p) for p in PLANNERS) + " |",
             "|---|---|" + "---|" * len(PLANNERS)]
    means = {p: [] for p in PLANNERS}
    for obj in OBJECTS:
        if obj not in result["objects"]:
            continue
        s = result["objects"][obj]
        cells = []
        for p in PLANNERS:
            rate = 100 * s[p]["success_rate_paper"]
            means[p].append(rate)
            cells.append(f"{rate:.0f}% / {100 * s[p]['success_rate_strict']:.0f}% "
                         f"({s[p]['successes_paper']}/{s[p]['successes_strict']} of "
                         f"{s[p]['trials']})")
        lines.append(f"| {obj} ({PAPER_NAMES[obj]}) | {PAPER[obj]}% | " + " | ".join(cells)
                     + " |")
    paper = np.array([PAPER[o] for o in OBJECTS if o in result["objects"]], float)
    if len(paper) > 1:  # (a clutter-only run has no single-object rows)
        cells = [f"{np.mean(means[p]):.1f} +- {np.std(means[p], ddof=1):.1f} (papers' rule)"
                 for p in PLANNERS]
        lines.append(f"| mean +- std | {paper.mean():.1f} +- {paper.std(ddof=1):.1f} | "
                     + " | ".join(cells) + " |")
    if result.get("clutter"):
        c = result["clutter"]
        lines += ["", f"Cluttered scenes (3-6 objects of the six kinds), {c['trials']} scenes:",
                  "", "| planner | top-grasp success, papers' / strict rule | two or more "
                  "objects lifted |", "|---|---|---|"]
        for p in PLANNERS:
            cs = c["summary"][p]
            lines.append(f"| {p} | {100 * cs['success_rate_paper']:.0f}% / "
                         f"{100 * cs['success_rate_strict']:.0f}% ({cs['successes_paper']}/"
                         f"{cs['successes_strict']} of {c['trials']}) | "
                         f"{cs['double_picks']} |")
    if any("stiff" in o[p] for o in result["objects"].values() for p in PLANNERS):
        lines += ["", "Same grasps with the stiff approach (before issue 13), papers' / strict "
                  "rule:", ""]
        for obj, s in result["objects"].items():
            lines.append(f"- {obj}: " + ", ".join(
                f"{p} {100 * s[p]['stiff']['success_rate_paper']:.0f}% / "
                f"{100 * s[p]['stiff']['success_rate_strict']:.0f}%" for p in PLANNERS))
    lines += ["", "Failure kinds per planner (single-object trials, strict rule):", ""]
    for p in PLANNERS:
        total: dict[str, int] = {}
        for obj in result["objects"].values():
            for k, v in obj[p]["failures_strict"].items():
                total[k] = total.get(k, 0) + v
        lines.append(f"- {p}: {total or 'none'}")
    return "\n".join(lines) + "\n"


def _verdict(row: dict) -> str:
    """'ok' (both rules), 'ok(paper)/<strict failure>' or the failure."""
    if row["success_strict"]:
        return "ok"
    return f"ok(paper)/{row['failure']}" if row["success_paper"] else row["failure"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/seed002", help="output folder")
    parser.add_argument("--trials", type=int, default=20, help="trials per object kind")
    parser.add_argument("--clutter-trials", type=int, default=20, help="cluttered scenes")
    parser.add_argument("--seed", type=int, default=2011)
    parser.add_argument("--objects", nargs="*", default=list(OBJECTS))
    parser.add_argument("--quick", action="store_true", help="4 trials and 4 cluttered scenes")
    parser.add_argument("--smoke", action="store_true",
                        help="one mug trial at 160 x 120, no clutter (CI)")
    parser.add_argument("--width", type=int, default=640,
                        help="depth image width (height = 3/4 of it)")
    parser.add_argument("--planar-options", default="{}",
                        help='JSON options for planar_slices, e.g. \'{"approach": "vertical"}\'')
    parser.add_argument("--planners", nargs="*", default=list(ALL_PLANNERS),
                        help="planners to run on the same scenes (default: all three; "
                             "planar_slices, if named, is the contact sheet's)")
    parser.add_argument("--compare-stiff", action="store_true",
                        help="also execute each grasp with the stiff approach (before issue 13)")
    args = parser.parse_args(argv)
    COMPARE_STIFF[0] = args.compare_stiff
    unknown_planners = sorted(set(args.planners) - set(ALL_PLANNERS))
    if unknown_planners or not args.planners:
        parser.error(f"--planners: unknown {unknown_planners}; known: {list(ALL_PLANNERS)}")
    PLANNERS[:] = [p for p in ALL_PLANNERS if p in args.planners]
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    PLANAR_OPTIONS.update(json.loads(args.planar_options))
    if args.quick:
        args.trials, args.clutter_trials = 4, 4
    if args.smoke:
        args.trials, args.clutter_trials, args.width, args.objects = 1, 0, 160, ["mug"]
    if args.width < 16 or args.width % 4:
        parser.error(f"--width must be a multiple of 4 and >= 16, got {args.width}")
    camera = CameraSpec(height=args.width * 3 // 4, width=args.width)
    unknown = sorted(set(args.objects) - set(OBJECTS))
    if unknown:
        parser.error(f"--objects: unknown {unknown}; known: {list(OBJECTS)}")
    out = Path(args.out)
    gripper = pr2_gripper()
    noise = SensorNoise()
    root = jax.random.key(args.seed)
    result = dict(format_version=FORMAT_VERSION, experiment="seed002_table1",
                  trials=args.trials, seed=args.seed, backend="mujoco",
                  camera=[camera.height, camera.width],
                  gripper=gripper.name, planar_options=PLANAR_OPTIONS, planners=PLANNERS,
                  objects={},
                  per_trial={}, paper=PAPER)
    t_start = time.time()
    for obj in args.objects:
        oi = list(OBJECTS).index(obj)  # the same scenes whichever subset runs
        rows = []
        for t in range(args.trials):
            key = jax.random.fold_in(jax.random.fold_in(root, oi), t)
            k_scene, k_run = jax.random.split(key)
            scene = sample_scene(k_scene, layout="single", families=[obj], camera=camera)
            rows.append(run_scene(scene, k_run, gripper, noise, title=f"{obj} {t}"))
            print(f"[{time.time() - t_start:7.1f}s] {obj} trial {t}: "
                  + ", ".join(f"{p}={_verdict(rows[-1][p])}" for p in PLANNERS), flush=True)
        result["objects"][obj] = summarise(rows)
        result["per_trial"][obj] = rows
        atomic_write_text(out / "table1.json", json.dumps(result, indent=1))
    if args.clutter_trials:
        rows = []
        for t in range(args.clutter_trials):
            key = jax.random.fold_in(jax.random.fold_in(root, 1000), t)
            k_scene, k_run = jax.random.split(key)
            scene = sample_scene(k_scene, layout="cluttered", families=list(OBJECTS),
                                 camera=camera)
            rows.append(run_scene(scene, k_run, gripper, noise, title=f"clutter {t}"))
            print(f"[{time.time() - t_start:7.1f}s] clutter {t} ({len(scene.objects)} objects): "
                  + ", ".join(f"{p}={_verdict(rows[-1][p])}/lifted {rows[-1][p]['num_lifted']}"
                              for p in PLANNERS),
                  flush=True)
        result["clutter"] = dict(trials=len(rows), summary=summarise(rows), per_trial=rows)
    result["wall_seconds"] = time.time() - t_start
    atomic_write_text(out / "table1.json", json.dumps(result, indent=1))
    md = markdown(result)
    atomic_write_text(out / "table1.md", md)
    failures = failure_tables(result)
    atomic_write_text(out / "failures.md", failures)
    write_contact_sheet(out / "contact_sheet.png", TILES, columns=10,
                        title=f"seed 002, planar_slices' top grasp per trial "
                              f"({len(TILES)} trials)")
    print(md)
    print(failures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
