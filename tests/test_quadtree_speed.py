"""The quadtree planner's speed-ups change no result.

Two reformulations of the same computation (experiments/bench_quadtree.py measures the time):

- the depth entry plans on a crop of the top view (``planner.CROP_SIZES``) placed in the full
  image by ``origin``: every answer (grasps, contacts, per-level counts, bbox, centre) must
  equal, bit for bit, the plan on the full top view, for a part in the middle, a part at the
  image's corner (the crop edge is the image's edge) and a scene with a second blob far from
  the largest one;
- the breadth-first search runs its early levels with 4^l node slots
  (``search.node_stages``): the result must equal the one-stage search with ``max_nodes``
  slots at every level, at depths where the stages switch and where nodes are dropped.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.grippers import GripperGeometry, pr2_gripper
from jaxgrasp.planners import protocol
from jaxgrasp.planners import quadtree as qt
from jaxgrasp.planners.quadtree import planner as qp
from jaxgrasp.planners.quadtree import search as qs
from jaxgrasp.types import Camera, DepthBatch

CFG = qt.QuadtreeConfig(max_nodes=256, num_grasps=4, collision_candidates=32)
HEIGHT, WIDTH, F = 240, 320, 300.0


def _scene(blocks, distance=0.5):
    """A top-down depth map with 2 cm blocks ``(row0, row1, col0, col1)`` (pose known)."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[2, 3] = distance
    camera = Camera.create(fx=F, fy=F, cx=(WIDTH - 1) / 2, cy=(HEIGHT - 1) / 2, height=HEIGHT,
                           width=WIDTH, world_from_camera=pose)
    depth = np.full((HEIGHT, WIDTH), distance, np.float32)
    for r0, r1, c0, c1 in blocks:
        depth[r0:r1, c0:c1] = distance - 0.02
    depth[r0 + 3:r0 + 6, c0 + 3:c0 + 6] = distance  # a hole in the last block
    return DepthBatch(depth=jnp.asarray(depth), camera=camera)


def _leaves_equal(a, b):
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb)
    return all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
               for x, y in zip(la, lb, strict=True))


@pytest.mark.parametrize("blocks", [
    [(70, 110, 90, 150)],  # in the middle
    [(210, 240, 270, 320)],  # at the corner: the crop ends with the image
    [(60, 64, 60, 64), (80, 120, 100, 160)],  # a second, small blob: both inside the crop
])
def test_crop_plans_as_the_full_top_view(blocks):
    planner = qt.make_quadtree(CFG)
    run = protocol.batched(planner)
    params = planner.init_params()
    inputs = planner.prepare(_scene(blocks), gripper=pr2_gripper())
    side = qp.CROP_SIZES[0]
    assert inputs.image.shape == (side, side) and inputs.image_shape == (HEIGHT, WIDTH)
    row, col = (int(v) for v in np.asarray(inputs.origin))
    full = np.zeros((HEIGHT, WIDTH), np.uint8)
    full[row:row + side, col:col + side] = np.asarray(inputs.image)
    mask = np.asarray(_scene(blocks).depth) < 0.495
    assert np.array_equal(full > 0, mask)  # every object pixel is inside the crop
    uncropped = dataclasses.replace(inputs, image=jnp.asarray(full),
                                    origin=jnp.zeros(2, jnp.int32))
    cropped_result = run(params, inputs, jax.random.key(0))
    full_result = run(params, uncropped, jax.random.key(0))
    assert bool(jnp.any(full_result.grasps.valid))
    assert _leaves_equal(cropped_result, full_result)


@pytest.mark.parametrize("blocks", [
    [(10, 14, 10, 14), (150, 200, 200, 260)],  # a far blob that the crop cuts off
    [(100, 110, 50, 200), (150, 200, 200, 260)],  # a long thin blob, partly in the crop
    [(20, 71, 20, 80), (150, 200, 200, 260)],  # the largest blob is not the last one
])
def test_crop_around_the_largest_blob_plans_as_the_full_top_view(blocks):
    """The crop holds the largest blob only; other blobs may be cut or left out, and the
    plan on the crop equals the plan on the whole top view with every blob in it."""
    planner = qt.make_quadtree(CFG)
    run = protocol.batched(planner)
    params = planner.init_params()
    batch = _scene(blocks)
    inputs = planner.prepare(batch, gripper=pr2_gripper())
    side = qp.CROP_SIZES[0]
    assert inputs.image.shape == (side, side)
    mask = np.asarray(batch.depth) < 0.495
    full = dataclasses.replace(inputs, image=jnp.asarray(mask.astype(np.uint8) * 255),
                               origin=jnp.zeros(2, jnp.int32))
    cropped_result = run(params, inputs, jax.random.key(0))
    full_result = run(params, full, jax.random.key(0))
    assert bool(jnp.any(full_result.grasps.valid))
    assert _leaves_equal(cropped_result, full_result)


def test_largest_blob_matches_the_jax_rule():
    rng = np.random.default_rng(5)
    for _ in range(20):
        mask = rng.random((40, 50)) < 0.45
        blob = qp.largest_blob(mask)
        ref, _ = qt.largest_component(jnp.asarray(mask))
        assert np.array_equal(blob, np.asarray(ref))
    tie = np.zeros((10, 10), bool)
    tie[1:3, 1:3] = tie[6:8, 6:8] = True
    assert np.array_equal(qp.largest_blob(tie),
                          np.asarray(qt.largest_component(jnp.asarray(tie))[0]))
    assert not qp.largest_blob(np.zeros((5, 5), bool)).any()


def test_crop_window_margins_and_buckets():
    masks = np.zeros((2, 300, 700), bool)
    masks[0, 10:20, 5:15] = True
    masks[1, 60:260, 600:700] = True  # 200 px tall: the 384 bucket, capped at 300 rows
    (h, w), origins = qp.crop_window(masks)
    assert (h, w) == (300, 384)
    for m, (r, c) in zip(masks, origins, strict=True):
        rows, cols = np.nonzero(m)
        assert 0 <= r <= 300 - h and 0 <= c <= 700 - w
        # margin pixels on every side, or the crop's edge is the image's
        assert rows.min() - r >= qp.CROP_MARGIN or r == 0
        assert r + h - 1 - rows.max() >= qp.CROP_MARGIN or r + h == 300
        assert cols.min() - c >= qp.CROP_MARGIN or c == 0
        assert c + w - 1 - cols.max() >= qp.CROP_MARGIN or c + w == 700
        assert rows.max() < r + h and cols.max() < c + w
    assert origins[1, 1] == 700 - 384  # the part at the right edge: the crop ends there
    big = np.ones((1, 600, 700), bool)
    assert qp.crop_window(big)[0] == (600, 700)  # beyond the last bucket: the full image


@pytest.mark.parametrize("max_cost, max_nodes", [(0.3, 256), (0.0, 256), (0.0, 100)])
def test_node_stages_search_as_one_stage(monkeypatch, max_cost, max_nodes):
    """max_cost 0 runs every level (the stages switch after level 3); 100 slots drop
    nodes."""
    config = dataclasses.replace(CFG, max_cost=max_cost, max_nodes=max_nodes, max_levels=7)
    rng = np.random.default_rng(3)
    image = np.zeros((96, 96), np.uint8)
    yy, xx = np.mgrid[:96, :96]
    image[((yy - 48) ** 2 / 900 + (xx - 44) ** 2 / 400) < 1] = 255
    image[rng.integers(0, 96, 40), rng.integers(0, 96, 40)] = 0  # ragged: many shell nodes
    rep = qt.represent(image, config=config)
    hand = qs.hand_pixels(GripperGeometry.of(pr2_gripper()), jnp.float32(0.0008),
                          config=config)
    params = qt.default_params(config)

    def run():
        return jax.jit(lambda f, s: qs.search(params, f, s, hand, config=config))(
            rep.final, rep.solid)

    assert len(qs.node_stages(config)) > 1
    staged = run()
    monkeypatch.setattr(qs, "node_stages", lambda c: ((c.max_levels, c.max_nodes),))
    single = run()
    assert _leaves_equal(staged, single)
    if max_cost == 0.0:
        assert int(staged[2]["stop_level"]) >= 5
    if max_nodes == 100:
        assert bool(staged[2]["truncated"])


def test_largest_blob_box_is_the_box_of_the_largest_blob():
    rng = np.random.default_rng(9)
    masks = rng.random((12, 40, 50)) < 0.45
    masks[3] = False  # no pixel
    masks[4] = False
    masks[4, 1:3, 1:3] = masks[4, 6:8, 6:8] = True  # a tie
    boxes = qp._blob_boxes(masks)  # a batch: the thread pool
    for mask, box in zip(masks, boxes, strict=True):
        blob = qp.largest_blob(mask)
        assert box == qp._largest_blob_box(mask)
        if not blob.any():
            assert box is None
            continue
        rows, cols = np.nonzero(blob)
        assert box == (rows.min(), rows.max(), cols.min(), cols.max())
    blobs = np.stack([qp.largest_blob(m) for m in masks])
    assert np.array_equal(qp._crop_of_boxes(boxes, 40, 50)[1], qp.crop_window(blobs)[1])


def _reference_top_view(depth, fx, fy, cx, cy, pose, table_height, min_height):
    """NumPy reference of one scene's top view: (mask, (pixel size, mid depth, thickness))."""
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0).astype(np.float64)
    rows, cols = np.mgrid[:depth.shape[0], :depth.shape[1]].astype(np.float64)
    ray = np.stack([(cols - cx) / fx, (rows - cy) / fy, np.ones_like(rows)], -1)
    z = d * (ray @ np.asarray(pose, np.float64)[2, :3]) + pose[2, 3]
    table = np.median(z[valid]) if table_height is None else table_height
    above = valid & (z > table + min_height)
    top = np.median(d[above]) if above.any() else np.median(d[valid])
    thick = np.median(z[above] - table) if above.any() else min_height
    return above, np.array([top / fx, top + 0.5 * thick, thick])


@pytest.mark.parametrize("table_height", [None, 0.0])
def test_device_top_view_matches_reference_under_jit_and_vmap(table_height):
    """The accelerator path of ``prepare_depth`` (one jitted, vmapped call over the batch)
    against a NumPy reference, and against the host path scene by scene."""
    scenes = [_scene([(70, 110, 90, 150)]), _scene([(60, 64, 60, 64), (80, 121, 100, 161)], 0.6),
              _scene([(10, 30, 10, 30)], 0.45)]
    depth = np.stack([np.asarray(s.depth) for s in scenes])
    depth[1, :5] = np.nan  # no reading in the first rows
    depth[1, 5, :7] = 0.0
    rng = np.random.default_rng(2)
    depth[2] += rng.normal(0, 1e-4, depth[2].shape).astype(np.float32)  # sensor noise
    depth[2, 100:104, 100:104] = 0.0
    cams = [s.camera for s in scenes]
    intr = [np.array([getattr(c, k) for c in cams], np.float32) for k in ("fx", "fy", "cx", "cy")]
    pose = np.stack([np.asarray(c.world_from_camera, np.float32) for c in cams])
    th = np.float32(0.0 if table_height is None else table_height)
    masks, stats = qp._device_top_view(jnp.asarray(depth), *intr, pose, th, np.float32(0.005),
                                       fixed_table=table_height is not None)
    flat = lambda a: a  # noqa: E731
    host_masks, host_stats = qp._host_top_view(
        depth, dict(zip(("fx", "fy", "cx", "cy"), intr, strict=True)), pose, flat,
        table_height=table_height, min_height=0.005)
    np.testing.assert_array_equal(np.asarray(masks), host_masks)
    np.testing.assert_allclose(np.asarray(stats), host_stats, rtol=1e-6)
    for i in range(3):
        ref_mask, ref_stats = _reference_top_view(depth[i], *(x[i] for x in intr), pose[i],
                                                  table_height, 0.005)
        np.testing.assert_array_equal(np.asarray(masks[i]), ref_mask)
        np.testing.assert_allclose(np.asarray(stats[i]), ref_stats, rtol=1e-5)
        one_mask, one_stats = qp._device_top_view(
            jnp.asarray(depth[i:i + 1]), *(x[i:i + 1] for x in intr), pose[i:i + 1], th,
            np.float32(0.005), fixed_table=table_height is not None)
        np.testing.assert_array_equal(np.asarray(one_mask[0]), np.asarray(masks[i]))
        np.testing.assert_array_equal(np.asarray(one_stats[0]), np.asarray(stats[i]))
    assert np.asarray(masks).sum(axis=(1, 2)).min() > 0


@pytest.mark.parametrize("pose_known", [True, False])
def test_prepare_device_path_gives_the_host_inputs(monkeypatch, pose_known):
    """``prepare_depth`` of a batch held by an accelerator (forced here on the CPU) gives
    the inputs of the NumPy path: the same crops and origins, stats within float32
    rounding."""
    planner = qt.make_quadtree(CFG)
    scenes = [_scene([(70, 110, 90, 150)]), _scene([(60, 64, 60, 64), (80, 120, 100, 160)], 0.6)]
    camera = jax.tree.map(lambda *x: np.stack(x), *[s.camera for s in scenes])
    camera = dataclasses.replace(camera, pose_known=pose_known)
    host = DepthBatch(depth=np.stack([np.asarray(s.depth) for s in scenes]), camera=camera)
    want = planner.prepare(host, gripper=pr2_gripper())
    monkeypatch.setattr(qp, "_on_accelerator", lambda x: isinstance(x, jax.Array))
    got = planner.prepare(dataclasses.replace(host, depth=jnp.asarray(host.depth)),
                          gripper=pr2_gripper())
    for name in ("image", "origin", "depth_reason", "plane_found"):
        np.testing.assert_array_equal(np.asarray(getattr(got, name)),
                                      np.asarray(getattr(want, name)))
    for name in ("pixel_size", "mid_depth", "thickness", "world_from_camera"):
        np.testing.assert_allclose(np.asarray(getattr(got, name)),
                                   np.asarray(getattr(want, name)), rtol=1e-6, atol=1e-7)
