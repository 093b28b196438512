"""The quadtree planner as protocol values: inputs, the host-side prepare, the pure plan.

Two entries share the kernels: binary images (:class:`ImageInputs`, the paper's setting) and
depth maps of a top-down camera (:class:`DepthInputs`: ``prepare`` builds the binary top view).
``plan`` is written for one example; :func:`jaxgrasp.planners.protocol.batched` maps it over
any leading axes (scenes, grippers). Pixel size, gripper geometry and camera are arrays of the
inputs, so new camera distances and new parallel-jaw grippers reuse the compiled program.
"""

from __future__ import annotations

import concurrent.futures
import functools
import os
from typing import Any

import cv2
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int, UInt8

from jaxgrasp.grippers import GripperGeometry, GripperSpec
from jaxgrasp.perception.frames import estimate_support_frame, invert_pose, transform_grasps
from jaxgrasp.perception.validate import check_depth_batch, plan_status
from jaxgrasp.planners.quadtree.config import QuadtreeConfig, QuadtreeParams
from jaxgrasp.planners.quadtree.lift import camera_grasps, image_plane_grasps
from jaxgrasp.planners.quadtree.represent import (
    ImageRepresentation,
    as_uint8,
    check_images,
    represent_one,
)
from jaxgrasp.planners.quadtree.search import hand_pixels, search
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import DepthBatch, PlanResult, Reason, pytree_dataclass, static_field

__all__ = ["DEFAULT_PIXEL_SIZE", "DepthInputs", "ImageInputs", "RepresentationInputs",
           "largest_blob", "plan_depth", "plan_image", "plan_representation", "prepare_depth",
           "prepare_image", "prepare_representation"]

DEFAULT_PIXEL_SIZE = 0.0005
"""Metres per pixel of a binary image when the caller gives none (the YAML's old default)."""
CROP_SIZES = (192, 384)
"""The crop buckets of :func:`prepare_depth`: the top view is cut to the smallest square
side that holds the largest 8-connected blob of every scene of the batch with
``CROP_MARGIN`` pixels around (capped at the image's size; larger parts keep the full
image). The blob is found on the host (:func:`largest_blob`, OpenCV) only to place the
crop: the planner still runs the paper's blob analysis on the crop, and finds the same blob
there (a blob cut by the crop edge only shrinks, so the largest stays the largest, and the
tie rule compares row-major indices, whose order a crop keeps). The planner sees only
the crop; a part whose extent crosses a bucket's edge compiles once more (at most three
programs per image shape). 192 pixels hold every part of :mod:`jaxgrasp.scene.planar_parts`
seen from 0.45 m or further with a 600 px focal length (the largest spans 168 px), so the
camera distances of ``experiments/bench_quadtree.py`` share one program, and each object of
the default tabletop scene (whose objects together span 380 px)."""
CROP_MARGIN = 4
"""Pixels kept around the object pixels: the shell (1 px), and the smoothing and Sobel
neighbourhoods (2 px more) see the same pixels in the crop as in the full image."""
_FRAME_KEY = 0x5F2A  # fixed key of the support-plane RANSAC in prepare (the planner has none)


@pytree_dataclass
class ImageInputs:
    """Prepared binary images.

    Attributes:
      image: ``[*batch, H, W]`` uint8, object where ``> config.threshold``.
      pixel_size: ``[*batch]`` metres per pixel.
      gripper: :class:`GripperGeometry` with batch shape ``*batch``.
    """

    image: UInt8[HostOrDeviceArray, "*batch H W"]
    pixel_size: Float[HostOrDeviceArray, "*batch"]
    gripper: GripperGeometry

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.pixel_size.shape)


@pytree_dataclass
class RepresentationInputs:
    """Prepared final images (stages 2-4 only: the paper's planning time).

    Attributes:
      final: ``[*batch, H, W]`` uint8 final image; solid: ``[*batch, H, W]`` bool.
      pixel_size: ``[*batch]``; gripper: :class:`GripperGeometry` ``[*batch]``.
    """

    final: UInt8[HostOrDeviceArray, "*batch H W"]
    solid: Bool[HostOrDeviceArray, "*batch H W"]
    pixel_size: Float[HostOrDeviceArray, "*batch"]
    gripper: GripperGeometry

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.pixel_size.shape)


@pytree_dataclass
class DepthInputs:
    """Prepared depth maps: the binary top view and what lifts its grasps to 3D.

    Attributes:
      image: ``[*batch, h, w]`` uint8 top view, 255 where the surface stands more than
        ``min_height`` above the table, cut to a crop bucket (:data:`CROP_SIZES`) that holds
        the largest blob of such pixels (other blobs may be cut); 0 outside the image.
      origin: ``[*batch, 2]`` int32 (row, col) of the crop in the full image.
      pixel_size: ``[*batch]`` metric size of a pixel at the parts' top face.
      gripper: :class:`GripperGeometry` ``[*batch]``.
      fx, fy, cx, cy: ``[*batch]`` intrinsics.
      world_from_camera: ``[*batch, 4, 4]`` the camera in the planning world (given, or the
        support-plane frame when the pose is unknown).
      mid_depth: ``[*batch]`` camera depth of the parts' mid-height (where grasps are placed).
      thickness: ``[*batch]`` median height of the object pixels above the table.
      depth_reason: ``[*batch]`` int32, ``Reason.EMPTY_DEPTH`` for a map without reading.
      plane_found: ``[*batch]`` bool, the support plane was found (True with a pose).
      plane_normal, plane_offset, plane_inlier_fraction: the support plane in the camera
        frame (``[*batch, 3]``, ``[*batch]``, ``[*batch]``; zeros with a pose).
      pose_known: static, the camera's ``pose_known``: without a pose grasps go back to the
        camera frame and ``info`` reports the support plane (one program per value).
      image_shape: static (H, W) of the full depth map.
    """

    image: UInt8[HostOrDeviceArray, "*batch h w"]
    origin: Int[HostOrDeviceArray, "*batch 2"]
    pixel_size: Float[HostOrDeviceArray, "*batch"]
    gripper: GripperGeometry
    fx: Float[HostOrDeviceArray, "*batch"]
    fy: Float[HostOrDeviceArray, "*batch"]
    cx: Float[HostOrDeviceArray, "*batch"]
    cy: Float[HostOrDeviceArray, "*batch"]
    world_from_camera: Float[HostOrDeviceArray, "*batch 4 4"]
    mid_depth: Float[HostOrDeviceArray, "*batch"]
    thickness: Float[HostOrDeviceArray, "*batch"]
    depth_reason: Int[HostOrDeviceArray, "*batch"]
    plane_found: Bool[HostOrDeviceArray, "*batch"]
    plane_normal: Float[HostOrDeviceArray, "*batch 3"]
    plane_offset: Float[HostOrDeviceArray, "*batch"]
    plane_inlier_fraction: Float[HostOrDeviceArray, "*batch"]
    pose_known: bool = static_field()
    image_shape: tuple[int, int] = static_field()

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.pixel_size.shape)


# ------------------------------------------------------------------ prepare (host side)


def _geometry(gripper: Any, batch_shape: tuple[int, ...], *, host: bool = False
              ) -> GripperGeometry:
    """A parallel-jaw gripper's geometry broadcast to the data's ``batch_shape``.

    A spec gives batch shape ``()``; a list of specs or a ``GripperGeometry`` with leading
    axes (e.g. ``[G]``) must broadcast to ``batch_shape`` (the data carries the gripper axis).
    ``host``: a spec's geometry as NumPy arrays (the caller transfers them with its other
    inputs).
    """
    if isinstance(gripper, GripperSpec):
        if gripper.num_fingers != 2:
            raise ValueError(f"gripper must be a parallel-jaw gripper, got kind "
                             f"{gripper.kind}")
        geometry = GripperGeometry(**{  # host arrays, cached per spec
            k: np.array(np.broadcast_to(v, (*batch_shape, *v.shape)))  # a copy, 0-d kept
            for k, v in GripperGeometry.host_arrays(gripper).items()})
        return geometry if host else jax.device_put(geometry)
    elif isinstance(gripper, list | tuple) and gripper and all(
            isinstance(g, GripperSpec) for g in gripper):
        for g in gripper:
            _geometry(g, ())
        gripper = GripperGeometry.stack(list(gripper))
    if not isinstance(gripper, GripperGeometry):
        raise TypeError(f"gripper must be a GripperSpec or GripperGeometry, got "
                        f"{type(gripper).__name__}")
    try:
        shape = jnp.broadcast_shapes(gripper.batch_shape, batch_shape)
    except ValueError:
        raise ValueError(f"gripper: batch shape {gripper.batch_shape} does not broadcast with "
                         f"the data's {batch_shape}") from None
    if shape != tuple(batch_shape):
        raise ValueError(f"gripper: batch shape {gripper.batch_shape} must broadcast to the "
                         f"data's {batch_shape} (add the gripper axis to the data)")
    return jax.tree.map(
        lambda x: jnp.broadcast_to(jnp.asarray(x, jnp.float32), (*shape, *x.shape[len(
            gripper.batch_shape):])), gripper)


def _pixel_sizes(pixel_size: Any, batch_shape: tuple[int, ...]) -> jax.Array:
    """``pixel_size`` as float32 ``[*batch]``, each > 0, else ValueError naming it."""
    value = np.asarray(pixel_size, np.float64)
    if not (np.all(np.isfinite(value)) and np.all(value > 0)):
        raise ValueError(f"pixel_size must be finite and > 0, got {pixel_size!r}")
    try:
        return jnp.asarray(np.broadcast_to(value, batch_shape), jnp.float32)
    except ValueError:
        raise ValueError(f"pixel_size: shape {value.shape} does not broadcast to the batch "
                         f"shape {batch_shape}") from None


def prepare_image(images: Any, *, gripper: Any, pixel_size: Any = DEFAULT_PIXEL_SIZE
                  ) -> ImageInputs:
    """The one host-side step of the binary-image planner: validation, arrays.

    Args:
      images: ``[*batch, H, W]`` uint8 or bool (bool becomes 0 / 255).
      gripper: a parallel-jaw ``GripperSpec``, a list of them (a ``[G]`` axis that must be
        the data's last batch axis) or a ``GripperGeometry`` broadcasting to ``*batch``.
      pixel_size: metres per pixel, scalar or ``[*batch]``.
    Raises:
      TypeError / ValueError naming ``images``, ``gripper`` or ``pixel_size``.
    """
    images = check_images(images)
    batch_shape = tuple(images.shape[:-2])
    return ImageInputs(image=as_uint8(images), pixel_size=_pixel_sizes(pixel_size, batch_shape),
                       gripper=_geometry(gripper, batch_shape))


def prepare_representation(rep: ImageRepresentation, *, gripper: Any,
                           pixel_size: Any = DEFAULT_PIXEL_SIZE) -> RepresentationInputs:
    """The host-side step of stages 2-4 alone: a :func:`represent` output plus arrays."""
    if not isinstance(rep, ImageRepresentation):
        raise TypeError(f"rep must be an ImageRepresentation, got {type(rep).__name__}")
    batch_shape = tuple(rep.final.shape[:-2])
    return RepresentationInputs(final=jnp.asarray(rep.final), solid=jnp.asarray(rep.solid),
                                pixel_size=_pixel_sizes(pixel_size, batch_shape),
                                gripper=_geometry(gripper, batch_shape))


def crop_window(masks: np.ndarray) -> tuple[tuple[int, int], np.ndarray]:
    """The crop of :func:`prepare_depth`: ((h, w), origins ``[n, 2]`` int32) of ``[n, H, W]``
    bool masks (see :data:`CROP_SIZES`; every True pixel lies inside its scene's crop with
    ``CROP_MARGIN`` pixels around, or the crop edge is the image's)."""
    n, height, width = masks.shape
    rows_any, cols_any = masks.any(2), masks.any(1)  # [n, H], [n, W]
    boxes = []
    for r_any, c_any in zip(rows_any, cols_any, strict=True):
        if not r_any.any():
            boxes.append(None)
            continue
        r = np.flatnonzero(r_any)[[0, -1]]
        c = np.flatnonzero(c_any)[[0, -1]]
        boxes.append((int(r[0]), int(r[1]), int(c[0]), int(c[1])))
    return _crop_of_boxes(boxes, height, width)


def _crop_of_boxes(boxes: list[tuple[int, int, int, int] | None], height: int, width: int
                   ) -> tuple[tuple[int, int], np.ndarray]:
    """:func:`crop_window` from each scene's box (first row, last row, first column, last
    column; None for no pixel)."""
    extent = 1
    for b in boxes:
        if b is not None:
            extent = max(extent, b[1] - b[0] + 1, b[3] - b[2] + 1)
    need = extent + 2 * CROP_MARGIN
    side = next((s for s in CROP_SIZES if s >= need), None)
    crop_h, crop_w = (height, width) if side is None else (min(side, height), min(side, width))
    origins = np.zeros((len(boxes), 2), np.int32)
    for i, b in enumerate(boxes):
        if b is None:
            continue
        for axis, lo, hi, size, full in ((0, b[0], b[1], crop_h, height),
                                         (1, b[2], b[3], crop_w, width)):
            slack = size - (hi - lo + 1 + 2 * CROP_MARGIN)
            origins[i, axis] = min(max(lo - CROP_MARGIN - slack // 2, 0), full - size)
    return (crop_h, crop_w), origins


def _largest_label(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """(label of the largest 8-connected component or 0 for none, OpenCV labels, stats)
    with the tie rule of :func:`largest_blob`."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        mask.view(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    if count <= 1:
        return 0, labels, stats
    area = stats[1:, cv2.CC_STAT_AREA]
    tied = np.flatnonzero(area == area.max()) + 1
    if len(tied) > 1:  # the component whose last pixel (row-major) comes first
        flat = labels.reshape(-1)
        last = [int(np.flatnonzero(flat == label)[-1]) for label in tied]
        tied = tied[[int(np.argmin(last))]]
    return int(tied[0]), labels, stats


def largest_blob(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of a bool mask ``[H, W]`` (host side, OpenCV).

    The rule of :func:`~jaxgrasp.planners.quadtree.represent.largest_component`: ties
    between components of equal area go to the one whose largest row-major pixel index is
    smallest. An empty mask gives an empty mask.
    """
    label, labels, _ = _largest_label(mask)
    return np.zeros_like(mask) if label == 0 else labels == label


def _largest_blob_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """The box (first row, last row, first column, last column) of :func:`largest_blob`
    from OpenCV's component statistics (no mask built), None for an empty mask."""
    label, _, stats = _largest_label(mask)
    if label == 0:
        return None
    top, left = int(stats[label, cv2.CC_STAT_TOP]), int(stats[label, cv2.CC_STAT_LEFT])
    return (top, top + int(stats[label, cv2.CC_STAT_HEIGHT]) - 1, left,
            left + int(stats[label, cv2.CC_STAT_WIDTH]) - 1)


def _blob_boxes(masks: np.ndarray) -> list[tuple[int, int, int, int] | None]:
    """:func:`_largest_blob_box` of each mask ``[n, H, W]``; a batch is spread over a thread
    pool (OpenCV releases the GIL), one scene alone runs inline."""
    if len(masks) == 1:
        return [_largest_blob_box(masks[0])]
    return list(_blob_pool().map(_largest_blob_box, masks))


@functools.cache
def _blob_pool() -> concurrent.futures.ThreadPoolExecutor:
    """The thread pool of :func:`_blob_boxes` (one thread per core, made once)."""
    return concurrent.futures.ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1))


def _masked_median(values: Array, mask: Array, default: Array) -> Array:
    """``np.median(values[mask])`` of one image (the mean of the two middle values for an
    even count, in the values' dtype), ``default`` where ``mask`` holds nothing."""
    count = jnp.sum(mask)
    ordered = jnp.sort(jnp.where(mask, values, jnp.inf).reshape(-1))
    low = ordered[jnp.maximum((count - 1) // 2, 0)]
    high = ordered[jnp.maximum(count // 2, 0)]
    return jnp.where(count > 0, (low + high) * 0.5, default)


@functools.partial(jax.jit, static_argnames=("fixed_table",))
def _device_top_view(depth, fx, fy, cx, cy, pose, table_height, min_height, *,
                     fixed_table: bool):
    """The top view of :func:`prepare_depth` on the depth's device, every scene at once:
    masks ``[n, H, W]`` bool and stats ``[n, 3]`` (pixel size, mid depth, thickness) from
    depth ``[n, H, W]``, intrinsics ``[n]`` and poses ``[n, 4, 4]`` (the host loop's rule,
    with sorts for the medians)."""
    height, width = depth.shape[-2:]
    rows = jnp.arange(height, dtype=jnp.float32)[:, None]
    cols = jnp.arange(width, dtype=jnp.float32)[None, :]

    def one(d, fx, fy, cx, cy, p):
        valid = jnp.isfinite(d) & (d > 0)
        d = jnp.where(valid, d, 0.0)
        r = p[2]
        z = d * (r[0] * (cols - cx) / fx + r[1] * (rows - cy) / fy + r[2]) + r[3]
        table = table_height if fixed_table else _masked_median(z, valid, jnp.float32(0.0))
        above = valid & (z > table + min_height)
        some = jnp.any(above)
        top_depth = _masked_median(d, jnp.where(some, above, valid), jnp.float32(1.0))
        thickness = jnp.where(some, _masked_median(z - table, above, min_height), min_height)
        return above, jnp.stack([top_depth / fx, top_depth + 0.5 * thickness, thickness])

    return jax.vmap(one)(depth, fx, fy, cx, cy, pose)


def _on_accelerator(x: Any) -> bool:
    """Whether ``x`` is a ``jax.Array`` held by accelerators only (a GPU's depth batch)."""
    return isinstance(x, jax.Array) and all(d.platform != "cpu" for d in x.devices())


@functools.cache
def _frame_key() -> jax.Array:
    """``jax.random.key(_FRAME_KEY)``, made once (a key is immutable)."""
    return jax.random.key(_FRAME_KEY)


def _median(values: np.ndarray, default: float) -> float:
    return float(np.median(values)) if values.size else default


def _host_top_view(depth: np.ndarray, intr: dict[str, np.ndarray], pose: np.ndarray, flat,
                   *, table_height: float | None, min_height: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The top view of :func:`prepare_depth` in NumPy, scene by scene: masks ``[n, H, W]``
    bool and stats ``[n, 3]`` float32 (pixel size, mid depth, thickness)."""
    n, height, width = depth.shape
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0)
    rows = np.arange(height, dtype=np.float32)[:, None]
    cols = np.arange(width, dtype=np.float32)[None, :]
    masks = np.zeros((n, height, width), bool)
    stats = np.zeros((n, 3), np.float32)  # pixel size, mid depth, thickness
    for i, (di, vi, pi, fx, fy, cx, cy) in enumerate(zip(
            d, valid, flat(pose), *(flat(intr[k]) for k in ("fx", "fy", "cx", "cy")),
            strict=True)):
        # world z of every pixel: the third row of the pose applied to the camera point
        r = pi[2]
        z = di * (r[0] * (cols - cx) / fx + r[1] * (rows - cy) / fy + r[2]) + r[3]
        table = (float(table_height) if table_height is not None
                 else _median(z[vi], 0.0))  # no reading at all: any height (EMPTY_DEPTH)
        above = vi & (z > table + min_height)
        if above.any():
            top_depth = _median(di[above], 1.0)
            thickness = _median(z[above] - table, min_height)
        else:
            top_depth = _median(di[vi], 1.0)
            thickness = min_height
        masks[i] = above
        stats[i] = (top_depth / float(fx), top_depth + 0.5 * thickness, thickness)
    return masks, stats


def prepare_depth(batch: DepthBatch, *, gripper: Any, table_height: float | None = None,
                  min_height: float = 0.005) -> DepthInputs:
    """The one host-side step of the depth planner: validation, support frame, top view.

    Assumes the camera looks straight down on the table (optical axis ~ world -z), so the
    depth image is an orthographic-enough top view of prismatic parts. Per scene: with a pose
    (``camera.pose_known``) the world is the caller's; without, the support plane is found
    (:func:`jaxgrasp.perception.frames.estimate_support_frame`, a fixed key: the planner is
    deterministic) and plays the world. The table height is the median world z of the valid
    pixels (or ``table_height``); the binary image is the pixels more than ``min_height``
    above it; the pixel size is the median object depth over fx (an array: no recompile),
    the thickness the median height of the object pixels. A depth batch held by an
    accelerator is reduced there in one jitted call over the whole batch
    (:func:`_device_top_view`: sorts for the medians, fast on a GPU); any other depth in
    NumPy scene by scene (:func:`_host_top_view`: partitions, faster on a CPU than XLA's
    sorts); the two agree up to float32 rounding (``tests/test_quadtree_speed.py``). Only
    the crop is placed on the host: the largest blob's box of every scene (OpenCV, scenes
    spread over a thread pool), the crop bucket and origins.

    Raises:
      TypeError / ValueError naming ``batch`` (the shared depth rule of
      :mod:`jaxgrasp.perception.validate`: inf, negative, not-metres depth, bad camera) or
      ``gripper`` (not a parallel jaw).
    """
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    if batch.depth.ndim < 2 or batch.depth.size == 0:
        raise ValueError(f"batch.depth must be [*batch, H, W] and non-empty, got "
                         f"{batch.depth.shape}")
    if not min_height >= 0:
        raise ValueError(f"min_height must be >= 0, got {min_height!r}")
    reason = check_depth_batch(batch)  # the shared rule: raises, or NONE / EMPTY_DEPTH
    on_device = _on_accelerator(batch.depth)
    depth = (jnp.asarray(batch.depth, jnp.float32) if on_device
             else np.asarray(batch.depth, np.float32))
    batch_shape = depth.shape[:-2]
    height, width = depth.shape[-2:]
    cam = batch.camera
    intr = {k: np.broadcast_to(np.asarray(getattr(cam, k), np.float32), batch_shape)
            for k in ("fx", "fy", "cx", "cy")}
    if cam.pose_known:
        pose = np.broadcast_to(np.asarray(cam.world_from_camera, np.float32),
                               (*batch_shape, 4, 4))
        found = np.ones(batch_shape, bool)
        normal = np.zeros((*batch_shape, 3), np.float32)
        offset = fraction = np.zeros(batch_shape, np.float32)
    else:
        frame = estimate_support_frame(_frame_key(), jax.device_put(depth), cam)
        pose, found, normal, offset, fraction = jax.device_get((
            frame.world_from_camera, frame.plane.found, frame.plane.normal,
            frame.plane.offset, frame.plane.inlier_fraction))
        pose, found = np.asarray(pose, np.float32), np.asarray(found, bool)
        normal, offset, fraction = (np.asarray(a, np.float32) for a in (normal, offset,
                                                                       fraction))
    flat = lambda a: a.reshape(-1, *a.shape[len(batch_shape):])  # noqa: E731
    n = int(np.prod(batch_shape))
    if on_device:  # one jitted call over the batch; the masks and stats come back once
        args = jax.device_put((*(flat(intr[k]) for k in ("fx", "fy", "cx", "cy")), flat(pose),
                               np.float32(0.0 if table_height is None else table_height),
                               np.float32(min_height)))
        masks, stats = jax.device_get(_device_top_view(
            depth.reshape(n, height, width), *args, fixed_table=table_height is not None))
        masks, stats = np.asarray(masks, bool), np.asarray(stats, np.float32)
    else:
        masks, stats = _host_top_view(depth.reshape(n, height, width), intr, pose, flat,
                                      table_height=table_height, min_height=min_height)
    (crop_h, crop_w), origins = _crop_of_boxes(_blob_boxes(masks), height, width)
    image = np.stack([m[r:r + crop_h, c:c + crop_w] for m, (r, c) in zip(
        masks, origins, strict=True)]).view(np.uint8) * np.uint8(255)
    unflat = lambda a: a.reshape((*batch_shape, *a.shape[1:]))  # noqa: E731
    leaves = dict(
        image=unflat(image), origin=unflat(origins), pixel_size=unflat(stats[:, 0]),
        **{k: np.asarray(v, np.float32) for k, v in intr.items()},
        world_from_camera=np.asarray(pose, np.float32), mid_depth=unflat(stats[:, 1]),
        thickness=unflat(stats[:, 2]),
        depth_reason=np.broadcast_to(np.asarray(reason, np.int32), batch_shape),
        plane_found=np.asarray(found), plane_normal=np.asarray(normal, np.float32),
        plane_offset=np.asarray(offset, np.float32),
        plane_inlier_fraction=np.asarray(fraction, np.float32))
    leaves["gripper"] = _geometry(gripper, batch_shape, host=True)
    # one host -> device transfer of every leaf (not one dispatch per array)
    return DepthInputs(**jax.device_put(leaves), pose_known=bool(cam.pose_known),
                       image_shape=(int(height), int(width)))


# ------------------------------------------------------------------ plan (pure, one example)


def _plan_final(params: QuadtreeParams, final, solid, pixel_size, gripper,
                config: QuadtreeConfig, origin=None, full_shape=None) -> PlanResult:
    """Stages 2-4 of one image (or a crop at ``origin`` of a ``full_shape`` image):
    image-plane grasps, status, reason and info."""
    hand = hand_pixels(gripper, pixel_size, config=config)
    best, valid, info = search(params, final, solid, hand, config=config, origin=origin,
                               full_shape=full_shape)
    grasps = image_plane_grasps(info["contacts"], info["cost"], valid, pixel_size)
    info["opening_m"] = info["opening_px"] * pixel_size
    # an image with no object pixel is BAD_IMAGE (the contract of jaxgrasp.types.Reason)
    status, reason = plan_status(info["area"] == 0, Reason.BAD_IMAGE,
                                 info["num_boundary_points"], jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


def plan_image(params: QuadtreeParams, inputs: ImageInputs, key: Array, *,
               config: QuadtreeConfig) -> PlanResult:
    """Plans planar parallel-jaw grasps on one binary image (seed 000; ``key`` unused).

    Returns:
      PlanResult with K grasps (K = ``config.num_grasps``, best first) in the image-plane
      frame (:mod:`.lift`), ``status`` and ``reason`` (BAD_INPUT with BAD_IMAGE for an image
      without object pixels; NO_GRASP_FOUND with NO_CANDIDATES when no boundary point was
      sampled, else ALL_REJECTED), ``info``: the stage counts ``num_boundary_points``,
      ``num_pairs``, ``num_feasible``, ``num_collision_free``, ``num_valid``; per level
      ``nodes``, ``points``, ``opposite_found``, ``feasible``, ``collision_free``,
      ``best_cost`` ``[max_levels]`` (inf / 0 for levels not run); ``stop_level``,
      ``truncated``, ``stroke_clipped``, ``cc_converged``, ``bbox`` (row0, col0, height,
      width), ``centre`` (row, col), ``area``; per grasp ``contacts`` ``[K, 2, 2]`` ((row,
      col) of contact 1 and 2), ``axis_angle`` (radians, atan2(d_row, d_col)),
      ``opening_px``, ``opening_m``, ``cost``, ``sigma_g``, ``theta_n``, ``d_cm``,
      ``grasp_level``.
    """
    del key
    return _plan_image(params, inputs.image, inputs.pixel_size, inputs.gripper, config)


def _plan_image(params, image, pixel_size, gripper, config, origin=None, full_shape=None):
    """Stages 1-4 of one image (or crop, as :func:`_plan_final`)."""
    rep = represent_one(image, config=config)
    result = _plan_final(params, rep.final, rep.solid, pixel_size, gripper, config, origin,
                         full_shape)
    result.info["cc_converged"] = rep.converged
    return result


def plan_representation(params: QuadtreeParams, inputs: RepresentationInputs, key: Array, *,
                        config: QuadtreeConfig) -> PlanResult:
    """Stages 2-4 of one final image (as :func:`plan_image`, without ``cc_converged``)."""
    del key
    return _plan_final(params, inputs.final, inputs.solid, inputs.pixel_size, inputs.gripper,
                       config)


def plan_depth(params: QuadtreeParams, inputs: DepthInputs, key: Array, *,
               config: QuadtreeConfig) -> PlanResult:
    """Plans top-down grasps on one prepared depth map (``key`` unused).

    Returns:
      PlanResult with K grasps in the world frame (approach world -z), or in the camera frame
      when no pose was given (``inputs.in_camera_frame``; the planning frame is the support
      plane's). Status and reason: BAD_INPUT with EMPTY_DEPTH for a map without any reading,
      with NO_SUPPORT_PLANE where no plane was found; NO_GRASP_FOUND with NO_CANDIDATES when
      nothing stands above the table; else as :func:`plan_image`. ``info`` as
      :func:`plan_image` plus ``pixel_size`` and ``thickness``; without a pose also
      ``world_from_camera`` (the estimated pose), ``support_plane_found``,
      ``support_plane_normal``, ``support_plane_offset`` and ``support_plane_inlier_fraction``
      (camera frame), as :func:`jaxgrasp.perception.frames.result_in_camera_frame`.
    """
    del key
    result = _plan_image(params, inputs.image, inputs.pixel_size, inputs.gripper, config,
                         inputs.origin, jnp.asarray(inputs.image_shape, jnp.int32))
    info = dict(result.info)
    grasps = camera_grasps(info["contacts"], info["cost"], result.grasps.valid,
                           fx=inputs.fx, fy=inputs.fy, cx=inputs.cx, cy=inputs.cy,
                           world_from_camera=inputs.world_from_camera,
                           mid_depth=inputs.mid_depth)
    if not inputs.pose_known:  # static: grasps go back to the frame the caller gave
        grasps = transform_grasps(grasps, invert_pose(inputs.world_from_camera))
    bad_depth = inputs.depth_reason != Reason.NONE
    no_plane = ~inputs.plane_found & ~bad_depth
    bad = bad_depth | no_plane
    grasps = grasps.replace(valid=grasps.valid & ~bad,
                            score=jnp.where(bad, -jnp.inf, grasps.score)).sanitized()
    status, reason = plan_status(bad, jnp.where(bad_depth, inputs.depth_reason,
                                                Reason.NO_SUPPORT_PLANE),
                                 info["num_boundary_points"], jnp.any(grasps.valid))
    info.update(pixel_size=inputs.pixel_size, thickness=inputs.thickness,
                num_valid=jnp.sum(grasps.valid).astype(jnp.int32))
    if not inputs.pose_known:
        info.update(world_from_camera=inputs.world_from_camera,
                    support_plane_found=inputs.plane_found,
                    support_plane_normal=inputs.plane_normal,
                    support_plane_offset=inputs.plane_offset,
                    support_plane_inlier_fraction=inputs.plane_inlier_fraction)
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)
