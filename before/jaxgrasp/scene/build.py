"""Build MuJoCo models of tabletop scenes with ``mujoco.MjSpec``.

Naming, relied on by the renderer and the simulator:
  - the table is the geom ``table`` (a box whose top is at ``table_height``) of the world
    body; every geom has a material (``mjx.ray`` needs one);
  - object i (0-based in ``SceneSpec.objects``) is the body ``object{i}`` with a free joint
    ``object{i}_joint`` and geoms ``object{i}_geom{j}``;
  - the depth camera is ``depth_camera``.
Segmentation ids: -1 no hit, 0 table, i + 1 object i.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.scene.spec import CameraSpec, GeomSpec, ObjectSpec, SceneSpec
from jaxgrasp.types import Camera

__all__ = [
    "TABLE_THICKNESS",
    "add_object",
    "build_model",
    "build_spec",
    "camera_from_spec",
    "camera_rotation",
    "geom_volume",
]

TABLE_THICKNESS = 0.04

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def geom_volume(geom: GeomSpec) -> float:
    """Volume of a primitive (convex hull volume for a mesh piece)."""
    s = geom.size
    if geom.kind == "box":
        return 8.0 * s[0] * s[1] * s[2]
    if geom.kind == "sphere":
        return 4.0 / 3.0 * np.pi * s[0] ** 3
    if geom.kind == "capsule":
        return np.pi * s[0] ** 2 * 2 * s[1] + 4.0 / 3.0 * np.pi * s[0] ** 3
    if geom.kind == "cylinder":
        return np.pi * s[0] ** 2 * 2 * s[1]
    from scipy.spatial import ConvexHull

    return float(ConvexHull(np.asarray(geom.vertices)).volume)


def camera_rotation(spec: CameraSpec) -> np.ndarray:
    """World-from-camera rotation in the OpenCV convention (+z forward, +y down)."""
    pos = np.asarray(spec.pos, float)
    forward = np.asarray(spec.lookat, float) - pos
    if np.linalg.norm(forward) < 1e-9:
        raise ValueError("CameraSpec.lookat must differ from CameraSpec.pos")
    forward /= np.linalg.norm(forward)
    up = np.asarray(spec.up, float)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking along `up`: pick any right vector
        right = np.cross(forward, [0.0, 1.0, 0.0])
        if np.linalg.norm(right) < 1e-9:
            right = np.cross(forward, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def camera_from_spec(spec: CameraSpec) -> Camera:
    """The :class:`Camera` (intrinsics from ``fovy``, square pixels) of a CameraSpec."""
    if spec.height <= 0 or spec.width <= 0:
        raise ValueError(f"CameraSpec height/width must be > 0, got {spec.height}x{spec.width}")
    if not (0 < spec.fovy < 180):
        raise ValueError(f"CameraSpec.fovy must be in (0, 180), got {spec.fovy}")
    f = 0.5 * spec.height / np.tan(np.deg2rad(spec.fovy) / 2)
    pose = np.eye(4)
    pose[:3, :3] = camera_rotation(spec)
    pose[:3, 3] = spec.pos
    return Camera.create(
        fx=f,
        fy=f,
        cx=(spec.width - 1) / 2,
        cy=(spec.height - 1) / 2,
        height=spec.height,
        width=spec.width,
        world_from_camera=pose,
    )


def add_object(spec: mujoco.MjSpec, index: int, obj: ObjectSpec, pos, quat) -> mujoco.MjsBody:
    """Adds object ``index`` as a free body to ``spec`` and returns the body."""
    body = spec.worldbody.add_body(name=f"object{index}", pos=list(pos), quat=list(quat))
    body.add_freejoint(name=f"object{index}_joint")
    volumes = np.array([geom_volume(g) for g in obj.geoms])
    density = obj.mass / max(volumes.sum(), 1e-12)
    material = f"object{index}_material"
    spec.add_material(name=material, rgba=list(obj.rgba))
    for j, g in enumerate(obj.geoms):
        kwargs = dict(
            name=f"object{index}_geom{j}",
            type=_GEOM_TYPES[g.kind],
            pos=list(g.pos),
            quat=list(g.quat),
            material=material,
            density=float(density),
            friction=[obj.friction, 0.005, 0.0001],
            condim=4,
        )
        if g.kind == "mesh":
            mesh_name = f"object{index}_mesh{j}"
            spec.add_mesh(name=mesh_name, uservert=np.asarray(g.vertices).ravel().tolist())
            kwargs["meshname"] = mesh_name
        else:
            size = list(g.size) + [0.0] * (3 - len(g.size))
            kwargs["size"] = size
        body.add_geom(**kwargs)
    return body


def build_spec(scene: SceneSpec, *, timestep: float = 0.002) -> mujoco.MjSpec:
    """An MjSpec of the scene: lights, table, the objects as free bodies, the camera."""
    spec = mujoco.MjSpec()
    spec.modelname = "jaxgrasp_scene"
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.add_material(name="table_material", rgba=[0.6, 0.6, 0.6, 1.0])
    world = spec.worldbody
    world.add_light(name="top_light", pos=[0.0, 0.0, 2.0], dir=[0.0, 0.0, -1.0])
    world.add_light(name="side_light", pos=[0.5, -0.5, 1.5], dir=[-0.3, 0.3, -1.0])
    hx, hy = scene.table_half_size
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, TABLE_THICKNESS / 2],
        pos=[0.0, 0.0, scene.table_height - TABLE_THICKNESS / 2],
        material="table_material",
        friction=[1.0, 0.005, 0.0001],
        condim=4,
    )
    for i, placed in enumerate(scene.objects):
        add_object(spec, i, placed.spec, placed.pos, placed.quat)
    cam = scene.camera
    # MuJoCo cameras look along -z with +y up: R_mj = R_cv @ diag(1, -1, -1).
    r_mj = camera_rotation(cam) @ np.diag([1.0, -1.0, -1.0])
    world.add_camera(
        name="depth_camera",
        pos=list(cam.pos),
        quat=list(matrix_to_quat(np.asarray(r_mj, float))),
        fovy=cam.fovy,
    )
    spec.visual.global_.offwidth = max(640, cam.width)
    spec.visual.global_.offheight = max(480, cam.height)
    return spec


def build_model(scene: SceneSpec, **kwargs) -> mujoco.MjModel:
    """Compiles :func:`build_spec`; the model needs >= 1 DoF for MJX (one object or more)."""
    return build_spec(scene, **kwargs).compile()
