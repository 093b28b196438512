"""The Barrett-like hand (jaxgrasp.sim.grippers_mjcf): jointed fingers, spread, lifts from
the top and the side, and MJX agreeing with MuJoCo C on its outcomes."""

import math

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxgrasp.grippers import barrett_hand
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.sim import SimConfig, evaluate, make_evaluator
from jaxgrasp.sim.grippers_mjcf import finger_controls
from jaxgrasp.sim.model import get_sim_model
from jaxgrasp.sim.prepare import prepare, target_table
from jaxgrasp.types import Failure, Grasps

DOWN = (0.0, 1.0, 0.0, 0.0)  # grasp z = world -z, grasp x = world x


def _quat(r):
    w = math.sqrt(1 + np.trace(r)) / 2
    return (w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
            (r[1, 0] - r[0, 1]) / (4 * w))


SIDE = _quat(np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]))  # approach world +y


def _scene(kind, size, mass=0.3, friction=0.8):
    if kind == "sphere":
        geom, half = GeomSpec("sphere", size), size[0]
    elif kind == "cylinder":
        geom, half = GeomSpec("cylinder", size), size[1]
    else:
        geom, half = GeomSpec("box", size), size[2]
    obj = ObjectSpec(name=kind, family=kind, geoms=(geom,), mass=mass, friction=friction)
    return SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, half)),))


def _grasps(pos, width, quat, spread=0.0):
    pos = np.atleast_2d(np.asarray(pos, np.float32))
    k = pos.shape[0]
    quat = np.broadcast_to(np.asarray(quat, np.float32), (k, 4))
    return Grasps(position=jnp.asarray(pos), quaternion=jnp.asarray(quat),
                  width=jnp.broadcast_to(jnp.asarray(width, jnp.float32), (k,)),
                  score=jnp.zeros(k), valid=jnp.ones(k, bool),
                  fingers=jnp.full((k, 1), spread, jnp.float32))


@pytest.fixture(scope="module")
def config():
    return SimConfig.from_yaml()


# (object, size, approach, grasp origin): the origin between the fingertip contacts
LIFTS = {
    "sphere-top": ("sphere", (0.04,), DOWN, (0.0, 0.0, 0.045)),
    "sphere-side": ("sphere", (0.075,), SIDE, (0.0, -0.01, 0.075)),
    "cylinder-top": ("cylinder", (0.035, 0.06), DOWN, (0.0, 0.0, 0.06)),
    "cylinder-side": ("cylinder", (0.035, 0.1), SIDE, (0.0, -0.01, 0.11)),
    "box-top": ("box", (0.03, 0.03, 0.05), DOWN, (0.0, 0.0, 0.08)),
    "box-side": ("box", (0.03, 0.04, 0.1), SIDE, (0.0, -0.01, 0.11)),
}


@pytest.mark.parametrize("case", sorted(LIFTS))
def test_barrett_lifts_from_top_and_side(case, config):
    kind, size, quat, origin = LIFTS[case]
    # the nominal grasp and two 5 mm offsets along the closing axis; and one far above
    pos = np.array([origin, np.add(origin, (0.005, 0.0, 0.0)),
                    np.add(origin, (-0.005, 0.0, 0.0)), (0.0, 0.0, 0.5)])
    out = evaluate(_scene(kind, size), _grasps(pos, 2 * size[0], quat), gripper=barrett_hand(),
                   config=config)
    paper = np.asarray(out.success_paper)
    assert paper[:3].all(), f"{case}: papers' rule {paper}, failure {np.asarray(out.failure)}"
    assert np.all(np.asarray(out.lift_height)[:3] > 0.1)
    assert int(out.failure[3]) == Failure.NO_CONTACT and not paper[3]


def test_finger_layout_and_controls(config):
    """Three jointed fingers (proximal + distal hinge each), two spread hinges; one drive per
    finger (a tendon servo on both hinges) and the spread: 4 actuators; the pre-grasp puts
    each distal link at its rest bend and the spread from the grasp."""
    hand = barrett_hand()
    sim = get_sim_model(_scene("box", (0.03, 0.03, 0.05)), gripper=hand, config=config)
    names = sim.layout.finger_joints
    assert names[:3] == tuple(f"gripper_finger{k}_joint" for k in (1, 2, 3))
    assert names[3:6] == tuple(f"gripper_finger{k}_distal_joint" for k in (1, 2, 3))
    assert names[6:] == ("gripper_spread1_joint", "gripper_spread2_joint")
    assert sim.layout.num_finger_actuators == 4 == sim.model.nu - 3
    for k in (1, 2, 3):
        act = sim.model.actuator(f"gripper_finger{k}_servo")
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_TENDON
        assert sim.model.tendon_frictionloss[sim.model.tendon(f"gripper_finger{k}_clutch").id] > 0
    qpos, ctrl_open, ctrl_closed, approach_z = finger_controls(
        np.array([0.05, 0.15]), np.array([[0.0], [0.6]]), gripper=hand, config=config)
    rest = sim.model.jnt_range[sim.model.joint("gripper_finger1_distal_joint").id][0]
    np.testing.assert_allclose(qpos[:, 3:6], rest)
    np.testing.assert_allclose(qpos[:, 6:], [[0.0, 0.0], [0.6, 0.6]])
    assert np.all(qpos[0, :3] > qpos[1, :3])  # a wider opening: fingers further open
    assert np.all(ctrl_closed[:, :3] > ctrl_open[:, :3])  # the drives close
    np.testing.assert_allclose(ctrl_open[:, 3], [0.0, 0.6])
    # the drive tendon's length at the pre-grasp is its open target (no jump at the start)
    data = mujoco.MjData(sim.model)
    data.qpos[sim.finger_qadr] = qpos[1]
    mujoco.mj_forward(sim.model, data)
    drives = [sim.model.tendon(f"gripper_finger{k}_drive").id for k in (1, 2, 3)]
    np.testing.assert_allclose(data.ten_length[drives], ctrl_open[1, :3], atol=1e-9)
    assert np.all(approach_z < 0)


def test_gripper_friction_in_the_compiled_model(config):
    """Palm and finger friction: every gripper geom of the MuJoCo C model carries the
    GripperSpec's friction, and a contact with an object uses the larger of the two (MuJoCo's
    default combination), as seen in the C contact list of a pinch."""
    hand = barrett_hand(friction=0.7)
    scene = _scene("box", (0.03, 0.03, 0.05), friction=0.4)
    sim = get_sim_model(scene, gripper=hand, config=config)
    for name in sim.layout.gripper_geoms:
        assert sim.model.geom(name).friction[0] == pytest.approx(0.7), name
    _, data = _trace(scene, _grasps([(0.0, 0.0, 0.08)], 0.06, DOWN), config, hand,
                     return_data=True)
    gripper = set(sim.model.geom(n).id for n in sim.layout.gripper_geoms)
    obj = set(np.flatnonzero(sim.geom_object >= 0).tolist())
    pairs = [c for c in data.contact[:data.ncon]
             if {int(c.geom1), int(c.geom2)} & gripper and {int(c.geom1), int(c.geom2)} & obj]
    assert len(pairs) >= 3, "the pinch touches the box"
    for c in pairs:
        assert c.friction[0] == pytest.approx(0.7)


def _start(scene, grasps, config, hand):
    """The SimModel, the per-step controls and an MjData at the first grasp's pre-grasp
    state (MuJoCo C, stepped by the test)."""
    sim = get_sim_model(scene, gripper=hand, config=config)
    prep = prepare(sim, scene, grasps, gripper=hand, config=config)
    ctrl, _ = target_table(prep.plan, config=config)
    data = mujoco.MjData(sim.model)
    data.qpos[:] = prep.qpos0[0]
    data.mocap_pos[0], data.mocap_quat[0] = prep.mocap_pos[0], prep.mocap_quat[0]
    return sim, ctrl, data


def _trace(scene, grasps, config, hand, *, return_data=False):
    """Finger angles ``[T, 8]`` of one C rollout of the approach and close phases, stepped by
    hand (no compliant stop), and the SimModel (or the final MjData)."""
    sim, ctrl, data = _start(scene, grasps, config, hand)
    mujoco.mj_forward(sim.model, data)
    out = []
    for s in range(config.approach_steps + config.close_steps):
        data.ctrl[:] = ctrl[0, s]
        mujoco.mj_step(sim.model, data)
        out.append(data.qpos[sim.finger_qadr].copy())
    return np.array(out), (data if return_data else sim)


def test_links_coupled_in_free_space(config):
    """Closing on nothing, each distal link turns with its proximal link near the BH8's
    ratio (0.344 rad per rad, from its rest bend). The clutch's dry friction is soft, so it
    creeps: 0.56 (fingers) and 0.69 (thumb) measured; with no clutch (breakaway 0) the
    links are uncoupled and the ratio is 0.72 and 0.95."""
    hand = barrett_hand()
    scene = _scene("box", (0.03, 0.03, 0.05))
    q, sim = _trace(scene, _grasps([(0.0, 0.0, 0.4)], 0.06, DOWN), config, hand)
    rest = sim.model.jnt_range[sim.model.joint("gripper_finger1_distal_joint").id][0]
    dq_p = q[-1, :3] - q[0, :3]
    assert np.all(dq_p > 0.3), dq_p
    ratio = (q[-1, 3:6] - rest) / dq_p
    assert np.all((ratio > 0.3) & (ratio < 0.7)), ratio


def test_breakaway_when_the_proximal_link_is_stopped(config):
    """A wide box deep in the hand stops the proximal links; the clutch slips and the distal
    links wind on beyond the coupled angle (the TorqueSwitch), and the box is lifted. A
    narrow pinch on the fingertips keeps the distal links near the coupled angle."""
    hand = barrett_hand()
    wide = _scene("box", (0.06, 0.03, 0.05))
    grasp = _grasps([(0.0, 0.0, 0.02)], 0.12, DOWN)  # the fingertips 8 cm below the top
    q, sim = _trace(wide, grasp, config, hand)
    rest = sim.model.jnt_range[sim.model.joint("gripper_finger1_distal_joint").id][0]
    coupled = rest + 0.344 * (q[-1, :3] - q[0, :3])
    assert np.all(q[-1, 3:6] > coupled + 0.1), (q[-1, 3:6], coupled)
    assert bool(evaluate(wide, grasp, gripper=hand, config=config).success_paper[0])
    narrow = _scene("box", (0.03, 0.03, 0.05))
    q, _ = _trace(narrow, _grasps([(0.0, 0.0, 0.08)], 0.06, DOWN), config, hand)
    coupled = rest + 0.344 * (q[-1, :3] - q[0, :3])
    assert np.all(np.abs(q[-1, 3:6] - coupled) < 0.1), (q[-1, 3:6], coupled)


def _pushed(push_fraction, config):
    """How far (rad) a finger held at its open target turns under an opening torque of
    ``push_fraction`` times its drive's force limit, applied for 0.2 s in free space."""
    hand = barrett_hand()
    scene = _scene("box", (0.03, 0.03, 0.05))
    grasps = _grasps([(0.0, 0.0, 0.4)], 0.06, DOWN)
    sim, ctrl, data = _start(scene, grasps, config, hand)
    joint = sim.model.joint("gripper_finger1_joint")
    limit = sim.model.actuator("gripper_finger1_servo").forcerange[1]
    start = data.qpos[joint.qposadr[0]]
    data.ctrl[:] = ctrl[0, 0]  # open targets: the drive pushes only to hold its length
    for _ in range(50):
        data.qfrc_applied[joint.dofadr[0]] = -push_fraction * limit
        mujoco.mj_step(sim.model, data)
    return abs(data.qpos[joint.qposadr[0]] - start)


def test_fingers_hold_against_a_push(config):
    """The worm gear's self-locking: a push below the proximal hinge's dry friction (half
    the drive's force limit) barely turns a finger back (MuJoCo's dry friction is soft: it
    creeps; 0.04 rad measured, 0.2 rad with the drive alone); a push well above it does."""
    assert _pushed(0.3, config) < 0.08
    assert _pushed(1.5, config) > 0.3


def test_spread_joints_follow_one_actuator(config):
    hand = barrett_hand()
    scene = _scene("box", (0.03, 0.03, 0.05))
    q, _ = _trace(scene, _grasps([(0.0, 0.0, 0.4)], 0.06, DOWN, spread=0.7), config, hand)
    np.testing.assert_allclose(q[-1, 6], 0.7, atol=0.05)
    np.testing.assert_allclose(q[-1, 7], q[-1, 6], atol=0.02)


def test_mjx_agrees_with_c_on_the_barrett_hand(config):
    """One scene (a box), top and side grasps of the hand at several depths, offsets and
    spreads; MJX and MuJoCo C give the same outcome on >= 90 % of them (and lifts within
    2 cm where both succeed)."""
    rng = np.random.default_rng(13)
    scene = _scene("box", (0.03, 0.04, 0.1))
    k = 16
    top = np.stack([rng.uniform(-0.015, 0.015, k // 2), rng.uniform(-0.015, 0.015, k // 2),
                    rng.uniform(0.14, 0.2, k // 2)], -1)
    side = np.stack([rng.uniform(-0.02, 0.02, k // 2), rng.uniform(-0.03, 0.0, k // 2),
                     rng.uniform(0.08, 0.16, k // 2)], -1)
    pos = np.concatenate([top, side])
    quat = np.array([DOWN] * (k // 2) + [SIDE] * (k // 2), np.float32)
    width = rng.uniform(0.05, 0.09, k)
    spread = np.where(np.arange(k) % 4 == 3, 0.5, 0.0)
    grasps = Grasps(position=jnp.asarray(pos, jnp.float32), quaternion=jnp.asarray(quat),
                    width=jnp.asarray(width, jnp.float32), score=jnp.zeros(k),
                    valid=jnp.ones(k, bool),
                    fingers=jnp.asarray(spread[:, None], jnp.float32))
    hand = barrett_hand()
    c_out = evaluate(scene, grasps, gripper=hand, config=config, backend="mujoco")
    mjx_out = make_evaluator(scene, gripper=hand, config=config)(grasps)
    fc, fx = np.asarray(c_out.failure_paper), np.asarray(mjx_out.failure_paper)
    assert np.sum(fc == Failure.NONE) >= 4 and len(set(fc.tolist())) >= 2, fc
    agree = np.mean(fc == fx)
    assert agree >= 0.9, f"MJX/C agreement {agree:.2f} (papers' rule): C {fc} MJX {fx}"
    strict = np.mean(np.asarray(c_out.failure) == np.asarray(mjx_out.failure))
    assert strict >= 0.8, f"strict-rule agreement {strict:.2f}"
    both = (fc == Failure.NONE) & (fx == Failure.NONE)
    np.testing.assert_allclose(np.asarray(mjx_out.lift_height)[both],
                               np.asarray(c_out.lift_height)[both], atol=0.02)
