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
    """Three jointed fingers (proximal + distal hinge each), two spread hinges, 7 actuators;
    the pre-grasp puts each distal link at its rest bend and the spread from the grasp."""
    hand = barrett_hand()
    sim = get_sim_model(_scene("box", (0.03, 0.03, 0.05)), gripper=hand, config=config)
    names = sim.layout.finger_joints
    assert names[:3] == tuple(f"gripper_finger{k}_joint" for k in (1, 2, 3))
    assert names[3:6] == tuple(f"gripper_finger{k}_distal_joint" for k in (1, 2, 3))
    assert names[6:] == ("gripper_spread1_joint", "gripper_spread2_joint")
    assert sim.layout.num_finger_actuators == 7 == sim.model.nu - 3
    qpos, ctrl_open, ctrl_closed, approach_z = finger_controls(
        np.array([0.05, 0.15]), np.array([[0.0], [0.6]]), gripper=hand, config=config)
    rest = sim.model.jnt_range[sim.model.joint("gripper_finger1_distal_joint").id][0]
    np.testing.assert_allclose(qpos[:, 3:6], rest)
    np.testing.assert_allclose(qpos[:, 6:], [[0.0, 0.0], [0.6, 0.6]])
    assert np.all(qpos[0, :3] > qpos[1, :3])  # a wider opening: fingers further open
    assert np.all(ctrl_closed[:, [0, 2, 4]] > ctrl_open[:, [0, 2, 4]])  # proximal closes
    assert np.all(ctrl_closed[:, [1, 3, 5]] > ctrl_open[:, [1, 3, 5]])  # distal winds on
    assert np.all(approach_z < 0)


def _trace(scene, grasps, config, hand):
    """Finger angles ``[T, 8]`` of one C rollout stepped by hand (no compliant stop)."""
    sim = get_sim_model(scene, gripper=hand, config=config)
    prep = prepare(sim, scene, grasps, gripper=hand, config=config)
    ctrl, _ = target_table(prep.plan, config=config)
    data = mujoco.MjData(sim.model)
    data.qpos[:] = prep.qpos0[0]
    data.mocap_pos[0], data.mocap_quat[0] = prep.mocap_pos[0], prep.mocap_quat[0]
    mujoco.mj_forward(sim.model, data)
    out = []
    for s in range(config.approach_steps + config.close_steps):
        data.ctrl[:] = ctrl[0, s]
        mujoco.mj_step(sim.model, data)
        out.append(data.qpos[sim.finger_qadr].copy())
    return np.array(out), sim


def test_distal_links_wind_on_only_when_unopposed(config):
    """Closing on nothing, each distal link winds on past its rest bend (its drive is
    commanded with the proximal one); pinching a box, the contact holds it at its rest bend
    (the drive's torque is a small fraction of the proximal link's) and the box is lifted."""
    hand = barrett_hand()
    scene = _scene("box", (0.03, 0.03, 0.05))
    q_free, sim = _trace(scene, _grasps([(0.0, 0.0, 0.4)], 0.06, DOWN), config, hand)
    rest = sim.model.jnt_range[sim.model.joint("gripper_finger1_distal_joint").id][0]
    assert np.all(q_free[-1, 3:6] > rest + 0.06), f"distal {q_free[-1, 3:6]} (rest {rest:.2f})"
    grasp = _grasps([(0.0, 0.0, 0.08)], 0.06, DOWN)
    q_pinch, _ = _trace(scene, grasp, config, hand)
    assert np.all(np.abs(q_pinch[-1, 3:6] - rest) < 0.04), q_pinch[-1, 3:6]
    assert np.all(q_pinch[-1, :3] < q_free[-1, :3] - 0.3)  # the proximal links stopped
    assert bool(evaluate(scene, grasp, gripper=hand, config=config).success_paper[0])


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
