"""The protocol on MuJoCo C: the CPU fast path and the reference for MJX.

Fingered grippers (parallel jaw, three-finger, expandable): the approach is stepped with
``mujoco.mj_step`` in Python, since a compliant approach stops on a force read after each
step (``qfrc_constraint`` at the hand slides); the close, lift and hold phases then run open
loop (the stiff approach of ``compliant_approach=False``: the whole rollout) through
``mujoco.rollout.rollout`` on ``SimConfig.num_threads`` threads; the controls per step are
the servo targets (``mjSTATE_CTRL``) and the constant grasp pose of the mocap body
(``mjSTATE_MOCAP_POS | mjSTATE_MOCAP_QUAT``). Contacts are read from contact sensors
(``data="found"``) added to the C model only (MJX reads ``Data`` contacts directly).

Vacuum and magnetic grippers need a force that depends on the state (the attraction acts only
while the cup touches a surface that seals). They are stepped with ``mujoco.mj_step`` in a
Python loop per rollout (slower, about 10x, but exact), computing the force of
``jaxgrasp.sim.attraction`` from ``MjData`` contacts at every step; the rollouts are split
over ``num_threads`` Python threads (``mj_step`` releases the GIL).
"""

from __future__ import annotations

import concurrent.futures
import threading

import mujoco
import mujoco.rollout
import numpy as np

from jaxgrasp.sim import attraction
from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.model import SimModel
from jaxgrasp.sim.prepare import Prepared, target_table
from jaxgrasp.sim.protocol import Summary, approach_force, phase_steps

__all__ = ["rollout_summaries"]

_CONTROL_SPEC = (mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS
                 | mujoco.mjtState.mjSTATE_MOCAP_QUAT)
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_local = threading.local()


def _datas(sim: SimModel, n: int) -> list[mujoco.MjData]:
    """Per-model cached MjData objects (one per thread)."""
    cache = getattr(_local, "datas", None)
    if cache is None:
        cache = _local.datas = {}
    key = id(sim.model)
    if key not in cache or len(cache[key][1]) < n:
        cache[key] = (sim.model, [mujoco.MjData(sim.model) for _ in range(n)])
    return cache[key][1][:n]


def _initial_states(sim: SimModel, qpos0: np.ndarray) -> np.ndarray:
    m = sim.model
    data = mujoco.MjData(m)
    size = mujoco.mj_stateSize(m, _FULL)
    template = np.zeros(size)
    mujoco.mj_getState(m, data, template, _FULL)
    states = np.tile(template, (qpos0.shape[0], 1))
    states[:, 0] = 0.0  # time
    states[:, 1:1 + m.nq] = qpos0
    states[:, 1 + m.nq:1 + m.nq + m.nv] = 0.0
    return states


def _obj_pos(sim: SimModel, qpos: np.ndarray) -> np.ndarray:
    """Object positions ``[..., n, 3]`` from qpos ``[..., nq]``."""
    idx = sim.obj_qadr[:, None] + np.arange(3)[None, :]
    return qpos[..., idx]


def _hand_pos(sim: SimModel, prep: Prepared, qpos: np.ndarray) -> np.ndarray:
    """World hand position ``[K, 3]`` from qpos ``[K, nq]``."""
    slides = qpos[:, sim.arm_qadr]
    return prep.mocap_pos + np.einsum("kij,kj->ki", prep.rotation, slides)


def _summaries(sim: SimModel, prep: Prepared, config: SimConfig, time, qpos, qvel,
               approach_contact, finger_contact) -> Summary:
    """Summary arrays ``[K, ...]`` from trajectories (qpos ``[K, T, nq]``)."""
    ph = phase_steps(config)
    t = qpos.shape[1]
    close_end = ph["close"][1] - 1
    expected = config.timestep * np.arange(1, t + 1)
    unstable = (~np.all(np.isfinite(qpos), axis=(1, 2)) | ~np.all(np.isfinite(qvel), axis=(1, 2))
                | (np.max(np.abs(np.nan_to_num(qvel, nan=np.inf)), axis=(1, 2))
                   > config.max_speed)
                | np.any(np.abs(time - expected[None, :]) > 0.5 * config.timestep, axis=1))
    return Summary(
        feasible=prep.feasible.copy(),
        unstable=unstable,
        approach_contact=approach_contact,
        finger_contact=finger_contact,
        obj_start=_obj_pos(sim, prep.qpos0),
        obj_close=_obj_pos(sim, qpos[:, close_end]),
        obj_end=_obj_pos(sim, qpos[:, -1]),
        hand_close=_hand_pos(sim, prep, qpos[:, close_end]),
        hand_end=_hand_pos(sim, prep, qpos[:, -1]),
    )


def _new_data(sim: SimModel, prep: Prepared, index: int) -> mujoco.MjData:
    """A fresh MjData at grasp ``index``'s pre-grasp state (zero warm start)."""
    data = mujoco.MjData(sim.model)
    data.qpos[:] = prep.qpos0[index]
    data.qvel[:] = 0.0
    data.mocap_pos[0] = prep.mocap_pos[index]
    data.mocap_quat[0] = prep.mocap_quat[index]
    mujoco.mj_forward(sim.model, data)
    return data


class _Approach:
    """What the approach of K rollouts leaves (the step-by-step C loop; NumPy): the MjData
    at its end, time/qpos/qvel ``[K, A, ...]``, gripper touch and contact force on the hand
    per step ``[K, A]``, any touch ``[K]``, and where the approach stopped ``[K]``."""

    def __init__(self, k: int, a1: int, sim: SimModel):
        m = sim.model
        self.datas: list[mujoco.MjData | None] = [None] * k
        self.time = np.zeros((k, a1))
        self.qpos = np.zeros((k, a1, m.nq))
        self.qvel = np.zeros((k, a1, m.nv))
        self.contact = np.zeros(k, bool)
        self.touch = np.zeros((k, a1), bool)
        self.force = np.zeros((k, a1))
        self.stop_z = np.zeros(k)
        self.stopped = np.zeros(k, bool)


def _approach_one(sim: SimModel, prep: Prepared, config: SimConfig, ctrl: np.ndarray,
                  index: int, out: _Approach) -> None:
    """Impure: the approach of rollout ``index`` with mj_step, compliant as in
    :func:`jaxgrasp.sim.protocol.compliant_targets` (writes into ``out``)."""
    m = sim.model
    data = _new_data(sim, prep, index)
    z_adr = sim.arm_qadr[2]
    stopped, stop_z = False, 0.0
    for s in range(config.approach_steps):
        data.ctrl[:] = ctrl[index, s]
        if stopped:
            data.ctrl[2] = stop_z
        mujoco.mj_step(m, data)
        out.time[index, s], out.qpos[index, s], out.qvel[index, s] = (
            data.time, data.qpos, data.qvel)
        # data.contact holds the contacts of this step's start state, as the sensors of the
        # rollout path and MJX's Data after mjx.step do; so does qfrc_constraint
        touch, _ = _contacts(sim, data)
        force = approach_force(data.qfrc_constraint[sim.arm_dofadr])
        out.touch[index, s], out.force[index, s] = touch, force
        out.contact[index] |= touch
        if config.compliant_approach and not stopped and force > config.approach_force_limit:
            # float32, as the target table and MJX hold it
            stopped, stop_z = True, float(np.float32(data.qpos[z_adr]))
    out.datas[index] = data
    out.stopped[index], out.stop_z[index] = stopped, stop_z


def _approach_all(sim: SimModel, prep: Prepared, config: SimConfig,
                  ctrl: np.ndarray) -> _Approach:
    k = ctrl.shape[0]
    out = _Approach(k, config.approach_steps, sim)
    run = lambda i: _approach_one(sim, prep, config, ctrl, i, out)
    if config.num_threads > 1 and k > 1:
        with concurrent.futures.ThreadPoolExecutor(config.num_threads) as pool:
            list(pool.map(run, range(k)))
    else:
        for i in range(k):
            run(i)
    return out


def _rollout_fingered_stiff(sim: SimModel, prep: Prepared, config: SimConfig) -> Summary:
    """Stiff approach: the whole rollout open loop in ``mujoco.rollout``."""
    m = sim.model
    ctrl, _ = target_table(prep.plan, config=config)
    k, t, _ = ctrl.shape
    mocap = np.concatenate([prep.mocap_pos, prep.mocap_quat], -1)
    control = np.concatenate([ctrl, np.broadcast_to(mocap[:, None, :], (k, t, 7))], -1)
    init = _initial_states(sim, prep.qpos0)
    nthread = max(1, min(config.num_threads, k))
    state, sensordata = mujoco.rollout.rollout(
        m, _datas(sim, nthread), init, np.ascontiguousarray(control),
        control_spec=_CONTROL_SPEC, nstep=t, persistent_pool=nthread > 1)
    nq, nv = m.nq, m.nv
    time = state[..., 0]
    qpos = state[..., 1:1 + nq]
    qvel = state[..., 1 + nq:1 + nq + nv]
    ph = phase_steps(config)
    a1 = ph["approach"][1]
    close_end = ph["close"][1] - 1
    approach_contact = np.any(sensordata[:, :a1, sim.sensor_hand] > 0, axis=(1, 2))
    finger_contact = sensordata[:, close_end][:, sim.sensor_finger] > 0
    return _summaries(sim, prep, config, time, qpos, qvel, approach_contact, finger_contact)


def _rollout_fingered(sim: SimModel, prep: Prepared, config: SimConfig) -> Summary:
    """Compliant approach stepped in Python (the stop is feedback), then the close, lift and
    hold phases open loop in ``mujoco.rollout`` from the approach's final state (warm start
    included, so the split changes nothing)."""
    if not config.compliant_approach:
        return _rollout_fingered_stiff(sim, prep, config)
    m = sim.model
    ctrl, _ = target_table(prep.plan, config=config)
    k, t, _ = ctrl.shape
    a1 = config.approach_steps
    app = _approach_all(sim, prep, config, ctrl)
    ctrl, _ = target_table(prep.plan, config=config, stop_z=app.stop_z, stopped=app.stopped)
    rest = ctrl[:, a1:]
    mocap = np.concatenate([prep.mocap_pos, prep.mocap_quat], -1)
    control = np.concatenate([rest, np.broadcast_to(mocap[:, None, :], (k, t - a1, 7))], -1)
    size = mujoco.mj_stateSize(m, _FULL)
    init = np.zeros((k, size))
    warm = np.zeros((k, m.nv))
    for i, d in enumerate(app.datas):
        mujoco.mj_getState(m, d, init[i], _FULL)
        warm[i] = d.qacc_warmstart
    nthread = max(1, min(config.num_threads, k))
    state, sensordata = mujoco.rollout.rollout(
        m, _datas(sim, nthread), init, np.ascontiguousarray(control),
        control_spec=_CONTROL_SPEC, nstep=t - a1, initial_warmstart=warm,
        persistent_pool=nthread > 1)
    nq, nv = m.nq, m.nv
    time = np.concatenate([app.time, state[..., 0]], 1)
    qpos = np.concatenate([app.qpos, state[..., 1:1 + nq]], 1)
    qvel = np.concatenate([app.qvel, state[..., 1 + nq:1 + nq + nv]], 1)
    close_end = phase_steps(config)["close"][1] - 1
    finger_contact = sensordata[:, close_end - a1][:, sim.sensor_finger] > 0
    return _summaries(sim, prep, config, time, qpos, qvel, app.contact, finger_contact)


def _contacts(sim: SimModel, data: mujoco.MjData):
    """(gripper touches object/table, finger/cup touches object ``[F, n]``) in data.contact."""
    fingers = np.zeros((sim.num_fingers, sim.num_objects), bool)
    if data.ncon == 0:
        return False, fingers
    geom = data.contact.geom[:data.ncon]
    dist = data.contact.dist[:data.ncon]
    g1, g2 = geom[:, 0], geom[:, 1]
    active = dist < 0
    other1 = (sim.geom_object[g1] >= 0) | sim.geom_table[g1]
    other2 = (sim.geom_object[g2] >= 0) | sim.geom_table[g2]
    touch = bool(np.any(active & ((sim.geom_gripper[g1] & other2)
                                  | (sim.geom_gripper[g2] & other1))))
    for a, b in ((g1, g2), (g2, g1)):
        hit = active & (sim.geom_finger[a] >= 0) & (sim.geom_object[b] >= 0)
        fingers[sim.geom_finger[a][hit], sim.geom_object[b][hit]] = True
    return touch, fingers


def _step_rest(sim: SimModel, prep: Prepared, config: SimConfig, ctrl: np.ndarray,
               attract: np.ndarray, index: int, data: mujoco.MjData,
               gripper_params: attraction.AttractionParams):
    """Impure: the phases after the approach of one surface-gripper rollout with mj_step,
    from the approach's final ``data``; returns its trajectory pieces."""
    m = sim.model
    t = ctrl.shape[1]
    ph = phase_steps(config)
    a1 = ph["approach"][1]
    close_end = ph["close"][1] - 1
    times = np.zeros(t - a1)
    qpos = np.zeros((t - a1, m.nq))
    qvel = np.zeros((t - a1, m.nv))
    finger_contact = np.zeros((sim.num_fingers, sim.num_objects), bool)
    sealed = attraction.seal_c(sim, data, gripper_params, prep.rotation[index],
                               sim.ferromagnetic)
    for s in range(a1, t):
        data.ctrl[:] = ctrl[index, s]
        data.xfrc_applied[:] = 0.0
        if attract[index, s] and prep.feasible[index]:
            attraction.apply_force_c(sim, data, gripper_params, prep.rotation[index], sealed)
        mujoco.mj_step(m, data)
        times[s - a1], qpos[s - a1], qvel[s - a1] = data.time, data.qpos, data.qvel
        if s == close_end:
            _, finger_contact = _contacts(sim, data)
    return times, qpos, qvel, finger_contact


def _rollout_surface(sim: SimModel, prep: Prepared, config: SimConfig,
                     params: attraction.AttractionParams) -> Summary:
    ctrl, _ = target_table(prep.plan, config=config)
    k = ctrl.shape[0]
    app = _approach_all(sim, prep, config, ctrl)
    ctrl, attract = target_table(prep.plan, config=config, stop_z=app.stop_z,
                                 stopped=app.stopped)
    run = lambda i: _step_rest(sim, prep, config, ctrl, attract, i, app.datas[i], params)
    if config.num_threads > 1 and k > 1:
        with concurrent.futures.ThreadPoolExecutor(config.num_threads) as pool:
            results = list(pool.map(run, range(k)))
    else:
        results = [run(i) for i in range(k)]
    time = np.concatenate([app.time, np.stack([r[0] for r in results])], 1)
    qpos = np.concatenate([app.qpos, np.stack([r[1] for r in results])], 1)
    qvel = np.concatenate([app.qvel, np.stack([r[2] for r in results])], 1)
    finger_contact = np.stack([r[3] for r in results])
    return _summaries(sim, prep, config, time, qpos, qvel, app.contact, finger_contact)


def rollout_summaries(sim: SimModel, prep: Prepared, *, config: SimConfig,
                      params: attraction.AttractionParams | None = None) -> Summary:
    """Rolls out K prepared grasps on MuJoCo C (host NumPy in, :class:`Summary` ``[K]`` out).

    Args:
      sim: the C model (with contact sensors).
      prep: the prepared grasps.
      config: the protocol.
      params: attraction parameters for vacuum/magnetic grippers (None for fingered ones).
    Returns:
      NumPy :class:`Summary` with leading axis K.
    """
    if params is None:
        return _rollout_fingered(sim, prep, config)
    return _rollout_surface(sim, prep, config, params)
