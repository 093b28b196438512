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
    assert np.array_equal(qp.largest_blob(tie), np.asarray(qt.largest_component(jnp.asarray(tie))[0]))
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
