"""One answer from every depth planner to the same bad input (jaxgrasp.perception.validate).

The rule: +-inf, negative and not-metres depth and a camera that cannot deproject raise the
same ValueError at every public boundary; a depth map with no reading returns BAD_INPUT with
EMPTY_DEPTH; inside jit the same cases give BAD_INPUT with the same Reason code. A
NO_GRASP_FOUND carries NO_CANDIDATES or ALL_REJECTED, consistent with the stage counts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp import io
from jaxgrasp.geometry import depth_to_pointcloud
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.perception import validate
from jaxgrasp.planners import MAX_NUM_GRASPS, check_num_grasps, plan_from_depth, protocol
from jaxgrasp.planners import baselines as bl
from jaxgrasp.planners import planar_slices as ps
from jaxgrasp.planners.templates import library as tl
from jaxgrasp.types import Camera, DepthBatch, Reason, Status

H, W = 96, 128
HEIGHT = 0.6  # camera above the table, looking straight down
PLANNERS = ("planar_slices", "templates", "quadtree", "pca", "antipodal")
# the first stage's count in PlanResult.info: 0 <=> NO_CANDIDATES (when not BAD_INPUT)
FIRST_STAGE = {"planar_slices": "num_planar_candidates", "templates": "num_candidates",
               "quadtree": "num_boundary_points", "pca": "num_candidates",
               "antipodal": "num_candidates"}
TEMPLATE_OPTIONS = dict(max_facets=6, num_rotations=4, num_object_points=128, max_objects=1)


TILT = np.deg2rad(15.0)  # a little off vertical, so that the box's sides are seen


def camera(fy: float = 120.0) -> Camera:
    """The test camera; a bad ``fy`` is set after Camera.create (which rejects it itself), so
    that the planners' own checks are what is tested."""
    c, s = np.cos(TILT), np.sin(TILT)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, -c, s], [0.0, -s, -c]])  # looks down
    pose[:3, 3] = [0.0, -HEIGHT * np.tan(TILT), HEIGHT]  # optical axis through the origin
    cam = Camera.create(fx=120.0, fy=120.0, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W,
                        world_from_camera=pose)
    return cam.replace(fy=jnp.asarray(fy, jnp.float32))


def test_camera_create_rejects_a_bad_focal_length_itself():
    with pytest.raises(ValueError, match="fy"):
        Camera.create(fx=120.0, fy=-120.0, cx=1.0, cy=1.0, height=H, width=W)


def box_depth(half_x: float, half_y: float, height: float) -> np.ndarray:
    """Ray-cast depth of a box centred on the table z = 0 (slab method); 0 past the table."""
    cam = camera()
    pose = np.asarray(cam.world_from_camera, float)
    v, u = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    rays = np.stack([(u - (W - 1) / 2) / 120.0, (v - (H - 1) / 2) / 120.0, np.ones((H, W))], -1)
    world = rays @ pose[:3, :3].T  # t along a ray = depth (its camera z is 1)
    origin = pose[:3, 3]
    depth = np.where(world[..., 2] < 0, -origin[2] / world[..., 2], 0.0)
    lo, hi = np.array([-half_x, -half_y, 0.0]), np.array([half_x, half_y, height])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / world, (hi - origin) / world
    near = np.nanmax(np.minimum(t1, t2), -1)
    far = np.nanmin(np.maximum(t1, t2), -1)
    hit = (far >= near) & (near > 0)
    return np.where(hit, near, depth).astype(np.float32)


def cylinder_depth(radius: float, height: float) -> np.ndarray:
    """Ray-cast depth of an upright cylinder centred on the table z = 0."""
    cam = camera()
    pose = np.asarray(cam.world_from_camera, float)
    v, u = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    rays = np.stack([(u - (W - 1) / 2) / 120.0, (v - (H - 1) / 2) / 120.0, np.ones((H, W))], -1)
    d = rays @ pose[:3, :3].T
    o = pose[:3, 3]
    depth = np.where(d[..., 2] < 0, -o[2] / d[..., 2], 0.0)
    t_cap = (height - o[2]) / d[..., 2]
    p = o + t_cap[..., None] * d
    on_cap = (p[..., 0] ** 2 + p[..., 1] ** 2 <= radius**2) & (t_cap > 0)
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = 2 * (o[0] * d[..., 0] + o[1] * d[..., 1])
    c = o[0] ** 2 + o[1] ** 2 - radius**2
    disc = b**2 - 4 * a * c
    t_side = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2 * a)
    z_side = o[2] + t_side * d[..., 2]
    on_side = (disc >= 0) & (z_side >= 0) & (z_side <= height) & (t_side > 0)
    depth = np.where(on_side, t_side, depth)
    return np.where(on_cap, t_cap, depth).astype(np.float32)


GOOD = box_depth(0.02, 0.035, 0.05)
TABLE = box_depth(0.0, 0.0, 0.0)  # the empty table
BOX = GOOD < TABLE - 0.01  # the box's pixels
BAD_DEPTH = {
    "all_zero": np.zeros((H, W), np.float32),
    "all_nan": np.full((H, W), np.nan, np.float32),
    "inf": np.where(BOX, np.inf, GOOD).astype(np.float32),
    "negative": np.where(BOX, -GOOD, GOOD).astype(np.float32),
    "millimetres": (GOOD * 1000).astype(np.float32),
    "bad_fy": GOOD,
}
EXPECTED_REASON = {"all_zero": Reason.EMPTY_DEPTH, "all_nan": Reason.EMPTY_DEPTH,
                   "inf": Reason.NON_FINITE_DEPTH, "negative": Reason.NEGATIVE_DEPTH,
                   "millimetres": Reason.DEPTH_NOT_METRES, "bad_fy": Reason.BAD_CAMERA}


def batch_of(depth, cam=None) -> DepthBatch:
    return DepthBatch(depth=jnp.asarray(depth), camera=camera() if cam is None else cam)


@pytest.fixture(scope="session")
def library():
    """One top-down demonstration on the good box, for the template planner."""
    g = pr2_gripper()
    cloud = depth_to_pointcloud(batch_of(GOOD))
    pts, ok = np.asarray(cloud.points), np.asarray(cloud.valid)
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # approach down, close along world x
    pose[:3, 3] = [0.0, 0.0, 0.035]
    return tl.add_demonstration(tl.new_library(g), pts[ok & (pts[:, 2] > 0.005)],
                                np.asarray(camera().world_from_camera[:3, 3]), pose, [0.08],
                                table=(np.array([0.0, 0.0, 1.0]), 0.0))


def options(name: str, library) -> dict:
    """Per-planner options that keep one compilation per planner across the scenes."""
    if name == "templates":
        return dict(library=library, **TEMPLATE_OPTIONS)
    if name == "planar_slices":
        return dict(grid_resolution=0.005)
    return {}


def run(name: str, batch: DepthBatch, library, num_grasps: int = 8):
    return plan_from_depth(name, batch, gripper=pr2_gripper(), key=jax.random.key(0),
                           num_grasps=num_grasps, **options(name, library))


def answer(name: str, batch: DepthBatch, library):
    """("raises", exception type, message) or ("status", status, reason), and the result."""
    try:
        result = run(name, batch, library)
    except (ValueError, TypeError) as e:
        return ("raises", type(e).__name__, str(e)), None
    return ("status", int(result.status), int(result.reason)), result


def assert_clean(result) -> None:
    """No NaN grasp is valid; the reason has the status's shape; num_valid counts."""
    g = result.grasps
    valid = np.asarray(g.valid)
    assert np.asarray(result.reason).shape == np.asarray(result.status).shape
    for field in (g.position, g.quaternion, g.width, g.score):
        x = np.asarray(field)
        assert np.all(np.isfinite(x[valid]))
    assert np.array_equal(np.asarray(result.info["num_valid"]), valid.sum(-1))


@pytest.fixture(scope="session")
def answers(library):
    """Every planner's answer to every bad input (computed once)."""
    out = {}
    for case, depth in BAD_DEPTH.items():
        cam = camera(fy=-120.0) if case == "bad_fy" else camera()
        for name in PLANNERS:
            out[case, name] = answer(name, batch_of(depth, cam), library)
    return out


@pytest.mark.parametrize("case", list(BAD_DEPTH))
@pytest.mark.parametrize("name", PLANNERS)
def test_same_answer_to_bad_depth_from_every_planner(answers, case, name):
    got, result = answers[case, name]
    reference, _ = answers[case, PLANNERS[0]]
    assert got == reference  # same exception type and text, or same status and reason
    if EXPECTED_REASON[case] in validate.RAISED_REASONS:
        assert got[:2] == ("raises", "ValueError")
        argument = "batch.camera" if case == "bad_fy" else "batch.depth"
        assert got[2].startswith(argument + ":")
    else:
        assert got == ("status", Status.BAD_INPUT, EXPECTED_REASON[case])
        assert not np.asarray(result.grasps.valid).any()
        assert_clean(result)


@pytest.mark.parametrize("case", ["inf", "negative", "millimetres"])
def test_io_boundary_gives_the_same_message(answers, case):
    with pytest.raises(ValueError) as info:
        io.make_depth_batch(BAD_DEPTH[case], camera())
    planner_text = answers[case, PLANNERS[0]][0][2]
    assert str(info.value).startswith("depth:")
    assert str(info.value).split(": ", 1)[1] == planner_text.split(": ", 1)[1]


def test_traced_planners_give_the_same_reasons():
    """Inside jit: one batch of every bad input, BAD_INPUT with the same codes."""
    cases = list(BAD_DEPTH)
    depth = jnp.asarray(np.stack([BAD_DEPTH[c] for c in cases]))
    fy = jnp.asarray([-120.0 if c == "bad_fy" else 120.0 for c in cases], jnp.float32)
    cam = camera()
    n = len(cases)
    cams = cam.replace(fx=jnp.full((n,), 120.0), fy=fy, cx=jnp.broadcast_to(cam.cx, (n,)),
                       cy=jnp.broadcast_to(cam.cy, (n,)),
                       world_from_camera=jnp.broadcast_to(cam.world_from_camera, (n, 4, 4)))
    batch = DepthBatch(depth=depth, camera=cams)
    expected = np.array([EXPECTED_REASON[c] for c in cases])
    np.testing.assert_array_equal(np.asarray(jax.jit(validate.depth_status)(depth, cams)[1]),
                                  expected)
    g = pr2_gripper()
    key = jax.random.key(0)
    config, params = ps.load_config(max_spread=g.max_width, max_grasp_depth=g.finger_depth,
                                    grid_resolution=0.005, band=24, num_grasps=4, nms_pool=64,
                                    num_samples=128, planar_per_angle=32)
    results = {
        "planar_slices": ps.plan(params, batch, config=config, key=key),
        **{name: protocol.batched(planner)(planner.init_params(),
                                           bl.depth_inputs(batch, gripper=g), key)
           for name, planner in (("pca", bl.make_pca(bl.PCAConfig(num_grasps=4))),
                                 ("antipodal", bl.make_antipodal(bl.AntipodalConfig(
                                     num_grasps=4))))},
    }
    for name, result in results.items():
        assert np.all(np.asarray(result.status) == Status.BAD_INPUT), name
        np.testing.assert_array_equal(np.asarray(result.reason), expected, err_msg=name)
        assert not np.asarray(result.grasps.valid).any(), name
        assert_clean(result)


@pytest.fixture(scope="session")
def scene_answers(library):
    scenes = {"good": GOOD, "empty_table": TABLE,
              "too_big": cylinder_depth(0.1, 0.15)}
    return {(s, name): run(name, batch_of(d), library)
            for s, d in scenes.items() for name in PLANNERS}


@pytest.mark.parametrize("name", PLANNERS)
def test_ok_carries_reason_none(scene_answers, name):
    result = scene_answers["good", name]
    assert int(result.status) == Status.OK
    assert int(result.reason) == Reason.NONE
    assert int(result.info[FIRST_STAGE[name]]) > 0
    assert_clean(result)


@pytest.mark.parametrize("name", PLANNERS)
def test_empty_table_has_no_candidates(scene_answers, name):
    result = scene_answers["empty_table", name]
    assert (int(result.status), int(result.reason)) == (Status.NO_GRASP_FOUND,
                                                        Reason.NO_CANDIDATES)
    assert int(result.info[FIRST_STAGE[name]]) == 0
    assert_clean(result)


@pytest.mark.parametrize("name", [n for n in PLANNERS if n != "templates"])
def test_object_too_big_for_the_gripper(scene_answers, name):
    """A cylinder 0.2 m wide and 0.15 m tall, a 0.09 m stroke: no grasp; the reason
    matches the stage counts.

    (Template matching has no width check, a template can match an edge of any box.)
    """
    result = scene_answers["too_big", name]
    assert int(result.status) == Status.NO_GRASP_FOUND
    first = int(result.info[FIRST_STAGE[name]])
    assert int(result.reason) == (Reason.ALL_REJECTED if first > 0 else Reason.NO_CANDIDATES)
    assert not np.asarray(result.grasps.valid).any()
    assert_clean(result)


@pytest.mark.parametrize("name", PLANNERS)
def test_num_grasps_maximum_is_checked_first(name, library):
    # an absurd K with a batch that would raise later: the num_grasps check comes first
    huge = batch_of(BAD_DEPTH["inf"])
    for k in (MAX_NUM_GRASPS + 1, 100_000, 0):
        with pytest.raises(ValueError, match="num_grasps"):
            run(name, huge, library, num_grasps=k)


def test_num_grasps_check_and_cli_help(capsys):
    assert check_num_grasps(MAX_NUM_GRASPS) == MAX_NUM_GRASPS
    for bad in (True, 1.5, "8"):
        with pytest.raises(ValueError, match="num_grasps"):
            check_num_grasps(bad)
    from jaxgrasp.cli import main

    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    assert str(MAX_NUM_GRASPS) in capsys.readouterr().out.replace("\n", " ")
    assert main(["plan", "--depth", "x.npy", "--intrinsics", "x.json",
                 "--num-grasps", "100000"]) == 2
    assert "--num-grasps" in capsys.readouterr().err


def reference_reason(depth: np.ndarray, fx, fy, cx, cy, pose) -> int:
    """Plain NumPy reference of the rule for one scene (precedence as documented)."""
    rot = pose[:3, :3]
    rigid = (np.all(np.isfinite(pose)) and np.allclose(rot.T @ rot, np.eye(3), atol=1e-3)
             and np.allclose(pose[3], [0, 0, 0, 1], atol=1e-3) and np.linalg.det(rot) > 0)
    if not (np.isfinite([fx, fy, cx, cy]).all() and fx > 0 and fy > 0 and rigid):
        return Reason.BAD_CAMERA
    if np.isinf(depth).any():
        return Reason.NON_FINITE_DEPTH
    if (depth[~np.isnan(depth)] < 0).any():
        return Reason.NEGATIVE_DEPTH
    readings = depth[np.isfinite(depth) & (depth > 0)]
    if readings.size == 0:
        return Reason.EMPTY_DEPTH
    if np.sum(readings > validate.MAX_MEDIAN_DEPTH) * 2 > readings.size:
        return Reason.DEPTH_NOT_METRES
    return Reason.NONE


def test_depth_status_matches_reference_under_jit_and_vmap():
    rng = np.random.default_rng(0)
    n, h, w = 96, 6, 7
    depth = rng.uniform(0.3, 1.5, (n, h, w)).astype(np.float32)
    kind = rng.integers(0, 7, n)
    for i, k in enumerate(kind):
        cells = rng.random((h, w)) < 0.2
        if k == 1:
            depth[i][cells] = rng.choice([np.inf, -np.inf])
        elif k == 2:
            depth[i][cells] = -0.1
        elif k == 3:
            depth[i] = 0.0
        elif k == 4:
            depth[i][rng.random((h, w)) < rng.uniform(0.35, 0.95)] *= 1000.0  # about the median
        elif k == 5:
            depth[i][rng.random((h, w)) < 0.5] = np.nan
    fx = np.where(kind == 6, rng.choice([-1.0, 0.0, np.nan], n), 500.0).astype(np.float32)
    pose = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
    pose[::11, 0, 1] = 0.5  # not rigid
    pose[:, :3, 3] = rng.normal(0, 1, (n, 3))
    cam = Camera(fx=jnp.asarray(fx), fy=jnp.full((n,), 500.0), cx=jnp.full((n,), 3.0),
                 cy=jnp.full((n,), 3.0), world_from_camera=jnp.asarray(pose), height=h, width=w)
    expected = np.array([reference_reason(depth[i], fx[i], 500.0, 3.0, 3.0, pose[i])
                         for i in range(n)])
    assert len(set(expected.tolist())) == 6  # every reason occurs
    bad, reason = jax.jit(validate.depth_status)(jnp.asarray(depth), cam)
    np.testing.assert_array_equal(np.asarray(reason), expected)
    np.testing.assert_array_equal(np.asarray(bad), expected != Reason.NONE)
    _, mapped = jax.vmap(validate.depth_status)(jnp.asarray(depth), cam)
    np.testing.assert_array_equal(np.asarray(mapped), expected)
    for i in range(n):  # the host check (NumPy) gives the same reasons, or raises for them
        if expected[i] in (Reason.NONE, Reason.EMPTY_DEPTH):
            assert int(validate.check_depth(depth[i])) == expected[i]
        elif expected[i] != Reason.BAD_CAMERA:
            with pytest.raises(ValueError, match="batch.depth"):
                validate.check_depth(depth[i])
