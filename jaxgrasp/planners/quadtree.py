"""Seed 000: a fast planar grasp planner on binary images (quadtree sampling of the boundary).

The paper's pipeline, as pure functions of one image, vmapped over any leading batch axes:

1. Image representation (paper section II). Threshold, keep the largest 8-connected blob,
   eliminate holes (negative of the blob, flood the background from the border with
   4-connectivity, add the unreached holes back), smooth with the 3x3 binomial (Gaussian,
   ``ksize=3``) kernel and take 3x3 Sobel gradients. The final uint8 image has exterior 0,
   interior 255 and a boundary shell two pixels wide (the solid pixels with a 4-neighbour
   outside and the outside pixels with a 4-neighbour inside) whose grey level 1..254 encodes
   the gradient orientation o in [0, pi): ``grey = 1 + floor(o * 254 / pi)``. The smoothed
   binary image holds multiples of 1/16 and its Sobel gradients are exact in float32, so the
   JAX path and the OpenCV reference (``tests/reference_quadtree.py``) agree exactly up to
   the float32 ``atan2`` (grey level +-1 where the angle falls on a quantisation boundary).
   Connected components use max-label propagation with pointer jumping under a
   ``lax.while_loop`` bounded by ``QuadtreeConfig.cc_max_iterations``.
2. Quadtree sampling (section III). Level l splits the object's bounding box into
   2^l x 2^l windows; a window without shell pixels is discarded; each remaining window
   gives the first shell pixel on its x-midline (the column through its centre, scanned
   top to bottom) and on its y-midline (the row through its centre, scanned left to right).
   Levels run breadth-first: the nodes of level l + 1 are the children of the kept nodes of
   level l, compacted to ``max_nodes`` (padding + mask; ``info["truncated"]`` says when
   nodes were dropped). The search stops after the first level whose best cost is below
   ``max_cost``, at pixel level (windows of one pixel), or after ``max_levels``.
3. Features of each sampled point p with grey level g (normal line at angle o(g), the bin
   centre): the inward sense of the normal is the one along which a short probe reaches the
   interior (255) before the exterior (0); the opposite contact is the first non-interior
   pixel after the ray has entered the interior (a vectorised march in one-pixel steps in
   fixed-point arithmetic, the same answer as the paper's binary search on this two-valued
   line; consecutive samples are 8-neighbours, so the march never jumps over a shell pixel,
   and where it steps diagonally from the interior into the exterior, the shell pixel beside
   the step gives the normal).
   - sigma_g (curvature): circular standard deviation of the shell orientations in the
     window, on the doubled angle because orientations have period pi:
     ``sigma_g = sqrt(2 (1 - R)) / 2`` with ``R = |mean(exp(2 i o))|`` (radians, in
     [0, 0.71]). The paper's plain standard deviation of the grey-level histogram would call
     a straight edge at o ~ 0 (grey 1 and 254 mixed) curved; this is the reconstruction.
   - theta_n (parallelism): angle between the two normal lines, in [0, pi / 2].
   - d_cm: perpendicular distance from the centre of area to the grasp line, divided by
     half the diagonal of the object's bounding box (so d_cm <= 1 inside the box).
   - cost = a * sigma_g + b * theta_n + c * d_cm (the paper's a, b, c). The line p -> p' lies
     along the first normal, so the first contact is inside its friction cone; the second is
     inside its cone iff theta_n <= atan(mu). With a, c >= 0, choosing
     ``b = (1 + cone_margin) / atan(mu)`` makes every pair outside the cone cost more than 1
     (the paper: "tuned the parallelism coefficient to return a value greater than unity for
     unstable configurations"). The cone is also checked explicitly.
   - Collision, the paper's linear model of parallel fingers: a rectangle per finger, outside
     each contact along the closing axis, from ``finger_clearance_px`` to
     ``finger_clearance_px + finger_thickness_px`` and ``pad_width_px`` across, must hold no
     object pixel (shell or interior); the opening must lie within the gripper's stroke.
     Only the ``collision_candidates`` cheapest feasible candidates of a level are checked.
4. Output: K grasps (best first) in the image-plane frame (below), the contact pixels and
   features in ``PlanResult.info``, and :func:`lift_to_3d` / :func:`plan_from_depth` for 3D.

Image-plane frame: x = column * pixel_size, y = row * pixel_size, z = 0 on the part's top face
and +z into the image (for a top-down camera, the viewing direction: the approach). A grasp's
closing axis (+x of the grasp frame) runs from contact 1 (the sampled point) to contact 2.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from jax import lax
from jaxtyping import Array, Bool, Float, UInt8

from jaxgrasp.geometry import grasp_frame, matrix_to_quat, safe_norm
from jaxgrasp.grippers import GripperSpec
from jaxgrasp.perception.frames import plans_in_support_frame
from jaxgrasp.perception.validate import check_depth_batch, depth_status, plan_status
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import DepthBatch, Grasps, PlanResult, Reason, pytree_dataclass

__all__ = [
    "ImageRepresentation",
    "QuadtreeConfig",
    "QuadtreeParams",
    "binarize",
    "default_params",
    "fill_holes",
    "grasp_cost",
    "largest_component",
    "lift_to_3d",
    "load_config",
    "plan",
    "plan_from_depth",
    "plan_on_representation",
    "represent",
    "sobel",
]

FORMAT_VERSION = 1
_FIX = 4096  # fixed-point scale of positions (pixels * 4096)
_HALF = 2048  # fixed-point scale of half-pixel steps along a unit direction
_BIG = 1 << 20


# --------------------------------------------------------------------------------------
# Configuration and parameters


@dataclasses.dataclass(frozen=True)
class QuadtreeConfig:
    """Static settings of the quadtree planner (hashable; static under jit).

    The paper gives no numbers for these; defaults fit a PR2-like gripper (9 cm stroke,
    1 cm fingers, 2.2 cm pads) seen at 0.5 mm per pixel.

    Attributes:
      threshold: a uint8 pixel is object when ``> threshold`` (bool images are taken as is).
      max_levels: deepest quadtree level (level l has 2^l x 2^l windows); 10 reaches pixel
        level for bounding boxes up to 1024 pixels.
      max_nodes: nodes kept per level (padding + mask).
      num_grasps: K, grasps returned (best first).
      max_cost: the paper's user-specified maximum cost; the search stops at the first level
        whose best feasible cost is below it, and only grasps below it are valid.
      mu: friction coefficient of the friction cone (half-angle atan(mu)).
      cone_margin: b = (1 + cone_margin) / atan(mu) in :func:`default_params`.
      pixel_size: metres per pixel (for ``opening_m`` and the image-plane frame).
      max_opening_px: the gripper's stroke (the paper's maximum grip length), pixels.
      min_opening_px: smallest opening, pixels.
      finger_thickness_px: finger size along the closing axis, pixels.
      pad_width_px: pad size across the closing axis, pixels.
      finger_clearance_px: gap between a contact and its finger rectangle: skips the shell and
        tolerates a misalignment of atan(clearance / (pad_width / 2)) between the pad and
        the edge (the pad closes onto the edge; only the approach must be free).
      collision_candidates: cheapest feasible candidates per level checked for collision.
      probe_steps: one-pixel steps of the probe that decides the inward sense of a normal.
      cc_max_iterations: bound on the label-propagation iterations of connected components.
    """

    threshold: int = 127
    max_levels: int = 10
    max_nodes: int = 1024
    num_grasps: int = 1
    max_cost: float = 0.3
    mu: float = 0.5
    cone_margin: float = 0.05
    pixel_size: float = 0.0005
    max_opening_px: int = 180
    min_opening_px: int = 0
    finger_thickness_px: int = 20
    pad_width_px: int = 44
    finger_clearance_px: int = 6
    collision_candidates: int = 64
    probe_steps: int = 6
    cc_max_iterations: int = 256

    def __post_init__(self):
        ints = dict(max_levels=1, max_nodes=1, num_grasps=1, max_opening_px=1,
                    finger_thickness_px=1, pad_width_px=1, collision_candidates=1,
                    probe_steps=2, cc_max_iterations=1, min_opening_px=0,
                    finger_clearance_px=0, threshold=0)
        for name, low in ints.items():
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < low:
                raise ValueError(f"QuadtreeConfig.{name} must be an int >= {low}, got {value!r}")
        check_num_grasps(self.num_grasps)
        if self.threshold > 254:
            raise ValueError(f"QuadtreeConfig.threshold must be <= 254, got {self.threshold}")
        if self.max_levels > 14:
            raise ValueError(f"QuadtreeConfig.max_levels must be <= 14, got {self.max_levels}")
        if not self.mu > 0:
            raise ValueError(f"QuadtreeConfig.mu must be > 0, got {self.mu!r}")
        if not self.pixel_size > 0:
            raise ValueError(f"QuadtreeConfig.pixel_size must be > 0, got {self.pixel_size!r}")
        if self.min_opening_px > self.max_opening_px:
            raise ValueError("QuadtreeConfig.min_opening_px must be <= max_opening_px")
        if self.cone_margin < 0:
            raise ValueError(f"QuadtreeConfig.cone_margin must be >= 0, got {self.cone_margin}")

    @property
    def march_steps(self) -> int:
        """One-pixel steps of the opposite-point march (covers the stroke)."""
        return self.max_opening_px + self.probe_steps + 4

    @classmethod
    def from_gripper(cls, gripper: GripperSpec, *, pixel_size: float, **overrides: Any):
        """A config whose stroke, finger and pad sizes are the gripper's, in pixels."""
        if not pixel_size > 0:
            raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
        base = dict(
            pixel_size=float(pixel_size),
            max_opening_px=max(1, int(math.floor(gripper.max_width / pixel_size))),
            min_opening_px=int(math.ceil(gripper.min_width / pixel_size)),
            finger_thickness_px=max(1, int(math.ceil(gripper.finger_thickness / pixel_size))),
            pad_width_px=max(1, int(math.ceil(gripper.pad_width / pixel_size))),
        )
        base.update(overrides)
        return cls(**base)


@pytree_dataclass
class QuadtreeParams:
    """Cost weights (differentiable leaves): cost = a sigma_g + b theta_n + c d_cm.

    Attributes:
      a: weight of the curvature sigma_g (the paper's a), scalar array.
      b: weight of the parallelism theta_n (the paper's b), scalar array.
      c: weight of the centre distance d_cm (the paper's c), scalar array.
    """

    a: Float[Array, ""]
    b: Float[Array, ""]
    c: Float[Array, ""]


def default_params(config: QuadtreeConfig, *, a: float = 0.5,
                   c: float = 0.5) -> QuadtreeParams:
    """Default weights; b = (1 + cone_margin) / atan(mu) so pairs outside the cone cost > 1."""
    b = (1.0 + config.cone_margin) / math.atan(config.mu)
    f32 = lambda v: jnp.asarray(v, jnp.float32)
    return QuadtreeParams(a=f32(a), b=f32(b), c=f32(c))


def load_config(*, path: str | Path | None = None, **overrides: Any):
    """Reads ``configs/planners/quadtree.yaml`` (or ``path``): returns (config, params).

    The YAML holds a ``config`` mapping of :class:`QuadtreeConfig` fields and a ``params``
    mapping with ``a`` and ``c`` (and optionally ``b``; default from mu). ``overrides``
    replace config fields.
    """
    if path is None:
        path = Path(__file__).resolve().parents[2] / "configs" / "planners" / "quadtree.yaml"
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"path: no such file {str(path)!r}")
    data = yaml.safe_load(path.read_text()) or {}
    cfg = dict(data.get("config", {}))
    known = {f.name for f in dataclasses.fields(QuadtreeConfig)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ValueError(f"path: {str(path)!r} has unknown config keys {unknown}")
    cfg.update(overrides)
    config = QuadtreeConfig(**cfg)
    weights = dict(data.get("params", {}))
    b = weights.pop("b", None)
    params = default_params(config, **weights)
    if b is not None:
        params = params.replace(b=jnp.asarray(b, jnp.float32))
    return config, params


# --------------------------------------------------------------------------------------
# Look-up tables of the grey-level encoding (numpy constants)


def _orientation_of_grey() -> np.ndarray:
    """Bin-centre orientation of each grey level (0 for 0 and 255)."""
    grey = np.arange(256, dtype=np.float64)
    theta = (grey - 0.5) * np.pi / 254.0
    theta[0] = 0.0
    theta[255] = 0.0
    return theta


_THETA_LUT = _orientation_of_grey()
_SHELL_LUT = (np.arange(256) >= 1) & (np.arange(256) <= 254)
_COS2_LUT = np.where(_SHELL_LUT, np.floor(np.cos(2 * _THETA_LUT) * _FIX + 0.5), 0).astype(np.int32)
_SIN2_LUT = np.where(_SHELL_LUT, np.floor(np.sin(2 * _THETA_LUT) * _FIX + 0.5), 0).astype(np.int32)
_NX_LUT = np.floor(np.cos(_THETA_LUT) * _FIX + 0.5).astype(np.int32)
_NY_LUT = np.floor(np.sin(_THETA_LUT) * _FIX + 0.5).astype(np.int32)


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


def _check_images(images: Any, name: str = "images") -> jax.Array | np.ndarray:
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


def _as_uint8(images) -> jax.Array:
    """Bool images become uint8 {0, 255} (one compiled program serves both dtypes)."""
    images = jnp.asarray(images)
    if images.dtype == jnp.bool_:
        return images.astype(jnp.uint8) * jnp.uint8(255)
    return images


def _call_flat(fn, images, *args):
    """Calls a jitted ``fn(images [B, H, W], *args)`` on ``[*batch, H, W]`` (one compile per B)."""
    batch = images.shape[:-2]
    out = fn(images.reshape((-1, *images.shape[-2:])), *args)
    return jax.tree_util.tree_map(lambda x: x.reshape((*batch, *x.shape[1:])), out)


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


def _suffix_min(values, axis: int):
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
    row_end = jnp.clip(_suffix_min(jnp.where(mask, width, cols), 1) - 1, 0, width - 1)
    col_end = jnp.clip(_suffix_min(jnp.where(mask, height, rows), 0) - 1, 0, height - 1)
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
    mask = _check_images(mask, "mask")
    return _call_flat(_largest_component_jit, jnp.asarray(mask, bool), max_iterations)


@jax.jit(static_argnums=1)
def _largest_component_jit(mask, max_iterations):
    return jax.vmap(lambda m: _largest_component_one(m, max_iterations))(mask)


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
    blob = _check_images(blob, "blob")
    return _call_flat(_fill_holes_jit, jnp.asarray(blob, bool), max_iterations)


@jax.jit(static_argnums=1)
def _fill_holes_jit(blob, max_iterations):
    return jax.vmap(lambda b: _fill_holes_one(b, max_iterations))(blob)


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
    solid = _check_images(solid, "solid")
    return _call_flat(_sobel_jit, jnp.asarray(solid, bool))


@jax.jit
def _sobel_jit(solid):
    return jax.vmap(lambda s: _sobel_one(_smooth_one(s)))(solid)


def _orientation(gx, gy):
    """Gradient orientation in [0, pi) (0 where the gradient vanishes)."""
    gx = jnp.where(gx == 0, 0.0, gx)
    gy = jnp.where(gy == 0, 0.0, gy)
    theta = jnp.arctan2(gy, gx)
    theta = jnp.where(theta < 0, theta + jnp.float32(np.pi), theta)
    return jnp.where(theta >= jnp.float32(np.pi), theta - jnp.float32(np.pi), theta)


def _represent_one(image, config: QuadtreeConfig) -> ImageRepresentation:
    """Stage 1 on one image."""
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


def represent(images: Any, *, config: QuadtreeConfig = QuadtreeConfig()) -> ImageRepresentation:
    """The paper's image representation of ``images`` ``[*batch, H, W]`` (uint8 or bool).

    Args:
      images: ``[*batch, H, W]`` uint8 (object where ``> config.threshold``) or bool.
      config: uses ``threshold`` and ``cc_max_iterations``.
    Returns:
      :class:`ImageRepresentation` with batch shape ``*batch``.
    """
    images = _check_images(images)
    if images.dtype == bool and config.threshold >= 255:
        raise ValueError("config.threshold must be < 255")
    return _call_flat(_represent_jit, _as_uint8(images), config)


@jax.jit(static_argnums=1)
def _represent_jit(images, config):
    return _over_batch(lambda im: _represent_one(im, config), images)


# --------------------------------------------------------------------------------------
# Stage 2 and 3: quadtree sampling, features, cost, collision


def _lookup(table: np.ndarray, grey):
    """Gathers a 256-entry numpy table at uint8 grey levels."""
    return jnp.asarray(table)[grey.astype(jnp.int32)]


@pytree_dataclass
class _Tables:
    """Per-image look-up structures of the sampler (all fixed shape)."""

    final: Array  # [H, W] uint8
    flat: Array  # [H*W] int32 grey levels
    count_sat: Array  # [H+1, W+1] int32 summed-area table of shell pixels
    cos_sat: Array  # [H+1, W+1] int32 of cos(2 o) * 4096 on the shell
    sin_sat: Array  # [H+1, W+1] int32 of sin(2 o) * 4096 on the shell
    next_down: Array  # [H, W] first shell row >= r in column c (H if none)
    next_right: Array  # [H, W] first shell column >= c in row r (W if none)
    bbox: Array  # [4] int32 (row0, col0, height, width) of the solid
    centre: Array  # [2] float32 (row, col) centre of area
    size: Array  # float32 half-diagonal of the bounding box
    area: Array  # int32 number of solid pixels


def _sat(x):
    """Summed-area table with a leading zero row and column."""
    s = jnp.cumsum(jnp.cumsum(x, 0), 1)
    return jnp.pad(s, ((1, 0), (1, 0)))


def _tables(final, solid) -> _Tables:
    """Builds the sampler's tables from the final image and the solid mask."""
    height, width = final.shape
    grey = final.astype(jnp.int32)
    shell = (grey >= 1) & (grey <= 254)
    rows = jnp.arange(height, dtype=jnp.int32)[:, None]
    cols = jnp.arange(width, dtype=jnp.int32)[None, :]
    next_down = _suffix_min(jnp.where(shell, rows, height), 0)
    next_right = _suffix_min(jnp.where(shell, cols, width), 1)
    row_any = jnp.any(solid, 1)
    col_any = jnp.any(solid, 0)
    r_idx = jnp.arange(height, dtype=jnp.int32)
    c_idx = jnp.arange(width, dtype=jnp.int32)
    r0 = jnp.min(jnp.where(row_any, r_idx, height))
    r1 = jnp.max(jnp.where(row_any, r_idx, -1)) + 1
    c0 = jnp.min(jnp.where(col_any, c_idx, width))
    c1 = jnp.max(jnp.where(col_any, c_idx, -1)) + 1
    empty = r1 <= r0
    bbox = jnp.where(empty, jnp.zeros(4, jnp.int32),
                     jnp.stack([r0, c0, r1 - r0, c1 - c0]).astype(jnp.int32))
    area = jnp.sum(solid.astype(jnp.int32))
    safe_area = jnp.maximum(area, 1).astype(jnp.float32)
    row_sum = jnp.sum(jnp.where(solid, rows, 0)).astype(jnp.float32)
    col_sum = jnp.sum(jnp.where(solid, cols, 0)).astype(jnp.float32)
    centre = jnp.stack([row_sum / safe_area, col_sum / safe_area])
    hb = bbox[2].astype(jnp.float32)
    wb = bbox[3].astype(jnp.float32)
    size = jnp.maximum(0.5 * jnp.sqrt(hb * hb + wb * wb), 0.5)
    return _Tables(
        final=final, flat=grey.reshape(-1),
        count_sat=_sat(shell.astype(jnp.int32)),
        cos_sat=_sat(_lookup(_COS2_LUT, final)),
        sin_sat=_sat(_lookup(_SIN2_LUT, final)),
        next_down=next_down, next_right=next_right, bbox=bbox, centre=centre, size=size,
        area=area,
    )


def _window_bounds(tables: _Tables, ij, level):
    """(r0, r1, c0, c1) of windows ``ij`` [..., 2] at ``level`` of the bounding box."""
    row0, col0, hb, wb = tables.bbox[0], tables.bbox[1], tables.bbox[2], tables.bbox[3]
    i, j = ij[..., 0], ij[..., 1]
    r0 = row0 + jnp.right_shift(i * hb, level)
    r1 = row0 + jnp.right_shift((i + 1) * hb, level)
    c0 = col0 + jnp.right_shift(j * wb, level)
    c1 = col0 + jnp.right_shift((j + 1) * wb, level)
    return r0, r1, c0, c1


def _window_sum(sat, r0, r1, c0, c1):
    """Sum over windows [r0, r1) x [c0, c1) from a summed-area table."""
    return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]


def _expand(tables: _Tables, nodes, node_valid, level, max_nodes):
    """Children at ``level`` of the kept nodes, those with shell pixels, compacted."""
    child = jnp.array([[0, 0], [0, 1], [1, 0], [1, 1]], jnp.int32)
    ij = (2 * nodes[:, None, :] + child[None, :, :]).reshape(-1, 2)
    parent_ok = jnp.repeat(node_valid, 4)
    r0, r1, c0, c1 = _window_bounds(tables, ij, level)
    count = _window_sum(tables.count_sat, r0, r1, c0, c1)
    keep = parent_ok & (count > 0)
    total = jnp.sum(keep.astype(jnp.int32))
    (index,) = jnp.nonzero(keep, size=max_nodes, fill_value=0)
    valid = jnp.arange(max_nodes) < total
    return ij[index], valid, total, total > max_nodes


def _gather(tables: _Tables, row, col):
    """Grey level at pixels (row, col); 0 outside the image."""
    height, width = tables.final.shape
    inside = (row >= 0) & (row < height) & (col >= 0) & (col < width)
    flat = jnp.clip(row, 0, height - 1) * width + jnp.clip(col, 0, width - 1)
    return jnp.where(inside, tables.flat[flat], 0)


def _first(mask, axis=-1):
    """Index of the first True along ``axis`` (a large number when none)."""
    n = mask.shape[axis]
    idx = lax.broadcasted_iota(jnp.int32, mask.shape, mask.ndim - 1 if axis == -1 else axis)
    return jnp.min(jnp.where(mask, idx, _BIG + n), axis=axis)


def _sample_points(tables: _Tables, nodes, node_valid, level):
    """The x- and y-midline boundary points of each node: (rows, cols, ok, sigma_g) [2M]."""
    height, width = tables.final.shape
    r0, r1, c0, c1 = _window_bounds(tables, nodes, level)
    nonempty = node_valid & (r1 > r0) & (c1 > c0)
    mid_col = (c0 + c1 - 1) // 2
    mid_row = (r0 + r1 - 1) // 2
    rr0 = jnp.clip(r0, 0, height - 1)
    cc0 = jnp.clip(c0, 0, width - 1)
    x_row = tables.next_down[rr0, jnp.clip(mid_col, 0, width - 1)]
    x_ok = nonempty & (x_row < r1)
    y_col = tables.next_right[jnp.clip(mid_row, 0, height - 1), cc0]
    y_ok = nonempty & (y_col < c1)
    count = _window_sum(tables.count_sat, r0, r1, c0, c1).astype(jnp.float32)
    sum_cos = _window_sum(tables.cos_sat, r0, r1, c0, c1).astype(jnp.float32)
    sum_sin = _window_sum(tables.sin_sat, r0, r1, c0, c1).astype(jnp.float32)
    denom = jnp.maximum(count, 1.0) * _FIX
    resultant = jnp.minimum(jnp.sqrt(sum_cos * sum_cos + sum_sin * sum_sin) / denom, 1.0)
    sigma = 0.5 * jnp.sqrt(2.0 * (1.0 - resultant))
    rows = jnp.stack([x_row, mid_row], 1).reshape(-1)
    cols = jnp.stack([mid_col, y_col], 1).reshape(-1)
    ok = jnp.stack([x_ok, y_ok], 1).reshape(-1)
    sigma2 = jnp.stack([sigma, sigma], 1).reshape(-1)
    return rows, cols, ok, sigma2


def _march(tables: _Tables, row, col, nx, ny, steps: int):
    """Pixels at (row, col) + k * (ny, nx) / 4096 for k in [0, steps): (rows, cols, grey)."""
    k = jnp.arange(steps, dtype=jnp.int32)
    y = row[:, None] * _FIX + k[None, :] * ny[:, None]
    x = col[:, None] * _FIX + k[None, :] * nx[:, None]
    rows = jnp.right_shift(y + _HALF, 12)
    cols = jnp.right_shift(x + _HALF, 12)
    return rows, cols, _gather(tables, rows, cols)


def _opposite(tables: _Tables, row, col, ok, config: QuadtreeConfig):
    """Inward sense, opposite contact and its grey level of each sampled point."""
    grey1 = _gather(tables, row, col)
    nx = _lookup(_NX_LUT, grey1)
    ny = _lookup(_NY_LUT, grey1)
    probe = config.probe_steps
    _, _, plus = _march(tables, row, col, nx, ny, probe)
    _, _, minus = _march(tables, row, col, -nx, -ny, probe)
    in_plus, out_plus = _first(plus == 255), _first(plus == 0)
    in_minus, out_minus = _first(minus == 255), _first(minus == 0)
    ok_plus = in_plus < out_plus
    ok_minus = in_minus < out_minus
    use_plus = ok_plus & (~ok_minus | (in_plus <= in_minus))
    sense = jnp.where(use_plus, 1, -1).astype(jnp.int32)
    dir_ok = ok_plus | ok_minus
    steps = config.march_steps
    rows, cols, vals = _march(tables, row, col, sense * nx, sense * ny, steps)
    interior = vals == 255
    k_in = _first(interior)
    k = jnp.arange(steps, dtype=jnp.int32)[None, :]
    k_out = _first(~interior & (k > k_in[:, None]))
    found = ok & dir_ok & (k_out < steps)
    k_out_c = jnp.clip(k_out, 1, steps - 1)
    take = lambda a, kk: jnp.take_along_axis(a, kk[:, None], 1)[:, 0]
    row2, col2, val2 = take(rows, k_out_c), take(cols, k_out_c), take(vals, k_out_c)
    prev_row, prev_col = take(rows, k_out_c - 1), take(cols, k_out_c - 1)
    side_a = _gather(tables, prev_row, col2)
    side_b = _gather(tables, row2, prev_col)
    shell = lambda v: (v >= 1) & (v <= 254)
    grey2 = jnp.where(shell(val2), val2, jnp.where(shell(side_a), side_a, side_b))
    found = found & shell(grey2)
    return row2, col2, grey1, grey2, found


def _rect_hits(tables: _Tables, row, col, ux, uy, sign, config: QuadtreeConfig):
    """Whether the finger rectangle outside contact (row, col) along sign * u holds object."""
    along = jnp.arange(config.finger_clearance_px,
                       config.finger_clearance_px + config.finger_thickness_px + 1,
                       dtype=jnp.int32)
    half_pad = config.pad_width_px // 2
    across = jnp.arange(-half_pad, half_pad + 1, dtype=jnp.int32)
    a = jnp.repeat(along, across.shape[0])[None, :]
    b = jnp.tile(across, along.shape[0])[None, :]
    y = row[:, None] * _FIX + 2 * (sign * a * uy[:, None] + b * ux[:, None])
    x = col[:, None] * _FIX + 2 * (sign * a * ux[:, None] - b * uy[:, None])
    rows = jnp.right_shift(y + _HALF, 12)
    cols = jnp.right_shift(x + _HALF, 12)
    return jnp.any(_gather(tables, rows, cols) != 0, axis=1)


def _collides(tables: _Tables, row1, col1, row2, col2, config: QuadtreeConfig):
    """The paper's linear finger model: rectangles outside both contacts touch the object."""
    d_row = (row2 - row1).astype(jnp.float32)
    d_col = (col2 - col1).astype(jnp.float32)
    norm = jnp.sqrt(d_row * d_row + d_col * d_col)
    inv = jnp.where(norm > 0, 1.0 / jnp.where(norm > 0, norm, 1.0), 0.0)
    uy = jnp.floor(d_row * inv * _HALF + 0.5).astype(jnp.int32)
    ux = jnp.floor(d_col * inv * _HALF + 0.5).astype(jnp.int32)
    hit1 = _rect_hits(tables, row1, col1, ux, uy, -1, config)
    hit2 = _rect_hits(tables, row2, col2, ux, uy, 1, config)
    return hit1 | hit2


def _features(tables: _Tables, row1, col1, row2, col2, grey1, grey2):
    """theta_n, d_cm and the opening (pixels) of contact pairs."""
    theta1 = _lookup(_THETA_LUT.astype(np.float32), grey1)
    theta2 = _lookup(_THETA_LUT.astype(np.float32), grey2)
    diff = jnp.abs(theta1 - theta2)
    theta_n = jnp.minimum(diff, jnp.float32(np.pi) - diff)
    d_row = (row2 - row1).astype(jnp.float32)
    d_col = (col2 - col1).astype(jnp.float32)
    opening = safe_norm(jnp.stack([d_row, d_col], -1))
    e_row = tables.centre[0] - row1.astype(jnp.float32)
    e_col = tables.centre[1] - col1.astype(jnp.float32)
    cross = jnp.abs(d_col * e_row - d_row * e_col)
    dist = jnp.where(opening > 0, cross / jnp.where(opening > 0, opening, 1.0),
                     jnp.sqrt(e_row * e_row + e_col * e_col))
    return theta_n, dist / tables.size, opening


def _candidates(params: QuadtreeParams, tables: _Tables, nodes, node_valid, level,
                config: QuadtreeConfig):
    """Every candidate of a level: dict of [2M] arrays (cost inf where not feasible)."""
    row1, col1, ok, sigma = _sample_points(tables, nodes, node_valid, level)
    row2, col2, grey1, grey2, found = _opposite(tables, row1, col1, ok, config)
    theta_n, d_cm, opening = _features(tables, row1, col1, row2, col2, grey1, grey2)
    cost = grasp_cost(params, sigma, theta_n, d_cm)
    in_cone = theta_n <= jnp.float32(math.atan(config.mu))
    in_stroke = (opening <= config.max_opening_px) & (opening >= config.min_opening_px)
    feasible = found & in_cone & in_stroke
    return dict(row1=row1, col1=col1, row2=row2, col2=col2, sigma_g=sigma, theta_n=theta_n,
                d_cm=d_cm, opening_px=opening, cost=cost, sampled=ok, found=found,
                feasible=feasible)


_CARRY_KEYS = ("row1", "col1", "row2", "col2", "sigma_g", "theta_n", "d_cm", "opening_px",
               "cost", "level")


def _select(cand: dict, mask, count: int):
    """The ``count`` cheapest candidates under ``mask`` (cost inf elsewhere), best first."""
    masked = jnp.where(mask, cand["cost"], jnp.inf)
    count = min(count, masked.shape[0])
    neg, index = lax.top_k(-masked, count)
    picked = {key: value[index] for key, value in cand.items()}
    picked["cost"] = -neg
    return picked, jnp.isfinite(neg)


def _evaluate_level(params, tables, nodes, node_valid, level, config):
    """Candidates of one level, the collision check on the cheapest, stats."""
    cand = _candidates(params, tables, nodes, node_valid, level, config)
    cand["level"] = jnp.full_like(cand["row1"], level)
    top, top_ok = _select(cand, cand["feasible"], config.collision_candidates)
    hits = _collides(tables, top["row1"], top["col1"], top["row2"], top["col2"], config)
    ok = top_ok & ~hits
    cost = jnp.where(ok, top["cost"], jnp.inf)
    stats = dict(
        points=jnp.sum(cand["sampled"].astype(jnp.int32)),
        opposite_found=jnp.sum(cand["found"].astype(jnp.int32)),
        feasible=jnp.sum(cand["feasible"].astype(jnp.int32)),
        collision_free=jnp.sum(ok.astype(jnp.int32)),
        best_cost=jnp.min(cost),
    )
    top = {key: top[key] for key in _CARRY_KEYS}
    top["cost"] = cost
    return top, stats


def _merge(best: dict, new: dict, count: int):
    """Keeps the ``count`` cheapest of two candidate sets."""
    both = {key: jnp.concatenate([best[key], new[key]]) for key in _CARRY_KEYS}
    picked, _ = _select(both, jnp.isfinite(both["cost"]), count)
    return picked


def grasp_cost(params: QuadtreeParams, sigma_g, theta_n, d_cm):
    """The paper's cost a * sigma_g + b * theta_n + c * d_cm (differentiable in params).

    Args:
      params: weights a, b, c.
      sigma_g, theta_n, d_cm: features, any (equal) shapes, e.g. ``PlanResult.info``'s.
    Returns:
      cost, the features' shape.
    """
    return params.a * sigma_g + params.b * theta_n + params.c * d_cm


def _plan_one(params: QuadtreeParams, image, config: QuadtreeConfig):
    """The whole planner on one image: (grasp arrays dict, status, info dict).

    The search (a while loop, not reverse-differentiable) runs on stopped-gradient weights;
    the returned costs are recomputed from the features so they are differentiable in params.
    """
    rep = _represent_one(image, config)
    grasps, status, info = _search(params, rep.final, rep.solid, config)
    info["cc_converged"] = rep.converged
    return grasps, status, info


def _search(params: QuadtreeParams, final, solid, config: QuadtreeConfig):
    """Stages 2-4 on one final image: the quadtree search (the paper's planning time)."""
    search_params = jax.tree_util.tree_map(lax.stop_gradient, params)
    tables = _tables(final, solid)
    levels = config.max_levels
    k = config.num_grasps
    pixel_level = jnp.maximum(tables.bbox[2], tables.bbox[3])
    best = {key: jnp.zeros((k,), jnp.int32) for key in ("row1", "col1", "row2", "col2", "level")}
    best.update({key: jnp.zeros((k,), jnp.float32)
                 for key in ("sigma_g", "theta_n", "d_cm", "opening_px")})
    best["cost"] = jnp.full((k,), jnp.inf, jnp.float32)
    stats0 = dict(
        nodes=jnp.zeros((levels,), jnp.int32),
        points=jnp.zeros((levels,), jnp.int32),
        opposite_found=jnp.zeros((levels,), jnp.int32),
        feasible=jnp.zeros((levels,), jnp.int32),
        collision_free=jnp.zeros((levels,), jnp.int32),
        best_cost=jnp.full((levels,), jnp.inf, jnp.float32),
    )
    nodes0 = jnp.zeros((config.max_nodes, 2), jnp.int32)
    valid0 = (jnp.arange(config.max_nodes) == 0) & (tables.area > 0)
    state0 = dict(level=jnp.int32(0), nodes=nodes0, valid=valid0, best=best, stats=stats0,
                  done=tables.area == 0, truncated=jnp.array(False))

    def body(state):
        level = state["level"] + 1
        nodes, valid, total, truncated = _expand(tables, state["nodes"], state["valid"], level,
                                                 config.max_nodes)
        top, level_stats = _evaluate_level(search_params, tables, nodes, valid, level, config)
        stats = dict(state["stats"])
        stats["nodes"] = stats["nodes"].at[level - 1].set(jnp.minimum(total, config.max_nodes))
        for key, value in level_stats.items():
            stats[key] = stats[key].at[level - 1].set(value)
        merged = _merge(state["best"], top, k)
        at_pixels = jnp.left_shift(1, level) >= pixel_level
        done = ((level_stats["best_cost"] < config.max_cost) | at_pixels | (level >= levels)
                | (total == 0))
        return dict(level=level, nodes=nodes, valid=valid, best=merged, stats=stats, done=done,
                    truncated=state["truncated"] | truncated)

    state = lax.while_loop(lambda s: ~s["done"], body, state0)
    best = dict(state["best"])
    found = jnp.isfinite(best["cost"])
    best["cost"] = jnp.where(found, grasp_cost(params, best["sigma_g"], best["theta_n"],
                                               best["d_cm"]), jnp.inf)
    valid = jnp.isfinite(best["cost"]) & (best["cost"] < config.max_cost)
    stats = state["stats"]
    info = dict(stats)
    info.update(
        # stage counts over the levels run: boundary points on the window midlines, pairs
        # (an opposite point found), feasible pairs (opening, friction cone), collision-free
        # pairs (the check runs on the collision_candidates cheapest per level)
        num_boundary_points=jnp.sum(stats["points"]),
        num_pairs=jnp.sum(stats["opposite_found"]),
        num_feasible=jnp.sum(stats["feasible"]),
        num_collision_free=jnp.sum(stats["collision_free"]),
        num_valid=jnp.sum(valid).astype(jnp.int32),
        stop_level=state["level"], truncated=state["truncated"],
        bbox=tables.bbox, centre=tables.centre, area=tables.area,
        contacts=jnp.stack([jnp.stack([best["row1"], best["col1"]], -1),
                            jnp.stack([best["row2"], best["col2"]], -1)], -2),
        axis_angle=jnp.arctan2((best["row2"] - best["row1"]).astype(jnp.float32),
                               (best["col2"] - best["col1"]).astype(jnp.float32)),
        opening_px=best["opening_px"],
        opening_m=best["opening_px"] * jnp.float32(config.pixel_size),
        cost=best["cost"], sigma_g=best["sigma_g"], theta_n=best["theta_n"],
        d_cm=best["d_cm"], grasp_level=best["level"],
    )
    grasps = _image_plane_grasps(best, valid, config)
    # an image with no object pixel is BAD_IMAGE (the contract of jaxgrasp.types.Reason)
    status, reason = plan_status(tables.area == 0, Reason.BAD_IMAGE, info["num_boundary_points"],
                                 jnp.any(grasps.valid))
    info["reason"] = reason
    return grasps, status, info


def _result(grasps, status, info) -> PlanResult:
    """PlanResult of one image's search (the reason travels in ``info`` until here)."""
    info = dict(info)
    reason = info.pop("reason")
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


def _image_plane_grasps(best: dict, valid, config: QuadtreeConfig) -> Grasps:
    """Grasps in the image-plane frame (x = col, y = row, metres; +z into the image)."""
    ps = jnp.float32(config.pixel_size)
    p1 = jnp.stack([best["col1"], best["row1"]], -1).astype(jnp.float32) * ps
    p2 = jnp.stack([best["col2"], best["row2"]], -1).astype(jnp.float32) * ps
    zeros = jnp.zeros(p1.shape[:-1] + (1,), jnp.float32)
    p1 = jnp.concatenate([p1, zeros], -1)
    p2 = jnp.concatenate([p2, zeros], -1)
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0], jnp.float32), p1.shape)
    return _grasps_from_contacts(p1, p2, approach, best["cost"], valid)


def _grasps_from_contacts(p1, p2, approach, cost, valid) -> Grasps:
    """Grasps with origin midway between contacts, +x from p1 to p2, +z the approach."""
    quat = matrix_to_quat(grasp_frame(approach, p2 - p1))
    width = safe_norm(p2 - p1)
    score = jnp.where(jnp.isfinite(cost), -cost, -jnp.inf)
    grasps = Grasps(position=0.5 * (p1 + p2), quaternion=quat, width=width, score=score,
                    valid=valid & jnp.isfinite(cost))
    return grasps.sanitized()


def _over_batch(fn, *arrays):
    """vmap on accelerators; a sequential ``lax.map`` on CPU, where XLA's batched gathers and
    while loops cost several times the per-image work (measured: 4x at a batch of 8)."""
    if jax.default_backend() == "cpu" and arrays[0].shape[0] > 1:
        return lax.map(lambda xs: fn(*xs), arrays)
    return jax.vmap(fn)(*arrays)


@jax.jit(static_argnums=2)
def _plan_jit(images, params, config):
    def one(image):
        return _result(*_plan_one(params, image, config))

    return _over_batch(one, images)


def plan(params: QuadtreeParams | None, images: Any, *, config: QuadtreeConfig = QuadtreeConfig(),
         key: Any = None) -> PlanResult:
    """Plans planar parallel-jaw grasps on binary images (seed 000).

    Args:
      params: cost weights (``None``: :func:`default_params` of ``config``).
      images: ``[*batch, H, W]`` uint8 (object where ``> config.threshold``) or bool.
      config: static settings.
      key: unused (the planner is deterministic); accepted for the common signature.
    Returns:
      PlanResult with grasps ``[*batch, K]`` (K = ``config.num_grasps``, best first) in the
      image-plane frame (module docstring), ``status`` and ``reason`` ``[*batch]``
      (BAD_INPUT with BAD_IMAGE for an image without object pixels; NO_GRASP_FOUND with
      NO_CANDIDATES when no boundary point was sampled, else ALL_REJECTED), ``info``: the
      stage counts ``num_boundary_points``, ``num_pairs``, ``num_feasible``,
      ``num_collision_free``, ``num_valid`` ``[*batch]``; per level
      ``nodes``, ``points``, ``opposite_found``, ``feasible``, ``collision_free``,
      ``best_cost`` ``[*batch, max_levels]`` (inf / 0 for levels not run); ``stop_level``,
      ``truncated``, ``cc_converged``, ``bbox`` (row0, col0, height, width), ``centre``
      (row, col), ``area``; per grasp ``contacts`` ``[*batch, K, 2, 2]`` ((row, col) of
      contact 1 and 2), ``axis_angle`` (radians, atan2(d_row, d_col)), ``opening_px``,
      ``opening_m``, ``cost``, ``sigma_g``, ``theta_n``, ``d_cm``, ``grasp_level``.
    """
    if not isinstance(config, QuadtreeConfig):
        raise TypeError(f"config must be a QuadtreeConfig, got {type(config).__name__}")
    images = _check_images(images)
    if params is None:
        params = default_params(config)
    if not isinstance(params, QuadtreeParams):
        raise TypeError(f"params must be QuadtreeParams or None, got {type(params).__name__}")
    del key
    # The compiled search works in pixels: configs that differ only in pixel_size share it.
    core = dataclasses.replace(config, pixel_size=1.0)
    result = _call_flat(_plan_jit, _as_uint8(images), params, core)
    return _scale_result(result, config.pixel_size)


@jax.jit
def _scale_result(result: PlanResult, pixel_size) -> PlanResult:
    """Pixel-unit grasps and openings to metres."""
    grasps = result.grasps.replace(position=result.grasps.position * pixel_size,
                                   width=result.grasps.width * pixel_size)
    info = dict(result.info)
    info["opening_m"] = info["opening_px"] * pixel_size
    return result.replace(grasps=grasps, info=info)


def plan_on_representation(params: QuadtreeParams | None, rep: ImageRepresentation, *,
                           config: QuadtreeConfig = QuadtreeConfig()) -> PlanResult:
    """Stages 2-4 only (the paper's planning time): :func:`plan` on a :func:`represent` output.

    Args:
      params: cost weights (``None``: defaults).
      rep: :class:`ImageRepresentation` with batch shape ``*batch``.
      config: static settings.
    Returns:
      PlanResult as :func:`plan` (without ``info["cc_converged"]``).
    """
    if not isinstance(rep, ImageRepresentation):
        raise TypeError(f"rep must be an ImageRepresentation, got {type(rep).__name__}")
    params = default_params(config) if params is None else params
    core = dataclasses.replace(config, pixel_size=1.0)
    batch = rep.final.shape[:-2]
    flat = lambda x: x.reshape((-1, *x.shape[-2:]))
    out = _search_jit(flat(rep.final), flat(rep.solid), params, core)
    out = jax.tree_util.tree_map(lambda x: x.reshape((*batch, *x.shape[1:])), out)
    return _scale_result(out, config.pixel_size)


@jax.jit(static_argnums=3)
def _search_jit(final, solid, params, config):
    def one(f, s):
        return _result(*_search(params, f, s, config))

    return _over_batch(one, final, solid)


# --------------------------------------------------------------------------------------
# 3D


def lift_to_3d(result: PlanResult, *, pixel_size: float, origin: Any, thickness: float,
               table_height: float = 0.0, grasp_height: float | None = None) -> Grasps:
    """Top-down 3D grasps for a prismatic part of known thickness resting on the table.

    The image is assumed to be a top-down view aligned with the world: column -> +x,
    row -> -y (image up is world +y), so the image-plane frame's +z is world -z (the
    approach). ``origin`` is the world (x, y) of the centre of pixel (row 0, col 0).

    Args:
      result: :func:`plan`'s result, batch shape ``*batch``.
      pixel_size: metres per pixel.
      origin: ``[*batch, 2]`` (or ``[2]``) world (x, y) of pixel (0, 0).
      thickness: the part's thickness (its prism height), metres.
      table_height: z of the table top.
      grasp_height: height of the grasp origin above the table (default: thickness / 2).
    Returns:
      Grasps ``[*batch, K, ...]`` in the world: approach -z, closing axis in the table plane
      from contact 1 to contact 2, width = the opening at contact.
    """
    if result.info is None or "contacts" not in result.info:
        raise ValueError("result must come from quadtree.plan (info['contacts'] is missing)")
    if not pixel_size > 0:
        raise ValueError(f"pixel_size must be > 0, got {pixel_size!r}")
    if not thickness > 0:
        raise ValueError(f"thickness must be > 0, got {thickness!r}")
    origin = jnp.asarray(origin, jnp.float32)
    if origin.ndim < 1 or origin.shape[-1] != 2:
        raise ValueError(f"origin must have shape [*batch, 2], got {origin.shape}")
    height = thickness / 2 if grasp_height is None else grasp_height
    return _lift_jit(result.info["contacts"], origin, result.info["cost"], result.grasps.valid,
                     jnp.float32(pixel_size), jnp.float32(table_height + height))


@jax.jit
def _lift_jit(contacts, origin, cost, valid, pixel_size, z_grasp) -> Grasps:
    """Contact pixels to top-down world grasps (see :func:`lift_to_3d`)."""
    contacts = contacts.astype(jnp.float32)  # [*b, K, 2, 2]
    origin = origin[..., None, None, :]
    x = origin[..., 0] + contacts[..., 1] * pixel_size
    y = origin[..., 1] - contacts[..., 0] * pixel_size
    shape = jnp.broadcast_shapes(x.shape, y.shape)
    z = jnp.full(shape, z_grasp, jnp.float32)
    x, y = jnp.broadcast_to(x, shape), jnp.broadcast_to(y, shape)
    points = jnp.stack([x, y, z], -1)  # [*b, K, 2, 3]
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, -1.0], jnp.float32), points[..., 0, :].shape)
    return _grasps_from_contacts(points[..., 0, :], points[..., 1, :], approach, cost, valid)


@jax.jit
def _lift_camera_jit(contacts, cam, cost, valid, mid_depth) -> Grasps:
    """Contact pixels deprojected at ``mid_depth`` to world grasps, approach world -z."""
    contacts = contacts.astype(jnp.float32)
    u = contacts[..., 1]
    v = contacts[..., 0]
    shape = contacts.shape[:-3]
    expand = lambda a: jnp.broadcast_to(jnp.asarray(a, jnp.float32), shape)[..., None, None]
    xc = (u - expand(cam.cx)) * mid_depth / expand(cam.fx)
    yc = (v - expand(cam.cy)) * mid_depth / expand(cam.fy)
    pc = jnp.stack([xc, yc, jnp.full_like(xc, mid_depth)], -1)  # [*b, K, 2, 3]
    pose = jnp.broadcast_to(jnp.asarray(cam.world_from_camera, jnp.float32), (*shape, 4, 4))
    rot = pose[..., None, None, :3, :3]
    pw = jnp.einsum("...ij,...j->...i", rot, pc) + pose[..., None, None, :3, 3]
    approach = jnp.broadcast_to(jnp.array([0.0, 0.0, -1.0], jnp.float32), pw[..., 0, :].shape)
    return _grasps_from_contacts(pw[..., 0, :], pw[..., 1, :], approach, cost, valid)


@plans_in_support_frame
def plan_from_depth(batch: DepthBatch, *, gripper: GripperSpec, key: Any = None,
                    num_grasps: int = 1, params: QuadtreeParams | None = None,
                    table_height: float | None = None, min_height: float = 0.005,
                    **options: Any) -> PlanResult:
    """Plans top-down grasps from depth maps seen by a top-down camera (world frame out).

    Assumes the camera looks straight down on the table (optical axis ~ world -z), so the
    depth image is an orthographic-enough top view of prismatic parts. The binary image is
    the pixels whose world height is more than ``min_height`` above the table; the pixel
    size is the metric size of a pixel at the parts' top face (median object depth / fx),
    the thickness the median height of the object pixels. One config serves the batch
    (from the median over it).

    Args:
      batch: depth ``[*batch, H, W]`` and camera.
      gripper: a parallel-jaw gripper (stroke, finger thickness, pad width).
      key: unused (deterministic planner).
      num_grasps: K.
      params: cost weights (default :func:`default_params`).
      table_height: z of the table top (default: the median world z of the valid pixels).
      min_height: height above the table that makes a pixel an object pixel.
      **options: QuadtreeConfig fields.
    Returns:
      PlanResult with grasps ``[*batch, K]`` in the world frame (approach -z); ``info`` as
      in :func:`plan` plus ``pixel_size`` and ``thickness``. Without a camera pose
      (``batch.camera.pose_known`` False) the world is the frame built on the support plane
      found in the depth and grasps come back in the camera frame
      (:mod:`jaxgrasp.perception.frames`).
      Status and reason: BAD_INPUT
      with EMPTY_DEPTH for a scene without any reading; NO_GRASP_FOUND with NO_CANDIDATES
      when nothing stands above the table, else as :func:`plan`.
    Raises:
      ValueError: the shared depth rule of :mod:`jaxgrasp.perception.validate` (inf,
        negative, not-metres depth, bad camera), ``num_grasps`` outside [1,
        ``MAX_NUM_GRASPS``], a gripper that is not a parallel jaw.
    """
    from jaxgrasp.geometry import deproject

    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    num_grasps = check_num_grasps(num_grasps)
    if gripper.num_fingers != 2:
        raise ValueError(f"gripper must be a parallel-jaw gripper, got kind {gripper.kind}")
    if batch.depth.ndim < 2 or batch.depth.size == 0:
        raise ValueError(f"batch.depth must be [*batch, H, W] and non-empty, got "
                         f"{batch.depth.shape}")
    del key
    check_depth_batch(batch)  # the shared rule: inf / negative / not metres / bad camera
    depth = np.asarray(batch.depth, np.float32)
    valid = np.isfinite(depth) & (depth > 0)
    cam = batch.camera
    fx = np.broadcast_to(np.asarray(cam.fx, np.float32), depth.shape[:-2])
    points = np.asarray(deproject(jnp.asarray(depth), cam, world=True))
    z = np.where(valid, points[..., 2], np.nan)
    if table_height is not None:
        table = float(table_height)
    else:  # no reading at all (BAD_INPUT, EMPTY_DEPTH below): any table height will do
        table = float(np.nanmedian(z)) if valid.any() else 0.0
    above = valid & (z > table + min_height)
    if above.any():
        top_depth = float(np.median(depth[above]))
        thickness = float(np.median(z[above] - table))
    else:
        top_depth = float(np.median(depth[valid])) if valid.any() else 1.0
        thickness = min_height
    pixel_size = top_depth / float(np.median(fx))
    config = QuadtreeConfig.from_gripper(gripper, pixel_size=pixel_size, num_grasps=num_grasps,
                                         **options)
    result = plan(params, above, config=config)
    grasps = _lift_camera_jit(result.info["contacts"], cam, result.info["cost"],
                              result.grasps.valid, jnp.float32(top_depth + 0.5 * thickness))
    info = dict(result.info)
    info.update(pixel_size=jnp.float32(pixel_size), thickness=jnp.float32(thickness))
    bad, bad_reason = depth_status(batch.depth, cam)
    grasps = grasps.replace(valid=grasps.valid & ~bad[..., None])
    info["num_valid"] = jnp.sum(grasps.valid, -1).astype(jnp.int32)
    # a valid depth map with nothing above the table gives an empty image: no candidate
    status, reason = plan_status(bad, bad_reason, info["num_boundary_points"],
                                 jnp.any(grasps.valid, -1))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)
