"""One benchmark over the registry: every depth planner through ``plan_from_depth``.

For each registered DEPTH planner, on a rendered 640x480 scene (``jaxgrasp.scene`` render of
the default scene): the first call (compile included), the warm call (median of N after a
warm-up, ``block_until_ready``) and the batched throughput (scenes/s) for batch sizes 1, 8,
64 (the scene repeated). Writes JSON naming the machine (platform, JAX backend, device
kind). Runs unchanged on CPU and GPU.

    python experiments/bench_planners.py [--repeats 5] [--out out/bench_planners.json]
    python experiments/bench_planners.py --smoke   # 160x120, batch sizes 1 and 2, 1 repeat
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import time

import jax
import jax.numpy as jnp

from jaxgrasp import io
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.planners import protocol  # importing jaxgrasp.planners fills the registry
from jaxgrasp.scene.render import render_scene
from jaxgrasp.scene.sampler import default_scene


def _scene_batch(height: int, width: int):
    scene = default_scene()
    camera = dataclasses.replace(scene.camera, height=height, width=width)
    return render_scene(dataclasses.replace(scene, camera=camera))


def _timed(fn) -> float:
    t = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t


def bench(name: str, batch, *, repeats: int, batch_sizes: tuple[int, ...], num_grasps: int):
    """First-call, warm and batched times of planner ``name`` (seconds, scenes/s)."""
    gripper, key = pr2_gripper(), jax.random.key(0)
    call = lambda b: protocol.plan_from_depth(name, b, gripper=gripper, key=key,
                                              num_grasps=num_grasps)
    first = _timed(lambda: call(batch))
    warm = statistics.median(_timed(lambda: call(batch)) for _ in range(repeats))
    # The two halves of a warm call: the host-side prepare, and the jitted batched plan.
    entry = protocol.get_planner(name)
    planner = entry.make(entry.default_config(num_grasps))
    params = planner.init_params()
    prepare_s = statistics.median(
        _timed(lambda: planner.prepare(batch, gripper=gripper)) for _ in range(repeats))
    inputs = planner.prepare(batch, gripper=gripper)
    run = protocol.batched(planner)
    plan_s = statistics.median(_timed(lambda: run(params, inputs, key)) for _ in range(repeats))
    throughput = {}
    for size in batch_sizes:
        stacked = jax.tree.map(lambda x, n=size: jnp.broadcast_to(x, (n, *jnp.shape(x))), batch)
        _timed(lambda b=stacked: call(b))  # compile for this batch shape
        seconds = statistics.median(_timed(lambda b=stacked: call(b)) for _ in range(repeats))
        throughput[str(size)] = size / seconds
    return {"planner": name, "first_call_s": first, "warm_s": warm, "prepare_s": prepare_s,
            "batched_plan_s": plan_s, "scenes_per_s": throughput}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-grasps", type=int, default=16)
    parser.add_argument("--out", default="out/bench_planners.json")
    parser.add_argument("--planners", nargs="*", default=None, help="default: every one")
    parser.add_argument("--batch-sizes", type=int, nargs="*", default=[1, 8, 64])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: the script runs")
    args = parser.parse_args(argv)
    height, width, sizes, repeats = (120, 160, (1, 2), 1) if args.smoke else (
        480, 640, tuple(args.batch_sizes), args.repeats)
    batch = _scene_batch(height, width)
    names = sorted(n for n, e in protocol.REGISTRY.items()
                   if e.input_kind == protocol.InputKind.DEPTH
                   and (args.planners is None or n in args.planners))
    rows = [bench(n, batch, repeats=repeats, batch_sizes=sizes, num_grasps=args.num_grasps)
            for n in names]
    device = jax.devices()[0]
    report = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                          "jax_backend": jax.default_backend(),
                          "device_kind": device.device_kind, "jax": jax.__version__},
              "format": "jaxgrasp.bench_planners", "format_version": 1,
              "image": f"{width}x{height}", "repeats": repeats, "rows": rows}
    io.atomic_write_text(args.out, json.dumps(report, indent=2))
    for row in rows:
        rates = ", ".join(f"b{k}: {v:.1f}/s" for k, v in row["scenes_per_s"].items())
        print(f"{row['planner']:14s} first {row['first_call_s']:6.1f} s  warm "
              f"{1e3 * row['warm_s']:7.1f} ms (prepare {1e3 * row['prepare_s']:6.1f} ms, "
              f"plan {1e3 * row['batched_plan_s']:6.1f} ms)  {rates}", flush=True)
    print(f"wrote {args.out} ({jax.default_backend()}: {device.device_kind})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
