"""``jaxgrasp templates``: inspect a template library, plan with one on a depth image."""

from __future__ import annotations

import argparse
import json


def register(subparsers) -> None:
    p = subparsers.add_parser("templates", help="seed 004 template libraries (info, plan)")
    sub = p.add_subparsers(dest="templates_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="print a library's settings and entries as JSON")
    info.add_argument("library", help="library file (.npz) written by make_demos.py")
    info.set_defaults(func=run_info)
    plan = sub.add_parser("plan", help="plan grasps with a library on a depth image",
                          formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plan.add_argument("library", help="library file (.npz)")
    plan.add_argument("--depth", required=True, help="depth image: .npy (m) or 16-bit .png (mm)")
    plan.add_argument("--intrinsics", required=True, help="camera intrinsics (.json or .yaml)")
    plan.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    plan.add_argument("--distance", default="B", choices=["A", "B"])
    plan.add_argument("--num-grasps", type=int, default=16)
    plan.add_argument("--seed", type=int, default=0)
    plan.add_argument("--out", default=None, help="write the grasps as JSON here")
    plan.set_defaults(func=run_plan)


def run_info(args) -> int:
    from jaxgrasp.planners.template_library import library_summary, load_library

    print(json.dumps(library_summary(load_library(args.library)), indent=2))
    return 0


def run_plan(args) -> int:
    import jax
    import numpy as np

    from jaxgrasp import io
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners.template_library import load_library
    from jaxgrasp.planners.templates import plan_from_depth
    from jaxgrasp.types import Status

    if args.num_grasps < 1:
        raise ValueError(f"--num-grasps must be >= 1, got {args.num_grasps}")
    library = load_library(args.library)
    gripper = load_gripper(args.gripper)
    batch = io.make_depth_batch(io.read_depth(args.depth), io.read_intrinsics(args.intrinsics))
    res = plan_from_depth(batch, gripper=gripper, key=jax.random.key(args.seed),
                          num_grasps=args.num_grasps, library=library, distance=args.distance)
    valid = np.asarray(res.grasps.valid)
    grasps = [
        {"position": np.asarray(res.grasps.position[k]).tolist(),
         "quaternion_wxyz": np.asarray(res.grasps.quaternion[k]).tolist(),
         "width": float(res.grasps.width[k]), "score": float(res.grasps.score[k]),
         "entry": library.names[int(res.info["entry"][k])]}
        for k in np.flatnonzero(valid)
    ]
    summary = {"status": Status(int(res.status)).name, "valid_grasps": len(grasps),
               "grasps": grasps}
    if args.out:
        with open(args.out, "w") as f:
            json.dump(summary, f, indent=2)
    print(json.dumps(summary if not args.out else {**summary, "grasps": len(grasps)}, indent=2))
    return 0
