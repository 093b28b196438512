"""Moved to :mod:`jaxgrasp.perception.segmentation` (perception shared by depth planners).

This module re-exports it so that old imports keep working.
"""

from jaxgrasp.perception.segmentation import (
    Plane,
    Segmentation,
    cluster_points,
    fit_plane_ransac,
    object_mask,
    refine_plane,
    segment_scene,
    subsample,
)

__all__ = [
    "Plane",
    "Segmentation",
    "cluster_points",
    "fit_plane_ransac",
    "object_mask",
    "refine_plane",
    "segment_scene",
    "subsample",
]
