"""jaxgrasp.viz: the depth PNG with grasps and the GLB scene."""

import os

import cv2
import jax.numpy as jnp
import numpy as np
import pytest
import reference_baselines as ref
import trimesh

from jaxgrasp import viz
from jaxgrasp.geometry import deproject, grasp_frame, matrix_to_quat
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.types import Camera, Grasps

H, W, F = 60, 80, 70.0


def _scene_depth():
    pose = ref.look_down_pose(0.5)
    cam = Camera.create(fx=F, fy=F, cx=(W - 1) / 2, cy=(H - 1) / 2, height=H, width=W,
                        world_from_camera=pose)
    depth, _ = ref.render_boxes(pose, F, F, (W - 1) / 2, (H - 1) / 2, H, W,
                                [((0.0, 0.0, 0.03), (0.05, 0.025, 0.03))])
    return depth, cam


def _grasps(positions, widths, scores, valid):
    rot = grasp_frame(jnp.array([0.0, 0.0, -1.0]), jnp.array([0.0, 1.0, 0.0]))
    quat = jnp.broadcast_to(matrix_to_quat(rot), (len(positions), 4))
    return Grasps(position=jnp.asarray(positions, jnp.float32), quaternion=quat,
                  width=jnp.asarray(widths, jnp.float32), score=jnp.asarray(scores, jnp.float32),
                  valid=jnp.asarray(valid))


def test_project_points_inverts_deprojection():
    depth, cam = _scene_depth()
    pts = np.asarray(deproject(jnp.asarray(depth), cam, world=True)).reshape(-1, 3)
    uv, front = viz.project_points(pts, cam)
    rows, cols = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    assert front.all()
    np.testing.assert_allclose(uv, np.stack([cols.ravel(), rows.ravel()], -1), atol=1e-3)


def test_draw_grasps_png_marks_contacts_and_best(tmp_path):
    depth, cam = _scene_depth()
    depth[0, :5] = 0.0  # a hole row stays black
    g = _grasps([[0.0, 0.0, 0.045], [0.03, 0.0, 0.045], [-0.03, 0.0, 0.045]],
                [0.05, 0.05, 0.05], [0.9, 0.5, 2.0], [True, True, False])
    img = viz.draw_grasps_png(tmp_path / "g.png", depth, cam, g, scale=4)
    back = cv2.imread(str(tmp_path / "g.png"))
    np.testing.assert_array_equal(back, img)
    assert back.shape == (H * 4, W * 4, 3)
    plain = cv2.resize(viz.colorize_depth(depth), (W * 4, H * 4),
                       interpolation=cv2.INTER_NEAREST)
    # best valid grasp (score 0.9) in white at its contacts; the invalid one is not drawn
    uv, _ = viz.project_points([[0.0, -0.025, 0.045], [0.0, 0.025, 0.045]], cam)
    for u, v in uv:
        pix = back[int(round((v + 0.5) * 4 - 0.5)), int(round((u + 0.5) * 4 - 0.5))]
        np.testing.assert_array_equal(pix, [255, 255, 255])
    (u_bad, v_bad), = viz.project_points([[-0.03, -0.025, 0.045]], cam)[0]
    r, c = int(round((v_bad + 0.5) * 4 - 0.5)), int(round((u_bad + 0.5) * 4 - 0.5))
    np.testing.assert_array_equal(back[r - 1:r + 2, c - 1:c + 2], plain[r - 1:r + 2, c - 1:c + 2])
    assert (back != plain).any(-1).sum() > 100
    np.testing.assert_array_equal(back[0, :16], 0)
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    # top=0 draws nothing
    none = viz.draw_grasps_png(tmp_path / "n.png", depth, cam, g, scale=4, top=0)
    np.testing.assert_array_equal(none, plain)


def test_draw_grasps_png_rejects_bad_input(tmp_path):
    depth, cam = _scene_depth()
    g = _grasps([[0.0, 0.0, 0.045]], [0.05], [1.0], [True])
    with pytest.raises(ValueError, match="depth"):
        viz.draw_grasps_png(tmp_path / "x.png", depth[:-1], cam, g)
    with pytest.raises(ValueError, match="un-batched"):
        viz.draw_grasps_png(tmp_path / "x.png", depth, cam,
                            g.replace(valid=g.valid[None], position=g.position[None]))
    with pytest.raises(TypeError, match="camera"):
        viz.draw_grasps_png(tmp_path / "x.png", depth, "cam", g)
    with pytest.raises(ValueError, match="top"):
        viz.draw_grasps_png(tmp_path / "x.png", depth, cam, g, top=-1)


def _scene():
    cube = np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.02, 0.02)
                     for z in (-0.02, 0.02)])
    objects = [
        ObjectSpec("box", "box", (GeomSpec("box", (0.05, 0.02, 0.03)),)),
        ObjectSpec("ball", "sphere", (GeomSpec("sphere", (0.03,)),)),
        ObjectSpec("pill", "capsule", (GeomSpec("capsule", (0.02, 0.04)),)),
        ObjectSpec("can", "cylinder", (GeomSpec("cylinder", (0.03, 0.05),
                                                pos=(0.0, 0.0, 0.01)),)),
        ObjectSpec("rock", "rock", (GeomSpec("mesh", vertices=tuple(map(tuple, cube))),)),
    ]
    poses = [((0.1, 0.0, 0.03), (1.0, 0, 0, 0)), ((-0.1, 0.1, 0.03), (1.0, 0, 0, 0)),
             ((0.0, -0.1, 0.02), (np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0)),
             ((-0.1, -0.1, 0.04), (1.0, 0, 0, 0)), ((0.1, 0.15, 0.02), (1.0, 0, 0, 0))]
    placed = tuple(PlacedObject(o, p, q) for o, (p, q) in zip(objects, poses))
    return SceneSpec(objects=placed, table_height=0.0, table_half_size=(0.3, 0.25))


def test_write_scene_glb_holds_objects_table_and_markers(tmp_path):
    scene = _scene()
    g = _grasps([[0.1, 0.0, 0.03], [-0.1, 0.1, 0.03], [0.0, 0.0, 0.3]], [0.04, 0.06, 0.05],
                [1.0, 0.5, 0.1], [True, True, False])
    extra = trimesh.creation.icosphere(radius=0.01)
    path = viz.write_scene_glb(tmp_path / "s.glb", scene, g, gripper=pr2_gripper(),
                               object_meshes=[extra])
    loaded = trimesh.load(str(path), force="scene")
    names = set(loaded.graph.nodes_geometry)
    want = {"table", "mesh0", "grasp0", "grasp1"} | {f"object{i}_geom0" for i in range(5)}
    assert want <= names and "grasp2" not in names
    dump = {n: loaded.geometry[loaded.graph[n][1]].copy().apply_transform(loaded.graph[n][0])
            for n in names}
    np.testing.assert_allclose(dump["object0_geom0"].bounds,
                               [[0.05, -0.02, 0.0], [0.15, 0.02, 0.06]], atol=1e-6)
    np.testing.assert_allclose(dump["table"].bounds[1, 2], 0.0, atol=1e-6)
    # capsule turned 90 degrees about x lies along world y: half length + radius = 0.06
    np.testing.assert_allclose(dump["object2_geom0"].extents[1], 0.12, atol=2e-3)
    np.testing.assert_allclose(dump["object3_geom0"].bounds[:, 2], [0.0, 0.1], atol=1e-6)
    # markers: fingers straddle the grasp along world y, the palm sits above it
    b = dump["grasp0"].bounds
    assert b[0, 1] < -0.02 and b[1, 1] > 0.02 and b[1, 2] > 0.03 + 0.04
    assert abs(b[0, 2] - (0.03 - pr2_gripper().pad_height / 2)) < 1e-6
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_write_scene_glb_without_scene_and_errors(tmp_path):
    g = _grasps([[0.0, 0.0, 0.0]], [0.05], [1.0], [False])
    path = viz.write_scene_glb(tmp_path / "e.glb", None, g, gripper=pr2_gripper())
    assert len(trimesh.load(str(path), force="scene").geometry) == 1
    with pytest.raises(TypeError, match="scene"):
        viz.write_scene_glb(tmp_path / "e.glb", "scene", g, gripper=pr2_gripper())
    with pytest.raises(TypeError, match="object_meshes"):
        viz.write_scene_glb(tmp_path / "e.glb", None, g, gripper=pr2_gripper(),
                            object_meshes=["no"])
