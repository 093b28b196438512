"""Seed 003's case-study part, the valve housing (Dini & Failli 2000, Fig. 8), as an object.

One copy of its geometry (:data:`VALVE_HOUSING`, metres), used three ways:

- :func:`valve_housing_mesh`: the closed triangle mesh (stacked extrusions,
  :func:`extrude_layers`), from which the industrial planner extracts its surfaces
  (experiments and tests pass the mesh to the planner: planners never import the scene);
- :func:`valve_housing_geoms`: the simulator's convex pieces (MuJoCo replaces a mesh by its
  convex hull, and the part is not convex: a bore through it and two ports). Twelve pieces
  (:data:`~jaxgrasp.scene.objects.MAX_GEOMS`), allowed to overlap: the body's annulus around
  the bore as 8 prisms over the full height (the convex pieces,
  :func:`~jaxgrasp.scene.planar_parts.convex_pieces`, of the ring between the body's circle and
  the bore, both 8-gons: the bore's inscribed radius is 11.1 mm instead of 12), the flange's
  two rounded ends outside the bore (x beyond +-bore radius), the two ports as boxes;
- the scene family ``"valve_housing"`` (:mod:`jaxgrasp.scene.objects`), cast iron, 1.7 kg,
  resting on its bottom face: with ``configs/scenes/valve_housing.yaml`` (the part alone at
  the origin, yaw 0, table at z = 0) the world frame is the part frame of
  ``configs/objects/valve_housing.yaml``, so the industrial planner's poses land on the part.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import shapely
import trimesh
from shapely.geometry import Point, Polygon, box

from jaxgrasp.scene.planar_parts import PlanarPart, _piece_geom, convex_pieces
from jaxgrasp.scene.spec import GeomSpec

__all__ = ["VALVE_HOUSING", "extrude_layers", "valve_housing_geoms", "valve_housing_mesh"]

# Dimensions of the case-study part (metres).
VALVE_HOUSING = {
    "bore_radius": 0.012,
    "body_radius": 0.030,
    "flange_half_length": 0.035,
    "flange_half_width": 0.022,
    "flange_thickness": 0.012,
    "port_half_width": 0.010,
    "port_reach": 0.042,
    "port_z0": 0.045,
    "port_z1": 0.060,
    "height": 0.080,
}


def extrude_layers(layers: list[tuple[float, float, Polygon]]):
    """A closed triangle mesh of stacked extrusions along z.

    Args:
      layers: ``(z0, z1, polygon)`` with increasing, touching z ranges; ``polygon`` a shapely
        Polygon (holes allowed) extruded from z0 to z1. Horizontal faces between layers are
        the differences of consecutive sections.
    Returns:
      ``trimesh.Trimesh`` (vertices merged, outward normals).
    """
    if not layers:
        raise ValueError("layers must not be empty")
    verts: list[np.ndarray] = []
    faces: list[list[int]] = []

    def add_tri(a, b, c):
        base = len(verts)
        verts.extend([a, b, c])
        faces.append([base, base + 1, base + 2])

    def side(ring, z0, z1):
        coords = np.asarray(ring.coords)[:-1]
        for i in range(len(coords)):
            p, q = coords[i], coords[(i + 1) % len(coords)]
            a, b = np.array([*p, z0]), np.array([*q, z0])
            c, d = np.array([*q, z1]), np.array([*p, z1])
            add_tri(a, b, c)
            add_tri(a, c, d)

    def cap(poly, z, up):
        if poly.is_empty or poly.area < 1e-12:
            return
        tris = shapely.constrained_delaunay_triangles(poly)
        for t in tris.geoms:
            c = np.asarray(t.exterior.coords)[:3]
            ccw = (c[1, 0] - c[0, 0]) * (c[2, 1] - c[0, 1]) - (c[1, 1] - c[0, 1]) * (
                c[2, 0] - c[0, 0]) > 0
            if ccw != up:
                c = c[::-1]
            add_tri(*(np.array([*p, z]) for p in c))

    prev = Polygon()
    last_z = None
    for z0, z1, poly in layers:
        if not z1 > z0:
            raise ValueError(f"layer z range must increase, got ({z0}, {z1})")
        if last_z is not None and abs(z0 - last_z) > 1e-12:
            raise ValueError(f"layers must touch: {last_z} then {z0}")
        poly = shapely.geometry.polygon.orient(poly, 1.0)
        pieces = [poly] if poly.geom_type == "Polygon" else list(poly.geoms)
        for piece in pieces:
            side(piece.exterior, z0, z1)
            for ring in piece.interiors:
                side(ring, z0, z1)
        up = prev.difference(poly)
        down = poly.difference(prev)
        for geom, is_up in ((up, True), (down, False)):
            for piece in ([geom] if geom.geom_type == "Polygon" else list(geom.geoms)):
                if piece.geom_type == "Polygon":
                    cap(shapely.geometry.polygon.orient(piece, 1.0), z0, is_up)
        prev, last_z = poly, z1
    cap(prev, last_z, True)
    mesh = trimesh.Trimesh(np.asarray(verts), np.asarray(faces), process=True)
    mesh.merge_vertices()
    return mesh


def valve_housing_mesh(*, segments: int = 16):
    """The case-study valve housing (Fig. 8) as a mesh, metres, resting on z = 0.

    Fig. 8 is not in the extracted text; the part is built so that its surfaces play the roles
    Table 6 gives them (see ``configs/objects/valve_housing.yaml`` for the numbering): a
    stadium-shaped flange (flat sides 8, 12; convex curved ends 3, 15; top faces 10, 14 either
    side of the body), a cylindrical body (1) with a top face (2) around the bore (5), two
    rectangular ports on the body (sides 7, 9 and 11, 13; tops 4, 16), the bottom (6) on the
    workbench.

    Args:
      segments: segments per quarter circle (``quad_segs`` of shapely buffers).
    Returns:
      ``trimesh.Trimesh``.
    """
    geom = VALVE_HOUSING
    bore = Point(0, 0).buffer(geom["bore_radius"], quad_segs=segments)
    a, w = geom["flange_half_length"], geom["flange_half_width"]
    flange = shapely.unary_union([
        box(-a, -w, a, w),
        Point(a, 0).buffer(w, quad_segs=segments),
        Point(-a, 0).buffer(w, quad_segs=segments)])
    body = Point(0, 0).buffer(geom["body_radius"], quad_segs=segments)
    bx, by = geom["port_half_width"], geom["port_reach"]
    ports = shapely.unary_union([body, box(-bx, -by, bx, by)])
    t, z0, z1, top = geom["flange_thickness"], geom["port_z0"], geom["port_z1"], geom["height"]
    return extrude_layers([
        (0.0, t, flange.difference(bore)),
        (t, z0, body.difference(bore)),
        (z0, z1, ports.difference(bore)),
        (z1, top, body.difference(bore)),
    ])


def _prism(piece: Polygon, z0: float, z1: float) -> GeomSpec:
    """The convex polygon ``piece`` extruded from z0 to z1 (a box where exact)."""
    geom = _piece_geom(piece, z1 - z0)
    x, y, _ = geom.pos
    return dataclasses.replace(geom, pos=(x, y, 0.5 * (z0 + z1)))


def valve_housing_geoms(*, segments: int = 2) -> tuple[GeomSpec, ...]:
    """The valve housing as 12 convex geoms in the part frame (bottom face on z = 0).

    See the module docstring. Args:
      segments: segments per quarter circle of the round outlines (2: 8-gons, the most
        that keeps 8 pieces for the annulus and 32-vertex rings for the flange ends).
    Returns:
      The geoms (boxes and convex prism meshes), part frame, not recentred.
    """
    geom = VALVE_HOUSING
    r_bore, r_body = geom["bore_radius"], geom["body_radius"]
    ring = Point(0, 0).buffer(r_body, quad_segs=segments).difference(
        Point(0, 0).buffer(r_bore, quad_segs=segments))
    ring = shapely.geometry.polygon.orient(ring, 1.0)
    annulus = PlanarPart("valve_housing_ring", "valve_housing",
                         tuple(map(tuple, np.asarray(ring.exterior.coords)[:-1])),
                         tuple(tuple(map(tuple, np.asarray(h.coords)[:-1]))
                               for h in ring.interiors))
    height, t = geom["height"], geom["flange_thickness"]
    pieces = [_prism(p, 0.0, height) for p in convex_pieces(annulus)]
    a, w = geom["flange_half_length"], geom["flange_half_width"]
    for sign in (1.0, -1.0):
        end = shapely.unary_union([
            box(min(sign * r_bore, sign * a), -w, max(sign * r_bore, sign * a), w),
            Point(sign * a, 0).buffer(w, quad_segs=max(segments, 4))])
        end = end.intersection(box(-a - w, -w, -r_bore, w) if sign < 0 else
                               box(r_bore, -w, a + w, w))
        pieces.append(_prism(shapely.geometry.polygon.orient(end.convex_hull, 1.0), 0.0, t))
    bx, by, z0, z1 = geom["port_half_width"], geom["port_reach"], geom["port_z0"], geom["port_z1"]
    inner = 0.5 * (r_bore + r_body)  # the port boxes start inside the body, clear of the bore
    for sign in (1.0, -1.0):
        lo, hi = sorted((sign * inner, sign * by))
        pieces.append(_prism(box(-bx, lo, bx, hi), z0, z1))
    return tuple(pieces)
