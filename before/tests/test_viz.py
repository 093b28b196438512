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
from jaxgrasp.types import Camera, Failure, Grasps, Reason, Status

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


def _bgr(rgb):
    return list(rgb[::-1])


def _pixel(img, uv, scale, top):
    """The picture's pixel at projected point ``uv`` of the depth map (below the header)."""
    u, v = uv
    return img[top + int(round((v + 0.5) * scale - 0.5)), int(round((u + 0.5) * scale - 0.5))]


def _pad_centres(cam, pos, width, gripper):
    """Projected centres of the two finger pads of a grasp closing along world y."""
    off = width / 2 + gripper.finger_thickness / 2
    return viz.project_points([[pos[0], pos[1] - off, pos[2]], [pos[0], pos[1] + off, pos[2]]],
                              cam)[0]


def test_draw_grasps_png_draws_pads_where_the_grasp_projects(tmp_path):
    depth, cam = _scene_depth()
    depth[0, :5] = 0.0  # holes are white
    gripper = pr2_gripper()
    g = _grasps([[0.0, 0.0, 0.045], [0.03, 0.0, 0.045], [-0.03, 0.0, 0.045]],
                [0.05, 0.05, 0.05], [0.9, 0.5, 2.0], [True, True, False])
    img = viz.draw_grasps_png(tmp_path / "g.png", depth, cam, g, gripper=gripper, scale=4,
                              planner="pca", status=0, reason=0)
    back = cv2.imread(str(tmp_path / "g.png"))
    np.testing.assert_array_equal(back, img)
    top = viz.header_height(1)  # one header line: planner, status, counts, gripper
    assert back.shape[1] == W * 4 + viz.PANEL_WIDTH and back.shape[0] >= top + H * 4
    plain = cv2.resize(viz.shade_depth(depth), (W * 4, H * 4), interpolation=cv2.INTER_NEAREST)
    picture = back[top:top + H * 4, :W * 4]
    # rank 1 (score 0.9) and rank 2 (0.5) pads filled in their palette colours
    for rank, pos in ((0, (0.0, 0.0, 0.045)), (1, (0.03, 0.0, 0.045))):
        for uv in _pad_centres(cam, pos, 0.05, gripper):
            np.testing.assert_array_equal(_pixel(back, uv, 4, top), _bgr(viz.PALETTE_RGB[rank]))
    # the invalid grasp (best score, valid=False) is not drawn
    (uv_bad,) = viz.project_points([[-0.03, -0.025, 0.045]], cam)[0]
    r, c = int(round((uv_bad[1] + 0.5) * 4 - 0.5)), int(round((uv_bad[0] + 0.5) * 4 - 0.5))
    window = np.s_[r - 1:r + 2, c - 1:c + 2]
    np.testing.assert_array_equal(picture[window], plain[window])
    assert (picture != plain).any(-1).sum() > 100
    np.testing.assert_array_equal(picture[0, :16], 255)
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]
    # top=0 draws nothing on the depth picture
    none = viz.draw_grasps_png(tmp_path / "n.png", depth, cam, g, gripper=gripper, scale=4, top=0)
    np.testing.assert_array_equal(none[top:top + H * 4, :W * 4], plain)


def test_draw_grasps_png_colours_simulated_outcomes(tmp_path):
    depth, cam = _scene_depth()
    gripper = pr2_gripper()
    g = _grasps([[0.0, 0.0, 0.045], [0.03, 0.0, 0.045], [-0.03, 0.0, 0.045]],
                [0.05, 0.05, 0.05], [0.9, 0.5, 0.1], [True, True, True])
    failure = np.array([Failure.SLIP, Failure.NONE, viz.NOT_SIMULATED])
    img = viz.draw_grasps_png(tmp_path / "g.png", depth, cam, g, gripper=gripper, scale=4,
                              failure=failure)
    top = viz.header_height(2)  # counts + the simulated outcomes
    for pos, rgb in (((0.0, 0.0, 0.045), viz.FAILURE_RGB), ((0.03, 0.0, 0.045), viz.SUCCESS_RGB),
                     ((-0.03, 0.0, 0.045), viz.NOT_SIMULATED_RGB)):
        uv = _pad_centres(cam, pos, 0.05, gripper)[0]
        np.testing.assert_array_equal(_pixel(img, uv, 4, top), _bgr(rgb))
    with pytest.raises(ValueError, match="failure"):
        viz.draw_grasps_png(tmp_path / "g.png", depth, cam, g, gripper=gripper, failure=[0, 1])


def test_header_and_legend_text():
    lines = viz.header_lines(planner="planar_slices", status=Status.NO_GRASP_FOUND,
                             reason=Reason.ALL_REJECTED, num_valid=0, num_grasps=16,
                             gripper="pr2")
    assert lines[0] == "planner planar_slices  |  status NO_GRASP_FOUND  |  0 valid of 16 grasps" \
                       "  |  gripper pr2"
    assert lines[1].startswith("reason ALL_REJECTED: every candidate was rejected")
    assert lines[2] == "no valid grasp to draw"
    ok = viz.header_lines(planner=None, status=0, reason=0, num_valid=3, num_grasps=4,
                          failure=[0, 4, 4, viz.NOT_SIMULATED])
    assert ok == ["status OK  |  3 valid of 4 grasps",
                  "simulated 3 of the drawn grasps: 1 success, 2 slip"]
    assert "reason" not in " ".join(ok)  # no reason line with OK / NONE
    rows = viz.legend_rows([2, 0], score=[0.5, 0.1, 0.9], width=[0.05, 0.02, 0.061],
                           failure=[Failure.PREMATURE_CONTACT, 0, Failure.NONE])
    assert rows == [(viz.SUCCESS_RGB, "#1  score 0.9  width 6.1 cm  success"),
                    (viz.FAILURE_RGB, "#2  score 0.5  width 5.0 cm  premature contact")]
    plain = viz.legend_rows([1], score=[0.5, 0.1], width=[0.05, 0.02])
    assert plain == [(viz.PALETTE_RGB[0], "#1  score 0.1  width 2.0 cm")]
    assert any("vermillion" in k for k in viz.key_lines(simulated=True))
    assert not any("vermillion" in k for k in viz.key_lines(simulated=False))
    # the palette has no red/green pair as its only distinction: success and failure differ
    # in lightness too (sky blue is much lighter than vermillion)
    lum = lambda c: 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]  # noqa: E731
    assert lum(viz.SUCCESS_RGB) - lum(viz.FAILURE_RGB) > 40


def test_shade_depth_table_light_objects_dark_holes_white():
    depth, _ = _scene_depth()
    depth[0, 0] = 0.0
    depth[0, 1] = np.nan
    img = viz.shade_depth(depth)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert (img[..., 0] == img[..., 1]).all()  # grey
    table, box = img[H - 2, 2, 0], img[H // 2, W // 2, 0]
    assert table > box + 60
    np.testing.assert_array_equal(img[0, :2], 255)
    assert (viz.shade_depth(np.zeros((4, 5))) == 255).all()
    with pytest.raises(ValueError, match="depth"):
        viz.shade_depth(np.zeros((3,)))


def test_depth_mesh_lies_on_the_deprojected_points_and_cuts_depth_edges():
    depth, cam = _scene_depth()
    mesh = viz.depth_mesh(depth, cam)
    pts = np.asarray(deproject(jnp.asarray(depth), cam, world=True)).reshape(-1, 3)
    # every vertex is one of the deprojected pixels
    d = np.linalg.norm(mesh.vertices[:, None, :] - pts[None, ::1, :], axis=-1).min(1)
    assert d.max() < 1e-6
    full = 2 * (H - 1) * (W - 1)
    assert 0.8 * full < len(mesh.faces) < full  # the box's side walls are cut
    hole = depth.copy()
    hole[:, : W // 2] = 0.0
    assert len(viz.depth_mesh(hole, cam).faces) < 0.55 * len(mesh.faces)
    assert len(viz.depth_mesh(np.zeros_like(depth), cam).faces) == 0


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
