"""Executable hand poses of seed 003's potential grasps (jaxgrasp.planners.industrial.poses)."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.geometry import grasp_frame
from jaxgrasp.grippers import load_gripper
from jaxgrasp.planners.industrial import poses, rules, surfaces

YAML = "configs/objects/valve_housing.yaml"


@pytest.fixture(scope="module")
def valve():
    obj = surfaces.load_object_yaml(YAML)
    return obj, {(g.gripper, g.label): g for g in rules.potential_grasps(obj)}


def test_vacuum_and_magnetic_approach_along_the_inward_normal(valve):
    obj, grasps = valve
    for cls in ("vacuum", "magnetic"):
        g = grasps[(cls, "2")]  # the top face, normal +z
        pose = poses.grasp_pose(g, obj)
        rot = np.asarray(pose.rotation)
        np.testing.assert_allclose(rot[:, 2], [0.0, 0.0, -1.0], atol=1e-9)
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
        assert np.linalg.det(rot) == pytest.approx(1.0)
        np.testing.assert_allclose(pose.position, g.contact_1, atol=1e-12)
        assert pose.width == 0.0 and pose.executable and pose.gripper == cls


def test_two_jaw_frame_clears_the_palm_and_keeps_the_contacts(valve):
    obj, grasps = valve
    g = grasps[("two_jaw", "1-1")]
    pr2 = load_gripper("pr2")
    pose = poses.grasp_pose(g, obj)
    rot, pos = np.asarray(pose.rotation), np.asarray(pose.position)
    q = np.subtract(g.contact_2, g.contact_1)
    np.testing.assert_allclose(rot[:, 0], q / np.linalg.norm(q), atol=1e-9)
    np.testing.assert_allclose(rot[:, 2], g.approach, atol=1e-9)
    # Same frame as the library's grasp_frame (the reference convention).
    ref = np.asarray(grasp_frame(jnp.asarray(g.approach), jnp.asarray(q)))
    np.testing.assert_allclose(rot, ref, atol=1e-5)
    offset = pos - g.centre  # moved only along the approach
    assert np.linalg.norm(np.cross(offset, rot[:, 2])) < 1e-9
    reach = pr2.finger_depth - 0.5 * pr2.pad_height
    behind = np.max((poses.object_points(obj) - pos) @ -rot[:, 2])
    assert behind <= reach - 0.003 + 1e-9 and offset @ rot[:, 2] < 0  # it had to back off
    assert pose.executable and pose.width == pytest.approx(0.06) and pose.gripper == "pr2"


def test_not_executable_when_too_wide_or_the_pads_miss(valve):
    obj, grasps = valve
    wide = poses.grasp_pose(grasps[("two_jaw", "3-15")], obj)  # 114 mm across the flange
    assert not wide.executable and "opening 114.0 mm" in wide.reason
    low = poses.grasp_pose(grasps[("two_jaw", "8-12")], obj)  # flange sides, from above
    assert not low.executable and "pads miss surface 8" in low.reason


def test_internal_two_jaw_and_expandable_use_the_expandable_gripper(valve):
    obj, grasps = valve
    for key in (("two_jaw", "5-5"), ("expandable", "5")):
        g = grasps[key]
        assert poses.sim_gripper_name(g) == "expandable"
        pose = poses.grasp_pose(g, obj)
        assert pose.gripper == "expandable" and pose.width == pytest.approx(0.024)
        np.testing.assert_allclose(np.asarray(pose.position)[:2], 0.0, atol=1e-9)  # on axis
        assert pose.executable
    three = poses.grasp_pose(grasps[("three_jaw", "1")], obj)
    assert three.gripper == "barrett" and three.executable
