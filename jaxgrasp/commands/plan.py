"""``jaxgrasp plan``: plan grasps on a depth image file."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def register(subparsers) -> None:
    from jaxgrasp.planners import DEPTH_PLANNERS, MAX_NUM_GRASPS

    p = subparsers.add_parser(
        "plan",
        help="plan grasps on a depth image (.npy metres or 16-bit .png millimetres)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--depth", required=True, help="depth image: .npy (m) or 16-bit .png (mm)")
    p.add_argument("--intrinsics", required=True, help="camera intrinsics (.json or .yaml)")
    p.add_argument("--planner", default="planar_slices", choices=sorted(DEPTH_PLANNERS))
    p.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    p.add_argument("--num-grasps", type=int, default=16,
                   help=f"grasps per scene, 1 to {MAX_NUM_GRASPS} (jaxgrasp.planners."
                        "MAX_NUM_GRASPS: planar_slices needs about 3.8 GB at the maximum)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed (same seed, same grasps)")
    p.add_argument("--out", default="out/plan", help="output folder")
    p.set_defaults(func=run)


def run(args) -> int:
    import jax
    import numpy as np

    from jaxgrasp import io, viz
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners import MAX_NUM_GRASPS, get_depth_planner
    from jaxgrasp.types import Status

    if not 1 <= args.num_grasps <= MAX_NUM_GRASPS:
        raise ValueError(f"--num-grasps must be in [1, {MAX_NUM_GRASPS}], got {args.num_grasps}")
    planner = get_depth_planner(args.planner)
    gripper = load_gripper(args.gripper)
    camera = io.read_intrinsics(args.intrinsics)
    depth = io.read_depth(args.depth)
    batch = io.make_depth_batch(depth, camera)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    result = planner(
        batch, gripper=gripper, key=jax.random.key(args.seed), num_grasps=args.num_grasps
    )
    jax.block_until_ready(result)
    seconds = time.perf_counter() - t0
    status = Status(int(np.asarray(result.status)))
    io.write_grasps_json(
        out / "grasps.json",
        result.grasps,
        gripper=gripper,
        status=status,
        metadata={"planner": args.planner, "seed": args.seed},
    )
    viz.draw_grasps_png(out / "grasps.png", batch.depth, batch.camera, result.grasps)
    valid = np.asarray(result.grasps.valid)
    scores = np.asarray(result.grasps.score)
    summary = {
        "planner": args.planner,
        "status": status.name,
        "valid_grasps": int(valid.sum()),
        "best_score": float(scores[valid].max()) if valid.any() else None,
        "seconds_including_compile": round(seconds, 3),
        "out": str(out),
    }
    print(json.dumps(summary, indent=2))
    return 0
