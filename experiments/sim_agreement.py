"""Do MJX and MuJoCo C give the same grasp outcomes? (issue 3, item 4)

Rolls out a fixed set of varied parallel-jaw grasps (``jaxgrasp.sim.agreement``: a box, a
sphere and a lying capsule, 70 grasps each = 210) on both backends with the same SimConfig
and reports the fraction of grasps with the same outcome class (target >= 95%), the
per-class confusion, and the timings.

    python experiments/sim_agreement.py --out results/sim_agreement.json [--per-scene 70]
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.sim.agreement import AGREEMENT_SCENES, agreement_scene, perturbed_grasps
from jaxgrasp.types import Failure


def _write_json(path: str, payload: dict) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, json.dumps(payload, indent=2))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-scene", type=int, default=70)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    parser.add_argument("--quick", action="store_true", help="16 grasps per scene")
    args = parser.parse_args()
    n = 16 if args.quick else args.per_scene
    config = SimConfig.from_yaml()
    gripper = pr2_gripper()
    names = [f.name.lower() for f in Failure]
    rows = {}
    total = same = 0
    confusion = np.zeros((len(Failure), len(Failure)), int)  # [C outcome, MJX outcome]
    for kind in AGREEMENT_SCENES:
        scene, _ = agreement_scene(kind)
        grasps = perturbed_grasps(kind, n, seed=args.seed)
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
        rows[kind] = {
            "grasps": n, "agree": agree, "fraction": agree / n,
            "c_outcomes": {names[i]: int(np.sum(fc == i)) for i in range(len(names))},
            "mjx_outcomes": {names[i]: int(np.sum(fx == i)) for i in range(len(names))},
            "seconds_c": t_c, "seconds_mjx_incl_compile": t_x,
            "max_lift_difference_where_both_succeed": float(np.max(
                np.abs(np.asarray(out_c.lift_height) - np.asarray(out_x.lift_height))
                [(fc == 0) & (fx == 0)], initial=0.0)),
        }
        total += n
        same += agree
        print(f"{kind:8s}: {agree}/{n} agree  C {rows[kind]['c_outcomes']}  "
              f"MJX {rows[kind]['mjx_outcomes']}  (C {t_c:.2f} s, MJX {t_x:.1f} s)")
    frac = same / total
    print(f"agreement: {same}/{total} = {100 * frac:.1f}% (target >= 95%)")
    print("confusion (rows C, columns MJX):", names)
    print(confusion)
    if args.out:
        _write_json(args.out, {
            "format": "jaxgrasp.sim_agreement", "version": 1,
            "device": jax.default_backend(), "config": config.__dict__,
            "per_scene": rows, "agree": same, "total": total, "fraction": frac,
            "confusion_c_rows_mjx_cols": confusion.tolist(), "classes": names,
        })
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
