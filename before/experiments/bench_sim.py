"""Grasp rollouts/s and steps/s for the parallel jaw on a box scene (issue 3).

MuJoCo C through ``mujoco.rollout`` (1, ``--threads`` and all cores), MJX on the default JAX
device: a small batch on CPU, batches 1024 and 4096 on a GPU. Every timing is taken after a
warm-up call (compilation excluded, reported separately) and ends with
``block_until_ready``. Targets: >= 150 grasps/s with MuJoCo C on 2 cores, >= 15 with MJX on
CPU, >= 2,000 on one H100.

    python experiments/bench_sim.py --out results/bench_sim.json [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time

import jax
import numpy as np

from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.sim import SimConfig, evaluate, make_evaluator
from jaxgrasp.sim.agreement import agreement_scene, perturbed_grasps


def _write_json(path: str, payload: dict) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, json.dumps(payload, indent=2))


def _bench(fn, repeats: int):
    """(best wall time of ``repeats`` calls after the caller's warm-up, last outcomes)."""
    best, out, cpu = np.inf, None, np.inf
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        jax.block_until_ready(out.failure)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return best, out, cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="write the numbers to this JSON file")
    parser.add_argument("--quick", action="store_true", help="smaller batches (CPU, CI)")
    parser.add_argument("--threads", type=int, default=2, help="mujoco.rollout threads")
    parser.add_argument("--c-grasps", type=int, default=None)
    parser.add_argument("--mjx-batches", type=int, nargs="*", default=None)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()

    backend = jax.default_backend()
    gpu = backend in ("gpu", "cuda", "rocm")
    config = SimConfig.from_yaml()
    gripper = pr2_gripper()
    scene, _ = agreement_scene("box")
    steps = config.num_steps
    c_grasps = args.c_grasps or (256 if args.quick else 512)
    if args.mjx_batches is not None:
        mjx_batches = args.mjx_batches
    elif gpu:
        mjx_batches = [1024, 4096]
    else:
        mjx_batches = [16] if args.quick else [32]
    results = {
        "format": "jaxgrasp.bench_sim", "version": 1,
        "jax_backend": backend, "devices": [str(d) for d in jax.devices()],
        "cpu_count": os.cpu_count(), "machine": platform.platform(),
        "steps_per_rollout": steps, "timestep": config.timestep,
        "solver_iterations": config.solver_iterations, "ls_iterations": config.ls_iterations,
        "scene": "box 5 x 6 x 8 cm, 0.2 kg", "gripper": gripper.name, "runs": [],
    }

    def record(name, k, seconds, compile_s=None, **extra):
        row = {"name": name, "grasps": k, "seconds": seconds, "grasps_per_s": k / seconds,
               "steps_per_s": k * steps / seconds, **extra}
        if compile_s is not None:
            row["first_call_seconds"] = compile_s
        results["runs"].append(row)
        print(f"{name:28s} K={k:5d}  {k / seconds:9.1f} grasps/s  "
              f"{k * steps / seconds:11.0f} steps/s  ({seconds:.3f} s"
              + (f", first call {compile_s:.1f} s" if compile_s is not None else "")
              + (f", {extra['process_cpu_seconds']:.2f} s CPU" if "process_cpu_seconds" in extra
                 else "") + ")")

    grasps = perturbed_grasps("box", c_grasps, seed=0)
    warm = perturbed_grasps("box", 4, seed=1)
    for threads in sorted({1, args.threads, os.cpu_count() or 1}):
        cfg = dataclasses.replace(config, num_threads=threads)
        evaluate(scene, warm, gripper=gripper, config=cfg, backend="mujoco")  # model, jit
        fn = lambda cfg=cfg: evaluate(scene, grasps, gripper=gripper, config=cfg,
                                      backend="mujoco")
        seconds, out, cpu = _bench(fn, args.repeats)
        outcome = np.bincount(np.asarray(out.failure), minlength=7).tolist()
        record(f"mujoco_c_{threads}thread", c_grasps, seconds, outcomes=outcome,
               process_cpu_seconds=cpu)

    evaluator = make_evaluator(scene, gripper=gripper, config=config)
    for k in mjx_batches:
        g = perturbed_grasps("box", k, seed=0)
        t0 = time.perf_counter()
        jax.block_until_ready(evaluator(g).failure)
        first = time.perf_counter() - t0
        seconds, out, cpu = _bench(lambda g=g: evaluator(g), args.repeats)
        record(f"mjx_{backend}", k, seconds, first, process_cpu_seconds=cpu,
               outcomes=np.bincount(np.asarray(out.failure), minlength=7).tolist())

    if args.out:
        _write_json(args.out, results)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
