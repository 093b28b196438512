"""Tabletop scenes: object families, sampling, MjSpec building, mjx.ray depth rendering, noise.

The pieces, in data-flow order: :mod:`~jaxgrasp.scene.objects` (families of primitives and
convex pieces), :mod:`~jaxgrasp.scene.mesh` (trimesh meshes as hulls or convex pieces),
:mod:`~jaxgrasp.scene.sampler` (stable poses, layouts, settling, YAML scene configs),
:mod:`~jaxgrasp.scene.spec` and :mod:`~jaxgrasp.scene.build` (plain descriptions and the
MuJoCo model), :mod:`~jaxgrasp.scene.render` (depth + segmentation through ``mjx.ray``) and
:mod:`~jaxgrasp.scene.noise` (structured-light-like sensor noise).
"""

from jaxgrasp.scene.build import (
    TABLE_THICKNESS,
    add_object,
    build_model,
    build_spec,
    camera_from_spec,
    camera_rotation,
    geom_volume,
)
from jaxgrasp.scene.mesh import object_from_trimesh
from jaxgrasp.scene.noise import SensorNoise, apply_noise, edge_mask
from jaxgrasp.scene.objects import (
    FAMILIES,
    MAX_GEOMS,
    MAX_MESH_VERTICES,
    Family,
    family_names,
    make_object,
    prism_geom,
)
from jaxgrasp.scene.render import (
    camera_rays,
    render_depth,
    render_depth_mujoco,
    render_scene,
    render_scenes,
    scene_model,
    segment_ids,
)
from jaxgrasp.scene.sampler import (
    DEFAULT_SCENE_CONFIG,
    LAYOUTS,
    default_scene,
    interpenetration,
    load_scene_config,
    min_distance,
    numpy_rng,
    rest_pose,
    sample_scene,
    scene_from_config,
    settle,
    stable_poses,
    support_points,
)
from jaxgrasp.scene.spec import (
    GEOM_KINDS,
    CameraSpec,
    GeomSpec,
    ObjectSpec,
    PlacedObject,
    SceneSpec,
)

__all__ = [
    "DEFAULT_SCENE_CONFIG",
    "FAMILIES",
    "GEOM_KINDS",
    "LAYOUTS",
    "MAX_GEOMS",
    "MAX_MESH_VERTICES",
    "TABLE_THICKNESS",
    "CameraSpec",
    "Family",
    "GeomSpec",
    "ObjectSpec",
    "PlacedObject",
    "SceneSpec",
    "SensorNoise",
    "add_object",
    "apply_noise",
    "build_model",
    "build_spec",
    "camera_from_spec",
    "camera_rays",
    "camera_rotation",
    "default_scene",
    "edge_mask",
    "family_names",
    "geom_volume",
    "interpenetration",
    "load_scene_config",
    "make_object",
    "min_distance",
    "numpy_rng",
    "object_from_trimesh",
    "prism_geom",
    "render_depth",
    "render_depth_mujoco",
    "render_scene",
    "render_scenes",
    "rest_pose",
    "sample_scene",
    "scene_from_config",
    "scene_model",
    "segment_ids",
    "settle",
    "stable_poses",
    "support_points",
]
