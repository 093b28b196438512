"""Seed 002, Tables II and III: the autonomous checkout robot (Klingbeil et al. 2011) in
simulation, beside the paper's numbers.

Table II: the ten items x 5 orientations, one at a time. Table III: 5 cluttered (4-5 items)
and 5 very cluttered (5-7 items, touching, one stacked) scenes. Each trial runs the whole
pipeline (jaxgrasp.checkout: depth -> planar_slices -> grasp and lift in MuJoCo C -> scan
camera, 12 wrist rolls of 30 degrees + the exposing maneuver, 2 MP renders -> zxing-cpp and
OpenCV over 45-degree image rotations in worker processes -> put back and regrasp, or drop
into the bag). Success is the paper's rule: grasped, lifted, barcode read, dropped in the bag
(the simulator's strict grasp rule has no counterpart here: the trial outcome is what the
paper scored). Also counted: regrasps, those caused by the gripper hiding the label, trials
where two items were lifted, wrong codes, and the time per trial split into plan, simulate,
render and decode (decode: the time the main process waited for the pool).

Writes OUT/checkout.json (format_version 1; rewritten after every trial, so a killed run
keeps what it finished), OUT/checkout.md and OUT/contact_sheet.png.

    python experiments/seed002_checkout.py --out out/seed002_checkout          # both tables
    python experiments/seed002_checkout.py --tables ii --items 2 --out out/x    # a subset
    python experiments/seed002_checkout.py --smoke                               # 1 trial
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.items import ITEM_NAMES, PAPER_NAMES
from jaxgrasp.checkout.report import (
    PAPER_TABLE_II,
    PAPER_TABLE_III,
    trial_record,
    write_contact_sheet,
)
from jaxgrasp.checkout.trials import open_pool, run_trials
from jaxgrasp.io import atomic_write_text
from jaxgrasp.runtime import enable_compilation_cache

FORMAT_VERSION = 1


def _frac(a: int, b: int) -> str:
    return f"{a}/{b}"


def table_ii(records: list[dict]) -> tuple[list[str], dict]:
    lines = ["| item | paper: grasping | paper: barcode id. | paper: overall | grasping | "
             "barcode id. | overall | regrasps (label hidden by gripper) |",
             "|---|---|---|---|---|---|---|---|"]
    total = dict(ok=0, n=0)
    for name in ITEM_NAMES:
        rows = [r for r in records if r["items"] == [name]]
        if not rows:
            continue
        code = rows[0]["codes"][name]
        grasped = sum(any(name in run["held"] for run in r["runs"]) for r in rows)
        read = sum(any(code in run["decoded"] for run in r["runs"]) for r in rows)
        ok = sum(r["successes"] for r in rows)
        regrasps = sum(run["regrasps"] for r in rows for run in r["runs"])
        hidden = sum(run["regrasps_label_hidden_by_gripper"] for r in rows for run in r["runs"])
        p = PAPER_TABLE_II[name]
        lines.append(f"| {PAPER_NAMES[name]} | {p[0]} | {p[1]} | {p[2]} | "
                     f"{_frac(grasped, len(rows))} | {_frac(read, grasped)} | "
                     f"{_frac(ok, len(rows))} | {regrasps} ({hidden}) |")
        total["ok"] += ok
        total["n"] += len(rows)
    lines.append(f"| **overall** | | | 49/50 | | | **{total['ok']}/{total['n']}** | |")
    return lines, total


def table_iii(records: list[dict]) -> tuple[list[str], dict]:
    lines = ["| scene | scenario | paper | overall | regrasps (label hidden) | two items "
             "lifted |", "|---|---|---|---|---|---|"]
    total = dict(ok=0, n=0)
    for k, r in enumerate(records):
        kind = "cluttered" if r["scene"].startswith("cluttered") else "very_cluttered"
        paper = [p for p in PAPER_TABLE_III if p[0] == kind]
        idx = int(r["scene"].rsplit("_", 1)[1])
        paper_cell = paper[idx][1] if idx < len(paper) else "-"
        regrasps = sum(run["regrasps"] for run in r["runs"])
        hidden = sum(run["regrasps_label_hidden_by_gripper"] for run in r["runs"])
        two = sum(run["two_items_lifted"] for run in r["runs"])
        lines.append(f"| {k + 1} | {kind.replace('_', ' ')} | {paper_cell} | "
                     f"{_frac(r['successes'], r['num_items'])} | {regrasps} ({hidden}) | {two} |")
        total["ok"] += r["successes"]
        total["n"] += r["num_items"]
    lines.append(f"| **overall** | | 46/50 | **{total['ok']}/{total['n']}** | | |")
    return lines, total


def timing(records: list[dict]) -> list[str]:
    if not records:
        return []
    keys = ("plan", "simulate", "render", "decode")
    mean = {k: float(np.mean([r["seconds"][k] for r in records])) for k in keys}
    wall = float(np.mean([r["wall_seconds"] for r in records]))
    med = float(np.median([r["wall_seconds"] for r in records]))
    return ["| plan | simulate | render | decode (wait) | wall (mean) | wall (median) |",
            "|---|---|---|---|---|---|",
            "| " + " | ".join(f"{mean[k]:.1f} s" for k in keys) + f" | {wall:.1f} s | "
            f"{med:.1f} s |"]


FAILURE_CLASSES = ("knocked off the table", "no grasp planned", "grasp lifted nothing",
                   "dropped before a code was read",
                   "lifted, no code confirmed", "code read, missed the bag",
                   "bagged with another item")


def failure_class(record: dict, name: str) -> str | None:
    """Why item ``name`` of a trial failed (None: it succeeded), from its runs' records."""
    if record["success"][name]:
        return None
    code = record["codes"][name]
    held = [run for run in record["runs"] if name in run["held"]]
    if not held:
        if name in record.get("off_table", []):  # pushed or rolled off, never lifted
            return "knocked off the table"
        events = [e for run in record["runs"] for e in run["events"]]
        return "grasp lifted nothing" if "missed" in events else "no grasp planned"
    if not any(code in run["decoded"] for run in held):
        dropped = any(e in ("dropped", "lost") for run in held for e in run["events"])
        return "dropped before a code was read" if dropped else "lifted, no code confirmed"
    if not any(name in run["bagged"] for run in held):
        return "code read, missed the bag"
    return "bagged with another item"


def failures(records: list[dict]) -> list[str]:
    counts = {c: 0 for c in FAILURE_CLASSES}
    for r in records:
        for name in r["items"]:
            c = failure_class(r, name)
            if c is not None:
                counts[c] += 1
    skipped = sum(run.get("repeated_grasps_skipped", 0) for r in records for run in r["runs"])
    return (["| " + " | ".join(FAILURE_CLASSES) + " |", "|" + "---|" * len(FAILURE_CLASSES),
             "| " + " | ".join(str(counts[c]) for c in FAILURE_CLASSES) + " |", "",
             f"Candidates skipped as repeats of a tried grasp (GraspMemory): {skipped}."])


def markdown(doc: dict) -> str:
    lines = ["# Seed 002 checkout robot in simulation (Tables II and III)", "",
             f"Machine: {doc['machine']}. Scan camera {doc['config']['scan_width']}x"
             f"{doc['config']['scan_height']}, {doc['config']['workers']} decoding workers. "
             "Success = the paper's rule: grasped, lifted, barcode read, dropped in the bag.",
             ""]
    for table, fn in (("ii", table_ii), ("iii", table_iii)):
        recs = doc["tables"].get(table, [])
        if not recs:
            continue
        rows, total = fn(recs)
        lines += [f"## Table {table.upper()}", ""] + rows + [""]
        lines += ["Failed items by cause:", ""] + failures(recs) + [""]
        lines += ["Time per trial (mean):", ""] + timing(recs) + [""]
    wrong = sum(r["wrong_codes"] for recs in doc["tables"].values() for r in recs)
    lines.append(f"Wrong codes (a decoded code that is not a held item's): {wrong}.")
    resets = sum(r.get("simulator_resets", 0) for recs in doc["tables"].values() for r in recs)
    two = sum(run["two_items_lifted"] for recs in doc["tables"].values() for r in recs
              for run in r["runs"])
    lines.append(f"Two items lifted (events, each put back apart): {two}. MuJoCo resets "
                 f"(unstable step, the whole state back to the scene's start): {resets}.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/seed002_checkout")
    ap.add_argument("--tables", default="ii,iii", help="comma list of ii, iii")
    ap.add_argument("--items", type=int, default=10, help="Table II: first N items")
    ap.add_argument("--orientations", type=int, default=5, help="Table II: per item (<= 5)")
    ap.add_argument("--scenes", type=int, default=5, help="Table III: scenes of each kind")
    ap.add_argument("--first-scene", type=int, default=0,
                    help="Table III: index of the first scene of each kind")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--rolling-friction", type=float, default=None,
                    help="items' and table's rolling resistance (m; default the config's, "
                         "0 = the scene builder's condim 4, as before session 8)")
    ap.add_argument("--top-fill", choices=("lowest", "shadow", "average"), default=None,
                    help="the planner's top-view hole filling (default: the pinned setting, "
                         "shadow since session 8; lowest before)")
    ap.add_argument("--smoke", action="store_true",
                    help="one single-item trial at 800x600 (half the field of view)")
    args = ap.parse_args(argv)
    enable_compilation_cache()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    overrides = {}
    if args.workers is not None:
        overrides["workers"] = args.workers
    if args.rolling_friction is not None:
        overrides["rolling_friction"] = args.rolling_friction
    if args.smoke:
        overrides.update(scan_width=800, scan_height=600, scan_fovy=15.0, workers=0)
    config = CheckoutConfig.from_yaml(**overrides)
    if args.top_fill is not None:
        settings = {k: dict(v) for k, v in config.planner_settings.items()}
        settings["config"]["top_fill"] = args.top_fill
        config = dataclasses.replace(config, planner_settings=settings)
    tables = [t.strip() for t in args.tables.split(",") if t.strip()]
    for t in tables:
        if t not in ("ii", "iii"):
            raise SystemExit(f"--tables: unknown table {t!r} (ii, iii)")
    doc = dict(format_version=FORMAT_VERSION, seed=args.seed,
               machine=f"{platform.machine()} {platform.processor() or ''}, "
                       "2-core CPU shared with other jobs (EGL software rendering)",
               config=config.as_dict(),
               tables={})
    plan: list[tuple[str, str, int, int]] = []  # (table, kind, start, count)
    if args.smoke:
        plan = [("ii", "single", 1, 1)]
    else:
        if "ii" in tables:
            for i in range(min(args.items, 10)):
                plan.append(("ii", "single", 5 * i, min(args.orientations, 5)))
        if "iii" in tables:
            plan.append(("iii", "cluttered", args.first_scene, args.scenes))
            plan.append(("iii", "very_cluttered", args.first_scene, args.scenes))
    results = []
    t_start = time.perf_counter()
    pool = open_pool(config).__enter__()  # one pool (workers started once) for every series
    doc["pool_start_seconds"] = round(time.perf_counter() - t_start, 2)
    try:
        for table, kind, start, count in plan:
            for result, seconds in run_trials(kind, count, seed=args.seed, config=config,
                                              start=start, pool=pool):
                rec = trial_record(result)
                rec["wall_seconds"] = round(seconds, 3)
                doc["tables"].setdefault(table, []).append(rec)
                results.append(result)
                s = rec["seconds"]
                print(f"{table:>3} {result.scene:<18} {rec['successes']}/{rec['num_items']} "
                      f"plan {s['plan']:.1f} sim {s['simulate']:.1f} render {s['render']:.1f} "
                      f"decode {s['decode']:.1f} wall {seconds:.1f} s", flush=True)
                atomic_write_text(out / "checkout.json", json.dumps(doc, indent=1))
    finally:
        pool.close()
    doc["total_seconds"] = round(time.perf_counter() - t_start, 1)
    atomic_write_text(out / "checkout.json", json.dumps(doc, indent=1))
    text = markdown(doc)
    atomic_write_text(out / "checkout.md", text)
    write_contact_sheet(out / "contact_sheet.png", results)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
