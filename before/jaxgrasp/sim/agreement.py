"""A fixed, varied grasp set for checking that MJX and MuJoCo C agree (tests, experiments).

Three single-object scenes (a box, a sphere and a capsule lying on its side) and, per
scene, top-down parallel-jaw grasps perturbed in position, yaw, tilt and width around a
centred grasp, so that the set mixes successes, slips, premature contacts and misses.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from jaxgrasp.geometry import matrix_to_quat, quat_to_matrix
from jaxgrasp.scene.spec import GeomSpec, ObjectSpec, PlacedObject, SceneSpec
from jaxgrasp.types import Grasps

__all__ = ["AGREEMENT_SCENES", "agreement_scene", "perturbed_grasps"]

AGREEMENT_SCENES = ("box", "sphere", "capsule")


def agreement_scene(kind: str) -> tuple[SceneSpec, float]:
    """(scene with one object at the origin, the object's width across the closing axis)."""
    if kind == "box":
        obj = ObjectSpec(name="box", family="box", geoms=(GeomSpec("box", (0.025, 0.03, 0.04)),),
                         mass=0.2)
        return SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, 0.04)),)), 0.05
    if kind == "sphere":
        obj = ObjectSpec(name="sphere", family="sphere", geoms=(GeomSpec("sphere", (0.03,)),),
                         mass=0.15)
        return SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, 0.03)),)), 0.06
    if kind == "capsule":
        obj = ObjectSpec(name="capsule", family="capsule",
                         geoms=(GeomSpec("capsule", (0.022, 0.05)),), mass=0.15)
        lying = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)  # axis along world x
        return SceneSpec(objects=(PlacedObject(obj, (0.0, 0.0, 0.022), lying),)), 0.044
    raise ValueError(f"kind must be one of {AGREEMENT_SCENES}, got {kind!r}")


def perturbed_grasps(kind: str, num: int, *, seed: int = 0) -> Grasps:
    """``num`` top-down grasps around the centred grasp of :func:`agreement_scene` (kind).

    Position noise 5 mm (x, y) and 8 mm (z, around 8 mm above the centre), yaw uniform in
    +-0.3 rad around the object's narrow axis (the closing axis is world y for the capsule),
    tilt 0.08 rad, width = the object's width times U(0.85, 1.5). Deterministic in ``seed``.
    """
    scene, width = agreement_scene(kind)
    rng = np.random.default_rng(seed)
    centre = np.asarray(scene.objects[0].pos)
    pos = centre + np.stack([rng.normal(0, 0.005, num), rng.normal(0, 0.005, num),
                             0.008 + rng.normal(0, 0.008, num)], -1)
    yaw = rng.uniform(-0.3, 0.3, num) + (math.pi / 2 if kind == "capsule" else 0.0)
    tilt = rng.normal(0, 0.08, (num, 2))
    approach = np.stack([tilt[:, 0], tilt[:, 1], -np.ones(num)], -1)
    approach /= np.linalg.norm(approach, axis=-1, keepdims=True)
    closing = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(num)], -1)
    closing -= np.sum(closing * approach, -1, keepdims=True) * approach
    closing /= np.linalg.norm(closing, axis=-1, keepdims=True)
    y = np.cross(approach, closing)
    rot = np.stack([closing, y, approach], -1)
    quat = matrix_to_quat(rot)
    assert np.allclose(quat_to_matrix(quat), rot, atol=1e-6)
    widths = width * rng.uniform(0.85, 1.5, num)
    return Grasps(
        position=jnp.asarray(pos, jnp.float32), quaternion=jnp.asarray(quat, jnp.float32),
        width=jnp.asarray(widths, jnp.float32), score=jnp.zeros(num), valid=jnp.ones(num, bool),
    )
