"""``jaxgrasp evaluate``: physics outcomes of grasps from a JSON file on a scene.

    jaxgrasp evaluate --scene configs/scenes/single.yaml --grasps grasps.json \
        [--backend mujoco|mjx] [--gripper NAME_OR_YAML] [--camera-pose FILE] [--target 0]
        [--sim-config FILE]

The grasps file is the format of ``jaxgrasp.io.write_grasps_json``; a plain JSON list of
``{"position": [x, y, z], "quaternion": [w, x, y, z], "width": w}`` records is accepted too.

The gripper is the one stored in the grasps file (the one the grasps were planned for).
``--gripper`` is an explicit override: it must be of the same kind as the stored one, and
it is required when the file stores none (a plain list).

Only the grasps marked valid are simulated, best score first. One row per simulated grasp:
rank (1 = best score), index in the file, score, width, outcome under the strict rule,
outcome under the papers' rule, failure class (strict rule), lift, slip, objects lifted,
and for an infeasible grasp why it was not simulated (width beyond the stroke, NaN pose,
approach from below, below the table...). The summary line counts valid grasps and
successes under each of the simulator's two success rules (``jaxgrasp.types.Outcomes``):
  - ``strict``: ``Outcomes.success_strict`` (lifted and held, no touch on the approach, no
    slip in the hand);
  - ``lifted and held`` (the papers' rule): ``Outcomes.success_paper`` (the object is still
    up at the end of the hold, whatever touched on the compliant approach or slipped).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["explain_infeasible", "read_grasps", "register", "run", "select_gripper",
           "success_rules"]


def read_grasps(path: str | Path, *, camera_pose: str | Path | None = None):
    """Grasps ``[K]`` in the scene's world frame from ``path``.

    Args:
      path: a jaxgrasp grasps file (``io.write_grasps_json``) or a JSON list of records
        (taken as world-frame grasps).
      camera_pose: a pose file (``io.read_camera_pose``: the camera's world_from_camera in
        the scene). Required for a file whose grasps are in the camera frame (planned without
        a pose): they are mapped to the world with it. A world-frame file ignores it.
    Raises:
      ValueError naming ``--camera-pose`` for camera-frame grasps without a pose.
    """
    import jax.numpy as jnp

    from jaxgrasp.types import Grasps

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grasps file not found: {path}")
    data = json.loads(path.read_text())
    if isinstance(data, dict):
        from jaxgrasp.io import read_camera_pose, read_grasps_json
        from jaxgrasp.perception.frames import transform_grasps

        grasps, frame = read_grasps_json(path, with_frame=True)
        if frame.frame == "camera":
            if camera_pose is None:
                raise ValueError(
                    f"--camera-pose: the grasps in {str(path)!r} are in the camera frame "
                    "(planned without a camera pose); give the camera's world_from_camera in "
                    "the scene to simulate them")
            pose = jnp.asarray(read_camera_pose(camera_pose), jnp.float32)
            grasps = transform_grasps(grasps, pose)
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


def select_gripper(grasps_path: str | Path, override: str | None):
    """The gripper to simulate with: the one stored in the grasps file, or ``--gripper``.

    Returns:
      (GripperSpec, where it came from: ``"grasps file"`` or ``"--gripper"``).
    Raises:
      ValueError when the override's kind differs from the stored gripper's, or when the
      file stores no gripper and no override is given.
    """
    from jaxgrasp.grippers import load_gripper
    from jaxgrasp.io import read_grasps_gripper

    path = Path(grasps_path)
    is_jaxgrasp_file = isinstance(json.loads(path.read_text()), dict)
    stored = read_grasps_gripper(path) if is_jaxgrasp_file else None
    if override is None:
        if stored is None:
            raise ValueError(f"--gripper: {str(path)!r} stores no gripper; name the gripper "
                             f"the grasps were planned for with --gripper")
        return stored, "grasps file"
    chosen = load_gripper(override)
    if stored is not None and chosen.kind != stored.kind:
        raise ValueError(f"--gripper: {override!r} is a {chosen.kind.value} gripper but the "
                         f"grasps in {str(path)!r} were planned for {stored.name!r}, a "
                         f"{stored.kind.value} gripper")
    return chosen, "--gripper"


def explain_infeasible(code: int, *, width: float, position: Any, approach: Any,
                       gripper, config, table_height: float) -> str:
    """A sentence saying why a grasp was not simulated (code from
    :func:`jaxgrasp.sim.prepare.infeasibility`), with the numbers that failed the check."""
    from jaxgrasp.sim.prepare import Infeasible

    code = Infeasible(int(code))
    pos = np.asarray(position, np.float64)
    if code == Infeasible.FEASIBLE:
        return ""
    if code == Infeasible.NOT_VALID:
        return "marked invalid by the planner"
    if code == Infeasible.NAN_POSE:
        return "NaN or inf in the pose or width"
    if code == Infeasible.ZERO_QUATERNION:
        return "zero quaternion (no orientation)"
    if code == Infeasible.NEGATIVE_WIDTH:
        return f"negative width {width:.3f} m"
    if code == Infeasible.WIDTH_BEYOND_STROKE:
        return f"width {width:.3f} m beyond the stroke {gripper.max_width:.3f} m of {gripper.name}"
    if code == Infeasible.WIDTH_BELOW_MINIMUM:
        return (f"width {width:.3f} m below the smallest opening {gripper.min_width:.3f} m of "
                f"{gripper.name}")
    if code == Infeasible.APPROACH_FROM_BELOW:
        elevation = float(np.degrees(np.arcsin(np.clip(np.asarray(approach)[2], -1, 1))))
        limit = float(np.degrees(np.arcsin(np.clip(config.max_approach_elevation, -1, 1))))
        return (f"out of reach: approach points {elevation:+.0f} deg up, the arm reaches at "
                f"most {limit:+.0f} deg")
    pre_z = pos[2] - config.pregrasp_offset * float(np.asarray(approach)[2])
    return (f"out of reach: below the table (origin z {pos[2]:.3f} m, pre-grasp z "
            f"{pre_z:.3f} m, table {table_height:.3f} m)")


def success_rules(outcomes) -> dict[str, np.ndarray]:
    """``[K]`` bool per success rule, as the simulator classified them: ``strict``
    (``Outcomes.success_strict``) and ``lifted and held`` (``Outcomes.success_paper``)."""
    return {"strict": np.asarray(outcomes.success_strict, bool),
            "lifted and held": np.asarray(outcomes.success_paper, bool)}


def run(args: argparse.Namespace) -> int:
    """Runs the sub-command (loads the scene, gripper and grasps, prints the table)."""
    import jax

    from jaxgrasp.geometry import quat_to_matrix
    from jaxgrasp.scene.sampler import load_scene_config
    from jaxgrasp.sim import SimConfig, evaluate
    from jaxgrasp.sim.prepare import grasp_arrays, infeasibility
    from jaxgrasp.types import Failure

    grasps = read_grasps(args.grasps, camera_pose=args.camera_pose)
    gripper, gripper_from = select_gripper(args.grasps, args.gripper)
    scene = load_scene_config(args.scene)
    config = SimConfig.from_yaml(args.sim_config)
    valid = np.asarray(grasps.valid, bool)
    score = np.asarray(grasps.score, np.float64)
    k = valid.shape[0]
    order = np.array([i for i in np.argsort(-np.where(np.isfinite(score), score, -np.inf),
                                            kind="stable") if valid[i]], np.int64)
    n = order.size
    print(f"{n} valid of {k} grasps in {args.grasps}; gripper {gripper.name} "
          f"({gripper.kind.value}, from the {gripper_from}); backend {args.backend}")
    if n == 0:
        print(f"nothing to simulate: 0 valid of {k} grasps")
        return 0
    chosen = jax.tree.map(lambda x: np.asarray(x)[order], grasps)
    out = evaluate(scene, chosen, gripper=gripper, config=config, backend=args.backend,
                   target=args.target)
    pos, quat, width, chosen_valid, _ = grasp_arrays(chosen)
    reasons = infeasibility(scene, pos, quat, width, chosen_valid, gripper=gripper,
                            config=config)
    norm = np.linalg.norm(np.where(np.isfinite(quat), quat, 0.0), axis=-1, keepdims=True)
    has_orientation = np.all(np.isfinite(quat), -1, keepdims=True) & (norm > 1e-6)
    safe_quat = np.where(has_orientation, quat / np.maximum(norm, 1e-12), [1.0, 0.0, 0.0, 0.0])
    approach = quat_to_matrix(np.asarray(safe_quat, np.float64))[:, :, 2]
    rules = success_rules(out)
    failure = np.asarray(out.failure)
    print(f"{'rank':>4} {'grasp':>5} {'score':>8} {'width_m':>7} {'strict':<8} {'paper':<8} "
          f"{'failure':<17} {'lift_m':>6} {'slip_m':>6} {'lifted':>6}  why infeasible")
    for r in range(n):
        name = Failure(int(failure[r])).name.lower()
        outcome = "success" if rules["strict"][r] else "failure"
        paper = "success" if rules["lifted and held"][r] else "failure"
        why = ""
        if failure[r] == Failure.INFEASIBLE:
            why = explain_infeasible(int(reasons[r]), width=float(width[r]), position=pos[r],
                                     approach=approach[r], gripper=gripper, config=config,
                                     table_height=scene.table_height)
        print(f"{r + 1:>4} {int(order[r]):>5} {score[order[r]]:8.3f} {width[r]:7.3f} "
              f"{outcome:<8} {paper:<8} {'-' if name == 'none' else name:<17} "
              f"{float(out.lift_height[r]):6.3f} {float(out.slip[r]):6.3f} "
              f"{int(out.num_lifted[r]):6d}  {why}".rstrip())
    infeasible = int(np.sum(failure == Failure.INFEASIBLE))
    print(f"summary: {n} valid of {k} grasps simulated ({infeasible} infeasible); "
          + "; ".join(f"{name}: {int(ok.sum())}/{n} succeeded" for name, ok in rules.items()))
    return 0


def register(subparsers) -> None:
    """Adds ``evaluate`` to the CLI."""
    p = subparsers.add_parser("evaluate", help="simulate grasps on a scene and print outcomes",
                              description=__doc__.splitlines()[0])
    p.add_argument("--scene", required=True, help="scene YAML (configs/scenes/*.yaml)")
    p.add_argument("--grasps", required=True, help="grasps JSON (jaxgrasp.io format)")
    p.add_argument("--backend", default="mujoco", choices=["mujoco", "mjx"])
    p.add_argument("--gripper", default=None,
                   help="override the gripper stored in the grasps file (name or YAML; must be "
                        "of the same kind); required for a file that stores none")
    p.add_argument("--camera-pose", default=None,
                   help="pose file of the camera in the scene (4x4 world_from_camera, JSON or "
                        "YAML); needed for grasps planned without a pose (camera frame)")
    p.add_argument("--target", type=int, default=None, help="object index that must be lifted")
    p.add_argument("--sim-config", default=None, help="SimConfig YAML (default configs/sim.yaml)")
    p.set_defaults(func=run)
