"""Seed 000 quadtree planner: every stage against the OpenCV/NumPy reference, jit, vmap."""

import math

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference_quadtree as ref

from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.grippers import GripperGeometry, pr2_gripper
from jaxgrasp.grippers import barrett_hand as qt_barrett
from jaxgrasp.planners import protocol
from jaxgrasp.planners import quadtree as qt
from jaxgrasp.planners.quadtree import search as qs
from jaxgrasp.types import Camera, DepthBatch, PlanResult, Reason, Status

CFG = qt.QuadtreeConfig(finger_clearance_px=2, collision_candidates=512, max_nodes=256,
                        max_cost=0.2, num_grasps=4)
PS = 0.0005  # metres per pixel of the test images
# a gripper of 40 px stroke, 4 px fingers and 8 px pads at PS (the pixel sizes are traced)
HAND = pr2_gripper(max_width=40.5 * PS, finger_thickness=3.5 * PS, pad_width=7.5 * PS)
HAND_PX = qs.hand_pixels(GripperGeometry.of(HAND), jnp.float32(PS), config=CFG)
_tables = jax.jit(qs._tables)
_expand = jax.jit(qs._expand, static_argnums=4)
_candidates = jax.jit(qs._candidates, static_argnums=6)
_collides = jax.jit(qs._collides, static_argnums=6)
REF_KW = dict(max_opening_px=40, finger_thickness_px=4, pad_width_px=8, finger_clearance_px=2)


def plan(params, images, **kwargs):
    """The binary-image planner with the test config and gripper."""
    kwargs.setdefault("config", CFG)
    kwargs.setdefault("gripper", HAND)
    return qt.plan(params, images, pixel_size=PS, **kwargs)


def random_image(rng, n=64):
    """A few random polygons (some overlapping), sometimes with a hole punched in."""
    img = np.zeros((n, n), np.uint8)
    for _ in range(rng.integers(1, 4)):
        k = rng.integers(3, 8)
        c = rng.uniform(10, n - 10, 2)
        r = rng.uniform(4, 22)
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = r * rng.uniform(0.4, 1.0, k)
        pts = np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], 1).astype(np.int32)
        cv2.fillPoly(img, [pts], int(rng.integers(128, 256)))
    if rng.random() < 0.5:
        centre = tuple(int(v) for v in rng.integers(20, 44, 2))
        cv2.circle(img, centre, int(rng.integers(2, 6)), 0, -1)
    return img


def square(n=64, lo=16, hi=48):
    img = np.zeros((n, n), np.uint8)
    img[lo:hi, lo:hi] = 255
    return img


@pytest.fixture(scope="module")
def images():
    rng = np.random.default_rng(0)
    return [random_image(rng) for _ in range(8)]


@pytest.fixture(scope="module")
def params():
    return qt.default_params(CFG)


# ------------------------------------------------------------------ stage 1: the image


def spiral(n=64):
    """A square spiral: a long thin path that defeats plain neighbour propagation."""
    img = np.zeros((n, n), np.uint8)
    pts = []
    x0, y0, x1, y1 = 2, 2, n - 3, n - 3
    while x1 - x0 > 4:
        pts += [(x0, y0), (x1, y0), (x1, y1), (x0 + 4, y1), (x0 + 4, y0 + 4)]
        x0, y0, x1, y1 = x0 + 4, y0 + 4, x1 - 4, y1 - 4
    cv2.polylines(img, [np.array(pts, np.int32)], False, 255, 1)
    return img > 0


def test_components_and_holes_match_opencv():
    rng = np.random.default_rng(1)
    masks = rng.random((6, 64, 64)) < 0.45  # many components, ties and holes
    masks = np.concatenate([masks, spiral()[None]])
    blob, ok = qt.largest_component(jnp.asarray(masks))
    solid, ok2 = qt.fill_holes(blob)
    assert bool(jnp.all(ok)) and bool(jnp.all(ok2))
    for i, m in enumerate(masks):
        want_blob = ref.largest_component(m)
        np.testing.assert_array_equal(np.asarray(blob[i]), want_blob)
        np.testing.assert_array_equal(np.asarray(solid[i]), ref.fill_holes(want_blob))


def test_sobel_matches_opencv(images):
    for img in images[:4]:
        solid = ref.fill_holes(ref.largest_component(img > 127))
        gx, gy = qt.sobel(jnp.asarray(solid))
        want_x, want_y = ref.sobel(solid)
        np.testing.assert_array_equal(np.asarray(gx), want_x)  # exact: multiples of 1/16
        np.testing.assert_array_equal(np.asarray(gy), want_y)


def test_final_image_matches_reference(images):
    """Exterior, interior and shell agree exactly; grey levels agree exactly except +-1 where
    float32 atan2 of the two libraries lands on different sides of a quantisation boundary."""
    images = images[:6]
    reps = qt.represent(np.stack(images), config=CFG)
    mismatched = 0
    for i, img in enumerate(images):
        final, solid, _ = ref.represent(img)
        got = np.asarray(reps.final[i])
        np.testing.assert_array_equal(np.asarray(reps.solid[i]), solid)
        np.testing.assert_array_equal(got == 0, final == 0)
        np.testing.assert_array_equal(got == 255, final == 255)
        diff = np.abs(got.astype(int) - final.astype(int))
        assert diff.max() <= 1
        mismatched += int((diff > 0).sum())
    assert mismatched <= 2
    shell = (got >= 1) & (got <= 254)
    assert shell.any() and set(np.unique(got)) >= {0, 255}


def test_shell_is_two_pixels_wide():
    rep = qt.represent(square(), config=CFG)
    final = np.asarray(rep.final)
    column = final[:, 32]
    shell_rows = np.nonzero((column >= 1) & (column <= 254))[0]
    np.testing.assert_array_equal(shell_rows, [15, 16, 47, 48])
    # A horizontal edge has orientation pi/2: grey level 1 + floor(127) = 128.
    assert set(column[shell_rows].tolist()) == {128}
    assert set(final[32, [15, 16, 47, 48]].tolist()) == {1}  # vertical edge: orientation 0


@pytest.mark.parametrize("batch_shape", [(), (1,), (3, 2)])
def test_represent_batch_shapes(batch_shape, images):
    n = int(np.prod(batch_shape)) if batch_shape else 1
    stack = np.stack(images[:n]).reshape(*batch_shape, 64, 64)
    rep = qt.represent(stack, config=CFG)
    assert rep.final.shape == (*batch_shape, 64, 64) and rep.final.dtype == jnp.uint8
    assert rep.converged.shape == batch_shape
    flat = np.asarray(rep.final).reshape(n, 64, 64)
    for i in range(n):
        single = qt.represent(images[i], config=CFG)
        np.testing.assert_array_equal(flat[i], np.asarray(single.final))


# ------------------------------------------------------------------ stages 2-3


def _jax_level(params, tables, level_nodes, level):
    nodes = jnp.zeros((CFG.max_nodes, 2), jnp.int32)
    valid = jnp.zeros((CFG.max_nodes,), bool)
    if level_nodes:
        nodes = nodes.at[: len(level_nodes)].set(jnp.asarray(level_nodes, jnp.int32))
        valid = valid.at[: len(level_nodes)].set(True)
    cand = _candidates(params, tables, nodes, valid, jnp.int32(level), HAND_PX, CFG)
    return {k: np.asarray(v) for k, v in cand.items()}


def test_sampling_features_and_cost_match_reference(images, params):
    a, b, c = float(params.a), float(params.b), float(params.c)
    checked = 0
    for img in images[:4]:
        final, solid, _ = ref.represent(img)
        r = ref.Reference(final, solid, **REF_KW)
        nodes = [(0, 0)]
        tables = _tables(jnp.asarray(final), jnp.asarray(solid))
        jnodes = jnp.zeros((CFG.max_nodes, 2), jnp.int32)
        jvalid = jnp.zeros((CFG.max_nodes,), bool).at[0].set(True)
        for level in range(1, 5):
            children = [(2 * i + di, 2 * j + dj) for (i, j) in nodes
                        for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1))
                        if r.has_shell(*r.window(2 * i + di, 2 * j + dj, level))]
            jnodes, jvalid, total, _ = _expand(tables, jnodes, jvalid, jnp.int32(level),
                                               CFG.max_nodes)
            assert int(total) == len(children)
            np.testing.assert_array_equal(np.asarray(jnodes)[: len(children)], children)
            nodes = children
            want = r.candidates(nodes, level, a, b, c)
            got = _jax_level(params, tables, nodes, level)
            for k, w in enumerate(want):
                assert bool(got["sampled"][k]) == (w["point"] is not None)
                assert bool(got["found"][k]) == w["found"]
                if w["point"] is None:
                    continue
                assert (got["row1"][k], got["col1"][k]) == w["point"]
                assert got["sigma_g"][k] == pytest.approx(w["sigma_g"], abs=1e-5)
                if not w["found"]:
                    continue
                assert (got["row2"][k], got["col2"][k]) == w["contact2"]
                assert got["theta_n"][k] == pytest.approx(w["theta_n"], abs=1e-5)
                assert got["d_cm"][k] == pytest.approx(w["d_cm"], abs=1e-5)
                assert got["opening_px"][k] == pytest.approx(w["opening_px"], abs=1e-4)
                assert got["cost"][k] == pytest.approx(w["cost"], abs=1e-4)
                assert bool(got["feasible"][k]) == w["feasible"]
                checked += 1
    assert checked > 50


def test_collision_matches_reference(images):
    hits = []
    for img in images[:4]:
        final, solid, _ = ref.represent(img)
        r = ref.Reference(final, solid, **REF_KW)
        tables = _tables(jnp.asarray(final), jnp.asarray(solid))
        rows, cols = np.nonzero((final >= 1) & (final <= 254))
        pairs = []
        for k in np.random.default_rng(2).permutation(rows.size)[:80]:
            opp = r.opposite(int(rows[k]), int(cols[k]))
            if opp is not None:
                pairs.append((int(rows[k]), int(cols[k]), opp[0], opp[1]))
        pairs = (pairs + pairs[:1] * 80)[:80]  # fixed length: one compile
        r1, c1, r2, c2 = (jnp.asarray(v, jnp.int32) for v in zip(*pairs))
        got = np.asarray(_collides(tables, r1, c1, r2, c2, HAND_PX, CFG))
        want = [r.collides(*pair) for pair in pairs]
        np.testing.assert_array_equal(got, want)
        hits += want
    assert 0 < sum(hits) < len(hits)  # both outcomes are exercised


def test_plan_matches_reference(images, params):
    batch = np.stack(images)
    result = plan(params, batch, config=CFG)
    stops = []
    for i, img in enumerate(images):
        best, stats = ref.plan_reference(img, a=float(params.a), b=float(params.b),
                                         c=float(params.c), max_cost=CFG.max_cost,
                                         max_nodes=CFG.max_nodes, **REF_KW)
        levels = len(stats)
        stops.append(levels)
        assert int(result.info["stop_level"][i]) == levels
        np.testing.assert_array_equal(np.asarray(result.info["nodes"][i, :levels]),
                                      [s["nodes"] for s in stats])
        np.testing.assert_allclose(np.asarray(result.info["best_cost"][i, :levels]),
                                   [s["best_cost"] for s in stats], atol=1e-4)
        cost = float(result.info["cost"][i, 0])
        if best is None:
            assert math.isinf(cost)
            continue
        assert cost == pytest.approx(best["cost"], abs=1e-4)
        contacts = np.asarray(result.info["contacts"][i, 0]).tolist()
        assert contacts == [list(best["point"]), list(best["contact2"])]
        assert bool(result.grasps.valid[i, 0]) == (best["cost"] < CFG.max_cost)
    assert len(set(stops)) > 1  # the early stop is exercised


# ------------------------------------------------------------------ the planner


@pytest.fixture(scope="module")
def square_result(params):
    return plan(params, square(), config=CFG)


def test_square_grasp_passes_near_centre(square_result):
    res = square_result
    assert int(res.status) == Status.OK
    assert bool(res.grasps.valid[0])
    (r1, c1), (r2, c2) = np.asarray(res.info["contacts"][0]).tolist()
    # Opposite faces, parallel, line within 1/8 of the side of the centre (31.5, 31.5).
    assert float(res.info["theta_n"][0]) == 0.0
    assert (r1 == r2) or (c1 == c2)
    offset = abs(r1 - 31.5) if r1 == r2 else abs(c1 - 31.5)
    assert offset <= 32 / 8
    assert float(res.info["opening_px"][0]) == pytest.approx(32, abs=1.01)
    # Image-plane frame: origin between the contacts, +x from contact 1 to 2, +z into image.
    pos = np.asarray(res.grasps.position[0])
    np.testing.assert_allclose(pos[:2], [(c1 + c2) / 2 * PS,
                                         (r1 + r2) / 2 * PS], atol=1e-7)
    rot = np.asarray(quat_to_matrix(res.grasps.quaternion[0]))
    np.testing.assert_allclose(rot[:, 2], [0, 0, 1], atol=1e-6)
    closing = np.array([c2 - c1, r2 - r1, 0.0])
    np.testing.assert_allclose(rot[:, 0], closing / np.linalg.norm(closing), atol=1e-6)
    assert int(res.info["nodes"][0]) == 4


def test_empty_image_is_bad_image(params):
    res = plan(params, np.zeros((64, 64), np.uint8), config=CFG)
    assert int(res.status) == Status.BAD_INPUT
    assert int(res.reason) == Reason.BAD_IMAGE
    assert not bool(jnp.any(res.grasps.valid))
    assert int(res.info["stop_level"]) == 0


def test_part_wider_than_stroke_has_no_valid_grasp(params):
    img = np.zeros((64, 64), np.uint8)
    img[8:56, 8:56] = 255  # 48 px everywhere > 40 px stroke
    res = plan(params, img, config=CFG)
    assert int(res.status) == Status.NO_GRASP_FOUND
    assert not bool(jnp.any(res.grasps.valid))
    assert int(np.sum(res.info["feasible"])) == 0
    assert int(np.sum(res.info["opposite_found"])) > 0


def test_batch_shapes_and_vmap(images, params, square_result):
    """[*batch, H, W] inputs: the batch is flattened and vmapped under one jit."""
    batch = np.stack([square()] + images[:7]).reshape(2, 4, 64, 64)
    res = plan(params, batch, config=CFG)  # B = 8: the program of test_plan_matches_reference
    assert res.grasps.position.shape == (2, 4, 4, 3)
    assert res.status.shape == (2, 4)
    assert res.info["nodes"].shape == (2, 4, CFG.max_levels)
    np.testing.assert_array_equal(np.asarray(res.info["contacts"][0, 0]),
                                  np.asarray(square_result.info["contacts"]))
    one = plan(params, batch[:1, :1], config=CFG)
    assert one.grasps.position.shape == (1, 1, 4, 3)
    np.testing.assert_array_equal(np.asarray(one.info["contacts"][0, 0]),
                                  np.asarray(square_result.info["contacts"]))


def test_under_callers_jit_and_vmap(images, params):
    """The one-example ``plan`` of the protocol under the caller's own jit and vmap."""
    batch = jnp.asarray(np.stack(images[:2]))
    planner = qt.make_quadtree_image(CFG)
    inputs = planner.prepare(batch, gripper=HAND, pixel_size=PS)
    res = jax.jit(jax.vmap(lambda x: planner.plan(params, x, jax.random.key(0))))(inputs)
    want = plan(params, np.stack(images[:2]), config=CFG)
    np.testing.assert_array_equal(np.asarray(res.info["contacts"]),
                                  np.asarray(want.info["contacts"]))
    np.testing.assert_array_equal(np.asarray(res.info["nodes"]), np.asarray(want.info["nodes"]))
    np.testing.assert_allclose(np.asarray(res.info["cost"]), np.asarray(want.info["cost"]),
                               rtol=1e-6)
    reps = jax.jit(jax.vmap(lambda im: qt.represent(im, config=CFG).final))(batch)
    np.testing.assert_array_equal(np.asarray(reps), np.asarray(
        qt.represent(np.stack(images[:2]), config=CFG).final))


def test_deterministic_and_bool_input(params, square_result):
    res = plan(params, square(), config=CFG, key=jax.random.key(3))
    np.testing.assert_array_equal(np.asarray(res.info["contacts"]),
                                  np.asarray(square_result.info["contacts"]))
    res_bool = plan(params, square() > 0, config=CFG)  # bool input: same program
    np.testing.assert_array_equal(np.asarray(res_bool.info["contacts"]),
                                  np.asarray(square_result.info["contacts"]))


def test_top_k_grasps_sorted(square_result):
    cost = np.asarray(square_result.info["cost"])
    assert cost.shape == (4,) and np.all(np.diff(cost) >= 0)
    np.testing.assert_array_equal(np.asarray(square_result.grasps.score), -cost)


def test_cost_is_differentiable_in_params(params, square_result):
    info = square_result.info
    feats = (info["sigma_g"], info["theta_n"], info["d_cm"])
    np.testing.assert_allclose(np.asarray(qt.grasp_cost(params, *feats)),
                               np.asarray(info["cost"]), rtol=1e-6)
    grads = jax.grad(lambda p: jnp.sum(qt.grasp_cost(p, *feats)))(params)
    np.testing.assert_allclose(float(grads.c), float(jnp.sum(info["d_cm"])), rtol=1e-6)


def test_friction_cone_weight():
    cfg = qt.QuadtreeConfig(mu=0.3)
    p = qt.default_params(cfg)
    assert float(p.b) * math.atan(0.3) > 1.0  # outside the cone -> cost > 1


def test_bad_input_errors(params):
    with pytest.raises(TypeError, match="images"):
        plan(params, np.zeros((64, 64), np.float32), config=CFG)
    with pytest.raises(ValueError, match="images"):
        plan(params, np.zeros((64,), np.uint8), config=CFG)
    with pytest.raises(ValueError, match="images"):
        plan(params, np.zeros((0, 64, 64), np.uint8), config=CFG)
    with pytest.raises(TypeError, match="images"):
        plan(params, None, config=CFG)
    with pytest.raises(TypeError, match="config"):
        plan(params, square(), config={"max_levels": 3})
    with pytest.raises(ValueError, match="pixel_size"):
        qt.plan(params, square(), pixel_size=0.0)
    with pytest.raises(ValueError, match="gripper"):
        qt.plan(params, square(), gripper=qt_barrett())
    with pytest.raises(ValueError, match="max_nodes"):
        qt.QuadtreeConfig(max_nodes=0)
    with pytest.raises(ValueError, match="mu"):
        qt.QuadtreeConfig(mu=0.0)


def test_load_config_matches_defaults():
    config, p = qt.load_config()
    assert config == qt.QuadtreeConfig()
    want = qt.default_params(config)
    assert float(p.a) == float(want.a) and float(p.c) == float(want.c)
    assert float(p.b) == pytest.approx(float(want.b))


# ------------------------------------------------------------------ 3D


def test_lift_to_3d(square_result):
    grasps = qt.lift_to_3d(square_result, pixel_size=0.001, origin=(0.1, 0.2), thickness=0.02,
                           table_height=0.7)
    (r1, c1), (r2, c2) = np.asarray(square_result.info["contacts"][0]).tolist()
    pos = np.asarray(grasps.position[0])
    np.testing.assert_allclose(pos, [0.1 + 0.001 * (c1 + c2) / 2, 0.2 - 0.001 * (r1 + r2) / 2,
                                     0.71], atol=1e-6)
    rot = np.asarray(quat_to_matrix(grasps.quaternion[0]))
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1], atol=1e-6)
    closing = np.array([c2 - c1, -(r2 - r1), 0.0])
    np.testing.assert_allclose(rot[:, 0], closing / np.linalg.norm(closing), atol=1e-6)
    assert float(grasps.width[0]) == pytest.approx(0.001 * float(
        square_result.info["opening_px"][0]), rel=1e-5)
    assert bool(grasps.valid[0])
    with pytest.raises(ValueError, match="thickness"):
        qt.lift_to_3d(square_result, pixel_size=0.001, origin=(0, 0), thickness=0.0)


def test_plan_from_depth_top_down_camera():
    size, f = 64, 200.0
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down, image up = world +y
    pose[:3, 3] = [0.0, 0.0, 0.5]
    camera = Camera.create(fx=f, fy=f, cx=(size - 1) / 2, cy=(size - 1) / 2, height=size,
                           width=size, world_from_camera=pose)
    depth = np.full((size, size), 0.5, np.float32)
    depth[20:38, 16:60] = 0.48  # an 18 x 44 px block, 2 cm thick, on the table (z = 0)
    depth[0, 0] = 0.0  # a hole in the depth map never becomes object
    ps = 0.48 / f
    # Pixel sizes of CFG's gripper (40 px stroke, 4 px fingers, 8 px pads): same program.
    gripper = pr2_gripper(max_width=40.5 * ps, finger_thickness=3.5 * ps, pad_width=7.5 * ps)
    options = dict(max_nodes=CFG.max_nodes, max_cost=CFG.max_cost,
                   collision_candidates=CFG.collision_candidates, finger_clearance_px=2)
    res = qt.plan_from_depth(DepthBatch(depth=jnp.asarray(depth), camera=camera),
                             gripper=gripper, key=jax.random.key(0), num_grasps=4, **options)
    assert isinstance(res, PlanResult) and int(res.status) == Status.OK
    assert res.grasps.position.shape == (4, 3)
    g = res.grasps
    assert bool(g.valid[0])
    assert float(res.info["pixel_size"]) == pytest.approx(ps, rel=1e-5)
    pos = np.asarray(g.position[0])
    centre_x = ((16 + 59) / 2 - (size - 1) / 2) * 0.49 / f
    centre_y = -((20 + 37) / 2 - (size - 1) / 2) * 0.49 / f
    assert abs(pos[0] - centre_x) < 0.03 and abs(pos[1] - centre_y) < 0.003
    assert pos[2] == pytest.approx(0.01, abs=1e-3)
    rot = np.asarray(quat_to_matrix(g.quaternion[0]))
    np.testing.assert_allclose(rot[:, 2], [0, 0, -1], atol=1e-5)
    # 44 px is beyond the 40 px stroke: the grasp spans the 18 px side (world y).
    assert abs(rot[1, 0]) == pytest.approx(1.0, abs=1e-5)
    assert float(g.width[0]) == pytest.approx(18 * 0.49 / f, abs=1.5 * 0.49 / f)


def test_no_recompile_over_distances_grippers_and_batches(params):
    """New camera distances, new parallel-jaw grippers and a same-shaped batch reuse the
    compiled program of the depth entry (pixel sizes and gripper sizes are traced)."""
    planner = qt.make_quadtree(CFG)
    assert qt.make_quadtree(CFG) is planner
    run = protocol.batched(planner)
    size, f = 48, 200.0

    def batch(distance, count=None):
        pose = np.eye(4)
        pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
        pose[2, 3] = distance
        camera = Camera.create(fx=f, fy=f, cx=23.5, cy=23.5, height=size, width=size,
                               world_from_camera=pose)
        depth = np.full((size, size), distance, np.float32)
        depth[20:28, 10:40] = distance - 0.02  # 8 px across: within every stroke here
        if count is not None:
            depth = np.stack([depth] * count)
        return DepthBatch(depth=jnp.asarray(depth), camera=camera)

    grippers = [HAND, pr2_gripper(max_width=0.03, finger_thickness=0.002, pad_width=0.004),
                pr2_gripper(max_width=0.05, finger_thickness=0.004, pad_width=0.01)]
    first = run(params, planner.prepare(batch(0.4), gripper=HAND), jax.random.key(0))
    assert int(first.status) == Status.OK
    compiled = run._cache_size()
    pixel_sizes = set()
    for distance in (0.3, 0.4, 0.5, 0.6):
        for gripper in grippers:
            res = run(params, planner.prepare(batch(distance), gripper=gripper),
                      jax.random.key(1))
            pixel_sizes.add(round(float(res.info["pixel_size"]), 7))
    assert run._cache_size() == compiled
    assert len(pixel_sizes) == 4  # the pixel size did change with the distance
    # a batch over two grippers: one program per batch shape, whichever the grippers
    out = run(params, planner.prepare(batch(0.4, 2), gripper=GripperGeometry.stack(
        grippers[:2])), jax.random.key(2))
    compiled = run._cache_size()
    out2 = run(params, planner.prepare(batch(0.5, 2), gripper=GripperGeometry.stack(
        grippers[1:])), jax.random.key(3))
    assert run._cache_size() == compiled
    assert out.status.shape == out2.status.shape == (2,)
    # the per-gripper answers of the batch are those of one gripper at a time
    single = run(params, planner.prepare(batch(0.4), gripper=grippers[1]), jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(out.info["contacts"][1]),
                                  np.asarray(single.info["contacts"]))
