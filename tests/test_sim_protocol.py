"""Physical sanity of the rollout protocol on MuJoCo C (each test asserts an outcome)."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.grippers import (
    barrett_hand,
    expandable_gripper,
    magnetic_plate,
    pr2_gripper,
    vacuum_cup,
)
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.sim import SimConfig, evaluate
from jaxgrasp.sim.config import default_config_path
from jaxgrasp.sim.protocol import Summary, classify, phase_steps
from jaxgrasp.types import Failure, Grasps

DOWN = (0.0, 1.0, 0.0, 0.0)  # grasp z = world -z, grasp x = world x


def _grasps(pos, width, quat=DOWN, valid=None, fingers=None):
    pos = np.atleast_2d(np.asarray(pos, np.float32))
    k = pos.shape[0]
    quat = np.broadcast_to(np.asarray(quat, np.float32), (k, 4))
    return Grasps(
        position=jnp.asarray(pos), quaternion=jnp.asarray(quat),
        width=jnp.broadcast_to(jnp.asarray(width, jnp.float32), (k,)),
        score=jnp.zeros(k), valid=jnp.ones(k, bool) if valid is None else jnp.asarray(valid),
        fingers=None if fingers is None else jnp.asarray(fingers, jnp.float32),
    )


def _box_scene(half=(0.025, 0.025, 0.04), mass=0.2, friction=1.0, ferro=False):
    obj = ObjectSpec(name="box", family="box", geoms=(GeomSpec("box", half),), mass=mass,
                     friction=friction, ferromagnetic=ferro)
    return SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, half[2])),))


@pytest.fixture(scope="module")
def box():
    return _box_scene()


@pytest.fixture(scope="module")
def config():
    return SimConfig.from_yaml()


def test_yaml_matches_dataclass_defaults():
    assert SimConfig.from_yaml(default_config_path()) == SimConfig()


def test_config_validation():
    with pytest.raises(ValueError, match="timestep"):
        SimConfig(timestep=0.0)
    with pytest.raises(ValueError, match="unknown keys"):
        SimConfig.from_yaml(default_config_path(), not_a_field=1)


def test_phase_steps_partition_the_rollout(config):
    ph = phase_steps(config)
    assert ph["approach"][0] == 0 and ph["shake"][1] == config.num_steps
    names = list(ph)
    for a, b in zip(names, names[1:]):
        assert ph[a][1] == ph[b][0]


def test_centred_grasp_lifts_box_and_basic_failures(box, config):
    grasps = _grasps(
        [[0, 0, 0.05],  # centred: success
         [0, 0, 0.30],  # in the air: no contact
         [0, 0, 0.05],  # wider than the stroke: infeasible
         [0, 0, 0.05],  # opening too small: fingers land on the top face
         [0, 0, -0.01],  # below the table: unreachable
         ],
        [0.05, 0.05, 0.2, 0.02, 0.05])
    out = evaluate(box, grasps, gripper=pr2_gripper(), config=config)
    failure = np.asarray(out.failure)
    assert failure.tolist() == [Failure.NONE, Failure.NO_CONTACT, Failure.INFEASIBLE,
                                Failure.PREMATURE_CONTACT, Failure.INFEASIBLE]
    assert bool(out.success_strict[0]) and not np.any(np.asarray(out.success_strict[1:]))
    assert float(out.lift_height[0]) > 0.9 * config.lift_height
    assert float(out.slip[0]) < config.slip_tolerance
    assert int(out.num_lifted[0]) == 1 and int(out.num_lifted[1]) == 0


def test_wide_open_jaw_closes_on_a_thin_object_in_time(config):
    # A top grasp at full aperture (as the seed 004 demonstrations use) on a 1.4 cm wide bar:
    # the fingers travel max_width / 2 at max_force / finger_damping, which must fit in the
    # close phase (at 120 N s/m, 0.25 m/s, it did not: every such grasp ended as no_contact).
    g = pr2_gripper()
    bar = _box_scene(half=(0.007, 0.06, 0.007), mass=0.06)
    travel = 0.5 * g.max_width / (g.max_force / config.finger_damping)
    assert config.close_steps * config.timestep > travel
    out = evaluate(bar, _grasps([[0, 0, 0.017]], 0.999 * g.max_width), gripper=g,
                   config=config)
    assert Failure(int(out.failure[0])) == Failure.NONE


def test_same_input_same_outcome(box, config):
    grasps = _grasps([[0.004, -0.003, 0.05], [0.0, 0.01, 0.06]], 0.05)
    a = evaluate(box, grasps, gripper=pr2_gripper(), config=config)
    b = evaluate(box, grasps, gripper=pr2_gripper(), config=config)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_zero_friction_is_not_a_success(config):
    scene = _box_scene(friction=0.0)
    out = evaluate(scene, _grasps([0, 0, 0.05], 0.05), gripper=pr2_gripper(friction=0.0),
                   config=config)
    assert not bool(out.success_strict[0]) and not bool(out.success_paper[0])
    assert int(out.failure[0]) in (Failure.SLIP, Failure.DROPPED)


def test_bad_grasps_are_infeasible_without_crashing(box, config):
    nan = float("nan")
    grasps = Grasps(
        position=jnp.array([[nan, 0, 0.05], [0, 0, 0.05], [0, 0, 0.05], [0, 0, 0.05],
                            [0, 0, 0.05]], jnp.float32),
        quaternion=jnp.array([DOWN, [0, 0, 0, 0], DOWN, DOWN, [1.0, 0, 0, 0]], jnp.float32),
        width=jnp.array([0.05, 0.05, nan, 0.05, 0.05], jnp.float32),
        score=jnp.zeros(5), valid=jnp.array([True, True, True, False, True]),
    )
    out = evaluate(box, grasps, gripper=pr2_gripper(), config=config)
    # last: the identity quaternion approaches from below (grasp z = world +z): unreachable
    assert np.asarray(out.failure).tolist() == [Failure.INFEASIBLE] * 5
    assert not np.any(np.asarray(out.success_strict) | np.asarray(out.success_paper))


def test_unstable_simulation_is_reported_never_success(box):
    wild = SimConfig(arm_stiffness=1e7, arm_force_limit=1e6)  # a servo far too stiff for dt
    out = evaluate(box, _grasps([0, 0, 0.05], 0.05), gripper=pr2_gripper(), config=wild)
    assert int(out.failure[0]) == Failure.SIM_UNSTABLE
    assert not bool(out.success_strict[0]) and not bool(out.success_paper[0])


def test_classify_unstable_overrides_success():
    base = Summary(
        feasible=jnp.array([True, True]), unstable=jnp.array([False, True]),
        approach_contact=jnp.array([False, False]),
        finger_contact=jnp.ones((2, 2, 1), bool),
        obj_start=jnp.zeros((2, 1, 3)),
        obj_close=jnp.zeros((2, 1, 3)),
        obj_end=jnp.tile(jnp.array([[[0.0, 0.0, 0.15]]]), (2, 1, 1)),
        hand_close=jnp.zeros((2, 3)), hand_end=jnp.tile(jnp.array([[0.0, 0.0, 0.15]]), (2, 1)),
    )
    out = classify(base, config=SimConfig())
    assert np.asarray(out.failure).tolist() == [Failure.NONE, Failure.SIM_UNSTABLE]
    assert np.asarray(out.success_strict).tolist() == [True, False]
    slipped = base.replace(obj_end=base.obj_end.at[0, 0, 2].set(0.12))
    assert int(classify(slipped, config=SimConfig()).failure[0]) == Failure.SLIP


def test_vacuum_holds_flat_light_box_and_fails_on_sphere(config):
    box = _box_scene(half=(0.04, 0.04, 0.03), mass=0.2)
    held = evaluate(box, _grasps([[0, 0, 0.06]], 0.0), gripper=vacuum_cup(), config=config)
    assert int(held.failure[0]) == Failure.NONE
    heavy = _box_scene(half=(0.04, 0.04, 0.03), mass=3.0)  # 29 N > 15 N suction
    out = evaluate(heavy, _grasps([[0, 0, 0.06]], 0.0), gripper=vacuum_cup(), config=config)
    assert int(out.failure[0]) == Failure.DROPPED
    sphere = ObjectSpec(name="s", family="sphere", geoms=(GeomSpec("sphere", (0.03,)),),
                        mass=0.1)
    scene = SceneSpec(objects=(PlacedObject(sphere, (0.0, 0.0, 0.03)),))
    out = evaluate(scene, _grasps([[0, 0, 0.06]], 0.0), gripper=vacuum_cup(), config=config)
    assert not bool(out.success_strict[0]) and not bool(out.success_paper[0])


def test_magnetic_needs_a_ferromagnetic_object(config):
    plain = _box_scene(half=(0.04, 0.04, 0.03), ferro=False)
    iron = _box_scene(half=(0.04, 0.04, 0.03), ferro=True)
    g = _grasps([[0, 0, 0.06]], 0.0)
    on_plain = evaluate(plain, g, gripper=magnetic_plate(), config=config)
    assert not bool(on_plain.success_strict[0]) and not bool(on_plain.success_paper[0])
    assert bool(evaluate(iron, g, gripper=magnetic_plate(), config=config).success_strict[0])


def test_barrett_hand_lifts_box(config):
    scene = _box_scene(half=(0.035, 0.035, 0.06), mass=0.3)
    out = evaluate(scene, _grasps([[0, 0, 0.08], [0, 0, 0.3]], 0.07), gripper=barrett_hand(),
                   config=config)
    assert np.asarray(out.failure).tolist() == [Failure.NONE, Failure.NO_CONTACT]


def _tube(bore=0.04, wall=0.01, half_height=0.03):
    r = bore / 2
    geoms = (GeomSpec("box", (wall / 2, r + wall, half_height), pos=(r + wall / 2, 0, 0)),
             GeomSpec("box", (wall / 2, r + wall, half_height), pos=(-r - wall / 2, 0, 0)),
             GeomSpec("box", (r, wall / 2, half_height), pos=(0, r + wall / 2, 0)),
             GeomSpec("box", (r, wall / 2, half_height), pos=(0, -r - wall / 2, 0)))
    tube = ObjectSpec(name="tube", family="tube", geoms=geoms, mass=0.15)
    return SceneSpec(objects=(PlacedObject(tube, (0.0, 0.0, half_height)),))


def test_expandable_gripper_lifts_tube_from_inside(config):
    out = evaluate(_tube(), _grasps([[0, 0, 0.045], [0.3, 0, 0.05], [0, 0, 0.045]],
                                    [0.04, 0.04, 0.01]),
                   gripper=expandable_gripper(), config=config)
    # the third is narrower than the collapsed jaws: infeasible
    assert np.asarray(out.failure).tolist() == [Failure.NONE, Failure.NO_CONTACT,
                                                Failure.INFEASIBLE]


def test_target_and_double_pick(config):
    a = ObjectSpec(name="a", family="box", geoms=(GeomSpec("box", (0.02, 0.02, 0.03)),),
                   mass=0.1)
    scene = SceneSpec(objects=(PlacedObject(a, (0.0, 0.0, 0.03)),
                               PlacedObject(a, (0.25, 0.0, 0.03))))
    g = _grasps([[0, 0, 0.04]], 0.04)
    out = evaluate(scene, g, gripper=pr2_gripper(), config=config, target=0)
    assert bool(out.success_strict[0])
    out = evaluate(scene, g, gripper=pr2_gripper(), config=config, target=1)
    assert int(out.failure[0]) == Failure.NO_CONTACT
    assert int(out.num_lifted[0]) == 1


def test_batched_scenes_on_c_path(config):
    scenes = [_box_scene(), _box_scene(half=(0.03, 0.025, 0.04))]
    pos = np.array([[[0, 0, 0.05], [0, 0, 0.3]], [[0, 0, 0.05], [0, 0, 0.3]]], np.float32)
    g = Grasps(position=jnp.asarray(pos), quaternion=jnp.tile(jnp.array(DOWN), (2, 2, 1)),
               width=jnp.array([[0.05, 0.05], [0.06, 0.06]]), score=jnp.zeros((2, 2)),
               valid=jnp.ones((2, 2), bool))
    out = evaluate(scenes, g, gripper=pr2_gripper(), config=config)
    assert out.failure.shape == (2, 2)
    assert np.asarray(out.failure).tolist() == [[Failure.NONE, Failure.NO_CONTACT]] * 2


def test_side_grasp_on_tall_box(config):
    tall = _box_scene(half=(0.025, 0.025, 0.08))
    # approach along world +y, closing along world x: rotate the grasp frame
    r = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # columns: x, y, z of the grasp
    w = math.sqrt(1 + np.trace(r)) / 2
    quat = (w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
            (r[1, 0] - r[0, 1]) / (4 * w))
    out = evaluate(tall, _grasps([[0, -0.01, 0.1]], 0.05, quat=quat), gripper=pr2_gripper(),
                   config=config)
    assert int(out.failure[0]) == Failure.NONE


def test_bad_arguments_raise(box, config):
    g = _grasps([0, 0, 0.05], 0.05)
    with pytest.raises(ValueError, match="backend"):
        evaluate(box, g, gripper=pr2_gripper(), backend="bullet")
    with pytest.raises(TypeError, match="gripper"):
        evaluate(box, g, gripper="pr2")
    with pytest.raises(ValueError, match="target"):
        evaluate(box, g, gripper=pr2_gripper(), target=3)
    with pytest.raises(ValueError, match=r"\[B, K\]"):
        evaluate([box, box], g, gripper=pr2_gripper())
    with pytest.raises(TypeError, match="scene"):
        evaluate("box", g, gripper=pr2_gripper())
    # Under the suite's jaxtyping hook, Grasps' own shape check may reject the bad width
    # first (a TypeError naming the field); either way the argument is named.
    with pytest.raises((ValueError, TypeError), match="width"):
        bad = dataclasses.replace(g, width=jnp.zeros(3))
        evaluate(box, bad, gripper=pr2_gripper(), config=config)


def test_cli_evaluate_prints_a_table(tmp_path, capsys):
    import json

    from jaxgrasp.cli import main

    scene_yaml = str(default_config_path().parent / "scenes" / "single.yaml")
    records = [{"position": [0.3, 0.3, 0.3], "quaternion": list(DOWN), "width": 0.05},
               {"position": [0.0, 0.0, 0.05], "quaternion": list(DOWN), "width": 0.5}]
    path = tmp_path / "grasps.json"
    path.write_text(json.dumps(records))
    rc = main(["evaluate", "--scene", scene_yaml, "--grasps", str(path), "--gripper", "pr2"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "no_contact" in out and "infeasible" in out and "0/2 succeeded" in out
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"position": [0, 0]}]))
    assert main(["evaluate", "--scene", scene_yaml, "--grasps", str(bad), "--gripper", "pr2"]) == 2
    from jaxgrasp.io import write_grasps_json

    io_path = tmp_path / "io.json"
    write_grasps_json(io_path, _grasps([[0.3, 0.3, 0.3]], 0.05))
    assert main(["evaluate", "--scene", scene_yaml, "--grasps", str(io_path), "--gripper",
                 "pr2"]) == 0
    assert "no_contact" in capsys.readouterr().out
