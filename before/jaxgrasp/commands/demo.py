"""``jaxgrasp demo``: the embedded default scene, rendered, planned, checked, written out."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

DEMO_PLANNERS = ("planar_slices", "antipodal", "pca")  # best first
SIMULATED_TOP = 5  # the best grasps checked in MuJoCo and drawn with their outcomes


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="render the embedded default scene, plan grasps, check them in MuJoCo, write out/demo",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", default="out/demo", help="output folder")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the sensor noise and planner")
    p.add_argument(
        "--planner",
        default=None,
        choices=DEMO_PLANNERS,
        help="planner (default: the best one available)",
    )
    p.add_argument("--no-sim", action="store_true", help="skip the physics check")
    p.set_defaults(func=run)


def _pick_planner(requested):
    import importlib

    if requested is not None:
        return requested
    for name in DEMO_PLANNERS:
        module = {"planar_slices": "jaxgrasp.planners.planar_slices"}.get(
            name, "jaxgrasp.planners.baselines"
        )
        try:
            importlib.import_module(module)
            return name
        except ModuleNotFoundError:
            continue
    raise RuntimeError("no planner is installed")


def run(args) -> int:
    import jax
    import numpy as np

    from jaxgrasp import io, viz
    from jaxgrasp.grippers import pr2_gripper
    from jaxgrasp.planners import get_depth_planner
    from jaxgrasp.scene.noise import SensorNoise
    from jaxgrasp.scene.render import render_scene
    from jaxgrasp.scene.sampler import default_scene
    from jaxgrasp.types import Failure, Status

    timings = {}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    key_noise, key_plan = jax.random.split(jax.random.key(args.seed))

    t = time.perf_counter()
    scene = default_scene()
    timings["scene"] = time.perf_counter() - t

    t = time.perf_counter()
    batch = render_scene(scene, noise=SensorNoise(), key=key_noise)
    jax.block_until_ready(batch.depth)
    timings["render"] = time.perf_counter() - t

    gripper = pr2_gripper()
    name = _pick_planner(args.planner)
    planner = get_depth_planner(name)
    t = time.perf_counter()
    result = planner(batch, gripper=gripper, key=key_plan, num_grasps=16)
    jax.block_until_ready(result)
    timings["plan (with compile)"] = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(planner(batch, gripper=gripper, key=key_plan, num_grasps=16))
    timings["plan (warm)"] = time.perf_counter() - t

    status = Status(int(np.asarray(result.status)))
    valid = np.asarray(result.grasps.valid)
    reason = None if result.reason is None else int(np.asarray(result.reason))
    outcome_rows: list[str] = []
    paper_rows: list[str] = []
    failure = None
    if not args.no_sim and valid.any():
        from jaxgrasp.sim import evaluate

        top = int(min(valid.sum(), SIMULATED_TOP))
        order = np.argsort(-np.where(valid, np.asarray(result.grasps.score), -np.inf),
                           kind="stable")[:top]
        best = jax.tree_util.tree_map(lambda x: np.asarray(x)[order], result.grasps)
        t = time.perf_counter()
        outcomes = evaluate(scene, best, gripper=gripper, backend="mujoco")
        timings["simulate top grasps (MuJoCo C)"] = time.perf_counter() - t
        failure = np.full(valid.shape, viz.NOT_SIMULATED, np.int64)
        failure[order] = np.asarray(outcomes.failure)
        # outcome_rows: the strict rule (drawn in grasps.png); paper_rows: the papers' rule
        for i in range(top):
            outcome_rows.append(
                Failure(int(np.asarray(outcomes.failure)[i])).name.lower()
                if not bool(np.asarray(outcomes.success_strict)[i])
                else "success"
            )
            paper_rows.append(
                Failure(int(np.asarray(outcomes.failure_paper)[i])).name.lower()
                if not bool(np.asarray(outcomes.success_paper)[i])
                else "success"
            )

    t = time.perf_counter()
    io.write_grasps_json(
        out / "grasps.json",
        result.grasps,
        gripper=gripper,
        status=status,
        metadata={"planner": name, "seed": args.seed, "scene": "embedded default"},
    )
    top_drawn = SIMULATED_TOP if failure is not None else len(viz.PALETTE_RGB)
    viz.draw_grasps_png(out / "grasps.png", batch.depth, batch.camera, result.grasps,
                        gripper=gripper, top=top_drawn, planner=name, status=status,
                        reason=reason, failure=failure)
    viz.write_scene_glb(out / "scene.glb", scene, result.grasps, gripper=gripper,
                        failure=failure)
    timings["write outputs"] = time.perf_counter() - t

    scores = np.asarray(result.grasps.score)
    print(
        f"jaxgrasp demo: {len(scene.objects)} objects "
        f"({', '.join(o.spec.family for o in scene.objects)}), "
        f"depth {batch.camera.height}x{batch.camera.width}, planner {name}, "
        f"backend {jax.default_backend()}"
    )
    print(
        f"  status {status.name}: {int(valid.sum())} valid grasps"
        + (f", best score {scores[valid].max():.3f}" if valid.any() else "")
    )
    if outcome_rows:
        print(f"  simulated top {len(outcome_rows)}, strict rule: {', '.join(outcome_rows)}")
        print(f"  simulated top {len(paper_rows)}, papers' rule (lifted and held): "
              f"{', '.join(paper_rows)}")
    for k, v in timings.items():
        print(f"  {k:34s} {v:8.3f} s")
    print(f"  wrote {out / 'grasps.png'}, {out / 'grasps.json'}, {out / 'scene.glb'}")
    io.atomic_write_text(
        out / "summary.json",
        json.dumps(
            {
                "format": "jaxgrasp.demo_summary",
                "format_version": 1,
                "planner": name,
                "status": status.name,
                "valid": int(valid.sum()),
                "simulated": outcome_rows,
                "simulated_paper_rule": paper_rows,
                "timings_s": timings,
            },
            indent=2,
        ),
    )
    return 0
