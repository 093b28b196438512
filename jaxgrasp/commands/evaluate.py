"""``jaxgrasp evaluate``: physics outcomes of grasps from a JSON file on a scene.

    jaxgrasp evaluate --scene configs/scenes/single.yaml --grasps grasps.json \
        [--backend mujoco|mjx] [--gripper pr2] [--target 0] [--sim-config configs/sim.yaml]

The grasps file is the format of ``jaxgrasp.io.write_grasps_json``; a plain JSON list of
``{"position": [x, y, z], "quaternion": [w, x, y, z], "width": w}`` records is accepted too.
Prints one row per grasp (outcome, lift, slip, objects lifted) and a summary line.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["read_grasps", "register", "run"]


def read_grasps(path: str | Path):
    """Grasps ``[K]`` from ``path`` (jaxgrasp.io format, or a JSON list of records)."""
    import jax.numpy as jnp

    from jaxgrasp.types import Grasps

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grasps file not found: {path}")
    data = json.loads(path.read_text())
    if isinstance(data, dict):
        from jaxgrasp.io import read_grasps_json

        grasps = read_grasps_json(path)
        if grasps.position.ndim == 3:  # [B, K] with B = 1
            if grasps.position.shape[0] != 1:
                raise ValueError(f"{path}: holds {grasps.position.shape[0]} scenes of grasps; "
                                 "evaluate takes one scene")
            import jax

            grasps = jax.tree.map(lambda x: x[0], grasps)
        return grasps
    if not isinstance(data, list) or not data:
        raise ValueError(f"{path}: expected a jaxgrasp grasps file or a non-empty JSON list")
    pos, quat, width = [], [], []
    for i, rec in enumerate(data):
        try:
            pos.append([float(v) for v in rec["position"]])
            quat.append([float(v) for v in rec["quaternion"]])
            width.append(float(rec["width"]))
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path}: record {i} needs position[3], quaternion[4], width "
                             f"({e})") from e
        if len(pos[-1]) != 3 or len(quat[-1]) != 4:
            raise ValueError(f"{path}: record {i} needs position[3] and quaternion[4]")
    k = len(pos)
    return Grasps(position=jnp.asarray(pos, jnp.float32), quaternion=jnp.asarray(quat, jnp.float32),
                  width=jnp.asarray(width, jnp.float32), score=jnp.zeros(k),
                  valid=jnp.ones(k, bool))


def run(args: argparse.Namespace) -> int:
    """Runs the sub-command (loads the scene, gripper and grasps, prints the table)."""
    import numpy as np

    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.scene.sampler import load_scene_config
    from jaxgrasp.sim import SimConfig, evaluate
    from jaxgrasp.types import Failure

    scene = load_scene_config(args.scene)
    gripper = load_gripper(args.gripper)
    config = SimConfig.from_yaml(args.sim_config)
    grasps = read_grasps(args.grasps)
    out = evaluate(scene, grasps, gripper=gripper, config=config, backend=args.backend,
                   target=args.target)
    failure = np.asarray(out.failure)
    print(f"{'#':>4} {'outcome':<18} {'lift_m':>8} {'slip_m':>8} {'lifted':>6}")
    for i in range(failure.shape[0]):
        name = "success" if failure[i] == Failure.NONE else Failure(int(failure[i])).name.lower()
        print(f"{i:>4} {name:<18} {float(out.lift_height[i]):8.3f} {float(out.slip[i]):8.3f} "
              f"{int(out.num_lifted[i]):6d}")
    n_ok = int(np.sum(np.asarray(out.success)))
    print(f"{n_ok}/{failure.shape[0]} succeeded ({args.backend}, gripper {gripper.name})")
    return 0


def register(subparsers) -> None:
    """Adds ``evaluate`` to the CLI."""
    p = subparsers.add_parser("evaluate", help="simulate grasps on a scene and print outcomes",
                              description=__doc__.splitlines()[0])
    p.add_argument("--scene", required=True, help="scene YAML (configs/scenes/*.yaml)")
    p.add_argument("--grasps", required=True, help="grasps JSON (jaxgrasp.io format)")
    p.add_argument("--backend", default="mujoco", choices=["mujoco", "mjx"])
    p.add_argument("--gripper", default="pr2", help="gripper name or YAML (default pr2)")
    p.add_argument("--target", type=int, default=None, help="object index that must be lifted")
    p.add_argument("--sim-config", default=None, help="SimConfig YAML (default configs/sim.yaml)")
    p.set_defaults(func=run)
