"""Tuning on real planners: features rescore the planners' own candidates; plan --params."""

from __future__ import annotations

import importlib
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import cli, io
from jaxgrasp.compose import tune as tn
from jaxgrasp.planners import quadtree as qt
from jaxgrasp.planners.planar_slices import tuning as planar_tuning
from tests.test_planar_slices import BOX, CAM, CFG, batch_of, box_depth
from tests.test_quadtree import CFG as QT_CFG
from tests.test_quadtree import HAND as QT_HAND
from tests.test_quadtree import PS as QT_PS
from tests.test_quadtree import square

ps_plan = importlib.import_module("jaxgrasp.planners.planar_slices.plan")


@pytest.fixture(scope="module")
def planar_case():
    planner = ps_plan.make_planar_slices(CFG)
    batch = batch_of(CAM, np.stack([box_depth(CAM, [BOX]),
                                    box_depth(CAM, [(0.01, 0.0, 0.015, 0.04, 0.02, -0.4)])]))
    inputs = ps_plan.inputs_of_config(batch, CFG)
    return planner, inputs


def test_planar_features_rescore_the_planners_grasps(planar_case):
    planner, inputs = planar_case
    params = planner.init_params()
    key = jax.random.key(0)
    candidates, result = tn.collect_candidates(planner, params, inputs, key=key)
    plain = ps_plan.plan(params, inputs, config=CFG, key=key)  # the planner's own path
    valid = np.asarray(result.grasps.valid)
    assert valid.sum() >= 2
    np.testing.assert_array_equal(valid, np.asarray(plain.grasps.valid))
    np.testing.assert_allclose(np.asarray(result.grasps.position)[valid],
                               np.asarray(plain.grasps.position)[valid], atol=1e-6)
    weights = planar_tuning.tunable(params)
    scores = jax.vmap(lambda f: planar_tuning.candidate_scores(weights, f))(candidates.features)
    np.testing.assert_allclose(np.asarray(scores)[valid],
                               np.asarray(result.grasps.score)[valid], rtol=1e-4, atol=1e-5)
    # the gradient of the objective reaches theta and the discount scale through features
    success = jnp.asarray(np.where(valid, np.arange(valid.shape[1]) % 2, 0), jnp.float32)
    spec = tn.tuning_spec(planner)
    grad = jax.grad(lambda w: tn.objective(spec, w, weights, candidates.features,
                                           candidates.valid, success, temperature=0.3,
                                           regularization=0.0)[0])(weights)
    assert np.all(np.isfinite(np.asarray(grad["theta"])))
    assert np.any(np.abs(np.asarray(grad["theta"])) > 0)


def test_quadtree_features_rescore_the_planners_grasps():
    planner = qt.make_quadtree_image(QT_CFG)
    params = planner.init_params()
    images = jnp.asarray(np.stack([square(), square(lo=12, hi=44)]))
    inputs = planner.prepare(images, gripper=QT_HAND, pixel_size=QT_PS)
    candidates, result = tn.collect_candidates(planner, params, inputs, key=jax.random.key(0))
    valid = np.asarray(result.grasps.valid)
    assert valid.any()
    spec = tn.tuning_spec(planner)
    scores = jax.vmap(lambda f: spec.scores(spec.tunable(params), f))(candidates.features)
    np.testing.assert_allclose(np.asarray(scores)[valid],
                               np.asarray(result.grasps.score)[valid], rtol=1e-5)


def test_templates_features_rescore_the_planners_grasps():
    """Distance B's linear features give back the planner's -m on a rendered scene."""
    from jaxgrasp.planners import protocol

    entry = protocol.get_planner("templates")
    planner = entry.make(entry.default_config(4))
    scenes = tn.scene_set("cluttered:1")
    inputs = tn.prepare_scenes(planner, scenes, gripper=_pr2())
    candidates, result = tn.collect_candidates(planner, planner.init_params(), inputs,
                                               key=jax.random.key(0))
    valid = np.asarray(result.grasps.valid)
    assert valid.any()
    spec = tn.tuning_spec(planner)
    scores = jax.vmap(lambda f: spec.scores(spec.tunable(planner.init_params()), f))(
        candidates.features)
    np.testing.assert_allclose(np.asarray(scores)[valid],
                               np.asarray(result.grasps.score)[valid], rtol=1e-4)


def test_tuned_yaml_round_trips_through_plan_params(tmp_path, planar_case, capsys):
    planner, _ = planar_case
    entry_planner = tn.protocol.get_planner("planar_slices")
    registry_planner = entry_planner.make(entry_planner.default_config(4))
    params = registry_planner.init_params()
    tuned = params.replace(theta=jnp.asarray([0.5, 1.5, 1.0], jnp.float32))
    weights = tn.save_weights(tmp_path / "weights.yaml", registry_planner, tuned)
    depth = box_depth(CAM, [BOX])
    io.write_depth(tmp_path / "depth.npy", depth)
    io.write_intrinsics(tmp_path / "camera.json", CAM)
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps(np.asarray(CAM.world_from_camera).tolist()))
    common = ["plan", "--depth", str(tmp_path / "depth.npy"), "--intrinsics",
              str(tmp_path / "camera.json"), "--camera-pose", str(pose), "--num-grasps", "4",
              "-q"]
    assert cli.main([*common, "--params", str(weights), "--out", str(tmp_path / "t")]) == 0
    capsys.readouterr()
    written = json.loads((tmp_path / "t" / "grasps.json").read_text())
    assert written["metadata"]["params"] == str(weights)
    # the same grasps as planning with the tuned params through the library
    batch = io.make_depth_batch(depth, CAM)
    want = tn.plan_with_weights("planar_slices", weights, batch, gripper=_pr2(),
                                key=jax.random.key(0), num_grasps=4)
    direct = tn.protocol.batched(registry_planner)(
        tuned, registry_planner.prepare(batch, gripper=_pr2()), jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(want.grasps.score), np.asarray(direct.grasps.score))
    got = io.read_grasps_json(tmp_path / "t" / "grasps.json")
    got_grasps = got[0] if isinstance(got, tuple) else got
    np.testing.assert_allclose(np.asarray(got_grasps.score)[np.asarray(want.grasps.valid)],
                               np.asarray(want.grasps.score)[np.asarray(want.grasps.valid)],
                               rtol=1e-5)
    # a file for another planner is refused, naming --params' argument
    (tmp_path / "other.yaml").write_text("format_version: 1\nplanner: quadtree\n"
                                         "weights: {a: 1.0, b: 1.0, c: 1.0}\n")
    assert cli.main([*common, "--params", str(tmp_path / "other.yaml"), "--out",
                     str(tmp_path / "u")]) == 2
    assert "params" in capsys.readouterr().err


def _pr2():
    from jaxgrasp.grippers import load_gripper

    return load_gripper("pr2")


def test_tune_help_imports_nothing_heavy():
    """``jaxgrasp tune --help`` imports neither the tuner, optax, MuJoCo nor matplotlib
    (``import jaxgrasp`` itself brings in JAX, for every command alike)."""
    import subprocess
    import sys

    code = ("import argparse, contextlib, io, sys\n"
            "from jaxgrasp.commands import tune\n"
            "parser = argparse.ArgumentParser(prog='jaxgrasp')\n"
            "tune.register(parser.add_subparsers())\n"
            "with contextlib.redirect_stdout(io.StringIO()) as text:\n"
            "    try: parser.parse_args(['tune', '--help'])\n"
            "    except SystemExit: pass\n"
            "heavy = ('jaxgrasp.compose.tune', 'optax', 'mujoco', 'matplotlib')\n"
            "print('--scenes' in text.getvalue(), any(m in sys.modules for m in heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "True False"
