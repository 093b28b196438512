"""Builds the package data: default template libraries and industrial RBF networks.

    python -m jaxgrasp.data.build [--out jaxgrasp/data] [--seed 0] [--workers 2] [--small]

Deterministic: every random choice comes from ``--seed`` (the teacher's scene keys, the
examples' subsampling, the labels' perturbations and the training keys), files are written
atomically by ``template_library.save_library`` and ``rbf.save_network`` whose archives have
fixed timestamps (:func:`jaxgrasp.io.npz_bytes`), and no timing enters a file; running it
twice on the same machine and software gives byte-identical files (other CPUs or library
versions may differ in the last float bits). ``manifest.json`` lists every file with its
size and SHA-256 and says how it was made. ``--small`` builds a reduced version (one
demonstration per gripper, a dozen examples per network) for the determinism test.

Why here and not in ``experiments/``: the build is part of the package (its output ships in
``jaxgrasp/data`` and a test rebuilds a small version), while the teacher and the training
it runs live in :mod:`jaxgrasp.compose` because they need the simulator, which planners must
not import. Times are printed, not written.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path

from jaxgrasp.data import DATA_DIR, MANIFEST, NETWORK_CLASSES, TEMPLATE_GRIPPERS

__all__ = ["FORMAT_VERSION", "build", "main"]

FORMAT_VERSION = 1
SMALL_TEMPLATES = {"pr2": {"box": 1}, "barrett": {"box": 1}}
SMALL_EXAMPLES = 12
SMALL_PERTURBATIONS = 2
LABELS_NOTE = ("Issue 14 will replace these simulation labels by an expert rubric; until "
               "then the networks are the ones the current code trains.")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def build(*, out: str | os.PathLike = DATA_DIR, seed: int = 0, small: bool = False,
          workers: int = 1, log=print) -> dict:
    """Builds every data file under ``out``; returns the manifest (also written there).

    Args:
      out: destination folder (``templates/`` and ``industrial/`` under it).
      seed: the one seed of the build.
      small: a reduced build (tests).
      workers: simulator processes for the network labels (results do not depend on it).
      log: a callable for progress lines (``print`` by default; the caller routes it).
    Returns:
      The manifest mapping.
    """
    from jaxgrasp.compose.demos import BARRETT_TRAINING, PR2_TRAINING, make_library
    from jaxgrasp.compose.networks import train_networks
    from jaxgrasp.grippers import barrett_hand, pr2_gripper
    from jaxgrasp.io import atomic_write_text
    from jaxgrasp.planners.industrial import rbf
    from jaxgrasp.planners.templates import library as tl

    out = Path(out)
    files: dict[str, dict] = {}
    grippers = {"pr2": (pr2_gripper(), PR2_TRAINING), "barrett": (barrett_hand(),
                                                                  BARRETT_TRAINING)}
    for name in TEMPLATE_GRIPPERS:
        gripper, training = grippers[name]
        if small:
            training = SMALL_TEMPLATES[name]
        t0 = time.perf_counter()
        attempts: list = []
        library = make_library(gripper, training, seed=seed, log=attempts)
        rel = f"templates/{name}.npz"
        tl.save_library(library, out / rel)
        log(f"templates/{name}: {library.num_entries} demonstrations "
            f"({time.perf_counter() - t0:.1f} s)")
        files[rel] = dict(
            kind="template_library", gripper=name, format=tl.FORMAT_NAME,
            format_version=tl.FORMAT_VERSION, num_entries=library.num_entries,
            entries=list(library.names), training_families=dict(training),
            made_by=("jaxgrasp.compose.demos.make_library: the scripted teacher's proposals "
                     "simulated on MuJoCo C, the preferred successful one kept per object"),
        )
    t0 = time.perf_counter()
    trained = train_networks(
        seed=seed, num_perturbations=SMALL_PERTURBATIONS if small else 8,
        max_examples=SMALL_EXAMPLES if small else None, workers=workers,
        progress=lambda done, total: (done == total or done % 100 == 0)
        and log(f"  labels: simulated {done}/{total} ({time.perf_counter() - t0:.0f} s)"))
    for name in NETWORK_CLASSES:
        rel = f"industrial/{name}.npz"
        metadata = {"built_by": "python -m jaxgrasp.data.build", "seed": seed, "small": small,
                    "labels": trained.labels_source, "labels_note": LABELS_NOTE,
                    "table5": trained.table5[name], "heldout": trained.heldout[name]}
        rbf.save_network(out / rel, trained.networks[name], gripper=name, metadata=metadata)
        files[rel] = dict(kind="rbf_network", gripper_class=name,
                          format_version=rbf.FORMAT_VERSION,
                          neurons=trained.table5[name]["neurons"],
                          training_set_size=trained.table5[name]["training_set_size"],
                          heldout_exact=trained.heldout[name]["exact"],
                          made_by=("jaxgrasp.compose.networks.train_networks: "
                                   + trained.labels_source + "; " + LABELS_NOTE))
    log(f"industrial networks: {trained.num_examples} labelled examples "
        f"({time.perf_counter() - t0:.1f} s)")
    for rel, entry in files.items():
        path = out / rel
        entry["bytes"] = path.stat().st_size
        entry["sha256"] = _sha256(path)
    manifest = {"format": "jaxgrasp.package_data", "format_version": FORMAT_VERSION,
                "command": "python -m jaxgrasp.data.build" + (" --small" if small else ""),
                "seed": seed, "small": small, "files": files}
    atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def main(*, argv: list[str] | None = None) -> int:
    """The command line of the build (see the module docstring); returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m jaxgrasp.data.build",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DATA_DIR, help="destination folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--small", action="store_true", help="reduced build (tests)")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                        help="simulator processes for the labels")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    manifest = build(out=args.out, seed=args.seed, small=args.small, workers=args.workers,
                     log=lambda line: print(line, file=sys.stderr, flush=True))
    total = sum(f["bytes"] for f in manifest["files"].values())
    print(json.dumps({"out": str(args.out), "bytes": total, "seconds": round(
        time.perf_counter() - t0, 1), "files": {k: v["bytes"] for k, v in
                                               manifest["files"].items()}}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
