"""Benchmark of the seed 004 template planner on the current JAX backend.

1. Ranked grasp list per object: single-object scenes of a few families, ray cast with
   MuJoCo C, planned with ``templates.plan_from_depth`` (paper defaults: n = 30, r = 16, at most
   32 hull facets per object, distance B); time per object after a warm-up (median of
   repeats), split into preparation (segmentation, jitted, plus scipy hulls) and the jitted
   planner (heightmaps, matching, ranking). Paper: 5 to 30 s per ranked list on the PR2.
2. Matching throughput: the |C| x |L| matching costs with feedback (``match_costs``) for
   |C| = 10^4 candidates, |L| = 10^3 templates and a pool of 64 failures, n = 30, against
   the roofline of an H100 (3 TB/s, ~67 TFLOP/s fp32). Bytes: every (candidate, template)
   tile pair reads the candidate's height and type and the template's height, type and hand
   envelope (5 x 4 bytes); FLOPs: 16 per tile pair (masking, |difference|, type compares and
   the packed count accumulations) - logical counts of the algorithm, not of the hardware.

Targets: <= 100 ms per object on 2 CPU cores, <= 5 ms on the H100.

Usage:  python experiments/bench_templates.py [--quick] [--out PATH.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_demos import PR2_TRAINING, render_depth  # noqa: E402

from jaxgrasp.geometry import depth_to_pointcloud  # noqa: E402
from jaxgrasp.grippers import pr2_gripper  # noqa: E402
from jaxgrasp.planners import templates as tp  # noqa: E402
from jaxgrasp.planners.templates import library as tl  # noqa: E402
from jaxgrasp.scene.sampler import sample_scene  # noqa: E402

FAMILIES = ["marker", "can", "remote", "hammer", "gear", "cup", "book", "rock"]
BYTES_PER_TILE_PAIR = 20
FLOPS_PER_TILE_PAIR = 16
PEAK_BYTES = 3.0e12
PEAK_FLOPS = 67e12


def _median_time(fn, repeats):
    jax.block_until_ready(fn())
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def demo_library(gripper) -> tl.TemplateLibrary:
    """out/templates/pr2.npz if present, else a small library made on the fly (top grasps)."""
    path = Path("out/templates") / f"{gripper.name}.npz"
    if path.exists():
        return tl.load_library(path)
    from make_demos import make_library

    return make_library(gripper, {f: 1 for f in list(PR2_TRAINING)[:4]}, seed=0, log=[])


def bench_objects(library, gripper, families, repeats):
    """Per-object planning time and the top of the ranked list."""
    config = tp.TemplateConfig().for_gripper(gripper)
    config = dataclasses.replace(config, height_range=library.height_range)
    params = tp.default_params(config.distance)
    lib = tl.compact_failures(library)
    rows = []
    for i, family in enumerate(families):
        scene = sample_scene(jax.random.key(100 + i), layout="single", families=[family])
        rows.append(_bench_one(family, render_depth(scene), jax.random.key(i), library, lib,
                               gripper, config, params, repeats))
    return rows


def _bench_one(family, batch, key, library, lib, gripper, config, params, repeats):
    """Times one object: preparation, the jitted planner, and plan_from_depth end to end."""
    cloud = depth_to_pointcloud(batch)
    vp = batch.camera.world_from_camera[:3, 3]

    def prep():
        return tp.prepare_inputs(key, cloud.points, cloud.valid, vp, lib, config=config,
                                 gripper=gripper)

    inputs = prep()

    plan_jit = jax.jit(functools.partial(tp.plan, config=config))

    def planner():
        return plan_jit(params, inputs, key)

    def total():
        return tp.plan_from_depth(batch, gripper=gripper, key=key, library=library)

    t_prep = _median_time(prep, repeats)
    t_plan = _median_time(planner, repeats)
    t_total = _median_time(total, repeats)
    res = planner()
    valid = np.asarray(res.grasps.valid)
    top = [
        {"entry": library.names[int(res.info["entry"][k])],
         "score": float(res.grasps.score[k]),
         "position": np.round(np.asarray(res.grasps.position[k]), 4).tolist()}
        for k in range(min(3, int(valid.sum())))
    ]
    row = {
        "family": family, "candidates": int(res.info["num_candidates"]),
        "prepare_ms": 1e3 * t_prep, "plan_ms": 1e3 * t_plan, "total_ms": 1e3 * t_total,
        "valid_grasps": int(valid.sum()), "top": top,
    }
    print(f"{family:8s} C={row['candidates']:4d} prepare {1e3 * t_prep:7.1f} ms, "
          f"plan {1e3 * t_plan:7.1f} ms, plan_from_depth {1e3 * t_total:7.1f} ms; best: "
          f"{top[0]['entry'] if top else None}", flush=True)
    return row


def bench_matching(num_candidates, num_templates, num_failures, num_tiles, repeats):
    """Matching throughput for random heightmaps with realistic type proportions."""
    t = num_tiles * num_tiles
    k = jax.random.split(jax.random.key(0), 6)
    p = jnp.array([0.35, 0.35, 0.15, 0.15])
    cand = tp.Heightmap(jax.random.uniform(k[0], (num_candidates, t), minval=-0.15, maxval=0.0),
                        jax.random.choice(k[1], 4, (num_candidates, t), p=p).astype(jnp.int32))
    gripper = pr2_gripper()
    lib = tl.new_library(gripper, num_tiles=num_tiles, failure_capacity=num_failures)
    pose = jnp.eye(4).at[:3, :3].set(jnp.diag(jnp.array([1.0, -1.0, -1.0]))).at[2, 3].set(-0.02)
    env = tp.hand_envelope(pose, lib.hand_box, num_tiles=num_tiles, width=lib.template_width,
                           height_range=lib.height_range)
    lib = lib.replace(
        heights=jax.random.uniform(k[2], (num_templates, t), minval=-0.15, maxval=0.0),
        types=jax.random.choice(k[3], 4, (num_templates, t), p=p).astype(jnp.int32),
        template_from_grasp=jnp.tile(pose, (num_templates, 1, 1)),
        fingers=jnp.zeros((num_templates, 2)), envelope=jnp.tile(env, (num_templates, 1)),
        gamma=jnp.full((num_templates,), jnp.inf),
        failure_heights=jax.random.uniform(k[4], (num_failures, t), minval=-0.15, maxval=0.0),
        failure_types=jax.random.choice(k[5], 4, (num_failures, t), p=p).astype(jnp.int32),
        failure_entry=jnp.arange(num_failures, dtype=jnp.int32) % num_templates,
        failure_valid=jnp.ones((num_failures,), bool),
        names=tuple(f"t{i}" for i in range(num_templates)),
    )
    params = tp.default_params("B")
    fn = jax.jit(lambda c, l: tp.match_costs(c, l, params, distance="B")[0])
    seconds = _median_time(lambda: fn(cand, lib), repeats)
    pairs = num_candidates * (num_templates + num_failures)
    tile_pairs = pairs * t
    achieved_bytes = tile_pairs * BYTES_PER_TILE_PAIR / seconds
    achieved_flops = tile_pairs * FLOPS_PER_TILE_PAIR / seconds
    out = {
        "candidates": num_candidates, "templates": num_templates, "failures": num_failures,
        "tiles": t, "seconds": seconds, "pairs_per_second": pairs / seconds,
        "bytes_per_second": achieved_bytes, "flops_per_second": achieved_flops,
        "fraction_of_3TBps": achieved_bytes / PEAK_BYTES,
        "fraction_of_67TFLOPs": achieved_flops / PEAK_FLOPS,
    }
    print(f"matching |C|={num_candidates} |L|={num_templates} |F|={num_failures}: "
          f"{1e3 * seconds:.1f} ms, {pairs / seconds:.3g} pairs/s, "
          f"{achieved_bytes / 1e9:.1f} GB/s ({100 * out['fraction_of_3TBps']:.2f}% of 3 TB/s), "
          f"{achieved_flops / 1e12:.3f} TFLOP/s ({100 * out['fraction_of_67TFLOPs']:.2f}% of "
          "67 TFLOP/s)", flush=True)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="3 objects and |C| = 10^3, |L| = 10^2 (CPU)")
    parser.add_argument("--out", default="out/seed004/bench_templates.json")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    backend = jax.default_backend()
    gripper = pr2_gripper()
    library = demo_library(gripper)
    families = FAMILIES[:3] if args.quick else FAMILIES
    print(f"backend {backend} ({jax.devices()[0].device_kind}), library "
          f"{library.num_entries} entries", flush=True)
    objects = bench_objects(library, gripper, families, args.repeats)
    sizes = (1000, 100) if args.quick else (10000, 1000)
    matching = bench_matching(sizes[0], sizes[1], 64, 30, args.repeats)
    result = {
        "backend": backend, "device": jax.devices()[0].device_kind,
        "machine": platform.processor() or platform.machine(), "quick": args.quick,
        "per_object": objects,
        "median_total_ms": float(np.median([o["total_ms"] for o in objects])),
        "median_plan_ms": float(np.median([o["plan_ms"] for o in objects])),
        "matching": matching,
        "targets_ms": {"cpu_2_cores": 100, "h100": 5}, "paper_seconds": [5, 30],
    }
    print(f"median per object: plan_from_depth {result['median_total_ms']:.1f} ms "
          f"(jitted planner {result['median_plan_ms']:.1f} ms)")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
