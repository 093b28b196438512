"""Seed 003 case study (Dini & Failli 2000): Table 5 (training), Table 6 (valve housing).

    python experiments/seed003_case_study.py [--quick] [--labels CSV] [--out out/seed003]

1. Builds the section 6.1 example families (hollow cylinders, boxes, prisms) and their
   potential grasps and parameters p1..p12.
2. Labels them: from ``--labels CSV`` (a user's judgements) or with the default measured
   expert (success rate under pose perturbations in ``jaxgrasp.sim.evaluate``, MuJoCo C,
   binned; cached in ``out/industrial/labels.csv``).
3. Per gripper network of Table 5 (two-jaw, magnetic, vacuum): holds out a test split never
   seen in training, trains on the rest with Fig. 7's procedure (newrb growing to the error
   goal or the neuron limit, then optax refinement) and reports Table 5 next to the paper's
   figures and the held-out accuracy.
4. Table 6: the valve housing of Fig. 8 from ``configs/objects/valve_housing.yaml`` and from
   the mesh (surfaces extracted automatically, renumbered by matching to the YAML), ranked,
   next to the paper's order.

Writes ``OUT/table5.json``, ``OUT/table6.json``, ``OUT/heldout.json`` and the networks to
``out/industrial/networks/<gripper>.npz``; prints the tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import jax
import numpy as np

from jaxgrasp.compose import labels as examples
from jaxgrasp.compose.networks import GRIPPERS, train_and_score, train_networks
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners.industrial import rbf
from jaxgrasp.planners.industrial.config import load_planner_config
from jaxgrasp.planners.industrial.planner import rank_grasps
from jaxgrasp.planners.industrial.surfaces import (
    load_object_yaml,
    match_surfaces,
    surfaces_from_mesh,
)
from jaxgrasp.runtime import enable_compilation_cache

PAPER_TABLE6 = [  # (rank, surfaces, gripper, judgement)
    (1, "1-1", "two_jaw", "optimum"), (2, "5-5", "two_jaw", "good-optimum"),
    (3, "3-15", "two_jaw", "good"), (4, "2", "magnetic", "good"),
    (5, "8-5", "two_jaw", "quite_good-good"), (6, "12-5", "two_jaw", "quite_good-good"),
    (7, "5-3", "two_jaw", "quite_good"), (8, "5-15", "two_jaw", "quite_good"),
    (10, "8-12", "two_jaw", "quite_good"), (11, "1-5", "two_jaw", "acceptable-quite_good"),
    (12, "10", "magnetic", "bad-acceptable"), (13, "14", "magnetic", "bad-acceptable"),
    (14, "10", "vacuum", "bad-acceptable"), (15, "14", "vacuum", "bad-acceptable"),
    (16, "7-9", "two_jaw", "bad"), (17, "11-13", "two_jaw", "bad"),
    (18, "4", "magnetic", "bad"), (19, "16", "magnetic", "bad"), (20, "4", "vacuum", "bad"),
    (21, "16", "vacuum", "bad"), (22, "2", "vacuum", "bad"),
]


def _canonical(surfaces: str) -> str:
    return "-".join(sorted(surfaces.split("-"), key=int))


def _write_json(path: Path, data) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, json.dumps({"format_version": 1, **data}, indent=1))


def _renumber(extracted, reference):
    """The extracted description with the YAML's surface numbers (unmatched ones from 100)."""
    import dataclasses

    mapping = match_surfaces(extracted, reference)
    spare = iter(range(100, 1000))
    ref_by_id = {s.id: s for s in reference.surfaces}
    out = []
    for s in extracted.surfaces:
        new_id = mapping.get(s.id, next(spare))
        ref = ref_by_id.get(new_id)
        # Technological attributes are not in a mesh: take them from the manual input.
        extra = {} if ref is None else dict(roughness=ref.roughness,
                                            ferromagnetic=ref.ferromagnetic)
        out.append(dataclasses.replace(s, id=new_id, **extra))
    return dataclasses.replace(extracted, surfaces=tuple(out),
                               centre_of_gravity=reference.centre_of_gravity,
                               assembly_point=reference.assembly_point), mapping


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out/seed003"))
    parser.add_argument("--labels", type=Path, default=None, help="user labels CSV")
    parser.add_argument("--cache", type=Path, default=Path("out/industrial/labels.csv"))
    parser.add_argument("--networks", type=Path, default=Path("out/industrial/networks"))
    parser.add_argument("--quick", action="store_true",
                        help="fewer examples per class (120/60/60) and 4 perturbations")
    parser.add_argument("--perturbations", type=int, default=8)
    parser.add_argument("--heldout", type=float, default=0.2, help="test fraction per class")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", type=Path, default=Path("configs/planners/industrial.yaml"),
                        help="rules, training (Table 5) and task weights")
    parser.add_argument("--workers", type=int, default=min(8, os.cpu_count() or 1),
                        help="simulator processes for the labels")
    parser.add_argument("--spread-sweep", action="store_true",
                        help="also report held-out accuracy for other neuron spreads")
    args = parser.parse_args(argv)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    t0 = time.time()
    print(f"backend {jax.default_backend()}; building example families", flush=True)
    last = [0.0]

    def progress(done, total):
        if time.time() - last[0] > 30 or done == total:
            last[0] = time.time()
            print(f"  simulated {done}/{total} ({time.time() - t0:.0f} s)", flush=True)

    trained = train_networks(seed=args.seed, quick=args.quick,
                             num_perturbations=args.perturbations, heldout=args.heldout,
                             labels_csv=args.labels,
                             cache=None if args.labels is not None else args.cache,
                             workers=args.workers, config_path=args.config, progress=progress)
    source = trained.labels_source
    print(f"{trained.num_examples} examples; labels from {source}", flush=True)
    table5, heldout, nets = trained.table5, trained.heldout, trained.networks
    training = load_planner_config(args.config)["training"]
    for g in GRIPPERS:
        table5[g]["train_seconds"] = trained.train_seconds[g]
        sweep = {}
        if args.spread_sweep:
            x = np.array([e.parameters for e in trained.examples[g]], np.float32)
            y = trained.levels[g]
            test, pool = trained.splits[g]
            cfg = rbf.TrainConfig(**{**training.get("common", {}), **training[g]})
            for spread in (0.25, 1.0, 2.0):
                c = dataclasses.replace(cfg, spread=spread)
                _, rep, ex_s, wi_s = train_and_score(jax.random.key(args.seed), x, y, pool,
                                                     test, config=c)
                sweep[str(spread)] = dict(exact=ex_s, within_one_level=wi_s,
                                          neurons=rep.neurons, sse=rep.sse)
        heldout[g]["spread_sweep"] = sweep
        rbf.save_network(args.networks / f"{g}.npz", nets[g], gripper=g,
                         metadata={"table5": table5[g], "labels": source})
    print("\nTable 5: training of the networks (ours | paper)")
    print(f"{'network':<10} {'train set':>14} {'SSE goal':>10} {'max neurons':>12} "
          f"{'neurons':>10} {'SSE':>8} {'SSE refined':>11} {'labels opt..bad':>20}")
    for g, row in table5.items():
        p = row["paper"]
        print(f"{g:<10} {row['training_set_size']:>6} | {p['training_set_size']:>5} "
              f"{row['error_goal']:>10.2f} {row['max_neurons']:>12} "
              f"{row['neurons']:>4} | {p['neurons']:>3} {row['sse']:>8.2f} "
              f"{row['sse_refined']:>11.2f} {str(row['label_counts_optimum_to_bad']):>20}")
    print("\nHeld-out accuracy (examples never seen in training)")
    for g, row in heldout.items():
        print(f"{g:<10} n={row['test_examples']:>4}  exact class {row['exact']:.3f}  "
              f"within one level {row['within_one_level']:.3f}  (spread {row['spread']}; "
              f"always '{row['majority_label']}': {row['majority_baseline']:.3f})")
        for spread, r in row["spread_sweep"].items():
            print(f"{'':<10} spread {spread}: exact {r['exact']:.3f}, within one "
                  f"{r['within_one_level']:.3f}, neurons {r['neurons']}")
    yaml_obj = load_object_yaml("configs/objects/valve_housing.yaml")
    mesh_obj, mapping = _renumber(surfaces_from_mesh(examples.valve_housing_mesh()), yaml_obj)
    lists = {}
    for name, obj in (("yaml", yaml_obj), ("mesh", mesh_obj)):
        lists[name] = [dict(rank=r.rank, surfaces=r.surfaces, gripper=r.gripper,
                            judgement=r.judgement, score=r.score,
                            parameters=list(r.parameters))
                       for r in rank_grasps(obj, nets, task="none")]
    ours = {(_canonical(r["surfaces"]), r["gripper"]): r for r in lists["yaml"]}
    ours_mesh = {(_canonical(r["surfaces"]), r["gripper"]): r for r in lists["mesh"]}
    print("\nTable 6: valve housing grasps (paper order | ours from YAML | ours from mesh)")
    print(f"{'paper':>5} {'surfaces':<8} {'gripper':<9} {'paper judgement':<22} "
          f"{'yaml rank':>9} {'yaml judgement':<22} {'mesh rank':>9} {'mesh judgement':<22}")
    rows6 = []
    for rank, surf, g, judge in PAPER_TABLE6:
        k = (_canonical(surf), g)
        a, b = ours.get(k), ours_mesh.get(k)
        rows6.append(dict(paper_rank=rank, surfaces=surf, gripper=g, paper_judgement=judge,
                          yaml_rank=a and a["rank"], yaml_judgement=a and a["judgement"],
                          mesh_rank=b and b["rank"], mesh_judgement=b and b["judgement"]))
        print(f"{rank:>5} {surf:<8} {g:<9} {judge:<22} {str(a and a['rank']):>9} "
              f"{str(a and a['judgement']):<22} {str(b and b['rank']):>9} "
              f"{str(b and b['judgement']):<22}")
    from scipy.stats import kendalltau

    agreement = {}
    for name in ("yaml", "mesh"):
        pairs = [(r["paper_rank"], r[f"{name}_rank"]) for r in rows6 if r[f"{name}_rank"]]
        tau = kendalltau(*zip(*pairs)).statistic if len(pairs) > 1 else float("nan")
        agreement[name] = dict(kendall_tau=float(tau), matched=len(pairs))
        print(f"rank agreement with the paper ({name}): Kendall tau {tau:.3f} over "
              f"{len(pairs)} grasps")
    top = lists["yaml"][0] if lists["yaml"] else None
    print(f"\ntop grasp (YAML): {top and (top['surfaces'], top['gripper'], top['judgement'])}; "
          f"paper: ('1-1', 'two_jaw', 'optimum')")
    print(f"mesh surfaces matched to the YAML: {len(mapping)} of "
          f"{len(mesh_obj.surfaces)}; grasps YAML {len(lists['yaml'])}, mesh "
          f"{len(lists['mesh'])}")
    common = dict(labels=source, backend=jax.default_backend(), quick=args.quick,
                  seconds=time.time() - t0)
    _write_json(args.out / "table5.json", dict(table5=table5, **common))
    _write_json(args.out / "heldout.json", dict(heldout=heldout, **common))
    _write_json(args.out / "table6.json", dict(paper_vs_ours=rows6, agreement=agreement,
                                               ranked_yaml=lists["yaml"],
                                               ranked_mesh=lists["mesh"],
                                               mesh_to_yaml={str(k): v for k, v in
                                                             mapping.items()}, **common))
    print(f"\nwrote {args.out}/table5.json, table6.json, heldout.json "
          f"({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
