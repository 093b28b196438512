"""One gradient-tuning step over 256 scenes x K candidates, per planner (issue 16).

Times the jitted step of :func:`jaxgrasp.compose.tune.tune` (scores from features for every
candidate of every scene, softmax selection, expected success, regulariser, gradient, an
Adam update and the projection) on candidate features of the planners' real shapes
(planar_slices: the pair model's 7 + 2 x 4 points; templates: distance B with 8 failure
slots; quadtree: 3 features; industrial: score and class), with random values: the step's
cost does not depend on them. The planning and simulation that produce the features are
not part of the step (they run once per refresh). Timed after a warm-up call, best of
``--repeats``, each ending with ``block_until_ready``. Targets: <= 5 s on 2 CPU cores and
<= 50 ms on one H100.

    python experiments/bench_tune.py [--scenes 256] [--num-grasps 16] [--out out/bench_tune.json]
    python experiments/bench_tune.py --smoke
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxgrasp.compose import tune as tn
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial import tuning as industrial_tuning
from jaxgrasp.planners.planar_slices import tuning as planar_tuning
from jaxgrasp.planners.quadtree import tuning as quadtree_tuning
from jaxgrasp.planners.templates import tuning as templates_tuning

PLANNERS = ("planar_slices", "quadtree", "templates", "industrial")
_FAILURE_SLOTS = 8


def features_of(name: str, planner, key, num: int, k: int):
    """Random candidate features of the planner's shapes ``[num, k, ...]``."""
    ks = jax.random.split(key, 4)
    u = lambda i, shape: jax.random.uniform(ks[i], shape)  # noqa: E731
    if name == "planar_slices":
        m = planner.config.num_interior + 2 * planner.config.num_exterior
        return planar_tuning.PairFeatures(planar=u(0, (num, k, m, 3)),
                                          delta=0.02 * u(1, (num, k, m)),
                                          exists=u(2, (num, k, m)) > 0.2)
    if name == "quadtree":
        return quadtree_tuning.CostFeatures(sigma_g=u(0, (num, k)), theta_n=u(1, (num, k)),
                                            d_cm=u(2, (num, k)))
    if name == "templates":
        w = len(templates_tuning.DISTANCE_WEIGHTS[planner.config.distance])
        p = _FAILURE_SLOTS
        return templates_tuning.MatchFeatures(sigma=u(0, (num, k, w)), beta=u(1, (num, k, p, w)),
                                              gamma=u(2, (num, k, p, w)),
                                              owned=u(3, (num, k, p)) > 0.5)
    return industrial_tuning.PostFeatures(raw=u(0, (num, k)),
                                          gripper=jax.random.randint(ks[1], (num, k), 0, 5))


def bench_one(name: str, num: int, k: int, repeats: int) -> dict:
    entry = protocol.get_planner(name)
    planner = entry.make(entry.default_config(k))
    spec = tn.tuning_spec(planner)
    key = jax.random.key(0)
    features = features_of(name, planner, key, num, k)
    valid = jax.random.uniform(jax.random.fold_in(key, 1), (num, k)) > 0.2
    success = (jax.random.uniform(jax.random.fold_in(key, 2), (num, k)) > 0.5).astype(
        jnp.float32)
    optimizer = optax.adam(0.05)
    step, _ = tn._step_fns(spec, optimizer, 0.3, 0.01)
    anchor = spec.tunable(planner.init_params())
    u = jax.tree.map(jnp.zeros_like, anchor)
    state = optimizer.init(u)
    t0 = time.perf_counter()
    out = step(u, state, anchor, features, valid, success)
    jax.block_until_ready(out)
    compile_s = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = step(out[0], out[1], anchor, features, valid, success)
        jax.block_until_ready(out)
        best = min(best, time.perf_counter() - t0)
    return {"planner": name, "scenes": num, "num_grasps": k, "step_s": best,
            "first_call_s_including_compile": compile_s, "loss": float(out[2]),
            "finite": bool(np.isfinite(float(out[2])))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=256)
    parser.add_argument("--num-grasps", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--planners", nargs="*", default=list(PLANNERS), choices=PLANNERS)
    parser.add_argument("--smoke", action="store_true", help="8 scenes, 2 repeats (CI)")
    parser.add_argument("--out", default=None, help="write the numbers to this JSON file")
    args = parser.parse_args()
    num, repeats = (8, 2) if args.smoke else (args.scenes, args.repeats)
    backend = jax.default_backend()
    rows = [bench_one(name, num, args.num_grasps, repeats) for name in args.planners]
    target = 0.05 if backend == "gpu" else 5.0
    payload = {"format_version": 1, "backend": backend,
               "device": str(jax.devices()[0].device_kind), "cpu_count": os.cpu_count(),
               "machine": platform.platform(), "smoke": args.smoke,
               "target_s": target, "results": rows,
               "meets_target": all(r["step_s"] <= target for r in rows)}
    for r in rows:
        print(f"{r['planner']:>14}: {num} scenes x {r['num_grasps']} candidates, one step "
              f"{1000 * r['step_s']:.2f} ms (first call {r['first_call_s_including_compile']:.1f}"
              f" s), loss {r['loss']:.4f}")
    print(f"backend {backend} ({payload['device']}), target <= {target} s: "
          f"{'met' if payload['meets_target'] else 'NOT met'}")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out, json.dumps(payload, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
