"""The template planner's speed-ups change no answer.

- The frame bucket (``plan._frame_bucket``): ``prepare`` keeps only a power-of-two prefix of
  the facet frames (the valid ones come first). The plan must choose the same grasps as on
  every ``K * max_facets`` frame slot (the padding frames invalid), for parallel-jaw and
  three-finger hands.
- The matching chunks (``distances.auto_chunk_size``): any chunk size gives the same costs
  up to the summation order of the tiles.
"""

import dataclasses
import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.grippers import load_gripper, pr2_gripper
from jaxgrasp.perception import segmentation as sg
from jaxgrasp.perception.plane import score_stride
from jaxgrasp.planners import protocol
from jaxgrasp.planners import templates as tp
from jaxgrasp.planners.templates.distances import auto_chunk_size, match_costs
from jaxgrasp.planners.templates.heightmap import Heightmap
from jaxgrasp.scene.render import render_scene
from jaxgrasp.scene.sampler import default_scene

tplan = importlib.import_module("jaxgrasp.planners.templates.plan")


def _padded(inputs, num_frames):
    """``inputs`` with its frames padded to ``num_frames`` invalid identity frames."""
    pad = num_frames - inputs.frames.shape[0]
    assert pad > 0
    eye = jnp.broadcast_to(jnp.eye(4, dtype=jnp.float32), (pad, 4, 4))
    return dataclasses.replace(
        inputs, frames=jnp.concatenate([inputs.frames, eye]),
        frame_object=jnp.concatenate([inputs.frame_object, jnp.zeros(pad, jnp.int32)]),
        frame_valid=jnp.concatenate([inputs.frame_valid, jnp.zeros(pad, bool)]))


@pytest.fixture(scope="module")
def scene():
    """The default tabletop scene (three objects), rendered at 320x240."""
    spec = default_scene()
    camera = dataclasses.replace(spec.camera, height=240, width=320)
    return render_scene(dataclasses.replace(spec, camera=camera))


@pytest.mark.parametrize("gripper, num_grasps", [(pr2_gripper(), 16),
                                                 (load_gripper("barrett"), 40)],
                         ids=["pr2", "barrett"])
def test_frame_bucket_plans_as_every_frame(scene, gripper, num_grasps):
    config = tp.default_config(num_grasps)
    planner = tp.make_templates(config)
    inputs = planner.prepare(scene, gripper=gripper)
    num_frames = inputs.frames.shape[0]
    num_clusters = inputs.object_points.shape[0]
    assert num_frames == tplan._frame_bucket(np.asarray([int(jnp.sum(inputs.frame_valid))]),
                                             num_clusters, config)
    assert num_frames < num_clusters * config.max_facets  # the bucket cut the frames
    assert num_frames * config.num_rotations >= num_grasps
    run = protocol.batched(planner)
    params = planner.init_params()
    cut = run(params, inputs, jax.random.key(0))
    every = run(params, _padded(inputs, num_clusters * config.max_facets),
                jax.random.key(0))
    assert bool(jnp.any(cut.grasps.valid))
    for name in ("status", "reason"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(every, name))
    np.testing.assert_array_equal(cut.grasps.valid, every.grasps.valid)
    ok = np.asarray(cut.grasps.valid)
    for name in ("entry", "num_candidates", "num_matched", "num_feasible", "num_valid"):
        np.testing.assert_array_equal(np.asarray(cut.info[name])[..., ok] if name == "entry"
                                      else cut.info[name],
                                      np.asarray(every.info[name])[..., ok] if name == "entry"
                                      else every.info[name])
    for name in ("position", "quaternion", "width", "score"):
        np.testing.assert_allclose(np.asarray(getattr(cut.grasps, name))[ok],
                                   np.asarray(getattr(every.grasps, name))[ok], rtol=1e-5,
                                   atol=1e-6)


def test_chunk_sizes_give_the_same_costs():
    rng = np.random.default_rng(0)
    num, entries, tiles, fails = 40, 5, 900, 3
    f = lambda *s: jnp.asarray(rng.uniform(-0.15, 0.075, s), jnp.float32)
    t = lambda *s: jnp.asarray(rng.integers(0, 4, s), jnp.int32)
    lib = tplan.LibraryArrays(
        heights=f(entries, tiles), types=t(entries, tiles), envelope=f(entries, tiles),
        template_from_grasp=jnp.zeros((entries, 4, 4)), fingers=jnp.zeros((entries, 2)),
        entry_valid=jnp.ones(entries, bool), failure_heights=f(fails, tiles),
        failure_types=t(fails, tiles), failure_entry=jnp.asarray([0, 2, 2], jnp.int32),
        failure_valid=jnp.asarray([True, True, False]))
    hms = Heightmap(f(num, tiles), t(num, tiles))
    for distance in ("A", "B"):
        params = tp.default_params(distance)
        ref = match_costs(hms, lib, params, distance=distance, chunk_size=num)
        for chunk in (None, 1, 7, 16):
            out = match_costs(hms, lib, params, distance=distance, chunk_size=chunk)
            for a, b in zip(out, ref, strict=True):
                np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-6)


def test_auto_chunk_size_is_a_power_of_two_within_the_budget():
    assert auto_chunk_size(512, 900, 17) == 16  # 2^18 pairs on the CPU backend
    assert auto_chunk_size(3, 900, 17) == 3
    assert auto_chunk_size(10, 10**6, 10**3) == 1
    for num in (1, 5, 1000, 4096):
        size = auto_chunk_size(num, 900, 17)
        assert 1 <= size <= num and (size == num or size & (size - 1) == 0)


@pytest.mark.parametrize("size", [(240, 320), (480, 640)])
def test_strided_ransac_scoring_segments_as_full_scoring(size):
    """The table RANSAC scores its hypotheses on ~16384 points (a fixed stride,
    ``segmentation.RANSAC_SCORE_POINTS``): on the default scene the plane, inliers, object
    points and clusters equal those of scoring on every pixel (so the grasps do too; on 8
    dev scenes x 2 sizes x 2 grippers x with and without a pose all 40 plans were equal)."""
    spec = default_scene()
    batch = render_scene(dataclasses.replace(spec, camera=dataclasses.replace(
        spec.camera, height=size[0], width=size[1])))
    cam = batch.camera
    camera = dataclasses.replace(cam, world_from_camera=jnp.asarray(cam.world_from_camera,
                                                                    jnp.float32))
    points, valid = tplan._world_points(jnp.asarray(batch.depth, jnp.float32), camera)
    assert score_stride(points.shape[0], sg.RANSAC_SCORE_POINTS) > 1
    viewpoint = jnp.asarray(cam.world_from_camera, jnp.float32)[:3, 3]
    seg = jax.jit(lambda k, s: sg.segment_scene(k, points, valid, viewpoint,
                                                ransac_score_points=s), static_argnums=1)
    for seed in range(3):
        strided = seg(jax.random.key(seed), sg.RANSAC_SCORE_POINTS)
        full = seg(jax.random.key(seed), None)
        for a, b in zip(jax.tree.leaves(strided), jax.tree.leaves(full), strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert int(jnp.sum(strided.cluster_valid)) == 3
