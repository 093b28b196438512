"""Scripted teacher for seed 004: template libraries of demonstrations that succeed in the
simulator (the teacher itself is :mod:`jaxgrasp.compose.demos`).

Paper counts: 15 demonstrations on 7 training objects for the parallel jaw, 6 on 4 for the
3-finger hand. Libraries go to ``out/templates/<gripper>.npz`` with a JSON log next to them
(the seed 004 experiments read them from there). The libraries shipped with the package
(``jaxgrasp/data/templates``, loaded by default) are built by the same teacher with
``python -m jaxgrasp.data.build``.

Usage:  python experiments/make_demos.py [--out out/templates] [--seed 0] [--gripper both]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

# render_depth is re-exported for the seed 004 scripts that import it from here.
from jaxgrasp.compose.demos import (  # noqa: F401
    BARRETT_TRAINING,
    PR2_TRAINING,
    make_library,
    render_depth,
)
from jaxgrasp.grippers import barrett_hand, pr2_gripper
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.runtime import enable_compilation_cache


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="out/templates", help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--gripper", choices=["pr2", "barrett", "both"], default="both")
    args = parser.parse_args(argv)
    enable_compilation_cache()  # JAX's persistent cache (JAXGRASP_NO_COMPILE_CACHE=1: off)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    if args.gripper in ("pr2", "both"):
        jobs.append((pr2_gripper(), PR2_TRAINING))
    if args.gripper in ("barrett", "both"):
        jobs.append((barrett_hand(), BARRETT_TRAINING))
    for gripper, training in jobs:
        t0 = time.perf_counter()
        log: list = []
        library = make_library(gripper, training, seed=args.seed, log=log)
        path = tl.save_library(library, out / f"{gripper.name}.npz")
        summary = {
            "format_version": 1,
            "gripper": gripper.name, "library": str(path), "num_entries": library.num_entries,
            "families": list(training), "seconds": round(time.perf_counter() - t0, 1),
            "proposal_success_rate": float(np.mean([np.mean(e["success"]) for e in log])),
            "log": log,
        }
        atomic_write_text(out / f"{gripper.name}_demos.json", json.dumps(summary, indent=1))
        print(json.dumps({k: v for k, v in summary.items() if k != "log"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
