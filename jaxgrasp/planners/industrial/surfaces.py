"""Object surfaces for the industrial planner (seed 003, Dini & Failli 2000, section 3-4).

An object is described by its surfaces: flat, curved (single curvature with constant radius,
convex or concave) and cylindrical (complete rotational surfaces, external like a peg or
internal like a hole), each with its technological attributes (roughness, holes or protruding
parts, material, accessibility). Descriptions come from two sources, as in the paper's Fig. 2:

* a YAML file (the paper's manual interactive input), :func:`load_object_yaml`;
* automatic extraction from a triangle mesh (the paper's "3D CAD model"),
  :func:`surfaces_from_mesh`: planar regions by normal clustering and face connectivity,
  cylinders and arcs by fitting an axis (normals) and a circle (centroids) to chains of thin
  facets whose normals vary.

Everything here is plain Python/NumPy (it runs once per object, outside jit). Lengths are
metres, areas square metres, angles radians.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon

__all__ = [
    "DISTRIBUTIONS",
    "IRREGULARITY_KINDS",
    "ROUGHNESS_LEVELS",
    "SURFACE_KINDS",
    "ObjectDescription",
    "Regularity",
    "Surface",
    "load_object_yaml",
    "match_surfaces",
    "object_from_dict",
    "surfaces_from_mesh",
]

SURFACE_KINDS = ("flat", "curved", "cylindrical")
IRREGULARITY_KINDS = ("none", "holes", "protrusions")
DISTRIBUTIONS = ("centred", "peripheral", "intermediate")
# Surface status -> the paper's p11 value in [0, 1] (section 5: "finished, roughed, etc.").
ROUGHNESS_LEVELS = {"ground": 1.0, "finished": 0.8, "machined": 0.6, "roughed": 0.4, "raw": 0.2}


def _vec(values: Any, name: str, n: int = 3) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {n} finite numbers, got {values!r}")
    return tuple(float(v) for v in arr)


def _unit(values: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(_vec(values, name))
    norm = np.linalg.norm(arr)
    if norm < 1e-12:
        raise ValueError(f"{name} must not be the zero vector")
    return tuple(float(v) for v in arr / norm)


@dataclasses.dataclass(frozen=True)
class Regularity:
    """Holes or protruding parts on a surface (the paper's p12 inputs).

    Attributes:
      kind: ``none``, ``holes`` or ``protrusions``.
      area_ratio: the paper's r = A_irr / A, the fraction of the surface covered, in [0, 1).
      count: number of irregularities.
      distribution: ``centred`` (mainly in the centre of the surface), ``peripheral``
        (mainly near the border) or ``intermediate`` (neither).
    """

    kind: str = "none"
    area_ratio: float = 0.0
    count: int = 0
    distribution: str = "intermediate"

    def __post_init__(self):
        if self.kind not in IRREGULARITY_KINDS:
            raise ValueError(f"regularity.kind must be one of {IRREGULARITY_KINDS}, "
                             f"got {self.kind!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"regularity.distribution must be one of {DISTRIBUTIONS}, "
                             f"got {self.distribution!r}")
        if not (0.0 <= self.area_ratio < 1.0):
            raise ValueError(f"regularity.area_ratio must be in [0, 1), got {self.area_ratio!r}")
        if self.count < 0:
            raise ValueError(f"regularity.count must be >= 0, got {self.count!r}")
        if self.kind == "none" and (self.count or self.area_ratio):
            raise ValueError("regularity.kind 'none' needs count 0 and area_ratio 0")


@dataclasses.dataclass(frozen=True)
class Surface:
    """One surface of an object (object frame).

    Attributes:
      id: the surface number (the paper's S_i; Fig. 8 numbers 1..16).
      kind: ``flat``, ``curved`` or ``cylindrical``.
      area: surface area (m^2); for curved and cylindrical surfaces the developed area.
      centroid: area centroid (3,).
      normal: flat: outward unit normal; curved: outward normal at the middle of the arc;
        cylindrical: unused (zeros).
      axis: curved/cylindrical: unit axis direction; flat: zeros.
      centre: curved/cylindrical: point on the axis at the middle of the axial extent.
      radius: curved/cylindrical: the paper's R; flat: 0.
      convex: curved: convex (True) or concave (False); cylindrical: external (True, a peg)
        or internal (False, a hole).
      length: curved/cylindrical: axial extent.
      arc_angle: curved: angular extent of the arc (rad, < 2 pi); cylindrical: 2 pi.
      boundary: flat: outer boundary polygon (V, 3) as nested tuples, counter-clockwise seen
        from outside; empty for curved/cylindrical (their outline follows from the fields).
      holes: flat: inner boundary polygons (holes through the surface).
      roughness: the paper's p11 in [0, 1] (see ``ROUGHNESS_LEVELS``).
      regularity: holes or protrusions (p12).
      ferromagnetic: whether the material is ferromagnetic (magnetic grippers, section 4.3).
      threaded: threaded surface (vacuum grippers discard it, section 4.4).
      porous: porous surface (vacuum grippers discard it).
      accessible: False for a surface resting on the workbench (Fig. 8's surface 6).
    """

    id: int
    kind: str
    area: float
    centroid: tuple[float, float, float]
    normal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 0.0)
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    convex: bool = True
    length: float = 0.0
    arc_angle: float = 0.0
    boundary: tuple[tuple[float, float, float], ...] = ()
    holes: tuple[tuple[tuple[float, float, float], ...], ...] = ()
    roughness: float = 0.6
    regularity: Regularity = Regularity()
    ferromagnetic: bool = False
    threaded: bool = False
    porous: bool = False
    accessible: bool = True

    def __post_init__(self):
        if self.kind not in SURFACE_KINDS:
            raise ValueError(f"surface {self.id}: kind must be one of {SURFACE_KINDS}, "
                             f"got {self.kind!r}")
        if not (self.area > 0):
            raise ValueError(f"surface {self.id}: area must be > 0, got {self.area!r}")
        if not (0.0 <= self.roughness <= 1.0):
            raise ValueError(f"surface {self.id}: roughness must be in [0, 1], "
                             f"got {self.roughness!r}")
        object.__setattr__(self, "centroid", _vec(self.centroid, f"surface {self.id}: centroid"))
        if self.kind == "flat":
            object.__setattr__(self, "normal", _unit(self.normal, f"surface {self.id}: normal"))
            pts = np.asarray(self.boundary, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
                raise ValueError(f"surface {self.id}: a flat surface needs a boundary polygon "
                                 f"of >= 3 points (V, 3), got shape {pts.shape}")
            object.__setattr__(self, "boundary", tuple(tuple(map(float, p)) for p in pts))
            object.__setattr__(self, "holes", tuple(
                tuple(tuple(map(float, p)) for p in np.asarray(h, dtype=float))
                for h in self.holes))
        else:
            object.__setattr__(self, "axis", _unit(self.axis, f"surface {self.id}: axis"))
            object.__setattr__(self, "centre", _vec(self.centre, f"surface {self.id}: centre"))
            if not (self.radius > 0 and self.length > 0):
                raise ValueError(f"surface {self.id}: a {self.kind} surface needs radius > 0 "
                                 f"and length > 0, got {self.radius!r}, {self.length!r}")
            if self.kind == "cylindrical":
                object.__setattr__(self, "arc_angle", 2 * math.pi)
            else:
                if not (0 < self.arc_angle < 2 * math.pi):
                    raise ValueError(f"surface {self.id}: a curved surface needs 0 < arc_angle "
                                     f"< 2 pi, got {self.arc_angle!r}")
                object.__setattr__(self, "normal", _unit(self.normal,
                                                         f"surface {self.id}: normal"))

    @property
    def external(self) -> bool:
        """Convex curved or external cylindrical surface."""
        return self.convex

    def plane_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors spanning a flat surface's plane."""
        return _basis(np.asarray(self.normal))

    def polygon_2d(self) -> tuple[Polygon, np.ndarray, np.ndarray, np.ndarray]:
        """A flat surface as a shapely polygon in its plane; returns (polygon, origin, e1, e2)."""
        e1, e2 = self.plane_basis()
        origin = np.asarray(self.centroid)
        to2 = lambda pts: [((p - origin) @ e1, (p - origin) @ e2) for p in np.asarray(pts)]
        poly = Polygon(to2(self.boundary), [to2(h) for h in self.holes])
        return poly.buffer(0), origin, e1, e2


def _basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, ref)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


@dataclasses.dataclass(frozen=True)
class ObjectDescription:
    """An object as the industrial planner sees it (object frame = world frame at rest).

    Attributes:
      name: identifier.
      surfaces: its surfaces.
      centre_of_gravity: (3,) metres.
      gravity: unit gravity direction (3,), default (0, 0, -1).
      assembly_point: a point on the assembly axis (3,).
      assembly_direction: unit assembly (insertion) direction (3,).
      mass: kg (used by the simulator labels).
    """

    name: str
    surfaces: tuple[Surface, ...]
    centre_of_gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity: tuple[float, float, float] = (0.0, 0.0, -1.0)
    assembly_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    assembly_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    mass: float = 0.2

    def __post_init__(self):
        if not self.surfaces:
            raise ValueError(f"object {self.name!r}: needs at least one surface")
        ids = [s.id for s in self.surfaces]
        if len(set(ids)) != len(ids):
            raise ValueError(f"object {self.name!r}: surface ids must be unique, got {ids}")
        object.__setattr__(self, "centre_of_gravity",
                           _vec(self.centre_of_gravity, "centre_of_gravity"))
        object.__setattr__(self, "gravity", _unit(self.gravity, "gravity"))
        object.__setattr__(self, "assembly_point", _vec(self.assembly_point, "assembly_point"))
        object.__setattr__(self, "assembly_direction",
                           _unit(self.assembly_direction, "assembly_direction"))
        if not (self.mass > 0):
            raise ValueError(f"object {self.name!r}: mass must be > 0, got {self.mass!r}")

    def surface(self, surface_id: int) -> Surface:
        """The surface with this id."""
        for s in self.surfaces:
            if s.id == surface_id:
                return s
        raise KeyError(f"object {self.name!r} has no surface {surface_id}")


# ----------------------------------------------------------------------------- YAML input

_SURFACE_KEYS = {f.name for f in dataclasses.fields(Surface)}
_OBJECT_KEYS = {"name", "surfaces", "centre_of_gravity", "gravity", "assembly_point",
                "assembly_direction", "mass", "units", "defaults"}


def _roughness(value: Any, where: str) -> float:
    if isinstance(value, str):
        if value not in ROUGHNESS_LEVELS:
            raise ValueError(f"{where}: roughness {value!r} is not one of "
                             f"{sorted(ROUGHNESS_LEVELS)} (or a number in [0, 1])")
        return ROUGHNESS_LEVELS[value]
    return float(value)


def _surface_from_dict(data: dict, defaults: dict, scale: float, where: str) -> Surface:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: each surface must be a mapping, got {type(data).__name__}")
    merged = {**defaults, **data}
    unknown = sorted(set(merged) - _SURFACE_KEYS)
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; known: {sorted(_SURFACE_KEYS)}")
    for key in ("id", "kind", "centroid"):
        if key not in merged:
            raise ValueError(f"{where}: missing key {key!r}")
    kind = merged["kind"]
    sid = merged["id"]
    where = f"{where} (id {sid})"
    out = dict(merged)
    for key in ("centroid", "centre"):
        if key in out:
            out[key] = tuple(scale * v for v in _vec(out[key], f"{where}: {key}"))
    for key in ("radius", "length"):
        if key in out:
            out[key] = scale * float(out[key])
    if "arc_angle" in out:
        out["arc_angle"] = math.radians(float(out["arc_angle"]))  # YAML in degrees
    if "boundary" in out:
        out["boundary"] = tuple(tuple(scale * v for v in _vec(p, f"{where}: boundary point"))
                                for p in out["boundary"])
    if "holes" in out:
        out["holes"] = tuple(tuple(tuple(scale * v for v in _vec(p, f"{where}: hole point"))
                                   for p in h) for h in out["holes"])
    if "roughness" in out:
        out["roughness"] = _roughness(out["roughness"], where)
    reg = out.get("regularity", {})
    if isinstance(reg, dict):
        try:
            out["regularity"] = Regularity(**reg)
        except TypeError as e:
            raise ValueError(f"{where}: bad regularity {reg!r}: {e}") from e
    if "area" in out:
        out["area"] = scale * scale * float(out["area"])
    else:
        out["area"] = _derived_area(kind, out, where)
    try:
        return Surface(**out)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from e


def _derived_area(kind: str, s: dict, where: str) -> float:
    if kind == "flat":
        if "boundary" not in s or "normal" not in s:
            raise ValueError(f"{where}: a flat surface needs 'boundary' and 'normal'")
        n = np.asarray(_unit(s["normal"], f"{where}: normal"))
        e1, e2 = _basis(n)
        to2 = lambda pts: [(np.dot(p, e1), np.dot(p, e2)) for p in np.asarray(pts, dtype=float)]
        poly = Polygon(to2(s["boundary"]), [to2(h) for h in s.get("holes", ())])
        return float(poly.buffer(0).area)
    if "radius" not in s or "length" not in s:
        raise ValueError(f"{where}: a {kind} surface needs 'radius' and 'length'")
    angle = 2 * math.pi if kind == "cylindrical" else s.get("arc_angle", 0.0)
    return float(angle * s["radius"] * s["length"])


def object_from_dict(data: dict, *, source: str = "object") -> ObjectDescription:
    """An :class:`ObjectDescription` from a mapping (the parsed YAML).

    Keys: ``name``, ``units`` (``m`` or ``mm``; lengths are scaled to metres), ``defaults``
    (surface fields shared by all surfaces), ``surfaces`` (a list of surface mappings with the
    :class:`Surface` fields; ``arc_angle`` in degrees; ``roughness`` a number or one of
    ``ROUGHNESS_LEVELS``; ``area`` optional, derived from the boundary or radius and length),
    ``centre_of_gravity``, ``gravity``, ``assembly_point``, ``assembly_direction``, ``mass``.

    Raises:
      ValueError: naming the file, the surface and the key, for any missing or bad field.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{source}: must hold a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - _OBJECT_KEYS)
    if unknown:
        raise ValueError(f"{source}: unknown keys {unknown}; known: {sorted(_OBJECT_KEYS)}")
    units = data.get("units", "m")
    if units not in ("m", "mm"):
        raise ValueError(f"{source}: units must be 'm' or 'mm', got {units!r}")
    scale = 1e-3 if units == "mm" else 1.0
    surfaces = data.get("surfaces")
    if not isinstance(surfaces, list) or not surfaces:
        raise ValueError(f"{source}: 'surfaces' must be a non-empty list")
    defaults = data.get("defaults", {}) or {}
    if not isinstance(defaults, dict):
        raise ValueError(f"{source}: 'defaults' must be a mapping")
    parsed = tuple(_surface_from_dict(s, defaults, scale, f"{source}: surfaces[{i}]")
                   for i, s in enumerate(surfaces))
    point = lambda key: tuple(scale * v for v in _vec(data.get(key, (0, 0, 0)),
                                                      f"{source}: {key}"))
    try:
        return ObjectDescription(
            name=str(data.get("name", Path(source).stem)),
            surfaces=parsed,
            centre_of_gravity=point("centre_of_gravity"),
            gravity=data.get("gravity", (0.0, 0.0, -1.0)),
            assembly_point=point("assembly_point"),
            assembly_direction=data.get("assembly_direction", (0.0, 0.0, -1.0)),
            mass=float(data.get("mass", 0.2)),
        )
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from e


def load_object_yaml(path: str | Path) -> ObjectDescription:
    """Reads an object description from a YAML file (see :func:`object_from_dict`).

    Raises:
      FileNotFoundError: no such file.
      ValueError: malformed YAML or bad fields (the message names the file and the field).
    """
    from jaxgrasp.config import load_yaml

    path = Path(path)
    data = load_yaml(path, what="object")  # the one YAML loader: names the argument and the file
    return object_from_dict(data, source=str(path))


# ----------------------------------------------------------------------- mesh extraction

def _components(num: int, edges: np.ndarray) -> np.ndarray:
    """Connected-component label per node of an undirected graph."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(edges) == 0:
        return np.arange(num)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(num, num))
    return connected_components(graph, directed=False)[1]


def _distribution(holes_centroid_offsets: np.ndarray, equivalent_radius: float) -> str:
    """Classify where irregularities lie: centred, peripheral or intermediate."""
    mean_offset = float(np.mean(holes_centroid_offsets)) / max(equivalent_radius, 1e-12)
    if mean_offset < 0.3:
        return "centred"
    if mean_offset > 0.65:
        return "peripheral"
    return "intermediate"


def _flat_from_faces(mesh, faces: np.ndarray, sid: int, defaults: dict) -> Surface:
    """A flat surface from a set of coplanar mesh faces (union of their triangles)."""
    areas = mesh.area_faces[faces]
    normal = np.sum(mesh.face_normals[faces] * areas[:, None], 0)
    normal /= np.linalg.norm(normal)
    tri = mesh.triangles[faces]
    centroid = np.sum(tri.mean(1) * areas[:, None], 0) / areas.sum()
    e1, e2 = _basis(normal)
    tri2 = np.stack([(tri - centroid) @ e1, (tri - centroid) @ e2], -1)
    poly = shapely.unary_union([Polygon(t) for t in tri2 if Polygon(t).area > 0])
    if poly.geom_type != "Polygon":  # touching pieces: keep the largest
        poly = max(poly.geoms, key=lambda g: g.area)
    poly = shapely.geometry.polygon.orient(poly.simplify(1e-7), 1.0)
    lift = lambda ring: tuple(tuple(map(float, centroid + x * e1 + y * e2))
                              for x, y in np.asarray(ring.coords)[:-1])
    holes = [Polygon(r) for r in poly.interiors]
    reg = Regularity()
    if holes:
        outer_area = Polygon(poly.exterior).area
        ratio = min(sum(h.area for h in holes) / outer_area, 0.99)
        c0 = np.asarray(Polygon(poly.exterior).centroid.coords[0])
        offsets = np.array([np.linalg.norm(np.asarray(h.centroid.coords[0]) - c0)
                            for h in holes])
        reg = Regularity("holes", ratio, len(holes),
                         _distribution(offsets, math.sqrt(outer_area / math.pi)))
    return Surface(id=sid, kind="flat", area=float(poly.area), centroid=tuple(centroid),
                   normal=tuple(normal), boundary=lift(poly.exterior),
                   holes=tuple(lift(r) for r in poly.interiors), regularity=reg, **defaults)


def _fit_circle(points2: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Algebraic (Kasa) circle fit; returns (centre, radius, rms residual)."""
    a = np.column_stack([2 * points2, np.ones(len(points2))])
    b = np.sum(points2 ** 2, 1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = sol[:2]
    radius = math.sqrt(max(sol[2] + centre @ centre, 0.0))
    resid = np.sqrt(np.mean((np.linalg.norm(points2 - centre, axis=1) - radius) ** 2))
    return centre, radius, float(resid)


def _round_from_faces(mesh, faces: np.ndarray, sid: int, defaults: dict) -> Surface | None:
    """A curved or cylindrical surface fitted to a chain of facets; None if it is no arc."""
    normals = mesh.face_normals[faces]
    areas = mesh.area_faces[faces]
    # The axis is the direction most orthogonal to all normals.
    _, _, vt = np.linalg.svd(normals * np.sqrt(areas)[:, None], full_matrices=False)
    axis = vt[-1] / np.linalg.norm(vt[-1])
    if np.max(np.abs(normals @ axis)) > 0.2:
        return None  # not a single-curvature surface about one axis
    e1, e2 = _basis(axis)
    verts = mesh.vertices[np.unique(mesh.faces[faces])]
    p2 = np.stack([verts @ e1, verts @ e2], -1)
    c2, radius, resid = _fit_circle(p2)
    if radius <= 0 or resid > 0.05 * radius:
        return None
    along = verts @ axis
    lo, hi = float(along.min()), float(along.max())
    centre = c2[0] * e1 + c2[1] * e2 + 0.5 * (lo + hi) * axis
    tri_c = mesh.triangles_center[faces]
    radial = tri_c - centre
    radial -= (radial @ axis)[:, None] * axis
    convex = float(np.sum(np.sum(radial * normals, 1) * areas)) > 0
    angles = np.arctan2(normals @ e2, normals @ e1)
    order = np.unique(np.round(angles, 4))  # facets of stacked bands share their normals
    gaps = np.diff(np.concatenate([order, order[:1] + 2 * math.pi]))
    step = 2 * math.pi / max(len(order), 1)
    coverage = 2 * math.pi - float(gaps.max()) + (float(np.median(gaps)) if len(gaps) else step)
    area = float(areas.sum())
    centroid = np.sum(tri_c * areas[:, None], 0) / areas.sum()
    common = dict(id=sid, area=area, centroid=tuple(centroid), axis=tuple(axis),
                  centre=tuple(centre), radius=radius, convex=convex, length=hi - lo, **defaults)
    if float(gaps.max()) < 3 * float(np.median(gaps)) + 1e-9 and coverage > 1.9 * math.pi:
        return Surface(kind="cylindrical", **common)
    mid_gap = int(np.argmax(gaps))
    mid_angle = order[(mid_gap + 1) % len(order)] + 0.5 * (2 * math.pi - gaps[mid_gap])
    mid_normal = math.cos(mid_angle) * e1 + math.sin(mid_angle) * e2
    return Surface(kind="curved", normal=tuple(mid_normal),
                   arc_angle=min(coverage, 2 * math.pi - 1e-3), **common)


def surfaces_from_mesh(
    mesh,
    *,
    name: str = "mesh",
    planar_tolerance_deg: float = 0.5,
    smooth_tolerance_deg: float = 30.0,
    strip_fraction: float = 0.1,
    min_area: float = 1e-6,
    workbench_tolerance: float = 1e-4,
    gravity: tuple[float, float, float] = (0.0, 0.0, -1.0),
    centre_of_gravity: tuple[float, float, float] | None = None,
    assembly_point: tuple[float, float, float] | None = None,
    assembly_direction: tuple[float, float, float] = (0.0, 0.0, -1.0),
    surface_defaults: dict | None = None,
    mass: float = 0.2,
) -> ObjectDescription:
    """Extracts flat, curved and cylindrical surfaces from a triangle mesh.

    1. Planar regions: connected components of faces whose neighbours' normals agree within
       ``planar_tolerance_deg`` (normal clustering along face adjacency).
    2. A planar region smaller than ``strip_fraction`` of the smooth group it belongs to
       (regions joined by edges bent less than ``smooth_tolerance_deg``) is a facet of a
       tessellated round surface. Connected chains of such facets get an axis (the direction
       orthogonal to their normals, by SVD) and a circle (Kasa fit of the vertices projected
       along the axis); full angular coverage gives a cylindrical surface, otherwise a curved
       arc; the sign of normal . radial gives convex/external or concave/internal.
    3. Flat surfaces get their boundary polygon and holes (shapely union of the triangles);
       holes give the regularity (count, area ratio, distribution).
    4. A flat surface facing along gravity at the lowest point of the mesh rests on the
       workbench and is marked not accessible.

    Tessellated curves need at least about 16 segments per full turn.

    Args:
      mesh: a ``trimesh.Trimesh`` (metres, object at rest on the workbench plane z = min z).
      name: object name.
      planar_tolerance_deg, smooth_tolerance_deg, strip_fraction, min_area: segmentation
        tolerances (see above); regions below ``min_area`` m^2 are dropped.
      gravity, centre_of_gravity, assembly_point, assembly_direction: object context; the
        centre of gravity defaults to the mesh's centre of mass (the assembly point too).
      surface_defaults: surface fields applied to every surface (roughness, ferromagnetic...).
      mass: object mass (kg).
    Returns:
      An :class:`ObjectDescription` with surfaces numbered 1.. in order of decreasing area.
    """
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) < 4:
        raise ValueError(f"mesh must have at least 4 faces, got {len(mesh.faces)}")
    defaults = dict(surface_defaults or {})
    if "roughness" in defaults:
        defaults["roughness"] = _roughness(defaults["roughness"], "surface_defaults")
    if "regularity" in defaults:
        raise ValueError("surface_defaults must not set regularity (it is measured)")
    normals = mesh.face_normals
    adj = mesh.face_adjacency
    cos_adj = np.einsum("ij,ij->i", normals[adj[:, 0]], normals[adj[:, 1]])
    planar_edges = adj[cos_adj > math.cos(math.radians(planar_tolerance_deg))]
    region = _components(len(mesh.faces), planar_edges)
    num_regions = region.max() + 1
    region_area = np.bincount(region, weights=mesh.area_faces, minlength=num_regions)
    smooth = adj[cos_adj > math.cos(math.radians(smooth_tolerance_deg))]
    smooth_pairs = np.unique(np.sort(region[smooth], 1), axis=0)
    smooth_pairs = smooth_pairs[smooth_pairs[:, 0] != smooth_pairs[:, 1]]
    group = _components(num_regions, smooth_pairs)
    group_area = np.bincount(group, weights=region_area)
    is_strip = (region_area < strip_fraction * group_area[group]) & (
        np.bincount(smooth_pairs.ravel(), minlength=num_regions) >= 1)
    strip_pairs = smooth_pairs[is_strip[smooth_pairs[:, 0]] & is_strip[smooth_pairs[:, 1]]]
    chain = _components(num_regions, strip_pairs)
    surfaces: list[tuple[float, str, np.ndarray]] = []
    flat_regions = [r for r in range(num_regions) if not is_strip[r]]
    for r in flat_regions:
        surfaces.append((region_area[r], "flat", np.flatnonzero(region == r)))
    for c in np.unique(chain[is_strip]):
        members = np.flatnonzero(is_strip & (chain == c))
        faces = np.flatnonzero(np.isin(region, members))
        if len(members) < 3:  # too short to fit: keep its facets as flat pieces
            for r in members:
                surfaces.append((region_area[r], "flat", np.flatnonzero(region == r)))
            continue
        surfaces.append((float(mesh.area_faces[faces].sum()), "round", faces))
    surfaces.sort(key=lambda s: -s[0])
    z_min = float(mesh.vertices[:, 2].min())
    g = np.asarray(_unit(gravity, "gravity"))
    out: list[Surface] = []
    for area, kind, faces in surfaces:
        if area < min_area:
            continue
        sid = len(out) + 1
        if kind == "flat":
            surf = _flat_from_faces(mesh, faces, sid, defaults)
            on_bench = (np.dot(surf.normal, g) > 0.99 and
                        float(np.max(mesh.triangles[faces][..., 2])) < z_min + workbench_tolerance)
            if on_bench:
                surf = dataclasses.replace(surf, accessible=False)
        else:
            surf = _round_from_faces(mesh, faces, sid, defaults)
            if surf is None:
                continue
        out.append(surf)
    com = np.asarray(mesh.center_mass if centre_of_gravity is None else centre_of_gravity)
    return ObjectDescription(
        name=name, surfaces=tuple(out), centre_of_gravity=tuple(map(float, com)),
        gravity=tuple(g), assembly_point=tuple(map(float, com if assembly_point is None
                                                   else assembly_point)),
        assembly_direction=assembly_direction, mass=mass)


def match_surfaces(extracted: ObjectDescription, reference: ObjectDescription,
                   *, tolerance: float = 0.01) -> dict[int, int]:
    """Maps extracted surface ids to reference ids (same kind, nearest centroid and direction).

    Args:
      extracted, reference: two descriptions of the same object.
      tolerance: largest centroid distance (m) for a match.
    Returns:
      ``{extracted_id: reference_id}`` for every extracted surface that has a match.
    """
    mapping: dict[int, int] = {}
    for s in extracted.surfaces:
        best, best_cost = None, tolerance
        for r in reference.surfaces:
            if r.kind != s.kind or r.convex != s.convex or r.id in mapping.values():
                continue
            direction = s.normal if s.kind == "flat" else s.axis
            ref_dir = r.normal if r.kind == "flat" else r.axis
            cos = abs(float(np.dot(direction, ref_dir))) if s.kind != "flat" else float(
                np.dot(direction, ref_dir))
            if cos < 0.95:
                continue
            cost = float(np.linalg.norm(np.subtract(s.centroid, r.centroid)))
            if cost < best_cost:
                best, best_cost = r.id, cost
        if best is not None:
            mapping[s.id] = best
    return mapping
