"""Objects from trimesh meshes: one convex hull, or a few convex pieces.

``method="hull"``: the convex hull of the mesh, reduced to at most ``max_vertices`` vertices
by farthest-point sampling of the hull vertices (extreme points are kept first).

``method="decompose"``: a convex decomposition that needs no extra package (trimesh's own
``convex_decomposition`` calls V-HACD, which is not installed here). The fallback is an
axis-aligned k-d split driven by concavity measured on voxels:

1. the mesh is voxelised (``pitch = max extent / resolution``), closed cavities are filled
   with ``scipy.ndimage.binary_fill_holes``;
2. starting from the bounding box, the cell whose convex hull wastes the most volume
   (empty voxel-grid points inside the hull of its voxel centres) is split at the best of
   15 cuts (the 15/30/50/70/85th percentiles of its voxels along each axis), until ``max_pieces``
   cells exist or every cell wastes less than ``tolerance`` of its hull volume;
3. each cell's piece is the convex hull of the mesh surface points (vertices and 2000
   surface samples) and interior voxel centres inside the cell, reduced to ``max_vertices``.

It is coarse (a cell's piece fills concavities smaller than the cell, and a cell holding
several disconnected bits, like the middle of a ring, becomes one piece that fills the gap
between them) but deterministic and MJX-friendly: few pieces, each convex, <= 64 vertices.
"""

from __future__ import annotations

import numpy as np

from jaxgrasp.scene.objects import MAX_GEOMS, MAX_MESH_VERTICES, recentre
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec

__all__ = ["convex_pieces", "object_from_trimesh", "reduce_vertices"]


def reduce_vertices(points: np.ndarray, max_vertices: int) -> np.ndarray:
    """The convex hull vertices of ``points``, at most ``max_vertices`` of them.

    When the hull has more, farthest-point sampling (seeded with the vertex farthest from
    the centroid) keeps a spread-out subset whose hull is returned.
    """
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, float)
    hull = pts[ConvexHull(pts).vertices]
    if len(hull) <= max_vertices:
        return hull
    chosen = [int(np.argmax(np.linalg.norm(hull - hull.mean(0), axis=1)))]
    dist = np.linalg.norm(hull - hull[chosen[0]], axis=1)
    while len(chosen) < max_vertices:
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, np.linalg.norm(hull - hull[k], axis=1))
    sub = hull[chosen]
    return sub[ConvexHull(sub).vertices]


def _hull_volume(points: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 4:
        return 0.0
    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def convex_pieces(
    mesh, *, max_pieces: int = 8, max_vertices: int = MAX_MESH_VERTICES,
    resolution: int = 24, tolerance: float = 0.05,
) -> list[np.ndarray]:
    """Vertices of convex pieces approximating ``mesh`` (the voxel k-d split above).

    Args:
      mesh: a ``trimesh.Trimesh``.
      max_pieces: most pieces.
      max_vertices: most vertices per piece.
      resolution: voxels along the longest side.
      tolerance: stop splitting cells wasting less than this fraction of their hull volume.

    Returns:
      A list of ``[V_i, 3]`` arrays (V_i <= max_vertices), one per piece.
    """
    from scipy.ndimage import binary_erosion, binary_fill_holes

    pitch = float(np.max(mesh.extents)) / resolution
    grid = mesh.voxelized(pitch)
    filled = binary_fill_holes(grid.matrix)
    voxels = grid.indices_to_points(np.argwhere(filled))
    surface = np.concatenate([
        np.asarray(mesh.vertices),
        np.asarray(mesh.sample(2000, seed=0)) if hasattr(mesh, "sample") else mesh.vertices,
    ])
    vox_vol = pitch ** 3

    def inside(points, lo, hi):
        return np.all((points >= lo - 1e-9) & (points <= hi + 1e-9), axis=1)

    lattice = grid.indices_to_points(np.argwhere(np.ones(filled.shape, bool)))

    def waste(lo, hi):
        """(empty lattice points inside the hull of the cell's voxels, hull size) x voxel."""
        from scipy.spatial import ConvexHull, QhullError

        v = voxels[inside(voxels, lo, hi)]
        if len(v) < 4:
            return 0.0, 0.0
        try:
            eq = ConvexHull(v).equations
        except QhullError:  # flat cell: it is its own hull
            return 0.0, len(v) * vox_vol
        cand = lattice[inside(lattice, lo, hi)]
        in_hull = np.all(cand @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1).sum()
        return (in_hull - len(v)) * vox_vol, in_hull * vox_vol

    lo0, hi0 = np.asarray(mesh.bounds[0], float), np.asarray(mesh.bounds[1], float)
    cells = [(lo0, hi0)]
    while len(cells) < max_pieces:
        scores = [waste(lo, hi) for lo, hi in cells]
        worst = int(np.argmax([w for w, _ in scores]))
        w, hull = scores[worst]
        if hull <= 0 or w < tolerance * hull:
            break
        lo, hi = cells[worst]
        v = voxels[inside(voxels, lo, hi)]
        best = None
        for axis in range(3):
            for q in (15, 30, 50, 70, 85):
                cut = float(np.percentile(v[:, axis], q))
                if not lo[axis] + pitch < cut < hi[axis] - pitch:
                    continue
                hi_a, lo_b = hi.copy(), lo.copy()
                hi_a[axis], lo_b[axis] = cut, cut
                total = waste(lo, hi_a)[0] + waste(lo_b, hi)[0]
                if best is None or total < best[0]:
                    best = (total, (lo, hi_a), (lo_b, hi))
        if best is None:
            break
        cells[worst:worst + 1] = [best[1], best[2]]
    interior = grid.indices_to_points(np.argwhere(binary_erosion(filled)))
    pieces = []
    for lo, hi in cells:
        pts = np.concatenate([surface[inside(surface, lo, hi)],
                              interior[inside(interior, lo, hi)]])
        if _hull_volume(pts) > 1e-12:
            pieces.append(reduce_vertices(pts, max_vertices))
    return pieces


def object_from_trimesh(
    mesh,
    *,
    name: str,
    family: str = "mesh",
    mass: float,
    method: str = "hull",
    max_pieces: int = 8,
    max_vertices: int = MAX_MESH_VERTICES,
    friction: float = 0.9,
    ferromagnetic: bool = False,
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0),
) -> ObjectSpec:
    """An :class:`ObjectSpec` of convex mesh pieces from a trimesh mesh (metres).

    Args:
      mesh: a ``trimesh.Trimesh`` (any frame; the body origin becomes the centre of volume).
      name, family: identifiers of the object.
      mass: total mass (kg).
      method: ``"hull"`` (one convex hull) or ``"decompose"`` (:func:`convex_pieces`).
      max_pieces: most pieces for ``decompose`` (<= 12 keeps MJX cheap).
      max_vertices: most vertices per piece (<= 64).
      friction, ferromagnetic, rgba: as in :class:`ObjectSpec`.

    Returns:
      The object; every geom a convex ``mesh`` piece.
    """
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"mesh must be a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.vertices) < 4 or not np.all(np.isfinite(mesh.vertices)):
        raise ValueError("mesh must have >= 4 finite vertices")
    if method not in ("hull", "decompose"):
        raise ValueError(f"method must be 'hull' or 'decompose', got {method!r}")
    if not 4 <= int(max_vertices) <= MAX_MESH_VERTICES:
        raise ValueError(f"max_vertices must be in [4, {MAX_MESH_VERTICES}], got {max_vertices}")
    if not 1 <= int(max_pieces) <= MAX_GEOMS:
        raise ValueError(f"max_pieces must be in [1, {MAX_GEOMS}], got {max_pieces}")
    if method == "hull":
        pieces = [reduce_vertices(mesh.vertices, int(max_vertices))]
    else:
        pieces = convex_pieces(mesh, max_pieces=int(max_pieces), max_vertices=int(max_vertices))
    geoms = tuple(GeomSpec("mesh", vertices=tuple(map(tuple, p))) for p in pieces)
    return ObjectSpec(name=name, family=family, geoms=recentre(geoms), mass=float(mass),
                      friction=float(friction), ferromagnetic=bool(ferromagnetic),
                      rgba=tuple(float(c) for c in rgba))
