"""MJX backend against MuJoCo C: same outcomes, compiled once per topology, batched scenes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.sim import SimConfig, evaluate, make_evaluator
from jaxgrasp.sim.agreement import agreement_scene, perturbed_grasps
from jaxgrasp.types import Failure, Grasps

K = 24  # one compiled size for the whole module


@pytest.fixture(scope="module")
def config():
    return SimConfig.from_yaml()


@pytest.fixture(scope="module")
def box_scene():
    return agreement_scene("box")[0]


@pytest.fixture(scope="module")
def grasps():
    """22 perturbed grasps, then a NaN position and a zero quaternion."""
    g = perturbed_grasps("box", K - 2, seed=1)
    nan_pos = jnp.array([[jnp.nan, 0.0, 0.05]], jnp.float32)
    cat = lambda a, b: jnp.concatenate([a, b])
    return Grasps(
        position=cat(g.position, cat(nan_pos, jnp.array([[0.0, 0.0, 0.05]]))),
        quaternion=cat(g.quaternion, jnp.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])),
        width=cat(g.width, jnp.array([0.05, 0.05])),
        score=jnp.zeros(K), valid=jnp.ones(K, bool),
    )


@pytest.fixture(scope="module")
def evaluator(box_scene, config):
    return make_evaluator(box_scene, gripper=pr2_gripper(), config=config)


@pytest.fixture(scope="module")
def mjx_out(evaluator, grasps):
    return evaluator(grasps)


def test_mjx_agrees_with_c(box_scene, grasps, config, mjx_out):
    c_out = evaluate(box_scene, grasps, gripper=pr2_gripper(), config=config, backend="mujoco")
    fc, fx = np.asarray(c_out.failure), np.asarray(mjx_out.failure)
    assert len(set(fc.tolist())) >= 3, f"the set should mix outcomes, got {fc}"
    assert np.sum(fc == Failure.NONE) >= 4
    agree = np.mean(fc == fx)
    assert agree >= 0.95, f"MJX/C agreement {agree:.2f}: C {fc} MJX {fx}"
    both = (fc == Failure.NONE) & (fx == Failure.NONE)
    np.testing.assert_allclose(np.asarray(mjx_out.lift_height)[both],
                               np.asarray(c_out.lift_height)[both], atol=0.01)


def test_bad_grasps_infeasible_in_mjx(mjx_out):
    assert np.asarray(mjx_out.failure)[-2:].tolist() == [Failure.INFEASIBLE] * 2
    assert not np.any(np.asarray(mjx_out.success_strict)[-2:])


def test_second_call_does_not_recompile(evaluator, grasps, mjx_out, box_scene, config):
    before = evaluator.rollout._cache_size()
    again = evaluator(grasps)
    np.testing.assert_array_equal(np.asarray(again.failure), np.asarray(mjx_out.failure))
    # a scene of the same topology (other sizes) reuses the compiled rollout
    other = SceneSpec(objects=(PlacedObject(ObjectSpec(
        name="box", family="box", geoms=(GeomSpec("box", (0.02, 0.03, 0.035)),), mass=0.3),
        (0.0, 0.0, 0.035)),))
    ev2 = make_evaluator(other, gripper=pr2_gripper(), config=config)
    assert ev2.rollout is evaluator.rollout
    ev2(grasps)
    assert evaluator.rollout._cache_size() == before


def test_batched_scenes_match_c(config):
    sizes = [(0.025, 0.03, 0.04), (0.03, 0.025, 0.05)]
    scenes = [SceneSpec(objects=(PlacedObject(ObjectSpec(
        name="box", family="box", geoms=(GeomSpec("box", s),), mass=0.2), (0.0, 0.0, s[2])),))
        for s in sizes]
    pos = np.array([[[0, 0, 0.05], [0, 0, 0.3], [0.0, 0.0, 0.05]],
                    [[0, 0, 0.075], [0, 0, 0.3], [0.0, 0.0, 0.075]]], np.float32)
    width = np.array([[0.05, 0.05, 0.02], [0.06, 0.06, 0.02]], np.float32)
    g = Grasps(position=jnp.asarray(pos), quaternion=jnp.tile(jnp.array([0.0, 1, 0, 0]),
                                                            (2, 3, 1)),
               width=jnp.asarray(width), score=jnp.zeros((2, 3)), valid=jnp.ones((2, 3), bool))
    out = evaluate(scenes, g, gripper=pr2_gripper(), config=config, backend="mjx")
    assert out.failure.shape == (2, 3)
    expected = [Failure.NONE, Failure.NO_CONTACT, Failure.PREMATURE_CONTACT]
    assert np.asarray(out.failure).tolist() == [expected, expected]
    c = evaluate(scenes, g, gripper=pr2_gripper(), config=config, backend="mujoco")
    np.testing.assert_array_equal(np.asarray(c.failure), np.asarray(out.failure))
    assert jax.tree.structure(out) == jax.tree.structure(c)


def test_scenes_of_mixed_structure_are_grouped(config):
    """A list of scenes whose models differ in structure (a box, a cylinder, a box) runs as one
    stacked rollout per structure; each scene's outcomes equal MuJoCo C's."""
    box = lambda s: ObjectSpec(name="box", family="box", geoms=(GeomSpec("box", s),), mass=0.2)
    cyl = ObjectSpec(name="can", family="cylinder", geoms=(GeomSpec("cylinder", (0.03, 0.05)),),
                     mass=0.2)
    scenes = [SceneSpec(objects=(PlacedObject(box((0.025, 0.03, 0.04)), (0.0, 0.0, 0.04)),)),
              SceneSpec(objects=(PlacedObject(cyl, (0.0, 0.0, 0.05)),)),
              SceneSpec(objects=(PlacedObject(box((0.03, 0.025, 0.05)), (0.0, 0.0, 0.05)),))]
    pos = np.array([[[0, 0, 0.05], [0, 0, 0.3], [0.0, 0.0, 0.05]],
                    [[0, 0, 0.07], [0, 0, 0.3], [0.0, 0.0, 0.07]],
                    [[0, 0, 0.075], [0, 0, 0.3], [0.0, 0.0, 0.075]]], np.float32)
    width = np.array([[0.05, 0.05, 0.02], [0.07, 0.07, 0.02], [0.06, 0.06, 0.02]], np.float32)
    g = Grasps(position=jnp.asarray(pos),
               quaternion=jnp.tile(jnp.array([0.0, 1, 0, 0]), (3, 3, 1)),
               width=jnp.asarray(width), score=jnp.zeros((3, 3)), valid=jnp.ones((3, 3), bool))
    out = evaluate(scenes, g, gripper=pr2_gripper(), config=config, backend="mjx")
    assert out.failure.shape == (3, 3)
    c = evaluate(scenes, g, gripper=pr2_gripper(), config=config, backend="mujoco")
    np.testing.assert_array_equal(np.asarray(c.failure), np.asarray(out.failure))
    assert np.asarray(out.failure)[:, 1].tolist() == [Failure.NO_CONTACT] * 3
    assert np.asarray(out.failure)[0, 0] == Failure.NONE
