"""jaxgrasp.compose.demos: the scripted teacher's training sets and the handle-like
demonstration object of the 3-finger hand (seed 004's flashlight)."""

import jax
import numpy as np

from jaxgrasp.compose import demos
from jaxgrasp.grippers import GripperKind, barrett_hand
from jaxgrasp.scene.objects import FAMILIES
from jaxgrasp.scene.sampler import sample_scene


def _axis_x(quat):
    w, x, y, z = quat
    return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])


def test_training_sets_match_the_paper_counts():
    assert sum(demos.PR2_TRAINING.values()) == 15 and len(demos.PR2_TRAINING) == 7
    assert sum(demos.BARRETT_TRAINING.values()) == 6 and len(demos.BARRETT_TRAINING) == 4
    assert "flashlight" in demos.BARRETT_TRAINING  # the handle-like demonstration
    assert all(f in FAMILIES for f in (*demos.PR2_TRAINING, *demos.BARRETT_TRAINING))


def test_flashlight_lies_on_its_side_and_is_not_drawn_by_default():
    assert not FAMILIES["flashlight"].sampled and not FAMILIES["rolling_pin"].sampled
    for seed in range(3):
        scene = sample_scene(jax.random.key(seed), layout="single", families=["flashlight"])
        placed = scene.objects[0]
        axis = _axis_x(np.asarray(placed.quat, np.float64))
        assert abs(axis[2]) < 0.35, f"the torch's axis {axis} should lie near the table"
        assert placed.pos[2] < 0.035  # resting on its side (radius <= 2.8 cm)


def test_teacher_proposes_handle_grasps_on_the_flashlight():
    scene = sample_scene(jax.random.key(0), layout="single", families=["flashlight"])
    batch = demos.render_depth(scene)
    pts = demos.world_points(batch, object_id=1)
    assert len(pts) > 50
    hand = barrett_hand()
    props = demos.propose(pts, np.asarray(scene.camera.pos), gripper=hand,
                          table_height=scene.table_height)
    kinds = [p[0] for p in props]
    assert "top_narrow" in kinds and "top_narrow_spread" in kinds
    pose, width = next((p[1], p[2]) for p in props if p[0] == "top_narrow")
    # closing across the torch (its narrow side), within the hand's aperture
    closing = pose[:3, 0]
    xy = pts[:, :2] - pts[:, :2].mean(0)
    major = np.linalg.eigh(xy.T @ xy)[1][:, 1]
    assert abs(closing[:2] @ major) < 0.3
    assert 0.02 < width < hand.max_width
    assert hand.kind == GripperKind.THREE_FINGER


def test_barrett_demonstrates_its_pre_shape_opening_not_the_contact_width():
    # The stored opening is the object's extent across the closing axis plus the margin
    # (the hand opens to its pre-shape before it closes), and a wider object opens wider.
    hand = barrett_hand()
    scene = sample_scene(jax.random.key(0), layout="single", families=["flashlight"])
    pts = demos.world_points(demos.render_depth(scene), object_id=1)
    props = demos.propose(pts, np.asarray(scene.camera.pos), gripper=hand,
                          table_height=scene.table_height)
    pose, width = next((p[1], p[2]) for p in props if p[0] == "top_narrow")
    extent = float(np.ptp(pts @ pose[:3, 0]))
    assert abs(width - (extent + demos.BARRETT_OPENING_MARGIN)) < 1e-6
    assert demos.BARRETT_OPENING_MARGIN >= 0.04  # at least 2 cm clearance a side
    wide = np.concatenate([pts, pts + 0.03 * pose[:3, 0]])
    wider = next(p[2] for p in demos.propose(wide, np.asarray(scene.camera.pos), gripper=hand,
                                             table_height=scene.table_height)
                 if p[0] == "top_narrow")
    assert wider > width + 0.02
