"""A label under the fingers triggers a regrasp (scripted grasp, real physics and renders)."""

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
