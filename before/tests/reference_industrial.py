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
    """p3 = 4 pi A / P^2."""
    return 4.0 * math.pi * area / perimeter ** 2
