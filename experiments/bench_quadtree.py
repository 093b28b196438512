"""Benchmark of the seed 000 quadtree planner at 640 x 480.

    python experiments/bench_quadtree.py [--quick] [--out out/bench_quadtree.json]

Measures, on ``jax.default_backend()`` (CPU here, GPU where present), in one run:
  - per-image latency of ``quadtree.plan`` on one 640 x 480 image (image representation and
    search), and of the two stages alone (``represent``, ``plan_on_representation``);
  - batched throughput (time per image of one call on a batch);
  - the OpenCV/NumPy reference (``tests/reference_quadtree.py``: cv2 image pipeline, Python
    quadtree) on the same images, and the speed-up of the JAX path over it.
Times are the median of repeated calls after a warm-up call, with ``block_until_ready``.
Targets (issue 5): <= 20 ms per image on 2 CPU cores, <= 1 ms per image batched on an H100.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import numpy as np

from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners import quadtree as qt
from jaxgrasp.scene import planar_parts as pp

FORMAT_VERSION = 1
ROOT = Path(__file__).resolve().parents[1]


def atomic_write(path: Path, text: str) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, text)


def images_640x480(count: int, resolution: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        part = pp.sample_part(rng)
        img = pp.rasterize(part, resolution=resolution, shape=(480, 640),
                           yaw=float(rng.uniform(0, 2 * np.pi)))
        out.append(img.astype(np.uint8) * 255)
    return np.stack(out)


def median_time(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # warm-up (compile)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/bench_quadtree.json")
    parser.add_argument("--quick", action="store_true", help="small batch, few repeats")
    parser.add_argument("--batch", type=int, default=None, help="batch size of the throughput run")
    parser.add_argument("--reference-images", type=int, default=None)
    args = parser.parse_args(argv)
    backend = jax.default_backend()
    gpu = backend == "gpu"
    batch = args.batch or (8 if args.quick else (256 if gpu else 32))
    repeats = 3 if args.quick else 10
    n_ref = args.reference_images or (2 if args.quick else 4)

    config, params = qt.load_config()
    images = images_640x480(max(batch, n_ref), config.pixel_size)
    single = images[:1]
    one = lambda i: jax.numpy.asarray(images[i:i + 1])  # noqa: E731

    # One image at a time (latency), cycling over a few images.
    dev_images = [one(i) for i in range(n_ref)]
    counter = {"i": 0}

    def next_image():
        counter["i"] = (counter["i"] + 1) % n_ref
        return dev_images[counter["i"]]

    plan_s = median_time(lambda: qt.plan(params, next_image(), config=config).grasps.position,
                         repeats)
    rep_one = qt.represent(single, config=config)
    represent_s = median_time(lambda: qt.represent(next_image(), config=config).final, repeats)
    search_s = median_time(
        lambda: qt.plan_on_representation(params, rep_one, config=config).grasps.position,
        repeats)
    # Batched throughput.
    dev_batch = jax.numpy.asarray(images[:batch])
    batch_s = median_time(lambda: qt.plan(params, dev_batch, config=config).grasps.position,
                          max(2, repeats // 2))
    result = qt.plan(params, dev_batch, config=config)
    stop_levels = np.asarray(result.info["stop_level"]).tolist()
    ok = int(np.sum(np.asarray(result.status) == 0))

    # The OpenCV/NumPy reference on the same images (per image).
    sys.path.insert(0, str(ROOT / "tests"))
    import reference_quadtree as ref

    ref_kw = dict(max_opening_px=config.max_opening_px, min_opening_px=config.min_opening_px,
                  finger_thickness_px=config.finger_thickness_px,
                  pad_width_px=config.pad_width_px,
                  finger_clearance_px=config.finger_clearance_px,
                  probe_steps=config.probe_steps, mu=config.mu)
    ref_times, ref_rep_times, agree = [], [], 0
    for i in range(n_ref):
        t0 = time.perf_counter()
        final, solid, _ = ref.represent(images[i], config.threshold)
        t1 = time.perf_counter()
        r = ref.Reference(final, solid, **ref_kw)
        best, _ = r.plan(a=float(params.a), b=float(params.b), c=float(params.c),
                         max_cost=config.max_cost, max_levels=config.max_levels,
                         max_nodes=config.max_nodes)
        t2 = time.perf_counter()
        ref_times.append(t2 - t0)
        ref_rep_times.append(t1 - t0)
        jax_cost = float(qt.plan(params, images[i:i + 1], config=config).info["cost"][0, 0])
        ref_cost = best["cost"] if best is not None else float("inf")
        agree += (abs(jax_cost - ref_cost) < 1e-4) or (jax_cost == ref_cost)
    ref_s = statistics.median(ref_times)

    results = dict(
        format_version=FORMAT_VERSION,
        backend=backend,
        device=str(jax.devices()[0]),
        cpu_count=os.cpu_count(),
        machine=platform.machine(),
        image_shape=[480, 640],
        config={k: (v.item() if hasattr(v, 'item') else v) for k, v in config.__dict__.items()},
        per_image_s=dict(plan=plan_s, represent=represent_s, search=search_s),
        batched=dict(batch=batch, total_s=batch_s, per_image_s=batch_s / batch,
                     images_per_s=batch / batch_s, status_ok=ok, stop_levels=stop_levels),
        reference=dict(images=n_ref, per_image_s=ref_s,
                       represent_per_image_s=statistics.median(ref_rep_times),
                       best_cost_agrees=int(agree)),
        speedup_single_vs_reference=ref_s / plan_s,
        speedup_batched_vs_reference=ref_s / (batch_s / batch),
    )
    print(f"quadtree benchmark on {backend} ({results['device']}), 640x480, "
          f"{os.cpu_count()} CPU cores visible")
    print(f"  plan, one image:        {1e3 * plan_s:9.2f} ms "
          f"(represent {1e3 * represent_s:.2f} ms, search {1e3 * search_s:.2f} ms)")
    print(f"  plan, batch of {batch:4d}:   {1e3 * batch_s / batch:9.2f} ms per image "
          f"({batch / batch_s:.1f} images/s; {ok}/{batch} OK)")
    print(f"  reference (cv2 + Python): {1e3 * ref_s:9.2f} ms per image "
          f"(image pipeline {1e3 * results['reference']['represent_per_image_s']:.2f} ms); "
          f"best cost agrees on {agree}/{n_ref}")
    print(f"  speed-up over reference: {results['speedup_single_vs_reference']:.1f}x single, "
          f"{results['speedup_batched_vs_reference']:.1f}x batched")
    atomic_write(Path(args.out), json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
