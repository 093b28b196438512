"""The scene + gripper model shared by both backends, settled once per scene."""

from __future__ import annotations

import dataclasses
import functools
import math

import mujoco
import numpy as np

from jaxgrasp.grippers import GripperKind, GripperSpec
from jaxgrasp.scene.build import build_spec
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim.config import SimConfig
from jaxgrasp.sim.grippers_mjcf import GripperLayout, add_gripper

__all__ = ["SimModel", "get_sim_model", "topology_key"]

_PRISM_SIDES = 16
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


@dataclasses.dataclass(frozen=True, eq=False)
class SimModel:
    """A compiled scene with the gripper, and where things are in it (NumPy, host side).

    Attributes:
      model: the MjModel (contact sensors included when built for the C path).
      layout: gripper part names.
      num_objects: n.
      obj_qadr: ``[n]`` qpos address of each object's free joint.
      obj_dofadr: ``[n]`` dof address of each object's free joint.
      obj_body: ``[n]`` body id of each object.
      arm_qadr: ``[3]`` qpos addresses of the hand slides.
      arm_dofadr: ``[3]`` dof addresses of the hand slides (the compliant approach reads
        ``qfrc_constraint`` there).
      finger_qadr: ``[J]`` qpos addresses of ``layout.finger_joints``.
      hand_body: body id of the hand.
      geom_object: ``[ngeom]`` object index of a geom or -1.
      geom_finger: ``[ngeom]`` finger index (the cup/plate is finger 0) or -1.
      geom_gripper: ``[ngeom]`` bool, gripper geoms.
      geom_table: ``[ngeom]`` bool, the table.
      ferromagnetic: ``[n]`` bool.
      init_qpos: ``[nq]`` settled scene with the gripper slides at 0.
      num_fingers: rows of ``Summary.finger_contact``.
      sensor_hand: ``[n + 1]`` sensordata index of "hand touches object i" (last: table),
        or None without sensors.
      sensor_finger: ``[F, n]`` sensordata index of "finger f touches object i", or None.
    """

    model: mujoco.MjModel
    layout: GripperLayout
    num_objects: int
    obj_qadr: np.ndarray
    obj_dofadr: np.ndarray
    obj_body: np.ndarray
    arm_qadr: np.ndarray
    arm_dofadr: np.ndarray
    finger_qadr: np.ndarray
    hand_body: int
    geom_object: np.ndarray
    geom_finger: np.ndarray
    geom_gripper: np.ndarray
    geom_table: np.ndarray
    ferromagnetic: np.ndarray
    init_qpos: np.ndarray
    num_fingers: int
    sensor_hand: np.ndarray | None
    sensor_finger: np.ndarray | None


def _cylinders_to_prisms(spec: mujoco.MjSpec) -> None:
    """Replaces object cylinders by 16-sided convex prisms (MJX has no box-cylinder test)."""
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_CYLINDER:
            continue
        r, h = float(geom.size[0]), float(geom.size[1])
        # Same cross-section area as the disc.
        rr = r * math.sqrt(math.pi / (_PRISM_SIDES * 0.5 * math.sin(2 * math.pi / _PRISM_SIDES)))
        a = np.linspace(0, 2 * np.pi, _PRISM_SIDES, endpoint=False)
        ring = np.stack([rr * np.cos(a), rr * np.sin(a)], -1)
        verts = np.concatenate([np.c_[ring, np.full(_PRISM_SIDES, -h)],
                                np.c_[ring, np.full(_PRISM_SIDES, h)]])
        mesh_name = f"{geom.name}_prism"
        spec.add_mesh(name=mesh_name, uservert=verts.ravel().tolist())
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh_name


def topology_key(scene: SceneSpec) -> tuple:
    """Scenes with equal keys give models of the same structure (batchable in MJX)."""
    return tuple(tuple(g.kind for g in p.spec.geoms) for p in scene.objects)


def _add_contact_sensors(spec: mujoco.MjSpec, layout: GripperLayout, n: int) -> None:
    found = [1, 0, 1]  # data="found", reduce none, num 1
    c = mujoco.mjtSensor.mjSENS_CONTACT
    for i in range(n):
        spec.add_sensor(name=f"touch_hand_obj{i}", type=c, objtype=mujoco.mjtObj.mjOBJ_XBODY,
                        objname="gripper_hand", reftype=mujoco.mjtObj.mjOBJ_BODY,
                        refname=f"object{i}", intprm=found)
    spec.add_sensor(name="touch_hand_table", type=c, objtype=mujoco.mjtObj.mjOBJ_XBODY,
                    objname="gripper_hand", reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="table",
                    intprm=found)
    if layout.finger_bodies:
        for f, body in enumerate(layout.finger_bodies):
            for i in range(n):
                spec.add_sensor(name=f"touch_f{f}_obj{i}", type=c,
                                objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=body,
                                reftype=mujoco.mjtObj.mjOBJ_BODY, refname=f"object{i}",
                                intprm=found)
    else:
        for i in range(n):
            spec.add_sensor(name=f"touch_f0_obj{i}", type=c, objtype=mujoco.mjtObj.mjOBJ_GEOM,
                            objname=layout.contact_geom, reftype=mujoco.mjtObj.mjOBJ_BODY,
                            refname=f"object{i}", intprm=found)


def _build(scene: SceneSpec, gripper: GripperSpec, config: SimConfig, *, sensors: bool,
           mjx: bool) -> SimModel:
    spec = build_spec(scene, timestep=config.timestep)
    spec.option.iterations = config.solver_iterations
    spec.option.ls_iterations = config.ls_iterations
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = config.impratio
    spec.option.integrator = _INTEGRATORS[config.integrator]
    if mjx:
        _cylinders_to_prisms(spec)
    layout = add_gripper(spec, gripper=gripper, config=config)
    for geom in spec.geoms:  # one contact softness everywhere (the mix is then exact)
        geom.solref = [config.contact_timeconst, 1.0]
        geom.solimp = [config.contact_dmin, max(config.contact_dmin, 0.99), 0.001, 0.5, 2.0]
        if geom.friction[0] <= 0:  # frictionless: a pyramid with mu = 0 is degenerate
            geom.condim = 1
    n = len(scene.objects)
    if sensors:
        _add_contact_sensors(spec, layout, n)
    model = spec.compile()
    name = lambda t, s: mujoco.mj_name2id(model, t, s)
    jnt = mujoco.mjtObj.mjOBJ_JOINT
    obj_joint = [name(jnt, f"object{i}_joint") for i in range(n)]
    obj_qadr = np.array([model.jnt_qposadr[j] for j in obj_joint], np.int64)
    obj_dofadr = np.array([model.jnt_dofadr[j] for j in obj_joint], np.int64)
    obj_body = np.array([name(mujoco.mjtObj.mjOBJ_BODY, f"object{i}") for i in range(n)],
                        np.int64)
    arm_qadr = np.array([model.jnt_qposadr[name(jnt, j)] for j in layout.arm_joints], np.int64)
    arm_dofadr = np.array([model.jnt_dofadr[name(jnt, j)] for j in layout.arm_joints],
                          np.int64)
    finger_qadr = np.array([model.jnt_qposadr[name(jnt, j)] for j in layout.finger_joints],
                           np.int64)
    hand_body = name(mujoco.mjtObj.mjOBJ_BODY, "gripper_hand")
    geom_object = np.full(model.ngeom, -1, np.int64)
    for i, b in enumerate(obj_body):
        geom_object[model.geom_bodyid == b] = i
    gripper_ids = [name(mujoco.mjtObj.mjOBJ_GEOM, g) for g in layout.gripper_geoms]
    geom_gripper = np.zeros(model.ngeom, bool)
    geom_gripper[gripper_ids] = True
    geom_finger = np.full(model.ngeom, -1, np.int64)
    if layout.finger_bodies:
        for f, body in enumerate(layout.finger_bodies):
            root = name(mujoco.mjtObj.mjOBJ_BODY, body)
            for g in gripper_ids:
                b = model.geom_bodyid[g]
                while b > 0 and b != root:
                    b = model.body_parentid[b]
                if b == root:
                    geom_finger[g] = f
        num_fingers = len(layout.finger_bodies)
    else:
        geom_finger[name(mujoco.mjtObj.mjOBJ_GEOM, layout.contact_geom)] = 0
        num_fingers = 1
    geom_table = np.zeros(model.ngeom, bool)
    geom_table[name(mujoco.mjtObj.mjOBJ_GEOM, "table")] = True
    data = mujoco.MjData(model)
    for _ in range(config.settle_steps):
        mujoco.mj_step(model, data)
    init_qpos = data.qpos.copy()
    init_qpos[arm_qadr] = 0.0
    if not np.all(np.isfinite(init_qpos)):
        raise ValueError("scene: the objects did not settle (NaN state); check the SceneSpec")
    sensor_hand = sensor_finger = None
    if sensors:
        adr = lambda s: int(model.sensor_adr[name(mujoco.mjtObj.mjOBJ_SENSOR, s)])
        sensor_hand = np.array([adr(f"touch_hand_obj{i}") for i in range(n)]
                               + [adr("touch_hand_table")], np.int64)
        sensor_finger = np.array([[adr(f"touch_f{f}_obj{i}") for i in range(n)]
                                  for f in range(num_fingers)], np.int64).reshape(num_fingers, n)
    ferro = np.array([p.spec.ferromagnetic for p in scene.objects], bool)
    return SimModel(
        model=model, layout=layout, num_objects=n, obj_qadr=obj_qadr, obj_dofadr=obj_dofadr,
        obj_body=obj_body, arm_qadr=arm_qadr, arm_dofadr=arm_dofadr, finger_qadr=finger_qadr,
        hand_body=hand_body,
        geom_object=geom_object, geom_finger=geom_finger, geom_gripper=geom_gripper,
        geom_table=geom_table, ferromagnetic=ferro, init_qpos=init_qpos,
        num_fingers=num_fingers, sensor_hand=sensor_hand, sensor_finger=sensor_finger,
    )


@functools.lru_cache(maxsize=64)
def get_sim_model(scene: SceneSpec, *, gripper: GripperSpec, config: SimConfig,
                  sensors: bool = True, mjx: bool = False) -> SimModel:
    """The (cached) :class:`SimModel` of a scene and gripper.

    Args:
      scene: the scene (hashable).
      gripper: the gripper.
      config: the protocol (timestep, solver, gains).
      sensors: add the contact sensors that the C path reads (MJX cannot load them).
      mjx: MJX-compatible geometry (cylinders become 16-sided prisms of equal area).
    Returns:
      the model and its index tables.
    """
    if not scene.objects:
        raise ValueError("scene: a SceneSpec with at least one object is needed")
    if gripper.kind == GripperKind.THREE_FINGER and gripper.max_spread < 0:
        raise ValueError("gripper: max_spread must be >= 0")
    return _build(scene, gripper, config, sensors=sensors, mjx=mjx)
