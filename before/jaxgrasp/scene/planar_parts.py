"""Planar parts for the seed 000 planner: polygons, binary images and extruded prisms.

A :class:`PlanarPart` is a polygon (with holes) in its own frame, metres, with its centre of
area at the origin. Families follow the paper's three classes and more: convex polygons
(square block, rectangle, hexagon), straight concave polygons (L and U brackets, a T flange),
curved concave shapes (crescent, C-shape, peanut) and parts with holes (plate with holes, washer).

- :func:`rasterize` draws a part into a binary image (``cv2.fillPoly`` with sub-pixel
  coordinates). Pixel (row, col) has its centre at part coordinates
  ``x = (col - (W - 1) / 2) * resolution``, ``y = ((H - 1) / 2 - row) * resolution``
  (image up is +y), after rotating the part by ``yaw`` about its origin;
  :func:`image_origin` gives the (x, y) of pixel (0, 0) for :func:`quadtree.lift_to_3d`.
- :func:`extrude` gives the simulator's :class:`ObjectSpec`: the prism of the given
  thickness, centred on the origin (z from -t/2 to t/2), as convex pieces (a constrained
  Delaunay triangulation merged greedily into convex polygons, Hertel-Mehlhorn style; an
  axis-aligned rectangle piece becomes an exact box, any other piece a convex mesh of at most
  64 vertices). :func:`prism_mesh` is the same prism as one watertight ``trimesh.Trimesh``.
- :func:`sample_part` draws a random part from an explicit ``np.random.Generator``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import cv2
import numpy as np
import shapely
import trimesh
from shapely import affinity
from shapely.geometry import Polygon, box

from jaxgrasp.scene.spec import GeomSpec, ObjectSpec

__all__ = [
    "FAMILIES",
    "PlanarPart",
    "c_shape",
    "convex_pieces",
    "crescent",
    "extrude",
    "hexagon",
    "image_origin",
    "l_bracket",
    "make_part",
    "peanut",
    "plate_with_holes",
    "prism_mesh",
    "rasterize",
    "rectangle",
    "sample_part",
    "square",
    "t_flange",
    "u_bracket",
    "washer",
]

_CIRCLE_SEGMENTS = 32  # segments of a full circle
_MAX_RING = 32  # vertices of a convex piece's ring (a prism of <= 64 vertices)


@dataclasses.dataclass(frozen=True)
class PlanarPart:
    """A planar part: a polygon with holes, metres, centre of area at the origin.

    Attributes:
      name: identifier.
      family: the family it belongs to (a key of :data:`FAMILIES`).
      exterior: counter-clockwise outer ring ((x, y), ...), not closed.
      holes: clockwise inner rings.
    """

    name: str
    family: str
    exterior: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()

    @property
    def polygon(self) -> Polygon:
        return Polygon(self.exterior, self.holes)

    @property
    def area(self) -> float:
        return float(self.polygon.area)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(min x, min y, max x, max y)."""
        return tuple(float(v) for v in self.polygon.bounds)


def _ring(coords) -> tuple[tuple[float, float], ...]:
    pts = np.asarray(coords, float)[:-1]  # shapely rings repeat the first point
    return tuple((float(x), float(y)) for x, y in pts)


def _from_polygon(name: str, family: str, poly) -> PlanarPart:
    """A part from a shapely polygon: oriented, centred on its centre of area."""
    if poly.geom_type != "Polygon" or poly.is_empty or not poly.is_valid or poly.area <= 0:
        raise ValueError(f"part {name!r}: not a single valid polygon ({poly.geom_type})")
    c = poly.centroid
    poly = shapely.geometry.polygon.orient(affinity.translate(poly, -c.x, -c.y), 1.0)
    return PlanarPart(name=name, family=family, exterior=_ring(poly.exterior.coords),
                      holes=tuple(_ring(h.coords) for h in poly.interiors))


def _positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value!r}")


def _circle(radius: float, centre=(0.0, 0.0), segments: int = _CIRCLE_SEGMENTS) -> Polygon:
    t = np.arange(segments) * 2 * np.pi / segments
    return Polygon(np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], 1))


def square(*, side: float = 0.05) -> PlanarPart:
    """A square block of the given side (straight convex)."""
    _positive(side=side)
    return _from_polygon("square", "square", box(0, 0, side, side))


def rectangle(*, length: float = 0.07, width: float = 0.04) -> PlanarPart:
    """A rectangle ``length`` along x by ``width`` along y (straight convex)."""
    _positive(length=length, width=width)
    return _from_polygon("rectangle", "rectangle", box(0, 0, length, width))


def hexagon(*, radius: float = 0.03) -> PlanarPart:
    """A regular hexagon of circumradius ``radius`` (straight convex)."""
    _positive(radius=radius)
    return _from_polygon("hexagon", "hexagon", _circle(radius, segments=6))


def l_bracket(*, length: float = 0.08, height: float = 0.06, arm: float = 0.02) -> PlanarPart:
    """An L bracket: legs of ``length`` (x) and ``height`` (y), both ``arm`` wide."""
    _positive(length=length, height=height, arm=arm)
    if arm >= min(length, height):
        raise ValueError("arm must be smaller than length and height")
    poly = Polygon([(0, 0), (length, 0), (length, arm), (arm, arm), (arm, height), (0, height)])
    return _from_polygon("l_bracket", "l_bracket", poly)


def u_bracket(*, width: float = 0.07, height: float = 0.06, arm: float = 0.018) -> PlanarPart:
    """A U bracket: base ``width`` long, two uprights ``height`` tall, all ``arm`` wide."""
    _positive(width=width, height=height, arm=arm)
    if 2 * arm >= width or arm >= height:
        raise ValueError("arm must be below width / 2 and height")
    poly = Polygon([(0, 0), (width, 0), (width, height), (width - arm, height),
                    (width - arm, arm), (arm, arm), (arm, height), (0, height)])
    return _from_polygon("u_bracket", "u_bracket", poly)


def t_flange(*, length: float = 0.08, flange: float = 0.02, web: float = 0.02,
             depth: float = 0.05) -> PlanarPart:
    """A T-profile flange: a bar ``length`` x ``flange`` on a web ``web`` wide, ``depth`` long."""
    _positive(length=length, flange=flange, web=web, depth=depth)
    if web >= length:
        raise ValueError("web must be narrower than length")
    x0, x1 = (length - web) / 2, (length + web) / 2
    poly = Polygon([(x0, 0), (x1, 0), (x1, depth), (length, depth), (length, depth + flange),
                    (0, depth + flange), (0, depth), (x0, depth)])
    return _from_polygon("t_flange", "t_flange", poly)


def crescent(*, radius: float = 0.035, offset: float = 0.025,
             inner: float | None = None) -> PlanarPart:
    """A crescent: a disc minus a disc of radius ``inner`` (default ``radius``) shifted in x."""
    inner = radius if inner is None else inner
    _positive(radius=radius, offset=offset, inner=inner)
    poly = _circle(radius).difference(_circle(inner, (offset, 0.0)))
    if poly.geom_type != "Polygon":
        raise ValueError("crescent: offset and inner radius must leave one piece")
    return _from_polygon("crescent", "crescent", poly.simplify(1e-6))


def c_shape(*, outer: float = 0.035, inner: float = 0.02, gap: float = 1.2) -> PlanarPart:
    """A C-shape: an annulus (radii ``outer`` > ``inner``) with a gap of ``gap`` radians."""
    _positive(outer=outer, inner=inner, gap=gap)
    if inner >= outer or gap >= 2 * np.pi:
        raise ValueError("c_shape needs inner < outer and gap < 2 pi")
    n = _CIRCLE_SEGMENTS
    t = np.linspace(gap / 2, 2 * np.pi - gap / 2, n)
    outer_pts = np.stack([outer * np.cos(t), outer * np.sin(t)], 1)
    inner_pts = np.stack([inner * np.cos(t[::-1]), inner * np.sin(t[::-1])], 1)
    return _from_polygon("c_shape", "c_shape", Polygon(np.concatenate([outer_pts, inner_pts])))


def peanut(*, radius: float = 0.018, spacing: float = 0.032, fillet: float = 0.004) -> PlanarPart:
    """Two discs of ``radius`` whose centres are ``spacing`` apart, joined by a filleted waist
    (curved concave)."""
    _positive(radius=radius, spacing=spacing, fillet=fillet)
    if spacing >= 2 * radius + fillet or spacing <= 0.2 * radius:
        raise ValueError("peanut needs 0.2 radius < spacing < 2 radius + fillet")
    lobes = _circle(radius, (-spacing / 2, 0.0)).union(_circle(radius, (spacing / 2, 0.0)))
    poly = lobes.buffer(fillet, quad_segs=4).buffer(-fillet, quad_segs=4).simplify(2e-4)
    return _from_polygon("peanut", "peanut", poly)


def plate_with_holes(*, length: float = 0.08, width: float = 0.05, hole: float = 0.006,
                     holes: int = 2) -> PlanarPart:
    """A rectangular plate with ``holes`` round holes of radius ``hole`` along its length."""
    _positive(length=length, width=width, hole=hole)
    if holes < 1 or 2 * hole * holes >= length or 2 * hole >= width:
        raise ValueError("plate_with_holes: the holes must fit in the plate")
    poly = box(0, 0, length, width)
    for i in range(holes):
        x = length * (i + 0.5) / holes
        poly = poly.difference(_circle(hole, (x, width / 2), 16))
    return _from_polygon("plate_with_holes", "plate_with_holes", poly)


def washer(*, outer: float = 0.03, inner: float = 0.012) -> PlanarPart:
    """A washer: a disc of radius ``outer`` with a central hole of radius ``inner``."""
    _positive(outer=outer, inner=inner)
    if inner >= outer:
        raise ValueError("washer needs inner < outer")
    return _from_polygon("washer", "washer", _circle(outer).difference(_circle(inner)))


def _uniform(lo, hi):
    return lambda rng: float(rng.uniform(lo, hi))


# family -> (factory, {argument: sampler}); sizes fit a 9 cm stroke in at least one direction.
FAMILIES: dict[str, tuple[Callable[..., PlanarPart], dict[str, Callable]]] = {
    "square": (square, {"side": _uniform(0.03, 0.07)}),
    "rectangle": (rectangle, {"length": _uniform(0.05, 0.11), "width": _uniform(0.025, 0.06)}),
    "hexagon": (hexagon, {"radius": _uniform(0.018, 0.038)}),
    "l_bracket": (l_bracket, {"length": _uniform(0.05, 0.1), "height": _uniform(0.04, 0.08),
                              "arm": _uniform(0.015, 0.03)}),
    "u_bracket": (u_bracket, {"width": _uniform(0.06, 0.09), "height": _uniform(0.04, 0.07),
                              "arm": _uniform(0.015, 0.025)}),
    "t_flange": (t_flange, {"length": _uniform(0.05, 0.09), "flange": _uniform(0.015, 0.03),
                            "web": _uniform(0.015, 0.03), "depth": _uniform(0.03, 0.05)}),
    "peanut": (peanut, {"radius": _uniform(0.014, 0.026), "spacing": _uniform(0.02, 0.036)}),
    "crescent": (crescent, {"radius": _uniform(0.025, 0.04), "offset": _uniform(0.018, 0.028)}),
    "c_shape": (c_shape, {"outer": _uniform(0.025, 0.04), "inner": _uniform(0.012, 0.02),
                          "gap": _uniform(0.8, 1.6)}),
    "plate_with_holes": (plate_with_holes, {"length": _uniform(0.06, 0.1),
                                            "width": _uniform(0.035, 0.06),
                                            "hole": _uniform(0.004, 0.008),
                                            "holes": lambda rng: int(rng.integers(1, 4))}),
    "washer": (washer, {"outer": _uniform(0.02, 0.04), "inner": _uniform(0.006, 0.012)}),
}


def make_part(family: str, **sizes: float) -> PlanarPart:
    """A part of ``family`` with the given sizes (the factory's defaults otherwise)."""
    if family not in FAMILIES:
        raise ValueError(f"family: unknown {family!r}; known: {', '.join(FAMILIES)}")
    return FAMILIES[family][0](**sizes)


def sample_part(rng: np.random.Generator, *, family: str | None = None) -> PlanarPart:
    """A random part (of ``family``, or of a uniformly drawn family) from ``rng``."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
    if family is None:
        family = sorted(FAMILIES)[int(rng.integers(len(FAMILIES)))]
    if family not in FAMILIES:
        raise ValueError(f"family: unknown {family!r}; known: {', '.join(FAMILIES)}")
    factory, samplers = FAMILIES[family]
    for _ in range(20):
        sizes = {name: draw(rng) for name, draw in samplers.items()}
        try:
            return factory(**sizes)
        except ValueError:
            continue  # an incompatible draw (e.g. arm too wide): draw again
    return factory()


# ----------------------------------------------------------------------------- images


def image_origin(shape: tuple[int, int], resolution: float,
                 *, centre: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
    """(x, y) of the centre of pixel (0, 0) when the image centre sits at ``centre``."""
    height, width = shape
    return (centre[0] - (width - 1) / 2 * resolution, centre[1] + (height - 1) / 2 * resolution)


def rasterize(part: PlanarPart, *, resolution: float, shape: tuple[int, int] | None = None,
              yaw: float = 0.0, margin: int = 8) -> np.ndarray:
    """Draws a part into a bool image (object True), the part's origin at the image centre.

    Args:
      part: the part.
      resolution: metres per pixel.
      shape: (H, W); default: the rotated part's bounding box plus ``margin`` pixels a side.
      yaw: rotation of the part about its origin (radians, counter-clockwise, y up).
      margin: border in pixels of the default shape.
    Returns:
      ``[H, W]`` bool image.
    """
    if not isinstance(part, PlanarPart):
        raise TypeError(f"part must be a PlanarPart, got {type(part).__name__}")
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0, got {resolution!r}")
    poly = affinity.rotate(part.polygon, yaw, origin=(0, 0), use_radians=True)
    if shape is None:
        x0, y0, x1, y1 = poly.bounds
        half_w = max(abs(x0), abs(x1)) / resolution + margin
        half_h = max(abs(y0), abs(y1)) / resolution + margin
        shape = (2 * int(math.ceil(half_h)) + 1, 2 * int(math.ceil(half_w)) + 1)
    height, width = int(shape[0]), int(shape[1])
    if height < 3 or width < 3:
        raise ValueError(f"shape must be at least 3x3, got {shape}")
    shift = 4

    def to_pixels(coords):
        xy = np.asarray(coords, float)
        col = (width - 1) / 2 + xy[:, 0] / resolution
        row = (height - 1) / 2 - xy[:, 1] / resolution
        return np.round(np.stack([col, row], 1) * (1 << shift)).astype(np.int32)

    image = np.zeros((height, width), np.uint8)
    cv2.fillPoly(image, [to_pixels(poly.exterior.coords)], 1, lineType=cv2.LINE_8, shift=shift)
    holes = [to_pixels(h.coords) for h in poly.interiors]
    if holes:
        cv2.fillPoly(image, holes, 0, lineType=cv2.LINE_8, shift=shift)
    return image.astype(bool)


# ----------------------------------------------------------------------------- prisms


def _is_convex(poly: Polygon) -> bool:
    return poly.area >= poly.convex_hull.area * (1 - 1e-9)


def _clean(poly: Polygon) -> Polygon:
    """Drops collinear and repeated ring vertices."""
    return Polygon(poly.exterior.coords).simplify(1e-9, preserve_topology=True)


def convex_pieces(part: PlanarPart) -> list[Polygon]:
    """Convex polygons (rings of <= 32 vertices) whose union is the part.

    A constrained Delaunay triangulation of the polygon with holes, then greedy merges of
    neighbours whose union stays convex (Hertel-Mehlhorn); a convex part is one piece.
    """
    poly = part.polygon
    if not poly.interiors and _is_convex(poly) and len(poly.exterior.coords) - 1 <= _MAX_RING:
        return [_clean(poly)]
    triangles = [t for t in shapely.constrained_delaunay_triangles(poly).geoms if t.area > 0]
    pieces = [_clean(t) for t in triangles]
    merged = True
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                shared = pieces[i].boundary.intersection(pieces[j].boundary)
                if shared.length <= 1e-12:
                    continue
                union = _clean(pieces[i].union(pieces[j]))
                if (union.geom_type == "Polygon" and not union.interiors and _is_convex(union)
                        and len(union.exterior.coords) - 1 <= _MAX_RING):
                    pieces[i] = union
                    pieces.pop(j)
                    merged = True
                    break
            if merged:
                break
    return pieces


def _piece_geom(piece: Polygon, thickness: float) -> GeomSpec:
    """An exact box for an axis-aligned rectangle, otherwise a convex prism mesh."""
    ring = np.asarray(piece.exterior.coords, float)[:-1]
    x0, y0, x1, y1 = piece.bounds
    if len(ring) == 4 and abs(piece.area - (x1 - x0) * (y1 - y0)) < 1e-12:
        return GeomSpec(kind="box", size=((x1 - x0) / 2, (y1 - y0) / 2, thickness / 2),
                        pos=((x0 + x1) / 2, (y0 + y1) / 2, 0.0))
    half = thickness / 2
    vertices = np.concatenate([np.c_[ring, np.full(len(ring), -half)],
                               np.c_[ring, np.full(len(ring), half)]])
    return GeomSpec(kind="mesh", vertices=tuple(map(tuple, vertices)))


def extrude(part: PlanarPart, *, thickness: float, density: float = 1200.0,
            friction: float = 1.0, rgba=(0.3, 0.5, 0.8, 1.0)) -> ObjectSpec:
    """The part as a prism of ``thickness`` (z from -t/2 to t/2) for the simulator.

    Args:
      part: the part.
      thickness: prism height, metres.
      density: kg / m^3 (mass = density * area * thickness).
      friction: sliding friction of the object.
      rgba: colour.
    Returns:
      ObjectSpec whose geoms are the convex pieces (boxes where exact, meshes <= 64 vertices).
    """
    if not isinstance(part, PlanarPart):
        raise TypeError(f"part must be a PlanarPart, got {type(part).__name__}")
    _positive(thickness=thickness, density=density)
    geoms = tuple(_piece_geom(p, thickness) for p in convex_pieces(part))
    return ObjectSpec(name=part.name, family=part.family, geoms=geoms,
                      mass=float(density * part.area * thickness), friction=float(friction),
                      rgba=tuple(rgba))


def prism_mesh(part: PlanarPart, *, thickness: float) -> trimesh.Trimesh:
    """The prism of ``thickness`` (z from -t/2 to t/2) as one watertight trimesh."""
    _positive(thickness=thickness)
    triangles = [t for t in shapely.constrained_delaunay_triangles(part.polygon).geoms
                 if t.area > 0]
    vertices, faces, index = [], [], {}
    for tri in triangles:
        ring = np.asarray(shapely.geometry.polygon.orient(tri, 1.0).exterior.coords)[:-1]
        face = []
        for x, y in ring:
            key = (round(x, 12), round(y, 12))
            if key not in index:
                index[key] = len(vertices)
                vertices.append((x, y))
            face.append(index[key])
        faces.append(face)
    mesh = trimesh.creation.extrude_triangulation(np.asarray(vertices), np.asarray(faces),
                                                  thickness)
    mesh.apply_translation((0.0, 0.0, -thickness / 2))
    return mesh
