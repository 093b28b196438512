"""NumPy references for the industrial planner (seed 003): RBF forward pass and p1..p12."""

from __future__ import annotations

import math

import numpy as np


def rbf_forward_np(centres, log_spread, weights, bias, active, x):
    """Outputs [N, 5] of an RBF network for inputs x [N, D] (plain NumPy loops)."""
    x = np.asarray(x, np.float64)
    out = np.zeros((len(x), len(bias)))
    for n, p in enumerate(x):
        y = np.array(bias, np.float64)
        for i in range(len(centres)):
            if not active[i]:
                continue
            d2 = float(np.sum((p - centres[i]) ** 2))
            h = math.exp(-math.log(2.0) * d2 / math.exp(2.0 * log_spread[i]))
            y = y + h * np.asarray(weights[i], np.float64)
        out[n] = y
    return out


def axis_terms_np(point, closing, axis_point, axis_dir, area, along_axis):
    """(distance, orientation) parameters about one axis, section 5 (p7/p8, p9/p10)."""
    rel = np.asarray(point) - np.asarray(axis_point)
    radial = rel - np.dot(rel, axis_dir) * np.asarray(axis_dir)
    v = float(np.linalg.norm(radial))
    threshold = 0.1 * math.sqrt(area)
    distance = 1.0 if (v < 1e-6 or v < threshold) else threshold / v
    if along_axis:
        return distance, abs(float(np.dot(closing, axis_dir)))
    if v < 1e-6:
        q_perp = np.asarray(closing) - np.dot(closing, axis_dir) * np.asarray(axis_dir)
        return distance, float(np.linalg.norm(q_perp))
    return distance, abs(float(np.dot(closing, radial / v)))


def slenderness_np(area, perimeter):
    """p3 = 4 sqrt(A) / P (the paper's slenderness; see features.py)."""
    return 4.0 * math.sqrt(area) / perimeter


def convex_intersection_shapely(a, b):
    """(area, perimeter, centroid) of the intersection of two 2D polygons (shapely)."""
    from shapely.geometry import Polygon

    inter = Polygon(a).buffer(0).intersection(Polygon(b).buffer(0))
    if inter.is_empty:
        return 0.0, 0.0, None
    return float(inter.area), float(inter.length), np.asarray(inter.centroid.coords[0])


def random_convex_polygon(rng, count, centre=(0.0, 0.0), radius=1.0):
    """A random convex polygon of ``count`` vertices (sorted angles on a jittered circle)."""
    angles = np.sort(rng.uniform(0, 2 * math.pi, count))
    r = radius * rng.uniform(0.7, 1.0)
    return np.stack([centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)], -1)
