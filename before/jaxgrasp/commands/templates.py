"""``jaxgrasp templates``: inspect a template library, plan with one on a depth image.

    jaxgrasp templates info [LIBRARY] [--gripper pr2]
    jaxgrasp templates plan [LIBRARY] --depth depth.png --intrinsics intrinsics.json \
        [--gripper pr2] [--out out/templates_plan]

Without LIBRARY both use the library packaged for the gripper (``jaxgrasp/data/templates``).
``plan`` writes ``OUT/grasps.json`` in the format of ``jaxgrasp plan``
(:func:`jaxgrasp.io.write_grasps_json`) and prints only JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("templates", help="seed 004 template libraries (info, plan)")
    sub = p.add_subparsers(dest="templates_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="print a library's settings and entries as JSON")
    info.add_argument("library", nargs="?", default=None,
                      help="library file (.npz); default: the gripper's packaged library")
    info.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    info.set_defaults(func=run_info)
    plan = sub.add_parser("plan", help="plan grasps with a library on a depth image",
                          formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    plan.add_argument("library", nargs="?", default=None,
                      help="library file (.npz); default: the gripper's packaged library")
    plan.add_argument("--depth", required=True, help="depth image: .npy (m) or 16-bit .png (mm)")
    plan.add_argument("--intrinsics", required=True, help="camera intrinsics (.json or .yaml)")
    plan.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    plan.add_argument("--distance", default="B", choices=["A", "B"])
    plan.add_argument("--num-grasps", type=int, default=16)
    plan.add_argument("--seed", type=int, default=0)
    plan.add_argument("--out", default="out/templates_plan",
                      help="output folder (grasps.json)")
    plan.set_defaults(func=run_plan)


def _library(args, gripper):
    """(library, what it is) from the optional LIBRARY argument or the packaged default."""
    from jaxgrasp.planners.templates import default_library_path
    from jaxgrasp.planners.templates.library import load_library

    path = Path(args.library) if args.library is not None else default_library_path(gripper)
    return load_library(path), str(path)


def run_info(args) -> int:
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners.templates.library import library_summary

    library, path = _library(args, load_gripper(args.gripper))
    print(json.dumps({"library": path, **library_summary(library)}, indent=2))
    return 0


def run_plan(args) -> int:
    import jax
    import numpy as np

    from jaxgrasp import io
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners.templates import plan_from_depth
    from jaxgrasp.types import Status

    if args.num_grasps < 1:
        raise ValueError(f"--num-grasps must be >= 1, got {args.num_grasps}")
    gripper = load_gripper(args.gripper)
    library, library_path = _library(args, gripper)
    batch = io.make_depth_batch(io.read_depth(args.depth), io.read_intrinsics(args.intrinsics))
    res = plan_from_depth(batch, gripper=gripper, key=jax.random.key(args.seed),
                          num_grasps=args.num_grasps, library=library, distance=args.distance)
    status = Status(int(np.asarray(res.status)))
    valid = np.asarray(res.grasps.valid)
    entries = [library.names[int(e)] if valid[k] else None
               for k, e in enumerate(np.asarray(res.info["entry"]))]
    out = Path(args.out)
    path = io.write_grasps_json(
        out / "grasps.json", res.grasps, gripper=gripper, status=status,
        metadata={"planner": "templates", "seed": args.seed, "distance": args.distance,
                  "library": library_path, "entries": entries},
    )
    scores = np.asarray(res.grasps.score)
    summary = {
        "planner": "templates",
        "status": status.name,
        "valid_grasps": int(valid.sum()),
        "best_score": float(scores[valid].max()) if valid.any() else None,
        "library": library_path,
        "grasps": [
            {"position": np.asarray(res.grasps.position[k]).tolist(),
             "quaternion_wxyz": np.asarray(res.grasps.quaternion[k]).tolist(),
             "width": float(res.grasps.width[k]), "score": float(res.grasps.score[k]),
             "entry": entries[k]}
            for k in np.flatnonzero(valid)
        ],
        "out": str(path),
    }
    print(json.dumps(summary, indent=2))
    return 0
