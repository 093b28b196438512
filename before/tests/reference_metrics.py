"""NumPy/scipy references of jaxgrasp.sim.metrics (graspnetAPI's force closure, Dex-Net's
friction cones and the exact Ferrari-Canny epsilon from a Qhull hull)."""

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def force_closure_ref(p1, n1, p2, n2, mu, use_abs_value=True):
    """graspnetAPI PointGraspMetrics3D.force_closure for one pair (normals outward)."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    n1, n2 = -np.asarray(n1, float), -np.asarray(n2, float)
    if (p1 == p2).all():
        return False
    for normal, contact, other in [(n1, p1, p2), (n2, p2, p1)]:
        if np.linalg.norm(normal) == 0:
            return False
        diff = other - contact
        proj = normal.dot(diff) / np.linalg.norm(normal)
        if use_abs_value:
            proj = abs(proj)
        if proj < 0:
            return False
        alpha = np.arccos(np.clip(proj / np.linalg.norm(diff), -1.0, 1.0))
        if alpha > np.arctan(mu):
            return False
    return True


def tangents_ref(n):
    n = n / np.linalg.norm(n)
    axis = np.zeros(3)
    axis[np.argmin(np.abs(n))] = 1.0
    t1 = np.cross(n, axis)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def wrenches_ref(points, normals_in, mu, center, num_edges=8, torque_scaling=1.0):
    """Primitive wrenches [C * m, 6] with Dex-Net's cone edges n + mu * tangent."""
    out = []
    for p, n in zip(np.asarray(points, float), np.asarray(normals_in, float)):
        n = n / np.linalg.norm(n)
        t1, t2 = tangents_ref(n)
        for j in range(num_edges):
            a = 2 * np.pi * j / num_edges
            f = n + mu * (np.cos(a) * t1 + np.sin(a) * t2)
            out.append(np.concatenate([f, torque_scaling * np.cross(p - center, f)]))
    return np.array(out)


def epsilon_ref(wrenches):
    """Exact epsilon: distance from the origin to the hull boundary, 0 if outside or flat."""
    try:
        eq = ConvexHull(np.asarray(wrenches, float)).equations
    except QhullError:
        return 0.0
    if np.any(eq[:, -1] > 0):
        return 0.0
    return float(np.min(-eq[:, -1]))
