"""Do MJX and MuJoCo C give the same grasp outcomes? (issue 3, item 4)

Rolls out a fixed set of varied grasps (``jaxgrasp.sim.agreement``: parallel-jaw grasps on
a box, a sphere and a lying capsule; the box grasps again 2 cm deeper, so that most hands
meet the box top and the compliant approach stops; Barrett-like 3-finger grasps on the box
and the sphere; ``--per-scene`` grasps each) on both backends with the same SimConfig (the
papers' compliant approach by default) and reports, under both success rules, the fraction
of grasps with the same outcome (target >= 95%): the strict rule's failure class, and the
papers' rule's class. Also the per-class confusion (strict) and the timings.

    python experiments/sim_agreement.py --out results/sim_agreement.json [--per-scene 70]
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

from jaxgrasp.grippers import barrett_hand, pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.sim.agreement import AGREEMENT_SCENES, agreement_scene, perturbed_grasps
from jaxgrasp.types import Failure

# (name, agreement scene, gripper, shift of the grasp origin along world z in metres)
CASES = (("box", "box", "pr2", 0.0), ("sphere", "sphere", "pr2", 0.0),
         ("capsule", "capsule", "pr2", 0.0), ("box_deep", "box", "pr2", -0.02),
         ("box_barrett", "box", "barrett", 0.0), ("sphere_barrett", "sphere", "barrett", 0.0))
GRIPPERS = {"pr2": pr2_gripper, "barrett": barrett_hand}


def _write_json(path: str, payload: dict) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, json.dumps(payload, indent=2))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-scene", type=int, default=70)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    parser.add_argument("--quick", action="store_true", help="16 grasps per scene")
    parser.add_argument("--stiff", action="store_true",
                        help="the stiff approach (compliant_approach=False)")
    parser.add_argument("--cases", nargs="*", default=[c[0] for c in CASES])
    args = parser.parse_args()
    n = 16 if args.quick else args.per_scene
    config = SimConfig.from_yaml(compliant_approach=not args.stiff)
    names = [f.name.lower() for f in Failure]
    rows = {}
    total = same = same_paper = 0
    confusion = np.zeros((len(Failure), len(Failure)), int)  # [C outcome, MJX outcome]
    for name, kind, gripper_name, shift in CASES:
        if name not in args.cases:
            continue
        assert kind in AGREEMENT_SCENES
        gripper = GRIPPERS[gripper_name]()
        scene, _ = agreement_scene(kind)
        grasps = perturbed_grasps(kind, n, seed=args.seed)
        grasps = grasps.replace(position=grasps.position + np.array([0.0, 0.0, shift],
                                                                    np.float32))
        t0 = time.perf_counter()
        out_c = evaluate(scene, grasps, gripper=gripper, config=config, backend="mujoco")
        t_c = time.perf_counter() - t0
        t0 = time.perf_counter()
        out_x = evaluate(scene, grasps, gripper=gripper, config=config, backend="mjx")
        jax.block_until_ready(out_x.failure)
        t_x = time.perf_counter() - t0  # includes the first compilation for this topology
        fc, fx = np.asarray(out_c.failure), np.asarray(out_x.failure)
        for a, b in zip(fc, fx):
            confusion[a, b] += 1
        agree = int(np.sum(fc == fx))
        pc, px = np.asarray(out_c.failure_paper), np.asarray(out_x.failure_paper)
        agree_paper = int(np.sum(pc == px))
        kind = name
        rows[kind] = {
            "gripper": gripper.name, "shift_m": shift,
            "grasps": n, "agree": agree, "fraction": agree / n,
            "agree_paper_rule": agree_paper, "fraction_paper_rule": agree_paper / n,
            "success_paper_c": int(np.sum(out_c.success_paper)),
            "success_paper_mjx": int(np.sum(out_x.success_paper)),
            "c_outcomes": {names[i]: int(np.sum(fc == i)) for i in range(len(names))},
            "mjx_outcomes": {names[i]: int(np.sum(fx == i)) for i in range(len(names))},
            "seconds_c": t_c, "seconds_mjx_incl_compile": t_x,
            "max_lift_difference_where_both_succeed": float(np.max(
                np.abs(np.asarray(out_c.lift_height) - np.asarray(out_x.lift_height))
                [(fc == 0) & (fx == 0)], initial=0.0)),
        }
        total += n
        same += agree
        same_paper += agree_paper
        print(f"{kind:14s}: strict {agree}/{n} agree, papers' rule {agree_paper}/{n}  "
              f"C {rows[kind]['c_outcomes']}  MJX {rows[kind]['mjx_outcomes']}  "
              f"(C {t_c:.2f} s, MJX {t_x:.1f} s)", flush=True)
    frac = same / total
    print(f"agreement, strict rule: {same}/{total} = {100 * frac:.1f}% (target >= 95%); "
          f"papers' rule: {same_paper}/{total} = {100 * same_paper / total:.1f}%")
    print("confusion (rows C, columns MJX):", names)
    print(confusion)
    if args.out:
        _write_json(args.out, {
            "format": "jaxgrasp.sim_agreement", "version": 2,
            "device": jax.default_backend(), "config": config.__dict__,
            "per_scene": rows, "agree": same, "total": total, "fraction": frac,
            "agree_paper_rule": same_paper, "fraction_paper_rule": same_paper / total,
            "confusion_c_rows_mjx_cols": confusion.tolist(), "classes": names,
        })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
