"""Potential grasps per gripper class: Table 1's surface combinations and section 4's rules.

Seed 003 (Dini & Failli 2000), section 4. A potential grasp is a set of surfaces that meets
the minimum geometric requirements of one gripper class:

* two-jaw (4.1): mutual orientation ``|180 - theta| <= phi / k_s`` (theta the angle between
  the contact normals, phi the friction angle, k_s a safety factor) and mutual visibility
  (the projections S1*, S2* of the two surfaces on the bisector plane overlap:
  ``S12 = S1* n S2*`` is not empty; computed with shapely). Our reading of "visibility":
  the part of S_i hidden from its jaw by another surface of the part that faces the same
  way further out (a port in front of the body) is removed from S_i* first. For a curved
  or cylindrical surface the contact normal is the one through the centre of curvature
  that brings theta closest to 180 degrees (at least ``d_min`` from the arc's edges). A
  single cylindrical surface satisfies both conditions by itself.
* three-jaw (4.2): a single cylindrical surface; a single curved surface whose arc satisfies
  ``l - 2 d_min >= pi R``; two or more co-axial curved surfaces with the same radius and
  category (homogeneity), a common axial segment (visibility) and three points 120 degrees
  apart at least ``d_min`` from the edges (orientation).
* magnetic (4.3): ferromagnetic material and inclination ``|180 - theta| <= delta_s / k_s``
  (theta the angle between the surface normal and gravity).
* vacuum (4.4): neither threaded nor porous, and inclination ``|180 - theta| <= f_s / k_s``.
* expandable (4.5): internal cylindrical surfaces.

Inaccessible surfaces (resting on the workbench) never take part. Table 1's check marks were
lost in extraction; the combinations used per class (``COMBINATIONS_BY_GRIPPER``) are our
reading of the text: two-jaw takes every single cylinder and every pair of flat, curved and
cylindrical surfaces; three-jaw single cylinders, single curved and co-axial surfaces;
magnetic and vacuum single flat or convex curved surfaces; expandable single internal
cylinders. The paper performs no collision check and neither do these rules.

Plain Python/NumPy/shapely, once per object outside jit.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon

from jaxgrasp.planners.industrial.surfaces import ObjectDescription, Regularity, Surface, _basis

__all__ = [
    "COMBINATIONS",
    "COMBINATIONS_BY_GRIPPER",
    "GRIPPER_CLASSES",
    "PotentialGrasp",
    "RuleConfig",
    "combination_of",
    "mutual_orientation_ok",
    "potential_grasps",
    "two_jaw_pair",
]

GRIPPER_CLASSES = ("two_jaw", "three_jaw", "magnetic", "vacuum", "expandable")
# Table 1's combinations; p1 = index / (len - 1).
COMBINATIONS = (
    "single_flat",
    "single_curved",
    "single_cylindrical_external",
    "single_cylindrical_internal",
    "two_flat",
    "two_curved",
    "flat_curved",
    "flat_cylindrical",
    "curved_cylindrical",
    "two_cylindrical",
    "coaxial",
)
COMBINATIONS_BY_GRIPPER = {
    "two_jaw": ("single_cylindrical_external", "single_cylindrical_internal", "two_flat",
                "two_curved", "flat_curved", "flat_cylindrical", "curved_cylindrical",
                "two_cylindrical"),
    "three_jaw": ("single_cylindrical_external", "single_cylindrical_internal",
                  "single_curved", "coaxial"),
    "magnetic": ("single_flat", "single_curved"),
    "vacuum": ("single_flat", "single_curved"),
    "expandable": ("single_cylindrical_internal",),
}


@dataclasses.dataclass(frozen=True)
class RuleConfig:
    """Thresholds of section 4 (the paper gives the symbols, not the values).

    Attributes:
      friction_angle_deg: the paper's phi, friction angle between object and finger-tip
        (17 degrees: mu = 0.3, steel on steel).
      safety_factor: the paper's k_s for the two-jaw orientation rule.
      magnetic_inclination_deg: the paper's delta_s, largest inclination of a surface to the
        horizontal that a magnetic plate still grips.
      vacuum_inclination_deg: the paper's f_s, the same for a vacuum cup.
      inclination_safety_factor: the paper's k_s for the magnetic and vacuum rules.
      min_edge_distance: the paper's d_min (m), the least distance of a contact from an edge.
      min_visible_area: smallest area (m^2) of S12 that counts as mutually visible.
      coaxial_tolerance: largest axis offset (m) and relative radius difference of co-axial
        surfaces (three-jaw homogeneity).
      samples: points per arc when projecting curved and cylindrical surfaces.
    """

    friction_angle_deg: float = 17.0
    safety_factor: float = 1.5
    magnetic_inclination_deg: float = 30.0
    vacuum_inclination_deg: float = 30.0
    inclination_safety_factor: float = 1.5
    min_edge_distance: float = 0.002
    min_visible_area: float = 1e-6
    coaxial_tolerance: float = 0.05
    samples: int = 13

    @property
    def max_jaw_misalignment_deg(self) -> float:
        """phi / k_s."""
        return self.friction_angle_deg / self.safety_factor


@dataclasses.dataclass(frozen=True)
class PotentialGrasp:
    """One potential grasp and the geometry its parameters are computed from.

    Attributes:
      gripper: one of ``GRIPPER_CLASSES``.
      surfaces: the surface ids (a single cylinder grasped by two jaws appears twice: (1, 1)).
      combination: one of ``COMBINATIONS``.
      external: external grasp (fingers push inwards) or internal (they push outwards).
      area: the available area A (m^2): S12 for jaw grasps, the surface for single ones.
      perimeter: the perimeter P of the available area (m).
      contact_1, contact_2: the paper's G1, G2 (centroids of the portions of the surfaces
        facing S12); equal for single-surface grasps.
      normal_1, normal_2: outward contact normals n1, n2.
      closing: unit G1 -> G2 direction (the paper's q); for single-surface grasps the
        approach direction (-n).
      approach: approach direction of the gripper (grasp frame +z).
      roughness: p11 of the grasped surfaces (the lowest).
      regularity: the irregularities of the grasped surfaces (the largest area ratio).
    """

    gripper: str
    surfaces: tuple[int, ...]
    combination: str
    external: bool
    area: float
    perimeter: float
    contact_1: tuple[float, float, float]
    contact_2: tuple[float, float, float]
    normal_1: tuple[float, float, float]
    normal_2: tuple[float, float, float]
    closing: tuple[float, float, float]
    approach: tuple[float, float, float]
    roughness: float
    regularity: Regularity

    @property
    def centre(self) -> np.ndarray:
        """The grasp centre point GCP (midpoint of G1 G2)."""
        return 0.5 * (np.asarray(self.contact_1) + np.asarray(self.contact_2))

    @property
    def width(self) -> float:
        """The distance u between G1 and G2 (0 for single-surface grasps)."""
        return float(np.linalg.norm(np.subtract(self.contact_2, self.contact_1)))

    @property
    def label(self) -> str:
        """Surfaces as the paper writes them: '1-1', '3-15', '2'."""
        return "-".join(str(s) for s in self.surfaces)


def combination_of(*surfaces: Surface) -> str:
    """Table 1's combination name for one or two surfaces."""
    if len(surfaces) == 1 or (len(surfaces) == 2 and surfaces[0] is surfaces[1]):
        s = surfaces[0]
        if s.kind == "cylindrical":
            return "single_cylindrical_external" if s.convex else "single_cylindrical_internal"
        return f"single_{s.kind}"
    kinds = sorted(s.kind for s in surfaces)
    if len(surfaces) > 2:
        return "coaxial"
    names = {("flat", "flat"): "two_flat", ("curved", "curved"): "two_curved",
             ("curved", "flat"): "flat_curved", ("cylindrical", "flat"): "flat_cylindrical",
             ("curved", "cylindrical"): "curved_cylindrical",
             ("cylindrical", "cylindrical"): "two_cylindrical"}
    return names[tuple(kinds)]


def mutual_orientation_ok(n1, n2, *, config: RuleConfig = RuleConfig()) -> bool:
    """Eq. (1): ``|180 - theta| <= phi / k_s`` for outward normals n1, n2."""
    cos = float(np.clip(np.dot(n1, n2) / (np.linalg.norm(n1) * np.linalg.norm(n2)), -1, 1))
    theta = math.degrees(math.acos(cos))
    return abs(180.0 - theta) <= config.max_jaw_misalignment_deg + 1e-9


# --------------------------------------------------------------------- round surface helpers

def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - np.dot(v, axis) * axis


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-9 else v / n


def _arc_frame(s: Surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(axis, e1, e2) with e1 the outward normal at the middle of a curved arc."""
    axis = np.asarray(s.axis)
    if s.kind == "curved":
        e1 = _unit(_perp(np.asarray(s.normal), axis))
        return axis, e1, np.cross(axis, e1)
    e1, e2 = _basis(axis)
    return axis, e1, e2


def _round_normal(s: Surface, wanted: np.ndarray, config: RuleConfig) -> np.ndarray | None:
    """The outward normal of a round surface closest to ``wanted`` (None if parallel to axis)."""
    axis, e1, e2 = _arc_frame(s)
    direction = _unit(_perp(wanted, axis))
    if direction is None:
        return None
    if s.kind == "curved":
        angle = math.atan2(float(direction @ e2), float(direction @ e1))
        margin = config.min_edge_distance / s.radius
        half = max(0.5 * s.arc_angle - margin, 0.0)
        angle = float(np.clip(angle, -half, half))
        direction = math.cos(angle) * e1 + math.sin(angle) * e2
    return direction


def _round_point(s: Surface, normal: np.ndarray, axial: float = 0.0) -> np.ndarray:
    """The point of a round surface whose outward normal is ``normal``, ``axial`` along it."""
    radial = normal if s.convex else -normal
    return np.asarray(s.centre) + s.radius * radial + axial * np.asarray(s.axis)


def _round_outline(s: Surface, normal: np.ndarray, config: RuleConfig) -> np.ndarray:
    """3D sample points of the half of a round surface facing along ``normal``."""
    axis, e1, e2 = _arc_frame(s)
    centre = math.atan2(float(normal @ e2), float(normal @ e1))
    lo, hi = centre - 0.5 * math.pi, centre + 0.5 * math.pi
    if s.kind == "curved":
        lo, hi = max(lo, -0.5 * s.arc_angle), min(hi, 0.5 * s.arc_angle)
    angles = np.linspace(lo, hi, config.samples)
    normals = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    pts = [_round_point(s, n, a) for n in normals for a in (-0.5 * s.length, 0.5 * s.length)]
    return np.asarray(pts)


def _default_direction(axis: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """A direction orthogonal to ``axis``, horizontal if possible."""
    d = _unit(np.cross(axis, gravity))
    if d is None:
        d = _basis(axis)[0]
    return d


# ------------------------------------------------------------------------ two-jaw geometry

def _contact_normals(s1: Surface, s2: Surface, gravity: np.ndarray,
                     config: RuleConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """Contact normals (n1, n2) bringing theta as close to 180 degrees as the shapes allow."""
    if s1.kind == "flat" and s2.kind == "flat":
        return np.asarray(s1.normal), np.asarray(s2.normal)
    if s1.kind == "flat":
        n2 = _round_normal(s2, -np.asarray(s1.normal), config)
        return None if n2 is None else (np.asarray(s1.normal), n2)
    if s2.kind == "flat":
        n1 = _round_normal(s1, -np.asarray(s2.normal), config)
        return None if n1 is None else (n1, np.asarray(s2.normal))
    # Two round surfaces: start from the line between the axes, then alternate.
    axis1 = np.asarray(s1.axis)
    between = _unit(_perp(np.subtract(s2.centre, s1.centre), axis1))
    if between is None:
        between = _default_direction(axis1, gravity)
    # n1 points away from S2 (convex: the far side; concave: the wall towards S2).
    start = -between
    n1 = _round_normal(s1, start, config)
    if n1 is None:
        return None
    for _ in range(4):
        n2 = _round_normal(s2, -n1, config)
        if n2 is None:
            return None
        n1 = _round_normal(s1, -n2, config)
        if n1 is None:
            return None
    return n1, n2


def _outline(s: Surface, normal: np.ndarray, config: RuleConfig):
    """(kind, data): a flat polygon (exterior, holes) or the sample points of a round patch."""
    if s.kind == "flat":
        return np.asarray(s.boundary), [np.asarray(h) for h in s.holes]
    return _round_outline(s, normal, config), []


def _project(points: np.ndarray, origin, e1, e2) -> np.ndarray:
    return np.stack([(points - origin) @ e1, (points - origin) @ e2], -1)


def _projected_shape(s: Surface, normal: np.ndarray, origin, e1, e2, config: RuleConfig):
    """The projection S* of a surface on the plane spanned by e1, e2 (shapely)."""
    exterior, holes = _outline(s, normal, config)
    if s.kind == "flat":
        poly = Polygon(_project(exterior, origin, e1, e2),
                       [_project(h, origin, e1, e2) for h in holes]).buffer(0)
    else:
        poly = MultiPoint(_project(exterior, origin, e1, e2)).convex_hull
    return poly if poly.geom_type in ("Polygon", "MultiPolygon") else Polygon()


def _lift_to_surface(s: Surface, normal: np.ndarray, point: np.ndarray,
                     direction: np.ndarray) -> np.ndarray:
    """The point of surface s hit by the line point + t direction (round: on the contact line)."""
    if s.kind == "flat":
        n = np.asarray(s.normal)
        denom = float(direction @ n)
        t = float((np.asarray(s.centroid) - point) @ n) / denom if abs(denom) > 1e-9 else 0.0
        return point + t * direction
    axial = float((point - np.asarray(s.centre)) @ np.asarray(s.axis))
    axial = float(np.clip(axial, -0.5 * s.length, 0.5 * s.length))
    return _round_point(s, normal, axial)


def _visible_shape(s: Surface, normal: np.ndarray, reference: np.ndarray, others,
                   origin, e1, e2, config: RuleConfig):
    """S* minus the projections of the part's surfaces in front of s (facing the same way).

    A jaw reaches s from outside along ``normal``; another surface whose outward normal
    points the same way (cosine > 0.5) and that lies further out hides the part of s behind
    it. Surfaces facing back (like the far wall of a bore for a jaw inside it) do not. A
    concave surface is reached from inside (along its axis) and keeps its whole projection.
    """
    shape = _projected_shape(s, normal, origin, e1, e2, config)
    if s.kind != "flat" and not s.convex:
        return shape
    for other in others:
        if other.kind == "flat":
            facing = float(np.dot(other.normal, normal))
            ahead = float((np.asarray(other.centroid) - reference) @ normal)
        elif other.convex:
            other_normal = _round_normal(other, normal, config)
            if other_normal is None:
                continue
            facing = float(other_normal @ normal)
            ahead = float((_round_point(other, other_normal) - reference) @ normal)
        else:
            continue
        if facing > 0.5 and ahead > 1e-6:
            hidden = _projected_shape(other, normal if other.kind == "flat" else other_normal,
                                      origin, e1, e2, config)
            shape = shapely.difference(shape, hidden)
    return shape


def two_jaw_pair(s1: Surface, s2: Surface, *, gravity=(0.0, 0.0, -1.0),
                 config: RuleConfig = RuleConfig(), others: tuple[Surface, ...] = ()
                 ) -> PotentialGrasp | None:
    """Section 4.1 for one pair of surfaces (or one cylinder, passed twice).

    Args:
      s1, s2: the surfaces (the same cylindrical surface twice for a single-surface grasp).
      gravity: unit gravity direction; the approach comes from above where possible.
      config: the rule thresholds.
      others: the part's other surfaces; those in front of S1 or S2 (facing the same way,
        further out) hide what is behind them from the jaw (our reading of "mutual
        visibility": S1*, S2* are the visible projections).
    Returns:
      The potential grasp, or None when mutual orientation or mutual visibility fails.
    """
    g = np.asarray(gravity, dtype=float)
    single = s1 is s2
    if single:
        if s1.kind != "cylindrical":
            return None
        direction = _default_direction(np.asarray(s1.axis), g)
        n1, n2 = direction, -direction
    else:
        normals = _contact_normals(s1, s2, g, config)
        if normals is None:
            return None
        n1, n2 = normals
        if not mutual_orientation_ok(n1, n2, config=config):
            return None
    bisector = _unit(n1 - n2)
    e1, e2 = _basis(bisector)
    p1 = np.asarray(s1.centroid) if s1.kind == "flat" else _round_point(s1, n1)
    p2 = np.asarray(s2.centroid) if s2.kind == "flat" else _round_point(s2, n2)
    origin = 0.5 * (p1 + p2)
    rest = [o for o in others if o.id not in (s1.id, s2.id)]
    shape1 = _visible_shape(s1, n1, p1, rest, origin, e1, e2, config)
    shape2 = _visible_shape(s2, n2, p2, rest, origin, e1, e2, config)
    common = shapely.intersection(shape1, shape2)
    if common.is_empty or common.area < config.min_visible_area:
        return None
    c2 = np.asarray(common.centroid.coords[0])
    mid = origin + c2[0] * e1 + c2[1] * e2
    g1 = _lift_to_surface(s1, n1, mid, bisector)
    g2 = _lift_to_surface(s2, n2, mid, bisector)
    q = _unit(g2 - g1)
    if q is None:
        return None
    external = float((g2 - g1) @ (n2 - n1)) > 0
    if not single and s1.kind == "flat" and s2.kind == "flat":
        # The second surface must lie on the correct side of the first: behind it for an
        # external grasp, in front of it for an internal one (otherwise they do not face).
        depth = float((g2 - g1) @ np.asarray(s1.normal))
        if abs(depth) < 1e-6:
            return None
    approach = _unit(_perp(g, q))
    if approach is None:
        approach = _default_direction(q, g)
    worst = max((s1.regularity, s2.regularity), key=lambda r: r.area_ratio)
    return PotentialGrasp(
        gripper="two_jaw", surfaces=(s1.id, s2.id), combination=combination_of(s1, s2),
        external=external, area=float(common.area), perimeter=float(common.length),
        contact_1=tuple(g1), contact_2=tuple(g2), normal_1=tuple(n1), normal_2=tuple(n2),
        closing=tuple(q), approach=tuple(approach),
        roughness=min(s1.roughness, s2.roughness), regularity=worst)


# ----------------------------------------------------------------------- other grippers

def _cylinder_grasp(gripper: str, s: Surface, g: np.ndarray, *, developed: bool
                    ) -> PotentialGrasp:
    """A three-jaw or expandable grasp on a whole cylindrical surface."""
    axis = np.asarray(s.axis)
    direction = _default_direction(axis, g)
    if developed:
        area, perimeter = 2 * math.pi * s.radius * s.length, 2 * (2 * math.pi * s.radius
                                                                  + s.length)
    else:
        area, perimeter = 2 * s.radius * s.length, 2 * (2 * s.radius + s.length)
    p1, p2 = _round_point(s, direction), _round_point(s, -direction)
    approach = axis if float(axis @ g) > 0 else -axis
    if abs(float(axis @ g)) < 0.5:  # horizontal axis: approach from above
        approach = _unit(_perp(g, axis))
    return PotentialGrasp(
        gripper=gripper, surfaces=(s.id,), combination=combination_of(s),
        external=s.convex, area=area, perimeter=perimeter, contact_1=tuple(p1),
        contact_2=tuple(p2), normal_1=tuple(direction), normal_2=tuple(-direction),
        closing=tuple(_unit(p2 - p1)), approach=tuple(approach), roughness=s.roughness,
        regularity=s.regularity)


def _arc_covers_120(arcs: list[tuple[float, float]]) -> bool:
    """Whether three directions 120 degrees apart fit inside the union of angular ranges."""
    def inside(a: float) -> bool:
        return any((a - lo) % (2 * math.pi) <= (hi - lo) for lo, hi in arcs)
    for start in np.radians(np.arange(0.0, 120.0, 0.5)):
        if all(inside(start + k * 2 * math.pi / 3) for k in range(3)):
            return True
    return False


def _three_jaw(obj: ObjectDescription, config: RuleConfig) -> list[PotentialGrasp]:
    g = np.asarray(obj.gravity)
    out = []
    usable = [s for s in obj.surfaces if s.accessible]
    for s in usable:
        if s.kind == "cylindrical":
            out.append(_cylinder_grasp("three_jaw", s, g, developed=False))
        elif s.kind == "curved":
            arc = s.radius * s.arc_angle
            if arc - 2 * config.min_edge_distance >= math.pi * s.radius:
                grasp = _cylinder_grasp("three_jaw", s, g, developed=False)
                out.append(dataclasses.replace(grasp, area=arc * s.length,
                                               perimeter=2 * (arc + s.length)))
    curved = [s for s in usable if s.kind == "curved"]
    groups: list[list[Surface]] = []
    for s in curved:
        for grp in groups:
            ref = grp[0]
            same_axis = abs(float(np.dot(s.axis, ref.axis))) > 0.999
            offset = np.linalg.norm(_perp(np.subtract(s.centre, ref.centre),
                                          np.asarray(ref.axis)))
            homogeneous = (abs(s.radius - ref.radius) <= config.coaxial_tolerance * ref.radius
                           and s.convex == ref.convex)
            if same_axis and offset <= config.coaxial_tolerance * ref.radius and homogeneous:
                grp.append(s)
                break
        else:
            groups.append([s])
    for grp in groups:
        if len(grp) < 2:
            continue
        axis = np.asarray(grp[0].axis)
        ref_centre = np.asarray(grp[0].centre)
        spans = []
        for s in grp:
            c = float((np.asarray(s.centre) - ref_centre) @ axis)
            sign = 1.0 if float(np.dot(s.axis, axis)) > 0 else -1.0
            spans.append((c - 0.5 * s.length, c + 0.5 * s.length, sign))
        lo, hi = max(sp[0] for sp in spans), min(sp[1] for sp in spans)
        if hi - lo <= 0:  # mutual visibility: no common axial segment
            continue
        _, e1, e2 = _arc_frame(grp[0])
        arcs = []
        for s in grp:
            mid = np.asarray(s.normal)
            centre = math.atan2(float(mid @ e2), float(mid @ e1))
            half = 0.5 * s.arc_angle - config.min_edge_distance / s.radius
            if half > 0:
                arcs.append(((centre - half) % (2 * math.pi), 2 * half))
        if not _arc_covers_120([(lo_, lo_ + width) for lo_, width in arcs]):
            continue
        length = hi - lo
        radius = grp[0].radius
        area = sum(s.radius * s.arc_angle for s in grp) * length
        perimeter = 2 * (sum(s.radius * s.arc_angle for s in grp) + length * len(grp))
        axial_mid = 0.5 * (lo + hi)
        centre = ref_centre + axial_mid * axis
        direction = _default_direction(axis, g)
        sign = 1.0 if grp[0].convex else -1.0
        p1, p2 = centre + sign * radius * direction, centre - sign * radius * direction
        approach = _unit(_perp(g, axis)) if abs(float(axis @ g)) < 0.5 else (
            axis if float(axis @ g) > 0 else -axis)
        worst = max((s.regularity for s in grp), key=lambda r: r.area_ratio)
        out.append(PotentialGrasp(
            gripper="three_jaw", surfaces=tuple(s.id for s in grp), combination="coaxial",
            external=grp[0].convex, area=area, perimeter=perimeter, contact_1=tuple(p1),
            contact_2=tuple(p2), normal_1=tuple(direction), normal_2=tuple(-direction),
            closing=tuple(_unit(p2 - p1)), approach=tuple(approach),
            roughness=min(s.roughness for s in grp), regularity=worst))
    return out


def _single_surface(gripper: str, s: Surface, g: np.ndarray, limit_deg: float,
                    config: RuleConfig) -> PotentialGrasp | None:
    """Magnetic or vacuum grasp on one flat or convex curved surface (inclination rule)."""
    if s.kind == "flat":
        normal = np.asarray(s.normal)
        point = np.asarray(s.centroid)
        if s.holes:
            poly, origin, e1, e2 = s.polygon_2d()
            c = np.asarray(poly.centroid.coords[0])
            point = origin + c[0] * e1 + c[1] * e2
            area, perimeter = float(poly.area), float(poly.length)
        else:
            poly, *_ = s.polygon_2d()
            area, perimeter = float(poly.area), float(poly.length)
    elif s.kind == "curved" and s.convex:
        normal = _round_normal(s, -g, config)
        if normal is None:
            return None
        point = _round_point(s, normal)
        arc = s.radius * s.arc_angle
        area, perimeter = arc * s.length, 2 * (arc + s.length)
    else:
        return None
    cos = float(np.clip(normal @ g, -1, 1))
    theta = math.degrees(math.acos(cos))
    if abs(180.0 - theta) > limit_deg / config.inclination_safety_factor + 1e-9:
        return None
    return PotentialGrasp(
        gripper=gripper, surfaces=(s.id,), combination=combination_of(s), external=True,
        area=area, perimeter=perimeter, contact_1=tuple(point), contact_2=tuple(point),
        normal_1=tuple(normal), normal_2=tuple(normal), closing=tuple(-normal),
        approach=tuple(-normal), roughness=s.roughness, regularity=s.regularity)


def potential_grasps(obj: ObjectDescription, *, config: RuleConfig = RuleConfig(),
                     grippers: tuple[str, ...] = GRIPPER_CLASSES) -> list[PotentialGrasp]:
    """Every potential grasp of the object for the requested gripper classes (section 4).

    Args:
      obj: the object's surfaces and context.
      config: rule thresholds.
      grippers: classes to consider, a subset of ``GRIPPER_CLASSES``.
    Returns:
      The potential grasps, grouped by gripper class in ``GRIPPER_CLASSES`` order.
    """
    unknown = sorted(set(grippers) - set(GRIPPER_CLASSES))
    if unknown:
        raise ValueError(f"grippers: unknown classes {unknown}; known: {GRIPPER_CLASSES}")
    g = np.asarray(obj.gravity)
    usable = [s for s in obj.surfaces if s.accessible]
    out: list[PotentialGrasp] = []
    if "two_jaw" in grippers:
        for s in usable:
            if s.kind == "cylindrical":
                grasp = two_jaw_pair(s, s, gravity=g, config=config, others=obj.surfaces)
                if grasp is not None:
                    out.append(grasp)
        for s1, s2 in itertools.combinations(usable, 2):
            grasp = two_jaw_pair(s1, s2, gravity=g, config=config, others=obj.surfaces)
            if grasp is not None:
                out.append(grasp)
    if "three_jaw" in grippers:
        out.extend(_three_jaw(obj, config))
    for gripper, limit in (("magnetic", config.magnetic_inclination_deg),
                           ("vacuum", config.vacuum_inclination_deg)):
        if gripper not in grippers:
            continue
        for s in usable:
            if gripper == "magnetic" and not s.ferromagnetic:
                continue
            if gripper == "vacuum" and (s.threaded or s.porous):
                continue
            grasp = _single_surface(gripper, s, g, limit, config)
            if grasp is not None:
                out.append(grasp)
    if "expandable" in grippers:
        for s in usable:
            if s.kind == "cylindrical" and not s.convex:
                out.append(_cylinder_grasp("expandable", s, g, developed=True))
    return out
