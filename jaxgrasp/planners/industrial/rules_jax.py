"""Section 4's rules in JAX: every surface pair of a batch of parts, jitted and vmapped.

The host-side rules (:mod:`jaxgrasp.planners.industrial.rules`, shapely) stay the reference
and the planner's path for curved and cylindrical surfaces. This module is the array version
of the rules that need no curvature: two-jaw grasps on two flat surfaces (eq. (1) and (2))
and the inclination rules of magnetic and vacuum grippers (4.3, 4.4), written for one part
and vmapped over all its surface pairs; :func:`part_rules` is then vmapped over parts.

Two flat surfaces S1, S2 (outward normals n1, n2):

* mutual orientation, eq. (1): ``|180 - theta| <= phi / k_s``, theta the angle of n1, n2;
* mutual visibility, eq. (2): S12 = S1* n S2*, the projections on the bisector plane (normal
  b = (n1 - n2) / |n1 - n2|, through the midpoint of the centroids), is not empty (area at
  least ``min_visible_area``). S1* and S2* are convex polygons (the faces' boundaries), so
  S12 is computed by Sutherland-Hodgman clipping, each polygon padded to a fixed vertex
  count; the result has at most V1 + V2 vertices, so every shape is static;
* the faces must face each other: ``|(G2 - G1) . n1| > 1e-6`` (as the reference).

G1 and G2 are the centroid of S12 lifted along b onto the planes of S1 and S2 (the
reference's construction), q = unit(G2 - G1), external = ``(G2 - G1) . (n2 - n1) > 0``,
the approach is gravity made orthogonal to q (from above where possible). The outputs fill
the fields of :class:`~jaxgrasp.planners.industrial.features.GraspArrays`, so
:func:`~jaxgrasp.planners.industrial.features.grasp_parameters` gives p1..p12 of the pairs
without leaving JAX.

What the array version leaves to the reference: holes in a face (ignored: the boundary
only), non-convex faces (:func:`pack_surfaces` takes their convex hull and marks them in
``approximate``), the occlusion by other surfaces of the part (``others`` in
:func:`~jaxgrasp.planners.industrial.rules.two_jaw_pair`), curved and cylindrical surfaces.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from shapely.geometry import MultiPoint

from jaxgrasp.planners.industrial.rules import RuleConfig
from jaxgrasp.planners.industrial.surfaces import ObjectDescription

__all__ = [
    "FlatSurfaces",
    "PairRules",
    "SingleRules",
    "clip_convex",
    "flat_pair",
    "pack_surfaces",
    "part_rules",
    "polygon_area_perimeter_centroid",
]


class FlatSurfaces(NamedTuple):
    """The flat surfaces of one part, padded (S surfaces, V vertices each).

    Fields:
      vertices: float32 [S, V, 3], boundary in order (padding repeats nothing; see count).
      count: int32 [S], vertices used.
      normal: float32 [S, 3], outward unit normal.
      centroid: float32 [S, 3].
      accessible: bool [S] (not resting on the workbench).
      ferromagnetic: bool [S].
      vacuum_ok: bool [S], neither threaded nor porous.
      approximate: bool [S], the face had holes or was not convex (hull used).
      surface_id: int32 [S], the description's ids (-1 padding).
      valid: bool [S].
    """

    vertices: jax.Array
    count: jax.Array
    normal: jax.Array
    centroid: jax.Array
    accessible: jax.Array
    ferromagnetic: jax.Array
    vacuum_ok: jax.Array
    approximate: jax.Array
    surface_id: jax.Array
    valid: jax.Array


class PairRules(NamedTuple):
    """Two-jaw rules of every ordered pair (i, j) of one part's flat surfaces ([S, S] each).

    Fields: ``ok`` (both rules pass, i < j, both valid and accessible), ``orientation_ok``,
    ``visible`` (eq. (2)), ``area`` and ``perimeter`` of S12, ``contact_1``, ``contact_2``
    (G1, G2, [S, S, 3]), ``closing`` (q), ``approach``, ``external``; and of the part:
    ``candidates`` (int32, pairs that reached the visibility test) and ``overflow`` (bool,
    more candidates than :func:`part_rules`'s ``max_pairs`` slots: some were not evaluated).
    """

    ok: jax.Array
    orientation_ok: jax.Array
    visible: jax.Array
    area: jax.Array
    perimeter: jax.Array
    contact_1: jax.Array
    contact_2: jax.Array
    closing: jax.Array
    approach: jax.Array
    external: jax.Array
    candidates: jax.Array
    overflow: jax.Array


class SingleRules(NamedTuple):
    """Magnetic and vacuum rules of every flat surface ([S] each)."""

    magnetic: jax.Array
    vacuum: jax.Array


def pack_surfaces(obj: ObjectDescription, *, max_surfaces: int, max_vertices: int
                  ) -> FlatSurfaces:
    """The flat surfaces of a description as :class:`FlatSurfaces` (host side, NumPy).

    Raises:
      ValueError: more flat surfaces than ``max_surfaces`` or a boundary with more vertices
        than ``max_vertices``.
    """
    flats = [s for s in obj.surfaces if s.kind == "flat"]
    if len(flats) > max_surfaces:
        raise ValueError(f"max_surfaces: {obj.name!r} has {len(flats)} flat surfaces, more "
                         f"than {max_surfaces}")
    S, V = int(max_surfaces), int(max_vertices)
    verts = np.zeros((S, V, 3), np.float32)
    count = np.zeros(S, np.int32)
    normal = np.zeros((S, 3), np.float32)
    normal[:, 2] = 1.0
    centroid = np.zeros((S, 3), np.float32)
    flags = {k: np.zeros(S, bool) for k in ("accessible", "ferromagnetic", "vacuum_ok",
                                           "approximate", "valid")}
    ids = np.full(S, -1, np.int32)
    for i, s in enumerate(flats):
        pts = np.asarray(s.boundary, float)
        poly, origin, e1, e2 = s.polygon_2d()
        hull = MultiPoint(poly.exterior.coords).convex_hull
        convex = abs(hull.area - _ring_area(pts, origin, e1, e2)) <= 1e-9 * max(hull.area,
                                                                                    1e-12)
        if not convex or s.holes:
            flags["approximate"][i] = True
        if not convex:
            ring = np.asarray(hull.exterior.coords)[:-1]
            pts = origin + ring[:, :1] * e1 + ring[:, 1:2] * e2
        if len(pts) > V:
            raise ValueError(f"max_vertices: surface {s.id} of {obj.name!r} has {len(pts)} "
                             f"boundary vertices, more than {V}")
        verts[i, : len(pts)] = pts
        count[i] = len(pts)
        normal[i] = s.normal
        centroid[i] = s.centroid
        flags["accessible"][i] = s.accessible
        flags["ferromagnetic"][i] = s.ferromagnetic
        flags["vacuum_ok"][i] = not (s.threaded or s.porous)
        flags["valid"][i] = True
        ids[i] = s.id
    return FlatSurfaces(jnp.asarray(verts), jnp.asarray(count), jnp.asarray(normal),
                        jnp.asarray(centroid), *(jnp.asarray(flags[k]) for k in (
                            "accessible", "ferromagnetic", "vacuum_ok", "approximate")),
                        jnp.asarray(ids), jnp.asarray(flags["valid"]))


def _ring_area(pts, origin, e1, e2) -> float:
    """Area of a planar 3D ring (shoelace in the face's 2D frame)."""
    xy = np.stack([(pts - origin) @ e1, (pts - origin) @ e2], -1)
    x, y = xy[:, 0], xy[:, 1]
    return float(abs(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))


# ---------------------------------------------------------------------- polygon kernels

def _next_index(count, size):
    """Index of the next vertex of a padded ring of ``count`` vertices ([size])."""
    i = jnp.arange(size)
    return jnp.where(i + 1 < count, i + 1, 0)


def polygon_area_perimeter_centroid(poly: jax.Array, count: jax.Array):
    """(signed area, perimeter, centroid [2]) of a padded 2D ring (``count`` vertices used)."""
    size = poly.shape[0]
    used = jnp.arange(size) < count
    q = poly[_next_index(count, size)]
    cross = jnp.where(used, poly[:, 0] * q[:, 1] - q[:, 0] * poly[:, 1], 0.0)
    area = 0.5 * jnp.sum(cross)
    edge = q - poly
    length_sq = jnp.sum(edge * edge, -1)
    safe = jnp.where(length_sq > 0, length_sq, 1.0)
    perimeter = jnp.sum(jnp.where(used & (length_sq > 0), jnp.sqrt(safe), 0.0))
    ok = jnp.abs(area) > 1e-14
    denom = jnp.where(ok, 6.0 * area, 1.0)
    centroid_area = jnp.sum(jnp.where(used[:, None], (poly + q) * cross[:, None], 0.0), 0) / denom
    mean = jnp.sum(jnp.where(used[:, None], poly, 0.0), 0) / jnp.maximum(count, 1)
    return area, perimeter, jnp.where(ok, centroid_area, mean)


def _ccw(poly, count):
    """The ring in counter-clockwise order (reversed when its signed area is negative)."""
    size = poly.shape[0]
    area, _, _ = polygon_area_perimeter_centroid(poly, count)
    i = jnp.arange(size)
    rev = jnp.where(i < count, count - 1 - i, i)
    return jnp.where(area < 0, poly[rev], poly)


def _clip_half_plane(poly, count, a, b):
    """One Sutherland-Hodgman step: the part of a padded ring left of the line a -> b."""
    size = poly.shape[0]
    i = jnp.arange(size)
    q = poly[_next_index(count, size)]
    d = b - a
    side = lambda p: d[0] * (p[:, 1] - a[1]) - d[1] * (p[:, 0] - a[0])
    sp, sq = side(poly), side(q)
    used = i < count
    in_p, in_q = sp >= 0, sq >= 0
    denom = sp - sq
    t = jnp.where(jnp.abs(denom) > 0, sp / jnp.where(jnp.abs(denom) > 0, denom, 1.0), 0.0)
    cut = poly + t[:, None] * (q - poly)
    candidates = jnp.stack([poly, cut], 1).reshape(2 * size, 2)
    emit = jnp.stack([used & in_p, used & (in_p != in_q)], 1).reshape(2 * size)
    slot = jnp.where(emit, jnp.cumsum(emit) - 1, 2 * size)
    out = jnp.zeros((size, 2), poly.dtype).at[slot].set(candidates, mode="drop")
    return out, jnp.minimum(jnp.sum(emit), size).astype(jnp.int32)


def clip_convex(subject: jax.Array, subject_count: jax.Array, clip: jax.Array,
                clip_count: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The intersection of two convex 2D polygons (Sutherland-Hodgman, fixed shapes).

    Args:
      subject: float ``[V1, 2]`` ring, ``subject_count`` vertices used (any orientation).
      clip: float ``[V2, 2]`` ring, ``clip_count`` vertices used (any orientation).
    Returns:
      ``(ring [V1 + V2, 2], count)``, counter-clockwise; count < 3 means empty.
    """
    size = subject.shape[0] + clip.shape[0]
    subject = _ccw(subject, subject_count)
    clip = _ccw(clip, clip_count)
    poly = jnp.zeros((size, 2), subject.dtype).at[: subject.shape[0]].set(subject)
    nxt = _next_index(clip_count, clip.shape[0])

    def step(k, state):
        ring, n = state
        new_ring, new_n = _clip_half_plane(ring, n, clip[k], clip[nxt[k]])
        take = k < clip_count
        return jnp.where(take, new_ring, ring), jnp.where(take, new_n, n)

    return jax.lax.fori_loop(0, clip.shape[0], step, (poly, subject_count.astype(jnp.int32)))


# --------------------------------------------------------------------------- the rules

def _unit(v, fallback):
    """v / |v|, or ``fallback`` when |v| ~ 0 (double where)."""
    n2 = jnp.sum(v * v)
    ok = n2 > 1e-18
    return jnp.where(ok, v / jnp.sqrt(jnp.where(ok, n2, 1.0)), fallback)


def _plane_basis(b):
    """Two unit vectors spanning the plane orthogonal to unit b."""
    helper = jnp.where(jnp.abs(b[0]) < 0.9, jnp.array([1.0, 0.0, 0.0]),
                       jnp.array([0.0, 1.0, 0.0]))
    e1 = _unit(jnp.cross(b, helper), jnp.array([0.0, 0.0, 1.0]))
    return e1, jnp.cross(b, e1)


def flat_pair(v1, c1_count, n1, g1c, v2, c2_count, n2, g2c, gravity, *, max_misalignment_deg,
              min_visible_area):
    """Eq. (1) and (2) for one pair of flat faces (un-batched; see the module docstring).

    Returns:
      ``(orientation_ok, visible, area, perimeter, G1, G2, q, approach, external)``.
    """
    orientation_ok = _orientation_ok(jnp.dot(n1, n2), max_misalignment_deg)
    b = _unit(n1 - n2, n1)
    e1, e2 = _plane_basis(b)
    origin = 0.5 * (g1c + g2c)
    to2 = lambda v: jnp.stack([(v - origin[None, :]) @ e1, (v - origin[None, :]) @ e2], -1)
    ring, count = clip_convex(to2(v1), c1_count, to2(v2), c2_count)
    area, perimeter, c2d = polygon_area_perimeter_centroid(ring, count)
    area = jnp.where(count >= 3, jnp.abs(area), 0.0)
    perimeter = jnp.where(count >= 3, perimeter, 0.0)
    mid = origin + c2d[0] * e1 + c2d[1] * e2

    def lift(normal, point):
        denom = jnp.dot(b, normal)
        ok = jnp.abs(denom) > 1e-9
        t = jnp.where(ok, jnp.dot(point - mid, normal) / jnp.where(ok, denom, 1.0), 0.0)
        return mid + t * b

    g1, g2 = lift(n1, g1c), lift(n2, g2c)
    q = _unit(g2 - g1, b)
    facing = jnp.abs(jnp.dot(g2 - g1, n1)) > 1e-6
    visible = (area >= min_visible_area) & facing
    external = jnp.dot(g2 - g1, n2 - n1) > 0
    approach = _unit(gravity - jnp.dot(gravity, q) * q, _plane_basis(q)[0])
    return orientation_ok, visible, area, perimeter, g1, g2, q, approach, external


_DEFAULT_RULES = RuleConfig()


def _orientation_ok(cos, max_misalignment_deg):
    """Eq. (1) from the cosine of the normals' angle (the same expression for every pair)."""
    theta = jnp.degrees(jnp.arccos(jnp.clip(cos, -1.0, 1.0)))
    return jnp.abs(180.0 - theta) <= max_misalignment_deg + 1e-6


def part_rules(surfaces: FlatSurfaces, gravity: jax.Array, *,
               config: RuleConfig = _DEFAULT_RULES, max_pairs: int | None = None
               ) -> tuple[PairRules, SingleRules]:
    """The flat-surface rules of one part: all S x S pairs and the single faces.

    Pure and jittable; vmap it over a batch of parts (leading axis on ``surfaces`` and
    ``gravity``) for many parts at once. ``ok[i, j]`` holds only for i < j.

    Eq. (1) is one dot product per pair and is evaluated for all S x S pairs. The
    visibility test of eq. (2) (the polygon clipping, the costly part) only runs on the
    candidates: pairs with i < j, both faces valid and accessible and eq. (1) met. They are
    gathered into ``max_pairs`` fixed slots (``jnp.nonzero(size=...)``, static shapes), the
    clipping is vmapped over the slots and the results are scattered back to [S, S]. A pair
    that is not a candidate has ``visible`` False and zero area, perimeter, contacts,
    closing and approach. Real parts have few anti-parallel face pairs (64 bench parts of
    6 to 18 flat faces: at most 28 candidates in one part, 185 in all, out of 64 x 576), so
    this does 1/10 or less of the work of clipping every padded pair.

    Args:
      surfaces: one part's :class:`FlatSurfaces`.
      gravity: float32 [3], unit gravity.
      config: the thresholds (static).
      max_pairs: candidate slots (static); default ``2 * S``. When a part has more
        candidates the first ``max_pairs`` in row-major (i, j) order are evaluated, the
        rest get ``ok`` False, and ``PairRules.overflow`` is True with ``candidates`` the
        true count, so a caller can re-run with more slots (a grasp is missed, none is
        invented).
    Returns:
      ``(PairRules [S, S], SingleRules [S])``.
    """
    s = surfaces
    size = s.valid.shape[0]
    slots = 2 * size if max_pairs is None else int(max_pairs)
    if slots < 1:
        raise ValueError(f"max_pairs: must be at least 1, got {max_pairs}")
    phi = config.max_jaw_misalignment_deg
    o_ok = _orientation_ok(s.normal @ s.normal.T, phi)
    usable = s.valid & s.accessible
    upper = jnp.arange(size)[:, None] < jnp.arange(size)[None, :]
    candidate = o_ok & upper & usable[:, None] & usable[None, :]
    num_candidates = jnp.sum(candidate).astype(jnp.int32)
    ii, jj = jnp.nonzero(candidate, size=slots, fill_value=0)
    used = jnp.arange(slots) < num_candidates
    pair = jax.vmap(lambda a, b_: flat_pair(
        s.vertices[a], s.count[a], s.normal[a], s.centroid[a],
        s.vertices[b_], s.count[b_], s.normal[b_], s.centroid[b_], gravity,
        max_misalignment_deg=phi, min_visible_area=config.min_visible_area))
    _, vis, area, perim, g1, g2, q, approach, external = pair(ii, jj)
    row = jnp.where(used, ii, size)  # unused slots scatter out of range and are dropped

    def back(values, fill):
        full = jnp.full((size, size) + values.shape[1:], fill, values.dtype)
        return full.at[row, jj].set(values, mode="drop")

    vis = back(vis, False)
    ok = candidate & vis
    pairs = PairRules(ok, o_ok, vis, back(area, 0.0), back(perim, 0.0), back(g1, 0.0),
                      back(g2, 0.0), back(q, 0.0), back(approach, 0.0),
                      back(external, False), num_candidates, num_candidates > slots)
    cos = jnp.clip(s.normal @ gravity, -1.0, 1.0)
    tilt = jnp.abs(180.0 - jnp.degrees(jnp.arccos(cos)))
    k = config.inclination_safety_factor
    magnetic = usable & s.ferromagnetic & (tilt <= config.magnetic_inclination_deg / k + 1e-6)
    vacuum = usable & s.vacuum_ok & (tilt <= config.vacuum_inclination_deg / k + 1e-6)
    return pairs, SingleRules(magnetic, vacuum)
