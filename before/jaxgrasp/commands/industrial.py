"""``jaxgrasp industrial``: the ranked grasps of an industrial part (seed 003), with poses.

    jaxgrasp industrial --object configs/objects/valve_housing.yaml [--task high_precision]
        [--networks DIR] [--out out/industrial]

Reads the object's surfaces (YAML, or ``--mesh FILE`` for automatic extraction from a mesh
that trimesh can load), finds the potential grasps of every gripper class, judges them with
the RBF networks (default: those packaged in ``jaxgrasp/data/industrial``, built by
``python -m jaxgrasp.data.build``; ``--networks DIR`` for others, e.g. the output of
``experiments/seed003_case_study.py``; or trained on the spot from ``--labels CSV``) and
prints the ranked list with each grasp's executable hand pose (object frame; see
``jaxgrasp.planners.industrial.poses``), planned through the planner protocol
(``make_industrial``: the host-side ``prepare``, then ``protocol.batched``). The poses go
to ``OUT/grasps_<class>.json`` (one
file per gripper class and simulator gripper, in the format of ``jaxgrasp plan``; a grasp
the gripper cannot perform is written with ``valid: false``), which ``jaxgrasp evaluate
--gripper NAME`` reads.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(subparsers) -> None:
    """Adds the ``industrial`` sub-command."""
    p = subparsers.add_parser("industrial", help="rank industrial grasps (seed 003)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--object", type=Path, help="object description YAML")
    src.add_argument("--mesh", type=Path, help="mesh file (surfaces extracted automatically)")
    p.add_argument("--task", default="none", help="post-processing task: none, high_precision")
    p.add_argument("--networks", type=Path, default=None,
                   help="folder of <gripper>.npz networks (default: the packaged ones)")
    p.add_argument("--labels", type=Path, default=None,
                   help="train the networks from this labels CSV (example_id,gripper,label)")
    p.add_argument("--seed", type=int, default=0, help="training key when --labels is given")
    p.add_argument("--top", type=int, default=0, help="print only the first N grasps")
    p.add_argument("--out", type=Path, default=Path("out/industrial"),
                   help="folder for the grasps_<class>.json files")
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

    from jaxgrasp.compose.labels import (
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
    from jaxgrasp.planners.industrial import TASK_WEIGHTS, rank_grasps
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
        source = f"trained from {args.labels}"
    else:
        from jaxgrasp.data import networks_dir

        folder = networks_dir() if args.networks is None else args.networks
        if not folder.is_dir() or not any(folder.glob("*.npz")):
            raise FileNotFoundError(
                f"--networks: no networks in {str(folder)!r}; run "
                "`python experiments/seed003_case_study.py` (or `python -m "
                "jaxgrasp.data.build`) first or pass --labels CSV")
        nets = _load_networks(folder)
        source = "packaged" if args.networks is None else str(folder)
    ranked = rank_grasps(obj, nets, task=args.task)
    written = _write_grasps(args.out, ranked, obj, task=args.task, source=source)
    total = len(ranked)
    shown = ranked[: args.top] if args.top > 0 else ranked
    print(f"object {obj.name}: {total} grasps, task {args.task}, networks "
          f"{', '.join(sorted(nets))} ({source}); poses in the object frame (mm), "
          "quaternion wxyz")
    print(f"{'rank':>4}  {'surfaces':<10} {'class':<11} {'judgement':<22} {'score':>6} "
          f"{'weighted':>8}  {'gripper':<10} {'position_mm':<24} {'quaternion_wxyz':<30} "
          f"{'width_mm':>8}  executable")
    for r in shown:
        pose = r.pose
        quat = _quaternion(pose.rotation)
        pos = "[" + ", ".join(f"{1e3 * v:.1f}" for v in pose.position) + "]"
        q = "[" + ", ".join(f"{v:.3f}" for v in quat) + "]"
        ok = "yes" if pose.executable else f"no: {pose.reason}"
        print(f"{r.rank:>4}  {r.surfaces:<10} {r.gripper:<11} {r.judgement:<22} "
              f"{r.score:6.3f} {r.weighted_score:8.3f}  {pose.gripper:<10} {pos:<24} "
              f"{q:<30} {1e3 * pose.width:8.1f}  {ok}")
    for path, n, n_ok in written:
        print(f"wrote {path} ({n} grasps, {n_ok} executable)")
    return 0


def _quaternion(rotation) -> list[float]:
    """(w, x, y, z) of a 3x3 rotation (jaxgrasp.geometry.matrix_to_quat)."""
    import jax.numpy as jnp
    import numpy as np

    from jaxgrasp.geometry import matrix_to_quat

    return np.asarray(matrix_to_quat(jnp.asarray(rotation, jnp.float32))).tolist()


def _write_grasps(out: Path, ranked, obj, *, task: str, source: str):
    """One grasps.json per (class, simulator gripper); returns [(path, grasps, executable)]."""
    import jax.numpy as jnp
    import numpy as np

    from jaxgrasp import io
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.planners.industrial.poses import SIM_GRIPPERS
    from jaxgrasp.types import Grasps, Status

    groups: dict[tuple[str, str], list] = {}
    for r in ranked:
        groups.setdefault((r.gripper, r.pose.gripper), []).append(r)
    written = []
    for (cls, sim), rows in groups.items():
        name = f"grasps_{cls}.json" if SIM_GRIPPERS[cls] == sim else f"grasps_{cls}_{sim}.json"
        valid = np.array([r.pose.executable for r in rows])
        grasps = Grasps(
            position=jnp.asarray([r.pose.position for r in rows], jnp.float32),
            quaternion=jnp.asarray([_quaternion(r.pose.rotation) for r in rows], jnp.float32),
            width=jnp.asarray([r.pose.width for r in rows], jnp.float32),
            score=jnp.asarray([r.weighted_score for r in rows], jnp.float32),
            valid=jnp.asarray(valid),
        )
        status = Status.OK if valid.any() else Status.NO_GRASP_FOUND
        metadata = {
            "planner": "industrial", "object": obj.name, "gripper_class": cls,
            "task": task, "networks": source, "frame": "object",
            "ranked": [dict(rank=r.rank, surfaces=r.surfaces, judgement=r.judgement,
                            score=r.score, executable=r.pose.executable,
                            reason=r.pose.reason) for r in rows],
        }
        path = io.write_grasps_json(out / name, grasps, gripper=load_gripper(sim),
                                    status=status, metadata=json.loads(json.dumps(metadata)))
        written.append((path, len(rows), int(valid.sum())))
    return written
