"""mjx.ray depth rendering: vs mujoco.Renderer, vs the NumPy ray caster, jit and vmap, noise."""

import dataclasses
import logging

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_render import render_reference
from scipy.ndimage import binary_erosion

from jaxgrasp.scene import (
    CameraSpec,
    GeomSpec,
    ObjectSpec,
    PlacedObject,
    SceneSpec,
    SensorNoise,
    apply_noise,
    camera_from_spec,
    edge_mask,
    make_object,
    render_depth,
    render_depth_mujoco,
    render_scene,
    render_scenes,
    scene_model,
)
from jaxgrasp.types import DepthBatch

SMALL = CameraSpec(height=48, width=64, pos=(0.0, -0.3, 0.45))


@pytest.fixture(scope="module")
def scene():
    """Boxes, a sphere, a capsule, a mesh rock, a mug and a true cylinder geom."""
    rng = np.random.default_rng(3)
    specs = [("mug", -0.08, 0.0), ("rock", 0.08, 0.0), ("capsule", 0.0, 0.08),
             ("sphere", 0.0, -0.08), ("box", 0.0, 0.0)]
    objs = [PlacedObject(make_object(f, rng), (x, y, 0.05), (0.9, 0.1, 0.2, 0.3))
            for f, x, y in specs]
    cyl = ObjectSpec("c", "cyl", (GeomSpec("cylinder", (0.03, 0.04), quat=(0.8, 0.6, 0, 0)),))
    objs.append(PlacedObject(cyl, (0.12, 0.09, 0.05)))
    return SceneSpec(tuple(objs), camera=SMALL)


@pytest.fixture(scope="module")
def rendered(scene):
    return render_scene(scene)


def _interior(seg):
    """Pixels whose 3x3 neighbourhood has one segment label (away from depth edges)."""
    inner = np.zeros(seg.shape, bool)
    for label in np.unique(seg):
        inner |= binary_erosion(seg == label, np.ones((3, 3)))
    return inner


def test_output_types_and_segmentation(scene, rendered):
    assert isinstance(rendered, DepthBatch)
    assert rendered.depth.shape == (48, 64) and rendered.depth.dtype == jnp.float32
    assert rendered.segmentation.dtype == jnp.int32
    seg = np.asarray(rendered.segmentation)
    assert set(np.unique(seg)) <= set(range(-1, len(scene.objects) + 1))
    assert {0, 1, 2, 3, 4, 5}.issubset(set(np.unique(seg)))  # table and objects visible
    depth = np.asarray(rendered.depth)
    assert np.all((depth == 0) == (seg == -1))
    assert rendered.camera.height == 48 and rendered.camera.width == 64


def test_matches_mujoco_renderer(scene, rendered):
    """Tolerance: 1 mm on pixels where both hit and the 3x3 neighbourhood is one segment;
    the hit masks agree on >= 98% of pixels (they disagree at most on silhouette pixels)."""
    ours = np.asarray(rendered.depth)
    gl = render_depth_mujoco(scene)
    assert gl.shape == ours.shape
    assert np.mean((ours > 0) == (gl > 0)) >= 0.98
    both = (ours > 0) & (gl > 0) & _interior(np.asarray(rendered.segmentation))
    assert both.mean() > 0.5
    np.testing.assert_allclose(ours[both], gl[both], atol=1e-3)


def test_matches_numpy_reference(scene, rendered):
    ref_depth, ref_seg = render_reference(scene)
    ours, seg = np.asarray(rendered.depth), np.asarray(rendered.segmentation)
    assert np.mean(seg == ref_seg) >= 0.995
    both = (seg == ref_seg) & (ref_seg >= 0)
    np.testing.assert_allclose(ours[both], ref_depth[both], atol=1e-4)
    assert np.all(ours[ref_seg == -1][seg[ref_seg == -1] == -1] == 0)


@pytest.fixture(scope="module")
def small_scene():
    """Two primitives: a cheap model for the jit and vmap checks."""
    rng = np.random.default_rng(0)
    objs = (PlacedObject(make_object("box", rng), (0.0, 0.0, 0.04)),
            PlacedObject(make_object("capsule", rng), (0.06, 0.02, 0.03)))
    tiny = CameraSpec(height=12, width=16, fovy=30.0, pos=(0.0, -0.3, 0.45))
    return SceneSpec(objs, camera=tiny)


def test_mesh_planes_match_mjx_triangles(scene, rendered):
    """The convex-plane mesh path agrees with mjx.ray's own per-triangle mesh path."""
    _, m, d = scene_model(scene)
    tri = render_depth(m, d, camera_from_spec(SMALL), mesh_method="mjx")
    seg, seg_tri = np.asarray(rendered.segmentation), np.asarray(tri.segmentation)
    assert np.mean(seg == seg_tri) >= 0.995
    same = seg == seg_tri
    np.testing.assert_allclose(np.asarray(rendered.depth)[same], np.asarray(tri.depth)[same],
                               atol=1e-4)


def test_no_recompile_and_vmap_over_scenes(small_scene):
    model, m, d = scene_model(small_scene)
    tiny = camera_from_spec(small_scene.camera)

    def batched(qpos):
        data = jax.tree.map(lambda x: jnp.broadcast_to(x, qpos.shape[:-1] + jnp.shape(x)), d)
        return data.replace(qpos=qpos)

    first = render_depth(m, batched(d.qpos[None]), tiny)
    jax.block_until_ready(first.depth)
    moved = batched(d.qpos.at[2].add(0.02)[None])  # lift the box by 2 cm
    jax.block_until_ready(moved.qpos)
    records = []
    handler = logging.Handler()
    handler.emit = lambda record: records.append(record.getMessage())
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    try:
        with jax.log_compiles():
            again = render_depth(m, moved, tiny)
            jax.block_until_ready(again.depth)
    finally:
        logger.removeHandler(handler)
    assert not [r for r in records if "Compiling" in r], records
    assert not np.array_equal(np.asarray(again.depth), np.asarray(first.depth))

    # batch shapes (), (1,), (3, 2): every element equals the render of its own qpos
    shifts = jnp.asarray(0.005 * np.arange(6, dtype=np.float32).reshape(3, 2))
    qpos = jnp.broadcast_to(d.qpos, (3, 2) + d.qpos.shape).at[..., 2].add(shifts)
    out = render_depth(m, batched(qpos), tiny)
    assert out.depth.shape == (3, 2, 12, 16) and out.segmentation.shape == (3, 2, 12, 16)
    assert out.camera.fx.shape == (3, 2)
    for idx in np.ndindex(3, 2):
        one = render_depth(m, batched(qpos[idx][None]), tiny)
        assert one.depth.shape == (1, 12, 16)
        np.testing.assert_allclose(np.asarray(out.depth[idx]), np.asarray(one.depth[0]),
                                   atol=2e-5)
        np.testing.assert_array_equal(np.asarray(out.segmentation[idx]),
                                      np.asarray(one.segmentation[0]))
    unbatched = render_depth(m, d.replace(qpos=qpos[2, 1]), tiny)
    assert unbatched.depth.shape == (12, 16)
    np.testing.assert_allclose(np.asarray(unbatched.depth), np.asarray(out.depth[2, 1]),
                               atol=2e-5)
    assert len(set(np.asarray(out.depth).reshape(6, -1).sum(1).round(4))) == 6
    # all six scenes vmapped together (the GPU default) give the same images
    vm = render_depth(m, batched(qpos), tiny, scene_block=6)
    np.testing.assert_allclose(np.asarray(vm.depth), np.asarray(out.depth), atol=2e-5)
    np.testing.assert_array_equal(np.asarray(vm.segmentation), np.asarray(out.segmentation))


def test_render_scenes_batches_poses(small_scene):
    moved = dataclasses.replace(small_scene, objects=(
        dataclasses.replace(small_scene.objects[0], pos=(0.02, 0.0, 0.04)),
        small_scene.objects[1]))
    out = render_scenes([small_scene, moved])
    assert out.depth.shape == (2, 12, 16)
    np.testing.assert_allclose(np.asarray(out.depth[1]), np.asarray(render_scene(moved).depth),
                               atol=2e-5)
    assert not np.array_equal(np.asarray(out.depth[0]), np.asarray(out.depth[1]))
    other = dataclasses.replace(small_scene, objects=small_scene.objects[:1])
    with pytest.raises(ValueError, match="scenes\\[1\\]"):
        render_scenes([small_scene, other])


def test_geom_mask_hides_table(small_scene):
    model, m, d = scene_model(small_scene)
    camera = camera_from_spec(small_scene.camera)
    mask = np.ones(model.ngeom, bool)
    mask[0] = False  # the table
    out = render_depth(m, d, camera, geom_mask=mask)
    full = np.asarray(render_depth(m, d, camera).segmentation)
    seg = np.asarray(out.segmentation)
    assert 0 in np.unique(full) and 0 not in np.unique(seg)
    np.testing.assert_array_equal(seg[full > 0], full[full > 0])
    assert np.all(np.asarray(out.depth)[full == 0] == 0)


def test_render_bad_input(scene):
    model, m, d = scene_model(scene)
    camera = camera_from_spec(SMALL)
    with pytest.raises(TypeError, match="scene"):
        render_scene("not a scene")
    with pytest.raises(ValueError, match="key"):
        render_scene(scene, noise=SensorNoise())
    with pytest.raises(TypeError, match="noise"):
        render_scene(scene, noise=0.1, key=jax.random.key(0))
    with pytest.raises(ValueError, match="geom_mask"):
        render_depth(m, d, camera, geom_mask=np.ones(3, bool))
    with pytest.raises(TypeError, match="camera"):
        render_depth(m, d, SMALL)
    with pytest.raises(ValueError, match="mesh_method"):
        render_depth(m, d, camera, mesh_method="bvh")
    with pytest.raises(TypeError, match="mjx_model"):
        render_depth(model, d, camera)
    with pytest.raises(ValueError, match="at least one object"):
        render_scene(SceneSpec(()))


# ---------------------------------------------------------------------------- noise


def test_noise_statistics_and_determinism():
    depth = jnp.full((200, 200), 0.8, jnp.float32)
    noise = SensorNoise(depth_sigma=0.001, depth_sigma_quadratic=0.002, dropout_prob=0.1,
                        edge_dropout=0.0)
    key = jax.random.key(1)
    out = np.asarray(apply_noise(key, depth, noise=noise))
    np.testing.assert_array_equal(out, np.asarray(apply_noise(key, depth, noise=noise)))
    assert not np.array_equal(out, np.asarray(apply_noise(jax.random.key(2), depth,
                                                          noise=noise)))
    kept = out[out > 0]
    assert abs(np.mean(out == 0) - 0.1) < 0.01  # dropout rate
    sigma = 0.001 + 0.002 * 0.8**2
    assert abs(kept.std() - sigma) < 0.05 * sigma
    assert abs(kept.mean() - 0.8) < 3 * sigma / np.sqrt(kept.size) + 1e-5


def test_noise_edges_holes_and_batch():
    depth = np.full((2, 3, 20, 20), 0.5, np.float32)
    depth[..., :, 10:] = 0.7  # a step edge between columns 9 and 10
    depth[..., :3, :3] = 0.0  # a hole
    edges = np.asarray(edge_mask(jnp.asarray(depth[0, 0]), 0.01))
    assert edges[:, 9].all() and edges[:, 10].all() and not edges[5:, 4].any()
    assert edges[3, 1] and not edges[0, 0]  # next to the hole; the hole itself is not valid
    noise = SensorNoise(depth_sigma=0.0, depth_sigma_quadratic=0.0, dropout_prob=0.0,
                        edge_dropout=1.0)
    out = np.asarray(apply_noise(jax.random.key(0), jnp.asarray(depth), noise=noise))
    assert out.shape == depth.shape
    assert np.all(out[..., :, 9:11] == 0)
    assert np.all(out[..., :3, :3] == 0)
    np.testing.assert_array_equal(out[..., 5:, 4], depth[..., 5:, 4])
    # a single image of the batch under vmap with its own key equals the direct call
    keys = jax.random.split(jax.random.key(3), 2)
    vm = jax.vmap(lambda k, x: apply_noise(k, x, noise=SensorNoise()))(keys, depth[:, 0])
    np.testing.assert_array_equal(np.asarray(vm[1]), np.asarray(
        apply_noise(keys[1], jnp.asarray(depth[1, 0]), noise=SensorNoise())))


def test_noise_bad_input():
    with pytest.raises(ValueError, match="dropout_prob"):
        SensorNoise(dropout_prob=1.5)
    with pytest.raises(ValueError, match="depth_sigma"):
        SensorNoise(depth_sigma=-1.0)
    with pytest.raises(ValueError, match="depth"):
        apply_noise(jax.random.key(0), jnp.zeros(5), noise=SensorNoise())
    with pytest.raises(TypeError, match="noise"):
        apply_noise(jax.random.key(0), jnp.zeros((4, 4)), noise={"depth_sigma": 0.1})


def test_render_scene_with_noise_is_deterministic(scene, rendered):
    noise = SensorNoise(dropout_prob=0.05)
    a = render_scene(scene, noise=noise, key=jax.random.key(7))
    b = render_scene(scene, noise=noise, key=jax.random.key(7))
    np.testing.assert_array_equal(np.asarray(a.depth), np.asarray(b.depth))
    clean = np.asarray(rendered.depth)
    noisy = np.asarray(a.depth)
    assert np.all(noisy[clean == 0] == 0)
    assert 0.02 < np.mean((noisy == 0) & (clean > 0)) < 0.3
