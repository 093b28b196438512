"""``jaxgrasp batch``: run (or resume) a batch spec, or summarise a run folder.

    jaxgrasp batch configs/batch/seed002_table1.yaml [--out out/batch] [--ray]
        [--ray-address auto] [--ray-workers N] [--devices N] [--max-chunks N]
    jaxgrasp batch --summary out/batch/seed002_table1-0123456789ab [--no-plots]

The spec is validated before any work (an unknown planner, family or gripper is an error
naming the field). Results: one Parquet file per chunk under ``OUT/NAME-HASH12/chunks``; a
rerun of the same spec resumes (finished chunks are kept, a corrupt one is recomputed).
After a complete run the summary (DuckDB; success by planner x object family x gripper
with Wilson intervals under both success rules; plots) is written to ``RUN/summary`` and
printed. ``--ray`` runs one chunk a Ray task: a local cluster by default, an existing one
with ``--ray-address auto`` (or ``ray://HEAD:10001``).
"""

from __future__ import annotations

import argparse
import json

__all__ = ["register", "run"]


def _print_summary(summary: dict) -> None:
    from jaxgrasp.compose.batch.summary import _markdown

    print(_markdown(summary), end="")


def run(args: argparse.Namespace) -> int:
    """Runs the sub-command."""
    if args.summary is not None:
        from jaxgrasp.compose.batch.summary import write_summary

        summary = write_summary(args.summary, plots=not args.no_plots)
        _print_summary(summary)
        print(f"summary written to {args.summary}/summary/")
        return 0
    if args.spec is None:
        raise ValueError("SPEC: give a batch spec YAML (or --summary RUN)")
    from jaxgrasp.compose.batch.runner import run_batch
    from jaxgrasp.compose.batch.spec import load_spec
    from jaxgrasp.compose.batch.summary import write_summary

    spec = load_spec(args.spec)
    result = run_batch(spec, root=args.out, executor="ray" if args.ray else "local",
                       max_chunks=args.max_chunks, devices=args.devices,
                       ray_address=args.ray_address, ray_workers=args.ray_workers)
    print(json.dumps({"run": str(result.run_dir), "computed": len(result.computed),
                      "reused": len(result.reused), "recomputed": len(result.recomputed),
                      "pending": len(result.pending), "scenes": result.scenes,
                      "wall_s": round(result.wall_s, 2),
                      "scenes_per_s": round(result.scenes_per_s, 3)
                      if result.scenes else None}))
    if result.complete:
        summary = write_summary(result.run_dir, plots=not args.no_plots)
        _print_summary(summary)
    else:
        print(f"{len(result.pending)} chunks pending: run the same command again to resume")
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def register(subparsers) -> None:
    """Adds ``batch`` to the CLI (no JAX, Ray or pyarrow import here)."""
    p = subparsers.add_parser("batch", help="batch evaluation of planners on generated scenes",
                              description=__doc__.splitlines()[0])
    p.add_argument("spec", nargs="?", default=None, help="batch spec YAML (configs/batch/)")
    p.add_argument("--summary", metavar="RUN", default=None,
                   help="summarise a run folder instead of running")
    p.add_argument("--out", default="out/batch", help="folder of run folders")
    p.add_argument("--ray", action="store_true", help="one chunk a Ray task")
    p.add_argument("--ray-address", default=None,
                   help="existing Ray cluster (auto, ray://HEAD:10001); default: local cluster")
    p.add_argument("--ray-workers", type=_positive, default=None,
                   help="CPUs of the local Ray cluster (default: all cores)")
    p.add_argument("--devices", type=_positive, default=None,
                   help="local JAX devices a chunk is sharded over (default: all)")
    p.add_argument("--max-chunks", type=int, default=None,
                   help="compute at most N missing chunks, then stop (resume later)")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots in the summary")
    p.set_defaults(func=run)
