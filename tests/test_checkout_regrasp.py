"""A label under the fingers triggers a regrasp (scripted grasp, real physics and renders)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.checkout.barcodes import DecodePool
from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.items import get_item
from jaxgrasp.checkout.machine import State, run_machine
from jaxgrasp.checkout.pipeline import CheckoutRobot
from jaxgrasp.checkout.scenes import CAMERA
from jaxgrasp.checkout.world import World
from jaxgrasp.scene.sampler import settle
from jaxgrasp.scene.spec import PlacedObject, SceneSpec
from jaxgrasp.types import Grasps

pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


# 800 x 600 with half the field of view: the label gets the pixels per module of the 2 MP
# camera (the exposing-maneuver control below reads it at this setting).
SMALL = CheckoutConfig(scan_width=800, scan_height=600, scan_fovy=15.0, workers=0,
                       max_attempts=2)


def _soap_on_edge():
    """The soap box standing on a long edge, its label (on the body's -z face) facing +x."""
    soap = get_item("soap")
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    placed = PlacedObject(soap.spec, (0.0, 0.0, 0.0285), (float(c), 0.0, float(s), 0.0))
    return soap, settle(SceneSpec((placed,), camera=CAMERA))


def _grasps(position, quaternion, width, valid=True) -> Grasps:
    return Grasps(position=jnp.asarray([position], jnp.float32),
                  quaternion=jnp.asarray([quaternion], jnp.float32),
                  width=jnp.asarray([width], jnp.float32),
                  score=jnp.asarray([1.0], jnp.float32), valid=jnp.asarray([valid]))


def test_label_under_a_finger_pad_triggers_a_regrasp():
    soap, scene = _soap_on_edge()
    config = SMALL
    world = World(scene, (soap,), config=config)
    try:
        x, y, _ = world.item_positions()[0]
        # Top-down, closing along world x: the pads press the two large faces, one of them
        # the labelled one.
        first = _grasps((x, y, 0.03), (0.0, 1.0, 0.0, 0.0), 0.034)
        calls = []

        def plan_fn(batch, key):
            calls.append(batch.depth.shape)
            return (first, 0) if len(calls) == 1 else (_grasps((0, 0, 1), (1, 0, 0, 0), 0.0,
                                                               valid=False), 1)

        with DecodePool(workers=0) as pool:
            robot = CheckoutRobot(world, pool, jax.random.key(0), config=config,
                                  plan_fn=plan_fn)
            run = run_machine(robot, max_attempts=config.max_attempts)
        names = [s.name for s in run.visited]
        assert names[:6] == ["PERCEIVE", "PLAN", "GRASP", "PRESENT", "SCAN", "PUT_BACK"]
        assert run.regrasps == 1
        assert robot.result.hidden_regrasps == 1  # the cause: the gripper hides the label
        assert robot.result.decoded == []
        assert run.final == State.FAILED and run.reason == "gave_up"
        assert calls[0] == (config.depth_height, config.depth_width)
        # Put back: the item lies on the table again, away from the hand.
        assert world.on_table()[0] and not world.held()[0]
    finally:
        world.close()


def test_world_rejects_mismatched_items():
    soap, scene = _soap_on_edge()
    with pytest.raises(ValueError, match="items"):
        World(scene, (get_item("tums"),), config=CheckoutConfig(), render=False)


def test_control_label_facing_down_is_read_in_the_exposing_maneuver():
    """The same item and settings with the label free of the fingers (on the bottom face):
    the wrist rolls never show it to the camera; the exposing maneuver does, and it is read."""
    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL)
    try:
        x, y, _ = world.item_positions()[0]
        # Top-down, closing along world y across the 56 mm side.
        rot = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        from jaxgrasp.geometry import matrix_to_quat

        grasp = _grasps((x, y, 0.02), tuple(matrix_to_quat(rot)), 0.058)
        with DecodePool(workers=0) as pool:
            robot = CheckoutRobot(world, pool, jax.random.key(0), config=SMALL,
                                  plan_fn=lambda batch, key: (grasp, 0))
            run = run_machine(robot, max_attempts=SMALL.max_attempts)
        names = [s.name for s in run.visited]
        assert names == ["PERCEIVE", "PLAN", "GRASP", "PRESENT", "SCAN", "BAG", "DONE"]
        assert robot.result.decoded == [soap.code]
        assert robot.result.bagged == ["soap"]
        assert all(v.pitch_deg > 0 for v in robot.result.views)  # read in the maneuver
    finally:
        world.close()


def _two_grasps(x, y):
    """Two feasible top-down grasps on the soap box: A (score 2) and B (score 1), B turned
    90 degrees about the vertical and offset 2 cm."""
    a = (0.0, 1.0, 0.0, 0.0)
    c = np.sqrt(0.5)
    b = (0.0, c, c, 0.0)
    return Grasps(position=jnp.asarray([(x, y, 0.02), (x + 0.02, y, 0.02)], jnp.float32),
                  quaternion=jnp.asarray([a, b], jnp.float32),
                  width=jnp.asarray([0.06, 0.06], jnp.float32),
                  score=jnp.asarray([2.0, 1.0], jnp.float32),
                  valid=jnp.asarray([True, True]))


def test_a_failed_grasp_is_never_tried_again_until_the_item_moves():
    from jaxgrasp.checkout.machine import Event
    from jaxgrasp.checkout.pipeline import GraspMemory

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL, render=False)
    x, y, _ = world.item_positions()[0]
    grasps = _two_grasps(x, y)
    memory = GraspMemory()
    with DecodePool(workers=0) as pool:
        robot = CheckoutRobot(world, pool, jax.random.key(0), config=SMALL,
                              plan_fn=lambda batch, key: (grasps, 0), memory=memory)
        assert robot.plan() == Event.OK
        np.testing.assert_allclose(robot._grasp[0], (x, y, 0.02), atol=1e-6)  # best first
        assert robot.plan() == Event.OK  # A failed: the next-ranked distinct grasp
        np.testing.assert_allclose(robot._grasp[0], (x + 0.02, y, 0.02), atol=1e-6)
        assert robot.plan() == Event.NO_GRASP  # both tried on the item as it lies
        assert robot.result.repeats_skipped == 1 + 2
        # A new robot on the same scene (the next run) shares the memory.
        other = CheckoutRobot(world, pool, jax.random.key(1), config=SMALL,
                              plan_fn=lambda batch, key: (grasps, 0), memory=memory)
        assert other.plan() == Event.NO_GRASP
        # The item moved 5 cm: the tried grasps moved with it; A is a new grasp now.
        world.data.qpos[world.obj_qadr[0]] += 0.05
        import mujoco

        mujoco.mj_forward(world.model, world.data)
        assert robot.plan() == Event.OK
        np.testing.assert_allclose(robot._grasp[0], (x, y, 0.02), atol=1e-6)
    assert memory.repeats(world, np.zeros((0, 3)), np.zeros((0, 4))).shape == (0,)
    with pytest.raises(ValueError, match="angle"):
        GraspMemory(angle=95.0)


def test_grasp_memory_matches_a_numpy_reference_of_the_rule():
    """A tried grasp and candidates at known offsets: the distance, approach-axis and
    closing-axis tolerances (the closing axis either sign)."""
    from jaxgrasp.checkout.pipeline import GraspMemory
    from jaxgrasp.geometry import matrix_to_quat

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL, render=False)
    x, y, _ = world.item_positions()[0]
    down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    memory = GraspMemory(distance=0.015, angle=25.0)
    memory.add(world, (x, y, 0.02), matrix_to_quat(down))

    def rz(deg):
        t = np.radians(deg)
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1.0]])

    def rx(deg):
        t = np.radians(deg)
        return np.array([[1.0, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    cases = [((x, y, 0.02), down, True), ((x + 0.01, y, 0.02), down, True),
             ((x + 0.02, y, 0.02), down, False), ((x, y, 0.02), rz(20) @ down, True),
             ((x, y, 0.02), rz(40) @ down, False), ((x, y, 0.02), rz(180) @ down, True),
             ((x, y, 0.02), rx(40) @ down, False)]
    pos = np.array([c[0] for c in cases])
    quat = np.array([matrix_to_quat(c[1]) for c in cases])
    got = memory.repeats(world, pos, quat)
    assert got.tolist() == [c[2] for c in cases]
    # A NaN or zero quaternion never matches (and never raises).
    bad = memory.repeats(world, pos[:2], np.array([[np.nan] * 4, [0.0] * 4]))
    assert bad.tolist() == [False, False]


def test_wrist_turns_take_the_short_way_at_one_steps_speed():
    """The turn into the exposing maneuver (from the last roll, 330 degrees) is no faster
    than a 30-degree step, and rolls the shorter way round."""
    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    config = CheckoutConfig(turn_time=0.2, wrist_step=30.0)
    world = World(scene, (soap,), config=config, render=False)
    world.data.ctrl[world.wrist_act] = (np.radians(330.0), 0.0)
    target, seconds = world.wrist_move(np.radians(45.0), np.radians(90.0))
    np.testing.assert_allclose(target, np.radians([405.0, 90.0]))  # +75 degrees, not -285
    assert seconds == pytest.approx(0.2 * 3.0)  # the 90-degree pitch: three steps' time
    target, seconds = world.wrist_move(np.radians(0.0), 0.0)
    np.testing.assert_allclose(target, np.radians([360.0, 0.0]))
    assert seconds == pytest.approx(0.2)  # one 30-degree step


def test_a_new_holding_clears_the_codes_read_for_the_last_one():
    """A code read for one item, then dropped on the way to the bag, is not reported with
    the next item grasped in the same run (it was scored as a wrong code before)."""
    from jaxgrasp.checkout.machine import Event
    from jaxgrasp.geometry import matrix_to_quat

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL, render=False)
    x, y, _ = world.item_positions()[0]
    rot = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    with DecodePool(workers=0) as pool:
        robot = CheckoutRobot(world, pool, jax.random.key(0), config=SMALL)
        robot.result.decoded = ["2000000002026"]
        robot._grasp = (np.array([x, y, 0.02]), matrix_to_quat(rot), 0.058)
        assert robot.grasp() == Event.OK
        assert robot.result.held == ["soap"] and robot.result.decoded == []


def test_after_a_failed_scan_the_next_grasp_leaves_the_covered_faces_free():
    """A scan that read nothing while the hand held the soap top-down, closing along x: the
    faces +x, -x (pads) and +z (palm) are hidden. A candidate with its pads or palm on one
    of them covers it: closing along x (either sign), top-down closing along y (palm on
    +z), from the side along -x (palm on +x), closing along z from the side. Once a later
    view saw +x, the side approach along -x (palm on +x, pads on +-y) is free; the robot's
    plan takes it although the covering ones score higher."""
    from jaxgrasp.checkout.machine import Event
    from jaxgrasp.checkout.pipeline import GraspMemory
    from jaxgrasp.geometry import matrix_to_quat

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL, render=False)
    x, y, _ = world.item_positions()[0]
    down_x = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # columns: close, y, approach
    down_y = np.array([[0.0, 1.0, 0], [1.0, 0, 0], [0, 0, -1.0]])
    side = np.array([[0.0, 0, -1.0], [1.0, 0, 0], [0, -1.0, 0]])  # approach -x, close along y
    side_z = np.stack([[0.0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]], 1)  # close z, approach y
    memory = GraspMemory()
    world.hand_rotation = lambda: down_x  # the hand as it held the item during the scan
    memory.add_scan_failure(world, 0)
    rots = [down_x, down_x @ np.diag([-1.0, -1.0, 1.0]), down_y, side, side_z]
    pos = np.array([(x, y, 0.02), (x + 0.005, y, 0.02), (x, y, 0.02), (x + 0.02, y, 0.0165),
                    (x, y - 0.02, 0.0165)])
    quat = np.array([matrix_to_quat(r) for r in rots])
    cos = np.cos(np.radians(25.0))

    def rule(hidden):  # NumPy statement, in the item's frame (the soap lies unrotated)
        return [bool(any(abs(r[:, 0] @ f) > cos or -r[:, 2] @ f > cos for f in hidden))
                for r in rots]

    hidden = [np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]), np.array([0, 0, 1.0])]
    assert rule(hidden) == [True] * 5
    assert memory.covers(world, pos, quat).tolist() == rule(hidden)
    assert memory.covers(world, pos[:1], np.array([[np.nan] * 4])).tolist() == [False]
    memory.seen[0] = [np.array([1.0, 0.0, 0.0])]  # a later view saw +x
    assert rule(hidden[1:]) == [True, True, True, False, True]
    assert memory.covers(world, pos, quat).tolist() == rule(hidden[1:])
    # The plan: scores favour the covering candidates; the free side one is taken.
    grasps = Grasps(position=jnp.asarray(pos, jnp.float32),
                    quaternion=jnp.asarray(quat, jnp.float32),
                    width=jnp.asarray([0.058, 0.058, 0.045, 0.04, 0.04], jnp.float32),
                    score=jnp.asarray([5.0, 4.0, 3.0, 1.0, 2.0], jnp.float32),
                    valid=jnp.asarray([True] * 5))
    with DecodePool(workers=0) as pool:
        robot = CheckoutRobot(world, pool, jax.random.key(0), config=SMALL, memory=memory,
                              plan_fn=lambda batch, key: (grasps, 0))
        assert robot.plan() == Event.OK
    np.testing.assert_allclose(robot._grasp[1], quat[3], atol=1e-6)
    assert robot.result.covering_skipped == 4


def test_put_back_turns_an_unseen_face_to_the_bottom():
    """The put-back pitch predicts the hand's turn as MuJoCo's kinematics do (the pitch
    hinge is the hand's last joint), and of +-90 degrees takes the one that brings the face
    farthest from every seen face to the bottom (NumPy statement of the rule)."""
    import mujoco

    from jaxgrasp.checkout.pipeline import GraspMemory
    from jaxgrasp.geometry import quat_to_matrix

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL, render=False)
    d = world.data
    d.qpos[world.wrist_qadr] = (0.7, 0.3)
    mujoco.mj_forward(world.model, d)
    hand0 = world.hand_rotation()
    d.qpos[world.wrist_qadr[1]] = 1.2
    mujoco.mj_forward(world.model, d)
    t = 1.2 - 0.3
    turn = np.array([[np.cos(t), 0, np.sin(t)], [0, 1.0, 0], [-np.sin(t), 0, np.cos(t)]])
    np.testing.assert_allclose(world.hand_rotation(), hand0 @ turn, atol=1e-9)
    d.qpos[world.wrist_qadr[1]] = 0.3
    mujoco.mj_forward(world.model, d)

    memory = GraspMemory()
    item = quat_to_matrix(world.item_quats()[0])
    pitches = (np.pi / 2, -np.pi / 2)
    assert memory.put_back_pitch(world, 0, pitches) == pitches[0]  # nothing seen yet

    def down_after(p):
        q = p - 0.3
        r = np.array([[np.cos(q), 0, np.sin(q)], [0, 1.0, 0], [-np.sin(q), 0, np.cos(q)]])
        return (hand0 @ r @ hand0.T @ item).T @ np.array([0.0, 0, -1.0])

    # The face that +90 would turn down was seen: -90 is taken; and the other way round.
    memory.seen[0] = [down_after(pitches[0])]
    assert memory.put_back_pitch(world, 0, pitches) == pitches[1]
    memory.seen[0] = [down_after(pitches[1])]
    assert memory.put_back_pitch(world, 0, pitches) == pitches[0]
    # A view that looked at a finger pad's face or at the palm's is not a seen face.
    memory = GraspMemory()
    memory.add_view(world, 0, hand0[:, 0])
    memory.add_view(world, 0, -hand0[:, 2])
    assert memory.seen == {}
    memory.add_view(world, 0, hand0[:, 1])
    np.testing.assert_allclose(memory.seen[0][0], item.T @ hand0[:, 1])


def test_scan_roi_holds_every_pixel_of_the_held_item():
    """The decoders' region of interest: every pixel that MuJoCo's segmentation render
    assigns to the held item (its body's geoms, the label included) lies inside the box,
    and in the rolls the box is no larger than those pixels' bounding box grown by the pad
    and the geom bounding boxes' slack."""
    import mujoco

    from jaxgrasp.geometry import matrix_to_quat

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL)
    seg = mujoco.Renderer(world.model, height=SMALL.scan_height, width=SMALL.scan_width)
    seg.enable_segmentation_rendering()
    try:
        x, y, _ = world.item_positions()[0]
        rot = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        assert world.grasp((x, y, 0.02), matrix_to_quat(rot), 0.058).lifted == (0,)
        world.present()
        body_geoms = np.flatnonzero(world.model.geom_bodyid == world.obj_body[0])
        for roll, pitch in ((0.0, 0.0), (np.radians(60.0), 0.0), (np.radians(90.0), 0.0),
                            (0.3, np.radians(90.0))):
            world.turn_wrist(roll, pitch)
            world.render_scan()
            x0, y0, x1, y1 = world.scan_roi([0])
            cam, option = world.scan_camera()
            seg.update_scene(world.data, camera=cam, scene_option=option)
            ids = seg.render()
            mine = np.isin(ids[..., 0], body_geoms) & (ids[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
            rows, cols = np.nonzero(mine)
            assert len(rows) > 100
            assert x0 <= cols.min() and cols.max() < x1 and y0 <= rows.min() and rows.max() < y1
            if pitch:  # the end towards the camera: perspective widens the corners' box
                continue
            # Not much larger: each side within the pad and a slack of 10 % of the image.
            sx, sy = 24 + 0.1 * SMALL.scan_width, 24 + 0.1 * SMALL.scan_height
            assert cols.min() - x0 <= sx and x1 - cols.max() <= sx + 1
            assert rows.min() - y0 <= sy and y1 - rows.max() <= sy + 1
        assert world.scan_roi([]) == (0, 0, SMALL.scan_width, SMALL.scan_height)
    finally:
        seg.close()
        world.close()


def test_region_render_equals_the_full_render_inside_the_box():
    """World.render_scan_region draws only the held item's box (a narrowed frustum and a
    small viewport): its pixels are the full frame's inside that box (to rasterisation
    rounding), in rolls and in the exposing pitch, and scan_region=False crops the full
    frame to the same box."""
    import dataclasses

    from jaxgrasp.geometry import matrix_to_quat

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL)
    plain = dataclasses.replace(SMALL, scan_region=False)
    try:
        rot = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        x, y, _ = world.item_positions()[0]
        assert world.grasp((x, y, 0.02), matrix_to_quat(rot), 0.058).lifted == (0,)
        world.present()
        for roll, pitch in ((0.0, 0.0), (np.radians(120.0), 0.0), (0.3, np.radians(90.0))):
            world.turn_wrist(roll, pitch)
            full = world.render_scan().astype(int)
            box = world.scan_roi([0])
            region, region_box = world.render_scan_region([0])
            world.config = plain
            cropped, cropped_box = world.render_scan_region([0])
            world.config = SMALL
            assert region_box == box == cropped_box
            x0, y0, x1, y1 = box
            if not pitch:  # in the rolls the box is a part of the frame
                assert (x1 - x0) * (y1 - y0) < 0.8 * full.shape[0] * full.shape[1]
            assert region.shape == cropped.shape == (y1 - y0, x1 - x0, 3)
            diff = np.abs(region.astype(int) - full[y0:y1, x0:x1])
            assert diff.mean() < 0.05 and np.mean(diff.max(axis=2) > 8) < 1e-3
            assert np.array_equal(cropped, full[y0:y1, x0:x1])
            assert region.std() > 10  # not a blank image: the item and its label are drawn
        assert world.render_scan_region([])[1] == (0, 0, SMALL.scan_width, SMALL.scan_height)
    finally:
        world.close()


def test_an_item_off_the_table_lands_on_the_hidden_floor():
    """An item knocked off the table stops on the floor below the table and the bag (it fell
    for ever before, until MuJoCo reset the whole state), and the floor is drawn in neither
    render (group 4): the depth frame is the one without it."""
    import mujoco

    soap = get_item("soap")
    scene = settle(SceneSpec((PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),), camera=CAMERA))
    world = World(scene, (soap,), config=SMALL)
    try:
        depth = world.render_depth()
        floor = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        assert world.model.geom_group[floor] == 4
        world.data.qpos[world.obj_qadr[0]:world.obj_qadr[0] + 3] = (0.0, 1.2, 0.1)
        mujoco.mj_forward(world.model, world.data)
        world.step_for(2.0)
        z = world.item_positions()[0, 2]
        floor_z = world.model.geom_pos[floor, 2]
        assert floor_z < scene.table_height - 0.1
        assert floor_z - 0.01 < z < floor_z + 0.1
        assert world.resets() == 0 and not world.on_table()[0] and not world.in_bag()[0]
        world.data.qpos[world.obj_qadr[0]:world.obj_qadr[0] + 3] = world.scene.objects[0].pos
        world.data.qpos[world.obj_qadr[0] + 3:world.obj_qadr[0] + 7] = world.scene.objects[0].quat
        world.data.qvel[:] = 0.0
        world.step_for(0.5)
        np.testing.assert_allclose(world.render_depth(), depth, atol=2e-3)
    finally:
        world.close()


def test_free_spot_keeps_a_clear_put_back_point_and_moves_off_a_pile():
    """World.free_spot: the grasp point itself when no other item is near (a single item is
    put back where it was), else a grid point at least as far from every other item's
    footprint as any (and farther than the grasp point)."""
    soap, tums = get_item("soap"), get_item("tums")
    placed = (PlacedObject(soap.spec, (0.0, 0.0, 0.0165)),
              PlacedObject(tums.spec, (0.06, 0.0, 0.02)))
    scene = settle(SceneSpec(placed, camera=CAMERA))
    world = World(scene, (soap, tums), config=SMALL, render=False)
    try:
        far = np.array([-0.08, 0.08])
        np.testing.assert_allclose(world.free_spot(far, (0,)), far)
        np.testing.assert_allclose(world.free_spot((0.06, 0.0), (0, 1)), (0.06, 0.0))
        on_pile = np.array([0.05, 0.0])
        spot = world.free_spot(on_pile, (0,))
        corners = world._corners(world.item_geoms[1])[:, :2]
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        gap = np.linalg.norm(np.maximum(np.maximum(lo - spot, spot - hi), 0.0))
        assert gap >= 0.06 and np.all(np.abs(spot) <= 0.1 + 1e-9)
    finally:
        world.close()


def _rolled_distance(config: CheckoutConfig) -> tuple[float, bool]:
    """How far the glue stick, lying across x and set rolling at 0.1 m/s along x, goes in
    3 s on the checkout table, and whether it is still on the table."""
    glue = get_item("glue")
    c = np.cos(np.pi / 4)  # its axis (body z) along world y: it rolls along x
    placed = PlacedObject(glue.spec, (0.0, 0.0, 0.0145), (float(c), float(c), 0.0, 0.0))
    world = World(settle(SceneSpec((placed,), camera=CAMERA)), (glue,), config=config,
                  render=False)
    try:
        adr = world.model.jnt_dofadr[world.model.body_jntadr[world.model.body("object0").id]]
        start = world.item_positions()[0].copy()
        radius = 0.0145
        # Rolling without slip, v = w r: the free joint's angular velocity is in the body
        # frame, whose z (the cylinder's axis) is world -y.
        world.data.qvel[adr] = 0.1
        world.data.qvel[adr + 5] = -0.1 / radius
        world.step_for(3.0)
        moved = float(np.linalg.norm(world.item_positions()[0][:2] - start[:2]))
        return moved, bool(world.on_table()[0])
    finally:
        world.close()


def test_rolling_resistance_stops_a_nudged_lying_cylinder():
    # Without rolling resistance (condim 4) the nudged glue stick rolls on and even speeds
    # up (0.10 -> 0.16 m/s: 0.44 m in 3 s, measured); with the checkout default it slows
    # at about 0.03 m/s^2 (0.19 m in 3 s, nearly at rest).
    free, _ = _rolled_distance(dataclasses.replace(CheckoutConfig(), rolling_friction=0.0))
    held, on_table = _rolled_distance(CheckoutConfig())
    assert free > 0.3
    assert held < 0.25 and on_table


def test_rolling_friction_is_checked():
    with pytest.raises(ValueError, match="rolling_friction"):
        CheckoutConfig(rolling_friction=-1e-4)

