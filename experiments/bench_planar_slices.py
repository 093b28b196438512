"""Benchmark of the seed 002 planner (planar_slices): latency, throughput, NumPy speed-up.

``--whole`` times the whole ``plan_from_depth`` (validation, prepare, batched plan) on a
640x480 scene, warm (median after a warm-up call, ``block_until_ready``), and the first call
(compile) in a fresh process, for this tree and for ``--before`` (another checkout, e.g. the
main branch) in the same run, each in its own subprocess:

    python experiments/bench_planar_slices.py --whole --before /work/main

Scenes: analytic depth maps of boxes on a table seen from 0.55 m (640x480 and 320x240, with
noise and dropouts), so the benchmark needs no renderer. Per-scene latency is the warm
``plan`` call on one scene (median of ``--repeats``); batched throughput is scenes per second
of one ``plan`` call on a batch; the NumPy reference (tests/reference_planar_slices.py:
dense depth, rotation and banded search, vectorised over pixels) is timed on the same scene
in the same run, against the same stages of the JAX planner and against the whole planner.
The backend is ``jax.default_backend()``.

    python experiments/bench_planar_slices.py --out out/bench_planar_slices.json
    python experiments/bench_planar_slices.py --quick --out out/bench_planar_slices.json
    python experiments/bench_planar_slices.py --smoke   # 160x120, batch 2, one repeat
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from jaxgrasp.grippers import pr2_gripper  # noqa: E402
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners import planar_slices as ps  # noqa: E402
from jaxgrasp.types import Camera, DepthBatch  # noqa: E402
from tests import reference_planar_slices as ref  # noqa: E402

FORMAT_VERSION = 1


def camera(height: int, width: int) -> Camera:
    """A camera 0.55 m above the table, tilted 20 degrees, fovy 45 degrees."""
    f = 0.5 * height / math.tan(math.radians(45.0) / 2)
    tilt = math.radians(20.0)
    rot = np.array([[1.0, 0.0, 0.0],
                    [0.0, -math.cos(tilt), math.sin(tilt)],
                    [0.0, -math.sin(tilt), -math.cos(tilt)]])
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = [0.0, -0.2, 0.55]
    return Camera.create(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, height=height,
                         width=width, world_from_camera=pose)


def scene_depth(cam: Camera, rng: np.random.Generator) -> np.ndarray:
    """Depth of 3-5 random boxes on the table plane z = 0, with noise and dropouts."""
    h, w = cam.height, cam.width
    fx, fy, cx, cy = (float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))
    pose = np.asarray(cam.world_from_camera, float)
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    ray = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones((h, w))], -1) @ pose[:3, :3].T
    origin = pose[:3, 3]
    depth = np.where(ray[..., 2] < 0, -origin[2] / ray[..., 2], 0.0)
    for _ in range(int(rng.integers(3, 6))):
        half = rng.uniform([0.015, 0.02, 0.01], [0.04, 0.08, 0.05])
        centre = np.array([*rng.uniform(-0.15, 0.15, 2), half[2]])
        yaw = rng.uniform(0, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        o = (origin - centre) @ rot
        d = ray @ rot
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-half - o) / d, (half - o) / d
        tmin = np.nanmax(np.minimum(t1, t2), -1)
        tmax = np.nanmin(np.maximum(t1, t2), -1)
        hit = (tmax >= tmin) & (tmin > 0) & ((tmin < depth) | (depth == 0))
        depth = np.where(hit, tmin, depth)
    depth = depth + rng.normal(0.0, 0.001, depth.shape) * (depth > 0)
    depth[rng.random(depth.shape) < 0.02] = 0.0
    return depth.astype(np.float32)


def timed(fn, repeats: int) -> list[float]:
    jax.block_until_ready(fn())
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t0)
    return out


def write_atomic(path: Path, text: str) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, text)


def config_for(batch: DepthBatch) -> ps.PlanarSlicesConfig:
    """A camera-view config (the kernel stages the NumPy reference also runs)."""
    gripper = pr2_gripper()
    width = batch.depth.shape[-1]
    downsample = max(1, int(round(width / 160)))
    focal = float(np.max(np.asarray(batch.camera.fy))) / downsample
    band = ps.auto_band(gripper.max_width, focal, 0.4)
    config, _ = ps.load_config(max_spread=gripper.max_width, max_grasp_depth=gripper.finger_depth,
                               pad_width=gripper.pad_width, pad_standoff=gripper.pad_height / 2,
                               downsample=downsample, band=band, view="camera")
    return config


def whole(repeats: int) -> dict:
    """Cold first call and warm median of ``jaxgrasp.planners.plan_from_depth`` (this process)."""
    from jaxgrasp.planners import plan_from_depth

    rng = np.random.default_rng(0)
    cam = camera(480, 640)
    depths = [scene_depth(cam, rng) for _ in range(4)]
    gripper = pr2_gripper()
    key = jax.random.key(0)

    def call(i):
        batch = DepthBatch(depth=depths[i % len(depths)], camera=cam)
        return plan_from_depth("planar_slices", batch, gripper=gripper, key=key, num_grasps=16)

    t0 = time.perf_counter()
    jax.block_until_ready(call(0))
    first = time.perf_counter() - t0
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        result = jax.block_until_ready(call(i + 1))
        times.append(time.perf_counter() - t0)
    return dict(first_call_s=first, warm_ms_median=1e3 * float(np.median(times)),
                warm_ms_min=1e3 * float(np.min(times)),
                num_valid=int(np.sum(np.asarray(result.grasps.valid))))


def whole_in(tree: Path, repeats: int) -> dict:
    """:func:`whole` in a fresh subprocess with ``tree`` first on the path."""
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(tree), JAXGRASP_NO_COMPILE_CACHE="1")
    code = ("import sys, json, jaxgrasp.planners, tests.reference_planar_slices; "
            f"sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"import bench_planar_slices as b; print(json.dumps(b.whole({repeats})))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=str(tree))
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_size(height, width, *, batch_size, repeats, ref_repeats, rng):
    cam = camera(height, width)
    depths = np.stack([scene_depth(cam, rng) for _ in range(batch_size)])
    one = DepthBatch(depth=jnp.asarray(depths[0]), camera=cam)
    many = DepthBatch(depth=jnp.asarray(depths), camera=cam)
    config = config_for(one)
    _, params = ps.load_config()
    key = jax.random.key(0)
    t0 = time.perf_counter()
    jax.block_until_ready(ps.plan(params, one, config=config, key=key))
    compile_one = time.perf_counter() - t0
    single = timed(lambda: ps.plan(params, one, config=config, key=key), repeats)
    t0 = time.perf_counter()
    jax.block_until_ready(ps.plan(params, many, config=config, key=key))
    compile_batch = time.perf_counter() - t0
    batched = timed(lambda: ps.plan(params, many, config=config, key=key), max(2, repeats // 4))

    @jax.jit
    def stages(depth):
        dense, points, normals, contact, measured, _ = ps.camera_view(depth, cam, config=config)
        canvas = ps.rotate_maps(dense, points, normals, contact, measured, config=config)
        return ps.planar_search(params, canvas, config=config)

    jax_stages = timed(lambda: stages(one.depth), repeats)
    fx, fy, cx, cy = (float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy))
    theta = np.asarray(params.theta, np.float64)
    reference = []
    for _ in range(ref_repeats):
        t0 = time.perf_counter()
        ref.search_reference_fast(depths[0], fx, fy, cx, cy, config, theta)
        reference.append(time.perf_counter() - t0)
    result = ps.plan(params, one, config=config, key=key)
    med = float(np.median(single))
    return dict(
        height=height, width=width, downsample=config.downsample, band=config.band,
        angles=list(config.angles),
        canvas=ps.canvas_size(-(-height // config.downsample), -(-width // config.downsample),
                              canvas=config.canvas_kind()),
        compile_single_s=compile_one, compile_batch_s=compile_batch,
        latency_ms_median=1e3 * med, latency_ms_min=1e3 * float(np.min(single)),
        batch_size=batch_size, batch_s_median=float(np.median(batched)),
        throughput_scenes_per_s=batch_size / float(np.median(batched)),
        jax_search_stages_ms=1e3 * float(np.median(jax_stages)),
        numpy_reference_ms=1e3 * float(np.median(reference)),
        speedup_search_stages=float(np.median(reference)) / float(np.median(jax_stages)),
        speedup_whole_planner=float(np.median(reference)) / med,
        status=int(result.status), num_valid=int(np.sum(np.asarray(result.grasps.valid))),
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None,
                        help="JSON file (default out/bench_planar_slices.json; smoke: out/smoke/)")
    parser.add_argument("--quick", action="store_true", help="small batch, few repeats")
    parser.add_argument("--smoke", action="store_true",
                        help="one 160x120 size, batch 2, one repeat: the script runs")
    parser.add_argument("--batch", type=int, default=None, help="scenes per batched call")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--whole", action="store_true",
                        help="only the whole plan_from_depth at 640x480, this tree and --before")
    parser.add_argument("--before", default=None, help="another checkout to time first")
    args = parser.parse_args(argv)
    if args.out is None:  # a smoke run never overwrites the real results
        args.out = Path("out/smoke" if args.smoke else "out") / "bench_planar_slices.json"
    backend = jax.default_backend()
    if args.whole:
        repeats = args.repeats or 20
        here = Path(__file__).resolve().parent.parent
        trees = ([("before", Path(args.before))] if args.before else []) + [("after", here)]
        rows = {}
        for name, tree in trees + trees[:1] * bool(args.before):  # before, after, before again
            row = whole_in(tree, repeats)
            rows.setdefault(name, []).append(row)
            print(f"{name} ({tree}): first call {row['first_call_s']:.1f} s, warm "
                  f"{row['warm_ms_median']:.1f} ms (min {row['warm_ms_min']:.1f}), "
                  f"{row['num_valid']} valid", flush=True)
        out = dict(format_version=FORMAT_VERSION, benchmark="planar_slices_whole",
                   backend=backend, cpu_count=os.cpu_count(), platform=platform.platform(),
                   jax_version=jax.__version__, runs=rows,
                   targets=dict(cpu_640x480_ms=150, first_compile_s=20))
        write_atomic(Path(args.out), json.dumps(out, indent=1))
        return 0
    if args.batch is None:
        args.batch = 2 if args.smoke else 4 if args.quick else (8 if backend == "cpu" else 256)
    if args.repeats is None:
        args.repeats = 1 if args.smoke else 5 if args.quick else 20
    rng = np.random.default_rng(0)
    rows = []
    sizes = ((120, 160),) if args.smoke else ((480, 640), (240, 320))
    for height, width in sizes:
        row = bench_size(height, width, batch_size=args.batch, repeats=args.repeats,
                         ref_repeats=1 if args.smoke else 2 if args.quick else 3, rng=rng)
        rows.append(row)
        print(f"{width}x{height} on {backend}: latency {row['latency_ms_median']:.1f} ms "
              f"(min {row['latency_ms_min']:.1f}), batch {row['batch_size']}: "
              f"{row['throughput_scenes_per_s']:.1f} scenes/s, NumPy reference "
              f"{row['numpy_reference_ms']:.0f} ms vs JAX stages "
              f"{row['jax_search_stages_ms']:.1f} ms"
              f" (x{row['speedup_search_stages']:.1f}; whole planner x"
              f"{row['speedup_whole_planner']:.1f}), compile {row['compile_single_s']:.1f} s",
              flush=True)
    out = dict(format_version=FORMAT_VERSION, benchmark="planar_slices", backend=backend,
               devices=[str(d) for d in jax.devices()], cpu_count=os.cpu_count(),
               platform=platform.platform(), jax_version=jax.__version__, smoke=args.smoke,
               sizes=rows,
               targets=dict(cpu_640x480_ms=150, gpu_640x480_ms=5, gpu_scenes_per_s=1000))
    write_atomic(Path(args.out), json.dumps(out, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
