"""Memory per grasp of the depth planners at 640x480: the basis of ``MAX_NUM_GRASPS``.

For each planner and each K, the jitted planner that ``plan_from_depth`` would call (the
registry's default config, the same ``prepare``) is lowered and compiled, never run, and
XLA's compiled memory analysis gives the bytes it needs (arguments + outputs + temporaries).
The scene is the analytic 640x480 box scene of ``bench_planar_slices.py`` (``--smoke``:
160x120). The backend is ``jax.default_backend()``.

    python experiments/bench_num_grasps_memory.py --out out/bench_num_grasps_memory.json
    python experiments/bench_num_grasps_memory.py --smoke   # 160x120, baselines, small K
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

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_planar_slices import camera, scene_depth  # noqa: E402

from jaxgrasp.grippers import pr2_gripper  # noqa: E402
from jaxgrasp.io import atomic_write_text  # noqa: E402
from jaxgrasp.planners import (  # noqa: E402
    DEPTH_PLANNERS,
    MAX_NUM_GRASPS,
    batched,
    check_num_grasps,
    get_planner,
)
from jaxgrasp.types import DepthBatch  # noqa: E402

FORMAT_VERSION = 1


def compiled_bytes(planner: str, batch: DepthBatch, num_grasps: int) -> int:
    """Bytes (arguments + outputs + temporaries) of the compiled planner for K grasps.

    The same steps as ``protocol.plan_from_depth``: the registry's default config for K, the
    host-side ``prepare``, then ``batched(planner)`` lowered and compiled (not run) on those
    inputs, the paper's params and a key.
    """
    entry = get_planner(planner)
    made = entry.make(entry.default_config(check_num_grasps(num_grasps)))
    inputs = made.prepare(batch, gripper=pr2_gripper())
    compiled = batched(made).lower(made.init_params(), inputs, jax.random.key(0)).compile()
    stats = compiled.memory_analysis()
    return int(stats.argument_size_in_bytes + stats.output_size_in_bytes
               + stats.temp_size_in_bytes)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None,
                        help="JSON file (default out/bench_num_grasps_memory.json; --smoke: "
                             "out/smoke/)")
    parser.add_argument("--counts", default="256,1024,4096")
    parser.add_argument("--planners", default="planar_slices,antipodal,pca",
                        help=f"comma-separated, of {', '.join(DEPTH_PLANNERS)}")
    parser.add_argument("--smoke", action="store_true",
                        help="120x160, pca and antipodal at K = 8, 16: the script runs")
    args = parser.parse_args(argv)
    if args.out is None:  # a smoke run never overwrites the real results
        args.out = Path("out/smoke" if args.smoke else "out") / "bench_num_grasps_memory.json"
    height, width = (120, 160) if args.smoke else (480, 640)
    if args.smoke:
        args.counts, args.planners = "8,16", "pca,antipodal"
    unknown = sorted(set(args.planners.split(",")) - set(DEPTH_PLANNERS))
    if unknown:
        parser.error(f"--planners: unknown {unknown}; known: {', '.join(DEPTH_PLANNERS)}")
    cam = camera(height, width)
    batch = DepthBatch(depth=jnp.asarray(scene_depth(cam, np.random.default_rng(0))),
                       camera=cam)
    counts = [int(c) for c in args.counts.split(",")]
    rows = []
    for planner in args.planners.split(","):
        for k in counts:
            t0 = time.perf_counter()
            size = compiled_bytes(planner, batch, k)
            rows.append(dict(planner=planner, num_grasps=k, bytes=size,
                             compile_s=round(time.perf_counter() - t0, 1)))
            print(json.dumps(rows[-1]), flush=True)
    fits = {}
    for planner in args.planners.split(","):
        ks = np.array([r["num_grasps"] for r in rows if r["planner"] == planner], float)
        bs = np.array([r["bytes"] for r in rows if r["planner"] == planner], float)
        if len(ks) >= 2:  # bytes = a + b K + c K^2 (c = 0 from two counts)
            c2, c1, c0 = (np.polyfit(ks, bs, 2) if len(ks) >= 3
                          else (0.0, *np.polyfit(ks, bs, 1)))
            fits[planner] = dict(bytes_per_grasp_squared=c2, bytes_per_grasp=c1, fixed_bytes=c0,
                                 bytes_at_max=float(np.polyval([c2, c1, c0], MAX_NUM_GRASPS)))
    result = dict(format_version=FORMAT_VERSION, backend=jax.default_backend(),
                  device=str(jax.devices()[0]), machine=platform.processor() or platform.machine(),
                  image=f"{width}x{height}", smoke=args.smoke, max_num_grasps=MAX_NUM_GRASPS,
                  rows=rows, fits=fits)
    atomic_write_text(Path(args.out), json.dumps(result, indent=2))
    print(json.dumps(fits, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
