"""The compliant approach and the two success rules (papers' and strict), on MuJoCo C."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.sim.agreement import agreement_scene
from jaxgrasp.sim.model import get_sim_model
from jaxgrasp.sim.mujoco_backend import _approach_all
from jaxgrasp.sim.prepare import prepare, target_table
from jaxgrasp.sim.protocol import Plan, Summary, classify, compliant_targets, step_targets
from jaxgrasp.types import Failure, Grasps

DOWN = (0.0, 1.0, 0.0, 0.0)  # approach straight down, closing along world x


def _grasps(positions, widths):
    n = len(positions)
    return Grasps(position=jnp.asarray(positions, jnp.float32),
                  quaternion=jnp.asarray([DOWN] * n, jnp.float32),
                  width=jnp.asarray(widths, jnp.float32), score=jnp.zeros(n),
                  valid=jnp.ones(n, bool))


@pytest.fixture(scope="module")
def box():
    return agreement_scene("box")[0]  # 5 x 6 x 8 cm, top at z = 0.08


def _approach(scene, grasps, config):
    sim = get_sim_model(scene, gripper=pr2_gripper(), config=config)
    prep = prepare(sim, scene, grasps, gripper=pr2_gripper(), config=config)
    ctrl, _ = target_table(prep.plan, config=config)
    return sim, _approach_all(sim, prep, config, ctrl)


def test_compliant_approach_stops_at_the_force_threshold(box):
    # Fingers 2 cm apart come down on the box top 2 cm above the grasp point: a stiff hand
    # presses on at the arm's force limit, a compliant one stops where it met the box.
    g = _grasps([[0.0, 0.0, 0.06]], [0.02])
    limit = 10.0
    config = SimConfig.from_yaml(approach_force_limit=limit, num_threads=1)
    sim, app = _approach(box, g, config)
    z = app.qpos[0, :, sim.arm_qadr[2]]
    first = int(np.argmax(app.touch[0]))
    assert app.touch[0].any() and app.stopped[0]
    assert app.force[0, first] > limit  # the step that met the box triggered the stop
    assert abs(app.stop_z[0] - z[first]) < 1e-6
    assert np.max(np.abs(z[first:] - z[first])) < 0.003  # stays within 3 mm of first contact
    assert np.max(app.force[0, first + 1:]) <= limit  # and the force stays bounded
    stiff = SimConfig.from_yaml(compliant_approach=False, num_threads=1)
    _, app_stiff = _approach(box, g, stiff)
    assert not app_stiff.stopped[0]
    assert np.max(app_stiff.force[0, first + 1:]) > 3 * limit


def test_stopped_approach_runs_later_phases_from_the_stop():
    config = SimConfig.from_yaml()
    plan = Plan(lift_dir=jnp.array([0.0, 0.0, -1.0]), shake_dir=jnp.array([0.0, 1.0, 0.0]),
                approach_z=jnp.array(0.0), ctrl_open=jnp.array([0.03, 0.03]),
                ctrl_closed=jnp.array([-0.01, -0.01]))
    stop = jnp.array(-0.02)
    for s in (3, config.approach_steps - 1, config.approach_steps + 5, config.num_steps - 1):
        step = jnp.array(s, jnp.int32)
        free, _ = step_targets(step, plan, config=config)
        same, _ = compliant_targets(step, plan, stop, jnp.array(False), config=config)
        held, _ = compliant_targets(step, plan, stop, jnp.array(True), config=config)
        np.testing.assert_allclose(np.asarray(same), np.asarray(free))
        np.testing.assert_allclose(np.asarray(held)[3:], np.asarray(free)[3:])
        if s < config.approach_steps:
            assert float(held[2]) == pytest.approx(-0.02)
        else:  # the lift and hold are the stiff ones shifted by the stop
            assert float(held[2] - free[2]) == pytest.approx(-0.02, abs=1e-6)


def test_clean_lift_succeeds_under_both_rules(box):
    out = evaluate(box, _grasps([[0.0, 0.0, 0.05]], [0.05]), gripper=pr2_gripper())
    assert bool(out.success_paper[0]) and bool(out.success_strict[0])
    assert int(out.failure[0]) == int(out.failure_paper[0]) == Failure.NONE


def test_touching_approach_is_a_paper_success_and_strict_premature_contact(box):
    # Deep enough that the hand touches the box on the way down, then closes and lifts it.
    out = evaluate(box, _grasps([[0.004, 0.0, 0.04]], [0.05]), gripper=pr2_gripper())
    assert int(out.failure[0]) == Failure.PREMATURE_CONTACT
    assert not bool(out.success_strict[0])
    assert bool(out.success_paper[0]) and int(out.failure_paper[0]) == Failure.NONE
    assert float(out.lift_height[0]) > 0.1


def test_slipping_lift_is_a_paper_success_and_strict_slip():
    # A 1 kg bar held 6 cm off its centre pivots in the hand but stays lifted.
    bar = ObjectSpec(name="bar", family="box", geoms=(GeomSpec("box", (0.015, 0.08, 0.015)),),
                     mass=1.0)
    scene = SceneSpec(objects=(PlacedObject(bar, (0.0, 0.0, 0.015)),))
    out = evaluate(scene, _grasps([[0.0, 0.06, 0.02]], [0.03]), gripper=pr2_gripper())
    assert int(out.failure[0]) == Failure.SLIP and not bool(out.success_strict[0])
    assert float(out.slip[0]) > SimConfig.from_yaml().slip_tolerance
    assert bool(out.success_paper[0]) and int(out.failure_paper[0]) == Failure.NONE


def _summary(**changes):
    base = dict(
        feasible=jnp.array(True), unstable=jnp.array(False), approach_contact=jnp.array(False),
        finger_contact=jnp.array([[True], [True]]), obj_start=jnp.zeros((1, 3)),
        obj_close=jnp.zeros((1, 3)), obj_end=jnp.array([[0.0, 0.0, 0.15]]),
        hand_close=jnp.zeros(3), hand_end=jnp.array([0.0, 0.0, 0.15]))
    base.update(changes)
    return Summary(**base)


@pytest.mark.parametrize("changes, strict, paper", [
    ({}, Failure.NONE, Failure.NONE),
    ({"approach_contact": jnp.array(True)}, Failure.PREMATURE_CONTACT, Failure.NONE),
    ({"obj_end": jnp.array([[0.0, 0.03, 0.15]])}, Failure.SLIP, Failure.NONE),
    ({"obj_end": jnp.array([[0.0, 0.0, 0.01]])}, Failure.DROPPED, Failure.DROPPED),
    ({"finger_contact": jnp.array([[False], [False]])}, Failure.NO_CONTACT, Failure.NO_CONTACT),
    ({"unstable": jnp.array(True)}, Failure.SIM_UNSTABLE, Failure.SIM_UNSTABLE),
    ({"unstable": jnp.array(True), "approach_contact": jnp.array(True)},
     Failure.PREMATURE_CONTACT, Failure.SIM_UNSTABLE),
    ({"feasible": jnp.array(False)}, Failure.INFEASIBLE, Failure.INFEASIBLE),
])
def test_classify_under_both_rules(changes, strict, paper):
    config = SimConfig.from_yaml()
    out = classify(_summary(**changes), config=config)
    assert int(out.failure) == strict and int(out.failure_paper) == paper
    assert bool(out.success_strict) == (strict == Failure.NONE)
    assert bool(out.success_paper) == (paper == Failure.NONE)
    # vmapped over a batch: the same answers, and strict success implies paper success
    batch = classify(jax_stack(_summary(**changes), _summary()), config=config)
    assert np.asarray(batch.failure).tolist() == [strict, Failure.NONE]
    assert np.all(~np.asarray(batch.success_strict) | np.asarray(batch.success_paper))


def jax_stack(*summaries):
    return jax.tree.map(lambda *xs: jnp.stack(xs), *summaries)
