"""Batch throughput: scenes/s end to end and per stage vs chunk size and device count.

For each chunk size and local device count, a batch spec of ``--scenes`` single-object
scenes (640 x 480 depth, sensor noise, ``--planner`` with 16 grasps, the top ``--top-k``
simulated) runs through :func:`jaxgrasp.compose.batch.run_batch` into a fresh run folder,
after a warm-up run of the same shapes (other seed) so that no compile is timed. Reported:
wall-clock scenes/s (stages overlap: the next chunk is sampled and rendered while the
current one plans and simulates), and the seconds per scene of each stage (sample, render,
plan, simulate; summed over chunks). With ``--ray`` the same spec also runs as Ray tasks on a
local cluster of ``--ray-workers`` CPUs (warm workers), against the in-process rate.

CPU: ``--render egl`` (mujoco.Renderer's OpenGL, EGL headless, stands in for mjx.ray) and
``--backend mujoco`` (MuJoCo C through mujoco.rollout threads); several CPU devices are
forced with XLA_FLAGS before JAX starts. GPU: ``--render mjx --backend mjx`` (mjx.ray and
MJX rollouts on the device), ``--devices 1 2 4 8`` for the GPUs of one host.

    python experiments/bench_batch.py --out out/bench_batch             # 2-core CPU defaults
    python experiments/bench_batch.py --smoke --out out/bench_smoke     # seconds, CI
    python experiments/bench_batch.py --render mjx --backend mjx --scenes 4096 \
        --chunk-sizes 256 1024 --devices 1 --out out/bench_gpu             # one H100

Writes ``OUT/bench_batch.json`` (format_version 1) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

FORMAT_VERSION = 1


def parse(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/bench_batch")
    p.add_argument("--smoke", action="store_true", help="one tiny configuration, seconds")
    p.add_argument("--scenes", type=int, default=32, help="scenes per measured run")
    p.add_argument("--chunk-sizes", type=int, nargs="+", default=[4, 8, 16])
    p.add_argument("--devices", type=int, nargs="+", default=[1, 2])
    p.add_argument("--planner", default="pca")
    p.add_argument("--num-grasps", type=int, default=16)
    p.add_argument("--top-k", type=int, default=4)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--render", default="egl", choices=["egl", "mjx"])
    p.add_argument("--backend", default="mujoco", choices=["mujoco", "mjx"])
    p.add_argument("--families", nargs="+", default=["box", "cylinder", "mug", "bottle", "can"])
    p.add_argument("--ray", action="store_true", help="also a local Ray run")
    p.add_argument("--ray-workers", type=int, default=2)
    args = p.parse_args(argv)
    if args.smoke:
        args.scenes, args.chunk_sizes, args.devices = 2, [2], [1]
        args.height, args.width, args.top_k, args.num_grasps = 96, 128, 2, 4
        args.families = ["box"]
    return args


def spec_for(args, *, chunk_size: int, devices: int, seed: int, count: int):
    from jaxgrasp.compose.batch.spec import spec_from_mapping

    return spec_from_mapping({
        "name": f"bench-c{chunk_size}-d{devices}", "seed": seed, "chunk_size": chunk_size,
        "render": args.render,
        "scenes": [{"name": "single", "layout": "single", "families": args.families,
                    "count": count, "camera": {"height": args.height, "width": args.width},
                    "noise": {}, "settle_time": 0.8}],
        "planners": [{"name": args.planner, "num_grasps": args.num_grasps}],
        "grippers": ["pr2"],
        "simulate": {"top_k": args.top_k, "backend": args.backend,
                     "config": {"num_threads": os.cpu_count() or 1}},
        "execution": {"devices": devices, "prefetch": True},
    })


def measure(args, root: Path, *, chunk_size: int, devices: int, executor: str = "local",
            ray_workers: int | None = None) -> dict:
    """Warm-up run (compiles, other seed), then the timed run; one row of the table."""
    from jaxgrasp.compose.batch.runner import run_batch

    warm_chunks = 2 * (ray_workers or 1)
    warm = spec_for(args, chunk_size=chunk_size, devices=devices, seed=10_000,
                    count=chunk_size * warm_chunks)
    run_batch(warm, root=root / "warm", executor=executor, ray_workers=ray_workers)
    spec = spec_for(args, chunk_size=chunk_size, devices=devices, seed=1, count=args.scenes)
    result = run_batch(spec, root=root / "timed", executor=executor, ray_workers=ray_workers)
    stages: dict[str, float] = {}
    for timings in result.timings.values():
        for k, v in timings.items():
            stages[k] = stages.get(k, 0.0) + v
    table = result.table()
    return {"executor": executor, "ray_workers": ray_workers, "chunk_size": chunk_size,
            "devices": devices, "scenes": result.scenes, "wall_s": result.wall_s,
            "scenes_per_s": result.scenes_per_s,
            "seconds_per_scene": {k[:-2]: v / max(result.scenes, 1) for k, v in stages.items()},
            "rows": table.num_rows,
            "success_paper_top1": _rate(table, "success_paper"),
            "success_strict_top1": _rate(table, "success_strict")}


def _rate(table, column: str) -> float:
    rows = [r for r in table.select(["rank", column]).to_pylist() if r["rank"] == 0]
    return sum(r[column] for r in rows) / max(len(rows), 1)


def main(argv=None) -> int:
    args = parse(argv)
    if max(args.devices) > 1 and os.environ.get("JAX_PLATFORMS", "cpu") == "cpu":
        flag = f"--xla_force_host_platform_device_count={max(args.devices)}"
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()
    os.environ.setdefault("MUJOCO_GL", "egl")
    import jax

    from jaxgrasp.io import atomic_write_text
    from jaxgrasp.runtime import enable_compilation_cache, set_progress

    enable_compilation_cache()
    set_progress(False)
    available = jax.local_device_count()
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(tmp)
        for devices in args.devices:
            if devices > available:
                print(f"skipping {devices} devices: {available} present", file=sys.stderr)
                continue
            for chunk_size in args.chunk_sizes:
                if chunk_size % devices:
                    continue
                row = measure(args, root / f"c{chunk_size}-d{devices}", chunk_size=chunk_size,
                              devices=devices)
                results.append(row)
                print(json.dumps(row), flush=True)
        if args.ray:
            import ray

            ray.init(num_cpus=args.ray_workers, include_dashboard=False,
                     runtime_env={"env_vars": {k: os.environ[k] for k in (
                         "PYTHONPATH", "JAX_PLATFORMS", "MUJOCO_GL", "XLA_FLAGS")
                         if k in os.environ}})
            try:
                chunk_size = args.chunk_sizes[0]
                local = measure(args, root / "ray-local", chunk_size=chunk_size, devices=1)
                remote = measure(args, root / "ray", chunk_size=chunk_size, devices=1,
                                 executor="ray", ray_workers=args.ray_workers)
                remote["ratio_to_in_process"] = remote["scenes_per_s"] / local["scenes_per_s"]
                results += [local, remote]
                print(json.dumps(remote), flush=True)
            finally:
                ray.shutdown()
    report = {"format_version": FORMAT_VERSION, "experiment": "bench_batch",
              "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "jax_backend": jax.default_backend(),
                          "devices": [str(d) for d in jax.local_devices()]},
              "settings": {k: v for k, v in vars(args).items() if k != "out"},
              "results": results}
    out = Path(args.out)
    atomic_write_text(out / "bench_batch.json", json.dumps(report, indent=1))
    print(f"{'executor':>8} {'chunk':>5} {'dev':>3} {'scenes/s':>8}  s/scene: sample render "
          "plan simulate")
    for r in results:
        s = r["seconds_per_scene"]
        print(f"{r['executor']:>8} {r['chunk_size']:>5} {r['devices']:>3} "
              f"{r['scenes_per_s']:8.2f}  {s.get('sample', 0):.3f} {s.get('render', 0):.3f} "
              f"{s.get('plan', 0):.3f} {s.get('simulate', 0):.3f}")
    print(f"written {out / 'bench_batch.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
