"""One rule for bad depth, shared by every depth planner and by ``jaxgrasp.io``.

The rule (the same for every planner, the dispatcher and the io boundary):

- Malformed data raises. At the un-jitted public boundary (each planner's
  ``plan_from_depth``, :func:`jaxgrasp.planners.plan_from_depth`, ``io.make_depth_batch``
  and ``io.read_depth``), :func:`check_depth` raises one ``ValueError`` whose text names the
  argument (``batch.depth``, ``depth``, ``batch.camera``) for: any +-inf reading
  (``Reason.NON_FINITE_DEPTH``), any negative reading (``NEGATIVE_DEPTH``), depth that is
  not metres (``DEPTH_NOT_METRES``: the median valid reading of a scene is above
  :data:`MAX_MEDIAN_DEPTH` = 20 m, which is what millimetres or centimetres stored as float
  look like) and a camera that cannot deproject (``BAD_CAMERA``: fx, fy not finite and > 0,
  cx, cy not finite, or ``world_from_camera`` not a finite rigid pose).
- A well-formed scene with nothing to see is an answer, not an error: a depth map with no
  reading at all (all 0 and/or NaN: ``EMPTY_DEPTH``) returns ``Status.BAD_INPUT`` with
  ``Reason.EMPTY_DEPTH`` from every planner, and no valid grasp.
- Inside ``jit`` nothing raises: :func:`depth_status` gives every scene its ``(bad,
  reason)`` for all the cases above, so a jitted planner called directly answers
  ``BAD_INPUT`` with the same reason code that the boundary would have raised for.

Precedence when a scene has several faults: BAD_CAMERA, NON_FINITE_DEPTH, NEGATIVE_DEPTH,
EMPTY_DEPTH, DEPTH_NOT_METRES. The rule is written once, in :func:`_scene_reasons`, for
NumPy (host) and ``jax.numpy`` (traced) alike.

Why 20 m: tabletop and bin-picking cameras see their scene from 0.2 to 2 m, and consumer
depth sensors stop returning near 10 m (Kinect v2 4.5 m, RealSense D435 about 10 m); a
tabletop 0.7 m away stored in millimetres reads 700, in centimetres 70. A median is used
(not the maximum) so that a few far outliers (a window, a wall) do not reject a scene; it is
computed as "more than half of the valid readings are above 20 m", which is O(H W) and
jittable.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Int

from jaxgrasp.types import Camera, DepthBatch, Reason, Status

__all__ = [
    "MAX_MEDIAN_DEPTH",
    "RAISED_REASONS",
    "check_camera",
    "check_depth",
    "check_depth_batch",
    "depth_status",
    "plan_status",
    "valid_percentile",
]

MAX_MEDIAN_DEPTH = 20.0  # metres: a scene whose median valid reading is above is not metres
RIGID_TOLERANCE = 1e-3  # max |R^T R - I| and |last row - (0, 0, 0, 1)| of a rigid pose

# Reasons that the public boundary raises for; EMPTY_DEPTH is returned as a status.
RAISED_REASONS = (Reason.BAD_CAMERA, Reason.NON_FINITE_DEPTH, Reason.NEGATIVE_DEPTH,
                  Reason.DEPTH_NOT_METRES)


def _camera_ok(xp, fx, fy, cx, cy, pose):
    """True where a camera can deproject: finite intrinsics, fx, fy > 0, a finite rigid pose."""
    finite = (xp.isfinite(fx) & xp.isfinite(fy) & xp.isfinite(cx) & xp.isfinite(cy)
              & xp.all(xp.isfinite(pose), axis=(-2, -1)))
    safe = xp.where(xp.isfinite(pose), pose, 0.0)
    rot = safe[..., :3, :3]
    gram = xp.einsum("...ji,...jk->...ik", rot, rot)
    eye = xp.broadcast_to(xp.eye(3, dtype=gram.dtype), gram.shape)
    ortho = xp.max(xp.abs(gram - eye), axis=(-2, -1)) <= RIGID_TOLERANCE
    last = xp.broadcast_to(xp.asarray([0.0, 0.0, 0.0, 1.0], safe.dtype), safe[..., 3, :].shape)
    bottom = xp.max(xp.abs(safe[..., 3, :] - last), axis=-1) <= RIGID_TOLERANCE
    proper = xp.linalg.det(rot) > 0
    return finite & (fx > 0) & (fy > 0) & ortho & bottom & proper


def _scene_reasons(xp, depth, camera_ok):
    """Reason code per scene ``[*b]`` (``xp`` is numpy or jax.numpy): the rule, written once."""
    inf = xp.any(xp.isinf(depth), axis=(-2, -1))
    negative = xp.any(depth < 0, axis=(-2, -1))  # NaN < 0 is False
    valid = xp.isfinite(depth) & (depth > 0)
    num_valid = xp.sum(valid, axis=(-2, -1))
    num_far = xp.sum(valid & (depth > MAX_MEDIAN_DEPTH), axis=(-2, -1))
    not_metres = 2 * num_far > num_valid
    reason = xp.where(not_metres, int(Reason.DEPTH_NOT_METRES), int(Reason.NONE))
    reason = xp.where(num_valid == 0, int(Reason.EMPTY_DEPTH), reason)
    reason = xp.where(negative, int(Reason.NEGATIVE_DEPTH), reason)
    reason = xp.where(inf, int(Reason.NON_FINITE_DEPTH), reason)
    reason = xp.where(camera_ok, reason, int(Reason.BAD_CAMERA))
    return reason.astype(xp.int32)


@jax.jit
def _device_reasons(depth: jax.Array) -> jax.Array:
    """:func:`_scene_reasons` of a device-resident depth batch (camera checked elsewhere)."""
    return _scene_reasons(jnp, depth, jnp.ones(depth.shape[:-2], bool))


def _reasons(depth: Any) -> np.ndarray:
    """Reason per scene ``[*b]`` int32 NumPy: on the device for a ``jax.Array`` (one jitted
    pass; only the codes come back to the host), else in NumPy."""
    if isinstance(depth, jax.Array):
        return np.asarray(_device_reasons(depth))
    return _scene_reasons(np, np.asarray(depth), np.ones(np.shape(depth)[:-2], bool))


@functools.partial(jax.jit, static_argnames=("q", "stride"))
def _device_percentile(depth: jax.Array, q: float, stride: int) -> tuple[jax.Array, jax.Array]:
    """Per scene: the ``q``-th percentile of the valid readings of the strided subsample, and
    whether that subsample holds any."""
    sample = depth[..., ::stride, ::stride]
    valid = jnp.isfinite(sample) & (sample > 0)
    values = jnp.where(valid, sample, jnp.nan).reshape(*sample.shape[:-2], -1)
    return jnp.nanpercentile(values, q, axis=-1), jnp.any(valid, axis=(-2, -1))


def valid_percentile(depth: Any, q: float, *, stride: int = 4) -> np.ndarray:
    """The ``q``-th percentile (linear interpolation, NumPy's default) of each scene's valid
    readings (finite and > 0), ``[*b]`` float64 NumPy; 1 m for a scene with no reading.

    Taken on the subsample of every ``stride``-th pixel both ways; on all pixels for a scene
    whose subsample holds no reading. A ``jax.Array`` depth is reduced on its device by one
    jitted call and only ``[*b]`` values come back (a device batch is never copied to the
    host); NumPy depth is reduced in NumPy.
    """
    shape = np.shape(depth)
    if isinstance(depth, jax.Array):
        value, found = (np.asarray(a, np.float64) for a in _device_percentile(depth, q, stride))
        out = value.reshape(-1)
        missing = np.flatnonzero(~found.astype(bool).reshape(-1))  # rare: use all pixels
        if missing.size:  # one copy to the host, only when a scene needs it
            flat = np.asarray(depth).reshape(-1, *shape[-2:])
            for n in missing:
                out[n] = valid_percentile(flat[n], q, stride=1)
        return out.reshape(shape[:-2])
    depth = np.asarray(depth)
    flat = depth.reshape(-1, *shape[-2:])
    out = np.ones(flat.shape[0])
    for n, scene in enumerate(flat):
        for sample in (scene[::stride, ::stride], scene):
            values = sample[np.isfinite(sample) & (sample > 0)]
            if values.size:
                out[n] = np.percentile(values, q)
                break
    return out.reshape(shape[:-2])


def _camera_fields(xp, camera: Camera, batch_shape):
    """fx, fy, cx, cy ``[*b]`` and the pose ``[*b, 4, 4]``, broadcast to ``batch_shape``."""
    dtype = xp.float32 if xp is jnp else np.float64
    fields = [xp.broadcast_to(xp.asarray(getattr(camera, k), dtype), batch_shape)
              for k in ("fx", "fy", "cx", "cy")]
    pose = xp.broadcast_to(xp.asarray(camera.world_from_camera, dtype), (*batch_shape, 4, 4))
    return (*fields, pose)


def depth_status(depth: Any, camera: Camera | None
                 ) -> tuple[Bool[Array, "*b"], Int[Array, "*b"]]:
    """Traced check of depth maps (and their camera): ``(bad, reason)`` per scene.

    Pure and jittable; never raises. Every depth planner calls it inside ``jit`` so that the
    same bad input gives the same :class:`~jaxgrasp.types.Reason` from all of them.

    Args:
      depth: ``[*b, H, W]`` float depth (0 or NaN = no reading).
      camera: :class:`Camera` with batch shape broadcastable to ``*b``, or None to skip the
        BAD_CAMERA check.
    Returns:
      ``bad`` ``[*b]`` bool and ``reason`` ``[*b]`` int32 (``Reason.NONE`` where not bad).
    """
    depth = jnp.asarray(depth)
    batch_shape = depth.shape[:-2]
    if camera is None:
        ok = jnp.ones(batch_shape, bool)
    else:
        ok = _camera_ok(jnp, *_camera_fields(jnp, camera, batch_shape))
    reason = _scene_reasons(jnp, depth, ok)
    return reason != Reason.NONE, reason


def plan_status(bad: Any, bad_reason: Any, num_candidates: Any, any_valid: Any
                ) -> tuple[Int[Array, "*b"], Int[Array, "*b"]]:
    """``(status, reason)`` of a planner's answer, the same derivation for every planner.

    BAD_INPUT with ``bad_reason`` where ``bad``; else OK with NONE where a grasp is valid;
    else NO_GRASP_FOUND with NO_CANDIDATES where the first stage produced nothing
    (``num_candidates == 0``) and ALL_REJECTED otherwise. All arguments broadcast to ``*b``.
    """
    status = jnp.where(bad, Status.BAD_INPUT,
                       jnp.where(any_valid, Status.OK, Status.NO_GRASP_FOUND))
    reason = jnp.where(bad, bad_reason,
                       jnp.where(any_valid, Reason.NONE,
                                 jnp.where(num_candidates > 0, Reason.ALL_REJECTED,
                                           Reason.NO_CANDIDATES)))
    return status.astype(jnp.int32), reason.astype(jnp.int32)


def _where(index: tuple[int, ...]) -> str:
    """`` (scene (i, j))`` for a batched input, empty for one scene."""
    return f" (scene {index})" if index else ""


def check_camera(camera: Camera, *, batch_shape: tuple[int, ...] = (),
                 name: str = "batch.camera") -> None:
    """Un-jitted camera check: raises ``ValueError`` naming ``name`` (the BAD_CAMERA rule)."""
    fields = _camera_fields(np, camera, tuple(batch_shape))
    ok = np.asarray(_camera_ok(np, *fields))
    if not ok.all():
        index = tuple(int(i) for i in np.argwhere(~ok)[0])
        raise ValueError(f"{name}: fx and fy must be finite and > 0, cx and cy finite, and "
                         f"world_from_camera a finite rigid pose{_where(index)}")


def check_depth(depth: Any, *, name: str = "batch.depth") -> np.ndarray:
    """Un-jitted check of depth values: the public boundary's half of the rule.

    Args:
      depth: ``[*b, H, W]`` float depth in metres (0 or NaN = no reading).
      name: how the message names the argument (``"batch.depth"``, ``"depth"``, a file).
    Returns:
      The reason per scene, ``[*b]`` int32 NumPy: NONE or EMPTY_DEPTH (the only reason that
      does not raise; the planners answer it with ``Status.BAD_INPUT``). A ``jax.Array``
      depth is checked on its device (one jitted pass; a device batch is not copied to the
      host, only the offending scene when one raises).
    Raises:
      ValueError: naming ``name``, for +-inf, negative and not-metres depth (first bad scene
        in raster order; one message per reason, the same from every entry point).
    """
    if not isinstance(depth, jax.Array):
        depth = np.asarray(depth)
    batch_shape = depth.shape[:-2]
    reason = _reasons(depth)
    raised = np.isin(reason, [int(r) for r in RAISED_REASONS])
    if raised.any():
        index = tuple(int(i) for i in np.argwhere(raised)[0]) if batch_shape else ()
        scene = np.asarray(depth[index])  # only the bad scene comes to the host
        where = _where(index)
        code = Reason(int(reason[index]))
        if code == Reason.NON_FINITE_DEPTH:
            raise ValueError(f"{name}: {int(np.isinf(scene).sum())} infinite depth values"
                             f"{where}; use 0 or NaN for 'no reading'")
        if code == Reason.NEGATIVE_DEPTH:
            raise ValueError(f"{name}: {int((scene < 0).sum())} negative depth values{where} "
                             f"(min {float(np.nanmin(scene)):.4g}); depth is metres along the "
                             "optical axis, >= 0")
        valid = np.isfinite(scene) & (scene > 0)
        raise ValueError(f"{name}: median reading {float(np.median(scene[valid])):.4g} is above "
                         f"{MAX_MEDIAN_DEPTH:g} m{where}; depth must be metres (millimetres "
                         "stored as float? divide by 1000)")
    return reason


def check_depth_batch(batch: DepthBatch, *, name: str = "batch") -> np.ndarray:
    """:func:`check_camera` and :func:`check_depth` of a :class:`DepthBatch` (un-jitted).

    Returns:
      The reason per scene ``[*b]`` (NONE or EMPTY_DEPTH), as :func:`check_depth`.
    Raises:
      ValueError naming ``{name}.camera`` or ``{name}.depth`` (camera first).
    """
    depth = batch.depth
    check_camera(batch.camera, batch_shape=np.shape(depth)[:-2], name=f"{name}.camera")
    return check_depth(depth, name=f"{name}.depth")
