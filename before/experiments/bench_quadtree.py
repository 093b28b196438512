"""Benchmark of the seed 000 quadtree planner: whole ``plan_from_depth`` on a 640 x 480 scene.

    python experiments/bench_quadtree.py [--quick] [--out out/bench_quadtree.json]

Measures, on ``jax.default_backend()`` (CPU here, GPU where present), in one run:
  - the first call of ``jaxgrasp.planners.plan_from_depth("quadtree", ...)`` (compile + run)
    and the warm call (median of repeated calls after a warm-up, ``block_until_ready``) on a
    640 x 480 top-down depth map of a planar part with a known camera pose;
  - where the protocol is present: the host-side ``prepare`` and the batched ``plan`` alone,
    and the number of compiles of the batched plan over four camera distances, three grippers
    (PR2, a narrow and a wide jaw) and a second same-shaped call (0 is the target);
  - the OpenCV/NumPy reference (``tests/reference_quadtree.py``: cv2 image pipeline, Python
    quadtree) on the same binary top view, and the speed-up of the JAX path over it.
The same script runs on an older checkout (only the dispatcher is needed), so that before and
after can be measured in one session: ``PYTHONPATH=<old checkout> python <this script>``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxgrasp.planners as planners
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.scene import planar_parts as pp
from jaxgrasp.types import Camera, DepthBatch

FORMAT_VERSION = 2
ROOT = Path(__file__).resolve().parents[1]
FX = 600.0
TABLE_DISTANCES = (0.45, 0.55, 0.65, 0.75)  # camera above the table, metres
THICKNESS = 0.02
GRIPPERS = {"pr2": pr2_gripper(),
            "narrow": pr2_gripper(name="narrow", max_width=0.05, finger_thickness=0.006,
                                  pad_width=0.012),
            "wide": pr2_gripper(name="wide", max_width=0.12, finger_thickness=0.015,
                                pad_width=0.03)}


def scene(distance: float, seed: int = 0) -> tuple[DepthBatch, np.ndarray]:
    """A 640 x 480 top-down depth map of one planar part on a table, and its top view."""
    rng = np.random.default_rng(seed)
    part = pp.sample_part(rng)
    top = distance - THICKNESS
    mask = pp.rasterize(part, resolution=top / FX, shape=(480, 640),
                        yaw=float(rng.uniform(0, 2 * np.pi)))
    depth = np.where(mask, top, distance).astype(np.float32)
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    pose[2, 3] = distance
    camera = Camera.create(fx=FX, fy=FX, cx=319.5, cy=239.5, height=480, width=640,
                           world_from_camera=pose)
    return DepthBatch(depth=jnp.asarray(depth), camera=camera), mask.astype(np.uint8) * 255


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/bench_quadtree.json")
    parser.add_argument("--quick", action="store_true", help="few repeats")
    parser.add_argument("--num-grasps", type=int, default=16)
    args = parser.parse_args(argv)
    repeats = 5 if args.quick else 20
    key = jax.random.key(0)
    batch, top_view = scene(TABLE_DISTANCES[1])
    gripper = GRIPPERS["pr2"]

    def whole():
        return planners.plan_from_depth("quadtree", batch, gripper=gripper, key=key,
                                        num_grasps=args.num_grasps).grasps.position

    t0 = time.perf_counter()
    jax.block_until_ready(whole())
    first_s = time.perf_counter() - t0
    warm_s = median_time(whole, repeats)
    result = planners.plan_from_depth("quadtree", batch, gripper=gripper, key=key,
                                      num_grasps=args.num_grasps)
    results = dict(format_version=FORMAT_VERSION, backend=jax.default_backend(),
                   device=str(jax.devices()[0]), cpu_count=os.cpu_count(),
                   machine=platform.machine(), image_shape=[480, 640],
                   num_grasps=args.num_grasps, first_call_s=first_s, warm_s=warm_s,
                   status=int(np.asarray(result.status)),
                   best_cost=float(np.asarray(result.info["cost"])[0]))

    from jaxgrasp.planners import protocol
    if "quadtree" in getattr(protocol, "REGISTRY", {}):
        entry = protocol.get_planner("quadtree")
        planner = entry.make(entry.default_config(args.num_grasps))
        run = protocol.batched(planner)
        params = planner.init_params()
        inputs = planner.prepare(batch, gripper=gripper)
        results["prepare_s"] = median_time(lambda: planner.prepare(batch, gripper=gripper),
                                           repeats)
        results["plan_s"] = median_time(lambda: run(params, inputs, key).grasps.position,
                                        repeats)
        before = run._cache_size()
        for distance in TABLE_DISTANCES:
            for g in GRIPPERS.values():
                b, _ = scene(distance, seed=1)
                jax.block_until_ready(run(params, planner.prepare(b, gripper=g), key).status)
        results["recompiles_over_distances_and_grippers"] = run._cache_size() - before

    sys.path.insert(0, str(ROOT / "tests"))
    import reference_quadtree as ref

    ps = (TABLE_DISTANCES[1] - THICKNESS) / FX
    ref_kw = dict(max_opening_px=int(gripper.max_width / ps), min_opening_px=0,
                  finger_thickness_px=int(np.ceil(gripper.finger_thickness / ps)),
                  pad_width_px=int(np.ceil(gripper.pad_width / ps)), finger_clearance_px=6,
                  probe_steps=6, mu=0.5)
    ref_times = []
    for _ in range(max(2, repeats // 4)):
        t0 = time.perf_counter()
        final, solid, _ = ref.represent(top_view, 127)
        ref.Reference(final, solid, **ref_kw).plan(a=0.5, b=1.05 / np.arctan(0.5), c=0.5,
                                                   max_cost=0.3, max_levels=10,
                                                   max_nodes=1024)
        ref_times.append(time.perf_counter() - t0)
    results["reference_s"] = statistics.median(ref_times)
    results["speedup_vs_reference"] = results["reference_s"] / warm_s
    print(f"quadtree plan_from_depth on {results['backend']} ({results['device']}), 640x480, "
          f"K={args.num_grasps}, {os.cpu_count()} CPU cores visible")
    print(f"  first call {first_s:7.2f} s; warm {1e3 * warm_s:8.2f} ms "
          f"(status {results['status']}, best cost {results['best_cost']:.4f})")
    if "plan_s" in results:
        print(f"  prepare {1e3 * results['prepare_s']:.2f} ms, batched plan "
              f"{1e3 * results['plan_s']:.2f} ms; recompiles over 4 distances x 3 grippers: "
              f"{results['recompiles_over_distances_and_grippers']}")
    print(f"  reference (cv2 + Python) {1e3 * results['reference_s']:.2f} ms: JAX is "
          f"{results['speedup_vs_reference']:.2f}x the reference's speed")
    atomic_write_text(Path(args.out), json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
