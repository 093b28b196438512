"""Benchmark the baseline planners (PCA, antipodal): JAX against the NumPy reference.

Per image size: per-scene latency of the jitted planner (warm, median of repeats, one image),
batched throughput (B images in one call, scenes/s), the first-call (compile) time, and the
per-scene latency of the NumPy reference of the same algorithm (tests/reference_baselines.py)
measured in the same run. Scenes are 1-3 random boxes on a table seen from above, rendered
analytically (ray casting in NumPy) with a segmentation, so the benchmark needs no other
helper's code. Runs unchanged on CPU and GPU (backend from ``jax.default_backend()``).

    python experiments/bench_baselines.py --out out/bench_baselines.json
    python experiments/bench_baselines.py --quick --out out/bench_baselines_quick.json
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import reference_baselines as ref  # noqa: E402

from jaxgrasp.grippers import pr2_gripper  # noqa: E402
from jaxgrasp.io import atomic_write_text  # noqa: E402
from jaxgrasp.planners import baselines as bl  # noqa: E402
from jaxgrasp.types import Camera, DepthBatch  # noqa: E402

GRIPPER = pr2_gripper()


def make_scenes(rng, n, height, width):
    """n analytic depth images ``[n, H, W]`` of boxes on a table, segmentation, camera."""
    f = 0.5 * height / np.tan(np.deg2rad(45.0) / 2)
    pose = ref.look_down_pose(0.55)
    cam = Camera.create(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, height=height,
                        width=width, world_from_camera=pose)
    depths, segs = [], []
    for _ in range(n):
        boxes = []
        for _ in range(rng.integers(1, 4)):
            half = rng.uniform([0.015, 0.015, 0.015], [0.06, 0.035, 0.04])
            centre = [*rng.uniform(-0.12, 0.12, 2), half[2]]
            boxes.append((centre, half))
        d, s = ref.render_boxes(pose, f, f, (width - 1) / 2, (height - 1) / 2, height, width,
                                boxes)
        depths.append(d)
        segs.append(s)
    return np.stack(depths), np.stack(segs), cam, pose, f


def timed(fn, repeats):
    """Median wall time (s) of ``fn()`` over repeats, blocking on the result."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def reference_pca(depth, seg, pose, f, config):
    """NumPy pipeline of pca_plan_depth with a segmentation: deproject, plane, PCA."""
    h, w = depth.shape
    rows, cols = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    ok = depth > 0
    cam = np.stack([(cols - (w - 1) / 2) * depth / f, (rows - (h - 1) / 2) * depth / f, depth],
                   -1)
    pts = (cam @ pose[:3, :3].T + pose[:3, 3]).reshape(-1, 3)
    seg = seg.reshape(-1)
    ok = ok.reshape(-1)
    table = ok & (seg == 0)
    c = pts[table].mean(0)
    _, vecs = np.linalg.eigh((pts[table] - c).T @ (pts[table] - c))
    normal = vecs[:, 0] * (1 if vecs[2, 0] > 0 else -1)
    counts = np.bincount(np.where(ok & (seg >= 1), seg, 0), minlength=256)
    counts[0] = 0
    obj = ok & (seg == np.argmax(counts))
    return ref.pca_plan(pts, obj, normal, normal @ c, config=config, gripper=GRIPPER)


def bench_size(height, width, batch, repeats, ref_repeats, seed):
    """All numbers for one image size."""
    rng = np.random.default_rng(seed)
    depth, seg, cam, pose, f = make_scenes(rng, batch, height, width)
    key = jax.random.key(0)
    pca_cfg = bl.PCAConfig(num_rotations=32, num_grasps=16)
    anti_cfg = bl.AntipodalConfig(num_grasps=16, samples_per_grasp=8)
    one = DepthBatch(jnp.asarray(depth[0]), cam, jnp.asarray(seg[0]))
    many = DepthBatch(jnp.asarray(depth), cam, jnp.asarray(seg))
    planners = {
        "pca": lambda b: bl.pca_plan_depth(bl.PCAParams.default(), b, config=pca_cfg,
                                           gripper=GRIPPER, key=key),
        "antipodal": lambda b: bl.antipodal_plan(bl.AntipodalParams.default(), b,
                                                 config=anti_cfg, gripper=GRIPPER, key=key),
    }
    references = {
        "pca": lambda i: reference_pca(depth[i], seg[i], pose, f, pca_cfg),
        "antipodal": lambda i: ref.antipodal_depth(
            depth[i], f, f, (width - 1) / 2, (height - 1) / 2, pose, key, config=anti_cfg,
            gripper=GRIPPER, seg=seg[i]),
    }
    out = {}
    for name, plan in planners.items():
        t0 = time.perf_counter()
        res = jax.block_until_ready(plan(one))
        compile_single = time.perf_counter() - t0
        latency = timed(lambda plan=plan: plan(one), repeats)
        t0 = time.perf_counter()
        res_b = jax.block_until_ready(plan(many))
        compile_batch = time.perf_counter() - t0
        batch_time = timed(lambda plan=plan: plan(many), repeats)
        ref_times = []
        for i in range(ref_repeats):
            t0 = time.perf_counter()
            references[name](i % batch)
            ref_times.append(time.perf_counter() - t0)
        ref_latency = float(np.median(ref_times))
        out[name] = {
            "jax_latency_ms": 1e3 * latency,
            "jax_batch_size": batch,
            "jax_batch_ms": 1e3 * batch_time,
            "jax_throughput_scenes_per_s": batch / batch_time,
            "jax_first_call_s": compile_single,
            "jax_first_batched_call_s": compile_batch,
            "numpy_latency_ms": 1e3 * ref_latency,
            "speedup_latency": ref_latency / latency,
            "speedup_throughput": ref_latency / (batch_time / batch),
            "valid_grasps_per_scene": float(np.asarray(res_b.grasps.valid).sum(-1).mean()),
            "status_ok_fraction": float(np.mean(np.asarray(res_b.status) == 0)),
            "single_status": int(res.status),
        }
        r = out[name]
        print(f"  {height}x{width} {name:9s} latency {r['jax_latency_ms']:8.2f} ms | batch "
              f"{batch} {r['jax_throughput_scenes_per_s']:9.1f} scenes/s | numpy "
              f"{r['numpy_latency_ms']:9.1f} ms | x{r['speedup_latency']:.1f} latency, "
              f"x{r['speedup_throughput']:.1f} throughput | compile {compile_single:.1f} s",
              flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench_baselines.json")
    parser.add_argument("--quick", action="store_true", help="small sizes for a CPU check")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.quick:
        sizes = [(120, 160, 8)]
        repeats, ref_repeats = args.repeats or 5, 2
    else:
        sizes = [(120, 160, 64), (480, 640, 8)]
        repeats, ref_repeats = args.repeats or 10, 2
    device = jax.devices()[0]
    result = {
        "benchmark": "bench_baselines",
        "version": 1,
        "backend": jax.default_backend(),
        "device": getattr(device, "device_kind", str(device)),
        "platform": platform.platform(),
        "cpu_count": __import__("os").cpu_count(),
        "quick": args.quick,
        "gripper": GRIPPER.name,
        "sizes": {},
    }
    print(f"bench_baselines on {result['backend']} ({result['device']})", flush=True)
    t0 = time.perf_counter()
    for h, w, b in sizes:
        result["sizes"][f"{h}x{w}"] = bench_size(h, w, b, repeats, ref_repeats, args.seed)
    result["total_s"] = time.perf_counter() - t0
    atomic_write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out} ({result['total_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
