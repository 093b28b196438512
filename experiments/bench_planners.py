"""One benchmark over the registry: every depth planner through ``plan_from_depth``.

For each registered DEPTH planner, on a rendered 640x480 scene (``jaxgrasp.scene`` render of
the default scene): the first call (compile included), the warm call (median of N after a
warm-up, ``block_until_ready``), its two halves (the host-side ``prepare`` and the jitted
batched ``plan``) and the batched throughput of the whole call (scenes/s) for batch sizes 1,
8 and ``--batch`` (the scene repeated; 256 by default, as the H100 figures of issue 12).
Each warm time is given as wall time and as process CPU time (all threads; the steadier
figure on a shared machine), with the load average. Writes ``bench_planners.json`` under
``--out DIR`` naming the machine (platform, JAX backend, device kind) and prints the
device. Runs unchanged on CPU and GPU.

    python experiments/bench_planners.py [--repeats 5] [--batch 256] [--out out/]
    python experiments/bench_planners.py --smoke   # 160x120, batch size 2, 1 repeat
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from pathlib import Path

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


def _timed_both(fn, repeats: int) -> tuple[float, float]:
    """Median wall time and median process CPU time (all threads) of ``repeats`` calls.

    The CPU time is the steadier figure on a shared, loaded machine (its wall times count
    the other processes' turns too)."""
    walls, cpus = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        jax.block_until_ready(fn())
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus)


def bench(name: str, batch, *, repeats: int, batch_sizes: tuple[int, ...], num_grasps: int):
    """First-call, warm and batched times of planner ``name`` (seconds, scenes/s)."""
    gripper, key = pr2_gripper(), jax.random.key(0)
    call = lambda b: protocol.plan_from_depth(name, b, gripper=gripper, key=key,
                                              num_grasps=num_grasps)
    first = _timed(lambda: call(batch))
    warm, warm_cpu = _timed_both(lambda: call(batch), repeats)
    # The two halves of a warm call: the host-side prepare, and the jitted batched plan.
    entry = protocol.get_planner(name)
    planner = entry.make(entry.default_config(num_grasps))
    params = planner.init_params()
    prepare_s, prepare_cpu = _timed_both(lambda: planner.prepare(batch, gripper=gripper),
                                         repeats)
    inputs = planner.prepare(batch, gripper=gripper)
    run = protocol.batched(planner)
    plan_s, plan_cpu = _timed_both(lambda: run(params, inputs, key), repeats)
    throughput, plan_throughput = {}, {}
    for size in batch_sizes:
        stacked = jax.tree.map(lambda x, n=size: jnp.broadcast_to(x, (n, *jnp.shape(x))), batch)
        _timed(lambda b=stacked: call(b))  # compile for this batch shape
        seconds = statistics.median(_timed(lambda b=stacked: call(b)) for _ in range(repeats))
        throughput[str(size)] = size / seconds
        # the jitted plan alone on the prepared batch (what prepare costs is the difference)
        prepared = planner.prepare(stacked, gripper=gripper)
        _timed(lambda p=prepared: run(params, p, key))
        seconds = statistics.median(_timed(lambda p=prepared: run(params, p, key))
                                    for _ in range(repeats))
        plan_throughput[str(size)] = size / seconds
    return {"planner": name, "first_call_s": first, "warm_s": warm, "prepare_s": prepare_s,
            "batched_plan_s": plan_s, "warm_cpu_s": warm_cpu, "prepare_cpu_s": prepare_cpu,
            "batched_plan_cpu_s": plan_cpu, "load_average": os.getloadavg(),
            "scenes_per_s": throughput, "plan_scenes_per_s": plan_throughput}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--num-grasps", type=int, default=16)
    parser.add_argument("--out", default="out", help="folder of bench_planners.json (a path "
                        "ending in .json is taken as the file)")
    parser.add_argument("--planners", nargs="*", default=None, help="default: every one")
    parser.add_argument("--batch", type=int, default=256,
                        help="the largest batch of the throughput figures")
    parser.add_argument("--batch-sizes", type=int, nargs="*", default=None,
                        help="explicit batch sizes (default: 1, 8 and --batch)")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes: the script runs")
    args = parser.parse_args(argv)
    if args.batch < 1:
        parser.error("--batch must be >= 1")
    default_sizes = sorted({1, min(8, args.batch), args.batch})
    height, width, sizes, repeats = (120, 160, (2,), 1) if args.smoke else (
        480, 640, tuple(args.batch_sizes or default_sizes), args.repeats)
    batch = _scene_batch(height, width)
    names = sorted(n for n, e in protocol.REGISTRY.items()
                   if e.input_kind == protocol.InputKind.DEPTH
                   and (args.planners is None or n in args.planners))
    device = jax.devices()[0]
    print(f"device: {jax.default_backend()} {device.device_kind} ({len(jax.devices())} "
          f"visible); {width}x{height}, batch sizes {list(sizes)}", flush=True)
    rows = []
    for name in names:
        rows.append(bench(name, batch, repeats=repeats, batch_sizes=sizes,
                          num_grasps=args.num_grasps))
        row = rows[-1]
        rates = ", ".join(f"b{k}: {v:.1f}/s (plan {row['plan_scenes_per_s'][k]:.0f}/s)"
                          for k, v in row["scenes_per_s"].items())
        print(f"{row['planner']:14s} first {row['first_call_s']:6.1f} s  warm "
              f"{1e3 * row['warm_s']:7.1f} ms (prepare {1e3 * row['prepare_s']:6.1f} ms, "
              f"plan {1e3 * row['batched_plan_s']:6.1f} ms)  CPU time warm "
              f"{1e3 * row['warm_cpu_s']:7.1f} ms (prepare {1e3 * row['prepare_cpu_s']:6.1f}, "
              f"plan {1e3 * row['batched_plan_cpu_s']:6.1f})  {rates}  load "
              f"{row['load_average'][0]:.1f}", flush=True)
    report = {"machine": {"platform": platform.platform(), "processor": platform.processor(),
                          "cpu_count": os.cpu_count(), "jax_backend": jax.default_backend(),
                          "device_kind": device.device_kind, "jax": jax.__version__},
              "format": "jaxgrasp.bench_planners", "format_version": 4,
              "image": f"{width}x{height}", "repeats": repeats, "batch_sizes": list(sizes),
              "rows": rows}
    out = Path(args.out)
    out = out if out.suffix == ".json" else out / "bench_planners.json"
    io.atomic_write_text(out, json.dumps(report, indent=2))
    print(f"wrote {out} ({jax.default_backend()}: {device.device_kind})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
