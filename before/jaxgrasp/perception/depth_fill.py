"""Dense depth (first used by the seed 002 planner): downsample, fill holes, smooth (jitted).

Klingbeil et al. (2011), section III-A.1, "interpolate and smooth the point cloud ... to
provide a dense map of the scene". The interpolation here is iterative neighbour averaging
with a fixed iteration count (each iteration gives every still-unknown pixel the mean of its
known 3x3 neighbours), followed by a normalised Gaussian filter. The mask of the pixels that
had a reading is kept: the planner never puts a contact on a pixel that was missing.

Every function works on one image ``[H, W]``; batch with ``jax.vmap``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from jaxgrasp.types import Camera

__all__ = [
    "dense_depth",
    "downsample_depth",
    "fill_holes",
    "gaussian_kernel",
    "gaussian_smooth",
    "working_camera",
]


def downsample_depth(
    depth: Float[Array, "H W"], factor: int
) -> tuple[Float[Array, "h w"], Bool[Array, "h w"]]:
    """Block mean of the valid readings over ``factor x factor`` blocks.

    The image is padded at the bottom/right with missing pixels to a multiple of ``factor``.
    A block is valid when at least half of its pixels had a reading.

    Args:
      depth: ``[H, W]`` metres, 0 or NaN = no reading.
      factor: integer block size (1 = no downsampling).
    Returns:
      (depth ``[ceil(H/f), ceil(W/f)]`` with 0 at invalid blocks, valid mask of the same shape).
    """
    valid = jnp.isfinite(depth) & (depth > 0)
    d = jnp.where(valid, depth, 0.0)
    if factor == 1:
        return d, valid
    height, width = depth.shape
    h = -(-height // factor)
    w = -(-width // factor)
    pad = ((0, h * factor - height), (0, w * factor - width))
    d = jnp.pad(d, pad)
    v = jnp.pad(valid, pad).astype(d.dtype)
    total = d.reshape(h, factor, w, factor).sum((1, 3))
    count = v.reshape(h, factor, w, factor).sum((1, 3))
    ok = 2.0 * count >= factor * factor
    mean = total / jnp.where(count > 0, count, 1.0)
    return jnp.where(ok, mean, 0.0), ok


def working_camera(camera: Camera, factor: int, height: int, width: int) -> Camera:
    """The camera of an image downsampled by ``factor`` (pixel centres kept consistent)."""
    offset = 0.5 * (factor - 1)
    return Camera(
        fx=camera.fx / factor,
        fy=camera.fy / factor,
        cx=(camera.cx - offset) / factor,
        cy=(camera.cy - offset) / factor,
        world_from_camera=camera.world_from_camera,
        height=height,
        width=width,
        pose_known=camera.pose_known,
    )


def _box3(x: Float[Array, "H W"]) -> Float[Array, "H W"]:
    """Sum over each pixel's 3x3 neighbourhood (zero outside the image)."""
    p = jnp.pad(x, 1)
    h, w = x.shape
    total = jnp.zeros_like(x)
    for dr in range(3):
        for dc in range(3):
            total = total + p[dr : dr + h, dc : dc + w]
    return total


def fill_holes(
    depth: Float[Array, "H W"], valid: Bool[Array, "H W"], iterations: int
) -> tuple[Float[Array, "H W"], Bool[Array, "H W"]]:
    """Iterative neighbour averaging: ``iterations`` passes over the unknown pixels.

    In each pass an unknown pixel with at least one known 3x3 neighbour becomes the mean of
    its known neighbours (and known from then on). Pixels still unknown at the end get the
    largest known depth (the background) and stay unknown in the returned mask.

    Returns:
      (filled depth ``[H, W]``, known mask ``[H, W]``).
    """

    def step(_, carry):
        d, k = carry
        kf = k.astype(d.dtype)
        total = _box3(d * kf)
        count = _box3(kf)
        grow = (~k) & (count > 0)
        d = jnp.where(grow, total / jnp.where(count > 0, count, 1.0), d)
        return d, k | grow

    d0 = jnp.where(valid, depth, 0.0)
    d, known = jax.lax.fori_loop(0, iterations, step, (d0, valid))
    background = jnp.max(jnp.where(known, d, 0.0))
    return jnp.where(known, d, background), known


def gaussian_kernel(sigma: float, radius: int) -> list[float]:
    """Normalised 1-D Gaussian taps ``[2 radius + 1]`` as Python floats (static)."""
    if radius == 0 or sigma <= 0:
        return [1.0]
    taps = [math.exp(-0.5 * (i / sigma) ** 2) for i in range(-radius, radius + 1)]
    total = sum(taps)
    return [t / total for t in taps]


def _conv_axis(x: Float[Array, "H W"], taps: list[float], axis: int) -> Float[Array, "H W"]:
    """Correlation with ``taps`` along ``axis``, zero outside the image."""
    radius = (len(taps) - 1) // 2
    pad = [(0, 0), (0, 0)]
    pad[axis] = (radius, radius)
    p = jnp.pad(x, pad)
    n = x.shape[axis]
    out = jnp.zeros_like(x)
    for i, t in enumerate(taps):
        out = out + t * jax.lax.slice_in_dim(p, i, i + n, axis=axis)
    return out


def gaussian_smooth(
    depth: Float[Array, "H W"], weight: Bool[Array, "H W"], *, sigma: float, radius: int
) -> Float[Array, "H W"]:
    """Normalised separable Gaussian filter: conv(d w) / conv(w), w the pixels to use.

    Pixels with no weighted neighbour keep their input value.
    """
    taps = gaussian_kernel(sigma, radius)
    w = weight.astype(depth.dtype)
    num = _conv_axis(_conv_axis(depth * w, taps, 0), taps, 1)
    den = _conv_axis(_conv_axis(w, taps, 0), taps, 1)
    ok = den > 1e-6
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), depth)


def dense_depth(
    depth: Float[Array, "H W"],
    *,
    factor: int,
    iterations: int,
    sigma: float,
    radius: int,
) -> tuple[Float[Array, "h w"], Bool[Array, "h w"], Bool[Array, "h w"]]:
    """Downsample, fill holes and smooth one depth map.

    Args:
      depth: ``[H, W]`` metres, 0 or NaN = no reading.
      factor: downsampling block size.
      iterations: hole-filling passes.
      sigma, radius: Gaussian smoothing (pixels of the downsampled map).
    Returns:
      (dense depth ``[h, w]``, measured mask (pixels that had a reading), known mask (pixels
      with a depth after filling)).
    """
    d, measured = downsample_depth(depth, factor)
    filled, known = fill_holes(d, measured, iterations)
    smooth = gaussian_smooth(filled, known, sigma=sigma, radius=radius)
    return smooth, measured, known
