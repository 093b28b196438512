"""Plain NumPy reference of seed 004's heightmap extraction, hand envelope and distances.

Written tile by tile and point by point with Python loops (slow, obvious), following the
same definitions as ``jaxgrasp.planners.templates`` (see its module docstring).
"""

from __future__ import annotations

import numpy as np

SURFACE, VOID, OCCLUSION, BACKGROUND = 0, 1, 2, 3


def tile_centre(i: int, j: int, n: int, width: float) -> tuple[float, float]:
    step = width / n
    return (j + 0.5) * step - width / 2, (i + 0.5) * step - width / 2


def extract_heightmap(points, frame, viewpoint, table_normal, table_offset, *, n, width,
                      height_range, occlusion_threshold=0.5, background_points=()):
    """Heights ``[n*n]`` and types ``[n*n]`` of one heightmap (loops)."""
    low, high = height_range
    rot, origin = frame[:3, :3], frame[:3, 3]
    step = width / n
    local = [rot.T @ (np.asarray(p) - origin) for p in points]
    v = rot.T @ (np.asarray(viewpoint) - origin)
    thr = occlusion_threshold * step
    n_local = rot.T @ np.asarray(table_normal)
    off_local = table_offset - np.dot(table_normal, origin)
    bg_local = [rot.T @ (np.asarray(p) - origin) for p in background_points]
    heights = np.zeros(n * n)
    types = np.zeros(n * n, int)
    for i in range(n):
        for j in range(n):
            qx, qy = tile_centre(i, j, n, width)
            # 1. surface: highest point projecting into the tile
            best = -np.inf
            for p in local:
                col = int(np.floor((p[0] + width / 2) / step))
                row = int(np.floor((p[1] + width / 2) / step))
                if row == i and col == j:
                    best = max(best, p[2])
            if best > -np.inf:
                h, ty = best, SURFACE
            else:
                # 2. occlusion: sight line v->p beyond p passes near the tile centre
                occ = -np.inf
                for p in local:
                    d = p[:2] - v[:2]
                    dd = d @ d
                    if dd <= 1e-12:
                        continue
                    rel = np.array([qx, qy]) - v[:2]
                    t = rel @ d / dd
                    dist = abs(rel[0] * d[1] - rel[1] * d[0]) / np.sqrt(dd)
                    if t > 1.0 and dist < thr:
                        occ = max(occ, v[2] + t * (p[2] - v[2]))
                if occ > -np.inf:
                    h, ty = occ, OCCLUSION
                else:
                    h, ty = low, VOID
            # 3. background: table along the tile's line, other objects' points
            bg = -np.inf
            if abs(n_local[2]) > 1e-6:
                bg = (off_local - qx * n_local[0] - qy * n_local[1]) / n_local[2]
                if bg > high and n_local[2] < 0:  # in front of the plane, beyond the map
                    bg = -np.inf
            for p in bg_local:
                col = int(np.floor((p[0] + width / 2) / step))
                row = int(np.floor((p[1] + width / 2) / step))
                if row == i and col == j:
                    bg = max(bg, p[2])
            if bg > h:
                h, ty = bg, BACKGROUND
            heights[i * n + j] = min(max(h, low), high)
            types[i * n + j] = ty
    return heights, types


def hand_envelope(template_from_grasp, box, *, n, width, height_range):
    """Lowest height of the hand box over each tile (dense sampling of the line)."""
    low, high = height_range
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    grasp_from_template = np.linalg.inv(template_from_grasp)
    hs = np.linspace(low - 0.5, high + 0.5, 20001)
    out = np.zeros(n * n)
    for i in range(n):
        for j in range(n):
            qx, qy = tile_centre(i, j, n, width)
            pts = np.stack([np.full_like(hs, qx), np.full_like(hs, qy), hs, np.ones_like(hs)])
            g = (grasp_from_template @ pts)[:3]
            inside = np.all((g >= lo[:, None]) & (g <= hi[:, None]), 0)
            out[i * n + j] = hs[inside].min() if inside.any() else high
    return np.clip(out, low, high)


def apply_envelope(heights, types, envelope):
    heights, types = np.array(heights, float), np.array(types, int)
    for i in range(len(heights)):
        if types[i] == VOID or heights[i] < envelope[i]:
            heights[i], types[i] = envelope[i], VOID
    return heights, types


def distance_a(ch, ct, lh, lt, *, w1=50.0, w2=12.0):
    total = 0.0
    for i in range(len(ch)):
        w = w1 if (ct[i] == SURFACE and lt[i] == SURFACE) else w2
        total += w * abs(ch[i] - lh[i])
    s_sigma = total / len(ch)
    n_c = sum(1 for t in ct if t == SURFACE)
    n_l = sum(1 for t in lt if t == SURFACE)
    n_cl = sum(1 for a, b in zip(ct, lt) if a == b == SURFACE)
    ratio = n_cl / max(n_c, n_l) if max(n_c, n_l) > 0 else 0.0
    return s_sigma / min(max(ratio, 1e-3), 1.0)


def distance_b(ch, ct, lh, lt, *, k=(2.0, 1.0, 0.0, 1.0), k0=500.0):
    t = len(ch)
    o = 0.0
    for j, kj in enumerate(k):
        n_c = sum(1 for a in ct if a == j)
        n_l = sum(1 for b in lt if b == j)
        n_cl = sum(1 for a, b in zip(ct, lt) if a == b == j)
        o += kj * (max(n_c, n_l) - n_cl)
    s = sum(abs(a - b) for a, b in zip(ch, lh)) / t
    return k0 * s + o / t


def matching_cost(sigma, beta, gamma, *, k1, k2):
    def f(x, k):
        return 1.0 if not np.isfinite(x) else max(1.0 - np.exp(-k * x * x), 1e-4)

    return sigma / (f(beta, k1) * f(gamma, k2))


def box_scene_depth(half=(0.03, 0.05, 0.04), centre=(0.0, 0.0, 0.04), *, height=60, width=80,
                    pos=(0.0, -0.35, 0.45)):
    """Depth image of an axis-aligned box on the table z = 0 (analytic ray casting).

    Returns (DepthBatch, Camera).
    """
    import jax.numpy as jnp

    from jaxgrasp.scene.build import camera_from_spec
    from jaxgrasp.scene.spec import CameraSpec
    from jaxgrasp.types import DepthBatch

    cam = CameraSpec(height=height, width=width, pos=pos)
    camera = camera_from_spec(cam)
    pose = np.asarray(camera.world_from_camera, np.float64)
    fx, fy, cx, cy = (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy))
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    dirs = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], -1) @ pose[:3, :3].T
    o = pose[:3, 3]
    lo = np.asarray(centre) - np.asarray(half)
    hi = np.asarray(centre) + np.asarray(half)
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / dirs
        t1 = (hi - o) / dirs
        tt = -o[2] / dirs[..., 2]
    near = np.nanmax(np.minimum(t0, t1), -1)
    far = np.nanmin(np.maximum(t0, t1), -1)
    hit_box = (near <= far) & (near > 0)
    hit_table = tt > 0
    depth = np.where(hit_table, tt, 0.0)
    depth = np.where(hit_box & (near < np.where(hit_table, tt, np.inf)), near, depth)
    return DepthBatch(depth=jnp.asarray(depth, jnp.float32), camera=camera), camera
