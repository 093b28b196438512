"""Memory per grasp of the depth planners at 640x480: the basis of ``MAX_NUM_GRASPS``.

For each planner and each K, the jitted planner that ``plan_from_depth`` would call (same
config, same defaults) is lowered and compiled, never run, and XLA's compiled memory analysis
gives the bytes it needs (arguments + outputs + temporaries). The scene is the analytic
640x480 box scene of ``bench_planar_slices.py``. The backend is ``jax.default_backend()``.

    python experiments/bench_num_grasps_memory.py --out out/bench_num_grasps_memory.json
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
from jaxgrasp.planners import MAX_NUM_GRASPS  # noqa: E402
from jaxgrasp.planners import baselines as bl  # noqa: E402
from jaxgrasp.planners import planar_slices as ps  # noqa: E402
from jaxgrasp.types import DepthBatch  # noqa: E402

FORMAT_VERSION = 1


def _captured(module, name: str, call):
    """Runs ``call()`` with ``module.name`` replaced by a recorder; returns (fn, args, kw)."""
    original = getattr(module, name)
    seen = {}

    class _Stop(Exception):
        pass

    def record(*args, **kwargs):
        seen.update(args=args, kwargs=kwargs)
        raise _Stop

    setattr(module, name, record)
    try:
        call()
    except _Stop:
        pass
    finally:
        setattr(module, name, original)
    return original, seen["args"], seen["kwargs"]


def compiled_bytes(planner: str, batch: DepthBatch, num_grasps: int) -> int:
    """Bytes (arguments + outputs + temporaries) of the compiled planner for K grasps."""
    gripper, key = pr2_gripper(), jax.random.key(0)
    if planner == "planar_slices":
        fn, args, kw = _captured(ps, "plan", lambda: ps.plan_from_depth(
            batch, gripper=gripper, key=key, num_grasps=num_grasps))
    else:
        target = "pca_plan_depth" if planner == "pca" else "antipodal_plan"
        fn, args, kw = _captured(bl, target, lambda: bl.plan_from_depth(
            batch, gripper=gripper, key=key, num_grasps=num_grasps, planner=planner))
    stats = fn.lower(*args, **kw).compile().memory_analysis()
    return int(stats.argument_size_in_bytes + stats.output_size_in_bytes
               + stats.temp_size_in_bytes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/bench_num_grasps_memory.json")
    parser.add_argument("--counts", default="256,1024,4096")
    parser.add_argument("--planners", default="planar_slices,antipodal,pca")
    args = parser.parse_args()
    cam = camera(480, 640)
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
        if len(ks) >= 3:  # bytes = a + b K + c K^2
            c2, c1, c0 = np.polyfit(ks, bs, 2)
            fits[planner] = dict(bytes_per_grasp_squared=c2, bytes_per_grasp=c1, fixed_bytes=c0,
                                 bytes_at_max=float(np.polyval([c2, c1, c0], MAX_NUM_GRASPS)))
    result = dict(format_version=FORMAT_VERSION, backend=jax.default_backend(),
                  device=str(jax.devices()[0]), machine=platform.processor() or platform.machine(),
                  image="640x480", max_num_grasps=MAX_NUM_GRASPS, rows=rows, fits=fits)
    atomic_write_text(Path(args.out), json.dumps(result, indent=2))
    print(json.dumps(fits, indent=2))


if __name__ == "__main__":
    main()
