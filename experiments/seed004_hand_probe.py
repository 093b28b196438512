"""Seed 004's 3-finger hand on simple shapes: a probe set of top and side grasps.

The hand model (``jaxgrasp.sim.grippers_mjcf``, three_finger) is judged here, apart from
any planner: per seed, 72 grasps (spheres, standing cylinders and boxes; 12 top and 12 side
grasps each) with random sizes, masses, frictions, grasp heights and offsets of a few
millimetres along the closing axis, the width being the object's extent along that axis.
The seeds are development seeds (no table's scene is drawn from them): choose hand
constants on them, then run the tables.

Prints, per shape and approach, the successes under the papers' rule and the strict rule
and the failure classes, and writes ``probe.json`` (format ``jaxgrasp.seed004_hand_probe/1``)
under ``--out``.

Usage:  python experiments/seed004_hand_probe.py [--seeds 0,1,2] [--out DIR]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from jaxgrasp.grippers import barrett_hand
from jaxgrasp.io import atomic_write_text
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.types import Failure, Grasps

FORMAT = "jaxgrasp.seed004_hand_probe/1"
DOWN = (0.0, 1.0, 0.0, 0.0)  # grasp z = world -z, grasp x = world x
_S = math.sqrt(0.5)
SIDE = (_S, -_S, 0.0, 0.0)  # grasp z = world +y, grasp x = world x
SHAPES = ("sphere", "cylinder", "box")
PER_CASE = 12  # grasps per (shape, approach) and seed
_SIDE_MIN_HEIGHT = 0.065  # side grasps: the palm's half side (6 cm) above the table, + 5 mm


def _object(rng, shape, side):
    """(GeomSpec, half extent along x, height above the table). Side grasps get objects
    tall enough for the palm (half side 6 cm) to pass above the table at mid height."""
    if shape == "sphere":
        r = rng.uniform(0.065, 0.09) if side else rng.uniform(0.03, 0.07)
        return GeomSpec("sphere", (r,)), r, 2 * r
    if shape == "cylinder":
        r = rng.uniform(0.025, 0.05)
        h = rng.uniform(0.07, 0.12) if side else rng.uniform(0.04, 0.1)
        return GeomSpec("cylinder", (r, h)), r, 2 * h
    hx, hy = rng.uniform(0.02, 0.05), rng.uniform(0.02, 0.05)
    hz = rng.uniform(0.07, 0.12) if side else rng.uniform(0.03, 0.1)
    return GeomSpec("box", (hx, hy, hz)), hx, 2 * hz


def probe_cases(seed: int):
    """The seed's 72 (name, scene, grasp) cases: one object per scene."""
    rng = np.random.default_rng(seed)
    cases = []
    for shape in SHAPES:
        for approach in ("top", "side"):
            for i in range(PER_CASE):
                geom, half_x, height = _object(rng, shape, approach == "side")
                obj = ObjectSpec(name=shape, family=shape, geoms=(geom,),
                                 mass=float(rng.uniform(0.1, 0.5)),
                                 friction=float(rng.uniform(0.5, 1.0)))
                scene = SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, height / 2)),))
                dx = rng.uniform(-0.005, 0.005)
                if approach == "top":
                    z = height - rng.uniform(0.3, 0.6) * min(height, 0.1)
                    pos, quat = (dx, 0.0, z), DOWN
                else:
                    z = max(rng.uniform(0.35, 0.55) * height, _SIDE_MIN_HEIGHT)
                    pos = (dx, rng.uniform(-0.015, 0.005), z)
                    quat = SIDE
                cases.append((f"{shape}-{approach}-{i}", scene, pos, quat, 2 * half_x))
    return cases


def run(seeds, *, config=None, limit=None):
    """Outcomes of every case (the first ``limit`` per seed, all for None): a list of records
    (name, seed, both rules, failure codes)."""
    config = config or SimConfig.from_yaml()
    hand = barrett_hand()
    records = []
    for seed in seeds:
        for name, scene, pos, quat, width in list(probe_cases(seed))[:limit]:
            grasps = Grasps(position=jnp.asarray([pos], jnp.float32),
                            quaternion=jnp.asarray([quat], jnp.float32),
                            width=jnp.asarray([width], jnp.float32), score=jnp.zeros(1),
                            valid=jnp.ones(1, bool), fingers=jnp.zeros((1, 1), jnp.float32))
            out = evaluate(scene, grasps, gripper=hand, config=config, backend="mujoco")
            records.append({"case": name, "seed": seed,
                            "success_paper": bool(out.success_paper[0]),
                            "success_strict": bool(out.success_strict[0]),
                            "failure": int(out.failure[0]),
                            "failure_paper": int(out.failure_paper[0])})
    return records


def summarise(records):
    """Lines of text: per shape and approach, both rules and the papers' failure classes."""
    groups = collections.defaultdict(list)
    for r in records:
        groups[r["case"].rsplit("-", 1)[0]].append(r)
    lines = [f"{'case':<16}{'n':>4}{'paper':>7}{'strict':>8}  failures (papers' rule)"]
    for key in sorted(groups) + ["all"]:
        rs = records if key == "all" else groups[key]
        fails = collections.Counter(Failure(r["failure_paper"]).name.lower() for r in rs
                                    if not r["success_paper"])
        lines.append(f"{key:<16}{len(rs):>4}{sum(r['success_paper'] for r in rs):>7}"
                     f"{sum(r['success_strict'] for r in rs):>8}  {dict(fails)}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--out", default="out/seed004_probe")
    parser.add_argument("--smoke", action="store_true",
                        help="seed 0, the first 4 cases only: the script runs")
    args = parser.parse_args(argv)
    seeds = [0] if args.smoke else [int(s) for s in args.seeds.split(",")]
    t0 = time.perf_counter()
    records = run(seeds, limit=4 if args.smoke else None)
    lines = summarise(records)
    print("\n".join(lines), flush=True)
    print(f"[{time.perf_counter() - t0:.0f} s]")
    out = Path(args.out)
    atomic_write_text(out / "probe.json", json.dumps(
        {"format": FORMAT, "seeds": seeds, "backend": "mujoco", "records": records,
         "summary": lines}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
