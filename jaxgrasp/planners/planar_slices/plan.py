"""The planner value of seed 002: the host-side ``prepare`` and the one-example ``plan``.

:func:`make_planar_slices` returns a :class:`~jaxgrasp.planners.protocol.Planner`; batch it
with :func:`jaxgrasp.planners.protocol.batched` (the only jit + vmap). :func:`plan`,
:func:`surrogate_score` and :func:`plan_from_depth` are thin wrappers over that path, kept for
the kernel tests, the experiments and tuning.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.grippers import GripperGeometry, GripperKind, GripperSpec
from jaxgrasp.perception.frames import SupportFrame, estimate_support_frame, result_in_camera_frame
from jaxgrasp.perception.validate import (
    check_depth_batch,
    depth_status,
    plan_status,
    valid_percentile,
)
from jaxgrasp.planners import check_num_grasps, protocol
from jaxgrasp.planners.planar_slices import views
from jaxgrasp.planners.planar_slices.config import (
    _CONFIG_FIELDS,
    _PARAM_FIELDS,
    PlanarSlicesConfig,
    PlanarSlicesParams,
    Sizes,
    auto_band,
    default_config,
    load_config,
)
from jaxgrasp.planners.planar_slices.pairs import nms, sample_pairs, score_pairs
from jaxgrasp.planners.planar_slices.planar import PlanarGrasp, planar_search, top_planar
from jaxgrasp.planners.planar_slices.views import (
    camera_view,
    downsample_factor,
    rotate_maps,
    top_view,
)
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import Camera, DepthBatch, Grasps, PlanResult, pytree_dataclass

__all__ = [
    "PlanarSlicesInputs",
    "make_planar_slices",
    "plan",
    "plan_from_depth",
    "plan_one",
    "prepare_inputs",
    "surrogate_one",
    "surrogate_score",
]

# The support-plane RANSAC of a scene without a camera pose runs in ``prepare``, which has
# no key: it uses this fixed one (the plane fit is deterministic per scene).
_FRAME_KEY_TAG = 0x5F2A
# Scenes' depth statistics (median, 2nd percentile) are taken on this pixel stride.
_STATS_STRIDE = 4
_RESOLUTION_STEP = 0.0005  # the top view's cell size is rounded to this
_NEAREST_DEPTH = 0.05  # metres: the camera view's band assumes nothing nearer


@pytree_dataclass
class PlanarSlicesInputs:
    """What ``prepare`` hands to ``plan``: every leaf has the leading axes ``batch_shape``.

    Attributes:
      depth: ``[*b, H, W]`` float32 metres (0 / NaN = no reading).
      camera: the camera ``[*b]`` with a known pose: the caller's, or the camera's pose in
        the support-plane frame found by ``prepare``.
      sizes: :class:`~jaxgrasp.planners.planar_slices.config.Sizes` ``[*b]`` (gripper and
        data-derived sizes as arrays).
      support: the support frame ``[*b]`` when the caller gave no camera pose (grasps go
        back to the camera frame), else None.
    """

    depth: Float[HostOrDeviceArray, "*b H W"]
    camera: Camera
    sizes: Sizes
    support: SupportFrame | None = None

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.depth.shape[:-2])


# ----------------------------------------------------------------------------- host side


def _check_batch(batch: Any) -> Any:
    """The depth of a well-formed DepthBatch (raises naming the argument): a ``jax.Array``
    stays on its device (checked there), anything else becomes NumPy."""
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    depth = batch.depth if isinstance(batch.depth, jax.Array) else np.asarray(batch.depth)
    if depth.ndim < 2 or depth.shape[-1] < 3 or depth.shape[-2] < 3:
        raise ValueError(f"batch.depth must be [*b, H, W] with H, W >= 3, got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"batch.depth must be floating point metres, got {depth.dtype}")
    height, width = depth.shape[-2:]
    cam = batch.camera
    if (cam.height, cam.width) != (height, width):
        raise ValueError(f"batch.camera is {cam.height}x{cam.width} but batch.depth is "
                         f"{height}x{width}")
    try:
        np.broadcast_shapes(np.shape(cam.fx), depth.shape[:-2])
    except ValueError as e:
        raise ValueError(f"batch.camera batch shape {np.shape(cam.fx)} does not broadcast to "
                         f"the depth batch shape {depth.shape[:-2]}") from e
    check_depth_batch(batch.replace(depth=depth))  # inf / negative / not metres / bad camera
    return depth


def _geometry(gripper: Any) -> GripperGeometry:
    """The gripper as arrays: a parallel-jaw spec, or a (possibly stacked) geometry."""
    if isinstance(gripper, GripperGeometry):
        return gripper
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if gripper.kind != GripperKind.PARALLEL_JAW:
        raise ValueError(f"gripper: planar_slices plans for a parallel jaw, got "
                         f"{gripper.kind.value!r}")
    return GripperGeometry(**GripperGeometry.host_arrays(gripper))  # host arrays, cached


def _scene_statistic(depth: Any, q: float) -> np.ndarray:
    """The ``q``-th percentile of each scene's valid readings ``[*b]`` (1 m for an empty one),
    on every ``_STATS_STRIDE``-th pixel both ways (:func:`~jaxgrasp.perception.validate.
    valid_percentile`: on the device for a device batch)."""
    return valid_percentile(depth, q, stride=_STATS_STRIDE)


def _f32(x, shape) -> jax.Array:
    """A float32 (not weakly typed) device array broadcast to ``shape``."""
    return jnp.asarray(np.broadcast_to(np.asarray(x, np.float32), shape))


def _host_f32(x, shape) -> np.ndarray:
    """``x`` as float32 NumPy broadcast to ``shape`` (put on the device by ``prepare``'s one
    transfer)."""
    return np.broadcast_to(np.asarray(x, np.float32), shape)


def _host_camera(camera: Camera, batch_shape) -> Camera:
    """``camera`` (pose known) with its fields broadcast to ``batch_shape``, float32 NumPy."""
    return camera.replace(
        fx=_host_f32(camera.fx, batch_shape), fy=_host_f32(camera.fy, batch_shape),
        cx=_host_f32(camera.cx, batch_shape), cy=_host_f32(camera.cy, batch_shape),
        world_from_camera=_host_f32(camera.world_from_camera, (*batch_shape, 4, 4)))


def _camera(camera: Camera, batch_shape, pose=None) -> Camera:
    """``camera`` with its fields broadcast to ``batch_shape`` (float32)."""
    pose = camera.world_from_camera if pose is None else pose
    return camera.replace(
        fx=_f32(camera.fx, batch_shape), fy=_f32(camera.fy, batch_shape),
        cx=_f32(camera.cx, batch_shape), cy=_f32(camera.cy, batch_shape),
        world_from_camera=jnp.broadcast_to(jnp.asarray(pose, jnp.float32), (*batch_shape, 4, 4)))


def prepare_inputs(batch: DepthBatch, *, gripper: GripperSpec | GripperGeometry,
                   config: PlanarSlicesConfig) -> PlanarSlicesInputs:
    """THE host-side step of the planner (un-jitted, impure: NumPy and one RANSAC call).

    Validates the batch once (the shared depth rule of :mod:`jaxgrasp.perception.validate`),
    finds the support frame where the camera pose is unknown
    (:func:`~jaxgrasp.perception.frames.estimate_support_frame`), and chooses the sizes as
    arrays ``[*b]`` (:class:`Sizes`), so that nothing static depends on the data:

    - from the gripper: s_max = ``max_width``, delta_max = ``finger_depth``, the pad width,
      the pad standoff ``pad_height / 2``, the finger reach ``1 cm + finger_thickness`` and
      the smallest spread ``max(min_width, 5 mm)``;
    - top view: the grid resolution, 1.3 pixel footprints (median depth / fy) rounded to
      0.5 mm, at least 5 mm, and the band B = :func:`auto_band` of s_max at that resolution;
    - camera view: B = :func:`auto_band` at the nearest valid depth (2nd percentile, at
      least 5 cm) for the focal length at the working resolution;
    - B is clipped to the config's static bucket ``config.band`` (B_max).

    Median and percentile are taken on every 4th pixel both ways.

    Args:
      batch: :class:`DepthBatch` with depth ``[*b, H, W]`` metres.
      gripper: a parallel-jaw :class:`GripperSpec`, or a :class:`GripperGeometry` (any batch
        shape that broadcasts with ``*b``: several grippers are a batch axis).
      config: the planner's static config.
    Returns:
      :class:`PlanarSlicesInputs` with ``batch_shape`` = the broadcast of the depth's,
      the camera's and the gripper's batch shapes.
    Raises:
      TypeError / ValueError naming the bad argument.
    """
    geometry = _geometry(gripper)
    depth = _check_batch(batch)
    cam = batch.camera
    depth_shape = depth.shape[:-2]
    try:
        batch_shape = np.broadcast_shapes(depth_shape, np.shape(cam.fx),
                                          tuple(geometry.batch_shape))
    except ValueError as e:
        raise ValueError(f"gripper: geometry batch shape {tuple(geometry.batch_shape)} does not "
                         f"broadcast to the depth batch shape {depth_shape}") from e
    g = {f.name: np.asarray(getattr(geometry, f.name), np.float64)
         for f in dataclasses.fields(GripperGeometry)}
    max_spread = g["max_width"]
    min_spread = np.maximum(g["min_width"], 0.005)
    if np.any(min_spread >= max_spread):
        raise ValueError("gripper: max_width must exceed max(min_width, 5 mm)")
    if np.any(g["finger_depth"] <= config.min_grasp_depth):
        raise ValueError(f"gripper: finger_depth must exceed the config's min_grasp_depth "
                         f"({config.min_grasp_depth} m)")
    fy = np.asarray(cam.fy, np.float64)
    if config.view == "top":
        footprint = _scene_statistic(depth, 50) / fy
        resolution = np.maximum(config.min_grid_resolution,
                                np.round(1.3 * footprint / _RESOLUTION_STEP)
                                * _RESOLUTION_STEP)
        band = auto_band(max_spread, 1.0 / resolution, 1.0)
    else:
        resolution = np.asarray(config.grid_resolution)
        focal = fy / downsample_factor(config, depth.shape[-1])
        near = np.maximum(_scene_statistic(depth, 2), _NEAREST_DEPTH)
        band = auto_band(max_spread, focal, near)
    band = np.minimum(band, config.band)
    # Built on the host (NumPy) and handed to the device in one transfer at the end.
    sizes = Sizes(
        band=np.broadcast_to(np.asarray(band, np.int32), batch_shape),
        grid_resolution=_host_f32(resolution, batch_shape),
        max_spread=_host_f32(max_spread, batch_shape),
        min_spread=_host_f32(min_spread, batch_shape),
        max_grasp_depth=_host_f32(g["finger_depth"], batch_shape),
        pad_width=_host_f32(g["pad_width"], batch_shape),
        pad_standoff=_host_f32(g["pad_height"] / 2, batch_shape),
        finger_reach=_host_f32(0.01 + g["finger_thickness"], batch_shape))
    if isinstance(batch.depth, jax.Array) and batch.depth.dtype == jnp.float32:
        device_depth = batch.depth  # no copy
    else:
        device_depth = jax.device_put(np.asarray(depth, np.float32))
    support = None
    if not cam.pose_known:
        support = estimate_support_frame(_frame_key(), device_depth, cam)
        pose = support.world_from_camera
        support = jax.tree.map(lambda x: jnp.broadcast_to(
            x, (*batch_shape, *x.shape[len(depth_shape):])), support)
        cam = _host_camera(cam.replace(world_from_camera=np.eye(4, dtype=np.float32)),
                           batch_shape).replace(
            world_from_camera=jnp.broadcast_to(pose, (*batch_shape, 4, 4)), pose_known=True)
    else:
        cam = _host_camera(cam, batch_shape)
    device_depth = jnp.broadcast_to(device_depth, (*batch_shape, *depth.shape[-2:]))
    return jax.device_put(PlanarSlicesInputs(depth=device_depth, camera=cam, sizes=sizes,
                                             support=support))


@functools.cache
def _frame_key() -> jax.Array:
    """``jax.random.key(_FRAME_KEY_TAG)``, made once (a key is immutable)."""
    return jax.random.key(_FRAME_KEY_TAG)


def inputs_of_config(batch: DepthBatch, config: PlanarSlicesConfig) -> PlanarSlicesInputs:
    """Inputs for the kernel run on a config alone: no validation, no support frame, the
    config's own sizes (:meth:`Sizes.of_config`) and the camera's pose taken as given."""
    depth = jnp.asarray(batch.depth, jnp.float32)
    batch_shape = tuple(depth.shape[:-2])
    sizes = jax.tree.map(lambda x: jnp.broadcast_to(x, batch_shape), Sizes.of_config(config))
    return PlanarSlicesInputs(depth=depth, camera=_camera(batch.camera, batch_shape),
                              sizes=sizes)


# ----------------------------------------------------------------------------- one example


def _search_view(params: PlanarSlicesParams, inputs: PlanarSlicesInputs, key, rotation,
                 config: PlanarSlicesConfig):
    """Stages 1-4 in one view: planar grasps ``[A, n]``, scored pairs (view frame), pose."""
    depth, camera, sizes = inputs.depth, inputs.camera, inputs.sizes
    if config.view == "top":
        dense, points, normals, contact, measured, frame = top_view(
            depth, camera, sizes.grid_resolution, config=config, rotation=rotation)
        up = jnp.array([0.0, 0.0, -1.0])  # "vertical": along the view axis (world down at tilt 0)
    else:
        dense, points, normals, contact, measured, _ = camera_view(depth, camera, config=config)
        frame = camera.world_from_camera
        up = frame[2, :3]  # world z in the view frame (rows of the world-from-view rotation)
    canvas = rotate_maps(dense, points, normals, contact, measured, config=config)
    best, best_k = planar_search(params, canvas, config=config, sizes=sizes)
    planar = top_planar(params, canvas, best, best_k, config=config, sizes=sizes)
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), planar)
    mu, eta, ok = sample_pairs(key, flat, config=config, sizes=sizes)
    pairs = score_pairs(params, canvas, flat, mu, eta, ok, config=config, sizes=sizes, up=up)
    return planar, {**pairs, "sampled": ok}, frame


def _pairs_one(params: PlanarSlicesParams, inputs: PlanarSlicesInputs, key,
               config: PlanarSlicesConfig):
    """Stages 1-4 of one scene: planar grasps ``[A, n]``, scored pairs, world-from-view pose.

    With tilted views (``config.view_azimuths``, top view only) every view is searched
    (``jax.vmap`` over the views' rotations, one key each) and the pairs of all views are
    returned in the world frame, flattened view-major (``[V S]``; planar grasps ``[V, A, n]``),
    with the identity as their pose.
    """
    if config.view != "top" or not config.view_azimuths:
        return _search_view(params, inputs, key, None, config)
    rotations = jnp.asarray(np.stack(
        [views.view_rotation(0.0, 0.0)]
        + [views.view_rotation(config.view_tilt, a) for a in config.view_azimuths]), jnp.float32)
    keys = jax.random.split(key, rotations.shape[0])
    planar, pairs, frames = jax.vmap(
        lambda k, r: _search_view(params, inputs, k, r, config))(keys, rotations)
    rot = frames[:, :3, :3]
    pairs["position"] = (jnp.einsum("vij,vsj->vsi", rot, pairs["position"])
                         + frames[:, None, :3, 3])
    pairs["rotation"] = jnp.einsum("vij,vsjk->vsik", rot, pairs["rotation"])
    pairs = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), pairs)
    return planar, pairs, jnp.eye(4, dtype=jnp.float32)


def _finish_one(planar: PlanarGrasp, pairs, depth, camera, frame, config: PlanarSlicesConfig
                ) -> PlanResult:
    """NMS, world frame and status of one scene's scored pairs."""
    index, keep = nms(pairs["score"], pairs["valid"], pairs["position"], pairs["rotation"],
                       config=config)
    pose = frame  # world from the searched view (the camera, or the virtual top view)
    rot_cam = pairs["rotation"][index]
    rot_world = jnp.einsum("ij,kjl->kil", pose[:3, :3], rot_cam)
    pos_world = jnp.einsum("ij,kj->ki", pose[:3, :3], pairs["position"][index]) + pose[None, :3, 3]
    bad, bad_reason = depth_status(depth, camera)
    keep = keep & ~bad
    quat = matrix_to_quat(rot_world)
    identity = jnp.zeros_like(quat).at[:, 0].set(1.0)
    grasps = Grasps(
        position=jnp.where(keep[:, None], pos_world, 0.0),
        quaternion=jnp.where(keep[:, None], quat, identity),
        width=jnp.where(keep, pairs["width"][index], 0.0),
        score=jnp.where(keep, pairs["score"][index], -jnp.inf),
        valid=keep,
    ).sanitized()
    count = lambda x: jnp.sum(x).astype(jnp.int32)
    info = {
        "num_planar": jnp.sum(planar.feasible.reshape(-1, *planar.feasible.shape[-2:]),
                              (0, 2)).astype(jnp.int32),  # [A], summed over the views
        "num_pairs": count(pairs["valid"]),
        # stage counts (module docstring): planar grasps (J_g, feasible), pairs sampled
        # (a compatible partner found), pairs valid (J_G), grasps kept after NMS
        "num_planar_candidates": count(planar.feasible),
        "num_pairs_sampled": count(pairs["sampled"]),
        "num_pairs_valid": count(pairs["valid"]),
        "num_valid": count(grasps.valid),
    }
    status, reason = plan_status(bad, bad_reason, info["num_planar_candidates"],
                                 jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


def plan_one(params: PlanarSlicesParams, inputs: PlanarSlicesInputs, key, *,
             config: PlanarSlicesConfig) -> PlanResult:
    """Plans parallel-jaw grasps on ONE scene (Klingbeil et al. 2011): pure, never raises.

    Args:
      params: :class:`PlanarSlicesParams` (theta, discount scale).
      inputs: :class:`PlanarSlicesInputs` of one scene (batch shape ``()``).
      key: PRNG key.
      config: :class:`PlanarSlicesConfig` (static).
    Returns:
      :class:`PlanResult` with grasps ``[K]`` (K = ``config.num_grasps``, best first; world
      frame with the caller's pose, else camera frame), status and reason (BAD_INPUT with
      the :func:`~jaxgrasp.perception.validate.depth_status` reason or NO_SUPPORT_PLANE;
      NO_GRASP_FOUND with NO_CANDIDATES when no planar grasp is feasible, else
      ALL_REJECTED), and info: ``num_planar`` ``[A]`` (feasible planar grasps per angle),
      ``num_pairs`` and the stage counts ``num_planar_candidates``, ``num_pairs_sampled``,
      ``num_pairs_valid``, ``num_valid``; without a pose also the support-frame entries of
      :func:`~jaxgrasp.perception.frames.result_in_camera_frame`.
    """
    planar, pairs, frame = _pairs_one(params, inputs, key, config)
    result = _finish_one(planar, pairs, inputs.depth, inputs.camera, frame, config)
    if inputs.support is not None:
        result = result_in_camera_frame(result, inputs.support)
    return result


def surrogate_one(params: PlanarSlicesParams, inputs: PlanarSlicesInputs, key, *,
                  config: PlanarSlicesConfig) -> Float[Array, ""]:
    """A smooth surrogate of one scene's final score, for ``jax.grad`` w.r.t. ``params``.

    The softmax-weighted mean of J_G over the valid sampled pairs (temperature
    ``config.surrogate_temperature``) instead of the top-k; 0 without a valid pair. The
    sampling and the discrete selections are held fixed (no gradient), so the gradient
    flows through J_g and the discounts (the same stages as :func:`plan_one`).
    """
    _, pairs, _ = _pairs_one(params, inputs, key, config)
    valid = pairs["valid"]
    raw = jnp.where(valid, pairs["raw_score"], 0.0)
    logits = jnp.where(valid, raw / config.surrogate_temperature, -jnp.inf)
    any_valid = jnp.any(valid)
    logits = jnp.where(any_valid, logits, 0.0)
    weight = jax.nn.softmax(logits)
    return jnp.where(any_valid, jnp.sum(weight * raw), 0.0)


# ----------------------------------------------------------------------------- the value


@functools.cache
def _yaml_params() -> PlanarSlicesParams:
    """The paper's params from the YAML (read once per process)."""
    return load_config()[1]


@functools.cache
def make_planar_slices(config: PlanarSlicesConfig | None = None) -> protocol.Planner:
    """The seed 002 planner as a :class:`~jaxgrasp.planners.protocol.Planner` value.

    Cached on the (hashable) config: the same config gives the same value, so
    :func:`~jaxgrasp.planners.protocol.batched` compiles once per input shape.
    ``prepare(batch, *, gripper)`` is :func:`prepare_inputs`, ``plan`` is :func:`plan_one`,
    ``init_params()`` the YAML's :class:`PlanarSlicesParams`.
    """
    config = default_config() if config is None else config
    if not isinstance(config, PlanarSlicesConfig):
        raise TypeError(f"config must be a PlanarSlicesConfig, got {type(config).__name__}")
    return protocol.Planner(
        name="planar_slices", init_params=_yaml_params,
        prepare=functools.partial(prepare_inputs, config=config),
        plan=functools.partial(plan_one, config=config), config=config)


@functools.cache
def _surrogate(config: PlanarSlicesConfig) -> protocol.Planner:
    """:func:`surrogate_one` as a planner value, so that it batches through ``batched``."""
    planner = make_planar_slices(config)
    return planner._replace(name="planar_slices.surrogate",
                            plan=functools.partial(surrogate_one, config=config))


def _as_inputs(data: DepthBatch | PlanarSlicesInputs, config: PlanarSlicesConfig):
    return data if isinstance(data, PlanarSlicesInputs) else inputs_of_config(data, config)


def plan(params: PlanarSlicesParams, inputs: DepthBatch | PlanarSlicesInputs, *,
         config: PlanarSlicesConfig, key) -> PlanResult:
    """:func:`plan_one` batched over the leading axes (``batched(make_planar_slices(config))``).

    A :class:`DepthBatch` is taken as it is (no validation, its pose as the world, the
    config's own sizes: :func:`inputs_of_config`), which is what the kernel tests use;
    prepared inputs (:func:`prepare_inputs`) go straight in. Results have the batch shape.
    """
    run = protocol.batched(make_planar_slices(config))
    return run(params, _as_inputs(inputs, config), key)


def surrogate_score(params: PlanarSlicesParams, batch: DepthBatch | PlanarSlicesInputs, *,
                    config: PlanarSlicesConfig, key) -> Float[Array, ""]:
    """Mean of :func:`surrogate_one` over the batch (differentiable w.r.t. ``params``)."""
    run = protocol.batched(_surrogate(config))
    return jnp.mean(run(params, _as_inputs(batch, config), key))


_SIZE_OPTIONS = ("band", "grid_resolution", "max_spread", "min_spread", "max_grasp_depth",
                 "pad_width", "pad_standoff", "finger_reach")


def plan_from_depth(batch: DepthBatch, *, gripper: GripperSpec, key, num_grasps: int = 16,
                    **options: Any) -> PlanResult:
    """Plans on a depth batch through the protocol path, with optional overrides.

    ``entry.make(default_config(num_grasps))``, ``prepare`` and ``batched`` as
    :func:`jaxgrasp.planners.protocol.plan_from_depth`; ``options`` may name any
    PlanarSlicesConfig field (a new static config), ``theta`` / ``discount_scale`` (params),
    and the sizes ``band``, ``grid_resolution``, ``max_spread``, ``min_spread``,
    ``max_grasp_depth``, ``pad_width``, ``pad_standoff``, ``finger_reach``, which then
    replace what ``prepare`` chose (``band`` also sets the static bucket).

    Returns:
      :class:`PlanResult` with grasps ``[*b, K]``: in the world frame with a camera pose
      (``batch.camera.pose_known``), else in the camera frame, planned in a frame built on
      the support plane (status BAD_INPUT with reason NO_SUPPORT_PLANE where none is found).
      A scene without any reading gives BAD_INPUT with ``Reason.EMPTY_DEPTH``.
    Raises:
      TypeError / ValueError naming the bad argument (:func:`prepare_inputs`), and
      ``num_grasps`` outside [1, ``MAX_NUM_GRASPS``].
    """
    num_grasps = check_num_grasps(num_grasps)
    if key is None:
        raise TypeError("key must be a jax PRNG key, got None")
    unknown = sorted(set(options) - _CONFIG_FIELDS - _PARAM_FIELDS)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown planar_slices option; known: "
                         f"{sorted(_CONFIG_FIELDS | _PARAM_FIELDS)}")
    config = default_config(num_grasps)
    static = {k: v for k, v in options.items() if k in _CONFIG_FIELDS
              and k not in _SIZE_OPTIONS or k == "band"}
    if "nms_pool" in static and "num_samples" not in static:
        static["num_samples"] = max(config.num_samples, static["nms_pool"])
    if static:
        config = config.replace(**static)
    planner = make_planar_slices(config)
    inputs = planner.prepare(batch, gripper=gripper)
    sizes = {k: options[k] for k in _SIZE_OPTIONS if k in options}
    if sizes:
        shape = inputs.batch_shape
        inputs = inputs.replace(sizes=inputs.sizes.replace(**{
            k: (jnp.full(shape, v, jnp.int32) if k == "band" else _f32(v, shape))
            for k, v in sizes.items()}))
    params = planner.init_params()
    chosen = {k: options[k] for k in _PARAM_FIELDS if k in options}
    if chosen:
        params = PlanarSlicesParams.create(**{
            "theta": tuple(np.asarray(params.theta)),
            "discount_scale": float(params.discount_scale), **chosen})
    return protocol.batched(planner)(params, inputs, key)
