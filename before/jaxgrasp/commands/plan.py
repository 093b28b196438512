"""``jaxgrasp plan``: plan grasps on a depth image file."""

from __future__ import annotations

import argparse
import functools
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
    p.add_argument("--camera-pose", default=None,
                   help="4x4 world_from_camera (OpenCV axes; .json or .yaml). Without it the "
                        "planner finds the table and grasps.json is in the camera frame")
    p.add_argument("--planner", default="planar_slices", choices=DEPTH_PLANNERS)
    p.add_argument("--gripper", default="pr2", help="gripper name or YAML path")
    p.add_argument("--library", default=None,
                   help="templates planner: template library .npz (default: the packaged "
                        "library of the gripper)")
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
    from jaxgrasp.planners import MAX_NUM_GRASPS, plan_from_depth
    from jaxgrasp.types import Reason, Status

    if not 1 <= args.num_grasps <= MAX_NUM_GRASPS:
        raise ValueError(f"--num-grasps must be in [1, {MAX_NUM_GRASPS}], got {args.num_grasps}")
    if args.library is not None and args.planner != "templates":
        raise ValueError(f"--library: only the templates planner takes a library, not "
                         f"{args.planner!r}")
    # the registry's planner with its paper defaults; a user's library goes to its prepare
    options = {} if args.library is None else {"library": args.library}
    planner = functools.partial(plan_from_depth, args.planner, **options)
    gripper = load_gripper(args.gripper)
    camera = io.read_intrinsics(args.intrinsics)
    if args.camera_pose is not None:
        camera = camera.replace(world_from_camera=jax.numpy.asarray(
            io.read_camera_pose(args.camera_pose), jax.numpy.float32), pose_known=True)
    depth = io.read_depth(args.depth)
    batch = io.make_depth_batch(depth, camera)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    result = planner(batch, gripper=gripper, key=jax.random.key(args.seed),
                     num_grasps=args.num_grasps)
    jax.block_until_ready(result)
    seconds = time.perf_counter() - t0
    status = Status(int(np.asarray(result.status)))
    metadata = {"planner": args.planner, "seed": args.seed}
    if args.planner == "templates":  # which library the grasps come from
        from jaxgrasp.planners.templates import default_library_path

        metadata["library"] = str(args.library or default_library_path(gripper))
    io.write_grasps_json(
        out / "grasps.json",
        result.grasps,
        gripper=gripper,
        status=status,
        metadata=metadata,
        frame="world" if camera.pose_known else "camera",
        world_from_camera=(np.asarray(camera.world_from_camera) if camera.pose_known
                           else np.asarray(result.info["world_from_camera"])),
    )
    reason = None if result.reason is None else int(np.asarray(result.reason))
    viz.draw_grasps_png(out / "grasps.png", batch.depth, batch.camera, result.grasps,
                        gripper=gripper, planner=args.planner, status=status, reason=reason)
    viz.write_scene_glb(out / "scene.glb", None, result.grasps, gripper=gripper,
                        object_meshes=[viz.depth_mesh(batch.depth, batch.camera)])
    valid = np.asarray(result.grasps.valid)
    scores = np.asarray(result.grasps.score)
    summary = {
        "planner": args.planner,
        "status": status.name,
        "reason": None if reason is None else Reason(reason).name,
        "valid_grasps": int(valid.sum()),
        "best_score": float(scores[valid].max()) if valid.any() else None,
        "seconds_including_compile": round(seconds, 3),
        "out": str(out),
        "wrote": [str(out / name) for name in ("grasps.json", "grasps.png", "scene.glb")],
    }
    print(json.dumps(summary, indent=2))
    return 0
