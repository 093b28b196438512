"""Does the hull-facet cap change the template planner's chosen grasps? (issue 13, item 4)

For single-object scenes of the seed 004 test families (``seed004_table1.ROW_A_FAMILIES``
and ``HARD_FAMILIES``, one random stable pose each, rendered as the
Table 1 script renders them), plans with the packaged PR2 library twice: with the config's
cap (``max_facets``, 16 hull facets facing the camera per object, largest first) and
uncapped (``max_facets`` = 1024, more than any 256-point hull has facing the camera), and
compares the top grasp (library entry, position within 1 mm, orientation within 1 degree)
and how many of the top 16 are the same. Writes a JSON table.

    python experiments/templates_facet_cap.py [--out out/seed004/facet_cap.json]
    python experiments/templates_facet_cap.py --smoke      # two families
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import jax
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from make_demos import render_depth  # noqa: E402
from seed004_table1 import HARD_FAMILIES, ROW_A_FAMILIES  # noqa: E402

from jaxgrasp import io  # noqa: E402
from jaxgrasp.grippers import pr2_gripper  # noqa: E402
from jaxgrasp.planners import templates as tp  # noqa: E402
from jaxgrasp.scene.sampler import sample_scene  # noqa: E402

FORMAT_VERSION = 1
UNCAPPED = 1024


def _top(result, k):
    valid = np.asarray(result.grasps.valid)
    n = min(k, int(valid.sum()))
    return (np.asarray(result.info["entry"])[:n], np.asarray(result.grasps.position)[:n],
            np.asarray(result.grasps.quaternion)[:n])


def _same(a, b, i, j) -> bool:
    angle = 2 * np.arccos(np.clip(abs(float(np.dot(a[2][i], b[2][j]))), 0, 1))
    return (a[0][i] == b[0][j] and np.linalg.norm(a[1][i] - b[1][j]) < 1e-3
            and np.degrees(angle) < 1.0)


def compare(family: str, seed: int, gripper, configs) -> dict:
    scene = sample_scene(jax.random.key(seed), layout="single", families=[family])
    batch = render_depth(scene)
    key = jax.random.key(seed)
    capped, uncapped = (tp.plan_from_depth(batch, gripper=gripper, key=key, config=c)
                        for c in configs)
    a, b = _top(capped, 16), _top(uncapped, 16)
    shared = sum(any(_same(a, b, i, j) for j in range(len(b[0]))) for i in range(len(a[0])))
    return {"family": family, "seed": seed,
            "candidates_capped": int(capped.info["num_candidates"]),
            "candidates_uncapped": int(uncapped.info["num_candidates"]),
            "valid_capped": len(a[0]), "valid_uncapped": len(b[0]),
            "top_same": bool(len(a[0]) == len(b[0]) == 0
                             or (len(a[0]) and len(b[0]) and _same(a, b, 0, 0))),
            "top16_shared": int(shared)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/seed004/facet_cap.json")
    parser.add_argument("--smoke", action="store_true", help="two families")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    gripper = pr2_gripper()
    base = tp.TemplateConfig().for_gripper(gripper)
    configs = (base, dataclasses.replace(base, max_facets=UNCAPPED))
    everything = list(ROW_A_FAMILIES) + list(HARD_FAMILIES)  # seed 004's test sets
    families = everything[:2] if args.smoke else everything
    rows = []
    for i, family in enumerate(families):
        rows.append(compare(family, args.seed + i, gripper, configs))
        r = rows[-1]
        print(f"{family:14s} candidates {r['candidates_capped']:4d} / "
              f"{r['candidates_uncapped']:4d}  top grasp same: {r['top_same']!s:5s}  "
              f"top-16 shared {r['top16_shared']:2d} of {r['valid_capped']}", flush=True)
    same = sum(r["top_same"] for r in rows)
    print(f"top grasp unchanged by the cap in {same} of {len(rows)} scenes")
    io.atomic_write_text(args.out, json.dumps(
        {"format": "jaxgrasp.templates_facet_cap", "format_version": FORMAT_VERSION,
         "max_facets": base.max_facets, "uncapped": UNCAPPED, "rows": rows,
         "top_same": same, "scenes": len(rows)}, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
