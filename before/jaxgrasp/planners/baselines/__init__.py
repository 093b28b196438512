"""Baseline planners: seed 004's PCA planner and a Dex-Net-style antipodal sampler.

Both are :class:`~jaxgrasp.planners.protocol.Planner` values, registered as ``"pca"`` and
``"antipodal"`` (input: a :class:`~jaxgrasp.types.DepthBatch`; gripper: parallel jaw):

- :func:`make_pca` / :func:`make_antipodal` ``(config) -> Planner``, cached on the config;
- ``prepare(batch, *, gripper)`` (:func:`prepare.prepare_depth`): the one host-side step:
  validation, the planning frame when the camera pose is unknown (support plane), the gripper
  as :class:`~jaxgrasp.grippers.GripperGeometry` arrays, every leaf broadcast to one batch
  shape (scenes, grippers or both);
- ``plan(params, inputs, key)``: pure, one example, K candidates with a ``valid`` mask, best
  first ("sample K, score, mask, lax.top_k"), a status and a reason;
- :func:`~jaxgrasp.planners.protocol.batched` maps it over any leading axes.

PCA planner (seed 004, Sec. 4; :mod:`~jaxgrasp.planners.baselines.pca`): the principal axis
of the object's points, the gripper enclosing it at its centre, 32 grasps rotated about it,
poses clear of the table ranked higher. Antipodal sampler (Dex-Net 2.0 / gqcnn;
:mod:`~jaxgrasp.planners.baselines.antipodal`): depth-edge pairs inside the friction cone,
approached along the optical axis. Each module's docstring walks through its paper and
labels every reconstruction. Point clouds: :func:`make_pca_cloud` /
:func:`make_antipodal_cloud` (not registered: their input is a PointCloud).

The old entry points stay as thin wrappers over the protocol: :func:`pca_plan`,
:func:`pca_plan_depth`, :func:`antipodal_plan` and :func:`plan_from_depth`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax.numpy as jnp
from jaxtyping import Array

from jaxgrasp.grippers import GripperKind
from jaxgrasp.planners import check_num_grasps, protocol
from jaxgrasp.planners.baselines.antipodal import (
    depth_edges,
    make_antipodal,
    make_antipodal_cloud,
)
from jaxgrasp.planners.baselines.config import (
    AntipodalConfig,
    AntipodalParams,
    PCAConfig,
    PCAParams,
    antipodal_default_config,
    pca_default_config,
)
from jaxgrasp.planners.baselines.pca import make_pca, make_pca_cloud
from jaxgrasp.planners.baselines.prepare import (
    CloudInputs,
    DepthInputs,
    depth_inputs,
    prepare_cloud,
    prepare_depth,
)
from jaxgrasp.types import DepthBatch, PlanResult, PointCloud

__all__ = [
    "PLANNERS",
    "AntipodalConfig",
    "AntipodalParams",
    "CloudInputs",
    "DepthInputs",
    "PCAConfig",
    "PCAParams",
    "antipodal_default_config",
    "antipodal_plan",
    "depth_edges",
    "depth_inputs",
    "make_antipodal",
    "make_antipodal_cloud",
    "make_pca",
    "make_pca_cloud",
    "pca_default_config",
    "pca_plan",
    "pca_plan_depth",
    "plan_from_depth",
    "prepare_cloud",
    "prepare_depth",
]

PLANNERS = ("pca", "antipodal")
_PCA_DEFAULT = PCAConfig()
_ANTIPODAL_DEFAULT = AntipodalConfig()

protocol.register(protocol.PlannerEntry(
    name="pca", make=make_pca, default_config=pca_default_config,
    input_kind=protocol.InputKind.DEPTH, gripper_kinds=(GripperKind.PARALLEL_JAW.value,),
    paper="seed 004 (Herzog et al. 2014), Sec. 4: the PCA planner baseline"))
protocol.register(protocol.PlannerEntry(
    name="antipodal", make=make_antipodal, default_config=antipodal_default_config,
    input_kind=protocol.InputKind.DEPTH, gripper_kinds=(GripperKind.PARALLEL_JAW.value,),
    paper="Dex-Net 2.0 (Mahler et al. 2017): gqcnn's antipodal depth-image grasp sampler"))


def pca_plan(params: PCAParams, cloud: PointCloud, *, config: PCAConfig = _PCA_DEFAULT,
             gripper: Any, key: Array, table_height: Any = 0.0,
             table_normal: Any = (0.0, 0.0, 1.0), extent_padding: Any = 0.0) -> PlanResult:
    """Seed 004's PCA planner on object point clouds ``[*batch, N, 3]`` (any batch shape).

    ``prepare_cloud`` then ``batched(make_pca_cloud(config))``. Args as
    :func:`~jaxgrasp.planners.baselines.prepare.prepare_cloud`; results
    :func:`~jaxgrasp.planners.baselines.pca.plan_cloud` with the batch axes.
    """
    planner = make_pca_cloud(config)
    inputs = planner.prepare(cloud, gripper=gripper, table_height=table_height,
                             table_normal=table_normal, extent_padding=extent_padding)
    return protocol.batched(planner)(params, inputs, key)


def pca_plan_depth(params: PCAParams, batch: DepthBatch, *, config: PCAConfig = _PCA_DEFAULT,
                   gripper: Any, key: Array) -> PlanResult:
    """The PCA planner on depth maps: ``prepare`` then ``batched(make_pca(config))``."""
    planner = make_pca(config)
    return protocol.batched(planner)(params, planner.prepare(batch, gripper=gripper), key)


def antipodal_plan(params: AntipodalParams, inputs: DepthBatch | PointCloud, *,
                   config: AntipodalConfig = _ANTIPODAL_DEFAULT, gripper: Any,
                   key: Array) -> PlanResult:
    """The antipodal sampler on a DepthBatch or a PointCloud (with outward normals)."""
    if isinstance(inputs, PointCloud):
        planner = make_antipodal_cloud(config)
    elif isinstance(inputs, DepthBatch):
        planner = make_antipodal(config)
    else:
        raise TypeError(f"inputs must be a DepthBatch or a PointCloud, got "
                        f"{type(inputs).__name__}")
    return protocol.batched(planner)(params, planner.prepare(inputs, gripper=gripper), key)


def plan_from_depth(batch: DepthBatch, *, gripper: Any, key: Array, num_grasps: int = 16,
                    planner: str = "pca", **options: Any) -> PlanResult:
    """Plans grasps on depth maps with a baseline planner (the registry's path, with options).

    Args:
      batch: depth ``[*batch, H, W]`` metres with camera (and optional segmentation).
      gripper: a parallel-jaw GripperSpec (or a list of them, a gripper batch axis).
      key: PRNG key.
      num_grasps: K.
      planner: ``"pca"`` or ``"antipodal"``.
      **options: config fields (:class:`PCAConfig` / :class:`AntipodalConfig`) and params
        fields (:class:`PCAParams` / :class:`AntipodalParams`) over the YAML defaults.
    Returns:
      PlanResult with K grasps per image, best first: in the world frame with a camera pose
      (``batch.camera.pose_known``), else in the camera frame, planned in a frame built on
      the support plane found in the depth (status BAD_INPUT with reason NO_SUPPORT_PLANE
      where none is found).
    Raises:
      TypeError / ValueError naming the bad argument.
    """
    num_grasps = check_num_grasps(num_grasps)
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    entry = protocol.get_planner(planner)
    config = entry.default_config(num_grasps)
    params_cls = PCAParams if planner == "pca" else AntipodalParams
    config_names = {f.name for f in dataclasses.fields(config)}
    params_names = {f.name for f in dataclasses.fields(params_cls)}
    unknown = sorted(set(options) - config_names - params_names)
    if unknown:
        raise ValueError(f"options: unknown option(s) {unknown}; known: "
                         f"{sorted(config_names | params_names)}")
    config = dataclasses.replace(config, **{k: v for k, v in options.items()
                                            if k in config_names})
    made = entry.make(config)
    params = made.init_params().replace(**{k: jnp.asarray(v, jnp.float32)
                                           for k, v in options.items() if k in params_names})
    return protocol.batched(made)(params, made.prepare(batch, gripper=gripper), key)
