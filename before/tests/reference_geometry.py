"""Plain NumPy references for jaxgrasp.geometry (loops where clearer)."""

import numpy as np


def quat_to_matrix(q):
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )


def quat_multiply(a, b):
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    va, vb = np.array([a1, a2, a3]), np.array([b1, b2, b3])
    w = a0 * b0 - va @ vb
    v = a0 * vb + b0 * va + np.cross(va, vb)
    return np.array([w, *v])


def deproject(depth, fx, fy, cx, cy):
    h, w = depth.shape
    out = np.zeros((h, w, 3))
    for v in range(h):
        for u in range(w):
            d = depth[v, u]
            if not np.isfinite(d) or d <= 0:
                d = 0.0
            out[v, u] = [(u - cx) * d / fx, (v - cy) * d / fy, d]
    return out


def normals_from_depth(depth, fx, fy, cx, cy):
    pts = deproject(depth, fx, fy, cx, cy)
    ok = np.isfinite(depth) & (depth > 0)
    h, w = depth.shape
    normals = np.zeros((h, w, 3))
    valid = np.zeros((h, w), bool)
    for v in range(1, h - 1):
        for u in range(1, w - 1):
            if not (ok[v, u] and ok[v, u - 1] and ok[v, u + 1] and ok[v - 1, u] and ok[v + 1, u]):
                continue
            n = np.cross(pts[v, u + 1] - pts[v, u - 1], pts[v + 1, u] - pts[v - 1, u])
            if n @ pts[v, u] > 0:
                n = -n
            norm = np.linalg.norm(n)
            if norm**2 <= 1e-12:
                continue
            normals[v, u] = n / norm
            valid[v, u] = True
    return normals, valid
