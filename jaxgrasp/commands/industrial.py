"""``jaxgrasp industrial``: the ranked grasps of an industrial part (seed 003).

    jaxgrasp industrial --object configs/objects/valve_housing.yaml [--task high_precision]

Reads the object's surfaces (YAML, or ``--mesh FILE`` for automatic extraction from a mesh
that trimesh can load), finds the potential grasps of every gripper class, judges them with
the RBF networks in ``--networks`` (default ``out/industrial/networks``, written by
``experiments/seed003_case_study.py``, or trained on the spot from ``--labels CSV``) and
prints the ranked list.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_NETWORKS = Path("out/industrial/networks")


def register(subparsers) -> None:
    """Adds the ``industrial`` sub-command."""
    p = subparsers.add_parser("industrial", help="rank industrial grasps (seed 003)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--object", type=Path, help="object description YAML")
    src.add_argument("--mesh", type=Path, help="mesh file (surfaces extracted automatically)")
    p.add_argument("--task", default="none", help="post-processing task: none, high_precision")
    p.add_argument("--networks", type=Path, default=DEFAULT_NETWORKS,
                   help="folder of <gripper>.npz networks")
    p.add_argument("--labels", type=Path, default=None,
                   help="train the networks from this labels CSV (example_id,gripper,label)")
    p.add_argument("--seed", type=int, default=0, help="training key when --labels is given")
    p.add_argument("--top", type=int, default=0, help="print only the first N grasps")
    p.set_defaults(func=run)


def _load_networks(folder: Path) -> dict:
    from jaxgrasp.planners.industrial.rbf import load_network

    nets = {}
    for path in sorted(folder.glob("*.npz")):
        params, gripper, _ = load_network(path)
        nets[gripper] = params
    return nets


def _train_from_csv(path: Path, seed: int) -> dict:
    import jax
    import numpy as np

    from jaxgrasp.planners.industrial.examples import (
        build_examples,
        example_objects,
        load_labels_csv,
    )
    from jaxgrasp.planners.industrial.rbf import TrainConfig, train_network

    labels = load_labels_csv(path)
    examples = [e for e in build_examples(example_objects())
                if (e.example_id, e.gripper) in labels]
    nets = {}
    key = jax.random.key(seed)
    for gripper in sorted({e.gripper for e in examples}):
        exs = [e for e in examples if e.gripper == gripper]
        if len(exs) < 2:
            continue
        x = np.array([e.parameters for e in exs], np.float32)
        y = np.array([labels[(e.example_id, e.gripper)] for e in exs])
        key, sub = jax.random.split(key)
        nets[gripper], _ = train_network(sub, x, y, config=TrainConfig(
            max_neurons=min(250, len(exs))))
    if not nets:
        raise ValueError(f"labels: {str(path)!r} matches no built-in example")
    return nets


def run(args) -> int:
    """Prints the ranked list; returns the exit code."""
    from jaxgrasp.planners.industrial.planner import TASK_WEIGHTS, rank_grasps
    from jaxgrasp.planners.industrial.surfaces import load_object_yaml, surfaces_from_mesh

    if args.task not in TASK_WEIGHTS:
        raise ValueError(f"--task: unknown task {args.task!r}; known: {sorted(TASK_WEIGHTS)}")
    if args.object is not None:
        obj = load_object_yaml(args.object)
    else:
        import trimesh

        if not args.mesh.exists():
            raise FileNotFoundError(f"--mesh: no such file {str(args.mesh)!r}")
        obj = surfaces_from_mesh(trimesh.load_mesh(args.mesh), name=args.mesh.stem,
                                 surface_defaults={"ferromagnetic": True})
    if args.labels is not None:
        nets = _train_from_csv(args.labels, args.seed)
    else:
        if not args.networks.is_dir() or not any(args.networks.glob("*.npz")):
            raise FileNotFoundError(
                f"--networks: no networks in {str(args.networks)!r}; run "
                "`python experiments/seed003_case_study.py` first or pass --labels CSV")
        nets = _load_networks(args.networks)
    ranked = rank_grasps(obj, nets, task=args.task)
    total = len(ranked)
    if args.top > 0:
        ranked = ranked[: args.top]
    print(f"object {obj.name}: {total} grasps, task {args.task}, networks "
          f"{', '.join(sorted(nets))}")
    print(f"{'rank':>4}  {'surfaces':<10} {'gripper':<11} {'judgement':<22} {'score':>6} "
          f"{'weighted':>8}")
    for r in ranked:
        print(f"{r.rank:>4}  {r.surfaces:<10} {r.gripper:<11} {r.judgement:<22} "
              f"{r.score:6.3f} {r.weighted_score:8.3f}")
    return 0
