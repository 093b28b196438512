"""Seed 003 experiment: stepped blocks with a boss of 0.85 of the length added (p2 coverage).

    python experiments/seed003_p2_coverage.py [--out OUT_DIR] [--config ...industrial.yaml]

Why: p2 (area / the largest candidate's) is defined on (0, 1], but every family example has
p2 >= 0.33 (the stepped blocks' bosses are 0.3 and 0.6 of the length), so the networks
extrapolate on smaller faces (section 6.1: families chosen "in function of the range of
situations to be covered"; section 7: examples "equally distributed" in the domain). A boss
of 0.85 gives lower faces of 0.075 (T) and 0.15 (L) of the length: p2 down to 0.09. The
grid (sizes, profiles, shifts, heights) is the stepped block family's own; only the boss
fraction is new. It was written down (README, seed 003) before it was run.

Trains the five rubric networks (seed 0, as ``python -m jaxgrasp.data.build``) on the
families plus these 64 objects, writes them to OUT_DIR/<class>.npz and prints the held-out
figures. The packaged networks are not changed (the physics run was not repeated with it).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

from jaxgrasp.compose import labels, networks
from jaxgrasp.planners.industrial import rbf

BOSS = 0.85


def with_small_faces(original):
    """``example_objects`` plus the stepped blocks with a boss of ``BOSS``."""

    def objects(**kw):
        out = original(**kw)
        if "stepped_block" not in kw.get("families", labels.EXTRA_FAMILIES):
            return out
        for sx, sy, profile, cog, asm in itertools.product(
                (0.04, 0.08), (0.02, 0.05), ("L", "T"), (0.0, 0.25), ("base", "boss")):
            for h1, h2 in ((0.01, 0.03), (0.03, 0.01)):
                name = (f"step_{profile}_{sx * 1e3:.0f}x{sy * 1e3:.0f}_h{h1 * 1e3:.0f}-"
                        f"{h2 * 1e3:.0f}_b{BOSS}_g{cog}_a{asm}")
                out.append(labels.stepped_block_object(sx, sy, h1, h2, BOSS, profile=profile,
                                                       cog_shift=cog, assembly=asm,
                                                       name=name))
        return out

    return objects


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out/seed003_p2_coverage"))
    parser.add_argument("--config", type=Path, default=networks.DEFAULT_CONFIG)
    parser.add_argument("--smoke", action="store_true",
                        help="the two-jaw network on a quick subsample of 40 examples")
    args = parser.parse_args(argv)
    networks.examples.example_objects = with_small_faces(labels.example_objects)
    grippers = ("two_jaw",) if args.smoke else networks.GRIPPERS
    trained = networks.train_networks(
        seed=0, labels="rubric", config_path=args.config, grippers=grippers,
        quick=args.smoke, max_examples=40 if args.smoke else None)
    for g in grippers:
        rbf.save_network(args.out / f"{g}.npz", trained.networks[g], gripper=g,
                         metadata={"table5": trained.table5[g], "heldout": trained.heldout[g],
                                   "families": f"section 6.1 + ours + stepped boss {BOSS}"})
        t, h = trained.table5[g], trained.heldout[g]
        print(f"{g:<10} pool {t['pool']} train set {t['training_set_size']} neurons "
              f"{t['neurons']} SSE {t['sse']:.2f} goal {t['goal_reached']} exact "
              f"{h['exact']:.3f} within one {h['within_one_level']:.3f} spread {h['spread']}",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
