"""Benchmark: the industrial planner on the valve housing, and the JAX rules (host CPU).

    PYTHONPATH=. python experiments/bench_industrial.py [--repeats 20] [--parts 64] [--smoke]
        [--out out/bench_industrial]

1. ``rank_grasps`` (the ranked list of ``jaxgrasp industrial``) and ``plan_part("industrial",
   ...)`` (make, host-side prepare: rules and poses, batched plan), each after a warm-up with
   ``block_until_ready``.
2. The flat-surface rules of section 4 (two-jaw orientation and visibility by convex
   clipping, magnetic and vacuum inclination) over every surface pair of a batch of parts:
   ``jax.jit(jax.vmap(rules_jax.part_rules))`` against the shapely reference
   (``rules.two_jaw_pair`` on every flat pair, one part after another), same parts. The
   JAX rules clip only the candidate pairs (eq. (1) met), in ``2 S`` fixed slots per part;
   the JSON records the candidates and any part with more than the slots. The counts of
   grasps differ a little by design: the JAX rules ignore occlusion by other surfaces and
   take the convex hull of a non-convex face (see ``rules_jax``).

Prints the times and writes ``OUT/bench_industrial.json`` (atomic, with a format version and
the machine). ``--smoke``: 2 repeats, 4 parts.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxgrasp.compose.labels import box_object, hex_prism_object
from jaxgrasp.data import networks_dir
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners import industrial as ind
from jaxgrasp.planners.industrial import rules, rules_jax


def _time(fn, repeats: int) -> tuple[float, float]:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(repeats):
        jax.block_until_ready(fn())
    return first, (time.perf_counter() - t0) / repeats


def _parts(count: int):
    """``count`` parts: the valve housing, then boxes and hexagonal prisms of varied sizes."""
    out = [ind.load_object_yaml("configs/objects/valve_housing.yaml")]
    sizes = itertools.cycle(itertools.product((0.03, 0.06, 0.09), (0.02, 0.05), (0.02, 0.06)))
    k = 0
    while len(out) < count:
        sx, sy, sz = next(sizes)
        out.append(box_object(sx, sy, sz, name=f"b{k}").description if k % 2 == 0 else
                   hex_prism_object(sy * 1.5, sz, axis=("vertical", "horizontal")[k % 4 // 2],
                                    name=f"h{k}").description)
        k += 1
    return out


def _shapely_rules(parts):
    """The reference: every flat pair of every part through ``rules.two_jaw_pair``."""
    found = 0
    for obj in parts:
        flats = [s for s in obj.surfaces if s.kind == "flat" and s.accessible]
        for s1, s2 in itertools.combinations(flats, 2):
            found += rules.two_jaw_pair(s1, s2, gravity=obj.gravity) is not None
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--parts", type=int, default=64)
    parser.add_argument("--smoke", action="store_true", help="2 repeats, 4 parts")
    parser.add_argument("--out", type=Path, default=Path("out/bench_industrial"))
    args = parser.parse_args(argv)
    repeats = 2 if args.smoke else args.repeats
    num_parts = 4 if args.smoke else args.parts
    results = {}
    obj = ind.load_object_yaml("configs/objects/valve_housing.yaml")
    nets = {}
    for path in sorted(networks_dir().glob("*.npz")):
        params, gripper, _ = ind.load_network(path)
        nets[gripper] = params
    first, warm = _time(lambda: [r.score for r in ind.rank_grasps(obj, nets)], repeats)
    results["rank_grasps_ms"] = dict(first=first * 1e3, warm=warm * 1e3)
    print(f"rank_grasps: first {first * 1e3:.0f} ms, warm {warm * 1e3:.1f} ms")
    key = jax.random.key(0)
    first, warm = _time(lambda: ind.plan_part("industrial", obj, gripper=None, key=key,
                                              num_grasps=16), repeats)
    results["plan_part_ms"] = dict(first=first * 1e3, warm=warm * 1e3)
    print(f"plan_part: first {first * 1e3:.0f} ms, warm {warm * 1e3:.1f} ms")

    parts = _parts(num_parts)
    packed = [rules_jax.pack_surfaces(o, max_surfaces=24, max_vertices=12) for o in parts]
    batch = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *packed)
    gravity = jnp.array([0.0, 0.0, -1.0])
    rule = jax.jit(jax.vmap(rules_jax.part_rules, in_axes=(0, None)))
    first, warm = _time(lambda: rule(batch, gravity)[0].ok, repeats)
    pair_rules = rule(batch, gravity)[0]
    jax_found = int(jnp.sum(pair_rules.ok))
    candidates = int(jnp.sum(pair_rules.candidates))
    overflow = int(jnp.sum(pair_rules.overflow))
    found = _shapely_rules(parts)  # warm-up (imports, shapely caches), then timed as JAX
    t0 = time.perf_counter()
    for _ in range(repeats):
        _shapely_rules(parts)
    ref = (time.perf_counter() - t0) / repeats
    pairs = len(parts) * 24 * 24
    results["flat_rules"] = dict(parts=len(parts), padded_pairs=pairs, jax_first_ms=first * 1e3,
                                 jax_warm_ms=warm * 1e3, shapely_ms=ref * 1e3,
                                 shapely_grasps=found, jax_grasps=jax_found,
                                 candidate_pairs=candidates, parts_overflowing=overflow,
                                 speedup=ref / warm)
    print(f"flat-pair rules over {len(parts)} parts ({pairs} padded pairs): JAX jit+vmap first "
          f"{first * 1e3:.0f} ms, warm {warm * 1e3:.1f} ms; shapely reference {ref * 1e3:.0f} "
          f"ms ({found} grasps; JAX {jax_found} from {candidates} candidate pairs, "
          f"{overflow} parts over the slots); shapely / JAX {ref / warm:.1f}x")
    machine = dict(platform=platform.platform(), processor=platform.processor(),
                   cpu_count=os.cpu_count(), backend=jax.default_backend(),
                   devices=[str(d) for d in jax.devices()])
    atomic_write_text(args.out / "bench_industrial.json", json.dumps(
        {"format_version": 1, "machine": machine, "smoke": args.smoke, "repeats": repeats,
         **results}, indent=1))
    print(f"wrote {args.out / 'bench_industrial.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
