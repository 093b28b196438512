"""Objects from trimesh meshes: one convex hull, or a few convex pieces.

``method="hull"``: the convex hull of the mesh, reduced to at most ``max_vertices`` vertices
by farthest-point sampling of the hull vertices (extreme points are kept first).

``method="decompose"``: a convex decomposition that needs no extra package (trimesh's own
``convex_decomposition`` calls V-HACD, which is not installed here). The fallback is an
axis-aligned k-d split driven by concavity measured on voxels:

1. the mesh is voxelised (``pitch = max extent / resolution``), closed cavities are filled
   with ``scipy.ndimage.binary_fill_holes``;
2. starting from all voxels as one cell, the cell whose convex hull wastes the most volume
   (voxel-grid points inside the hull of its voxels that are not filled) is split: into its
   26-connected components if it has several, else at the best of 15 axis-aligned cuts
   (the 15/30/50/70/85th percentiles of its voxels along each axis), until ``max_pieces``
   cells exist or every cell wastes less than ``tolerance`` of its hull volume;
3. each cell's piece is the convex hull of its interior voxel centres and the mesh surface
   points (vertices and 2000 surface samples) whose nearest voxel is in the cell, reduced
   to ``max_vertices``.

It is coarse (a piece fills the concavities inside its cell) but deterministic and
MJX-friendly: few pieces, each convex, <= 64 vertices.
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
    resolution: int = 24, tolerance: float = 0.12,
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
    from scipy.ndimage import binary_erosion, binary_fill_holes, label
    from scipy.spatial import ConvexHull, QhullError, cKDTree

    pitch = float(np.max(mesh.extents)) / resolution
    grid = mesh.voxelized(pitch)
    filled = binary_fill_holes(grid.matrix)
    index = np.argwhere(filled)  # [N, 3] voxel indices
    voxels = grid.indices_to_points(index)
    interior = binary_erosion(filled)[tuple(index.T)]  # per voxel: not on the surface
    surface = np.concatenate([np.asarray(mesh.vertices), np.asarray(mesh.sample(2000, seed=0))])
    owner = cKDTree(voxels).query(surface)[1]  # each surface point belongs to its voxel
    corners = 0.45 * pitch * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                       for z in (-1, 1)])

    def waste(cell):
        """(empty lattice points inside the hull of the cell's voxels, hull size) in voxels."""
        v = voxels[cell]
        if len(cell) < 2000:  # voxel corners: a one-voxel-thick cell is not flat
            v = (v[:, None, :] + corners[None]).reshape(-1, 3)
        try:
            eq = ConvexHull(v).equations
        except QhullError:
            return 0.0, float(len(cell))
        lo, hi = index[cell].min(0), index[cell].max(0)
        box = np.stack(np.meshgrid(*[np.arange(a, b + 1) for a, b in zip(lo, hi)],
                                   indexing="ij"), -1).reshape(-1, 3)
        pts = grid.indices_to_points(box)
        in_hull = int(np.all(pts @ eq[:, :3].T + eq[:, 3] <= 1e-9, axis=1).sum())
        return float(in_hull - len(cell)), float(in_hull)

    def components(cell):
        """The cell's voxels split into 26-connected components."""
        lo = index[cell].min(0)
        sub = np.zeros(index[cell].max(0) - lo + 1, bool)
        sub[tuple((index[cell] - lo).T)] = True
        labels, count = label(sub, structure=np.ones((3, 3, 3)))
        ids = labels[tuple((index[cell] - lo).T)]
        return [cell[ids == k] for k in range(1, count + 1)]

    cells = [np.arange(len(voxels))]
    while len(cells) < max_pieces:
        scores = [waste(c) for c in cells]
        worst = int(np.argmax([w for w, _ in scores]))
        w, hull = scores[worst]
        if hull <= 0 or w < tolerance * hull:
            break
        cell = cells[worst]
        parts = components(cell)
        if len(parts) > 1:  # disconnected bits: split them apart first (no cut needed)
            parts.sort(key=len, reverse=True)
            keep = max_pieces - len(cells)
            cells[worst:worst + 1] = parts[:keep] + (
                [np.concatenate(parts[keep:])] if len(parts) > keep + 1 else parts[keep:])
            cells = cells[:max_pieces]
            continue
        v = voxels[cell]
        best = None
        for axis in range(3):
            for q in (15, 30, 50, 70, 85):
                cut = float(np.percentile(v[:, axis], q))
                left = cell[v[:, axis] <= cut]
                right = cell[v[:, axis] > cut]
                if len(left) < 4 or len(right) < 4:
                    continue
                total = waste(left)[0] + waste(right)[0]
                if best is None or total < best[0]:
                    best = (total, left, right)
        if best is None:
            break
        cells[worst:worst + 1] = [best[1], best[2]]
    cell_of = np.empty(len(voxels), int)
    for k, cell in enumerate(cells):
        cell_of[cell] = k
    pieces = []
    for k, cell in enumerate(cells):
        pts = np.concatenate([surface[cell_of[owner] == k], voxels[cell[interior[cell]]]])
        if len(pts) >= 4 and _hull_volume(pts) > 1e-12:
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
