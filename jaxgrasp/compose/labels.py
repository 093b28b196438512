"""Seed 003's training examples and their two label sources (section 6.1, Table 4).

Two label sources, reported separately (:mod:`jaxgrasp.compose.networks`): the expert rubric
(:func:`rubric_labels`, the default: the paper's procedure, a human expert's judgement
written down in :mod:`jaxgrasp.planners.industrial.rubric`) and the physics oracle
(:func:`simulate_labels`, below), whose networks also see the absolute size and mass
(:func:`physics_inputs`), since its labels depend on them.

Moved here from ``jaxgrasp.planners.industrial`` (issue 12): the examples carry the
simulator's primitives and are labelled by rolling grasps out in ``jaxgrasp.sim``, and a
planner package never imports the simulator or the scene generator; compose/ joins them.
The case-study mesh lives here too.

Example families as in section 6.1, each a factorial design around a representative object:

* hollow cylinders (128 two-jaw examples in the paper): outer diameter D (20, 40 mm), inner
  diameter d (0.5 D, 0.75 D), height h (20, 80 mm), axis (vertical, horizontal), centre of
  gravity (centred, shifted 0.5 D along the axis), assembly axis (centred, shifted 0.5 D),
  regularity (none, protrusions covering 0.1 A of the outer surface): 2^7 = 128 objects;
* boxes (228): sizes x (30, 60, 90 mm), y (20, 50 mm), z (20, 60 mm), centre of gravity
  and assembly axis shifts (0, 0.5 x), protrusions on the side faces, roughness (finished,
  roughed): 192 objects;
* prisms (48): hexagonal prisms, across-flats (20, 40 mm), length (20, 60 mm), axis
  (vertical, horizontal), centre of gravity shift (0, 0.25 length): 16 objects.

Our three added families (no counts in the paper): bored blocks and flatted shafts (flat +
bore, curved pairs, holed faces), and stepped blocks (:func:`stepped_block_object`, issue 14's
second pass): a block with a boss, L or T profile, sizes x (40, 80 mm), y (20, 50 mm),
heights (10 + 30, 30 + 10 mm), boss length (0.3, 0.6, 0.85 x; 0.85 since session 7,
``STEPPED_BOSSES``), centre of gravity (centroid, shifted 0.25 x), assembly point (base,
boss): 192 objects, 96 two-jaw examples. Why: section
6.1 says the families must be chosen "in function of the range of situations to be
covered" and section 7 that examples must be "equally distributed" within the domain, and
the parts the method is for (section 5, Fig. 8) have several candidate faces per class.
Without them every magnetic and vacuum example was a part's single top face: p2 = 1 in all
200 magnetic examples, p7 and p9 in two clusters (0.09-0.3 and 1.0). With them (320
magnetic examples, the cap ``max_per_class`` raised from 200 to 320 so the old families
keep their share): p2 from 0.33 to 1 (60 of 320 below 0.8), p7 spread over all five fifths of
[0, 1] (131/55/12/6/116), two-jaw p2 54 distinct values instead of 27. p8 and p10 stay 1
for magnetic and vacuum (every up-facing face is horizontal in all families).

Every object gives its potential grasps (rules) and parameters (features); the two-jaw
examples are subsampled (deterministic seed) to the paper's counts per family, the other
classes keep all of theirs (up to ``max_per_class``).

Labels:

* (a) a CSV file written by a user (:func:`load_labels_csv`: columns ``example_id``,
  ``gripper``, ``label`` with one of the five judgements or an intermediate one);
* (b) the expert rubric (:func:`rubric_labels`; the default of ``train_networks``);
* (c) the physics oracle, measured rather than judged (:func:`simulate_labels`): every
  example's grasp is rolled out ``num_perturbations`` times in ``jaxgrasp.sim.evaluate``
  (MuJoCo C) with the grasp pose perturbed (the first copy unperturbed; lateral position
  noise ``position_noise`` m orthogonal to the approach, rotation noise
  ``rotation_noise_deg`` about a random axis, or about the approach axis for vacuum and
  magnetic grippers whose compliant mounts absorb tilt); the success rate is binned:
  ``>= 0.9`` optimum, ``>= 0.75`` good, ``>= 0.5`` quite good, ``>= 0.25`` acceptable, else
  bad (``BINS``). Two-jaw grasps use the parallel-jaw model (internal ones, where the jaws
  open inside a hole, the expandable model, the only outward-pushing hand of the simulator),
  three-jaw the Barrett-like hand, vacuum and magnetic the simulator's holding test.

  The simulated parts have uniform density (``ObjectSpec`` spreads mass by volume), so a
  shifted centre of gravity is emulated by grasping the part that far from its centre of
  mass (the grasp centre moves by minus the shift, orthogonally to the closing axis, clamped
  to the part); the assembly axis has no physical effect, so the measured expert is
  indifferent to p9 and p10 (a human expert is not).

Labels are cached in a CSV under ``out/industrial/`` (atomic write with a format version in
the header comment) so the case study does not recompute them.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import math
import zlib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from shapely.geometry import Polygon

import jaxgrasp.sim as sim
from jaxgrasp.geometry import grasp_frame, matrix_to_quat
from jaxgrasp.grippers import (
    barrett_hand,
    expandable_gripper,
    magnetic_plate,
    pr2_gripper,
    vacuum_cup,
)
from jaxgrasp.io import atomic_write_text
from jaxgrasp.planners.industrial.features import parameters_of
from jaxgrasp.planners.industrial.rbf import JUDGEMENTS, judgement_level
from jaxgrasp.planners.industrial.rubric import rubric_levels
from jaxgrasp.planners.industrial.rules import GRIPPER_CLASSES, PotentialGrasp, potential_grasps
from jaxgrasp.planners.industrial.surfaces import ObjectDescription, Regularity, Surface
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.scene.valve_housing import extrude_layers, valve_housing_mesh
from jaxgrasp.types import Grasps

__all__ = [
    "BINS",
    "LABELS_FORMAT_VERSION",
    "LABEL_GRIPPERS",
    "EXTRA_COUNTS",
    "EXTRA_FAMILIES",
    "PAPER_COUNTS",
    "STEPPED_BOSSES",
    "bored_block_object",
    "flatted_shaft_object",
    "Example",
    "ExampleObject",
    "bin_success_rate",
    "box_object",
    "build_examples",
    "cached_labels",
    "example_objects",
    "extrude_layers",
    "hex_prism_object",
    "hollow_cylinder_object",
    "load_labels_csv",
    "physics_inputs",
    "rubric_labels",
    "sim_grasp_centre",
    "simulate_labels",
    "stepped_block_object",
    "valve_housing_mesh",
    "write_labels_csv",
]

LABELS_FORMAT_VERSION = 1
BINS = ((0.9, "optimum"), (0.75, "good"), (0.5, "quite_good"), (0.25, "acceptable"))
PAPER_COUNTS = {"hollow_cylinder": 128, "box": 228, "prism": 48}
_STEEL = 7800.0  # kg/m^3


@dataclasses.dataclass(frozen=True)
class ExampleObject:
    """One object of a family: its surface description and its primitives for the simulator.

    Attributes:
      name: unique name (family and factor levels).
      family: ``hollow_cylinder``, ``box`` or ``prism``.
      description: surfaces and context (centre of gravity possibly shifted).
      geoms: ``jaxgrasp.scene.spec.GeomSpec`` primitives in the object frame (bench z = 0).
      mass: kg.
      cog_shift: the centre-of-gravity shift (3,) emulated in the simulator.
    """

    name: str
    family: str
    description: ObjectDescription
    geoms: tuple
    mass: float
    cog_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Example:
    """One grasp evaluation example.

    Attributes:
      example_id: unique id (``object/gripper/surfaces``).
      object_name: the ExampleObject's name.
      family: its family.
      gripper: gripper class.
      grasp: the potential grasp.
      parameters: p1..p12 (tuple of 12 floats).
    """

    example_id: str
    object_name: str
    family: str
    gripper: str
    grasp: PotentialGrasp
    parameters: tuple[float, ...]


# ------------------------------------------------------------------- analytic descriptions

def _rotation_to(axis: str) -> np.ndarray:
    """Object-from-local rotation: local z along world z (vertical) or world x (horizontal)."""
    if axis == "vertical":
        return np.eye(3)
    return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


def _matrix_quat(r: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix."""
    w = math.sqrt(max(1.0 + r[0, 0] + r[1, 1] + r[2, 2], 1e-12)) / 2
    return (w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
            (r[1, 0] - r[0, 1]) / (4 * w))


def _flat(sid, pts, normal, **kw) -> Surface:
    pts = np.asarray(pts, float)
    holes = kw.pop("holes", ())
    e1 = pts[1] - pts[0]
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    to2 = lambda p: [(float((q - pts[0]) @ e1), float((q - pts[0]) @ e2)) for q in p]
    poly = Polygon(to2(pts), [to2(np.asarray(h)) for h in holes])
    c = np.asarray(poly.centroid.coords[0])
    centroid = pts[0] + c[0] * e1 + c[1] * e2
    return Surface(id=sid, kind="flat", area=float(poly.area), centroid=tuple(centroid),
                   normal=tuple(normal), boundary=tuple(map(tuple, pts)),
                   holes=tuple(tuple(map(tuple, np.asarray(h))) for h in holes), **kw)


def _prism_surfaces(section: np.ndarray, length: float, rot: np.ndarray, offset: np.ndarray,
                    common: dict, protrusions: Regularity | None) -> list[Surface]:
    """Side faces and end caps of a right prism (convex CCW section, extruded along local z)."""
    out = []
    n = len(section)
    to_obj = lambda p: rot @ p + offset
    for i in range(n):
        a, b = section[i], section[(i + 1) % n]
        edge = b - a
        normal_local = np.array([edge[1], -edge[0], 0.0]) / np.linalg.norm(edge)
        pts = [to_obj(np.array([*a, 0.0])), to_obj(np.array([*b, 0.0])),
               to_obj(np.array([*b, length])), to_obj(np.array([*a, length]))]
        reg = protrusions if protrusions is not None else Regularity()
        out.append(_flat(len(out) + 1, pts, rot @ normal_local, regularity=reg, **common))
    bottom = [to_obj(np.array([*p, 0.0])) for p in section[::-1]]
    top = [to_obj(np.array([*p, length])) for p in section]
    out.append(_flat(len(out) + 1, top, rot @ np.array([0, 0, 1.0]), **common))
    out.append(_flat(len(out) + 1, bottom, rot @ np.array([0, 0, -1.0]), **common))
    return out


def _mark_bench(surfaces: list[Surface], gravity: np.ndarray) -> list[Surface]:
    """Flat surfaces facing down at z = 0 rest on the workbench (not accessible)."""
    out = []
    for s in surfaces:
        if s.kind == "flat" and np.dot(s.normal, gravity) > 0.99 and abs(s.centroid[2]) < 1e-6:
            s = dataclasses.replace(s, accessible=False)
        out.append(s)
    return out


def box_object(sx, sy, sz, *, cog_shift=0.0, assembly_shift=0.0, protrusions=False,
               roughness=0.6, name="box") -> ExampleObject:
    """A box of sizes (sx, sy, sz) m on the bench; shifts are fractions of sx along x."""
    section = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2],
                        [-sx / 2, sy / 2]])
    common = dict(roughness=roughness, ferromagnetic=True)
    reg = Regularity("protrusions", 0.1, 2, "intermediate") if protrusions else None
    surfaces = _prism_surfaces(section, sz, np.eye(3), np.zeros(3), common, None)
    if reg is not None:  # protrusions on the two largest side faces (+-y)
        surfaces = [dataclasses.replace(s, regularity=reg) if abs(s.normal[1]) > 0.9 else s
                    for s in surfaces]
    g = np.array([0.0, 0.0, -1.0])
    cog = np.array([cog_shift * sx, 0.0, sz / 2])
    desc = ObjectDescription(name, tuple(_mark_bench(surfaces, g)), centre_of_gravity=cog,
                             assembly_point=(assembly_shift * sx, 0.0, sz / 2),
                             mass=_STEEL * sx * sy * sz)
    geoms = [GeomSpec("box", (sx / 2, sy / 2, sz / 2), (0.0, 0.0, sz / 2))]
    if protrusions:
        for sign in (-1, 1):
            for xs in (-0.25, 0.25):
                geoms.append(GeomSpec("box", (0.1 * sx / 2, 0.001, 0.1 * sz / 2 + 0.002),
                                      (xs * sx, sign * (sy / 2 + 0.001), sz / 2)))
    return ExampleObject(name, "box", desc, tuple(geoms), desc.mass,
                         (cog_shift * sx, 0.0, 0.0))


def hex_prism_object(flats, length, *, axis="vertical", cog_shift=0.0, name="hex"
                     ) -> ExampleObject:
    """A hexagonal prism (across-flats size, length) lying or standing on the bench."""
    r = flats / math.sqrt(3)  # circumradius from the across-flats size
    # Vertical: a flat face down is impossible (hexagon cap down); horizontal: a side down.
    angles = np.radians(np.arange(0, 360, 60) + (0 if axis == "vertical" else 30))
    section = np.stack([r * np.cos(angles), r * np.sin(angles)], -1)
    rot = _rotation_to(axis)
    common = dict(roughness=0.6, ferromagnetic=True)
    if axis == "vertical":
        offset = np.zeros(3)
    else:
        offset = np.array([length / 2, 0.0, flats / 2])  # local z along -x after rotation
    surfaces = _prism_surfaces(section, length, rot, offset, common, None)
    verts = np.array([rot @ np.array([*p, z]) + offset for z in (0.0, length) for p in section])
    shift = cog_shift * length * (rot @ np.array([0.0, 0.0, 1.0]))
    centre = verts.mean(0)
    g = np.array([0.0, 0.0, -1.0])
    desc = ObjectDescription(name, tuple(_mark_bench(surfaces, g)),
                             centre_of_gravity=tuple(centre + shift), assembly_point=centre,
                             mass=_STEEL * 1.5 * math.sqrt(3) * r * r * length)
    geoms = (GeomSpec("mesh", vertices=tuple(map(tuple, verts))),)
    return ExampleObject(name, "prism", desc, geoms, desc.mass, tuple(shift))


def hollow_cylinder_object(D, d, h, *, axis="vertical", cog_shift=0.0, assembly_shift=0.0,
                           protrusions=False, name="hollow_cylinder", segments: int = 24
                           ) -> ExampleObject:
    """A hollow cylinder (outer D, inner d, height h) standing or lying on the bench."""
    R, r = D / 2, d / 2
    rot = _rotation_to(axis)
    ax = rot @ np.array([0.0, 0.0, 1.0])
    base = np.zeros(3) if axis == "vertical" else np.array([h / 2, 0.0, R])
    centre = base + 0.5 * h * ax
    common = dict(roughness=0.6, ferromagnetic=True)
    reg = Regularity("protrusions", 0.1, 2, "intermediate") if protrusions else Regularity()
    outer = Surface(id=1, kind="cylindrical", area=2 * math.pi * R * h, centroid=tuple(centre),
                    axis=tuple(ax), centre=tuple(centre), radius=R, convex=True, length=h,
                    regularity=reg, **common)
    bore = Surface(id=2, kind="cylindrical", area=2 * math.pi * r * h, centroid=tuple(centre),
                   axis=tuple(ax), centre=tuple(centre), radius=r, convex=False, length=h,
                   **common)
    circle = lambda rad, z, rev: [rot @ np.array([rad * math.cos(a), rad * math.sin(a), z])
                                  + base for a in np.linspace(0, 2 * math.pi, 33)[:-1][::rev]]
    area_ratio = (r / R) ** 2
    hole_reg = Regularity("holes", area_ratio, 1, "centred")
    top = _flat(3, circle(R, h, 1), ax, holes=(circle(r, h, -1),), regularity=hole_reg,
                **common)
    bottom = _flat(4, circle(R, 0.0, -1), -ax, holes=(circle(r, 0.0, 1),),
                   regularity=hole_reg, **common)
    g = np.array([0.0, 0.0, -1.0])
    surfaces = _mark_bench([outer, bore, top, bottom], g)
    shift = cog_shift * D * ax
    desc = ObjectDescription(name, tuple(surfaces), centre_of_gravity=tuple(centre + shift),
                             assembly_point=tuple(centre + assembly_shift * D * np.cross(ax, (
                                 0, 1, 0) if axis == "vertical" else (0, 0, 1))),
                             assembly_direction=(0.0, 0.0, -1.0),
                             mass=_STEEL * math.pi * (R * R - r * r) * h)
    geoms = []
    step = 2 * math.pi / segments
    for i in range(segments):
        a0, a1 = i * step, (i + 1) * step
        pts = [rot @ np.array([rad * math.cos(a), rad * math.sin(a), z]) + base
               for rad in (r, R / math.cos(step / 2)) for a in (a0, a1) for z in (0.0, h)]
        geoms.append(GeomSpec("mesh", vertices=tuple(map(tuple, pts))))
    if protrusions:
        e1 = rot @ np.array([0.0, 1.0, 0.0])
        for sign in (-1, 1):
            p = centre + sign * (R + 0.001) * e1
            geoms.append(GeomSpec("box", (0.001, 0.001, 0.1 * h / 2 + 0.002), tuple(p),
                                  _matrix_quat(rot)))
    return ExampleObject(name, "hollow_cylinder", desc, tuple(geoms), desc.mass, tuple(shift))


def _circle_ring(radius, z, n=16, reverse=False):
    """A horizontal circle as a polygon ring (counter-clockwise seen from +z)."""
    angles = np.linspace(0, 2 * math.pi, n + 1)[:-1]
    ring = [(radius * math.cos(a), radius * math.sin(a), z) for a in angles]
    return ring[::-1] if reverse else ring


def bored_block_object(sx, sy, sz, hole, *, cog_shift=0.0, assembly_shift=0.0,
                       name="bored_block") -> ExampleObject:
    """A block with a vertical through hole of diameter ``hole`` (surface description only).

    Our addition to the paper's families: its grasps combine a flat face with an internal
    cylinder (two-jaw), a flat face with a centred hole (magnetic, vacuum) and a bore
    (three-jaw, expandable), combinations the paper's boxes, prisms and hollow cylinders do
    not have. No simulator primitives (``geoms`` empty): the physics oracle skips it.
    """
    common = dict(roughness=0.6, ferromagnetic=True)
    section = np.array([[-sx / 2, -sy / 2], [sx / 2, -sy / 2], [sx / 2, sy / 2],
                        [-sx / 2, sy / 2]])
    sides = _prism_surfaces(section, sz, np.eye(3), np.zeros(3), common, None)[:4]
    ratio = math.pi * hole * hole / 4 / (sx * sy)
    hole_reg = Regularity("holes", ratio, 1, "centred")
    top = _flat(5, [(-sx / 2, -sy / 2, sz), (sx / 2, -sy / 2, sz), (sx / 2, sy / 2, sz),
                    (-sx / 2, sy / 2, sz)], (0.0, 0.0, 1.0),
                holes=(_circle_ring(hole / 2, sz, reverse=True),), regularity=hole_reg,
                **common)
    bottom = _flat(6, [(-sx / 2, sy / 2, 0.0), (sx / 2, sy / 2, 0.0), (sx / 2, -sy / 2, 0.0),
                       (-sx / 2, -sy / 2, 0.0)], (0.0, 0.0, -1.0),
                   holes=(_circle_ring(hole / 2, 0.0),), regularity=hole_reg, **common)
    centre = (0.0, 0.0, sz / 2)
    bore = Surface(id=7, kind="cylindrical", area=math.pi * hole * sz, centroid=centre,
                   axis=(0.0, 0.0, 1.0), centre=centre, radius=hole / 2, convex=False,
                   length=sz, **common)
    g = np.array([0.0, 0.0, -1.0])
    mass = _STEEL * (sx * sy - math.pi * hole * hole / 4) * sz
    desc = ObjectDescription(name, tuple(_mark_bench([*sides, top, bottom, bore], g)),
                             centre_of_gravity=(cog_shift * sx, 0.0, sz / 2),
                             assembly_point=(assembly_shift * sx, 0.0, sz / 2), mass=mass)
    return ExampleObject(name, "bored_block", desc, (), mass, (cog_shift * sx, 0.0, 0.0))


def flatted_shaft_object(D, width, h, *, cog_shift=0.0, assembly_shift=0.0,
                         name="flatted_shaft") -> ExampleObject:
    """A vertical round shaft of diameter D with two parallel flats ``width`` apart.

    Our addition to the paper's families: its two convex curved surfaces (the remaining
    arcs) give curved-curved two-jaw grasps and single curved magnetic/vacuum candidates,
    which no family of the paper has (they have no curved surface). Surface description
    only (``geoms`` empty): the physics oracle skips it.
    """
    R = D / 2
    half = math.acos(width / D)  # half angle of each flat's chord seen from the axis
    common = dict(roughness=0.6, ferromagnetic=True)
    y = width / 2
    x = R * math.sin(half)
    flats = [
        _flat(1, [(-x, y, 0.0), (x, y, 0.0), (x, y, h), (-x, y, h)][::-1], (0.0, 1.0, 0.0),
              **common),
        _flat(2, [(-x, -y, 0.0), (x, -y, 0.0), (x, -y, h), (-x, -y, h)], (0.0, -1.0, 0.0),
              **common),
    ]
    arc = math.pi - 2 * half
    centre = (0.0, 0.0, h / 2)
    curved = [Surface(id=3 + k, kind="curved", area=R * arc * h,
                      centroid=(sign * R, 0.0, h / 2), normal=(sign, 0.0, 0.0),
                      axis=(0.0, 0.0, 1.0), centre=centre, radius=R, convex=True, length=h,
                      arc_angle=arc, **common) for k, sign in enumerate((1.0, -1.0))]
    ring = []
    for a0, a1 in ((-0.5 * arc, 0.5 * arc), (math.pi - 0.5 * arc, math.pi + 0.5 * arc)):
        ring += [(R * math.cos(a), R * math.sin(a)) for a in np.linspace(a0, a1, 6)]
    top = _flat(5, [(px, py, h) for px, py in ring], (0.0, 0.0, 1.0), **common)
    bottom = _flat(6, [(px, py, 0.0) for px, py in ring[::-1]], (0.0, 0.0, -1.0), **common)
    g = np.array([0.0, 0.0, -1.0])
    mass = _STEEL * float(top.area) * h
    desc = ObjectDescription(name, tuple(_mark_bench([*flats, *curved, top, bottom], g)),
                             centre_of_gravity=(cog_shift * D, 0.0, h / 2),
                             assembly_point=(assembly_shift * D, 0.0, h / 2), mass=mass)
    return ExampleObject(name, "flatted_shaft", desc, (), mass, (cog_shift * D, 0.0, 0.0))


def stepped_block_object(sx, sy, h1, h2, boss, *, profile="L", cog_shift=0.0,
                         assembly="base", name="stepped_block") -> ExampleObject:
    """A block of height h1 with a boss of height h2 on top (an L or a T profile in x-z).

    Our addition to the paper's families (issue 14, second pass). Section 6.1 builds the
    examples from "very simple objects" varied "within a predetermined range", chosen "in
    function of the range of situations to be covered", and section 7 asks for examples
    "equally distributed" within the domain. In the paper's three families and our two
    others every magnetic or vacuum candidate is a part's single top face, so p2 (area
    relative to the largest candidate) is always 1, p8 = p10 = 1 and p7, p9 take two
    values; a real part (one "proposed to the system", section 5) has several up-facing
    faces of different sizes, off the gravity and assembly axes. The stepped block is the
    simplest object with that: two (L) or three (T) top faces of unequal areas at two
    heights, the lower ones off-axis, and two-jaw pairs across the base, across the boss and
    between the boss's riser and the far side (several opposed pairs of unequal areas).

    Args:
      sx, sy: base length (x) and width (y), m; h1 base height, h2 boss height.
      boss: boss length as a fraction of sx (the boss spans the whole width y).
      profile: ``"L"`` (boss flush with the +x end) or ``"T"`` (boss centred).
      cog_shift: centre-of-gravity shift along x, fraction of sx, from the true centroid.
      assembly: ``"base"`` (assembly point on the base's centre) or ``"boss"`` (on the boss's
        axis, as a peg inserted by its boss).
    Returns:
      The object; its simulator primitives are the two boxes.
    Raises:
      ValueError: an unknown ``profile`` or ``assembly``.
    """
    if profile not in ("L", "T"):
        raise ValueError(f"profile: 'L' or 'T', got {profile!r}")
    if assembly not in ("base", "boss"):
        raise ValueError(f"assembly: 'base' or 'boss', got {assembly!r}")
    bx = boss * sx
    x0, x1 = (sx / 2 - bx, sx / 2) if profile == "L" else (-bx / 2, bx / 2)
    top = h1 + h2
    if profile == "L":
        section = [(-sx / 2, 0.0), (sx / 2, 0.0), (sx / 2, top), (x0, top), (x0, h1),
                   (-sx / 2, h1)]
    else:
        section = [(-sx / 2, 0.0), (sx / 2, 0.0), (sx / 2, h1), (x1, h1), (x1, top),
                   (x0, top), (x0, h1), (-sx / 2, h1)]
    section = np.asarray(section)
    # Local (a, b, c) -> world (a, -c, b): the x-z section extruded along -y, centred on y.
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    common = dict(roughness=0.6, ferromagnetic=True)
    surfaces = _prism_surfaces(section, sy, rot, np.array([0.0, sy / 2, 0.0]), common, None)
    poly = Polygon(section)
    cx, cz = poly.centroid.coords[0]
    shift = (cog_shift * sx, 0.0, 0.0)
    asm = (0.0, 0.0, h1 / 2) if assembly == "base" else (0.5 * (x0 + x1), 0.0, top / 2)
    g = np.array([0.0, 0.0, -1.0])
    mass = _STEEL * float(poly.area) * sy
    desc = ObjectDescription(name, tuple(_mark_bench(surfaces, g)),
                             centre_of_gravity=(cx + shift[0], 0.0, cz), assembly_point=asm,
                             mass=mass)
    geoms = (GeomSpec("box", (sx / 2, sy / 2, h1 / 2), (0.0, 0.0, h1 / 2)),
             GeomSpec("box", (bx / 2, sy / 2, h2 / 2), (0.5 * (x0 + x1), 0.0, h1 + h2 / 2)))
    return ExampleObject(name, "stepped_block", desc, geoms, mass, shift)


EXTRA_FAMILIES = ("bored_block", "flatted_shaft", "stepped_block")
EXTRA_COUNTS = {"bored_block": 64, "flatted_shaft": 32, "stepped_block": 96}
# Boss length of the stepped blocks, fraction of the base length. 0.85 (session 7) gives
# lower faces of 0.075 (T) and 0.15 (L) of the length: p2 down to 0.09, where 0.3 and 0.6
# alone left p2 < 0.33 empty (p2 is defined on (0, 1]; section 6.1: families chosen "in
# function of the range of situations to be covered", section 7: examples "equally
# distributed"). Validated on parts of no family (experiments/seed003_heldout_parts.py).
STEPPED_BOSSES = (0.3, 0.6, 0.85)


def example_objects(*, families: tuple[str, ...] = ("hollow_cylinder", "box", "prism",
                                                 *EXTRA_FAMILIES),
                    stepped_bosses: tuple[float, ...] = STEPPED_BOSSES
                    ) -> list[ExampleObject]:
    """The objects of the section 6.1 families (factorial designs, see the module docstring).

    ``stepped_bosses``: the stepped blocks' boss lengths (fractions of the base length, in
    (0, 1)); :data:`STEPPED_BOSSES` by default.
    """
    if not stepped_bosses or not all(0.0 < float(b) < 1.0 for b in stepped_bosses):
        raise ValueError(f"stepped_bosses: fractions in (0, 1), got {stepped_bosses!r}")
    out: list[ExampleObject] = []
    if "hollow_cylinder" in families:
        for D, dr, h, axis, cog, asm, prot in itertools.product(
                (0.02, 0.04), (0.5, 0.75), (0.02, 0.08), ("vertical", "horizontal"),
                (0.0, 0.5), (0.0, 0.5), (False, True)):
            name = f"hcyl_D{D * 1e3:.0f}_d{dr * D * 1e3:.0f}_h{h * 1e3:.0f}_{axis[0]}_g{cog}" \
                   f"_a{asm}_p{int(prot)}"
            out.append(hollow_cylinder_object(D, dr * D, h, axis=axis, cog_shift=cog,
                                               assembly_shift=asm, protrusions=prot, name=name))
    if "box" in families:
        for sx, sy, sz, cog, asm, prot, rough in itertools.product(
                (0.03, 0.06, 0.09), (0.02, 0.05), (0.02, 0.06), (0.0, 0.5), (0.0, 0.5),
                (False, True), (0.8, 0.4)):
            name = f"box_{sx * 1e3:.0f}x{sy * 1e3:.0f}x{sz * 1e3:.0f}_g{cog}_a{asm}" \
                   f"_p{int(prot)}_r{rough}"
            out.append(box_object(sx, sy, sz, cog_shift=cog, assembly_shift=asm,
                                   protrusions=prot, roughness=rough, name=name))
    if "prism" in families:
        for flats, length, axis, cog in itertools.product(
                (0.02, 0.04), (0.02, 0.06), ("vertical", "horizontal"), (0.0, 0.25)):
            for variant in ("a", "b"):  # two assembly contexts: centred and shifted
                name = f"hex_{flats * 1e3:.0f}_{length * 1e3:.0f}_{axis[0]}_g{cog}_{variant}"
                obj = hex_prism_object(flats, length, axis=axis, cog_shift=cog, name=name)
                if variant == "b":
                    d = obj.description
                    shifted = np.add(d.assembly_point, (0.5 * flats, 0.0, 0.0))
                    obj = dataclasses.replace(obj, description=dataclasses.replace(
                        d, assembly_point=tuple(shifted)))
                out.append(obj)
    if "bored_block" in families:
        for sx, sz, hole, cog, asm in itertools.product(
                (0.04, 0.08), (0.02, 0.05), (0.3, 0.6), (0.0, 0.5), (0.0, 0.5)):
            for sy in (0.03, 0.06):
                d = hole * min(sx, sy)
                name = f"bblock_{sx * 1e3:.0f}x{sy * 1e3:.0f}x{sz * 1e3:.0f}_h{d * 1e3:.0f}" \
                       f"_g{cog}_a{asm}"
                out.append(bored_block_object(sx, sy, sz, d, cog_shift=cog,
                                              assembly_shift=asm, name=name))
    if "flatted_shaft" in families:
        for D, wr, h, cog, asm in itertools.product((0.02, 0.04), (0.6, 0.85), (0.02, 0.06),
                                                     (0.0, 0.5), (0.0, 0.5)):
            name = f"fshaft_D{D * 1e3:.0f}_w{wr}_h{h * 1e3:.0f}_g{cog}_a{asm}"
            out.append(flatted_shaft_object(D, wr * D, h, cog_shift=cog, assembly_shift=asm,
                                            name=name))
    if "stepped_block" in families:
        for sx, sy, boss, profile, cog, asm in itertools.product(
                (0.04, 0.08), (0.02, 0.05), tuple(stepped_bosses), ("L", "T"), (0.0, 0.25),
                ("base", "boss")):
            for h1, h2 in ((0.01, 0.03), (0.03, 0.01)):
                name = f"step_{profile}_{sx * 1e3:.0f}x{sy * 1e3:.0f}_h{h1 * 1e3:.0f}-" \
                       f"{h2 * 1e3:.0f}_b{boss}_g{cog}_a{asm}"
                out.append(stepped_block_object(sx, sy, h1, h2, boss, profile=profile,
                                                cog_shift=cog, assembly=asm, name=name))
    return out


def build_examples(objects: list[ExampleObject], *, seed: int = 0,
                   counts: dict[str, int] | None = None,
                   max_per_class: int = 320) -> list[Example]:
    """Every object's potential grasps as examples; two-jaw subsampled to the paper's counts.

    Args:
      objects: from :func:`example_objects`.
      seed: subsampling seed (``np.random.default_rng``).
      counts: two-jaw examples per family (default ``PAPER_COUNTS``).
      max_per_class: cap for the other classes (random subsample, same seed).
    Returns:
      The examples, sorted by id.
    """
    counts = {**PAPER_COUNTS, **EXTRA_COUNTS} if counts is None else counts
    rng = np.random.default_rng(seed)
    by_key: dict[tuple[str, str], list[Example]] = {}
    for obj in objects:
        grasps = potential_grasps(obj.description)
        params = parameters_of(obj.description, grasps)
        for g, p in zip(grasps, params):
            ex = Example(f"{obj.name}/{g.gripper}/{g.label}", obj.name, obj.family, g.gripper,
                         g, tuple(float(v) for v in p))
            by_key.setdefault((g.gripper, obj.family), []).append(ex)
    out: list[Example] = []
    for gripper in GRIPPER_CLASSES:
        pool = []
        for (gr, family), exs in sorted(by_key.items()):
            if gr != gripper:
                continue
            if gripper == "two_jaw" and family in counts and len(exs) > counts[family]:
                exs = [exs[i] for i in sorted(rng.choice(len(exs), counts[family],
                                                         replace=False))]
            pool.extend(exs)
        if gripper != "two_jaw" and len(pool) > max_per_class:
            pool = [pool[i] for i in sorted(rng.choice(len(pool), max_per_class, replace=False))]
        out.extend(pool)
    return sorted(out, key=lambda e: e.example_id)


# -------------------------------------------------------------------------------- labels

def rubric_labels(examples: list[Example]) -> dict[tuple[str, str], int]:
    """The expert rubric's level of every example (deterministic; no simulation).

    Returns:
      ``{(example_id, gripper): level 0..8}``.
    """
    if not examples:
        return {}
    levels = rubric_levels(np.array([e.parameters for e in examples], np.float64),
                           [e.gripper for e in examples])
    return {(e.example_id, e.gripper): int(v) for e, v in zip(examples, levels)}


# Scales of the absolute inputs of the physics networks (about 1 at the families' largest).
PHYSICS_SCALES = {"sqrt_area": 0.1, "width": 0.1, "mass": 2.0}
PHYSICS_INPUT_NAMES = ("sqrt_area", "width", "mass")


def physics_inputs(example: Example, obj: ExampleObject) -> tuple[float, ...]:
    """p1..p12 and the absolute inputs the physics labels depend on (15 floats).

    sqrt(A) / 0.1 m (the available area's size), u / 0.1 m (the distance G1 G2: the jaw
    opening; 0 for single-surface grasps) and mass / 2 kg: the per-object normalised p's
    hide all three, and a grasp that holds a 20 mm part may drop a 90 mm one.
    """
    g = example.grasp
    return tuple(example.parameters) + (
        math.sqrt(max(g.area, 0.0)) / PHYSICS_SCALES["sqrt_area"],
        g.width / PHYSICS_SCALES["width"], float(obj.mass) / PHYSICS_SCALES["mass"])


def bin_success_rate(rate: float) -> str:
    """The five-class label of a success rate (``BINS``)."""
    if not np.isfinite(rate):
        raise ValueError(f"success rate must be finite, got {rate!r}")
    for threshold, label in BINS:
        if rate >= threshold:
            return label
    return "bad"


def load_labels_csv(path: str | Path) -> dict[tuple[str, str], int]:
    """Labels written by a user: a CSV with columns ``example_id, gripper, label``.

    ``label`` is one of ``LABELS`` (optimum, good, quite_good, acceptable, bad) or an
    intermediate judgement of ``JUDGEMENTS`` ("good-optimum"); lines starting with ``#`` are
    comments.

    Returns:
      ``{(example_id, gripper): level 0..8}``.
    Raises:
      FileNotFoundError: no such file.
      ValueError: missing columns, an unknown gripper or label, an empty id or a duplicate
        (the message names the file and the line).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"labels: no such file {str(path)!r}")
    lines = [ln for ln in path.read_text().splitlines() if not ln.lstrip().startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(lines)))
    required = ("example_id", "gripper", "label")
    if reader.fieldnames is None or any(c not in reader.fieldnames for c in required):
        raise ValueError(f"labels: {str(path)!r} must have the columns {list(required)}, got "
                         f"{reader.fieldnames}")
    out: dict[tuple[str, str], int] = {}
    for lineno, row in enumerate(reader, start=2):
        where = f"labels: {str(path)!r} line {lineno}"
        ex_id = (row["example_id"] or "").strip()
        gripper = (row["gripper"] or "").strip()
        label = (row["label"] or "").strip()
        if not ex_id:
            raise ValueError(f"{where}: empty example_id")
        if gripper not in GRIPPER_CLASSES:
            raise ValueError(f"{where}: unknown gripper {gripper!r}; known: {GRIPPER_CLASSES}")
        try:
            level = judgement_level(label)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from e
        if (ex_id, gripper) in out:
            raise ValueError(f"{where}: duplicate label for ({ex_id!r}, {gripper!r})")
        out[(ex_id, gripper)] = level
    if not out:
        raise ValueError(f"labels: {str(path)!r} holds no labels")
    return out


def write_labels_csv(path: str | Path, labels: dict[tuple[str, str], int], *,
                     extra: dict[tuple[str, str], float] | None = None) -> Path:
    """Writes labels atomically (with the format version in a comment line).

    Args:
      path: destination CSV.
      labels: ``{(example_id, gripper): level}``.
      extra: optional ``{(example_id, gripper): success rate}`` written as a fourth column.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    buf.write(f"# jaxgrasp industrial labels, format_version={LABELS_FORMAT_VERSION}\n")
    writer = csv.writer(buf)
    writer.writerow(["example_id", "gripper", "label"] + (["success_rate"] if extra else []))
    for key in sorted(labels):
        row = [key[0], key[1], JUDGEMENTS[labels[key]]]
        if extra:
            row.append(f"{extra.get(key, float('nan')):.4f}")
        writer.writerow(row)
    return atomic_write_text(path, buf.getvalue())


def _sim_gripper(example: Example):
    """The simulator's gripper model for an example (``LABEL_GRIPPERS``)."""
    g = example.grasp
    if example.gripper == "two_jaw":
        return pr2_gripper() if g.external else expandable_gripper()
    if example.gripper == "vacuum":
        return vacuum_cup(**LABEL_GRIPPERS["vacuum"])
    if example.gripper == "magnetic":
        return magnetic_plate(**LABEL_GRIPPERS["magnetic"])
    return {"three_jaw": barrett_hand, "expandable": expandable_gripper}[example.gripper]()


# Industrial surface grippers for the labels: a 16 mm vacuum cup holding 20 N and a 16 mm
# magnetic pole holding 60 N (the foundation's defaults, 40 and 60 mm, overhang most of the
# small parts of the families).
LABEL_GRIPPERS = {
    "vacuum": dict(cup_radius=0.008, max_holding_force=20.0),
    "magnetic": dict(cup_radius=0.008, max_holding_force=60.0),
}


def _geom_points(geom) -> np.ndarray:
    """Points bounding one GeomSpec in the object frame (box corners, mesh vertices)."""
    if geom.kind == "mesh":
        return np.asarray(geom.vertices, float)
    size = np.asarray(geom.size, float)
    half = size if geom.kind == "box" else np.array([size[0], size[0], size[-1]])
    corners = np.array(list(itertools.product(*[(-h, h) for h in half])))
    w, x, y, z = geom.quat
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return corners @ rot.T + np.asarray(geom.pos)


def sim_grasp_centre(example: Example, obj: ExampleObject, *, gripper) -> np.ndarray:
    """Where the simulator grasps: the GCP moved so that the hand can reach it.

    The paper checks no collisions; the simulator does. Along the approach axis (which lies
    in the grasp plane, so the contacts stay on the same surfaces) the centre moves back
    until the palm, ``finger_depth - pad_height / 2`` behind it, clears the part; for a
    downward approach the pads stay above the table. A shifted centre of gravity (uniform
    density in the simulator) is emulated by moving the centre by minus the shift
    orthogonally to the closing axis.
    """
    g = example.grasp
    centre = g.centre.copy()
    approach = np.asarray(g.approach)
    pts = np.concatenate([_geom_points(geom) for geom in obj.geoms])
    shift = -np.asarray(obj.cog_shift)
    if example.gripper in ("two_jaw", "three_jaw"):
        q = np.asarray(g.closing)
        shift = shift - (shift @ q) * q
        shift = shift - (shift @ approach) * approach
    centre = np.clip(centre + shift, pts.min(0), pts.max(0))
    if gripper.is_surface_gripper:
        return centre
    behind = float(np.max((pts - centre) @ -approach))
    reach = gripper.finger_depth - gripper.pad_height / 2 - 0.003
    if behind > reach:
        centre = centre - (behind - reach) * approach
    if approach[2] < -0.5:  # approaching downwards: keep the pads above the table
        centre[2] = max(centre[2], gripper.pad_height / 2 + 0.002)
    return centre


def _perturbed_grasps(example: Example, obj: ExampleObject, gripper, rng: np.random.Generator,
                      num: int, position_noise: float, rotation_noise_deg: float):
    """N perturbed world-frame copies of an example's grasp (jaxgrasp.types.Grasps [N])."""
    g = example.grasp
    centre = sim_grasp_centre(example, obj, gripper=gripper)
    rot = np.asarray(grasp_frame(jnp.asarray(g.approach), jnp.asarray(g.closing)))
    positions, quats = [], []
    for i in range(num):
        dp = rng.normal(0.0, position_noise, 3) if i else np.zeros(3)
        dp = dp - (dp @ rot[:, 2]) * rot[:, 2]  # lateral: the approach absorbs depth errors
        axis = rng.normal(size=3)
        if gripper.is_surface_gripper:  # a cup or plate mount is compliant in tilt: yaw only
            axis = rot[:, 2].copy()
        axis /= np.linalg.norm(axis)
        angle = math.radians(rng.normal(0.0, rotation_noise_deg)) if i else 0.0
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        dr = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        positions.append(centre + dp)
        quats.append(np.asarray(matrix_to_quat(jnp.asarray(dr @ rot))))
    width = 0.0 if gripper.is_surface_gripper else g.width
    return Grasps(position=jnp.asarray(np.array(positions), jnp.float32),
                  quaternion=jnp.asarray(np.array(quats), jnp.float32),
                  width=jnp.full((num,), width, jnp.float32), score=jnp.zeros((num,)),
                  valid=jnp.ones((num,), bool))


def _example_rng(seed: int, example_id: str) -> np.random.Generator:
    """A generator per example: labels do not depend on order or on the worker count."""
    return np.random.default_rng([seed, zlib.crc32(example_id.encode())])


def _simulate_chunk(examples, objects, options) -> tuple[dict, dict]:
    """simulate_labels for one worker process (no progress callback)."""
    return simulate_labels(examples, objects, workers=1, **options)


def simulate_labels(examples: list[Example], objects: list[ExampleObject], *,
                    num_perturbations: int = 8, position_noise: float = 0.003,
                    rotation_noise_deg: float = 5.0, seed: int = 0, backend: str = "mujoco",
                    workers: int = 1, progress=None) -> tuple[dict[tuple[str, str], int],
                                                              dict[tuple[str, str], float]]:
    """The default expert: success rates under pose perturbations, binned (``BINS``).

    Args:
      examples: the examples to label.
      objects: their objects (looked up by name).
      num_perturbations: N rollouts per example (the first unperturbed).
      position_noise: standard deviation of the lateral position noise (m).
      rotation_noise_deg: standard deviation of the rotation noise (degrees).
      seed: perturbation seed (one ``np.random.default_rng([seed, crc32(id)])`` per example,
        so the labels do not depend on the order or on ``workers``).
      backend: ``jaxgrasp.sim.evaluate`` backend (``"mujoco"``: MuJoCo C on CPU).
      workers: processes to spread the examples over (spawned; 1 = this process).
      progress: optional callable ``(done, total)``.
    Returns:
      ``(levels, success_rates)``, both keyed by ``(example_id, gripper)``.
    """
    if workers > 1 and len(examples) > 1:
        import concurrent.futures
        import multiprocessing

        options = dict(num_perturbations=num_perturbations, position_noise=position_noise,
                       rotation_noise_deg=rotation_noise_deg, seed=seed, backend=backend)
        chunks = [examples[i::workers] for i in range(workers) if examples[i::workers]]
        names = {e.object_name for e in examples}
        objs = [o for o in objects if o.name in names]
        levels, rates, done = {}, {}, 0
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(len(chunks), mp_context=ctx) as pool:
            futures = [pool.submit(_simulate_chunk, c, objs, options) for c in chunks]
            for fut in concurrent.futures.as_completed(futures):
                lv, rt = fut.result()
                levels.update(lv)
                rates.update(rt)
                done += len(lv)
                if progress is not None:
                    progress(done, len(examples))
        return levels, rates
    by_name = {o.name: o for o in objects}
    levels, rates = {}, {}
    for i, ex in enumerate(examples):
        obj = by_name[ex.object_name]
        spec = ObjectSpec(name=obj.name, family=obj.family, geoms=obj.geoms,
                          mass=float(obj.mass), friction=0.8, ferromagnetic=bool(
                              obj.description.surfaces[0].ferromagnetic))
        scene = SceneSpec(objects=(PlacedObject(spec, (0.0, 0.0, 0.0)),))
        gripper = _sim_gripper(ex)
        grasps = _perturbed_grasps(ex, obj, gripper, _example_rng(seed, ex.example_id),
                                   num_perturbations, position_noise, rotation_noise_deg)
        outcomes = sim.evaluate(scene, grasps, gripper=gripper, backend=backend, target=0)
        rate = float(np.mean(np.asarray(outcomes.success_strict)))
        levels[(ex.example_id, ex.gripper)] = judgement_level(bin_success_rate(rate))
        rates[(ex.example_id, ex.gripper)] = rate
        if progress is not None:
            progress(i + 1, len(examples))
    return levels, rates


def cached_labels(examples: list[Example], objects: list[ExampleObject], *,
                  path: str | Path = "out/industrial/labels.csv", with_rates: bool = False,
                  chunk: int = 100, **sim_options):
    """Labels from the cache CSV, computing (and caching) the missing ones in the simulator.

    The missing examples are simulated ``chunk`` at a time and the cache rewritten after
    each chunk (atomically), so a stopped run resumes where it was.

    Returns:
      ``{(example_id, gripper): level}``, or ``(levels, success_rates)`` with ``with_rates``.
    """
    path = Path(path)
    labels: dict[tuple[str, str], int] = {}
    rates: dict[tuple[str, str], float] = {}
    if path.exists():
        labels = load_labels_csv(path)
        with open(path) as f:
            rows = csv.DictReader(ln for ln in f if not ln.startswith("#"))
            for row in rows:
                if row.get("success_rate"):
                    rates[(row["example_id"], row["gripper"])] = float(row["success_rate"])
    missing = [e for e in examples if (e.example_id, e.gripper) not in labels]
    progress = sim_options.pop("progress", None)
    # written after every chunk: a long run that is stopped keeps what it simulated
    for start in range(0, len(missing), chunk):
        part = missing[start:start + chunk]
        new_levels, new_rates = simulate_labels(part, objects, **sim_options)
        labels.update(new_levels)
        rates.update(new_rates)
        write_labels_csv(path, labels, extra=rates)
        if progress is not None:
            progress(start + len(part), len(missing))
    wanted = {(e.example_id, e.gripper) for e in examples}
    levels = {k: v for k, v in labels.items() if k in wanted}
    if with_rates:
        return levels, {k: v for k, v in rates.items() if k in wanted}
    return levels
