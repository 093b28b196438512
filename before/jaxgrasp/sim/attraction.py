"""Vacuum-cup and magnetic-plate attraction, the same model on both backends.

Seal (evaluated once, at the end of the approach): nine rays are cast along the cup axis
(+z of the grasp frame) from the cup centre and eight rim points at ``cup_radius``, starting
``RAY_BACKOFF`` behind the cup face, against geom groups 0-2 (objects and table; the gripper
is group 3). A seal (or a magnetic grip) forms on object i when
  - every ray hits object i within ``RAY_BACKOFF + MAX_GAP`` (the cup rests on it and no rim
    point overhangs an edge),
  - the least-squares plane d = a + b x + c y through the nine hit distances has slope
    atan(|(b, c)|) <= ``max_seal_inclination`` (surface inclination against the cup), and
  - the largest residual from that plane is <= ``max_seal_roughness`` (flatness: a sphere of
    radius R under a cup of radius r deviates by about r^2 / (2 R)),
  - for a magnetic plate, object i is ferromagnetic.
Force (every step of the close/lift/hold/shake phases while sealed and while the cup geom
touches object i): ``max_holding_force`` along -z of the grasp frame (towards the cup)
applied to the object at the cup centre, and the opposite force on the hand, through
``xfrc_applied``. When the object's weight and inertia exceed it, the object separates, the
contact ends and so does the force.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import mujoco
import numpy as np

from jaxgrasp.grippers import GripperKind, GripperSpec

__all__ = [
    "MAX_GAP",
    "RAY_BACKOFF",
    "AttractionParams",
    "apply_force_c",
    "params_for",
    "rim_points",
    "seal_c",
    "seal_from_rays",
]

RAY_BACKOFF = 0.02
MAX_GAP = 0.005
_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)


@dataclasses.dataclass(frozen=True)
class AttractionParams:
    """Attraction model of a surface gripper (hashable).

    Attributes:
      max_force: ``max_holding_force`` (N).
      max_inclination: ``max_seal_inclination`` (radians).
      max_roughness: ``max_seal_roughness`` (m).
      radius: ``cup_radius`` (m).
      magnetic: only ferromagnetic objects are held.
    """

    max_force: float
    max_inclination: float
    max_roughness: float
    radius: float
    magnetic: bool


def params_for(*, gripper: GripperSpec) -> AttractionParams | None:
    """The attraction of a vacuum or magnetic gripper, None for the others."""
    if gripper.kind not in (GripperKind.VACUUM, GripperKind.MAGNETIC):
        return None
    return AttractionParams(
        max_force=float(gripper.max_holding_force),
        max_inclination=float(gripper.max_seal_inclination),
        max_roughness=float(gripper.max_seal_roughness),
        radius=float(gripper.cup_radius),
        magnetic=gripper.kind == GripperKind.MAGNETIC,
    )


def rim_points(radius: float) -> np.ndarray:
    """``[9, 2]`` (x, y) of the centre and eight rim points in the cup frame."""
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    return np.concatenate([[[0.0, 0.0]], radius * np.stack([np.cos(a), np.sin(a)], -1)])


def seal_from_rays(dist, hit_ok, params: AttractionParams):
    """Whether nine ray distances describe a surface that seals (jnp; jit/vmap friendly).

    Args:
      dist: ``[..., 9]`` hit distances along the cup axis (from the ray starts).
      hit_ok: ``[..., 9]`` the ray hit the object in question.
      params: the attraction model.
    Returns:
      ``[...]`` bool.
    """
    xy = rim_points(params.radius)
    design = np.concatenate([np.ones((9, 1)), xy], -1)
    pinv = jnp.asarray(np.linalg.pinv(design), jnp.float32)  # [3, 9]
    d = jnp.where(hit_ok, dist, 0.0)
    coef = jnp.einsum("ij,...j->...i", pinv, d)
    resid = d - jnp.einsum("ij,...j->...i", jnp.asarray(design, jnp.float32), coef)
    slope = jnp.sqrt(coef[..., 1] ** 2 + coef[..., 2] ** 2)
    close = jnp.all(hit_ok & (dist <= RAY_BACKOFF + MAX_GAP), axis=-1)
    return (close & (jnp.max(jnp.abs(resid), axis=-1) <= params.max_roughness)
            & (slope <= jnp.tan(params.max_inclination)))


def seal_c(sim, data: mujoco.MjData, params: AttractionParams, rotation: np.ndarray,
           ferromagnetic: np.ndarray) -> int:
    """Impure (reads MjData): the object index the cup seals on now, or -1 (C path)."""
    m = sim.model
    origin = data.xpos[sim.hand_body]
    axis = rotation[:, 2]
    xy = rim_points(params.radius)
    dist = np.zeros(9)
    obj = np.full(9, -1)
    geomid = np.zeros(1, np.int32)
    for k in range(9):
        start = origin + rotation[:, 0] * xy[k, 0] + rotation[:, 1] * xy[k, 1] \
            - RAY_BACKOFF * axis
        dist[k] = mujoco.mj_ray(m, data, start, axis, _GROUPS, 1, -1, geomid)
        obj[k] = sim.geom_object[geomid[0]] if geomid[0] >= 0 else -1
    target = int(obj[0])
    if target < 0:
        return -1
    hit_ok = (obj == target) & (dist >= 0)
    ok = bool(seal_from_rays(jnp.asarray(dist, jnp.float32), jnp.asarray(hit_ok), params))
    if params.magnetic and not bool(ferromagnetic[target]):
        ok = False
    return target if ok else -1


def apply_force_c(sim, data: mujoco.MjData, params: AttractionParams, rotation: np.ndarray,
                  target: int) -> None:
    """Impure (writes ``data.xfrc_applied``): the attraction force, if the cup touches the
    sealed object ``target`` in the current contacts (C path)."""
    if target < 0 or data.ncon == 0:
        return
    geoms = data.contact.geom[:data.ncon]
    cup = sim.geom_finger >= 0
    g_obj = sim.geom_object
    touching = np.any((cup[geoms[:, 0]] & (g_obj[geoms[:, 1]] == target))
                      | (cup[geoms[:, 1]] & (g_obj[geoms[:, 0]] == target)))
    if not touching:
        return
    force = -params.max_force * rotation[:, 2]
    point = data.xpos[sim.hand_body]
    body = sim.obj_body[target]
    data.xfrc_applied[body, :3] += force
    data.xfrc_applied[body, 3:] += np.cross(point - data.xipos[body], force)
    hand = sim.hand_body
    data.xfrc_applied[hand, :3] -= force
    data.xfrc_applied[hand, 3:] += np.cross(point - data.xipos[hand], -force)
