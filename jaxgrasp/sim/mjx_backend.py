"""The protocol in MJX: ``lax.scan`` over ``mjx.step``, vmapped over grasps and scenes.

A rollout is two scans over ``mjx.step`` whose per-step servo targets come from the step
index (:func:`jaxgrasp.sim.protocol.compliant_targets`; the carry holds where a compliant
approach stopped, read from ``Data.qfrc_constraint`` after each step): the approach, then
(after the seal test of a vacuum/magnetic gripper, nine ``mjx.ray`` casts) the close, lift,
hold and shake phases.
Contact bookkeeping reads the contacts of ``Data`` directly (penetration ``dist < 0``), the
same criterion as the C path's contact sensors. The rollout is vmapped over grasps and, for
lists of scenes of one topology, over scenes with the model fields that differ between them
(geom sizes, masses, inertias, ...) batched. Compiled functions are cached per (scene
topology, gripper, config); the model is an argument, so scenes of one topology share them.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import GripperSpec
from jaxgrasp.runtime import import_mjx
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim import attraction
from jaxgrasp.sim.config import SimConfig, default_config
from jaxgrasp.sim.model import SimModel, get_sim_model, topology_key
from jaxgrasp.sim.prepare import Prepared, prepare
from jaxgrasp.sim.protocol import (
    Plan,
    Summary,
    approach_force,
    classify,
    compliant_targets,
    phase_steps,
)
from jaxgrasp.types import Grasps, Outcomes, pytree_dataclass

mjx = import_mjx()  # mujoco.mjx, without its "Failed to import warp" lines on stdout

__all__ = ["Evaluator", "RolloutInput", "evaluate_mjx", "make_evaluator"]


@pytree_dataclass
class RolloutInput:
    """Per-grasp inputs of one MJX rollout (add leading axes to batch).

    Attributes:
      qpos0: ``[nq]`` pre-grasp joint positions.
      mocap_pos: ``[3]`` grasp position.
      mocap_quat: ``[4]`` grasp quaternion.
      feasible: ``[]`` passed the host checks.
      plan: the per-step target parameters.
    """

    qpos0: jax.Array
    mocap_pos: jax.Array
    mocap_quat: jax.Array
    feasible: jax.Array
    plan: Plan


class _Tables:
    """Index tables of a topology as jnp constants (closed over by the jitted rollout)."""

    def __init__(self, sim: SimModel):
        self.geom_object = jnp.asarray(sim.geom_object, jnp.int32)
        self.geom_finger = jnp.asarray(sim.geom_finger, jnp.int32)
        self.geom_gripper = jnp.asarray(sim.geom_gripper)
        self.geom_table = jnp.asarray(sim.geom_table)
        self.obj_qadr = jnp.asarray(sim.obj_qadr, jnp.int32)
        self.obj_body = jnp.asarray(sim.obj_body, jnp.int32)
        self.arm_qadr = jnp.asarray(sim.arm_qadr, jnp.int32)
        self.arm_dofadr = jnp.asarray(sim.arm_dofadr, jnp.int32)
        self.ferromagnetic = jnp.asarray(sim.ferromagnetic)
        self.hand_body = int(sim.hand_body)
        self.mocap_body = int(sim.model.body("gripper_mocap").id)
        self.num_objects = sim.num_objects
        self.num_fingers = sim.num_fingers


def _contact_flags(t: _Tables, d: mjx.Data):
    """(any gripper contact with an object/the table ``[]``, finger-object ``[F, n]``)."""
    c = d._impl.contact
    active = c.dist < 0
    g1, g2 = c.geom[:, 0], c.geom[:, 1]
    obj1, obj2 = t.geom_object[g1], t.geom_object[g2]
    grip1, grip2 = t.geom_gripper[g1], t.geom_gripper[g2]
    other1 = (obj1 >= 0) | t.geom_table[g1]
    other2 = (obj2 >= 0) | t.geom_table[g2]
    touch = jnp.any(active & ((grip1 & other2) | (grip2 & other1)))
    fing1, fing2 = t.geom_finger[g1], t.geom_finger[g2]
    f_ids = jnp.arange(t.num_fingers)[:, None, None]
    o_ids = jnp.arange(t.num_objects)[None, :, None]
    pair = (((fing1[None, None, :] == f_ids) & (obj2[None, None, :] == o_ids))
            | ((fing2[None, None, :] == f_ids) & (obj1[None, None, :] == o_ids)))
    fingers = jnp.any(pair & active[None, None, :], axis=-1)
    return touch, fingers


def _obj_pos(t: _Tables, qpos):
    return qpos[t.obj_qadr[:, None] + jnp.arange(3)[None, :]]


def _hand_pos(t: _Tables, inp: RolloutInput, qpos):
    rot = quat_to_matrix(inp.mocap_quat)
    return inp.mocap_pos + rot @ qpos[t.arm_qadr]


def _seal(t: _Tables, m: mjx.Model, d: mjx.Data, inp: RolloutInput,
          params: attraction.AttractionParams):
    """Index of the object the cup seals on (or -1), from nine rays (MJX)."""
    rot = quat_to_matrix(inp.mocap_quat)
    axis = rot[:, 2]
    origin = d.xpos[t.hand_body]
    xy = jnp.asarray(attraction.rim_points(params.radius), jnp.float32)
    starts = (origin[None, :] + xy[:, :1] * rot[None, :, 0] + xy[:, 1:] * rot[None, :, 1]
              - attraction.RAY_BACKOFF * axis[None, :])
    groups = (1, 1, 1, 0, 0, 0)
    dist, geom = jax.vmap(lambda p: mjx.ray(m, d, p, axis, geomgroup=groups))(starts)
    obj = jnp.where(geom >= 0, t.geom_object[jnp.maximum(geom, 0)], -1)
    target = obj[0]
    hit_ok = (obj == target) & (dist >= 0) & (target >= 0)
    ok = attraction.seal_from_rays(dist, hit_ok, params) & (target >= 0)
    if params.magnetic:
        ok &= t.ferromagnetic[jnp.maximum(target, 0)]
    return jnp.where(ok, target, -1)


def _attraction_force(t: _Tables, d: mjx.Data, inp: RolloutInput, sealed, on,
                      params: attraction.AttractionParams):
    """``xfrc_applied`` ``[nbody, 6]`` of the attraction (zero unless sealed and touching)."""
    _, fingers = _contact_flags(t, d)
    idx = jnp.maximum(sealed, 0)
    touching = fingers[0, idx] & (sealed >= 0) & on
    rot = quat_to_matrix(inp.mocap_quat)
    force = -params.max_force * rot[:, 2] * touching
    point = d.xpos[t.hand_body]
    body = t.obj_body[idx]
    xfrc = jnp.zeros_like(d.xfrc_applied)
    xfrc = xfrc.at[body, :3].add(force)
    xfrc = xfrc.at[body, 3:].add(jnp.cross(point - d.xipos[body], force))
    xfrc = xfrc.at[t.hand_body, :3].add(-force)
    xfrc = xfrc.at[t.hand_body, 3:].add(jnp.cross(point - d.xipos[t.hand_body], -force))
    return xfrc


def _rollout_one(m: mjx.Model, inp: RolloutInput, *, t: _Tables, config: SimConfig,
                 params: attraction.AttractionParams | None) -> Summary:
    """One rollout (written for a single grasp; vmapped by the caller)."""
    ph = phase_steps(config)
    a1 = ph["approach"][1]
    close_end = ph["close"][1] - 1
    # MJX moves the mocap body itself but places its children from the model's body_pos and
    # body_quat, so the (constant) grasp pose also goes into those fields of this rollout.
    mb = t.mocap_body
    m = m.replace(body_pos=m.body_pos.at[mb].set(inp.mocap_pos),
                  body_quat=m.body_quat.at[mb].set(inp.mocap_quat))
    d = mjx.make_data(m)
    d = d.replace(qpos=inp.qpos0, mocap_pos=inp.mocap_pos[None, :],
                  mocap_quat=inp.mocap_quat[None, :])
    nq = inp.qpos0.shape[0]

    def body(carry, s):
        d, touched, unstable, fingers_close, qpos_close, sealed, stop_z, stopped = carry
        ctrl, on = compliant_targets(s, inp.plan, stop_z, stopped, config=config)
        d = d.replace(ctrl=ctrl)
        if params is not None:
            d = d.replace(xfrc_applied=_attraction_force(t, d, inp, sealed, on, params))
        d = mjx.step(m, d)
        touch, fingers = _contact_flags(t, d)
        touched = touched | ((s < a1) & touch)
        if config.compliant_approach:
            force = approach_force(d.qfrc_constraint[t.arm_dofadr])
            stop_now = (s < a1) & ~stopped & (force > config.approach_force_limit)
            stop_z = jnp.where(stop_now, d.qpos[t.arm_qadr[2]], stop_z)
            stopped = stopped | stop_now
        at_close = s == close_end
        fingers_close = jnp.where(at_close, fingers, fingers_close)
        qpos_close = jnp.where(at_close, d.qpos, qpos_close)
        bad = (~jnp.all(jnp.isfinite(d.qpos)) | ~jnp.all(jnp.isfinite(d.qvel))
               | (jnp.max(jnp.abs(d.qvel)) > config.max_speed))
        carry = (d, touched, unstable | bad, fingers_close, qpos_close, sealed, stop_z, stopped)
        return carry, None

    carry = (d, jnp.array(False), jnp.array(False),
             jnp.zeros((t.num_fingers, t.num_objects), bool), jnp.zeros(nq, d.qpos.dtype),
             jnp.array(-1, jnp.int32), jnp.zeros((), d.qpos.dtype), jnp.array(False))
    carry, _ = jax.lax.scan(body, carry, jnp.arange(0, a1, dtype=jnp.int32))
    if params is not None:
        carry = carry[:5] + (_seal(t, m, carry[0], inp, params),) + carry[6:]
    carry, _ = jax.lax.scan(body, carry, jnp.arange(a1, config.num_steps, dtype=jnp.int32))
    d, touched, unstable, fingers_close, qpos_close = carry[:5]
    return Summary(
        feasible=inp.feasible,
        unstable=unstable,
        approach_contact=touched,
        finger_contact=fingers_close,
        obj_start=_obj_pos(t, inp.qpos0),
        obj_close=_obj_pos(t, qpos_close),
        obj_end=_obj_pos(t, d.qpos),
        hand_close=_hand_pos(t, inp, qpos_close),
        hand_end=_hand_pos(t, inp, d.qpos),
    )


@functools.lru_cache(maxsize=32)
def _compiled(topology: tuple, gripper: GripperSpec, config: SimConfig, model_axes_key: tuple,
              tables_id: int):
    """Jitted ``(model, inputs [B?, K]) -> Summary`` for one topology (cached)."""
    tables, model_axes = _TABLES[tables_id], _AXES[model_axes_key]
    params = attraction.params_for(gripper=gripper)
    one = functools.partial(_rollout_one, t=tables, config=config, params=params)
    over_grasps = jax.vmap(one, in_axes=(None, 0))
    if model_axes is None:
        return jax.jit(over_grasps)
    return jax.jit(jax.vmap(over_grasps, in_axes=(model_axes, 0)))


_TABLES: dict[int, _Tables] = {}
_AXES: dict[tuple, object] = {(): None}


def _tables_for(topology: tuple, gripper: GripperSpec, config: SimConfig, sim: SimModel) -> int:
    key = hash((topology, gripper, config))
    if key not in _TABLES:
        _TABLES[key] = _Tables(sim)
    return key


@functools.lru_cache(maxsize=64)
def _put_model(sim: SimModel) -> mjx.Model:
    """``mjx.put_model`` with the one size-dependent static field made size-independent.

    ``_impl.geom_rbound_hfield`` (static NumPy, used only for heightfield collisions, which
    these scenes do not have) holds geom bounding radii; zeroing it lets scenes of one
    topology but different sizes share the compiled rollout.
    """
    mx = mjx.put_model(sim.model)
    impl = mx._impl
    if hasattr(impl, "geom_rbound_hfield") and not np.any(
            np.asarray(sim.model.geom_type) == 1):  # mjGEOM_HFIELD
        impl = impl.replace(geom_rbound_hfield=np.zeros_like(impl.geom_rbound_hfield))
        mx = mx.replace(_impl=impl)
    return mx


def _inputs(prep: Prepared) -> RolloutInput:
    return RolloutInput(
        qpos0=jnp.asarray(prep.qpos0, jnp.float32),
        mocap_pos=jnp.asarray(prep.mocap_pos, jnp.float32),
        mocap_quat=jnp.asarray(prep.mocap_quat, jnp.float32),
        feasible=jnp.asarray(prep.feasible),
        plan=prep.plan,
    )


def _stack_models(models: Sequence[mjx.Model]):
    """Stacks MJX models of one topology; returns (batched model, in_axes tree)."""
    leaves0, treedef = jax.tree.flatten(models[0])
    all_leaves = [jax.tree.flatten(mx)[0] for mx in models]
    for i, leaves in enumerate(all_leaves[1:], 1):
        if len(leaves) != len(leaves0) or any(
                np.shape(a) != np.shape(b) for a, b in zip(leaves, leaves0)):
            raise ValueError(f"scene: scene {i} does not have the topology of scene 0 (object "
                             "geoms must match in number, kind and order)")
    out, axes = [], []
    for j, leaf in enumerate(leaves0):
        column = [leaves[j] for leaves in all_leaves]
        same = all(np.array_equal(np.asarray(c), np.asarray(leaf)) for c in column[1:])
        out.append(leaf if same else jnp.stack(column))
        axes.append(None if same else 0)
    return jax.tree.unflatten(treedef, out), jax.tree.unflatten(treedef, axes)


class Evaluator:
    """Rolls out batches of grasps on one scene in MJX with a cached, compiled function.

    Built by :func:`make_evaluator`; call it with ``Grasps [K]`` to get ``Outcomes [K]``.
    Attributes: ``scene``, ``gripper``, ``config``, ``target``, ``sim`` (the host model),
    ``model`` (the ``mjx.Model``) and ``rollout`` (the jitted ``(model, RolloutInput [K]) ->
    Summary [K]``).
    """

    def __init__(self, scene: SceneSpec, gripper: GripperSpec, config: SimConfig,
                 target: int | None):
        self.scene, self.gripper, self.config, self.target = scene, gripper, config, target
        self.sim = get_sim_model(scene, gripper=gripper, config=config, sensors=False,
                                 mjx=True)
        self.model = _put_model(self.sim)
        topo = topology_key(scene)
        tid = _tables_for(topo, gripper, config, self.sim)
        self.rollout = _compiled(topo, gripper, config, (), tid)

    def __call__(self, grasps: Grasps) -> Outcomes:
        """Outcomes ``[K]`` of grasps ``[K]`` on the evaluator's scene."""
        prep = prepare(self.sim, self.scene, grasps, gripper=self.gripper, config=self.config)
        with jax.numpy_rank_promotion("allow"):  # MJX's internals broadcast implicitly
            summary = self.rollout(self.model, _inputs(prep))
        return _classify_jit(summary, self.config, self.target)


@functools.partial(jax.jit, static_argnames=("config", "target"))
def _classify_jit(summary: Summary, config: SimConfig, target: int | None) -> Outcomes:
    return classify(summary, config=config, target=target)


def make_evaluator(scene: SceneSpec, *, gripper: GripperSpec, config: SimConfig | None = None,
                   target: int | None = None) -> Evaluator:
    """An MJX evaluator for one scene, compiled once per (scene topology, gripper, config).

    Args:
      scene: the scene.
      gripper: the gripper.
      config: the protocol (default ``configs/sim.yaml``).
      target: object index whose lift counts (None: any object).
    Returns:
      :class:`Evaluator`; ``evaluator(grasps [K]) -> Outcomes [K]``. The first call for a
      new K compiles (about 20-60 s on 2 CPU cores); later calls reuse it.
    """

    config = default_config() if config is None else config
    return Evaluator(scene, gripper, config, target)


def evaluate_mjx(scene: SceneSpec | Sequence[SceneSpec], grasps: Grasps, *,
                 gripper: GripperSpec, config: SimConfig, target: int | None) -> Outcomes:
    """MJX backend of :func:`jaxgrasp.sim.evaluate` (grasps ``[K]`` or ``[B, K]``)."""
    if not isinstance(scene, (list, tuple)):
        return make_evaluator(scene, gripper=gripper, config=config, target=target)(grasps)
    scenes = list(scene)
    sims = [get_sim_model(s, gripper=gripper, config=config, sensors=False, mjx=True)
            for s in scenes]
    models = [_put_model(sim) for sim in sims]
    # Scenes batch together when their MJX models have the same structure: the same geom
    # kinds (topology_key), the same static fields (MJX keeps a mesh's convex data as static
    # NumPy metadata, so meshes of other sizes differ here) and the same array shapes. Each
    # such group is one stacked rollout.
    groups: dict = {}
    for i, (s, mx) in enumerate(zip(scenes, models)):
        key = (topology_key(s), jax.tree.structure(mx),
               tuple(np.shape(a) for a in jax.tree.leaves(mx)))
        groups.setdefault(key, []).append(i)
    groups = {key: np.asarray(members) for key, members in groups.items()}
    outs = [_evaluate_stacked([scenes[i] for i in members], [sims[i] for i in members],
                              [models[i] for i in members],
                              jax.tree.map(lambda x, m=members: x[m], grasps), key,
                              gripper=gripper, config=config, target=target)
            for key, members in groups.items()]
    # back to the scenes' order: group by group, then the inverse of that permutation
    inverse = np.argsort(np.concatenate(list(groups.values())))
    return jax.tree.map(lambda *xs: jnp.concatenate(xs)[inverse], *outs)


def _evaluate_stacked(scenes: list, sims: list, models: list, grasps: Grasps, topo: tuple, *,
                      gripper: GripperSpec, config: SimConfig, target: int | None) -> Outcomes:
    """One stacked rollout over scenes whose models share their structure (``topo``)."""
    batched, axes = _stack_models(models)
    axes_key = ("batched", hash(tuple(jax.tree.leaves(
        jax.tree.map(lambda a: -1 if a is None else a, axes, is_leaf=lambda x: x is None)))))
    _AXES[axes_key] = axes
    tid = _tables_for(topo, gripper, config, sims[0])
    fn = _compiled(topo, gripper, config, axes_key, tid)
    preps = [prepare(sim, s, jax.tree.map(lambda x, b=b: x[b], grasps), gripper=gripper,
                     config=config)
             for b, (sim, s) in enumerate(zip(sims, scenes))]
    inputs = jax.tree.map(lambda *xs: jnp.stack(xs), *[_inputs(p) for p in preps])
    with jax.numpy_rank_promotion("allow"):  # MJX's internals broadcast implicitly
        summary = fn(batched, inputs)
    return _classify_jit(summary, config, target)
