"""Seed 003 experiment: the rubric networks judged on parts that are in no training family.

    python experiments/seed003_heldout_parts.py --seed 1 --variants base,coverage \
        [--grippers two_jaw,magnetic,vacuum] [--out OUT_DIR] [--smoke]

Why: a change of the example families (issue 14, item 2) must be validated on held-out
*parts*, not on the held-out examples of the same parts' grid, and never on the valve
housing (Table 6's part). This script builds a validation set of parts from the same
constructors (:mod:`jaxgrasp.compose.labels`) at factor values that no family grid uses
(in between the grid's levels, and outside them where the paper's section 6.1 range allows:
D from 10 to 40 mm, d from 8 to 30 mm, h from 10 to 80 mm), labels every potential grasp
with the expert rubric, and reports each class's exact and within-one accuracy of networks
trained on

* ``base``: the families without the stepped blocks' small-face boss (0.3, 0.6 of the
  length; p2 >= 0.33 in every magnetic/vacuum example),
* ``coverage``: the families as packaged (the boss grid with 0.85, p2 down to 0.09),

both with the same seed and training procedure (``networks.train_networks``). It also
reports the subset of validation grasps with p2 < 0.33 (the range the base families leave
empty). The validation parts were fixed before any run; the seed should be a dev seed (not
Table 5's 0).
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from jaxgrasp.compose import labels, networks
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners.industrial import rbf
from jaxgrasp.planners.industrial.features import parameters_of
from jaxgrasp.planners.industrial.rubric import rubric_levels
from jaxgrasp.planners.industrial.rules import potential_grasps

FORMAT_VERSION = 1
VARIANTS = {"base": (0.3, 0.6), "coverage": labels.STEPPED_BOSSES}


def validation_parts() -> list[labels.ExampleObject]:
    """Parts at factor values of no training grid (fixed before the runs)."""
    out = []
    for D, dr, h, axis, cog in itertools.product((0.01, 0.03), (0.8, 0.6), (0.01, 0.05),
                                                 ("vertical", "horizontal"), (0.0, 0.25)):
        out.append(labels.hollow_cylinder_object(
            D, dr * D, h, axis=axis, cog_shift=cog, assembly_shift=0.25,
            name=f"v_hcyl_D{D * 1e3:.0f}_d{dr}_h{h * 1e3:.0f}_{axis[0]}_g{cog}"))
    for sx, sy, sz, cog, prot in itertools.product((0.045, 0.075), (0.035,), (0.04, 0.012),
                                                   (0.0, 0.25), (False, True)):
        out.append(labels.box_object(sx, sy, sz, cog_shift=cog, assembly_shift=0.25,
                                     protrusions=prot, roughness=0.6,
                                     name=f"v_box_{sx * 1e3:.0f}x{sz * 1e3:.0f}_g{cog}_p{prot}"))
    for flats, length, axis in itertools.product((0.03,), (0.04, 0.012),
                                                 ("vertical", "horizontal")):
        out.append(labels.hex_prism_object(flats, length, axis=axis, cog_shift=0.1,
                                           name=f"v_hex_{length * 1e3:.0f}_{axis[0]}"))
    for sx, sy, sz, hole, cog in itertools.product((0.06,), (0.045,), (0.035,), (0.45, 0.8),
                                                   (0.0, 0.25)):
        d = hole * min(sx, sy)
        out.append(labels.bored_block_object(sx, sy, sz, d, cog_shift=cog, assembly_shift=0.25,
                                             name=f"v_bblock_h{hole}_g{cog}"))
    for D, wr, h in itertools.product((0.03,), (0.5, 0.75), (0.04,)):
        out.append(labels.flatted_shaft_object(D, wr * D, h, cog_shift=0.25,
                                               name=f"v_fshaft_w{wr}"))
    for sx, sy, boss, profile, cog, asm, (h1, h2) in itertools.product(
            (0.06,), (0.035,), (0.45, 0.75, 0.92), ("L", "T"), (0.0, 0.15), ("base", "boss"),
            ((0.02, 0.02), (0.015, 0.04))):
        out.append(labels.stepped_block_object(
            sx, sy, h1, h2, boss, profile=profile, cog_shift=cog, assembly=asm,
            name=f"v_step_{profile}_b{boss}_g{cog}_a{asm}_h{h1 * 1e3:.0f}-{h2 * 1e3:.0f}"))
    return out


def validation_examples() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{class: (p1..p12 [N, 12], rubric level [N])}`` of every grasp of the parts."""
    per: dict[str, list] = {}
    for obj in validation_parts():
        grasps = potential_grasps(obj.description)
        if not grasps:
            continue
        params = parameters_of(obj.description, grasps)
        for g, p in zip(grasps, params):
            per.setdefault(g.gripper, []).append(np.asarray(p, np.float64))
    out = {}
    for g, rows in per.items():
        x = np.array(rows)
        out[g] = (x.astype(np.float32), rubric_levels(x, g))
    return out


def score(params, x, y) -> dict:
    """Exact / within-one accuracy, overall and on p2 < 0.33."""
    _, pred, _ = rbf.predict(params, x)
    pred = np.asarray(pred)
    small = x[:, 1] < 0.33
    res = dict(n=int(len(y)), exact=float(np.mean(pred == y)),
               within_one=float(np.mean(np.abs(pred - y) <= 1)), n_small_p2=int(small.sum()))
    if small.any():
        res["exact_small_p2"] = float(np.mean(pred[small] == y[small]))
        res["within_one_small_p2"] = float(np.mean(np.abs(pred[small] - y[small]) <= 1))
    return res


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=1, help="a dev seed (Table 5 uses 0)")
    parser.add_argument("--variants", default="base,coverage")
    parser.add_argument("--grippers", default=",".join(networks.GRIPPERS))
    parser.add_argument("--config", type=Path, default=networks.DEFAULT_CONFIG)
    parser.add_argument("--out", type=Path, default=Path("out/seed003_heldout_parts"))
    parser.add_argument("--smoke", action="store_true",
                        help="the coverage variant's two-jaw network on 40 examples, no "
                             "spread selection (end to end only; the numbers mean nothing)")
    args = parser.parse_args(argv)
    grippers = ("two_jaw",) if args.smoke else tuple(args.grippers.split(","))
    unknown = sorted(set(grippers) - set(networks.GRIPPERS))
    if unknown:
        parser.error(f"--grippers: unknown classes {unknown}; known: {networks.GRIPPERS}")
    variants = ("coverage",) if args.smoke else tuple(args.variants.split(","))
    if set(variants) - set(VARIANTS):
        parser.error(f"--variants: unknown {sorted(set(variants) - set(VARIANTS))}; known: "
                     f"{sorted(VARIANTS)}")
    val = validation_examples()
    for g in grippers:
        if g in val:
            x, y = val[g]
            print(f"validation {g}: {len(y)} grasps, {int((x[:, 1] < 0.33).sum())} with p2 "
                  f"< 0.33, levels {np.bincount(y, minlength=9).tolist()}", flush=True)
    report = {"format_version": FORMAT_VERSION, "seed": args.seed, "variants": {}}
    original = labels.example_objects
    for variant in variants:
        bosses = VARIANTS[variant]
        t0 = time.perf_counter()

        def objects(*, _b=bosses, **kw):
            return original(stepped_bosses=_b, **kw)

        networks.examples.example_objects = objects
        try:
            trained = networks.train_networks(
                seed=args.seed, labels="rubric", config_path=args.config, grippers=grippers,
                quick=args.smoke, max_examples=40 if args.smoke else None,
                choose_spread=not args.smoke)
        finally:
            networks.examples.example_objects = original
        rows = {}
        for g in grippers:
            h = trained.heldout[g]
            rows[g] = dict(heldout_examples_exact=h["exact"], spread=h["spread"],
                           neurons=trained.table5[g]["neurons"],
                           goal_reached=trained.table5[g]["goal_reached"])
            if g in val:
                rows[g]["validation_parts"] = score(trained.networks[g], *val[g])
            v = rows[g].get("validation_parts", {})
            print(f"{variant:<9} {g:<10} held-out examples exact {h['exact']:.3f} | "
                  f"validation parts exact {v.get('exact', float('nan')):.3f} within one "
                  f"{v.get('within_one', float('nan')):.3f} | p2 < 0.33 (n "
                  f"{v.get('n_small_p2', 0)}) exact {v.get('exact_small_p2', float('nan')):.3f}"
                  f" within one {v.get('within_one_small_p2', float('nan')):.3f}", flush=True)
        report["variants"][variant] = dict(bosses=list(bosses), classes=rows,
                                           seconds=time.perf_counter() - t0)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "heldout_parts.json", json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
