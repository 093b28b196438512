"""Tabletop scenes: object families, sampling, MjSpec building, mjx.ray depth rendering, noise.

The pieces, in data-flow order: :mod:`~jaxgrasp.scene.objects` (families of primitives and
convex pieces), :mod:`~jaxgrasp.scene.mesh` (trimesh meshes as hulls or convex pieces),
:mod:`~jaxgrasp.scene.sampler` (stable poses, layouts, settling, YAML scene configs),
:mod:`~jaxgrasp.scene.spec` and :mod:`~jaxgrasp.scene.build` (plain descriptions and the
MuJoCo model), :mod:`~jaxgrasp.scene.render` (depth + segmentation through ``mjx.ray``) and
:mod:`~jaxgrasp.scene.noise` (structured-light-like sensor noise).

Names are re-exported lazily (PEP 562): ``import jaxgrasp.scene.spec`` stays light (no JAX or
MJX import) while ``from jaxgrasp.scene import render_scene`` works as usual.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the same names, for type checkers and IDEs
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

_EXPORTS = {
    "TABLE_THICKNESS": "build",
    "add_object": "build",
    "build_model": "build",
    "build_spec": "build",
    "camera_from_spec": "build",
    "camera_rotation": "build",
    "geom_volume": "build",
    "object_from_trimesh": "mesh",
    "SensorNoise": "noise",
    "apply_noise": "noise",
    "edge_mask": "noise",
    "FAMILIES": "objects",
    "Family": "objects",
    "MAX_GEOMS": "objects",
    "MAX_MESH_VERTICES": "objects",
    "family_names": "objects",
    "make_object": "objects",
    "prism_geom": "objects",
    "camera_rays": "render",
    "render_depth": "render",
    "render_depth_mujoco": "render",
    "render_scene": "render",
    "render_scenes": "render",
    "scene_model": "render",
    "segment_ids": "render",
    "DEFAULT_SCENE_CONFIG": "sampler",
    "LAYOUTS": "sampler",
    "default_scene": "sampler",
    "interpenetration": "sampler",
    "load_scene_config": "sampler",
    "min_distance": "sampler",
    "numpy_rng": "sampler",
    "rest_pose": "sampler",
    "sample_scene": "sampler",
    "scene_from_config": "sampler",
    "settle": "sampler",
    "stable_poses": "sampler",
    "support_points": "sampler",
    "CameraSpec": "spec",
    "GEOM_KINDS": "spec",
    "GeomSpec": "spec",
    "ObjectSpec": "spec",
    "PlacedObject": "spec",
    "SceneSpec": "spec",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'jaxgrasp.scene' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"jaxgrasp.scene.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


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
