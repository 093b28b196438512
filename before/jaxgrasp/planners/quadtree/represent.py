"""Stage 1, the paper's section II: the image representation of one binary image.

Threshold, keep the largest 8-connected blob, eliminate holes (negative of the blob, flood
the background from the border with 4-connectivity, add the unreached holes back), smooth
with the 3x3 binomial (Gaussian, ``ksize=3``) kernel and take 3x3 Sobel gradients. The final
uint8 image has exterior 0, interior 255 and a boundary shell two pixels wide whose grey level
1..254 encodes the gradient orientation o in [0, pi): ``grey = 1 + floor(o * 254 / pi)``.
Connected components use max-label propagation with pointer jumping under a
``lax.while_loop`` bounded by ``QuadtreeConfig.cc_max_iterations``.

Every function here is written for one image ``[H, W]``; the public stage functions accept any
leading batch axes (a plain ``vmap``, for tests and experiments; the planner itself is
batched by :func:`jaxgrasp.planners.protocol.batched`).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Bool, Float, UInt8

from jaxgrasp.planners.quadtree.config import QuadtreeConfig
from jaxgrasp.types import pytree_dataclass

__all__ = ["FIX", "ImageRepresentation", "as_uint8", "binarize", "check_images", "fill_holes",
           "largest_component", "represent", "represent_one", "sobel"]

FIX = 4096  # fixed-point scale of positions (pixels * 4096)


# --------------------------------------------------------------------------------------
# Look-up tables of the grey-level encoding (numpy constants)

def _orientation_of_grey() -> np.ndarray:
    """Bin-centre orientation of each grey level (0 for 0 and 255)."""
    grey = np.arange(256, dtype=np.float64)
    theta = (grey - 0.5) * np.pi / 254.0
    theta[0] = 0.0
    theta[255] = 0.0
    return theta


THETA_LUT = _orientation_of_grey()
SHELL_LUT = (np.arange(256) >= 1) & (np.arange(256) <= 254)
COS2_LUT = np.where(SHELL_LUT, np.floor(np.cos(2 * THETA_LUT) * FIX + 0.5), 0).astype(np.int32)
SIN2_LUT = np.where(SHELL_LUT, np.floor(np.sin(2 * THETA_LUT) * FIX + 0.5), 0).astype(np.int32)
NX_LUT = np.floor(np.cos(THETA_LUT) * FIX + 0.5).astype(np.int32)
NY_LUT = np.floor(np.sin(THETA_LUT) * FIX + 0.5).astype(np.int32)


# --------------------------------------------------------------------------------------
# Stage 1: image representation


@pytree_dataclass
class ImageRepresentation:
    """The paper's final image and its by-products.

    Attributes:
      final: ``[*batch, H, W]`` uint8: 0 exterior, 255 interior, 1..254 boundary shell.
      solid: ``[*batch, H, W]`` bool: the largest blob with its holes filled.
      magnitude: ``[*batch, H, W]`` float32 Sobel gradient magnitude of the smoothed solid.
      orientation: ``[*batch, H, W]`` float32 gradient orientation in [0, pi).
      converged: ``[*batch]`` bool, connected components converged within the bound.
    """

    final: UInt8[Array, "*batch H W"]
    solid: Bool[Array, "*batch H W"]
    magnitude: Float[Array, "*batch H W"]
    orientation: Float[Array, "*batch H W"]
    converged: Bool[Array, "*batch"]


def check_images(images: Any, *, name: str = "images") -> jax.Array | np.ndarray:
    """Validates an image argument (uint8 or bool, ``[*batch, H, W]``, non-empty)."""
    if images is None:
        raise TypeError(f"{name} must be an array of shape [*batch, H, W], got None")
    if not hasattr(images, "dtype") or not hasattr(images, "shape"):
        images = np.asarray(images)
    dtype = np.dtype(images.dtype)
    if dtype not in (np.dtype(np.uint8), np.dtype(bool)):
        raise TypeError(f"{name} must be uint8 or bool, got dtype {dtype}")
    if images.ndim < 2:
        raise ValueError(f"{name} must have shape [*batch, H, W], got shape {images.shape}")
    if images.shape[-2] < 3 or images.shape[-1] < 3:
        raise ValueError(f"{name} must be at least 3x3 pixels, got shape {images.shape}")
    if any(s == 0 for s in images.shape):
        raise ValueError(f"{name} is empty: shape {images.shape}")
    return images



def as_uint8(images) -> jax.Array:
    """Bool images become uint8 {0, 255} (one compiled program serves both dtypes)."""
    images = jnp.asarray(images)
    if images.dtype == jnp.bool_:
        return images.astype(jnp.uint8) * jnp.uint8(255)
    return images



def _leading(fn, images, *args):
    """Maps a one-image function over every leading axis of ``images`` (a plain vmap)."""
    batch = images.shape[:-2]
    flat = images.reshape((-1, *images.shape[-2:]))
    out = jax.vmap(lambda im: fn(im, *args))(flat)
    return jax.tree.map(lambda x: x.reshape((*batch, *x.shape[1:])), out)


def binarize(images: Any, *, threshold: int = 127) -> Bool[Array, "*batch H W"]:
    """Object pixels: ``image > threshold`` for uint8, the image itself for bool."""
    images = jnp.asarray(images)
    if images.dtype == jnp.bool_:
        return images
    return images > jnp.uint8(threshold)


_OFFSETS_4 = ((-1, 0), (0, -1), (0, 1), (1, 0))


def _segmented_max(values, starts, axis: int):
    """Prefix max along ``axis`` restarted where ``starts`` is True (associative scan)."""

    def combine(a, b):
        value_a, flag_a = a
        value_b, flag_b = b
        return jnp.where(flag_b, value_b, jnp.maximum(value_a, value_b)), flag_a | flag_b

    return lax.associative_scan(combine, (values, starts), axis=axis)[0]


def suffix_min(values, axis: int):
    """Suffix minimum along ``axis`` (associative scan; lax.cummin is quadratic on CPU)."""
    return lax.associative_scan(jnp.minimum, values, axis=axis, reverse=True)


def _label(mask: Bool[Array, "H W"], *, connectivity: int, max_iterations: int):
    """Connected components: every pixel gets the largest flat index of its component.

    Each iteration takes the label maximum over whole row runs and column runs of the mask
    (segmented scans), over the diagonal neighbours for 8-connectivity, then jumps pointers
    once (a label is a pixel index of the same component, so ``labels[labels]`` is too).
    Returns (labels ``[H, W]`` int32, -1 off the mask; converged flag).
    """
    height, width = mask.shape
    index = jnp.arange(height * width, dtype=jnp.int32).reshape(height, width)
    rows = jnp.arange(height, dtype=jnp.int32)[:, None]
    cols = jnp.arange(width, dtype=jnp.int32)[None, :]
    left = jnp.pad(mask, ((0, 0), (1, 0)))[:, :-1]
    above = jnp.pad(mask, ((1, 0), (0, 0)))[:-1, :]
    row_start = mask & ~left
    col_start = mask & ~above
    row_end = jnp.clip(suffix_min(jnp.where(mask, width, cols), 1) - 1, 0, width - 1)
    col_end = jnp.clip(suffix_min(jnp.where(mask, height, rows), 0) - 1, 0, height - 1)
    row_end_flat = (rows * width + row_end).reshape(-1)
    col_end_flat = (col_end * width + cols).reshape(-1)
    labels0 = jnp.where(mask, index, -1)
    diagonals = ((-1, -1), (-1, 1), (1, -1), (1, 1)) if connectivity == 8 else ()

    def body(state):
        labels, _, it = state
        new = _segmented_max(labels, row_start, 1).reshape(-1)[row_end_flat]
        new = jnp.where(mask, new.reshape(height, width), -1)
        new = _segmented_max(new, col_start, 0).reshape(-1)[col_end_flat]
        new = jnp.where(mask, new.reshape(height, width), -1)
        if diagonals:
            padded = jnp.pad(new, 1, constant_values=-1)
            for dr, dc in diagonals:
                new = jnp.maximum(new, padded[1 + dr:1 + dr + height, 1 + dc:1 + dc + width])
            new = jnp.where(mask, new, -1)
        flat = new.reshape(-1)
        new = jnp.where(flat >= 0, flat[jnp.maximum(flat, 0)], -1).reshape(height, width)
        return new, jnp.any(new != labels), it + 1

    labels, changed, _ = lax.while_loop(
        lambda s: s[1] & (s[2] < max_iterations), body, (labels0, jnp.array(True), 0)
    )
    return labels, ~changed


def _largest_component_one(mask, max_iterations):
    """Largest 8-connected component of one mask (ties: the smallest root index)."""
    labels, converged = _label(mask, connectivity=8, max_iterations=max_iterations)
    flat = labels.reshape(-1)
    counts = jnp.zeros(flat.shape, jnp.int32).at[jnp.maximum(flat, 0)].add(
        (flat >= 0).astype(jnp.int32))
    root = jnp.argmax(counts)
    blob = (labels == root) & mask & (counts[root] > 0)
    return blob, converged



def largest_component(mask: Bool[Array, "*batch H W"], *, max_iterations: int = 256):
    """The largest 8-connected component (the paper's blob analysis).

    Args:
      mask: ``[*batch, H, W]`` bool.
      max_iterations: bound on label-propagation iterations.
    Returns:
      (blob ``[*batch, H, W]`` bool, converged ``[*batch]`` bool). Ties between components of
      equal area go to the one whose largest row-major pixel index is smallest.
    """
    mask = check_images(mask, name="mask")
    return _leading(_largest_component_one, jnp.asarray(mask, bool), max_iterations)


def _fill_holes_one(blob, max_iterations):
    """Hole elimination: flood the negative from a one-pixel frame, add the rest back."""
    negative = jnp.pad(~blob, 1, constant_values=True)
    labels, converged = _label(negative, connectivity=4, max_iterations=max_iterations)
    background = labels == labels[0, 0]
    return ~background[1:-1, 1:-1], converged


def fill_holes(blob: Bool[Array, "*batch H W"], *, max_iterations: int = 256):
    """Fills the holes of ``blob``: pixels of the negative not 4-connected to the border.

    Returns:
      (solid ``[*batch, H, W]`` bool, converged ``[*batch]`` bool).
    """
    blob = check_images(blob, name="blob")
    return _leading(_fill_holes_one, jnp.asarray(blob, bool), max_iterations)


def _reflect101(x):
    """Pads a 2D array by one pixel, mirrored without the edge (OpenCV BORDER_REFLECT_101)."""
    return jnp.pad(x, 1, mode="reflect")


def _smooth_one(solid):
    """3x3 binomial smoothing ([1, 2, 1] / 4 separable) of the solid, float32."""
    x = solid.astype(jnp.float32)
    p = _reflect101(x)
    rows = 0.25 * p[:-2, :] + 0.5 * p[1:-1, :] + 0.25 * p[2:, :]
    return 0.25 * rows[:, :-2] + 0.5 * rows[:, 1:-1] + 0.25 * rows[:, 2:]


def _sobel_one(smooth):
    """3x3 Sobel derivatives (d/dcol, d/drow) of one float image, OpenCV's correlation."""
    p = _reflect101(smooth)
    diff_x = p[:, 2:] - p[:, :-2]  # [H+2, W]
    gx = diff_x[:-2] + 2.0 * diff_x[1:-1] + diff_x[2:]
    diff_y = p[2:, :] - p[:-2, :]  # [H, W+2]
    gy = diff_y[:, :-2] + 2.0 * diff_y[:, 1:-1] + diff_y[:, 2:]
    return gx, gy


def sobel(solid: Bool[Array, "*batch H W"]):
    """Smoothing and Sobel gradients of a binary image.

    Returns:
      (gx, gy) ``[*batch, H, W]`` float32: derivatives along columns and rows of the 3x3
      binomial-smoothed image (OpenCV's ``GaussianBlur(ksize=3)`` then ``Sobel(ksize=3)``,
      border BORDER_REFLECT_101).
    """
    solid = check_images(solid, name="solid")
    return _leading(lambda s: _sobel_one(_smooth_one(s)), jnp.asarray(solid, bool))


def _orientation(gx, gy):
    """Gradient orientation in [0, pi) (0 where the gradient vanishes)."""
    gx = jnp.where(gx == 0, 0.0, gx)
    gy = jnp.where(gy == 0, 0.0, gy)
    theta = jnp.arctan2(gy, gx)
    theta = jnp.where(theta < 0, theta + jnp.float32(np.pi), theta)
    return jnp.where(theta >= jnp.float32(np.pi), theta - jnp.float32(np.pi), theta)


def represent_one(image: UInt8[Array, "H W"], *, config: QuadtreeConfig) -> ImageRepresentation:
    """Stage 1 on one uint8 image (object where ``> config.threshold``)."""
    mask = binarize(image, threshold=config.threshold)
    blob, ok1 = _largest_component_one(mask, config.cc_max_iterations)
    solid, ok2 = _fill_holes_one(blob, config.cc_max_iterations)
    gx, gy = _sobel_one(_smooth_one(solid))
    magnitude = jnp.sqrt(gx * gx + gy * gy)
    orientation = _orientation(gx, gy)
    grey = 1 + jnp.clip(jnp.floor(orientation * jnp.float32(254.0 / np.pi)), 0, 253)
    padded = jnp.pad(solid, 1, constant_values=False)
    height, width = solid.shape
    neigh = [padded[1 + dr:1 + dr + height, 1 + dc:1 + dc + width] for dr, dc in _OFFSETS_4]
    any_in = neigh[0] | neigh[1] | neigh[2] | neigh[3]
    all_in = neigh[0] & neigh[1] & neigh[2] & neigh[3]
    shell = (solid & ~all_in) | (~solid & any_in)
    final = jnp.where(shell, grey.astype(jnp.uint8),
                      jnp.where(solid, jnp.uint8(255), jnp.uint8(0)))
    return ImageRepresentation(final=final, solid=solid, magnitude=magnitude,
                               orientation=orientation, converged=ok1 & ok2)


def represent(images: Any, *, config: QuadtreeConfig | None = None) -> ImageRepresentation:
    """The paper's image representation of ``images`` ``[*batch, H, W]`` (uint8 or bool).

    Args:
      images: ``[*batch, H, W]`` uint8 (object where ``> config.threshold``) or bool.
      config: uses ``threshold`` and ``cc_max_iterations`` (default :class:`QuadtreeConfig`).
    Returns:
      :class:`ImageRepresentation` with batch shape ``*batch``.
    """
    images = check_images(images)
    config = QuadtreeConfig() if config is None else config
    return _leading(lambda image: represent_one(image, config=config), as_uint8(images))
