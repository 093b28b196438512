"""Perception shared by every depth planner before planning.

- :mod:`~jaxgrasp.perception.plane`: the one support-plane RANSAC (:func:`fit_plane`,
  :class:`Plane`) and the least-squares plane fit.
- :mod:`~jaxgrasp.perception.frames`: without a camera pose, the gravity-aligned planning
  frame built on the support plane, found in a planner's ``prepare`` and applied at the end
  of its ``plan``.
- :mod:`~jaxgrasp.perception.segmentation`: seed 004's tabletop segmentation (table plane,
  object points, clusters), shared by the depth planners.
- :mod:`~jaxgrasp.perception.validate`: the one rule for bad depth (:func:`check_depth` at the
  public boundary, :func:`depth_status` inside jit).
"""

from jaxgrasp.perception.frames import (
    SupportFrame,
    estimate_support_frame,
    invert_pose,
    result_in_camera_frame,
    transform_grasps,
)
from jaxgrasp.perception.plane import Plane, fit_plane, least_squares_plane, ransac_samples

__all__ = [
    "Plane",
    "SupportFrame",
    "estimate_support_frame",
    "fit_plane",
    "invert_pose",
    "least_squares_plane",
    "ransac_samples",
    "result_in_camera_frame",
    "transform_grasps",
]
