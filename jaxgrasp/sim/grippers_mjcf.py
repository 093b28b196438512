"""Gripper models built with ``mujoco.MjSpec`` from boxes, one per :class:`GripperKind`.

How the hand moves (the choice made for both backends): a mocap body ``gripper_mocap`` is
placed once per rollout at the grasp pose and never moves; its child ``gripper_hand`` has
three slide joints along the mocap (= grasp) frame's x, y, z axes, driven by stiff,
force-limited position servos, with gravity compensation on every gripper body. The
approach is a ramp of the z slide, the lift a ramp of the three slides towards
``R^T (0, 0, lift_height)``. So the hand is a dynamic body with real velocities (friction
at the pads sees the relative motion), no weld constraint is needed, and the per-rollout
orientation is a mocap pose, which is a control input on both the C path
(``mjSTATE_MOCAP_QUAT``) and in MJX (``Data.mocap_quat``).

Hand frame = grasp frame when the slides are at 0: origin between the fingertip contacts,
+z approach, +x closing axis (finger 1 at -x, finger 2 at +x). Every gripper geom is a box
in geom group 3 (the attraction model casts rays at groups 0-2 only), and has a material.

Kinds:
  parallel_jaw: two slide fingers (pads = the finger boxes, friction ``GripperSpec.friction``)
    with position servos whose force is limited to ``max_force``; the servo target lies
    ``close_overshoot`` beyond full closure so that the limit binds on any object.
  three_finger: Barrett-like (BH8); a thumb at +x and two fingers at -x on spread hinges (one
    spread joint drives both through a joint equality), knuckles at 3/4 of the palm's half
    width. Each finger has two links on two hinges: the proximal link (60 % of
    ``finger_length``) on the actuated flexion hinge (torque limit ``max_force *
    finger_length``, the thumb twice that), which bends outwards past straight (to -0.8 rad)
    for wide openings, and the distal link (40 %) on its own hinge at the proximal link's
    tip, at rest bent inwards by 30 degrees (the lower end of its range; its travel is 1 rad
    beyond). The flexion target lies 0.8 rad beyond the open angle (a finger driven on to
    full flexion slides over a round object). Coupling and breakaway as in the BH8 (one
    motor per finger, the distal link coupled to the proximal one at a fixed ratio, and the
    TorqueSwitch letting the distal link wind on once the proximal one is stopped), built
    from two fixed tendons per finger (:func:`_barrett_drive`): the motor is a
    force-limited servo on ``drive = q_p + g q_d``; the coupling is ``clutch = q_d - c q_p``
    (c = 0.344, the BH8-280's 48 / 140 degrees) held by dry friction (``frictionloss``),
    which slips at the breakaway force; the worm gear's self-locking is dry friction on the
    proximal hinge. The pre-grasp puts every distal link at its rest bend (30 degrees, the
    lower end of its range; the planners' hand boxes, ``jaxgrasp.grippers``, assume it),
    and the coupling carries it on from there. The distal link is as heavy as the proximal
    one (``finger_mass``), its hinge has 5x the proximal armature and the same damping: a
    light, free-swinging distal link made the fingers chatter (more sim_unstable rollouts,
    MJX and C apart). Measured on the hand probe (``experiments/seed004_hand_probe.py``:
    216 top and side grasps on spheres, cylinders and boxes, development seeds 0-2, MuJoCo
    C, papers' / strict rule): the former hand (the distal link on its own weak servo,
    10 % of the proximal torque, no coupling) 192 / 178; coupled with distal gear g = 1 and
    no worm friction, breakaway 0.3: 191 / 148 (the distal link keeps winding during the
    lift, and the object slips); at breakaway 0.5 and 0.8 the clutch's friction made 13 and
    31 of the 108 top grasps unstable; g = 0.3, breakaway 0.5: 184 / 165 (g = 0.2: 190 /
    171), with worm friction 0.3: 193 / 183 (g = 0.5: 190 / 181; g = 1, breakaway 0.3:
    192 / 177), with worm friction 0.5: 196 / 183, and with the clutch's friction made soft
    (``_CLUTCH_TIMECONST``): 207 / 184 (this hand; its standing cylinders from the top 32 of
    36 against the former hand's 21, under the papers' rule). A strong distal drive wraps
    round objects below their equator but pushes fingertip grasps off, so it stays weak.
  vacuum / magnetic: a cup or plate box of half-side 0.886 ``cup_radius`` (the disc's area)
    at z in [-0.005, 0]; the attraction is an applied force (``jaxgrasp.sim.attraction``).
  expandable: three jaws at 0/120/240 degrees on radial slides, pushed outwards with a
    force-limited servo inside a bore.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from jaxgrasp.grippers import GripperKind, GripperSpec
from jaxgrasp.sim.config import SimConfig

__all__ = [
    "GRIPPER_GEOM_GROUP", "GripperLayout", "add_gripper", "finger_controls", "hand_corners",
]

GRIPPER_GEOM_GROUP = 3
_PARK_HEIGHT = 2.0  # where the mocap waits while the scene settles
_BOX = mujoco.mjtGeom.mjGEOM_BOX
_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_BARRETT_BEND = math.radians(30.0)
_BARRETT_SQUEEZE = 0.8  # rad: flexion target beyond the open angle (torque limit there)
_BARRETT_OPEN = 0.8  # rad: how far a finger bends outwards past straight
_BARRETT_DISTAL_TRAVEL = 1.0  # rad: how far the distal link curls in beyond its rest bend
# BH8-280: the distal joint turns 48 degrees while the proximal one turns 140 (0.84 / 2.44
# rad in Barrett's own joint ranges): the fixed ratio of the finger's cable coupling.
_BARRETT_COUPLING = 0.344
# The TorqueSwitch's breakaway, as a fraction of the drive's force limit: the clutch (dry
# friction on the coupling tendon) slips once the drive pushes harder than this on a
# stalled proximal link, and the distal link winds on with the rest of the drive's force.
_BARRETT_BREAKAWAY = 0.5
# The share of the drive's force that reaches the distal link (the drive tendon's weight on
# the distal hinge): a strong distal drive pushes fingertip grasps off (see the docstring).
_BARRETT_DISTAL_GEAR = 0.3
# The worm gear's self-locking, as dry friction on the proximal hinge (a fraction of the
# drive's force limit): an object pushing on a stalled finger does not drive it back.
_BARRETT_WORM_FRICTION = 0.5
# The clutch's dry friction is soft (MuJoCo solref time constant and solimp width of its
# constraint): at the default (0.02 s, 0.9-0.95) the jammed fingers of thin, flat objects
# made 9 of 18 development grasps unstable (0.008 s, 0.95: 14), at 0.05 s, 0.7-0.75 2 of
# 18 but the test's cylinder top grasp 5 mm off centre too; at 0.1 s, 0.5-0.55 2 of 18 (the
# former hand 3). The price: the clutch creeps, and in free space the distal link turns by
# 0.56 (fingers) and 0.69 (thumb) rad per proximal radian instead of 0.344 (0.72 and 0.95
# with no clutch at all).
_CLUTCH_TIMECONST = 0.1
_CLUTCH_IMPEDANCE = 0.5


@dataclasses.dataclass(frozen=True)
class GripperLayout:
    """Names of the gripper's parts in the model (resolved to ids after compiling).

    Attributes:
      kind: the gripper kind.
      arm_joints: the three hand slides (x, y, z of the grasp frame).
      finger_joints: joints whose initial value is set at the pre-grasp (finger order).
      finger_bodies: root body of each finger (contact bookkeeping), empty for surface
        grippers (the cup/plate is the hand body itself).
      gripper_geoms: every gripper geom.
      contact_geom: the cup or plate geom (surface grippers), else "".
      num_finger_actuators: actuators after the three arm servos.
    """

    kind: GripperKind
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    finger_bodies: tuple[str, ...]
    gripper_geoms: tuple[str, ...]
    contact_geom: str
    num_finger_actuators: int


def _geom(body, name, size, pos, gripper: GripperSpec, mass: float, quat=(1.0, 0, 0, 0)):
    return body.add_geom(
        name=name, type=_BOX, size=list(size), pos=list(pos), quat=list(quat),
        mass=float(mass), friction=[gripper.friction, 0.005, 0.0001], condim=4,
        group=GRIPPER_GEOM_GROUP, material="gripper_material",
    )


def _servo(spec, name, joint, kp, lo, hi, force, kv=0.0):
    spec.add_actuator(
        name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[kp] + [0.0] * 9, biasprm=[0.0, -kp, -kv] + [0.0] * 7,
        ctrllimited=True, ctrlrange=[lo, hi], forcelimited=True, forcerange=[-force, force],
    )


def _palm(hand, gripper: GripperSpec, face_z: float, mass: float, geoms: list[str]):
    px, py, pz = gripper.palm_size
    _geom(hand, "gripper_palm", (px / 2, py / 2, pz / 2), (0, 0, face_z - pz / 2), gripper,
          mass)
    geoms.append("gripper_palm")


def add_gripper(spec: mujoco.MjSpec, *, gripper: GripperSpec,
                config: SimConfig) -> GripperLayout:
    """Adds the gripper (mocap, hand slides, fingers, servos) to a scene's MjSpec.

    Args:
      spec: the scene spec (``jaxgrasp.scene.build.build_spec``); modified in place.
      gripper: the gripper.
      config: servo gains and finger masses.
    Returns:
      the :class:`GripperLayout` naming the parts.
    """
    spec.compiler.degree = False  # hinge ranges below are radians (the scene has no angles)
    spec.add_material(name="gripper_material", rgba=[0.2, 0.3, 0.9, 1.0])
    mocap = spec.worldbody.add_body(name="gripper_mocap", mocap=True, pos=[0, 0, _PARK_HEIGHT])
    hand = mocap.add_body(name="gripper_hand", gravcomp=1.0)
    arm_joints = ("gripper_x", "gripper_y", "gripper_z")
    for name, axis in zip(arm_joints, np.eye(3)):
        hand.add_joint(name=name, type=_SLIDE, axis=list(axis), armature=0.01)
        # Damping in the servo (explicit), not in the joint: Euler's implicit joint damping
        # is applied after the constraint solve and lets a pinched object creep.
        _servo(spec, f"{name}_servo", name, config.arm_stiffness, -1.0, 1.0,
               config.arm_force_limit, kv=config.arm_damping)
    kind = gripper.kind
    geoms: list[str] = []
    finger_joints: list[str] = []
    finger_bodies: list[str] = []
    contact_geom = ""
    n_fingers = 0
    nf_mass = config.finger_mass
    if kind in (GripperKind.PARALLEL_JAW, GripperKind.EXPANDABLE):
        face_z = gripper.pad_height / 2 - gripper.finger_depth
        _palm(hand, gripper, face_z, max(gripper.mass - 3 * nf_mass, 0.05), geoms)
        if kind == GripperKind.PARALLEL_JAW:
            angles = (math.pi, 0.0)  # finger 1 at -x, finger 2 at +x
            lo, hi = gripper.min_width / 2, gripper.max_width / 2
            ctrl_lo, ctrl_hi = lo - config.close_overshoot, hi
        else:
            angles = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
            lo, hi = gripper.min_width / 2, gripper.max_width / 2
            ctrl_lo, ctrl_hi = lo, hi + config.close_overshoot
        kp = gripper.max_force / config.close_overshoot
        t = gripper.finger_thickness
        for k, a in enumerate(angles):
            axis = [math.cos(a), math.sin(a), 0.0]
            quat = [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]
            body = hand.add_body(name=f"gripper_finger{k + 1}", gravcomp=1.0)
            joint = f"gripper_finger{k + 1}_joint"
            body.add_joint(name=joint, type=_SLIDE, axis=axis, range=[lo, hi], limited=True,
                           damping=config.finger_damping, armature=0.001)
            # Parallel jaw: the inner face is at radius q; expandable: the outer face.
            offset = t / 2 if kind == GripperKind.PARALLEL_JAW else -t / 2
            pos = [offset * axis[0], offset * axis[1], gripper.pad_height / 2
                   - gripper.finger_depth / 2]
            gname = f"gripper_finger{k + 1}_geom"
            _geom(body, gname, (t / 2, gripper.pad_width / 2, gripper.finger_depth / 2), pos,
                  gripper, nf_mass, quat)
            geoms.append(gname)
            finger_joints.append(joint)
            finger_bodies.append(body.name)
            _servo(spec, f"gripper_finger{k + 1}_servo", joint, kp, ctrl_lo, ctrl_hi,
                   gripper.max_force)
            n_fingers += 1
        for i in range(len(angles)):
            for j in range(i + 1, len(angles)):
                spec.add_exclude(bodyname1=f"gripper_finger{i + 1}",
                                 bodyname2=f"gripper_finger{j + 1}")
    elif kind in (GripperKind.VACUUM, GripperKind.MAGNETIC):
        half = 0.886 * gripper.cup_radius
        px, py, pz = gripper.palm_size
        _geom(hand, "gripper_palm", (px / 2, py / 2, pz / 2), (0, 0, -0.005 - pz / 2), gripper,
              gripper.mass * 0.8)
        _geom(hand, "gripper_cup", (half, half, 0.0025), (0, 0, -0.0025), gripper,
              gripper.mass * 0.2)
        geoms += ["gripper_palm", "gripper_cup"]
        contact_geom = "gripper_cup"
    elif kind == GripperKind.THREE_FINGER:
        n_fingers = _add_barrett(spec, hand, gripper, config, geoms, finger_joints,
                                 finger_bodies)
    else:  # pragma: no cover - GripperSpec validates the kind
        raise ValueError(f"gripper: unsupported kind {kind!r}")
    return GripperLayout(
        kind=kind, arm_joints=arm_joints, finger_joints=tuple(finger_joints),
        finger_bodies=tuple(finger_bodies), gripper_geoms=tuple(geoms),
        contact_geom=contact_geom, num_finger_actuators=n_fingers,
    )


def _barrett_base(gripper: GripperSpec) -> float:
    """|x| of the finger hinges: 3/4 of the palm's half width (wider openings than the
    straight fingers' bend them outwards, to -_BARRETT_OPEN)."""
    return min(0.75 * gripper.palm_size[0] / 2, gripper.max_width / 2)


def _add_barrett(spec, hand, gripper: GripperSpec, config: SimConfig, geoms, finger_joints,
                 finger_bodies) -> int:
    """Palm, spread joints and three bent fingers of the Barrett-like hand."""
    length = gripper.finger_length if gripper.finger_length > 0 else gripper.finger_depth
    proximal, distal = 0.6 * length, 0.4 * length
    t = gripper.finger_thickness
    _palm(hand, gripper, 0.0, max(gripper.mass - 3 * 2 * config.finger_mass, 0.1), geoms)
    base = _barrett_base(gripper)
    y_off = gripper.palm_size[1] / 4
    # Finger k: hinge at (x, y, 0) on the palm face; flexion about the finger's local y axis
    # turns the finger towards +x (its local frame is rotated by yaw about z).
    placements = [(-base, -y_off, 0.0), (-base, y_off, 0.0), (base, 0.0, math.pi)]
    torque = gripper.max_force * length
    distal_range = [_BARRETT_BEND, _BARRETT_BEND + _BARRETT_DISTAL_TRAVEL]
    for k, (x, y, yaw) in enumerate(placements):
        parent = hand
        if k < 2:
            parent = hand.add_body(name=f"gripper_spread{k + 1}", pos=[x, y, 0.0],
                                   gravcomp=1.0)
            sj = f"gripper_spread{k + 1}_joint"
            sign = 1.0 if k == 0 else -1.0
            parent.add_joint(name=sj, type=_HINGE, axis=[0, 0, sign],
                             range=[0.0, max(gripper.max_spread, 1e-3)], limited=True,
                             damping=0.5, armature=0.001)
            _geom(parent, f"gripper_spread{k + 1}_geom", (0.008, 0.008, 0.004),
                  (0, 0, -0.004), gripper, 0.01)
            geoms.append(f"gripper_spread{k + 1}_geom")
            pos = [0.0, 0.0, 0.0]
        else:
            pos = [x, y, 0.0]
        quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        body = parent.add_body(name=f"gripper_finger{k + 1}", pos=pos, quat=quat, gravcomp=1.0)
        joint = f"gripper_finger{k + 1}_joint"
        body.add_joint(name=joint, type=_HINGE, axis=[0, 1, 0], range=[-_BARRETT_OPEN, 2.4],
                       limited=True, damping=config.finger_damping * 0.004, armature=0.001)
        # Inner faces (towards the object) pass through the hinges and the fingertip.
        gname = f"gripper_finger{k + 1}_proximal"
        _geom(body, gname, (t / 2, gripper.pad_width / 2, proximal / 2),
              (-t / 2, 0, proximal / 2), gripper, config.finger_mass)
        # The distal link: its own hinge at the end of the proximal link's inner face, at
        # rest bent by _BARRETT_BEND (the lower end of its range).
        tip = body.add_body(name=f"gripper_finger{k + 1}_tip", pos=[0.0, 0.0, proximal],
                            gravcomp=1.0)
        djoint = f"gripper_finger{k + 1}_distal_joint"
        tip.add_joint(name=djoint, type=_HINGE, axis=[0, 1, 0], range=distal_range,
                      limited=True, damping=config.finger_damping * 0.004,
                      armature=0.005)
        dname = f"gripper_finger{k + 1}_distal"
        _geom(tip, dname, (t / 2, gripper.pad_width / 2, distal / 2), (-t / 2, 0, distal / 2),
              gripper, config.finger_mass)
        geoms += [gname, dname]
        finger_joints.append(joint)
        finger_bodies.append(body.name)
        # The thumb opposes two fingers: twice their torque, so the object is not pushed.
        limit = (torque if k < 2 else 2.0 * torque) / (
            1.0 + _BARRETT_COUPLING * _BARRETT_DISTAL_GEAR)
        _barrett_drive(spec, k + 1, joint, djoint, limit)
    for k in range(3):
        finger_joints.append(f"gripper_finger{k + 1}_distal_joint")
    # One spread actuator; the second spread hinge follows through a joint equality.
    spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1="gripper_spread2_joint",
                      name2="gripper_spread1_joint", data=[0, 1, 0, 0, 0] + [0.0] * 7)
    _servo(spec, "gripper_spread_servo", "gripper_spread1_joint", 20.0, 0.0,
           max(gripper.max_spread, 1e-3), 5.0)
    finger_joints.append("gripper_spread1_joint")
    finger_joints.append("gripper_spread2_joint")
    links = [f"gripper_finger{i + 1}{part}" for i in range(3) for part in ("", "_tip")]
    for i, a in enumerate(links):
        for b in links[i + 1:]:
            if b != f"{a}_tip":  # a parent and its child never collide anyway
                spec.add_exclude(bodyname1=a, bodyname2=b)
    for i in range(2):  # a finger bent outwards turns its knuckle corner into the palm
        spec.add_exclude(bodyname1="gripper_hand", bodyname2=f"gripper_finger{i + 1}")
    return 4


def _barrett_drive(spec, finger: int, joint: str, djoint: str, force: float) -> None:
    """One finger's BH8 drive: a motor on both links, their coupling and its breakaway.

    The motor is a force-limited position servo (force limit ``F_max = force``) on the fixed
    tendon ``drive = q_p + g q_d`` (proximal and distal hinge angles, g =
    ``_BARRETT_DISTAL_GEAR``): its force ``F`` turns the proximal link with F and the distal
    one with g F. The coupling is a second fixed tendon ``clutch = q_d - c q_p`` (c =
    ``_BARRETT_COUPLING``) with dry friction (``frictionloss``) ``f_b = b g F_max`` (b =
    ``_BARRETT_BREAKAWAY``): while the friction holds, the links turn together at the BH8's
    ratio (the distal link by c per radian of the proximal one, from its rest bend at the
    pre-grasp) and the proximal link gets F (1 + c g). Once the proximal link is stopped (by
    the object) and the drive pushes harder than ``b F_max``, the clutch slips and the
    distal link winds on with ``g F - f_b`` while the proximal one keeps ``F + c f_b`` (the
    TorqueSwitch). A distal link stopped first stops the finger, apart from the clutch
    slipping back to the distal link's rest bend (its joint limit). The proximal hinge has
    dry friction ``_BARRETT_WORM_FRICTION F_max`` (the worm gear, which the object cannot
    drive back). The servo is soft (``kp = F_max / squeeze``): its force falls as the finger
    closes, so two opposed sides find an equilibrium instead of the stronger side pushing
    the object away.
    """
    spec.joint(joint).frictionloss = _BARRETT_WORM_FRICTION * force
    drive = spec.add_tendon(name=f"gripper_finger{finger}_drive")
    drive.wrap_joint(joint, 1.0)
    drive.wrap_joint(djoint, _BARRETT_DISTAL_GEAR)
    clutch = spec.add_tendon(name=f"gripper_finger{finger}_clutch")
    clutch.wrap_joint(joint, -_BARRETT_COUPLING)
    clutch.wrap_joint(djoint, 1.0)
    clutch.frictionloss = _BARRETT_BREAKAWAY * _BARRETT_DISTAL_GEAR * force
    clutch.solref_friction = [_CLUTCH_TIMECONST, 1.0]
    clutch.solimp_friction = [_CLUTCH_IMPEDANCE, _CLUTCH_IMPEDANCE + 0.05, 0.001, 0.5, 2.0]
    squeeze = (1.0 + _BARRETT_COUPLING * _BARRETT_DISTAL_GEAR) * _BARRETT_SQUEEZE
    lo = -_BARRETT_OPEN + _BARRETT_DISTAL_GEAR * _BARRETT_BEND - 0.1
    hi = 2.5 + _BARRETT_DISTAL_GEAR * (_BARRETT_BEND + _BARRETT_DISTAL_TRAVEL)
    spec.add_actuator(
        name=f"gripper_finger{finger}_servo", target=drive.name,
        trntype=mujoco.mjtTrn.mjTRN_TENDON, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[force / squeeze] + [0.0] * 9, biasprm=[0.0, -force / squeeze, 0.0] + [0.0] * 7,
        ctrllimited=True, ctrlrange=[lo, hi], forcelimited=True, forcerange=[-force, force],
    )


def _barrett_geometry(gripper: GripperSpec):
    length = gripper.finger_length if gripper.finger_length > 0 else gripper.finger_depth
    return length, _barrett_base(gripper)


def finger_controls(width: np.ndarray, fingers: np.ndarray | None, *, gripper: GripperSpec,
                    config: SimConfig):
    """Pre-grasp finger state and servo targets for K grasps (NumPy, outside jit).

    Args:
      gripper: the gripper.
      config: clearances and overshoot.
      width: ``[K]`` opening at contact (already checked to be feasible).
      fingers: ``[K, F]`` finger configuration or None (Barrett: spread angle in column 0).
    Returns:
      (qpos_open ``[K, J]`` for ``GripperLayout.finger_joints``, ctrl_open ``[K, A]``,
      ctrl_closed ``[K, A]`` for the finger actuators, approach_z ``[K]`` the z slide at the
      end of the approach).
    """
    width = np.asarray(width, np.float64)
    k = width.shape[0]
    kind = gripper.kind
    if kind == GripperKind.PARALLEL_JAW:
        q = np.minimum(width / 2 + config.finger_clearance, gripper.max_width / 2)
        q = np.maximum(q, gripper.min_width / 2)
        qpos = np.stack([q, q], -1)
        closed = np.full((k, 2), gripper.min_width / 2 - config.close_overshoot)
        return qpos, qpos.copy(), closed, np.zeros(k)
    if kind == GripperKind.EXPANDABLE:
        q = np.maximum(width / 2 - config.finger_clearance, gripper.min_width / 2)
        q = np.minimum(q, gripper.max_width / 2)
        qpos = np.stack([q, q, q], -1)
        closed = np.full((k, 3), gripper.max_width / 2 + config.close_overshoot)
        return qpos, qpos.copy(), closed, np.zeros(k)
    if kind in (GripperKind.VACUUM, GripperKind.MAGNETIC):
        empty = np.zeros((k, 0))
        return empty, empty, empty, np.full(k, config.surface_press_depth)
    # Barrett-like: flexion angle theta at which the fingertips stand `width` apart.
    length, base = _barrett_geometry(gripper)
    reach = 0.6 * length + 0.4 * length * math.cos(_BARRETT_BEND)
    side = 0.4 * length * math.sin(_BARRETT_BEND)
    # tip x offset from the hinge at flexion theta (finger along +z at theta 0, bent inwards)
    def tip(theta):
        return reach * np.sin(theta) + side * np.cos(theta), reach * np.cos(theta) - side * \
            np.sin(theta)

    def angle_for(half_opening):
        target = np.clip(base - half_opening, tip(-_BARRETT_OPEN)[0], reach)
        theta = np.zeros_like(target)
        for _ in range(30):  # Newton on tip_x(theta) = target
            x, z = tip(theta)
            theta = np.clip(theta - (x - target) / np.maximum(z, 1e-3), -_BARRETT_OPEN, 1.5)
        return theta

    theta_contact = angle_for(width / 2)
    theta_open = np.maximum(angle_for(width / 2 + config.finger_clearance), -_BARRETT_OPEN)
    spread = np.zeros(k) if fingers is None else np.clip(
        np.asarray(fingers, np.float64)[:, 0], 0.0, gripper.max_spread)
    rest = np.full(k, _BARRETT_BEND)
    qpos = np.stack([theta_open] * 3 + [rest] * 3 + [spread, spread], -1)
    # drive tendon targets (q_p + q_d): open as posed, closed squeeze further at the ratio
    drive_open = theta_open + _BARRETT_DISTAL_GEAR * rest
    drive_closed = drive_open + (1.0 + _BARRETT_COUPLING * _BARRETT_DISTAL_GEAR) * \
        _BARRETT_SQUEEZE
    ctrl_open = np.stack([drive_open] * 3 + [spread], -1)
    closed = np.stack([drive_closed] * 3 + [spread], -1)
    _, z_contact = tip(theta_contact)
    return qpos, ctrl_open, closed, -z_contact


def hand_corners(width: np.ndarray, fingers: np.ndarray | None, *, gripper: GripperSpec,
                 config: SimConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Corners of every gripper box, open for K grasps, in the grasp frame (NumPy).

    The hand is posed as the rollout poses it (:func:`finger_controls`): fingers open for
    the grasp's opening and finger configuration, the hand at the end of the approach
    (``approach_z`` along +z) and at the pre-grasp (``pregrasp_offset`` further back). The
    approach is a straight line, so a plane (the table) that no corner crosses at either end
    is never crossed during the approach. Planners use this to skip grasps whose hand would
    enter the table (``jaxgrasp.planners.templates``).

    Args:
      width: ``[K]`` opening at contact.
      fingers: ``[K, F]`` finger configuration or None.
      gripper: the gripper.
      config: the protocol (None: ``SimConfig()``).
    Returns:
      (at the grasp ``[K, 8 G, 3]``, at the pre-grasp ``[K, 8 G, 3]``) for the G gripper boxes.
    """
    config = config or SimConfig()
    width = np.atleast_1d(np.asarray(width, np.float64))
    spec = mujoco.MjSpec()
    layout = add_gripper(spec, gripper=gripper, config=config)
    model = spec.compile()
    data = mujoco.MjData(model)
    qpos_open, _, _, approach_z = finger_controls(width, fingers, gripper=gripper,
                                                  config=config)
    qadr = [model.jnt_qposadr[model.joint(j).id] for j in layout.finger_joints]
    gids = [model.geom(g).id for g in layout.gripper_geoms]
    mocap = model.body("gripper_mocap").id
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                     np.float64)
    out = np.zeros((width.shape[0], 8 * len(gids), 3))
    for k in range(width.shape[0]):
        data.qpos[:] = 0.0
        if qadr:
            data.qpos[qadr] = qpos_open[k]
        mujoco.mj_kinematics(model, data)
        origin = data.xpos[mocap].copy()
        rot = data.xmat[mocap].reshape(3, 3)
        pts = []
        for g in gids:
            gr = data.geom_xmat[g].reshape(3, 3)
            corners = data.geom_xpos[g][None] + (signs * model.geom_size[g][None]) @ gr.T
            pts.append((corners - origin[None]) @ rot)
        out[k] = np.concatenate(pts)
    at_grasp = out + np.asarray(approach_z)[:, None, None] * np.array([0.0, 0.0, 1.0])
    at_pregrasp = at_grasp - config.pregrasp_offset * np.array([0.0, 0.0, 1.0])
    return at_grasp, at_pregrasp
