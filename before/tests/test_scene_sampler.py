"""Scene sampling: determinism, resting without interpenetration, layouts, YAML configs."""

import pathlib

import jax
import mujoco
import numpy as np
import pytest

from jaxgrasp.geometry import quat_to_matrix
from jaxgrasp.scene import (
    DEFAULT_SCENE_CONFIG,
    LAYOUTS,
    CameraSpec,
    PlacedObject,
    SceneSpec,
    build_model,
    default_scene,
    interpenetration,
    load_scene_config,
    make_object,
    min_distance,
    rest_pose,
    sample_scene,
    scene_from_config,
    stable_poses,
)
from jaxgrasp.scene.sampler import _z_range

CONFIGS = pathlib.Path(__file__).resolve().parents[1] / "configs" / "scenes"


@pytest.fixture(scope="module")
def scenes():
    return {layout: sample_scene(jax.random.key(11), layout=layout) for layout in LAYOUTS}


def _lowest(placed):
    """(lowest, highest) z of a placed object (exact for spheres and capsules)."""
    return _z_range(placed)


def _drift(scene, seconds=0.3):
    """Largest displacement (m) of any object when the settled scene is simulated again."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    start = np.array([p.pos for p in scene.objects])
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return np.linalg.norm(data.xpos[1:] - start, axis=1).max()


def test_same_key_same_scene_different_key_different():
    a = sample_scene(jax.random.key(3), layout="cluttered")
    b = sample_scene(jax.random.key(3), layout="cluttered")
    c = sample_scene(jax.random.key(4), layout="cluttered")
    assert a == b
    assert a != c


@pytest.mark.parametrize("layout", LAYOUTS)
def test_layout_objects_rest_on_the_table(scenes, layout):
    scene = scenes[layout]
    n = len(scene.objects)
    lo, hi = {"single": (1, 1), "cluttered": (3, 6), "very_cluttered": (7, 10),
              "touching": (2, 4), "stacked": (2, 2)}[layout]
    assert lo <= n <= hi
    assert interpenetration(scene) < 0.0015  # soft contacts: sub-millimetre
    assert _drift(scene) < 0.003  # settled: simulating on barely moves anything
    for placed in scene.objects:
        low, _ = _lowest(placed)
        assert low > scene.table_height - 0.002
        assert np.all(np.abs(placed.pos[:2]) < 0.3)  # on the table, in view
        np.testing.assert_allclose(np.linalg.norm(placed.quat), 1.0, atol=1e-6)


def test_touching_objects_are_in_contact(scenes):
    scene = scenes["touching"]
    n = len(scene.objects)
    for i in range(n):
        gap = min(min_distance(scene, i, j) for j in range(n) if j != i)
        assert gap < 0.001, (i, gap)


def test_stacked_object_rests_on_the_other(scenes):
    scene = scenes["stacked"]
    base, top = scene.objects
    assert min_distance(scene, 1, None) > 0.003  # the top object does not touch the table
    assert min_distance(scene, 1, 0) < 0.001  # it touches the base
    assert _lowest(top)[0] > _lowest(base)[1] - 0.003


def test_single_scene_has_no_initial_interpenetration():
    scene = sample_scene(jax.random.key(5), layout="very_cluttered", settle_time=0.0)
    assert interpenetration(scene) == 0.0


def test_rest_pose_is_stable_and_deterministic():
    rng = np.random.default_rng(0)
    mug = make_object("mug", rng)
    a = rest_pose(mug, jax.random.key(1), xy=(0.05, -0.02))
    b = rest_pose(mug, jax.random.key(1), xy=(0.05, -0.02))
    assert a == b
    low, _ = _lowest(a)
    assert abs(low - 0.0005) < 1e-6
    assert a.pos[:2] == (0.05, -0.02)
    rots, probs = stable_poses(mug)
    np.testing.assert_allclose(probs.sum(), 1.0)
    # the most likely pose of a mug is upright; the box's is on its largest face
    up = rest_pose(mug, rng, pose_index=0, yaw=0.0)
    assert abs(quat_to_matrix(up.quat)[2, 2]) > 0.99
    box = make_object("box", rng, hx=0.05, hy=0.03, hz=0.01)
    flat = rest_pose(box, rng, pose_index=0)
    assert abs(_lowest(flat)[1] - _lowest(flat)[0] - 0.02) < 1e-6
    # resting: a short simulation does not move it
    scene = SceneSpec((rest_pose(box, rng), rest_pose(mug, rng, xy=(0.15, 0.0))))
    assert _drift(scene, 0.2) < 0.002


def test_families_restrict_the_draw():
    scene = sample_scene(jax.random.key(2), layout="cluttered", families=["cube", "sphere"],
                         num_objects=4)
    assert len(scene.objects) == 4
    assert {p.spec.family for p in scene.objects} <= {"cube", "sphere"}
    cam = CameraSpec(height=30, width=40)
    assert sample_scene(jax.random.key(2), layout="single", camera=cam).camera == cam


def test_sampler_bad_input():
    key = jax.random.key(0)
    with pytest.raises(ValueError, match="layout"):
        sample_scene(key, layout="messy")
    with pytest.raises(ValueError, match="teapot"):
        sample_scene(key, layout="single", families=["box", "teapot"])
    with pytest.raises(ValueError, match="families"):
        sample_scene(key, layout="single", families=[])
    with pytest.raises(ValueError, match="num_objects"):
        sample_scene(key, layout="cluttered", num_objects=0)
    with pytest.raises(ValueError, match="num_objects"):
        sample_scene(key, layout="stacked", num_objects=1)
    with pytest.raises(TypeError, match="key"):
        sample_scene(3, layout="single")
    with pytest.raises(TypeError, match="camera"):
        sample_scene(key, layout="single", camera=(120, 160))
    with pytest.raises(TypeError, match="obj"):
        rest_pose("box", key)


def test_scene_configs_load():
    names = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
    assert {"default", "single", "cluttered", "stacked"} <= set(names)
    for path in sorted(CONFIGS.glob("*.yaml")):
        scene = load_scene_config(path)
        assert isinstance(scene, SceneSpec) and scene.objects, path
    assert load_scene_config(CONFIGS / "default.yaml") == default_scene()
    assert default_scene() == scene_from_config(DEFAULT_SCENE_CONFIG)
    assert [p.spec.family for p in default_scene().objects] == ["mug", "box", "cylinder"]


def test_scene_config_bad_input(tmp_path):
    with pytest.raises(ValueError, match="layuot"):
        scene_from_config({"layuot": "single"})
    with pytest.raises(ValueError, match="exactly one"):
        scene_from_config({"layout": "single", "objects": [{"family": "box"}]})
    with pytest.raises(ValueError, match="fov"):
        scene_from_config({"layout": "single", "camera": {"fov": 40}})
    with pytest.raises(ValueError, match="objects\\[0\\]"):
        scene_from_config({"objects": [{"family": "box", "colour": "red"}]})
    bad = tmp_path / "bad.yaml"
    bad.write_text("format_version: 7\nlayout: single\n")
    with pytest.raises(ValueError, match="bad.yaml.*format_version"):
        load_scene_config(bad)
    with pytest.raises(FileNotFoundError):
        load_scene_config(tmp_path / "missing.yaml")


def test_explicit_objects_keep_their_place():
    config = {"objects": [{"family": "cube", "seed": 0, "xy": [0.05, 0.05], "yaw": 0.0,
                           "pose_index": 0}], "settle_time": 0.3}
    scene = scene_from_config(config)
    (placed,) = scene.objects
    assert isinstance(placed, PlacedObject)
    np.testing.assert_allclose(placed.pos[:2], (0.05, 0.05), atol=2e-3)
    # an object placed where another already is gets dropped onto it
    pile = scene_from_config({"objects": [{"family": "book", "xy": [0, 0], "pose_index": 0},
                                          {"family": "cube", "xy": [0, 0], "pose_index": 0}],
                              "settle_time": 0.0})
    assert interpenetration(pile) == 0.0
    assert _lowest(pile.objects[1])[0] > _lowest(pile.objects[0])[1]
