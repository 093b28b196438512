"""Host-side preparation shared by both backends: checks, pre-grasp state, target tables."""

from __future__ import annotations

import dataclasses
import enum
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import GripperKind, GripperSpec
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.grippers_mjcf import finger_controls
from jaxgrasp.sim.model import SimModel
from jaxgrasp.sim.protocol import Plan, compliant_targets
from jaxgrasp.types import Grasps

__all__ = ["Infeasible", "Prepared", "feasibility", "grasp_arrays", "infeasibility", "prepare",
           "target_table"]

_DUMMY_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # approach straight down


@dataclasses.dataclass(frozen=True)
class Prepared:
    """K grasps ready to roll out (NumPy; infeasible ones replaced by a safe dummy pose).

    Attributes:
      feasible: ``[K]`` passed the checks.
      mocap_pos: ``[K, 3]`` grasp position (the mocap body's position).
      mocap_quat: ``[K, 4]`` unit grasp quaternion.
      rotation: ``[K, 3, 3]`` world-from-grasp rotation.
      qpos0: ``[K, nq]`` initial joint positions (pre-grasp).
      plan: :class:`Plan` with leading axis K (jnp arrays).
    """

    feasible: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray
    rotation: np.ndarray
    qpos0: np.ndarray
    plan: Plan


def grasp_arrays(grasps: Grasps) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          np.ndarray | None]:
    """(position ``[K, 3]``, quaternion ``[K, 4]``, width ``[K]``, valid ``[K]``, fingers or
    None) as float64 NumPy, validating the shapes (un-batched ``[K]`` grasps)."""
    if not isinstance(grasps, Grasps):
        raise TypeError(f"grasps must be jaxgrasp.types.Grasps, got {type(grasps).__name__}")
    pos = np.asarray(grasps.position, np.float64)
    quat = np.asarray(grasps.quaternion, np.float64)
    width = np.asarray(grasps.width, np.float64)
    valid = np.asarray(grasps.valid, bool)
    if pos.ndim != 2 or pos.shape[-1] != 3:
        raise ValueError(f"grasps.position must be [K, 3], got {pos.shape}")
    k = pos.shape[0]
    if quat.shape != (k, 4) or width.shape != (k,) or valid.shape != (k,):
        raise ValueError(
            f"grasps: quaternion [K, 4], width [K], valid [K] expected for K={k}, got "
            f"{quat.shape}, {width.shape}, {valid.shape}")
    fingers = None if grasps.fingers is None else np.asarray(grasps.fingers, np.float64)
    if fingers is not None and (fingers.ndim != 2 or fingers.shape[0] != k):
        raise ValueError(f"grasps.fingers must be [K, F], got {fingers.shape}")
    return pos, quat, width, valid, fingers


class Infeasible(enum.IntEnum):
    """Why a grasp is not simulated (the first check it fails, in this order)."""

    FEASIBLE = 0
    NOT_VALID = 1  # the planner marked it valid=False
    NAN_POSE = 2  # NaN or inf in position, quaternion or width
    ZERO_QUATERNION = 3  # quaternion of (near) zero norm: no orientation
    NEGATIVE_WIDTH = 4
    WIDTH_BEYOND_STROKE = 5  # width > gripper.max_width
    WIDTH_BELOW_MINIMUM = 6  # width < gripper.min_width (expandable gripper: collapsed size)
    APPROACH_FROM_BELOW = 7  # approach direction rises above config.max_approach_elevation
    BELOW_TABLE = 8  # origin or pre-grasp point below the table top


def infeasibility(scene: SceneSpec, pos, quat, width, valid, *, gripper: GripperSpec,
                  config: SimConfig) -> np.ndarray:
    """``[K]`` int :class:`Infeasible` code per grasp (FEASIBLE for one that is simulated)."""
    finite = (np.all(np.isfinite(pos), -1) & np.all(np.isfinite(quat), -1)
              & np.isfinite(width))
    norm = np.linalg.norm(np.where(np.isfinite(quat), quat, 0.0), axis=-1)
    w = np.where(np.isfinite(width), width, np.inf)
    below_min = (w < gripper.min_width) if gripper.kind == GripperKind.EXPANDABLE else (w < 0)
    ok = valid & finite & (norm > 1e-6) & (w >= 0) & (w <= gripper.max_width + 1e-9) & ~below_min
    q = np.where(ok[:, None], quat / np.maximum(norm, 1e-12)[:, None], _DUMMY_QUAT)
    approach = quat_to_matrix(q)[:, :, 2]
    p = np.where(ok[:, None], pos, 0.0)
    pre = p - config.pregrasp_offset * approach
    from_below = approach[:, 2] > config.max_approach_elevation
    below_table = (p[:, 2] < scene.table_height) | (pre[:, 2] < scene.table_height)
    return np.select(
        [~valid, ~finite, norm <= 1e-6, w < 0, w > gripper.max_width + 1e-9, below_min,
         from_below, below_table],
        [Infeasible.NOT_VALID, Infeasible.NAN_POSE, Infeasible.ZERO_QUATERNION,
         Infeasible.NEGATIVE_WIDTH, Infeasible.WIDTH_BEYOND_STROKE,
         Infeasible.WIDTH_BELOW_MINIMUM, Infeasible.APPROACH_FROM_BELOW,
         Infeasible.BELOW_TABLE],
        Infeasible.FEASIBLE,
    ).astype(np.int32)


def feasibility(scene: SceneSpec, pos, quat, width, valid, *, gripper: GripperSpec,
                config: SimConfig) -> np.ndarray:
    """``[K]`` bool: valid, finite, non-zero quaternion, width within the gripper's range,
    reachable (origin and pre-grasp above the table, approach not from below); the reason
    for each failed check is :func:`infeasibility`."""
    return infeasibility(scene, pos, quat, width, valid, gripper=gripper,
                         config=config) == Infeasible.FEASIBLE


def prepare(sim: SimModel, scene: SceneSpec, grasps: Grasps, *, gripper: GripperSpec,
            config: SimConfig) -> Prepared:
    """Checks K grasps and builds their pre-grasp states and plans."""
    pos, quat, width, valid, fingers = grasp_arrays(grasps)
    ok = feasibility(scene, pos, quat, width, valid, gripper=gripper, config=config)
    k = pos.shape[0]
    dummy_pos = np.array([0.0, 0.0, scene.table_height + 1.0])
    pos = np.where(ok[:, None], pos, dummy_pos)
    norm = np.linalg.norm(np.where(np.isfinite(quat), quat, 0.0), axis=-1, keepdims=True)
    quat = np.where(ok[:, None], quat / np.maximum(norm, 1e-12), _DUMMY_QUAT)
    width = np.where(ok, width, 0.5 * (gripper.max_width + gripper.min_width))
    if fingers is not None:
        fingers = np.where(ok[:, None] & np.isfinite(fingers), fingers, 0.0)
    rot = quat_to_matrix(quat)
    qpos_open, ctrl_open, ctrl_closed, approach_z = finger_controls(
        width, fingers, gripper=gripper, config=config)
    qpos0 = np.tile(sim.init_qpos, (k, 1))
    qpos0[:, sim.arm_qadr[2]] = approach_z - config.pregrasp_offset
    if sim.finger_qadr.size:
        qpos0[:, sim.finger_qadr] = qpos_open
    plan = Plan(
        lift_dir=jnp.asarray(rot[:, 2, :], jnp.float32),
        shake_dir=jnp.asarray(rot[:, 1, :], jnp.float32),
        approach_z=jnp.asarray(approach_z, jnp.float32),
        ctrl_open=jnp.asarray(ctrl_open, jnp.float32),
        ctrl_closed=jnp.asarray(ctrl_closed, jnp.float32),
    )
    return Prepared(feasible=ok, mocap_pos=pos, mocap_quat=quat, rotation=rot, qpos0=qpos0,
                    plan=plan)


@functools.partial(jax.jit, static_argnames=("config",))
def _table(plan: Plan, stop_z, stopped, config: SimConfig):
    steps = jnp.arange(config.num_steps, dtype=jnp.int32)
    per_step = jax.vmap(lambda s, p, z, st: compliant_targets(s, p, z, st, config=config),
                        in_axes=(0, None, None, None))
    return jax.vmap(lambda p, z, st: per_step(steps, p, z, st))(plan, stop_z, stopped)


def target_table(plan: Plan, *, config: SimConfig, stop_z=None,
                 stopped=None) -> tuple[np.ndarray, np.ndarray]:
    """Targets of every step for K plans: (ctrl ``[K, T, 3 + A]``, attraction ``[K, T]``).

    ``stop_z`` / ``stopped`` ``[K]``: where a compliant approach stopped
    (:func:`jaxgrasp.sim.protocol.compliant_targets`); None: it did not stop.
    """
    k = plan.approach_z.shape[0]
    stop_z = jnp.zeros(k, jnp.float32) if stop_z is None else jnp.asarray(stop_z, jnp.float32)
    stopped = jnp.zeros(k, bool) if stopped is None else jnp.asarray(stopped, bool)
    ctrl, attract = _table(plan, stop_z, stopped, config=config)
    return np.asarray(ctrl, np.float64), np.asarray(attract, bool)
