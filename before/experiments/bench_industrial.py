"""Benchmark: the industrial planner on the valve housing, first call and warm (host CPU).

    PYTHONPATH=. python experiments/bench_industrial.py [--repeats 20]

Times ``rank_grasps`` (the ranked list of ``jaxgrasp industrial``) and, where the planner
protocol exists, ``plan_part("industrial", ...)`` (make, host-side prepare: rules and poses,
batched plan), each after a warm-up with ``block_until_ready``. Run it on two checkouts for
a before/after comparison on the same machine.
"""

from __future__ import annotations

import argparse
import time

import jax

from jaxgrasp.data import networks_dir
from jaxgrasp.planners import industrial as ind


def _time(fn, repeats: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(repeats):
        jax.block_until_ready(fn())
    return first, (time.perf_counter() - t0) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    obj = ind.load_object_yaml("configs/objects/valve_housing.yaml")
    nets = {}
    for path in sorted(networks_dir().glob("*.npz")):
        params, gripper, _ = ind.load_network(path)
        nets[gripper] = params
    first, warm = _time(lambda: [r.score for r in ind.rank_grasps(obj, nets)], args.repeats)
    print(f"rank_grasps: first {first * 1e3:.0f} ms, warm {warm * 1e3:.1f} ms")
    if hasattr(ind, "plan_part"):
        key = jax.random.key(0)
        first, warm = _time(lambda: ind.plan_part("industrial", obj, gripper=None, key=key,
                                                  num_grasps=16), args.repeats)
        print(f"plan_part: first {first * 1e3:.0f} ms, warm {warm * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
