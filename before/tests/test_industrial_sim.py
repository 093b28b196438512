"""Seed 003's valve housing in the simulator: the scene family and industrial -> evaluate."""

import numpy as np
import pytest

from jaxgrasp.cli import main
from jaxgrasp.scene import objects
from jaxgrasp.scene.sampler import load_scene_config
from jaxgrasp.scene.valve_housing import VALVE_HOUSING, valve_housing_geoms

SCENE = "configs/scenes/valve_housing.yaml"


def test_valve_housing_family_is_fixed_and_not_sampled():
    fam = objects.FAMILIES["valve_housing"]
    assert not fam.sampled and fam.ferromagnetic and fam.mass == (1.7, 1.7)
    geoms = valve_housing_geoms()
    assert len(geoms) == objects.MAX_GEOMS
    assert all(g.kind == "box" or len(g.vertices) <= objects.MAX_MESH_VERTICES for g in geoms)
    # no piece enters the bore: every vertex is outside the bore's 8-gon, every box clear of
    # it (a convex piece's edges then stay outside the bore's inscribed circle)
    r = VALVE_HOUSING["bore_radius"] * np.cos(np.pi / 8) - 1e-9
    for g in geoms:
        if g.kind == "mesh":
            v = np.asarray(g.vertices)[:, :2] + np.asarray(g.pos)[:2]
            assert np.min(np.linalg.norm(v, axis=1)) >= r
        else:
            assert abs(g.pos[1]) - g.size[1] >= r


def test_scene_places_the_part_frame_on_the_world_frame():
    scene = load_scene_config(SCENE)
    (placed,) = scene.objects
    assert placed.spec.family == "valve_housing" and placed.spec.mass == pytest.approx(1.7)
    np.testing.assert_allclose(placed.quat, [1, 0, 0, 0], atol=1e-3)  # bottom face down, yaw 0
    port = placed.spec.geoms[-1]  # the -y port box, centre (0, -31.5, 52.5) mm in the part frame
    world = np.asarray(placed.pos) + np.asarray(port.pos)
    np.testing.assert_allclose(world, [0.0, -0.0315, 0.0525], atol=5e-4)


def test_industrial_then_evaluate_on_the_valve_housing(tmp_path, capsys):
    out = tmp_path / "ind"
    assert main(["industrial", "--object", "configs/objects/valve_housing.yaml", "--out",
                 str(out), "--top", "1"]) == 0
    capsys.readouterr()
    # the internal two-jaw grasp 5-5 in the bore, performed by the expandable gripper
    assert main(["evaluate", "--scene", SCENE, "--grasps",
                 str(out / "grasps_two_jaw_expandable.json"), "--backend", "mujoco"]) == 0
    text = capsys.readouterr().out
    assert "1 valid of 1 grasps" in text and "gripper expandable" in text
    assert "lifted and held: 1/1 succeeded" in text
