"""Seed 002's second system: the autonomous checkout robot, in simulation, end to end.

Klingbeil, Rao, Carpenter, Ganapathi, Ng, Khatib, "Grasping with Application to an
Autonomous Checkout Robot", ICRA 2011, sections III-B and IV, Fig. 13 and 14, Tables II and
III. A PR2 grasps a pharmacy item (planar-slices grasp on one depth frame), lifts it, moves
it in front of a 2 MP colour camera, rotates the wrist in 30-degree steps, then makes a
maneuver that exposes the hidden faces; every image is rotated in 45-degree steps and
scanned by a barcode reader, in parallel on several cores; if no code is found the item is
put back in another orientation and the pipeline loops (regrasp); a found code ends with the
item dropped into a bag. Success: grasped, lifted, barcode read, dropped in the bag.

Modules, in data-flow order:
  :mod:`~jaxgrasp.checkout.barcodes`: EAN-13 check digits, printed labels (python-barcode),
    decoding with zxing-cpp and OpenCV over image rotations, the worker-process pool;
  :mod:`~jaxgrasp.checkout.items`: the paper's ten items with sizes, masses, codes, labels;
  :mod:`~jaxgrasp.checkout.scenes`: one item in 5 orientations; cluttered / very cluttered;
  :mod:`~jaxgrasp.checkout.world`: the station in MuJoCo C (labels as textures, the PR2
    gripper of ``jaxgrasp.sim`` with a wrist, scan camera, bag);
  :mod:`~jaxgrasp.checkout.machine`: the state machine of Fig. 14 (pure logic);
  :mod:`~jaxgrasp.checkout.pipeline`: the robot's actions per state, whole-scene trials;
  :mod:`~jaxgrasp.checkout.report`: per-trial JSON logs, tables and the contact sheet.

Layer: composition (imports planners, sim and scene).
"""

from jaxgrasp.checkout.barcodes import (
    DECODERS,
    DecodePool,
    Detection,
    decode_image,
    decode_rotations,
    ean13_check_digit,
    ean13_from_prefix,
    is_valid_ean13,
    label_image,
    rotate_image,
)
from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.checkout.items import ITEM_NAMES, ITEMS, PAPER_NAMES, Item, LabelSpec, get_item
from jaxgrasp.checkout.machine import (
    RECOVERY_EDGES,
    TRANSITIONS,
    Event,
    MachineRun,
    Robot,
    State,
    run_machine,
)
from jaxgrasp.checkout.scenes import CLUTTER_KINDS, CheckoutScene, clutter_scene, single_scene

__all__ = [
    "CLUTTER_KINDS",
    "DECODERS",
    "ITEMS",
    "ITEM_NAMES",
    "PAPER_NAMES",
    "RECOVERY_EDGES",
    "TRANSITIONS",
    "CheckoutConfig",
    "CheckoutScene",
    "DecodePool",
    "Detection",
    "Event",
    "Item",
    "LabelSpec",
    "MachineRun",
    "Robot",
    "State",
    "clutter_scene",
    "decode_image",
    "decode_rotations",
    "ean13_check_digit",
    "ean13_from_prefix",
    "get_item",
    "is_valid_ean13",
    "label_image",
    "rotate_image",
    "run_machine",
    "single_scene",
]
