"""Re-export of :mod:`jaxgrasp.perception.depth_fill` (the dense depth moved to perception/)."""

from jaxgrasp.perception.depth_fill import (
    dense_depth,
    downsample_depth,
    fill_holes,
    gaussian_kernel,
    gaussian_smooth,
    working_camera,
)

__all__ = [
    "dense_depth",
    "downsample_depth",
    "fill_holes",
    "gaussian_kernel",
    "gaussian_smooth",
    "working_camera",
]
