"""Depth and segmentation rendering with ``mjx.ray``, jitted and vmapped.

One pixel is one ``mjx.ray`` call: the ray leaves the camera centre along
``R @ ((u - cx) / fx, (v - cy) / fy, 1)``, a direction whose component along the optical axis
is 1, so the ray parameter of the first hit *is* the depth along the optical axis (OpenCV
axes, metres). Rays are vmapped in chunks of pixels (``lax.map`` with ``batch_size``, which
bounds the memory of the per-geom intermediate arrays) and the whole image is vmapped over
scenes of one topology (a batched ``mjx.Data``: same model, different ``qpos``).

``mjx.ray`` (mujoco-mjx 3.17) intersects planes, spheres, capsules, ellipsoids, boxes and
meshes, not cylinders; cylinder geoms (which ``jaxgrasp.scene.objects`` never makes, but a
hand-built scene may hold) are intersected here with :func:`ray_cylinder` and merged, so the
depth is complete for every geom kind of ``jaxgrasp.scene.spec``. ``mjx.ray`` tests a mesh
triangle by triangle; by default (``mesh_method="planes"``) mesh geoms are hidden from it and
intersected here as convex polytopes, one half-space per hull facet (:func:`ray_convex`):
a 16-sided prism is 18 planes instead of 60 triangles, and a cluttered 160 x 120 scene with
three prisms rendered 9x faster on CPU (0.038 s against 0.337 s per frame). Meshes are thus
drawn as their convex hulls, which is also how MuJoCo collides them. A geom is only hit when its
material is opaque (``mjx.ray`` skips alpha 0): ``geom_mask`` hides geoms that way.

Segmentation: -1 no hit, 0 a geom of the world body (the table), otherwise the body id of the
geom, which for models of ``jaxgrasp.scene.build`` is i + 1 for object i.

Compiled renderers are cached by ``jax.jit`` per (model topology, batch shape, H, W): the
static (NumPy) fields of an ``mjx.Model`` are part of its pytree structure, so scenes whose
objects differ only in poses share one compilation, while a scene with other meshes compiles
anew (about 2-3 s on 2 CPU cores at 160 x 120).
"""

from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jaxtyping import Array, Bool, Float

from jaxgrasp.runtime import import_mjx
from jaxgrasp.scene.build import build_model, camera_from_spec
from jaxgrasp.scene.noise import SensorNoise, apply_noise
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.types import Camera, DepthBatch

mjx = import_mjx()  # mujoco.mjx, without its "Failed to import warp" lines on stdout

__all__ = [
    "DEFAULT_PIXEL_CHUNK",
    "camera_rays",
    "ray_convex",
    "ray_cylinder",
    "render_depth",
    "render_depth_mujoco",
    "render_scene",
    "render_scenes",
    "scene_model",
    "segment_ids",
]

DEFAULT_PIXEL_CHUNK = {"cpu": 4096}
"""Rays per vmapped block (``lax.map`` batch size) by backend; 4096 was faster than 32768 on
CPU. Other backends (GPU) use 65536 rays per block."""


def _default_chunk() -> int:
    return DEFAULT_PIXEL_CHUNK.get(jax.default_backend(), 65536)


def camera_rays(camera: Camera) -> tuple[Float[Array, "*b 3"], Float[Array, "*b H W 3"]]:
    """World-frame ray origins and directions (unit optical-axis component) of every pixel.

    Args:
      camera: a :class:`Camera` with any batch shape ``*b``.

    Returns:
      ``(origin [*b, 3], directions [*b, H, W, 3])``; a point at ray parameter t is at depth t.
    """
    v, u = jnp.meshgrid(
        jnp.arange(camera.height, dtype=jnp.float32),
        jnp.arange(camera.width, dtype=jnp.float32),
        indexing="ij",
    )
    fx, fy = camera.fx[..., None, None], camera.fy[..., None, None]
    cx, cy = camera.cx[..., None, None], camera.cy[..., None, None]
    x = (u - cx) / fx
    y = (v - cy) / fy
    local = jnp.stack([x, y, jnp.ones_like(x)], -1)  # [*b, H, W, 3]
    rot = camera.world_from_camera[..., :3, :3]
    dirs = jnp.einsum("...ij,...hwj->...hwi", rot, local)
    return camera.world_from_camera[..., :3, 3], dirs


def ray_cylinder(size: Float[Array, "3"], pnt: Float[Array, "3"], vec: Float[Array, "3"]):
    """Ray parameter of the first hit of a cylinder (radius, half-length) in its frame; inf."""
    r, h = size[0], size[1]
    a = vec[0] * vec[0] + vec[1] * vec[1]
    b = vec[0] * pnt[0] + vec[1] * pnt[1]
    c = pnt[0] * pnt[0] + pnt[1] * pnt[1] - r * r
    det = b * b - a * c
    ok = (a > mujoco.mjMINVAL) & (det >= 0)
    safe_a = jnp.where(ok, a, 1.0)
    sq = jnp.sqrt(jnp.where(ok, det, 0.0))
    t_side = []
    for t in ((-b - sq) / safe_a, (-b + sq) / safe_a):
        inside = ok & (t >= 0) & (jnp.abs(pnt[2] + t * vec[2]) <= h)
        t_side.append(jnp.where(inside, t, jnp.inf))
    safe_vz = jnp.where(jnp.abs(vec[2]) > mujoco.mjMINVAL, vec[2], 1.0)
    t_cap = []
    for side in (-1.0, 1.0):
        t = (side * h - pnt[2]) / safe_vz
        q = pnt[:2] + t * vec[:2]
        inside = (jnp.abs(vec[2]) > mujoco.mjMINVAL) & (t >= 0) & (q @ q <= r * r)
        t_cap.append(jnp.where(inside, t, jnp.inf))
    return jnp.min(jnp.stack(t_side + t_cap))


def segment_ids(model: mujoco.MjModel | mjx.Model) -> np.ndarray:
    """Segmentation label of every geom: 0 for world-body geoms, else the geom's body id."""
    body = np.asarray(model.geom_bodyid)
    return np.where(body == 0, 0, body).astype(np.int32)


def ray_convex(
    normals: Float[Array, "F 3"], offsets: Float[Array, " F"], pnt: Float[Array, "3"],
    vec: Float[Array, "3"],
):
    """Ray parameter of the entry into the convex polytope {x: n.x + c <= 0}; inf if missed.

    Padding planes (n = 0, c = -1) are always satisfied and change nothing.
    """
    num = -(normals @ pnt + offsets)  # > 0: the origin is inside this half-space
    den = normals @ vec
    safe = jnp.where(jnp.abs(den) > 1e-12, den, 1.0)
    t = num / safe
    entering = den < -1e-12
    leaving = den > 1e-12
    t_in = jnp.max(jnp.where(entering, t, -jnp.inf))
    t_out = jnp.min(jnp.where(leaving, t, jnp.inf))
    parallel_out = jnp.any(~entering & ~leaving & (num < 0))
    hit = (t_in <= t_out) & (t_in >= 0) & ~parallel_out
    return jnp.where(hit, t_in, jnp.inf)


def _mesh_planes(m: mjx.Model, mesh_geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Facet planes (unique, padded to one count) of the convex hull of each mesh geom."""
    from scipy.spatial import ConvexHull

    vertadr = np.append(np.asarray(m.mesh_vertadr), np.asarray(m.mesh_vert).shape[0])
    planes = []
    for g in mesh_geoms:
        k = int(np.asarray(m.geom_dataid)[g])
        vert = np.asarray(m.mesh_vert)[vertadr[k]:vertadr[k + 1]]
        eq = np.unique(np.round(ConvexHull(vert).equations, 9), axis=0)
        planes.append(eq)
    count = max(len(p) for p in planes)
    normals = np.zeros((len(planes), count, 3), np.float32)
    offsets = -np.ones((len(planes), count), np.float32)
    for i, eq in enumerate(planes):
        normals[i, :len(eq)] = eq[:, :3]
        offsets[i, :len(eq)] = eq[:, 3]
    return normals, offsets


def _ray_image(m: mjx.Model, d: mjx.Data, origin, dirs, chunk: int, mesh_method: str):
    """Depth [P] (inf = no hit) and geom id [P] of rays ``dirs [P, 3]`` from ``origin``."""
    types = np.asarray(m.geom_type)
    cyl = np.nonzero(types == mujoco.mjtGeom.mjGEOM_CYLINDER)[0]
    mesh = np.nonzero(types == mujoco.mjtGeom.mjGEOM_MESH)[0] if mesh_method == "planes" else (
        np.zeros(0, int))
    visible = (m.geom_matid != -1) | (m.geom_rgba[:, 3] != 0)
    visible &= (m.geom_matid == -1) | (m.mat_rgba[m.geom_matid, 3] != 0)
    m_ray = m
    if mesh.size:
        # mjx.ray skips geom types it has no function for: hide the meshes from it (HFIELD)
        # and intersect them here as convex polytopes (their collision hulls).
        hidden = types.copy()
        hidden[mesh] = mujoco.mjtGeom.mjGEOM_HFIELD
        m_ray = m.replace(geom_type=hidden)
        normals, offsets = _mesh_planes(m, mesh)
        normals, offsets = jnp.asarray(normals), jnp.asarray(offsets)

    def one(vec):
        with jax.numpy_rank_promotion("allow"):  # mjx.ray broadcasts implicitly
            dist, gid = mjx.ray(m_ray, d, origin, vec)
        dist = jnp.where(gid >= 0, dist, jnp.inf)
        for ids, fn, args in ((cyl, ray_cylinder, lambda: (m.geom_size[cyl],)),
                              (mesh, ray_convex, lambda: (normals, offsets))):
            if not ids.size:
                continue
            xmat, xpos = d.geom_xmat[ids], d.geom_xpos[ids]
            pnts = jnp.einsum("gji,gj->gi", xmat, origin[None, :] - xpos)
            vecs = jnp.einsum("gji,j->gi", xmat, vec)
            t = jax.vmap(fn)(*args(), pnts, vecs)
            t = jnp.where(visible[ids], t, jnp.inf)
            k = jnp.argmin(t)
            closer = t[k] < dist
            dist = jnp.where(closer, t[k], dist)
            gid = jnp.where(closer, jnp.asarray(ids)[k], gid)
        return dist, gid

    return jax.lax.map(one, dirs, batch_size=min(chunk, dirs.shape[0]))


def _render_single(m, d, camera, geom_mask, seg_table, chunk, kinematics, mesh_method):
    """Depth [H, W] and segmentation [H, W] of one scene."""
    if geom_mask is not None:
        hide = ~geom_mask
        rgba = m.geom_rgba.at[:, 3].set(jnp.where(hide, 0.0, m.geom_rgba[:, 3]))
        m = m.replace(geom_rgba=rgba, geom_matid=jnp.where(hide, -1, m.geom_matid))
    if kinematics:
        with jax.numpy_rank_promotion("allow"):
            d = mjx.kinematics(m, d)
    origin, dirs = camera_rays(camera)
    h, w = camera.height, camera.width
    dist, gid = _ray_image(m, d, origin, dirs.reshape(h * w, 3), chunk, mesh_method)
    hit = jnp.isfinite(dist) & (gid >= 0)
    depth = jnp.where(hit, dist, 0.0).astype(jnp.float32).reshape(h, w)
    seg = jnp.where(hit, jnp.asarray(seg_table)[jnp.maximum(gid, 0)], -1)
    return depth, seg.astype(jnp.int32).reshape(h, w)


@functools.lru_cache(maxsize=64)
def _renderer(batch_shape: tuple[int, ...], camera_batched: bool, masked: bool, chunk: int,
              kinematics: bool, mesh_method: str, scene_block: int):
    """A jitted renderer for one calling pattern (jit itself caches per topology and H, W).

    Scenes are flattened to one axis and mapped in blocks of ``scene_block`` vmapped scenes.
    """
    size = int(np.prod(batch_shape))

    def run(m, d, camera, geom_mask, seg_table):
        fn = lambda dd, cam: _render_single(m, dd, cam, geom_mask if masked else None,
                                            seg_table, chunk, kinematics, mesh_method)
        if not batch_shape:
            return fn(d, camera)
        flat = lambda x: x.reshape((size,) + x.shape[len(batch_shape):])
        d = jax.tree.map(flat, d)
        if camera_batched:
            camera = jax.tree.map(flat, camera)
            out = jax.lax.map(lambda a: fn(*a), (d, camera), batch_size=scene_block)
        else:
            out = jax.lax.map(lambda dd: fn(dd, camera), d, batch_size=scene_block)
        return jax.tree.map(lambda x: x.reshape(batch_shape + x.shape[1:]), out)

    return jax.jit(run)


def render_depth(
    mjx_model: mjx.Model,
    mjx_data: mjx.Data,
    camera: Camera,
    *,
    geom_mask: Bool[Array, " ngeom"] | np.ndarray | None = None,
    segmentation: np.ndarray | None = None,
    kinematics: bool = True,
    pixel_chunk: int | None = None,
    mesh_method: str = "planes",
    scene_block: int | None = None,
) -> DepthBatch:
    """Renders depth and segmentation of a batch of scenes of one topology (jitted).

    Args:
      mjx_model: the MJX model (every geom needs a material, as ``build.py`` gives them).
      mjx_data: data with any leading batch axes ``*b`` (``qpos [*b, nq]``).
      camera: a :class:`Camera` with batch shape ``()`` (shared) or ``*b``.
      geom_mask: optional bool ``[ngeom]``; geoms with False are invisible.
      segmentation: optional int label per geom ``[ngeom]``; default :func:`segment_ids`.
      kinematics: run ``mjx.kinematics`` first (set False when ``geom_xpos``/``geom_xmat``
        of the data are already current, e.g. after ``mjx.step``).
      pixel_chunk: rays per vmapped block, over the scenes of a scene block (each image is
        cut into blocks of ``max(256, pixel_chunk // scene_block)`` pixels);
        None: :data:`DEFAULT_PIXEL_CHUNK` of the backend.
      mesh_method: ``"planes"`` (mesh geoms as the convex polytopes of their hull facets,
        :func:`ray_convex`: one plane test per facet, 3-4x fewer than ``mjx.ray``'s
        per-triangle tests) or ``"mjx"`` (``mjx.ray``'s own triangle intersection). Both
        agree on convex meshes, the only kind ``jaxgrasp.scene`` makes.
      scene_block: scenes vmapped together (``lax.map`` over blocks of them); None: 1 on
        CPU (vmapping scenes was slower there), the whole batch on other backends.

    Returns:
      ``DepthBatch`` with depth ``[*b, H, W]`` (metres along the optical axis, 0 = no hit),
      segmentation ``[*b, H, W]`` int32 (-1 none, 0 table, body id otherwise) and the camera
      broadcast to ``*b``.

    Raises:
      TypeError / ValueError: wrong argument types or shapes (named).
    """
    if not isinstance(mjx_model, mjx.Model):
        raise TypeError(f"mjx_model must be an mjx.Model, got {type(mjx_model).__name__}")
    if not isinstance(mjx_data, mjx.Data):
        raise TypeError(f"mjx_data must be an mjx.Data, got {type(mjx_data).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a jaxgrasp Camera, got {type(camera).__name__}")
    if pixel_chunk is None:
        pixel_chunk = _default_chunk()
    if int(pixel_chunk) <= 0:
        raise ValueError(f"pixel_chunk must be > 0, got {pixel_chunk}")
    if mesh_method not in ("planes", "mjx"):
        raise ValueError(f"mesh_method must be 'planes' or 'mjx', got {mesh_method!r}")
    batch = tuple(jnp.shape(mjx_data.qpos)[:-1])
    if camera.batch_shape not in ((), batch):
        raise ValueError(
            f"camera batch shape {camera.batch_shape} must be () or the data's {batch}"
        )
    ngeom = mjx_model.ngeom
    if geom_mask is not None:
        geom_mask = jnp.asarray(geom_mask)
        if geom_mask.shape != (ngeom,) or geom_mask.dtype != jnp.bool_:
            raise ValueError(f"geom_mask must be bool [{ngeom}], got {geom_mask.dtype}"
                             f"{list(geom_mask.shape)}")
    seg_table = segment_ids(mjx_model) if segmentation is None else np.asarray(segmentation)
    if seg_table.shape != (ngeom,):
        raise ValueError(f"segmentation must have shape ({ngeom},), got {seg_table.shape}")
    size = int(np.prod(batch)) if batch else 1
    if scene_block is None:  # CPU: one scene after the other; GPU: all scenes vmapped
        scene_block = 1 if jax.default_backend() == "cpu" else size
    scene_block = max(1, min(int(scene_block), size))
    # vmapping over scenes multiplies the block's working set: keep rays per block fixed
    chunk = max(256, int(pixel_chunk) // scene_block)
    run = _renderer(batch, camera.batch_shape != (), geom_mask is not None,
                    chunk, bool(kinematics), mesh_method, scene_block)
    depth, seg = run(mjx_model, mjx_data, camera, geom_mask, jnp.asarray(seg_table, jnp.int32))
    if camera.batch_shape != batch:
        camera = jax.tree.map(lambda x: jnp.broadcast_to(x, batch + jnp.shape(x)), camera)
    return DepthBatch(depth=depth, camera=camera, segmentation=seg)


_SCENE_CACHE: dict = {}


def scene_model(scene: SceneSpec) -> tuple[mujoco.MjModel, mjx.Model, mjx.Data]:
    """(MjModel, render-only mjx.Model, mjx.Data at the scene's poses), cached per scene.

    The MJX model has collisions switched off (``contype = conaffinity = 0``): rays do not
    need them, ``put_model`` is quicker, and scenes holding cylinders (no MJX box-cylinder
    pair) still render. Build the simulation model with ``jaxgrasp.scene.build`` instead.
    """
    if not isinstance(scene, SceneSpec):
        raise TypeError(f"scene must be a SceneSpec, got {type(scene).__name__}")
    if not scene.objects:
        raise ValueError("scene must hold at least one object (MJX needs a degree of freedom)")
    hit = _SCENE_CACHE.get(scene)
    if hit is None:
        model = build_model(scene)
        render_only = build_model(scene)
        render_only.geom_contype[:] = 0
        render_only.geom_conaffinity[:] = 0
        m = mjx.put_model(render_only)
        d = mjx.make_data(m).replace(qpos=jnp.asarray(model.qpos0, jnp.float32))
        hit = (model, m, d)
        if len(_SCENE_CACHE) > 32:
            _SCENE_CACHE.pop(next(iter(_SCENE_CACHE)))
        _SCENE_CACHE[scene] = hit
    return hit


def render_scene(
    scene: SceneSpec,
    *,
    noise: SensorNoise | None = None,
    key: jax.Array | None = None,
    pixel_chunk: int | None = None,
) -> DepthBatch:
    """Renders one scene through ``mjx.ray`` from its camera.

    Args:
      scene: the scene (objects at their poses, ``scene.camera`` for the image).
      noise: optional :class:`~jaxgrasp.scene.noise.SensorNoise`; needs ``key``.
      key: PRNG key for the noise.
      pixel_chunk: pixels per vmapped block.

    Returns:
      ``DepthBatch`` with depth ``[H, W]`` (0 = no reading), segmentation ``[H, W]``
      (-1 none, 0 table, i + 1 object i) and the camera of ``camera_from_spec(scene.camera)``.
    """
    if noise is not None and not isinstance(noise, SensorNoise):
        raise TypeError(f"noise must be a SensorNoise or None, got {type(noise).__name__}")
    if noise is not None and key is None:
        raise ValueError("key is required when noise is given")
    _, m, d = scene_model(scene)
    camera = camera_from_spec(scene.camera)
    batch = render_depth(m, d, camera, pixel_chunk=pixel_chunk)
    if noise is not None:
        batch = batch.replace(depth=apply_noise(key, batch.depth, noise=noise))
    return batch


def render_scenes(scenes, *, pixel_chunk: int | None = None) -> DepthBatch:
    """Renders scenes of one topology (the same objects and camera, other poses) in one batch.

    Args:
      scenes: a non-empty sequence of :class:`SceneSpec` whose objects' specs, table and
        camera are equal; only the poses differ.
      pixel_chunk: pixels per vmapped block.

    Returns:
      ``DepthBatch`` with depth and segmentation ``[S, H, W]``.
    """
    scenes = tuple(scenes)
    if not scenes or not all(isinstance(sc, SceneSpec) for sc in scenes):
        raise TypeError("scenes must be a non-empty sequence of SceneSpec")
    first = scenes[0]
    key = lambda sc: (tuple(p.spec for p in sc.objects), sc.table_height, sc.table_half_size,
                      sc.camera)
    for i, sc in enumerate(scenes[1:], 1):
        if key(sc) != key(first):
            raise ValueError(f"scenes[{i}] differs from scenes[0] in objects, table or camera;"
                             " only poses may differ")
    _, m, d = scene_model(first)
    qpos = np.stack([np.concatenate([np.r_[p.pos, p.quat] for p in sc.objects])
                     for sc in scenes]).astype(np.float32)
    data = jax.tree.map(lambda x: jnp.broadcast_to(x, (len(scenes),) + jnp.shape(x)), d)
    return render_depth(m, data.replace(qpos=jnp.asarray(qpos)), camera_from_spec(first.camera),
                        pixel_chunk=pixel_chunk)


def render_depth_mujoco(scene: SceneSpec, *, model: mujoco.MjModel | None = None) -> np.ndarray:
    """Depth along the optical axis from ``mujoco.Renderer`` (OpenGL, EGL headless); 0 = no hit.

    Args:
      scene: the scene; its camera gives the image size.
      model: an already built model of ``scene`` (optional).

    Returns:
      ``[H, W]`` float32 depth in metres; pixels at the far clipping plane are 0.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    if model is None:
        model = scene_model(scene)[0]
    h, w = scene.camera.height, scene.camera.width
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, height=h, width=w)
    try:
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="depth_camera")
        depth = renderer.render().astype(np.float32)
    finally:
        renderer.close()
    far = model.vis.map.zfar * model.stat.extent
    depth[depth >= 0.999 * far] = 0.0
    return depth
