"""``evaluate``: physics outcome of grasps on a scene, on MuJoCo C or MJX."""

from __future__ import annotations

import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.runtime import progress
from jaxgrasp.scene.spec import SceneSpec
from jaxgrasp.sim import attraction
from jaxgrasp.sim.config import SimConfig, default_config
from jaxgrasp.sim.model import get_sim_model
from jaxgrasp.sim.prepare import prepare
from jaxgrasp.sim.protocol import Summary, classify
from jaxgrasp.types import Grasps, Outcomes

__all__ = ["BACKENDS", "default_config", "evaluate"]

BACKENDS = ("mujoco", "mjx")


@functools.lru_cache(maxsize=1)
def _check(scene, gripper, config, backend, target) -> SimConfig:
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    config = default_config() if config is None else config
    if not isinstance(config, SimConfig):
        raise TypeError(f"config must be a SimConfig or None, got {type(config).__name__}")
    scenes = scene if isinstance(scene, (list, tuple)) else [scene]
    for s in scenes:
        if not isinstance(s, SceneSpec):
            raise TypeError(f"scene must be a SceneSpec (or a list of them), got "
                            f"{type(s).__name__}")
        if not s.objects:
            raise ValueError("scene must hold at least one object")
        if target is not None and not (0 <= int(target) < len(s.objects)):
            raise ValueError(f"target must index an object of the scene (0..{len(s.objects) - 1})"
                             f", got {target!r}")
    return config


def _summary_to_jnp(summary: Summary) -> Summary:
    return jax.tree.map(lambda x: jnp.asarray(np.asarray(x)), summary)


@functools.partial(jax.jit, static_argnames=("config", "target"))
def _classify_jit(summary: Summary, config: SimConfig, target: int | None) -> Outcomes:
    return classify(summary, config=config, target=target)


def _evaluate_c(scene: SceneSpec, grasps: Grasps, gripper: GripperSpec, config: SimConfig,
                target: int | None) -> Outcomes:
    from jaxgrasp.sim.mujoco_backend import rollout_summaries

    sim = get_sim_model(scene, gripper=gripper, config=config, sensors=True, mjx=False)
    prep = prepare(sim, scene, grasps, gripper=gripper, config=config)
    summary = rollout_summaries(sim, prep, config=config,
                                params=attraction.params_for(gripper=gripper))
    return _classify_jit(_summary_to_jnp(summary), config, target)


def evaluate(
    scene: SceneSpec | Sequence[SceneSpec],
    grasps: Grasps,
    *,
    gripper: GripperSpec,
    config: SimConfig | None = None,
    backend: str = "mujoco",
    target: int | None = None,
) -> Outcomes:
    """Rolls out every grasp from a fresh copy of the (settled) scene and classifies it.

    Grasps with NaN fields, a zero quaternion, ``valid=False``, a width outside the
    gripper's range or an unreachable pose (below the table, approaching from below) are
    INFEASIBLE and not simulated (MJX simulates a safe dummy pose and overrides it).

    Args:
      scene: one scene for grasps ``[K]``, or a list of B scenes for grasps ``[B, K]``. With
        ``"mjx"`` the scenes whose models share their structure (the same object geoms in the
        same order, the same mesh sizes) run as one stacked rollout, one per structure.
      grasps: :class:`jaxgrasp.types.Grasps` ``[K]`` or ``[B, K]`` in the world frame.
      gripper: the gripper.
      config: the protocol (default ``configs/sim.yaml``).
      backend: ``"mujoco"`` (MuJoCo C, multi-threaded; the CPU fast path) or ``"mjx"``.
      target: index of the object whose lift counts as success; None: any object (the one
        that rose most).
    Returns:
      :class:`jaxgrasp.types.Outcomes` ``[K]`` or ``[B, K]``; ``num_lifted`` counts every
      object lifted (double picks).
    """
    if isinstance(scene, list):
        scene = tuple(scene)  # hashable for the cached check
    config = _check(scene, gripper, config, backend, target)
    target = None if target is None else int(target)
    batched = isinstance(scene, (list, tuple))
    if batched:
        if np.ndim(grasps.valid) != 2 or np.shape(grasps.valid)[0] != len(scene):
            raise ValueError(f"grasps must be [B, K] with B = {len(scene)} scenes, got valid "
                             f"of shape {np.shape(grasps.valid)}")
    elif np.ndim(grasps.valid) != 1:
        raise ValueError(f"grasps must be [K] for one scene, got valid of shape "
                         f"{np.shape(grasps.valid)} (pass a list of scenes for [B, K])")
    if backend == "mjx":
        from jaxgrasp.sim.mjx_backend import evaluate_mjx

        return evaluate_mjx(scene, grasps, gripper=gripper, config=config, target=target)
    if not batched:
        return _evaluate_c(scene, grasps, gripper, config, target)
    outs = [_evaluate_c(s, jax.tree.map(lambda x, b=b: x[b], grasps), gripper, config, target)
            for b, s in progress(enumerate(scene), total=len(scene), desc="evaluate",
                                 unit="scene")]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *outs)
