"""Object families built from primitives and convex pieces, with size ranges.

Every family is a :class:`Family`: named size parameters with uniform ranges (metres), a
mass range (kg), a ferromagnetic flag and a builder that turns sampled parameters into
:class:`~jaxgrasp.scene.spec.GeomSpec` primitives in the object's body frame (origin near
the middle of the object, z up in its canonical pose). :func:`make_object` samples one.

MJX constraints that shaped the families (mujoco-mjx 3.17, read in
``mujoco/mjx/_src/collision_driver.py`` and ``ray.py``):

- ``mjx.ray`` has no cylinder intersection (plane, sphere, capsule, ellipsoid, box, mesh
  only), and MJX has no box-cylinder or mesh-cylinder collision pair, so a cylinder on the
  box-shaped table cannot be simulated in MJX at all. Every cylindrical part is therefore a
  convex mesh prism (:func:`prism_geom`, 2 x ``sides`` vertices, 16 sides = 32 vertices by
  default) or a capsule where the rounded ends do not matter (``marker`` tips, handles).
- MJX has no box-ellipsoid pair either: ellipsoidal shapes (``egg``) are convex hulls.
- Mesh pieces are convex with at most :data:`MAX_MESH_VERTICES` vertices and an object has
  at most :data:`MAX_GEOMS` geoms, so that MJX's convex-convex collisions stay cheap.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import numpy as np

from jaxgrasp import geometry
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec
from jaxgrasp.scene.valve_housing import valve_housing_geoms

__all__ = [
    "FAMILIES",
    "MAX_GEOMS",
    "MAX_MESH_VERTICES",
    "Family",
    "family_names",
    "geom_centroid",
    "make_object",
    "prism_geom",
    "recentre",
]

MAX_MESH_VERTICES = 64
MAX_GEOMS = 12

Params = Mapping[str, float]
Builder = Callable[[Params, np.random.Generator], tuple[GeomSpec, ...]]


@dataclasses.dataclass(frozen=True)
class Family:
    """An object family.

    Attributes:
      name: family name (the key in :data:`FAMILIES`).
      sizes: parameter name -> (low, high), sampled uniformly (metres, radians for angles).
      mass: (low, high) total mass in kg, sampled uniformly.
      ferromagnetic: whether objects of the family stick to a magnetic gripper.
      build: (params, rng) -> geoms in the body frame.
      description: one line.
      friction: sliding friction of the family's surface.
      sampled: drawn in scenes sampled from "all families" (False for fixed industrial parts
        such as the valve housing, placed only when named).
    """

    name: str
    sizes: Mapping[str, tuple[float, float]]
    mass: tuple[float, float]
    ferromagnetic: bool
    build: Builder = dataclasses.field(repr=False, compare=False)
    description: str = ""
    friction: float = 0.9
    sampled: bool = True


# ----------------------------------------------------------------------------- geometry helpers


def _axis_angle_quat(axis, angle: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation by ``angle`` about ``axis``, as Python floats."""
    return tuple(float(v) for v in geometry.axis_angle_to_quat(np.asarray(axis, float),
                                                                 float(angle)))


def _quat_mul(a, b) -> tuple[float, float, float, float]:
    """Hamilton product of two (w, x, y, z) quaternions, as Python floats."""
    return tuple(float(v) for v in geometry.quat_multiply(np.asarray(a, float),
                                                           np.asarray(b, float)))


def _z_to(direction) -> tuple[float, float, float, float]:
    """Quaternion rotating +z onto ``direction``."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    c = float(np.clip(d[2], -1.0, 1.0))
    axis = np.cross([0.0, 0.0, 1.0], d)
    if np.linalg.norm(axis) < 1e-9:
        return (1.0, 0.0, 0.0, 0.0) if c > 0 else (0.0, 1.0, 0.0, 0.0)
    return _axis_angle_quat(axis, math.acos(c))


def _box(hx, hy, hz, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec("box", (hx, hy, hz), pos, quat)


def _sphere(r, pos=(0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec("sphere", (r,), pos)


def _capsule(r, half_length, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec("capsule", (r, half_length), pos, quat)


def _capsule_between(r, a, b) -> GeomSpec:
    """A capsule whose segment runs from point ``a`` to point ``b``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return _capsule(r, np.linalg.norm(b - a) / 2, tuple((a + b) / 2), _z_to(b - a))


def _mesh(vertices, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> GeomSpec:
    v = np.asarray(vertices, float)
    if v.shape[0] > MAX_MESH_VERTICES:
        raise ValueError(f"mesh piece has {v.shape[0]} > {MAX_MESH_VERTICES} vertices")
    return GeomSpec("mesh", (), pos, quat, vertices=tuple(map(tuple, v)))


def _ring_vertices(radius: float, z: float, sides: int, phase: float = 0.0) -> np.ndarray:
    t = phase + 2 * np.pi * np.arange(sides) / sides
    return np.stack([radius * np.cos(t), radius * np.sin(t), np.full(sides, z)], 1)


def prism_geom(
    radius: float,
    half_length: float,
    *,
    sides: int = 16,
    top_radius: float | None = None,
    pos=(0.0, 0.0, 0.0),
    quat=(1.0, 0.0, 0.0, 0.0),
) -> GeomSpec:
    """A convex mesh prism (or frustum) standing in for a cylinder (MJX has no cylinder ray).

    Args:
      radius: circumradius of the bottom ring (z = -half_length).
      half_length: half height along the piece's z axis.
      sides: number of sides; 2 * sides vertices (<= 64).
      top_radius: radius of the top ring (a frustum or cone tip); defaults to ``radius``.
      pos, quat: pose in the body frame.

    Returns:
      A ``mesh`` GeomSpec.
    """
    top = radius if top_radius is None else top_radius
    verts = [_ring_vertices(radius, -half_length, sides)]
    if top > 1e-6:
        verts.append(_ring_vertices(top, half_length, sides))
    else:
        verts.append(np.array([[0.0, 0.0, half_length]]))
    return _mesh(np.concatenate(verts), pos, quat)


def _ring_of_boxes(
    radius: float, half_height: float, thickness: float, count: int, z: float = 0.0,
    tilt: float = 0.0,
) -> list[GeomSpec]:
    """``count`` boxes tangent to a circle (a thin wall), tilted outwards by ``tilt``."""
    top = radius + 2 * half_height * max(math.sin(tilt), 0.0)
    half_chord = top * math.tan(math.pi / count) * 1.08  # small overlap closes the gaps
    geoms = []
    for k in range(count):
        a = 2 * math.pi * k / count
        yaw = _axis_angle_quat((0, 0, 1), a)
        q = _quat_mul(yaw, _axis_angle_quat((0, 1, 0), tilt))  # lean about the tangent
        r = radius + half_height * math.sin(tilt)
        geoms.append(_box(thickness / 2, half_chord, half_height,
                          (r * math.cos(a), r * math.sin(a), z), q))
    return geoms


# ----------------------------------------------------------------------------- builders


def _b_box(p, rng):
    return (_box(p["hx"], p["hy"], p["hz"]),)


def _b_cube(p, rng):
    return (_box(p["half"], p["half"], p["half"]),)


def _b_cylinder(p, rng):
    return (prism_geom(p["radius"], p["half_height"]),)


def _b_sphere(p, rng):
    return (_sphere(p["radius"]),)


def _b_capsule(p, rng):
    return (_capsule(p["radius"], p["half_length"]),)


def _b_marker(p, rng):
    # Thin cylinder body (12-sided prism) with a capsule cap at one end.
    body = prism_geom(p["radius"], p["half_length"], sides=12)
    cap = _capsule(p["radius"] * 1.1, p["radius"], (0.0, 0.0, p["half_length"]))
    return (body, cap)


def _b_mug(p, rng):
    r, h, t = p["radius"], p["half_height"], p["wall"]
    walls = _ring_of_boxes(r - t / 2, h, t, 8)
    bottom = prism_geom(r, t / 2, sides=12, pos=(0.0, 0.0, -h + t / 2))
    hr = p["handle_radius"]
    # Handle: two horizontal capsules and one vertical capsule on the +x side.
    x0, x1 = r, r + hr
    z0, z1 = -0.6 * h, 0.6 * h
    handle = [
        _capsule_between(0.006, (x0 - 0.004, 0.0, z1), (x1, 0.0, z1)),
        _capsule_between(0.006, (x0 - 0.004, 0.0, z0), (x1, 0.0, z0)),
        _capsule_between(0.006, (x1, 0.0, z0), (x1, 0.0, z1)),
    ]
    return (*walls, bottom, *handle)


def _b_cup(p, rng):
    r, h, t = p["radius"], p["half_height"], p["wall"]
    taper = p["taper"]
    walls = _ring_of_boxes(r * (1 - taper / 2) - t / 2, h / math.cos(taper), t, 10, tilt=taper)
    bottom = prism_geom(r * (1 - taper), t / 2, sides=12, pos=(0.0, 0.0, -h + t / 2))
    return (*walls, bottom)


def _b_bowl(p, rng):
    r, h, t = p["radius"], p["half_height"], p["wall"]
    tilt = p["tilt"]
    r_bottom = r - h * math.tan(tilt) - t
    walls = _ring_of_boxes(r_bottom, h / math.cos(tilt), t, 10, tilt=tilt)
    bottom = prism_geom(r_bottom + t / 2, t / 2, sides=12, pos=(0.0, 0.0, -h + t / 2))
    return (*walls, bottom)


def _b_bottle(p, rng):
    r, h = p["radius"], p["half_height"]
    neck_r = p["neck_ratio"] * r
    body_h = 0.65 * h
    body = prism_geom(r, body_h, pos=(0.0, 0.0, -h + body_h))
    shoulder_h = 0.15 * h
    shoulder = prism_geom(r, shoulder_h, top_radius=neck_r,
                          pos=(0.0, 0.0, -h + 2 * body_h + shoulder_h))
    neck_h = h - body_h - shoulder_h
    neck = prism_geom(neck_r, neck_h, sides=12, pos=(0.0, 0.0, h - neck_h))
    return (body, shoulder, neck)


def _b_dome(p, rng):
    # Helmet-like hollow half-shell: a tier of 8 outward-leaning boxes and a convex cap.
    r, t = p["radius"], p["wall"]
    h_low = 0.5 * r
    walls = _ring_of_boxes(r - t / 2, h_low / 2, t, 8, z=h_low / 2 - 0.3 * r,
                           tilt=-0.35)
    # Spherical cap above z = h_low - 0.3 r: rings of a sphere of radius r centred at z=-0.3r.
    zc = -0.3 * r
    rings = []
    for elev in (0.55, 0.9, 1.2):
        rings.append(_ring_vertices(r * math.cos(elev), zc + r * math.sin(elev), 12,
                                    phase=0.13 * elev))
    cap_pts = np.concatenate([*rings, [[0.0, 0.0, zc + r]]])
    return (*walls, _mesh(cap_pts))


def _b_link(p, rng):
    # Robot-arm-like link: a capsule between two boxy joint housings.
    length, r = p["half_length"], p["radius"]
    shaft = _capsule(r, length, quat=_z_to((1, 0, 0)))
    hb = p["housing"]
    ends = [_box(hb, hb, hb * 1.2, (s * (length + 0.5 * hb), 0.0, 0.0)) for s in (-1, 1)]
    return (shaft, *ends)


def _b_foam(p, rng):
    return (_box(p["hx"], p["hy"], p["hz"]),)


def _b_l_bracket(p, rng):
    a, b, w, t = p["leg_a"], p["leg_b"], p["half_width"], p["thickness"]
    base = _box(a, w, t / 2, (a - t / 2, 0.0, -b + t / 2))
    upright = _box(t / 2, w, b, (0.0, 0.0, 0.0))
    return (base, upright)


def _b_u_bracket(p, rng):
    a, b, w, t = p["half_span"], p["leg"], p["half_width"], p["thickness"]
    base = _box(a, w, t / 2, (0.0, 0.0, -b + t / 2))
    legs = [_box(t / 2, w, b, (s * (a - t / 2), 0.0, 0.0)) for s in (-1, 1)]
    return (base, *legs)


def _b_t_shape(p, rng):
    a, b, w, t = p["bar"], p["stem"], p["half_width"], p["thickness"]
    bar = _box(a, t / 2, w, (0.0, b, 0.0))
    stem = _box(t / 2, b, w, (0.0, 0.0, 0.0))
    return (bar, stem)


def _b_plate(p, rng):
    return (_box(p["hx"], p["hy"], p["thickness"] / 2),)


def _b_rock(p, rng):
    from scipy.spatial import ConvexHull

    n = int(round(p["points"]))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    radii = p["radius"] * rng.uniform(0.7, 1.0, size=(n, 1))
    pts = d * radii * np.array([1.0, p["aspect_y"], p["aspect_z"]])
    pts = pts[ConvexHull(pts).vertices]
    return (_mesh(pts - pts.mean(0)),)


def _b_banana(p, rng):
    # A chain of capsules along a circular arc in the x-z plane.
    n = 4
    rad, arc, r = p["bend_radius"], p["arc"], p["radius"]
    angles = np.linspace(-arc / 2, arc / 2, n + 1)
    pts = [(rad * math.sin(a), 0.0, rad * (1 - math.cos(a))) for a in angles]
    mean_z = float(np.mean([q[2] for q in pts]))
    pts = [(x, y, z - mean_z) for x, y, z in pts]
    taper = [r * (0.75 + 0.25 * math.sin(math.pi * (k + 0.5) / n)) for k in range(n)]
    return tuple(_capsule_between(taper[k], pts[k], pts[k + 1]) for k in range(n))


def _b_torus(p, rng):
    n = 10
    big, small = p["ring_radius"], p["tube_radius"]
    pts = _ring_vertices(big, 0.0, n)
    geoms = []
    for k in range(n):
        a, b = pts[k], pts[(k + 1) % n]
        geoms.append(_capsule_between(small, a, b))
    return tuple(geoms)


def _b_cross(p, rng):
    a, w, t = p["arm"], p["half_width"], p["thickness"]
    return (_box(a, w, t / 2), _box(w, a, t / 2))


def _b_h_beam(p, rng):
    length, h, w, t = p["half_length"], p["half_height"], p["half_flange"], p["thickness"]
    web = _box(length, t / 2, h - t)
    flanges = [_box(length, w, t / 2, (0.0, 0.0, s * (h - t / 2))) for s in (-1, 1)]
    return (web, *flanges)


def _b_dumbbell(p, rng):
    length, r, big = p["half_length"], p["radius"], p["end_radius"]
    bar = _capsule(r, length, quat=_z_to((1, 0, 0)))
    return (bar, _sphere(big, (-length, 0.0, 0.0)), _sphere(big, (length, 0.0, 0.0)))


def _b_hammer(p, rng):
    length, r = p["handle_half_length"], p["handle_radius"]
    handle = _capsule(r, length, quat=_z_to((1, 0, 0)))
    hx, hy = p["head_half_length"], p["head_half_width"]
    head = _box(hy, hx, hy, (length + hy, 0.0, 0.0))
    return (handle, head)


def _b_spatula(p, rng):
    length, r = p["handle_half_length"], p["handle_radius"]
    handle = _capsule(r, length, quat=_z_to((1, 0, 0)))
    bx, by = p["blade_half_length"], p["blade_half_width"]
    blade = _box(bx, by, 0.0025, (length + bx, 0.0, 0.0))
    return (handle, blade)


def _b_screwdriver(p, rng):
    hl, hr = p["handle_half_length"], p["handle_radius"]
    sl, sr = p["shaft_half_length"], p["shaft_radius"]
    handle = prism_geom(hr, hl, sides=8, quat=_z_to((1, 0, 0)), pos=(-sl, 0.0, 0.0))
    shaft = _capsule(sr, sl, quat=_z_to((1, 0, 0)), pos=(hl, 0.0, 0.0))
    return (handle, shaft)


def _b_wedge(p, rng):
    hx, hy, hz = p["hx"], p["hy"], p["hz"]
    v = [(-hx, -hy, -hz), (hx, -hy, -hz), (-hx, hy, -hz), (hx, hy, -hz),
         (-hx, -hy, hz), (-hx, hy, hz)]
    return (_mesh(np.asarray(v) - np.array([-hx / 3, 0.0, -hz / 3])),)


def _b_pyramid(p, rng):
    h, b = p["half_height"], p["half_base"]
    v = [(-b, -b, -h), (b, -b, -h), (-b, b, -h), (b, b, -h), (0.0, 0.0, h)]
    return (_mesh(np.asarray(v) + np.array([0.0, 0.0, h / 2])),)


def _b_cone(p, rng):
    return (prism_geom(p["radius"], p["half_height"], top_radius=0.0,
                       pos=(0.0, 0.0, -p["half_height"] / 2)),)


def _b_hex(p, rng):
    return (prism_geom(p["radius"], p["half_height"], sides=6),)


def _b_tri_prism(p, rng):
    return (prism_geom(p["radius"], p["half_length"], sides=3, quat=_z_to((1, 0, 0))),)


def _b_egg(p, rng):
    from scipy.spatial import ConvexHull

    pts = []
    for elev in np.linspace(-1.2, 1.2, 5):
        pts.append(_ring_vertices(math.cos(elev), math.sin(elev), 10, phase=0.3 * elev))
    pts = np.concatenate([*pts, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])
    pts = pts * np.array([p["radius"], p["radius"], p["half_length"]])
    pts[:, 2] += 0.15 * p["half_length"] * (pts[:, 2] > 0) * (pts[:, 0] ** 2 + pts[:, 1] ** 2
                                                               < 0.25 * p["radius"] ** 2)
    pts = pts[ConvexHull(pts).vertices]
    return (_mesh(pts),)


def _b_step(p, rng):
    hx, hy, hz = p["hx"], p["hy"], p["hz"]
    low = _box(hx, hy, hz / 2, (0.0, 0.0, -hz / 2))
    high = _box(hx / 2, hy, hz / 2, (-hx / 2, 0.0, hz / 2))
    return (low, high)


def _b_tube(p, rng):
    r, h, t = p["radius"], p["half_length"], p["wall"]
    return tuple(_ring_of_boxes(r - t / 2, h, t, 8))


def _b_dish(p, rng):
    return (prism_geom(p["radius"], p["thickness"] / 2, sides=20),)


def _b_book(p, rng):
    return (_box(p["hx"], p["hy"], p["hz"]),)


def _b_tray(p, rng):
    hx, hy, h, t = p["hx"], p["hy"], p["rim"], p["thickness"]
    base = _box(hx, hy, t / 2, (0.0, 0.0, -h + t / 2))
    rims = [
        _box(t / 2, hy, h, (hx - t / 2, 0.0, 0.0)),
        _box(t / 2, hy, h, (-hx + t / 2, 0.0, 0.0)),
        _box(hx - t, t / 2, h, (0.0, hy - t / 2, 0.0)),
        _box(hx - t, t / 2, h, (0.0, -hy + t / 2, 0.0)),
    ]
    return (base, *rims)


def _b_bolt(p, rng):
    hr, hh = p["head_radius"], p["head_half_height"]
    sr, sl = p["shaft_radius"], p["shaft_half_length"]
    head = prism_geom(hr, hh, sides=6, pos=(0.0, 0.0, sl + hh))
    shaft = _capsule(sr, sl - sr)
    return (head, shaft)


def _b_pipe_elbow(p, rng):
    r, length = p["radius"], p["half_length"]
    a = _capsule_between(r, (-length, 0.0, 0.0), (0.0, 0.0, 0.0))
    b = _capsule_between(r, (0.0, 0.0, 0.0), (0.0, length, 0.0))
    return (a, b)


def _b_gear(p, rng):
    r, h, teeth = p["radius"], p["half_height"], 6
    disc = prism_geom(r, h, sides=16)
    tooth = p["tooth"]
    geoms = [disc]
    for k in range(teeth):
        a = 2 * math.pi * k / teeth
        geoms.append(_box(tooth, tooth * 0.6, h, ((r + tooth * 0.5) * math.cos(a),
                                                  (r + tooth * 0.5) * math.sin(a), 0.0),
                          _axis_angle_quat((0, 0, 1), a)))
    return tuple(geoms)


def _b_remote(p, rng):
    hx, hy, hz = p["hx"], p["hy"], p["hz"]
    body = _box(hx, hy, hz)
    ends = [_capsule(hz, hy - hz, (s * hx, 0.0, 0.0), _z_to((0, 1, 0))) for s in (-1, 1)]
    return (body, *ends)


def _b_can(p, rng):
    return (prism_geom(p["radius"], p["half_height"], sides=20),)


def _b_peg(p, rng):
    return (_box(p["half"], p["half"], p["half_length"]),)


def _b_bar(p, rng):
    return (_box(p["half_length"], p["half_width"], p["half_height"]),)


def _quat_rotate(q, v) -> np.ndarray:
    """Rotates vector ``v`` by the (w, x, y, z) quaternion ``q``."""
    return geometry.quat_rotate(np.asarray(q, float), np.asarray(v, float))


def geom_centroid(geom: GeomSpec) -> np.ndarray:
    """Centre of volume of a primitive in the body frame."""
    if geom.kind != "mesh":
        return np.asarray(geom.pos, float)
    import trimesh

    local = trimesh.Trimesh(np.asarray(geom.vertices)).convex_hull.center_mass
    return np.asarray(geom.pos, float) + _quat_rotate(geom.quat, local)


def recentre(geoms: tuple[GeomSpec, ...]) -> tuple[GeomSpec, ...]:
    """Shifts the geoms so that the body origin is their centre of volume (uniform density)."""
    from jaxgrasp.scene.build import geom_volume

    vol = np.array([geom_volume(g) for g in geoms])
    com = (vol[:, None] * np.stack([geom_centroid(g) for g in geoms])).sum(0) / vol.sum()
    return tuple(dataclasses.replace(g, pos=tuple(np.asarray(g.pos) - com)) for g in geoms)


def _f(name, sizes, mass, build, description, ferromagnetic=False, friction=0.9,
       sampled=True) -> Family:
    return Family(name, dict(sizes), mass, ferromagnetic, build, description, friction, sampled)


def _b_valve_housing(p, rng):
    return valve_housing_geoms()


_FAMILY_LIST = [
    _f("box", {"hx": (0.02, 0.05), "hy": (0.015, 0.04), "hz": (0.015, 0.04)}, (0.08, 0.4),
       _b_box, "cardboard box"),
    _f("cube", {"half": (0.015, 0.035)}, (0.05, 0.3), _b_cube, "cube"),
    _f("tall_box", {"hx": (0.015, 0.03), "hy": (0.015, 0.03), "hz": (0.05, 0.09)},
       (0.1, 0.4), _b_box, "tall box (cereal/juice box)"),
    _f("flat_box", {"hx": (0.04, 0.08), "hy": (0.03, 0.06), "hz": (0.008, 0.015)},
       (0.08, 0.3), _b_box, "flat box"),
    _f("metal_box", {"hx": (0.02, 0.04), "hy": (0.02, 0.035), "hz": (0.015, 0.03)},
       (0.2, 0.5), _b_box, "steel box", ferromagnetic=True, friction=0.6),
    _f("foam_block", {"hx": (0.03, 0.06), "hy": (0.02, 0.05), "hz": (0.02, 0.04)},
       (0.02, 0.06), _b_foam, "light foam block", friction=1.1),
    _f("book", {"hx": (0.07, 0.1), "hy": (0.05, 0.07), "hz": (0.008, 0.02)}, (0.2, 0.5),
       _b_book, "book"),
    _f("bar", {"half_length": (0.05, 0.09), "half_width": (0.008, 0.015),
               "half_height": (0.008, 0.015)}, (0.05, 0.25), _b_bar, "long square bar"),
    _f("peg", {"half": (0.008, 0.015), "half_length": (0.03, 0.05)}, (0.05, 0.12), _b_peg,
       "square peg"),
    _f("cylinder", {"radius": (0.02, 0.04), "half_height": (0.03, 0.07)}, (0.1, 0.45),
       _b_cylinder, "cylinder (16-sided prism)"),
    _f("small_cylinder", {"radius": (0.01, 0.02), "half_height": (0.02, 0.04)},
       (0.05, 0.12), _b_cylinder, "small cylinder"),
    _f("large_cylinder", {"radius": (0.04, 0.045), "half_height": (0.05, 0.08)},
       (0.3, 0.5), _b_cylinder, "large cylinder"),
    _f("can", {"radius": (0.028, 0.034), "half_height": (0.04, 0.06)}, (0.2, 0.4), _b_can,
       "tin can", ferromagnetic=True, friction=0.6),
    _f("sphere", {"radius": (0.02, 0.04)}, (0.05, 0.35), _b_sphere, "ball"),
    _f("capsule", {"radius": (0.012, 0.025), "half_length": (0.02, 0.05)}, (0.05, 0.25),
       _b_capsule, "capsule"),
    _f("marker", {"radius": (0.006, 0.009), "half_length": (0.05, 0.065)}, (0.05, 0.08),
       _b_marker, "marker pen (thin 12-sided prism + capsule cap)"),
    _f("mug", {"radius": (0.035, 0.045), "half_height": (0.04, 0.055), "wall": (0.004, 0.006),
               "handle_radius": (0.02, 0.03)}, (0.2, 0.4), _b_mug,
       "mug: 8 wall boxes, bottom disc, capsule handle"),
    _f("cup", {"radius": (0.03, 0.042), "half_height": (0.035, 0.055), "wall": (0.003, 0.005),
               "taper": (0.05, 0.15)}, (0.05, 0.2), _b_cup, "tapered cup without handle"),
    _f("bowl", {"radius": (0.05, 0.075), "half_height": (0.02, 0.035), "wall": (0.004, 0.006),
                "tilt": (0.5, 0.8)}, (0.1, 0.35), _b_bowl, "bowl: ring of tilted boxes"),
    _f("bottle", {"radius": (0.025, 0.035), "half_height": (0.08, 0.11),
                  "neck_ratio": (0.35, 0.5)}, (0.1, 0.5), _b_bottle,
       "bottle: prism body, frustum shoulder, prism neck"),
    _f("dome", {"radius": (0.05, 0.07), "wall": (0.004, 0.007)}, (0.15, 0.45), _b_dome,
       "helmet-like hollow half-shell"),
    _f("link", {"half_length": (0.04, 0.07), "radius": (0.012, 0.02),
                "housing": (0.015, 0.022)}, (0.15, 0.5), _b_link,
       "robot-arm-like link", ferromagnetic=True, friction=0.6),
    _f("l_bracket", {"leg_a": (0.025, 0.045), "leg_b": (0.02, 0.04),
                     "half_width": (0.01, 0.02), "thickness": (0.004, 0.008)}, (0.05, 0.2),
       _b_l_bracket, "steel L-bracket", ferromagnetic=True, friction=0.6),
    _f("u_bracket", {"half_span": (0.025, 0.04), "leg": (0.015, 0.03),
                     "half_width": (0.01, 0.02), "thickness": (0.004, 0.008)}, (0.06, 0.25),
       _b_u_bracket, "steel U-bracket", ferromagnetic=True, friction=0.6),
    _f("t_shape", {"bar": (0.03, 0.05), "stem": (0.025, 0.045), "half_width": (0.01, 0.02),
                   "thickness": (0.012, 0.02)}, (0.05, 0.25), _b_t_shape, "T-shaped block"),
    _f("flat_plate", {"hx": (0.04, 0.07), "hy": (0.03, 0.05), "thickness": (0.003, 0.006)},
       (0.08, 0.4), _b_plate, "steel plate", ferromagnetic=True, friction=0.6),
    _f("rock", {"radius": (0.025, 0.045), "aspect_y": (0.6, 1.0), "aspect_z": (0.5, 0.9),
                "points": (16, 40)}, (0.1, 0.5), _b_rock, "convex hull of <= 40 points"),
    _f("banana", {"bend_radius": (0.08, 0.12), "arc": (0.9, 1.3), "radius": (0.014, 0.02)},
       (0.1, 0.2), _b_banana, "curved chain of 4 capsules"),
    _f("torus", {"ring_radius": (0.03, 0.05), "tube_radius": (0.006, 0.012)}, (0.05, 0.2),
       _b_torus, "ring of 10 capsules"),
    _f("cross", {"arm": (0.03, 0.05), "half_width": (0.008, 0.015),
                 "thickness": (0.01, 0.02)}, (0.05, 0.2), _b_cross, "plus-shaped block"),
    _f("h_beam", {"half_length": (0.04, 0.07), "half_height": (0.015, 0.025),
                  "half_flange": (0.012, 0.02), "thickness": (0.003, 0.005)}, (0.15, 0.5),
       _b_h_beam, "steel H-beam section", ferromagnetic=True, friction=0.6),
    _f("dumbbell", {"half_length": (0.04, 0.06), "radius": (0.008, 0.012),
                    "end_radius": (0.02, 0.03)}, (0.2, 0.5), _b_dumbbell,
       "bar with two balls"),
    _f("hammer", {"handle_half_length": (0.06, 0.09), "handle_radius": (0.01, 0.014),
                  "head_half_length": (0.03, 0.045), "head_half_width": (0.012, 0.018)},
       (0.25, 0.5), _b_hammer, "capsule handle, box head", ferromagnetic=True),
    _f("spatula", {"handle_half_length": (0.05, 0.08), "handle_radius": (0.008, 0.012),
                   "blade_half_length": (0.03, 0.045), "blade_half_width": (0.025, 0.035)},
       (0.05, 0.15), _b_spatula, "capsule handle, flat blade"),
    _f("screwdriver", {"handle_half_length": (0.035, 0.05), "handle_radius": (0.012, 0.016),
                       "shaft_half_length": (0.04, 0.06), "shaft_radius": (0.003, 0.004)},
       (0.05, 0.15), _b_screwdriver, "octagonal handle, thin shaft"),
    _f("wedge", {"hx": (0.025, 0.045), "hy": (0.02, 0.04), "hz": (0.015, 0.03)},
       (0.05, 0.3), _b_wedge, "triangular wedge (mesh)"),
    _f("pyramid", {"half_height": (0.02, 0.04), "half_base": (0.025, 0.04)}, (0.05, 0.3),
       _b_pyramid, "square pyramid (mesh)"),
    _f("cone", {"radius": (0.025, 0.04), "half_height": (0.03, 0.05)}, (0.05, 0.3), _b_cone,
       "cone (mesh)"),
    _f("hex_prism", {"radius": (0.015, 0.03), "half_height": (0.01, 0.03)}, (0.05, 0.3),
       _b_hex, "hexagonal prism (nut-like)", ferromagnetic=True, friction=0.6),
    _f("tri_prism", {"radius": (0.02, 0.035), "half_length": (0.03, 0.06)}, (0.05, 0.3),
       _b_tri_prism, "triangular prism lying along x"),
    _f("egg", {"radius": (0.02, 0.028), "half_length": (0.028, 0.04)}, (0.05, 0.08),
       _b_egg, "egg (convex hull)"),
    _f("step_block", {"hx": (0.03, 0.05), "hy": (0.02, 0.04), "hz": (0.015, 0.03)},
       (0.08, 0.4), _b_step, "two-level step block"),
    _f("tube", {"radius": (0.02, 0.035), "half_length": (0.03, 0.06), "wall": (0.003, 0.005)},
       (0.05, 0.25), _b_tube, "open pipe section (8 boxes)", ferromagnetic=True,
       friction=0.6),
    _f("dish", {"radius": (0.05, 0.08), "thickness": (0.008, 0.015)}, (0.1, 0.4), _b_dish,
       "flat round dish (20-sided prism)"),
    _f("tray", {"hx": (0.06, 0.09), "hy": (0.045, 0.07), "rim": (0.01, 0.02),
                "thickness": (0.004, 0.006)}, (0.1, 0.35), _b_tray, "shallow open tray"),
    _f("bolt", {"head_radius": (0.01, 0.015), "head_half_height": (0.004, 0.006),
                "shaft_radius": (0.005, 0.007), "shaft_half_length": (0.02, 0.035)},
       (0.05, 0.1), _b_bolt, "hex-head bolt", ferromagnetic=True, friction=0.6),
    _f("pipe_elbow", {"radius": (0.01, 0.016), "half_length": (0.035, 0.055)}, (0.08, 0.3),
       _b_pipe_elbow, "90-degree elbow of two capsules", ferromagnetic=True, friction=0.6),
    _f("gear", {"radius": (0.025, 0.04), "half_height": (0.005, 0.012), "tooth": (0.006, 0.01)},
       (0.08, 0.35), _b_gear, "disc with 6 box teeth", ferromagnetic=True, friction=0.6),
    _f("remote", {"hx": (0.06, 0.08), "hy": (0.02, 0.028), "hz": (0.008, 0.012)},
       (0.08, 0.2), _b_remote, "remote control: box with rounded ends"),
    # seed 003's case study: fixed dimensions, cast iron (7200 kg/m^3 x 218 cm^3 = 1.7 kg)
    _f("valve_housing", {}, (1.7, 1.7), _b_valve_housing,
       "seed 003's valve housing: flange, bored body, two ports (12 convex pieces)",
       ferromagnetic=True, friction=0.6, sampled=False),
]

FAMILIES: dict[str, Family] = {f.name: f for f in _FAMILY_LIST}
"""Family name -> :class:`Family` (its ``sizes`` are the size ranges)."""

_PALETTE = np.array([
    [0.85, 0.33, 0.10], [0.93, 0.69, 0.13], [0.47, 0.67, 0.19], [0.30, 0.75, 0.93],
    [0.64, 0.08, 0.18], [0.49, 0.18, 0.56], [0.00, 0.45, 0.74], [0.75, 0.75, 0.20],
])
_OBJECT_KEYS = ("name", "mass", "friction", "rgba", "ferromagnetic")


def family_names() -> tuple[str, ...]:
    """The names of all families, sorted."""
    return tuple(sorted(FAMILIES))


def _check_family(family: str) -> Family:
    if not isinstance(family, str):
        raise TypeError(f"family must be a str, got {type(family).__name__}")
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r}; known: {', '.join(family_names())}")
    return FAMILIES[family]


def make_object(family: str, rng: np.random.Generator, **overrides) -> ObjectSpec:
    """Samples one object of ``family``.

    Args:
      family: a key of :data:`FAMILIES`.
      rng: the NumPy generator the sizes, mass and colour are drawn from.
      **overrides: fixed values for any size parameter of the family (``radius=0.03``) or
        for ``name``, ``mass``, ``friction``, ``rgba``, ``ferromagnetic``.

    Returns:
      The :class:`ObjectSpec` (<= :data:`MAX_GEOMS` geoms, mesh pieces <= 64 vertices).

    Raises:
      ValueError: unknown family or override name, or a non-positive size.
      TypeError: ``rng`` is not a ``numpy.random.Generator``.
    """
    fam = _check_family(family)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    unknown = sorted(set(overrides) - set(fam.sizes) - set(_OBJECT_KEYS))
    if unknown:
        raise ValueError(
            f"unknown override(s) {unknown} for family {family!r}; size parameters: "
            f"{sorted(fam.sizes)}, object fields: {list(_OBJECT_KEYS)}"
        )
    params = {}
    for key, (lo, hi) in fam.sizes.items():
        value = float(rng.uniform(lo, hi))  # always drawn, so overrides keep the stream
        if key in overrides:
            value = float(overrides[key])
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"override {key} must be a positive number, got {value!r}")
        params[key] = value
    mass = float(rng.uniform(*fam.mass))
    colour = _PALETTE[rng.integers(len(_PALETTE))] * rng.uniform(0.8, 1.0)
    geoms = recentre(fam.build(params, rng))
    if len(geoms) > MAX_GEOMS:
        raise AssertionError(f"family {family} built {len(geoms)} > {MAX_GEOMS} geoms")
    return ObjectSpec(
        name=str(overrides.get("name", family)),
        family=family,
        geoms=tuple(geoms),
        mass=float(overrides.get("mass", mass)),
        friction=float(overrides.get("friction", fam.friction)),
        ferromagnetic=bool(overrides.get("ferromagnetic", fam.ferromagnetic)),
        rgba=tuple(float(c) for c in overrides.get("rgba", (*colour, 1.0))),
    )
