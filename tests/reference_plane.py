"""NumPy reference of the one support-plane RANSAC (jaxgrasp.perception.plane.fit_plane).

Takes the same point triples as the JAX version (its sampler is a documented function of
the key) and does the rest in plain NumPy loops.
"""

from __future__ import annotations

import numpy as np


def least_squares_plane(points, mask):
    """Unit normal (sign arbitrary), offset and centroid of the points under ``mask``."""
    sel = np.asarray(points, np.float64)[mask]
    centroid = sel.mean(0)
    _, vecs = np.linalg.eigh((sel - centroid).T @ (sel - centroid))
    normal = vecs[:, 0]
    return normal, float(normal @ centroid), centroid


def fit_plane(points, valid, triples, *, inlier_threshold, refine_iterations,
              viewpoint=None, up_hint=(0.0, 0.0, 1.0), min_inlier_fraction=0.0,
              min_inliers=3, score_stride=1):
    """(normal, offset, inliers, inlier_fraction, found) by RANSAC over the given triples.

    The hypotheses are scored on every ``score_stride``-th point; everything after the
    choice of the best one uses every point."""
    valid = np.asarray(valid, bool)
    pts = np.where(valid[:, None], np.asarray(points, np.float64), 0.0)
    score_pts, score_valid = pts[::score_stride], valid[::score_stride]
    best, best_count = (np.zeros(3), 0.0), -1
    for tri in np.asarray(triples):
        a, b, c = pts[tri]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            n, count = np.zeros(3), 0
        else:
            n = n / np.linalg.norm(n)
            count = int(np.sum((np.abs(score_pts @ n - n @ a) < inlier_threshold)
                               & score_valid))
        if count > best_count:
            best, best_count = (n, float(n @ a)), count
    n, h = best
    inliers = valid & (np.abs(pts @ n - h) < inlier_threshold)
    for _ in range(refine_iterations):
        n, h, _ = least_squares_plane(pts, inliers)
        inliers = valid & (np.abs(pts @ n - h) < inlier_threshold)
    n, h, _ = least_squares_plane(pts, inliers)
    if viewpoint is not None:
        flip = n @ np.asarray(viewpoint, np.float64) - h < 0
    else:
        flip = n @ np.asarray(up_hint, np.float64) < 0
    if flip:
        n, h = -n, -h
    fraction = inliers.sum() / max(valid.sum(), 1)
    found = inliers.sum() >= min_inliers and fraction >= min_inlier_fraction
    return n, h, inliers, fraction, found
