"""The planner (paper sections 2.2-2.6 joined): prepare on the host, plan for one scene.

:func:`prepare` is the one host-side step; :func:`plan` is pure and written for one scene
(``jaxgrasp.planners.protocol.batched`` maps it over batches).
"""

from __future__ import annotations

import functools
import math
import os
import weakref
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.data import template_library_path
from jaxgrasp.geometry import deproject, matrix_to_quat
from jaxgrasp.grippers import GripperGeometry, GripperKind, GripperSpec, open_hand_corners
from jaxgrasp.perception.frames import (
    PlanningFrame,
    planning_frame_of_pose,
    result_in_output_frame,
    support_planning_frame,
)
from jaxgrasp.perception.segmentation import segment_scene, subsample
from jaxgrasp.perception.validate import check_depth_batch, plan_status
from jaxgrasp.planners.templates.config import TemplateConfig, TemplateParams
from jaxgrasp.planners.templates.distances import match_costs
from jaxgrasp.planners.templates.frames import rotation_frames
from jaxgrasp.planners.templates.heightmap import extract_heightmap
from jaxgrasp.planners.templates.hull import hull_frames
from jaxgrasp.planners.templates.library import TemplateLibrary, load_library
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import (
    Camera,
    DepthBatch,
    Grasps,
    PlanResult,
    Reason,
    pytree_dataclass,
    static_field,
)

__all__ = [
    "GRIPPER_KINDS",
    "LibraryArrays",
    "TemplateInputs",
    "default_library_path",
    "library_arrays",
    "library_hand_corners",
    "plan",
    "prepare",
    "prepare_inputs",
]

GRIPPER_KINDS = (GripperKind.PARALLEL_JAW.value, GripperKind.THREE_FINGER.value)
_MIN_RETREAT_RISE = 0.3
_MIN_LIBRARY_BUCKET = 8
_MIN_FRAME_BUCKET = 16  # frames: the smallest frame bucket (TemplateInputs)
_SEGMENT_POINTS = 1024
_PREPARE_KEY = 4  # the fixed key prepare uses when given none (RANSAC, subsampling)
_DEFAULT_GRIPPER_OF_KIND = {GripperKind.PARALLEL_JAW: "pr2", GripperKind.THREE_FINGER: "barrett"}


@pytree_dataclass
class LibraryArrays:
    """The arrays of a :class:`TemplateLibrary` the planner reads, entries padded to a bucket.

    Attributes (``[*batch, ...]`` leading axes when part of :class:`TemplateInputs`):
      heights, types, envelope: templates and hand envelopes ``[L, T]``.
      template_from_grasp: ``[L, 4, 4]``; fingers ``[L, F]``; entry_valid ``[L]`` (False in
        the padding: L is the next power of two >= 8 of the entry count, a documented
        bucket, so a library of another size in the same bucket does not recompile).
      failure_heights, failure_types: ``[P, T]``; failure_entry, failure_valid ``[P]`` (the
        pool cut to its valid failures and padded to a power of two).
    """

    heights: Float[HostOrDeviceArray, "*b L T"]
    types: Int[HostOrDeviceArray, "*b L T"]
    envelope: Float[HostOrDeviceArray, "*b L T"]
    template_from_grasp: Float[HostOrDeviceArray, "*b L 4 4"]
    fingers: Float[HostOrDeviceArray, "*b L F"]
    entry_valid: Bool[HostOrDeviceArray, "*b L"]
    failure_heights: Float[HostOrDeviceArray, "*b P T"]
    failure_types: Int[HostOrDeviceArray, "*b P T"]
    failure_entry: Int[HostOrDeviceArray, "*b P"]
    failure_valid: Bool[HostOrDeviceArray, "*b P"]


def _host_library_arrays(library: TemplateLibrary) -> dict[str, np.ndarray]:
    """:func:`library_arrays` as NumPy arrays by field (host side, no JAX operation)."""
    num = library.num_entries
    size = max(_MIN_LIBRARY_BUCKET, 1 << max(num - 1, 0).bit_length())
    take = np.r_[np.arange(num), np.zeros(size - num, np.int64)].astype(np.int32)
    # the failure pool cut to its valid failures, padded to a power of two (as
    # library.compact_failures, in NumPy: no device dispatch per array)
    fvalid = np.asarray(library.failure_valid, bool)
    idx = np.flatnonzero(fvalid)
    pool = 1 << max(0, int(np.ceil(np.log2(max(1, len(idx))))))
    ftake = np.concatenate([idx, np.zeros(pool - len(idx), np.int64)]).astype(np.int32)
    pick = lambda a, t: np.asarray(a)[t]
    return dict(
        heights=pick(library.heights, take), types=pick(library.types, take),
        envelope=pick(library.envelope, take),
        template_from_grasp=pick(library.template_from_grasp, take),
        fingers=pick(library.fingers, take), entry_valid=np.arange(size) < num,
        failure_heights=pick(library.failure_heights, ftake),
        failure_types=pick(library.failure_types, ftake),
        failure_entry=pick(library.failure_entry, ftake),
        failure_valid=np.arange(pool) < len(idx))


_LIBRARY_CACHE: dict[int, tuple[Any, dict[str, np.ndarray]]] = {}


def _cached_library_arrays(library: TemplateLibrary) -> dict[str, np.ndarray]:
    """:func:`_host_library_arrays`, kept per library object (weakly: a library that is
    dropped is dropped here too; libraries are frozen, a changed one is a new object)."""
    hit = _LIBRARY_CACHE.get(id(library))
    if hit is not None and hit[0]() is library:
        return hit[1]
    arrays = _host_library_arrays(library)
    for key in [k for k, (ref, _) in _LIBRARY_CACHE.items() if ref() is None]:
        del _LIBRARY_CACHE[key]
    _LIBRARY_CACHE[id(library)] = (weakref.ref(library), arrays)
    return arrays


def library_arrays(library: TemplateLibrary) -> LibraryArrays:
    """The library's arrays for planning: failures compacted, entries padded (host side,
    one transfer)."""
    return LibraryArrays(**jax.device_put(_cached_library_arrays(library)))


@pytree_dataclass
class TemplateInputs:
    """Everything :func:`plan` needs for one scene; every leaf has leading axes ``*b``.

    Attributes:
      object_points: ``[K, N, 3]`` planning-frame points of K object clusters;
        object_valid ``[K, N]``. K is the cluster bucket: the next power of two of the
        largest number of clusters with points in the batch (at most ``max_objects``).
      frames: ``[F, 4, 4]`` planning-from-template facet frames (rotation 0), the valid ones
        first. F is the frame bucket (``_frame_bucket``): the next power of two of the most
        valid frames of a scene in the batch, at least 16 and at least
        ``ceil(num_grasps / num_rotations)``, at most K * ``max_facets`` (the slots the
        hulls fill). Cutting the invalid tail changes no grasp (candidates past it have
        infinite cost and come last in ``top_k``; ``tests/test_templates_speed.py``) and
        halves the heightmap and matching work on the default scene (20 valid frames of
        64). frame_object ``[F]`` int32 cluster of each frame; frame_valid ``[F]``.
      viewpoint: ``[3]`` camera centre; table_normal ``[3]`` (up); table_offset ``[]``.
      library: :class:`LibraryArrays`.
      template_width: ``[]`` heightmap side (metres); height_range ``[2]`` (low, high).
      gripper: the gripper's :class:`~jaxgrasp.grippers.GripperGeometry`.
      frame: the :class:`~jaxgrasp.perception.frames.PlanningFrame` that takes
        planning-frame grasps to the frame they are returned in (world with a known camera
        pose; camera when the planning frame was built on the support plane, BAD_INPUT with
        NO_SUPPORT_PLANE where none was found).
      depth_reason: ``[]`` int32 Reason of the depth check (NONE or EMPTY_DEPTH).
      gripper_kind: static, the gripper's kind (picks the hand model).
    """

    object_points: Float[Array, "*b K N 3"]
    object_valid: Bool[Array, "*b K N"]
    frames: Float[Array, "*b F 4 4"]
    frame_object: Int[Array, "*b F"]
    frame_valid: Bool[Array, "*b F"]
    viewpoint: Float[Array, "*b 3"]
    table_normal: Float[Array, "*b 3"]
    table_offset: Float[Array, "*b"]
    library: LibraryArrays
    template_width: Float[Array, "*b"]
    height_range: Float[Array, "*b 2"]
    gripper: GripperGeometry
    frame: PlanningFrame
    depth_reason: Int[Array, "*b"]
    gripper_kind: str = static_field(default=GripperKind.PARALLEL_JAW.value)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(jnp.shape(self.table_offset))


# ----------------------------------------------------------------------------- prepare (host)


def _segment_and_sample(key, points, valid, viewpoint, *, num_points, max_clusters,
                        num_object_points):
    """Segmentation plus a per-cluster subsample of ``num_object_points`` points (one
    scene; traced inside :func:`_segment_scenes` and :func:`_segment_cloud`)."""
    k_seg, k_sub = jax.random.split(key)
    seg = segment_scene(k_seg, points, valid, viewpoint, num_points=num_points,
                        max_clusters=max_clusters)
    keys = jax.random.split(k_sub, max_clusters)

    def per_cluster(kk, c):
        idx, ok = subsample(kk, (seg.labels == c) & seg.valid, num_object_points)
        return seg.points[idx], ok & seg.cluster_valid[c]

    obj, ok = jax.vmap(per_cluster)(keys, jnp.arange(max_clusters))
    return seg.table.normal, seg.table.offset, obj, ok


@functools.partial(jax.jit, static_argnames=("height", "width", "num_points", "max_clusters",
                                              "num_object_points"))
def _segment_scenes(keys, depth, fx, fy, cx, cy, poses, *, height, width, num_points,
                    max_clusters, num_object_points):
    """World points, segmentation and cluster subsamples of ``n`` depth maps ``[n, H, W]``
    in one jitted call (vmapped over the scenes; each scene has its own key). Also returns
    the number of clusters with points per scene (the cluster bucket is chosen from it)."""

    def one(key, d, fx, fy, cx, cy, pose):
        cam = Camera(fx=fx, fy=fy, cx=cx, cy=cy, world_from_camera=pose, height=height,
                     width=width, pose_known=True)
        points, valid = _world_points(d, cam)
        viewpoint = pose[:3, 3]
        return (*_segment_and_sample(key, points, valid, viewpoint, num_points=num_points,
                                     max_clusters=max_clusters,
                                     num_object_points=num_object_points), viewpoint)

    n = keys.shape[0]
    depth = jnp.reshape(depth, (n, height, width))
    poses = jnp.reshape(poses, (n, 4, 4))
    args = (keys, depth, fx, fy, cx, cy, poses)
    if n == 1:
        # One scene (every plan_from_depth call on one depth map): traced without vmap.
        # XLA's CPU code for the vmapped segmentation of a batch of one took 23 ms against
        # 15 ms unbatched at 640x480 (the RANSAC, gathers and plane refits). The two paths
        # agree to float32 rounding, not bit for bit.
        out = jax.tree.map(lambda x: x[None], one(*(a[0] for a in args)))
    else:
        out = jax.vmap(one)(*args)
    normal, offset, obj, ok, viewpoint = out
    return normal, offset, obj, ok, viewpoint, jnp.sum(jnp.any(ok, -1), -1)


@functools.partial(jax.jit, static_argnames=("num_points", "max_clusters", "num_object_points"))
def _segment_cloud(key, points, valid, viewpoint, *, num_points, max_clusters,
                   num_object_points):
    """:func:`_segment_and_sample` of one world point cloud, with its cluster count."""
    normal, offset, obj, ok = _segment_and_sample(
        key, points, valid, viewpoint, num_points=num_points, max_clusters=max_clusters,
        num_object_points=num_object_points)
    return normal[None], offset[None], obj[None], ok[None], viewpoint[None], jnp.sum(
        jnp.any(ok, -1))[None]


@functools.partial(jax.jit, static_argnames=("num_clusters", "max_facets"))
def _frames_of_scenes(obj, ok, viewpoint, tile, *, num_clusters: int, max_facets: int):
    """Clusters with points first (``num_clusters`` of them) and their facet frames, valid
    ones first, of ``n`` scenes ``[n, max_objects, N, 3]``, with the valid frames per scene
    (the frame bucket is chosen from it). The hulls
    (:func:`~jaxgrasp.planners.templates.hull.hull_frames`) are one vmap over every
    (scene, cluster) pair: nesting a vmap over scenes around one over clusters ran the
    hull 9x slower on the CPU. The padding frames are the identity and belong to cluster 0.
    """
    n = obj.shape[0]
    has_points = jnp.any(ok, -1)  # [n, max_objects]
    take = jnp.argsort(~has_points, axis=1, stable=True)[:, :num_clusters].astype(jnp.int32)
    kept = jnp.arange(num_clusters)[None, :] < jnp.sum(has_points, 1, keepdims=True)
    obj = jnp.take_along_axis(obj, take[:, :, None, None], 1)
    ok = jnp.take_along_axis(ok, take[:, :, None], 1) & kept[:, :, None]
    views = jnp.repeat(viewpoint, num_clusters, 0)
    frames, valid = jax.vmap(lambda p, v, vp: hull_frames(p, v, vp, max_facets=max_facets,
                                                          tile=tile))(
        obj.reshape(n * num_clusters, *obj.shape[2:]),
        ok.reshape(n * num_clusters, ok.shape[-1]), views)
    valid = valid.reshape(n, num_clusters, max_facets) & kept[:, :, None]
    owner = jnp.repeat(jnp.arange(num_clusters, dtype=jnp.int32), max_facets)
    frames, valid = frames.reshape(n, -1, 4, 4), valid.reshape(n, -1)
    order = jnp.argsort(~valid, axis=1, stable=True)
    valid = jnp.take_along_axis(valid, order, 1)
    frames = jnp.where(valid[:, :, None, None],
                       jnp.take_along_axis(frames, order[:, :, None, None], 1),
                       jnp.broadcast_to(jnp.eye(4, dtype=jnp.float32), frames.shape))
    owner = jnp.where(valid, owner[order], 0)
    return obj, ok, frames, owner, valid, jnp.sum(valid, -1)


@functools.partial(jax.jit, static_argnames=("num_frames", "batch_shape"))
def _assemble(scene, shared, *, num_frames: int, batch_shape: tuple[int, ...]):
    """The per-scene arrays cut to the frame bucket and every leaf given the leading axes
    ``batch_shape`` (the shared arrays broadcast), in one jitted call."""
    scene = dict(scene)
    for name in ("frames", "frame_object", "frame_valid"):
        scene[name] = scene[name][:, :num_frames]
    scene = jax.tree.map(lambda x: x.reshape((*batch_shape, *x.shape[1:])), scene)
    shared = jax.tree.map(lambda x: jnp.broadcast_to(x, (*batch_shape, *jnp.shape(x))), shared)
    return scene, shared


def _cluster_bucket(counts: np.ndarray, config: TemplateConfig) -> int:
    """K: the next power of two of the most clusters with points (at least 1, at most
    ``max_objects``)."""
    most = max(int(np.max(counts, initial=0)), 1)
    return min(1 << (most - 1).bit_length(), config.max_objects)


def _frame_bucket(counts: np.ndarray, num_clusters: int, config: TemplateConfig) -> int:
    """F: the candidate facet frames kept per scene, a documented bucket (see
    :class:`TemplateInputs`): the next power of two of the most valid frames, at least
    :data:`_MIN_FRAME_BUCKET` and enough for K grasps, at most ``K * max_facets``."""
    most = max(int(np.max(counts, initial=0)), _MIN_FRAME_BUCKET,
               -(-config.num_grasps // config.num_rotations))
    return min(1 << (most - 1).bit_length(), num_clusters * config.max_facets)


def _scene_inputs(segmented, config: TemplateConfig, tile: Array
                  ) -> tuple[dict[str, Array], int]:
    """Facet frames of segmented scenes (the two buckets chosen on the host from the
    counts the jitted calls return: two small device-to-host reads). ``tile``: the tile
    size (a device scalar), for the hull's duplicate rule."""
    normal, offset, obj, ok, viewpoint, cluster_counts = segmented
    num_clusters = _cluster_bucket(jax.device_get(cluster_counts), config)
    obj, ok, frames, owner, valid, frame_counts = _frames_of_scenes(
        obj, ok, viewpoint, tile, num_clusters=num_clusters, max_facets=config.max_facets)
    num_frames = _frame_bucket(jax.device_get(frame_counts), num_clusters, config)
    return dict(object_points=obj, object_valid=ok, frames=frames, frame_object=owner,
                frame_valid=valid, viewpoint=viewpoint, table_normal=normal,
                table_offset=offset), num_frames


def _check_gripper(gripper: Any) -> GripperSpec:
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if gripper.kind.value not in GRIPPER_KINDS:
        raise ValueError(f"gripper: the template planner plans for {', '.join(GRIPPER_KINDS)} "
                         f"grippers, got a {gripper.kind.value} gripper {gripper.name!r}")
    return gripper


def default_library_path(gripper: GripperSpec) -> Path:
    """Where the planner looks for a library when none is given.

    ``$JAXGRASP_TEMPLATE_LIBRARY`` if set, else the library shipped with the package for the
    gripper (``jaxgrasp/data/templates/<gripper.name>.npz``, built by ``python -m
    jaxgrasp.data.build``; see :func:`jaxgrasp.data.template_library_path`), else the one
    shipped for the default gripper of its kind (``pr2`` for a parallel jaw, ``barrett`` for
    a three-finger hand): a library is data, and serves any gripper of its kind with the
    same template width.

    Raises:
      ValueError: no library is packaged for this gripper or its kind.
    """
    env = os.environ.get("JAXGRASP_TEMPLATE_LIBRARY")
    if env:
        return Path(env)
    try:
        return template_library_path(gripper.name)
    except ValueError:
        fallback = _DEFAULT_GRIPPER_OF_KIND.get(gripper.kind)
        if fallback is None:
            raise
        return template_library_path(fallback)


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, mtime_ns: int) -> TemplateLibrary:
    del mtime_ns  # part of the key: an edited file is read again
    return load_library(path)


def _library(library: Any, gripper: GripperSpec, config: TemplateConfig) -> TemplateLibrary:
    """The library to plan with, checked against the gripper and the config."""
    if library is None:
        path = default_library_path(gripper)
        if not path.exists():
            raise FileNotFoundError(
                f"library: no template library given and none at {str(path)!r}; build one "
                "with `python experiments/make_demos.py` (or `python -m jaxgrasp.data.build`)"
                " or pass library=PATH (or set JAXGRASP_TEMPLATE_LIBRARY)")
        library = _load_cached(str(path), path.stat().st_mtime_ns)
    elif not isinstance(library, TemplateLibrary):
        library = load_library(library)
    if library.num_entries == 0:
        raise ValueError("library: the template library has no entries")
    width = config.for_gripper(gripper).width()
    if library.num_tiles != config.num_tiles or abs(library.template_width - width) > 1e-9:
        raise ValueError(
            f"library: built for {library.num_tiles} tiles of width {library.template_width} m,"
            f" but the planner uses {config.num_tiles} tiles of width {width} m")
    return library


def _shared_arrays(library: TemplateLibrary, gripper: GripperSpec) -> dict[str, Any]:
    """The arrays every scene shares (library, template width, height range, gripper
    geometry) on the host: cached NumPy arrays, no device dispatch."""
    return dict(
        library=LibraryArrays(**_cached_library_arrays(library)),
        template_width=np.float32(library.template_width),
        height_range=np.asarray(library.height_range, np.float32),
        gripper=GripperGeometry(**GripperGeometry.host_arrays(gripper)))


def prepare(
    data: DepthBatch, *, gripper: GripperSpec, config: TemplateConfig,
    library: TemplateLibrary | str | os.PathLike | None = None, key: Array | None = None,
) -> TemplateInputs:
    """THE host-side step of the template planner (impure: file reads; un-jitted).

    Validates once (the shared depth and camera rule, the gripper kind, the library against
    the gripper's template width); without a camera pose builds the planning frame on the
    support plane (:func:`~jaxgrasp.perception.frames.support_planning_frame`); three
    jitted calls over the whole batch: the keys, the support frame and the segmentation of
    every scene (:func:`_frame_and_segments`), the convex hull facets of every object
    (:func:`~jaxgrasp.planners.templates.hull.hull_frames`), and the assembly of the
    inputs. Between them the two buckets are chosen on the host from two
    small reads (the cluster count K and the frame count F, powers of two; see
    :class:`TemplateInputs`; the library size bucket, see :class:`LibraryArrays`). The
    library and gripper arrays are cached NumPy arrays (per library object and per spec).

    Args:
      data: a DepthBatch with any batch shape.
      gripper: a parallel-jaw or three-finger GripperSpec (its sizes become arrays).
      config: the planner's static config.
      library: a TemplateLibrary, a path to one, or None for the packaged library
        (:func:`default_library_path`; read once per process).
      key: PRNG key of the RANSAC fits and the point subsampling (None: a fixed key, so
        that preparing the same data twice gives the same inputs).
    Returns:
      :class:`TemplateInputs` with batch shape ``data.batch_shape``.
    Raises:
      ValueError naming the argument (the depth rule of
      :mod:`jaxgrasp.perception.validate`, the gripper, the library).
    """
    if not isinstance(data, DepthBatch):
        raise TypeError(f"data must be a DepthBatch, got {type(data).__name__}")
    gripper = _check_gripper(gripper)
    # the shared rule; named "batch" (batch.depth), as plan_from_depth names the argument
    reason = np.asarray(check_depth_batch(data), np.int32)
    library = _library(library, gripper, config)
    batch_shape = tuple(data.batch_shape)
    n = math.prod(batch_shape)
    camera = data.camera
    height, width = data.depth.shape[-2:]
    # the scene arrays on the host, then one transfer (a device depth stays where it is)
    intrinsics = [np.reshape(np.broadcast_to(np.asarray(getattr(camera, k), np.float32),
                                             batch_shape), (n,)) for k in ("fx", "fy", "cx",
                                                                           "cy")]
    host = dict(intrinsics=intrinsics, shared=_shared_arrays(library, gripper),
                reason=reason.reshape(batch_shape), tile=np.float32(
                    float(library.template_width) / config.num_tiles))
    if not (isinstance(data.depth, jax.Array) and data.depth.dtype == jnp.float32):
        host["depth"] = np.asarray(data.depth, np.float32)
    if camera.pose_known:
        host["pose"] = np.broadcast_to(np.asarray(camera.world_from_camera, np.float32),
                                       (*batch_shape, 4, 4))
        host["frame"] = planning_frame_of_pose(host["pose"], device=False)
    dev = jax.device_put(host)
    depth = dev.get("depth", data.depth)
    support, segmented = _frame_and_segments(
        _default_key() if key is None else key, depth, *dev["intrinsics"], dev.get("pose"),
        batch_shape=batch_shape, height=int(height), width=int(width),
        num_points=_SEGMENT_POINTS, max_clusters=config.max_objects,
        num_object_points=config.num_object_points)
    frame = dev["frame"] if camera.pose_known else support
    scene, num_frames = _scene_inputs(segmented, config, dev["tile"])
    scene, shared = _assemble(scene, dev["shared"], num_frames=num_frames,
                              batch_shape=batch_shape)
    return TemplateInputs(**scene, **shared, frame=frame, depth_reason=dev["reason"],
                          gripper_kind=gripper.kind.value)


@functools.cache
def _default_key() -> Array:
    """The fixed key of :func:`prepare` when it is given none (made once; keys are
    immutable)."""
    return jax.random.key(_PREPARE_KEY)


@functools.partial(jax.jit, static_argnames=("batch_shape", "height", "width", "num_points",
                                              "max_clusters", "num_object_points"))
def _frame_and_segments(key, depth, fx, fy, cx, cy, poses, *, batch_shape, height, width,
                        num_points, max_clusters, num_object_points):
    """The first jitted call of :func:`prepare`: the keys (``k_frame, k_seg = split(key)``,
    one ``split(k_seg, n)`` key per scene), without a pose (``poses`` None) the support
    plane's planning frame
    (:func:`~jaxgrasp.perception.frames.support_planning_frame`), and the segmentation of
    every scene (:func:`_segment_scenes`). Returns (frame or None, segmented)."""
    n = math.prod(batch_shape)
    k_frame, k_seg = jax.random.split(key)
    keys = jax.random.split(k_seg, n)
    frame = None
    if poses is None:
        shaped = lambda x: jnp.reshape(x, batch_shape)  # noqa: E731
        camera = Camera(fx=shaped(fx), fy=shaped(fy), cx=shaped(cx), cy=shaped(cy),
                        world_from_camera=jnp.eye(4, dtype=jnp.float32), height=height,
                        width=width, pose_known=False)
        poses, frame = support_planning_frame(k_frame, depth, camera)
    return frame, _segment_scenes(keys, depth, fx, fy, cx, cy, poses, height=height,
                                  width=width, num_points=num_points,
                                  max_clusters=max_clusters,
                                  num_object_points=num_object_points)


@jax.jit
def _world_points(depth, camera) -> tuple[Array, Array]:
    """World points ``[H*W, 3]`` and validity of one depth image (no normals)."""
    pts = deproject(depth, camera, world=True)
    valid = jnp.isfinite(depth) & (depth > 0) & jnp.all(jnp.isfinite(pts), -1)
    return pts.reshape(-1, 3), valid.reshape(-1)


def prepare_inputs(
    key: Array,
    points: Float[Array, "N 3"],
    valid: Bool[Array, " N"],
    viewpoint: Float[Array, " 3"],
    library: TemplateLibrary,
    *,
    config: TemplateConfig,
    gripper: GripperSpec,
) -> TemplateInputs:
    """:class:`TemplateInputs` of one point cloud (world frame, pose known; host side).

    Segmentation, hulls and facet frames (jitted), as :func:`prepare` does for each depth
    map, from points instead of a depth map.
    """
    gripper = _check_gripper(gripper)
    library = _library(library, gripper, config)
    viewpoint = np.asarray(viewpoint, np.float32)
    # a world-frame cloud: grasps stay in the world; the camera is only its viewpoint
    pose = np.eye(4, dtype=np.float32)
    pose[:3, 3] = viewpoint
    dev = jax.device_put(dict(
        points=np.asarray(points, np.float32), valid=np.asarray(valid, bool),
        viewpoint=viewpoint, shared=_shared_arrays(library, gripper),
        frame=planning_frame_of_pose(pose, device=False), reason=np.int32(Reason.NONE),
        tile=np.float32(float(library.template_width) / config.num_tiles)))
    segmented = _segment_cloud(key, dev["points"], dev["valid"], dev["viewpoint"],
                               num_points=_SEGMENT_POINTS, max_clusters=config.max_objects,
                               num_object_points=config.num_object_points)
    scene, num_frames = _scene_inputs(segmented, config, dev["tile"])
    scene, shared = _assemble(scene, dev["shared"], num_frames=num_frames, batch_shape=())
    return TemplateInputs(**scene, **shared, frame=dev["frame"], depth_reason=dev["reason"],
                          gripper_kind=gripper.kind.value)


def library_hand_corners(library: TemplateLibrary | LibraryArrays, *, gripper: GripperSpec,
                         config: TemplateConfig | None = None) -> Array:
    """``[L, 2, M, 3]`` open-hand corners of every library entry (grasp frame).

    Row 0 at the grasp, row 1 at the pre-grasp (:func:`jaxgrasp.grippers.open_hand_corners`
    with the config's ``finger_clearance`` and ``pregrasp_offset``).

    Raises:
      ValueError: a TemplateLibrary built for another gripper (by name), or an empty one.
    """
    gripper = _check_gripper(gripper)
    if isinstance(library, TemplateLibrary):
        if gripper.name != library.gripper:
            raise ValueError(f"gripper: the library was built for {library.gripper!r}, got "
                             f"{gripper.name!r}")
        if library.num_entries == 0:
            raise ValueError("library: the template library has no entries")
    config = config or TemplateConfig()
    return _hand_corners(library.fingers, GripperGeometry.of(gripper), gripper.kind.value,
                         config)


def _hand_corners(fingers, geometry, kind, config: TemplateConfig) -> Array:
    """``[L, 2, M, 3]`` open-hand corners of entries with finger configurations ``[L, F]``."""
    at_grasp, at_pregrasp = open_hand_corners(
        geometry, fingers[:, 0], fingers=fingers[:, 1:] if fingers.shape[1] > 1 else None,
        kind=kind,
        finger_clearance=config.finger_clearance, pregrasp_offset=config.pregrasp_offset)
    return jnp.stack([at_grasp, at_pregrasp], 1)


# ----------------------------------------------------------------------------- plan (pure)


def _candidate_heightmaps(inputs: TemplateInputs, config: TemplateConfig):
    """Planning-from-template frames ``[C, 4, 4]``, validity ``[C]``, heightmaps ``[C, T]``."""
    r = config.num_rotations
    frames = jax.vmap(lambda f: rotation_frames(f, r))(inputs.frames)  # [F, R, 4, 4]
    num_frames = frames.shape[0]
    frames = frames.reshape(num_frames * r, 4, 4)
    obj = jnp.repeat(inputs.frame_object, r)
    valid = jnp.repeat(inputs.frame_valid, r)
    k, n = inputs.object_valid.shape
    flat_points = inputs.object_points.reshape(k * n, 3)
    flat_valid = inputs.object_valid.reshape(k * n)
    owner = jnp.repeat(jnp.arange(k), n)
    height_range = (inputs.height_range[0], inputs.height_range[1])

    def one(frame, o):
        return extract_heightmap(
            inputs.object_points[o], inputs.object_valid[o], frame, inputs.viewpoint,
            inputs.table_normal, inputs.table_offset, num_tiles=config.num_tiles,
            width=inputs.template_width, height_range=height_range,
            occlusion_threshold=config.occlusion_threshold,
            background_points=flat_points if k > 1 else None,
            background_valid=flat_valid & (owner != o) if k > 1 else None,
        )

    hms = jax.lax.map(lambda a: one(*a), (frames, obj), batch_size=16)
    return frames, valid, hms


def plan(params: TemplateParams, inputs: TemplateInputs, key: Array, *,
         config: TemplateConfig) -> PlanResult:
    """Template-matching grasp planner for ONE scene (pure; ``config`` static).

    Args:
      params: :class:`TemplateParams`.
      inputs: :class:`TemplateInputs` without batch axes.
      key: PRNG key (unused: the planner is deterministic given its inputs).
      config: :class:`TemplateConfig` (K = ``config.num_grasps``).
    Returns:
      PlanResult with K grasps, best (lowest matching cost m) first, score = -m, in the
      frame the caller gave (``output_from_planning``); ``info`` holds per grasp ``entry``
      (library index), ``candidate_heights`` and ``candidate_types`` (for
      :func:`~jaxgrasp.planners.templates.library.record_failure`), ``matching_cost``,
      ``sigma``, ``beta``, ``gamma`` and ``template_frame`` (planning frame), and the stage
      counts ``num_candidates``, ``num_matched``, ``num_feasible`` and ``num_valid``.
      Status BAD_INPUT with the depth's reason or NO_SUPPORT_PLANE; NO_GRASP_FOUND with
      NO_CANDIDATES when there is no candidate heightmap, ALL_REJECTED when every one was
      rejected.
    """
    del key
    num_grasps = config.num_grasps
    lib = inputs.library
    frames, cand_valid, hms = _candidate_heightmaps(inputs, config)
    m, sigma, beta, gamma = match_costs(
        hms, lib, params, distance=config.distance, chunk_size=config.chunk_size)
    m = jnp.where(lib.entry_valid[None, :], m, jnp.inf)
    world_from_grasp = jnp.einsum("cij,ljk->clik", frames, lib.template_from_grasp)
    approach = world_from_grasp[..., :3, 2]
    pos = world_from_grasp[..., :3, 3]
    up = inputs.table_normal[None, None, :]
    rise = -jnp.sum(approach * up, -1)  # height gained per metre of retreat
    from_below = -rise > config.max_approach_up
    height = jnp.sum(pos * up, -1) - inputs.table_offset
    # The open hand stays above the table: retreat along the approach until it clears it,
    # by at most max_retreat; a grasp that would need more is infeasible.
    corners = _hand_corners(lib.fingers, inputs.gripper, inputs.gripper_kind, config)
    corners = corners.reshape(corners.shape[0], -1, 3)  # [L, M, 3]
    n_rot = jnp.einsum("d,clde->cle", inputs.table_normal, world_from_grasp[..., :3, :3])
    lowest = jnp.min(jnp.einsum("cle,lme->clm", n_rot, corners), -1) + height
    need = config.table_clearance - lowest
    steep = rise > _MIN_RETREAT_RISE
    retreat = jnp.where((need > 0) & steep, need / jnp.where(steep, rise, 1.0), 0.0)
    clear_table = (need <= 0) | (steep & (retreat <= config.max_retreat))
    pos = pos - retreat[..., None] * approach
    world_from_grasp = world_from_grasp.at[..., :3, 3].set(pos)
    height = jnp.sum(pos * up, -1) - inputs.table_offset
    lo = jnp.asarray(config.workspace_min, jnp.float32)
    hi = jnp.asarray(config.workspace_max, jnp.float32)
    in_box = jnp.all((pos >= lo[None, None, :]) & (pos <= hi[None, None, :]), -1)
    feasible = (~from_below & (height >= config.min_grasp_height) & in_box
                & cand_valid[:, None] & jnp.isfinite(m) & clear_table)
    cost = jnp.where(feasible, m, jnp.inf)
    best_entry = jnp.argmin(cost, 1)
    best_cost = jnp.take_along_axis(cost, best_entry[:, None], 1)[:, 0]
    k = min(num_grasps, best_cost.shape[0])
    neg, order = jax.lax.top_k(-best_cost, k)
    entry = best_entry[order]
    pose = world_from_grasp[order, entry]
    valid = jnp.isfinite(neg)
    grasps = Grasps(
        position=pose[:, :3, 3], quaternion=matrix_to_quat(pose[:, :3, :3]),
        width=lib.fingers[entry, 0], score=jnp.where(valid, neg, -jnp.inf), valid=valid,
        fingers=lib.fingers[entry, 1:])
    if k < num_grasps:
        pad = num_grasps - k
        grasps = jax.tree_util.tree_map(
            lambda a: jnp.concatenate([a, jnp.repeat(a[:1], pad, 0)]), grasps)
        grasps = grasps.replace(valid=grasps.valid.at[k:].set(False))
        order = jnp.concatenate([order, jnp.repeat(order[:1], pad)])
        entry = jnp.concatenate([entry, jnp.repeat(entry[:1], pad)])
    bad = inputs.depth_reason != Reason.NONE
    grasps = grasps.replace(valid=grasps.valid & ~bad,
                            score=jnp.where(~bad, grasps.score, -jnp.inf)).sanitized()
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {
        "entry": entry.astype(jnp.int32),
        "candidate_heights": hms.heights[order],
        "candidate_types": hms.types[order],
        "template_frame": frames[order],
        "matching_cost": m[order, entry],
        "sigma": sigma[order, entry],
        "beta": beta[order, entry],
        "gamma": gamma[entry],
        # stage counts: candidate heightmaps (facet frames x rotations), matched (a finite
        # matching cost m with some entry), feasible (approach, table, workspace), kept
        "num_candidates": count(cand_valid),
        "num_matched": count(jnp.any(jnp.isfinite(m), 1) & cand_valid),
        "num_feasible": count(jnp.any(feasible, 1)),
        "num_valid": count(grasps.valid),
    }
    status, reason = plan_status(bad, inputs.depth_reason, info["num_candidates"],
                                 jnp.any(grasps.valid))
    result = PlanResult(grasps=grasps, status=status.astype(jnp.int32), info=info,
                        reason=reason.astype(jnp.int32))
    return result_in_output_frame(result, inputs.frame)  # the caller's frame; NO_SUPPORT_PLANE

