"""The ten pharmacy items of seed 002's checkout experiments (Fig. 11, Table II).

Each item is a rigid model made of primitives or convex pieces (``jaxgrasp.scene``'s
:class:`~jaxgrasp.scene.spec.ObjectSpec`), with a mass, and carries its own EAN-13 code
printed (python-barcode) on one face at a real label size: 0.33 mm modules (the nominal
100 % EAN-13 size) on the larger items, 0.30 mm on the thin cylinders, bars 8-14 mm tall
(truncated bars, as small packages print them). Sizes are those of common retail products
of each kind, chosen, as the paper chose its items, so that the PR2's 9 cm opening can grasp
them in every resting orientation (the paper: "objects which the PR2 gripper is
mechanically capable of grasping at any possible orientation"). The paper gives no sizes or
masses: these are ours, written below.

The codes use GS1 prefix 20-29 ("restricted circulation": in-store numbers that no product
carries worldwide), so none of them is a real product's code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxgrasp.checkout.barcodes import ean13_from_prefix, is_valid_ean13
from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec

__all__ = ["ITEMS", "ITEM_NAMES", "PAPER_NAMES", "Item", "LabelSpec", "get_item"]


@dataclasses.dataclass(frozen=True)
class LabelSpec:
    """Where the barcode label sits on an item (body frame).

    Attributes:
      pos: centre of the label's printed face, on the item's surface.
      quat: orientation of the label frame (w, x, y, z): +z the outward normal of the face,
        +x the reading direction of the code (across the bars).
      module_mm: module (narrowest bar) width, mm.
      bar_height_mm: bar height, mm.
    """

    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    module_mm: float = 0.33
    bar_height_mm: float = 12.0


@dataclasses.dataclass(frozen=True)
class Item:
    """A checkout item: its rigid model, its code and its label.

    Attributes:
      name: identifier (``band_aid``, ...).
      paper_name: the row name in the paper's Table II.
      spec: the model (``spec.family`` is ``name``).
      code: its EAN-13 (13 digits, valid check digit).
      label: where the code is printed.
    """

    name: str
    paper_name: str
    spec: ObjectSpec
    code: str
    label: LabelSpec

    def __post_init__(self):
        if not is_valid_ean13(self.code):
            raise ValueError(f"Item {self.name!r}: code {self.code!r} is not a valid EAN-13")


def _frame(normal, reading) -> tuple[float, float, float, float]:
    """Quaternion of the label frame with +z = normal and +x = reading direction."""
    z = np.asarray(normal, float) / np.linalg.norm(normal)
    x = np.asarray(reading, float)
    x = x - z * (x @ z)
    x /= np.linalg.norm(x)
    return tuple(float(v) for v in matrix_to_quat(np.stack([x, np.cross(z, x), z], 1)))


def _box(hx, hy, hz, pos=(0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec("box", (hx, hy, hz), pos=pos)


def _cyl(r, h, pos=(0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec("cylinder", (r, h), pos=pos)


def _ring(outer: float, inner: float, half_width: float, pieces: int = 12) -> tuple:
    """A tape roll (annulus of thickness ``outer - inner`` along z) as convex wedges."""
    geoms = []
    for k in range(pieces):
        a0, a1 = 2 * math.pi * k / pieces, 2 * math.pi * (k + 1) / pieces
        ring = [(r * math.cos(a), r * math.sin(a)) for r in (inner, outer) for a in (a0, a1)]
        verts = [(x, y, z) for x, y in ring for z in (-half_width, half_width)]
        geoms.append(GeomSpec("mesh", vertices=tuple(verts)))
    return tuple(geoms)


_EPS = 0.0003  # the label floats this far off the surface (visual only)


def _items() -> tuple[Item, ...]:
    up, side_x, ax_z = (0, 0, 1), (1, 0, 0), (0, 0, 1)
    rows = []

    def add(name, paper, geoms, mass, rgba, prefix, label_pos, normal, reading, **label):
        spec = ObjectSpec(name=name, family=name, geoms=tuple(geoms), mass=mass,
                          friction=1.0, rgba=rgba)
        rows.append(Item(name, paper, spec, ean13_from_prefix(prefix),
                         LabelSpec(tuple(map(float, label_pos)), _frame(normal, reading),
                                   **label)))

    # Band-aid box (travel size), 86 x 60 x 32 mm, 60 g; label on a large face.
    add("band_aid", "Band-Aid", [_box(0.043, 0.03, 0.016)], 0.06, (0.9, 0.85, 0.8, 1.0),
        "200000000101", (0.0, 0.0, 0.016 + _EPS), up, side_x)
    # Hydrocortisone cream tube, flattened: 140 x 38 x 22 mm body with a cap; 40 g.
    add("hydrocortisone", "Hydrocortisone Cream",
        [_box(0.06, 0.019, 0.011), _cyl(0.009, 0.01, pos=(0.07, 0.0, 0.0))], 0.04,
        (0.95, 0.95, 0.95, 1.0), "200000000202", (-0.01, 0.0, 0.011 + _EPS), up, side_x,
        bar_height_mm=10.0)
    # Glue stick, 29 mm across, 110 mm long, 40 g; label along the axis.
    add("glue", "Glue", [_cyl(0.0145, 0.055)], 0.04, (0.9, 0.8, 0.1, 1.0), "200000000303",
        (0.0145 + _EPS, 0.0, 0.0), side_x, ax_z, module_mm=0.30, bar_height_mm=8.0)
    # Cotton rounds bag, 62 x 62 x 100 mm (rigid here; a soft bag in the paper), 50 g.
    add("cotton_rounds", "Cotton Rounds", [_box(0.031, 0.031, 0.05)], 0.05,
        (0.95, 0.9, 0.95, 1.0), "200000000404", (0.031 + _EPS, 0.0, 0.0), side_x, ax_z)
    # Deodorant stick, 60 x 40 x 140 mm, 90 g; label on the back.
    add("deodorant", "Deodorant", [_box(0.03, 0.02, 0.07)], 0.09, (0.2, 0.4, 0.8, 1.0),
        "200000000505", (0.0, -0.02 - _EPS, -0.02), (0, -1, 0), ax_z)
    # Soap bar box, 90 x 56 x 32 mm, 110 g.
    add("soap", "Soap Bar", [_box(0.045, 0.028, 0.016)], 0.11, (0.3, 0.7, 0.9, 1.0),
        "200000000606", (0.0, 0.0, -0.016 - _EPS), (0, 0, -1), side_x)
    # Duct-tape roll, 96 mm across on the standard 3-inch (76 mm) core, 45 mm wide, 100 g;
    # label on the outer wrap (the centre of one of the 12 flat outer faces), across the
    # width. Before: a 40 mm core, label on the flat side; the planner found no grasp on the
    # roll lying flat (its 96 mm exceed the 90 mm opening, and no pad fits the 40 mm hole),
    # 0 of 16 candidates valid on dev seeds 7 and 11; with the 76 mm core a pad goes into
    # the hole: the top candidate lifted the roll in 6 of 6 dev scenes (3 poses x seeds 7, 11).
    face = 0.048 * math.cos(math.pi / 12)  # the outer faces' distance from the axis
    normal = (math.cos(math.pi / 12), math.sin(math.pi / 12), 0.0)
    add("duct_tape", "Duct Tape", _ring(0.048, 0.038, 0.0225), 0.10, (0.6, 0.6, 0.65, 1.0),
        "200000000707", tuple((face + _EPS) * n for n in normal), normal, ax_z,
        bar_height_mm=7.0)
    # Apricot-scrub bottle, 70 x 45 x 150 mm with a 30 mm cap, 200 g; label on the back.
    add("apricot_scrub", "Apricot Scrub",
        [_box(0.035, 0.0225, 0.065), _cyl(0.015, 0.012, pos=(0.0, 0.0, 0.077))], 0.2,
        (0.95, 0.6, 0.3, 1.0), "200000000808", (0.0, 0.0225 + _EPS, -0.01), (0, 1, 0), ax_z)
    # Soda bottle (20 oz), 66 mm across, 200 mm body + neck, 350 g.
    add("soda_bottle", "Soda Bottle",
        [_cyl(0.033, 0.08), _cyl(0.014, 0.025, pos=(0.0, 0.0, 0.105))], 0.35,
        (0.2, 0.6, 0.3, 1.0), "200000000909", (0.033 + _EPS, 0.0, -0.02), side_x, ax_z,
        bar_height_mm=14.0)
    # Tums roll, 27 mm across, 90 mm long, 45 g.
    add("tums", "Tums", [_cyl(0.0135, 0.045)], 0.045, (0.9, 0.3, 0.5, 1.0), "200000001009",
        (0.0135 + _EPS, 0.0, 0.0), side_x, ax_z, module_mm=0.30, bar_height_mm=8.0)
    return tuple(rows)


ITEMS: tuple[Item, ...] = _items()
ITEM_NAMES: tuple[str, ...] = tuple(item.name for item in ITEMS)
PAPER_NAMES: dict[str, str] = {item.name: item.paper_name for item in ITEMS}


def get_item(name: str) -> Item:
    """The item called ``name`` (one of :data:`ITEM_NAMES`)."""
    for item in ITEMS:
        if item.name == name:
            return item
    raise ValueError(f"unknown item {name!r}; known: {', '.join(ITEM_NAMES)}")
