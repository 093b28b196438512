"""A structured-light-like depth sensor noise model (jitted, any leading batch axes).

For a pixel with true depth z > 0 (metres):

    z_noisy = z + sigma(z) * n,  n ~ N(0, 1),
    sigma(z) = depth_sigma + depth_sigma_quadratic * z^2

(axial noise that grows with the square of the depth, as measured for Kinect-like
structured-light sensors: Nguyen, Izadi, Lovell 2012 report sigma ~ 0.0012 + 0.0019 (z - 0.4)^2
m; the default here, 0.0005 + 0.0025 z^2, gives ~1.3 mm at 0.55 m). A pixel is dropped (set
to 0, "no reading") with probability ``dropout_prob``, and pixels next to a depth
discontinuity (some 4-neighbour differs by more than ``edge_threshold`` metres, or is a hole)
are dropped with probability ``edge_dropout`` (structured-light sensors lose the pattern at
occluding edges). Holes stay holes; the noisy depth never goes negative (then it is 0).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

__all__ = ["SensorNoise", "apply_noise", "edge_mask"]


@dataclasses.dataclass(frozen=True)
class SensorNoise:
    """Noise parameters (frozen and hashable: static under jit).

    Attributes:
      depth_sigma: constant part of the axial standard deviation (m).
      depth_sigma_quadratic: coefficient of z^2 in the standard deviation (1/m).
      dropout_prob: probability that any valid pixel reads 0.
      edge_dropout: probability that a pixel at a depth discontinuity reads 0.
      edge_threshold: depth jump (m) between 4-neighbours that counts as a discontinuity.
    """

    depth_sigma: float = 0.0005
    depth_sigma_quadratic: float = 0.0025
    dropout_prob: float = 0.01
    edge_dropout: float = 0.5
    edge_threshold: float = 0.01

    def __post_init__(self):
        for name in ("depth_sigma", "depth_sigma_quadratic", "edge_threshold"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and value >= 0):
                raise ValueError(f"SensorNoise.{name} must be a number >= 0, got {value!r}")
        for name in ("dropout_prob", "edge_dropout"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 <= value <= 1):
                raise ValueError(f"SensorNoise.{name} must be in [0, 1], got {value!r}")


@functools.partial(jax.jit, static_argnames="threshold")
def edge_mask(depth: Float[Array, "*b H W"], threshold: float) -> Array:
    """Pixels with a 4-neighbour that is a hole or differs by more than ``threshold``."""
    valid = depth > 0
    edge = jnp.zeros(depth.shape, bool)
    for axis in (-1, -2):
        for shift in (1, -1):
            nb = jnp.roll(depth, shift, axis=axis)
            nb_valid = jnp.roll(valid, shift, axis=axis)
            jump = (jnp.abs(nb - depth) > threshold) | ~nb_valid
            # no wrap-around: the rolled-in border row/column is not a neighbour
            n = depth.shape[axis]
            idx = jnp.arange(n)
            border = idx == (0 if shift == 1 else n - 1)
            shape = [1] * depth.ndim
            shape[axis] = n
            edge = edge | (jump & ~border.reshape(shape))
    return edge & valid


@functools.partial(jax.jit, static_argnames="noise")
def _apply(key, depth, noise: SensorNoise):
    k_gauss, k_drop, k_edge = jax.random.split(key, 3)
    valid = jnp.isfinite(depth) & (depth > 0)
    z = jnp.where(valid, depth, 0.0)
    sigma = noise.depth_sigma + noise.depth_sigma_quadratic * z * z
    noisy = z + sigma * jax.random.normal(k_gauss, depth.shape, depth.dtype)
    drop = jax.random.uniform(k_drop, depth.shape) < noise.dropout_prob
    edge = edge_mask(z, noise.edge_threshold)
    drop |= edge & (jax.random.uniform(k_edge, depth.shape) < noise.edge_dropout)
    keep = valid & ~drop & (noisy > 0)
    return jnp.where(keep, noisy, 0.0).astype(depth.dtype)


def apply_noise(
    key: jax.Array, depth: Float[Array, "*b H W"], *, noise: SensorNoise
) -> Float[Array, "*b H W"]:
    """Applies :class:`SensorNoise` to depth maps (jitted; deterministic in ``key``).

    Args:
      key: a JAX PRNG key (one for the whole batch).
      depth: ``[*b, H, W]`` metres; 0 or NaN = no reading.
      noise: the noise parameters.

    Returns:
      Noisy depth of the same shape and dtype; holes and dropped pixels are 0.
    """
    if not isinstance(noise, SensorNoise):
        raise TypeError(f"noise must be a SensorNoise, got {type(noise).__name__}")
    depth = jnp.asarray(depth)
    if depth.ndim < 2 or depth.shape[-1] == 0 or depth.shape[-2] == 0:
        raise ValueError(f"depth must have shape [*b, H, W] with H, W > 0, got {depth.shape}")
    if not jnp.issubdtype(depth.dtype, jnp.floating):
        raise TypeError(f"depth must be floating point, got {depth.dtype}")
    return _apply(key, depth, noise)
