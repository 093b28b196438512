"""Depth and segmentation of a chunk of scenes through MuJoCo's OpenGL renderer (EGL).

Impure, host side: the CPU stand-in for ``mjx.ray`` in batch runs (about 30x faster on CPU).
``mujoco.Renderer`` costs about 0.15 s to build per model (its ``MjrContext`` uploads the
model's meshes and makes its buffers) against about 0.01-0.04 s per 640 x 480 frame, so a
chunk is drawn from ONE model that holds the objects of all its scenes: for scene i the
objects of the other scenes are moved 1 km below the table (beyond the far clipping plane),
the kinematics recomputed and the frame drawn. One OpenGL context per thread is kept.

Depth is along the optical axis in metres (the GL depth buffer undone as
``mujoco.Renderer`` does, 0 where nothing is hit), the same quantity as
:func:`jaxgrasp.scene.render.render_depth_mujoco`. Segmentation is one segmented draw of
the same frame (``mjRND_SEGMENT``): -1 nothing, 0 the table, j + 1 object j of the scene,
as :func:`jaxgrasp.scene.render.render_depth` labels it.
"""

from __future__ import annotations

import atexit
import os
import threading
from collections.abc import Sequence

import mujoco
import numpy as np

from jaxgrasp.scene.build import build_model
from jaxgrasp.scene.spec import SceneSpec

__all__ = ["render_chunk_egl"]

_FAR_AWAY = np.array([0.0, 0.0, -1000.0])
_local = threading.local()
_contexts: list = []  # every context made, freed at exit (before EGL itself is torn down)


def _free_contexts() -> None:
    while _contexts:
        try:
            _contexts.pop().free()
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            pass


def _gl_context(width: int, height: int):
    """This thread's OpenGL context (made once, at least ``width`` x ``height``)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    ctx = getattr(_local, "gl", None)
    if ctx is None or _local.size[0] < width or _local.size[1] < height:
        size = (max(width, 640), max(height, 480))
        ctx = mujoco.GLContext(*size)
        if not _contexts:  # registered after mujoco.egl's eglTerminate, so it runs before it
            atexit.register(_free_contexts)
        _contexts.append(ctx)
        _local.gl, _local.size = ctx, size
    ctx.make_current()
    return ctx


def _check(scenes: Sequence[SceneSpec]) -> SceneSpec:
    if not scenes or not all(isinstance(s, SceneSpec) for s in scenes):
        raise TypeError("scenes must be a non-empty sequence of SceneSpec")
    first = scenes[0]
    for i, s in enumerate(scenes):
        if (s.camera, s.table_height, s.table_half_size) != (first.camera, first.table_height,
                                                             first.table_half_size):
            raise ValueError(f"scenes[{i}]: camera or table differ from scenes[0]'s")
        if not s.objects:
            raise ValueError(f"scenes[{i}]: holds no object")
    return first


def _metric_depth(buffer: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """The GL depth buffer (reversed Z) as metres along the optical axis; 0 = nothing."""
    extent = model.stat.extent
    znear = np.float32(model.vis.map.znear * extent)
    zfar = np.float32(model.vis.map.zfar * extent)
    c_coef = -(zfar + znear) / (zfar - znear)
    d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
    c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
    d_coef = np.float32(-0.5) * d_coef
    depth = (d_coef / (buffer.astype(np.float64) + c_coef)).astype(np.float32)
    depth[~(depth < 0.999 * zfar)] = 0.0
    return depth


def render_chunk_egl(scenes: Sequence[SceneSpec]) -> tuple[np.ndarray, np.ndarray]:
    """Depth and segmentation of scenes that share a camera and a table.

    Args:
      scenes: S scenes whose ``camera``, ``table_height`` and ``table_half_size`` are equal
        (a chunk of one scene group); their objects may differ in every way.

    Returns:
      ``(depth [S, H, W] float32 metres, 0 = no hit; segmentation [S, H, W] int32)``.
    """
    first = _check(scenes)
    offsets = np.cumsum([0] + [len(s.objects) for s in scenes])
    combined = SceneSpec(tuple(p for s in scenes for p in s.objects),
                         table_height=first.table_height,
                         table_half_size=first.table_half_size, camera=first.camera)
    model = build_model(combined)
    h, w = first.camera.height, first.camera.width
    _gl_context(w, h)
    context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
    try:
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, context)
        context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed Z, as Renderer
        data = mujoco.MjData(model)
        scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 10))
        option = mujoco.MjvOption()
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "depth_camera")
        rect = mujoco.MjrRect(0, 0, w, h)
        body_of_geom = np.asarray(model.geom_bodyid)
        depth_out = np.zeros((len(scenes), h, w), np.float32)
        seg_out = np.full((len(scenes), h, w), -1, np.int32)
        rgb = np.empty((h, w, 3), np.uint8)
        buffer = np.empty((h, w), np.float32)
        qpos_home = np.asarray(model.qpos0).copy()
        for i in range(len(scenes)):
            qpos = qpos_home.copy()
            for k in range(offsets[-1]):
                if not offsets[i] <= k < offsets[i + 1]:
                    qpos[7 * k:7 * k + 3] = _FAR_AWAY
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            mujoco.mjv_updateScene(model, data, option, None, camera,
                                   mujoco.mjtCatBit.mjCAT_ALL.value, scene)
            scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
            mujoco.mjr_render(rect, scene, context)
            mujoco.mjr_readPixels(rgb, buffer, rect, context)
            depth_out[i] = np.flipud(_metric_depth(buffer, model))
            segid = (rgb[..., 0].astype(np.int64) + rgb[..., 1].astype(np.int64) * 256
                     + rgb[..., 2].astype(np.int64) * 65536)
            # segid s > 0 is the scene geom s - 1; map to its model geom, then to the label
            label = np.full(scene.ngeom + 1, -1, np.int32)
            for s in range(scene.ngeom):
                g = scene.geoms[s]
                if g.segid < 0 or g.objtype != mujoco.mjtObj.mjOBJ_GEOM:
                    continue
                body = int(body_of_geom[g.objid])
                label[g.segid + 1] = 0 if body == 0 else body - offsets[i]
            seg = label[np.clip(segid, 0, scene.ngeom)]
            seg[depth_out[i][::-1] == 0] = -1
            seg_out[i] = np.flipud(seg)
        return depth_out, seg_out
    finally:
        context.free()
