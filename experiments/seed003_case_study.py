"""Seed 003 case study (Dini & Failli 2000): Table 5 (training), Table 6 (valve housing).

    python experiments/seed003_case_study.py [--sources rubric,physics] [--quick] [--smoke]
        [--labels CSV] [--out out/seed003]

1. Builds the section 6.1 example families (hollow cylinders 128, boxes 228, prisms 48
   two-jaw examples; the same objects' three-jaw, magnetic, vacuum and expandable grasps)
   and their potential grasps and parameters p1..p12.
2. Labels them with each source, reported separately: the expert rubric
   (``jaxgrasp.planners.industrial.rubric``, the default, the paper's procedure) and the
   physics oracle (success rate under pose perturbations in MuJoCo C, binned; its networks
   also take sqrt(A), u and the mass), or a user's ``--labels CSV``.
3. Per gripper class (all five): holds out a test split never seen in training, chooses the
   neuron spread on an inner split of the rest, trains with Fig. 7's procedure (newrb
   growing to Table 5's error goal, then optax refinement) and reports Table 5 next to the
   paper's figures, the held-out accuracy and the commonest-class baseline.
4. Table 6: the valve housing of Fig. 8 (``configs/objects/valve_housing.yaml`` and the
   mesh, surfaces extracted automatically), ranked by each source's networks, next to the
   paper's order: over the paper's classes (two-jaw, magnetic, vacuum: the paper's top four
   in our top five, Kendall tau) and with every class.
5. Simulation (MuJoCo C, ``configs/scenes/valve_housing.yaml``): every ranked valve-housing
   grasp with its executable pose and matching gripper, success (papers' rule and strict)
   next to the network's judgement; with the physics source, the rank correlation
   (Spearman) between the rubric networks' judgement and the measured success rate over the
   rubric networks' held-out examples (never trained on), and over the subset whose part
   has no example at all in the training pool.

Writes ``OUT/table5.json``, ``OUT/table6.json``, ``OUT/heldout.json``, ``OUT/sim.json`` and
the networks to ``OUT/networks/<source>/<gripper>.npz``; prints the tables.
``--rubric-networks DIR`` / ``--physics-networks DIR`` take networks trained before (same
seed and arguments) and rebuild their held-out splits instead of training. ``--smoke``:
rubric only, 12 examples per class, no spread selection, the top grasp simulated.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.compose import labels as examples
from jaxgrasp.compose.networks import GRIPPERS, train_networks
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners.industrial import rbf
from jaxgrasp.planners.industrial.features import parameters_of
from jaxgrasp.planners.industrial.planner import rank_grasps
from jaxgrasp.planners.industrial.poses import grasp_pose
from jaxgrasp.planners.industrial.rules import potential_grasps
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
PAPER_CLASSES = ("two_jaw", "magnetic", "vacuum")
SCENE = "configs/scenes/valve_housing.yaml"


def _canonical(surfaces: str) -> str:
    return "-".join(sorted(surfaces.split("-"), key=int))


def _write_json(path: Path, data) -> None:
    """Atomic write through jaxgrasp.io (temp file, fsync, rename)."""
    atomic_write_text(path, json.dumps({"format_version": 1, **data}, indent=1, default=str))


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


def _rank_physics(obj, nets) -> list[dict]:
    """The ranked list from the physics networks (p1..p12 + sqrt(A), u, mass)."""
    grasps = [g for g in potential_grasps(obj) if g.gripper in nets]
    params = parameters_of(obj, grasps)
    rows = []
    scales = examples.PHYSICS_SCALES
    for g, p in zip(grasps, params):
        x = np.concatenate([p, [np.sqrt(g.area) / scales["sqrt_area"],
                                g.width / scales["width"], obj.mass / scales["mass"]]])
        _, level, score = rbf.predict(nets[g.gripper], jnp.asarray(x[None], jnp.float32))
        rows.append(dict(surfaces=g.label, gripper=g.gripper, judgement=rbf.JUDGEMENTS[
            int(level[0])], score=float(score[0]), parameters=[float(v) for v in p],
            coverage=_coverage(nets[g.gripper], x)))
    rows.sort(key=lambda r: -r["score"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


def _coverage(net, x) -> float:
    """How well the training covered an input: the largest hidden activation (1 on a
    centre, 0.5 at one spread from the nearest centre; towards 0 far from every centre,
    where the output falls back to the bias, the training set's mean target)."""
    return float(jnp.max(rbf._hidden(net, jnp.asarray(x, jnp.float32))))


def _compare_table6(ranked: list[dict]) -> tuple[list[dict], dict]:
    """The paper's Table 6 next to a ranked list (over the paper's classes, re-ranked)."""
    from scipy.stats import kendalltau

    own = [r for r in ranked if r["gripper"] in PAPER_CLASSES]
    rank_of = {(_canonical(r["surfaces"]), r["gripper"]): i + 1 for i, r in enumerate(own)}
    judge_of = {(_canonical(r["surfaces"]), r["gripper"]): r["judgement"] for r in own}
    all_rank = {(_canonical(r["surfaces"]), r["gripper"]): r["rank"] for r in ranked}
    cover_of = {(_canonical(r["surfaces"]), r["gripper"]): r.get("coverage") for r in own}
    rows = []
    for rank, surf, g, judge in PAPER_TABLE6:
        k = (_canonical(surf), g)
        rows.append(dict(paper_rank=rank, surfaces=surf, gripper=g, paper_judgement=judge,
                         rank=rank_of.get(k), rank_every_class=all_rank.get(k),
                         judgement=judge_of.get(k), coverage=cover_of.get(k)))
    pairs = [(r["paper_rank"], r["rank"]) for r in rows if r["rank"]]
    tau = float(kendalltau(*zip(*pairs)).statistic) if len(pairs) > 1 else float("nan")
    top4 = [(_canonical(s), g) for _, s, g, _ in PAPER_TABLE6[:4]]
    top5 = [(_canonical(r["surfaces"]), r["gripper"]) for r in own[:5]]
    top5_all = [(_canonical(r["surfaces"]), r["gripper"]) for r in ranked[:5]]
    summary = dict(kendall_tau=tau, matched=len(pairs),
                   paper_top4_in_top5=sum(k in top5 for k in top4),
                   paper_top4_in_top5_every_class=sum(k in top5_all for k in top4),
                   top=own[0]["surfaces"] + " " + own[0]["gripper"] if own else None)
    return rows, summary


def _simulate_ranked(ranked, obj, *, limit: int | None) -> list[dict]:
    """Each ranked grasp's executable pose rolled out in MuJoCo C with its class's gripper."""
    import jaxgrasp.sim as sim
    from jaxgrasp.geometry import matrix_to_quat
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.scene.sampler import load_scene_config
    from jaxgrasp.types import Failure, Grasps

    scene = load_scene_config(SCENE)
    by_key = {(g.gripper, g.label): g for g in potential_grasps(obj)}
    rows = []
    todo = ranked if limit is None else ranked[:limit]
    groups: dict[str, list] = {}
    for r in todo:
        pose = grasp_pose(by_key[(r["gripper"], r["surfaces"])], obj)
        groups.setdefault(pose.gripper, []).append((r, pose))
    for name, items in groups.items():
        gripper = load_gripper(name)
        grasps = Grasps(
            position=jnp.asarray([p.position for _, p in items], jnp.float32),
            quaternion=jnp.stack([matrix_to_quat(jnp.asarray(p.rotation, jnp.float32))
                                  for _, p in items]),
            width=jnp.asarray([p.width for _, p in items], jnp.float32),
            score=jnp.zeros((len(items),), jnp.float32),
            valid=jnp.asarray([p.executable for _, p in items]))
        out = sim.evaluate(scene, grasps, gripper=gripper, backend="mujoco", target=0)
        for k, (r, pose) in enumerate(items):
            rows.append(dict(rank=r["rank"], surfaces=r["surfaces"], gripper_class=r["gripper"],
                             judgement=r["judgement"], score=r["score"], sim_gripper=name,
                             executable=bool(pose.executable), reason=pose.reason,
                             success_paper=bool(out.success_paper[k]),
                             success_strict=bool(out.success_strict[k]),
                             failure=Failure(int(out.failure[k])).name,
                             failure_paper=Failure(int(out.failure_paper[k])).name,
                             lift_height=float(out.lift_height[k]), slip=float(out.slip[k]),
                             position=list(pose.position), width=float(pose.width)))
    return sorted(rows, key=lambda r: r["rank"])


def _spearman(a, b) -> float:
    from scipy.stats import spearmanr

    if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(spearmanr(a, b).statistic)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out/seed003"))
    parser.add_argument("--sources", default="rubric,physics",
                        help="label sources, comma separated: rubric, physics")
    parser.add_argument("--labels", type=Path, default=None, help="user labels CSV")
    parser.add_argument("--cache", type=Path, default=Path("out/industrial/labels.csv"),
                        help="physics labels cache")
    parser.add_argument("--quick", action="store_true",
                        help="physics source: fewer examples per class (120/60) and 4 "
                             "perturbations (the rubric always uses every example)")
    parser.add_argument("--smoke", action="store_true",
                        help="rubric only, 12 examples per class, top grasp simulated")
    parser.add_argument("--perturbations", type=int, default=8)
    parser.add_argument("--heldout", type=float, default=0.2, help="test fraction per class")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", type=Path, default=Path("configs/planners/industrial.yaml"),
                        help="rules, training (Table 5) and task weights")
    parser.add_argument("--workers", type=int, default=min(8, os.cpu_count() or 1),
                        help="simulator processes for the physics labels")
    parser.add_argument("--no-sim", action="store_true", help="skip the valve housing rollouts")
    parser.add_argument("--rubric-networks", type=Path, default=None,
                        help="take the rubric networks (and their recorded Table 5 and "
                             "held-out figures) from this folder, e.g. jaxgrasp/data/industrial "
                             "built by `python -m jaxgrasp.data.build`, instead of training")
    parser.add_argument("--physics-networks", type=Path, default=None,
                        help="take the physics networks from this folder (written by an "
                             "earlier run's OUT/networks/physics with the same arguments) "
                             "and rebuild their held-out split instead of training")
    parser.add_argument("--physics-max-examples", type=int, default=None,
                        help="cap per class of the physics source's examples")
    args = parser.parse_args(argv)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    t0 = time.time()
    sources = ["rubric"] if args.smoke else [s.strip() for s in args.sources.split(",") if s]
    if args.labels is not None:
        sources = ["csv"]
    print(f"backend {jax.default_backend()}; sources {sources}", flush=True)
    last = [0.0]

    def progress(done, total):
        if time.time() - last[0] > 30 or done == total:
            last[0] = time.time()
            print(f"  simulated {done}/{total} ({time.time() - t0:.0f} s)", flush=True)

    trained = {}
    for source in sources:
        if source == "rubric" and args.rubric_networks is not None:
            # the same held-out split rebuilt and scored; Table 5 from the files' records
            trained[source] = train_networks(
                seed=args.seed, labels="rubric", heldout=args.heldout, config_path=args.config,
                trained={g: rbf.load_network(args.rubric_networks / f"{g}.npz")[::2]
                         for g in GRIPPERS})
            print(f"\n[rubric] networks from {args.rubric_networks} (trained by "
                  f"train_networks, same seed); held-out split rebuilt and scored", flush=True)
            continue
        trained[source] = train_networks(
            seed=args.seed, labels="rubric" if source == "csv" else source,
            quick=args.quick and source == "physics",
            num_perturbations=args.perturbations, heldout=args.heldout,
            labels_csv=args.labels, cache=args.cache if source == "physics" else None,
            workers=args.workers, config_path=args.config, progress=progress,
            max_examples=12 if args.smoke else (args.physics_max_examples
                                                 if source == "physics" else None),
            choose_spread=not args.smoke,
            trained=({g: rbf.load_network(args.physics_networks / f"{g}.npz")[::2]
                      for g in GRIPPERS}
                     if source == "physics" and args.physics_networks is not None else None))
        tr = trained[source]
        print(f"\n[{source}] {tr.num_examples} examples; labels: {tr.labels_source}",
              flush=True)
        for g in GRIPPERS:
            tr.table5[g]["train_seconds"] = tr.train_seconds[g]
            rbf.save_network(args.out / "networks" / source / f"{g}.npz", tr.networks[g],
                             gripper=g, metadata={"table5": tr.table5[g], "labels": source,
                                                  "heldout": tr.heldout[g]})
    table5, heldout, table6, sims = {}, {}, {}, {}
    yaml_obj = load_object_yaml("configs/objects/valve_housing.yaml")
    mesh_obj, mapping = _renumber(surfaces_from_mesh(examples.valve_housing_mesh()), yaml_obj)
    for source, tr in trained.items():
        table5[source], heldout[source] = tr.table5, tr.heldout
        print(f"\nTable 5 [{source}]: training of the networks (ours | paper)")
        print(f"{'network':<10} {'pool':>5} {'train set':>13} {'SSE goal':>8} {'max n.':>7} "
              f"{'neurons':>11} {'n/pool':>6} {'SSE':>7} {'refined':>7} {'goal':>5} "
              f"{'spread':>6}")
        for g, row in tr.table5.items():
            p = row["paper"]
            fmt = lambda v: "-" if v is None else str(v)
            print(f"{g:<10} {row['pool']:>5} {row['training_set_size']:>5} | "
                  f"{fmt(p['training_set_size']):>5} {row['error_goal']:>8.2f} "
                  f"{row['max_neurons']:>7} {row['neurons']:>4} | {fmt(p['neurons']):>4} "
                  f"{row['neurons'] / max(row['pool'], 1):>6.2f} {row['sse']:>7.2f} "
                  f"{row['sse_refined']:>7.2f} {str(row['goal_reached']):>5} "
                  f"{str(tr.heldout[g]['spread']):>6}")
        print(f"Held-out [{source}] (examples never seen in training)")
        for g, row in tr.heldout.items():
            print(f"{g:<10} n={row['test_examples']:>4}  exact {row['exact']:.3f}  within one "
                  f"{row['within_one_level']:.3f}  commonest class '{row['majority_label']}'"
                  f" {row['majority_baseline']:.3f} (within one {row['majority_within_one']:.3f})"
                  f"; balanced exact {row.get('balanced_exact', float('nan')):.3f} (commonest "
                  f"{row.get('balanced_majority', float('nan')):.3f})")
        if source == "physics":
            lists = {"yaml": _rank_physics(yaml_obj, tr.networks),
                     "mesh": _rank_physics(mesh_obj, tr.networks)}
        else:
            lists = {name: [dict(rank=r.rank, surfaces=r.surfaces, gripper=r.gripper,
                                 judgement=r.judgement, score=r.score,
                                 parameters=list(r.parameters),
                                 coverage=_coverage(tr.networks[r.gripper], r.parameters))
                            for r in rank_grasps(obj, tr.networks, task="none")]
                     for name, obj in (("yaml", yaml_obj), ("mesh", mesh_obj))}
        table6[source] = {}
        for name, ranked in lists.items():
            rows, summary = _compare_table6(ranked)
            table6[source][name] = dict(paper_vs_ours=rows, summary=summary, ranked=ranked)
        rows = table6[source]["yaml"]["paper_vs_ours"]
        print(f"\nTable 6 [{source}]: valve housing (paper | ours over the paper's classes, "
              "YAML; rank with every class; mesh)")
        mesh_rows = {(_canonical(r["surfaces"]), r["gripper"]): r
                     for r in table6[source]["mesh"]["paper_vs_ours"]}
        for r in rows:
            m = mesh_rows[(_canonical(r["surfaces"]), r["gripper"])]
            print(f"{r['paper_rank']:>3} {r['surfaces']:<6} {r['gripper']:<9} "
                  f"{r['paper_judgement']:<22} | {str(r['rank']):>4} {str(r['judgement']):<22}"
                  f" {str(r['rank_every_class']):>4} cover {r['coverage'] or float('nan'):.2f}"
                  f" | mesh {str(m['rank']):>4} {str(m['judgement'])}")
        for name in ("yaml", "mesh"):
            sm = table6[source][name]["summary"]
            print(f"[{source}/{name}] Kendall tau {sm['kendall_tau']:.3f} over {sm['matched']} "
                  f"grasps; paper's top four in our top five: {sm['paper_top4_in_top5']}/4 "
                  f"(every class: {sm['paper_top4_in_top5_every_class']}/4); top {sm['top']}")
        ranked = lists["yaml"]
        print("every class, YAML: " + ", ".join(
            f"{r['rank']}:{r['surfaces']} {r['gripper']} {r['judgement']}"
            for r in ranked[:8]))
        if not args.no_sim and source in ("rubric", "csv"):
            sims[source] = rows_sim = _simulate_ranked(ranked, yaml_obj,
                                                       limit=1 if args.smoke else None)
            print(f"\nSimulated valve housing grasps [{source}] (MuJoCo C, {SCENE})")
            for r in rows_sim:
                print(f"{r['rank']:>3} {r['surfaces']:<6} {r['gripper_class']:<10} "
                      f"{r['judgement']:<22} {r['sim_gripper']:<10} executable "
                      f"{str(r['executable']):<5} lifted (paper rule) "
                      f"{str(r['success_paper']):<5} strict {str(r['success_strict']):<5} "
                      f"({r['failure_paper']}/{r['failure']}, lift {r['lift_height'] * 1e3:.0f}"
                      f" mm, slip {r['slip'] * 1e3:.1f} mm)")
            done = [r for r in rows_sim if r["executable"]]
            rho = _spearman([r["score"] for r in done], [r["success_strict"] for r in done])
            print(f"top-ranked grasp lifts the part: paper rule {rows_sim[0]['success_paper']}, "
                  f"strict {rows_sim[0]['success_strict']}; Spearman(score, strict success) "
                  f"over the {len(done)} executable grasps {rho:.3f}")
    if "rubric" in trained and "physics" in trained:
        rub, phy = trained["rubric"], trained["physics"]
        corr = {}
        xs, ys, xu, yu = [], [], [], []
        for g in GRIPPERS:
            # the rubric networks' held-out examples (never trained on) that were simulated
            test, pool = rub.splits[g]
            exs = [rub.examples[g][i] for i in test]
            rates = [phy.success_rates.get((e.example_id, e.gripper), np.nan) for e in exs]
            x = np.array([e.parameters for e in exs], np.float32)
            if not len(x):
                continue
            _, level, score = rbf.predict(rub.networks[g], jnp.asarray(x))
            ok = np.isfinite(rates)
            seen = {rub.examples[g][i].object_name for i in pool}
            part_out = ok & np.array([e.object_name not in seen for e in exs])
            corr[g] = dict(n=int(ok.sum()), spearman=_spearman(np.asarray(score)[ok],
                                                               np.asarray(rates)[ok]),
                           n_parts_unseen=int(part_out.sum()),
                           spearman_parts_unseen=_spearman(np.asarray(score)[part_out],
                                                           np.asarray(rates)[part_out]))
            xs += list(np.asarray(score)[ok])
            ys += list(np.asarray(rates)[ok])
            xu += list(np.asarray(score)[part_out])
            yu += list(np.asarray(rates)[part_out])
        corr["all"] = dict(n=len(xs), spearman=_spearman(xs, ys), n_parts_unseen=len(xu),
                           spearman_parts_unseen=_spearman(xu, yu))
        sims["heldout_rank_correlation"] = corr
        print("\nRubric networks' judgement vs measured success rate on the rubric networks' "
              "held-out examples that were simulated (Spearman): " + ", ".join(
                  f"{g} {v['spearman']:.3f} (n={v['n']}; parts never trained on "
                  f"{v['spearman_parts_unseen']:.3f}, n={v['n_parts_unseen']})"
                  for g, v in corr.items()))
    common = dict(backend=jax.default_backend(), quick=args.quick, smoke=args.smoke,
                  seconds=time.time() - t0, sources=sources)
    _write_json(args.out / "table5.json", dict(table5=table5, **common))
    _write_json(args.out / "heldout.json", dict(heldout=heldout, **common))
    _write_json(args.out / "table6.json", dict(table6=table6, mesh_to_yaml={
        str(k): v for k, v in mapping.items()}, **common))
    _write_json(args.out / "sim.json", dict(sim=sims, scene=SCENE, **common))
    print(f"\nwrote {args.out}/table5.json, heldout.json, table6.json, sim.json "
          f"({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
