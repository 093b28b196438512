"""Tabletop scene sampling: stable resting poses, layouts, settling in MuJoCo C.

Everything here runs on the host (NumPy and MuJoCo C); randomness comes from a JAX PRNG key
turned into a NumPy generator once (:func:`numpy_rng`), so a key fixes the whole scene.

Resting poses (:func:`rest_pose`): the stable poses of the convex hull of the object's
surface points (``trimesh.poses.compute_stable_poses`` with no perturbation, i.e. the
quasi-static facets whose region contains the centre of mass, each with the probability of
landing on it), one drawn by its probability, a uniform yaw, lowered until the lowest point
is ``clearance`` above the table.

Layouts (:func:`sample_scene`):
  - ``single``: one object near the table centre.
  - ``cluttered``: 3-6 objects at random non-overlapping spots (footprint circles 4 mm apart).
  - ``very_cluttered``: 7-10 objects in a tighter region; an object that finds no free
    spot is dropped from above the ones it overlaps, so piles form.
  - ``touching``: 2-4 objects, each moved towards an earlier one along the table until the
    MuJoCo distance between them is below 0.3 mm (``mj_geomDistance``), so they are in contact.
  - ``stacked``: an object resting on top of a flat-topped one, plus ``num_objects - 2``
    others around them.
Then the scene is simulated in MuJoCo C (:func:`settle`: ``settle_time`` seconds with
velocity damping of time constant 0.1 s on every DoF, then undamped until every speed stays
below 2 mm/s for 0.1 s, at most 2 s more, repeated until a restart from the settled poses
moves nothing by more than 2 mm in 0.3 s) so that the objects truly rest, and the settled
poses are returned. Placement leaves a gap, so nothing interpenetrates at the start.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import mujoco
import numpy as np

from jaxgrasp.geometry import matrix_to_quat, quat_to_matrix
from jaxgrasp.scene.build import build_model, geom_volume
from jaxgrasp.scene.objects import FAMILIES, _check_family, geom_centroid, make_object
from jaxgrasp.scene.spec import CameraSpec, GeomSpec, ObjectSpec, PlacedObject, SceneSpec

__all__ = [
    "DEFAULT_SCENE_CONFIG",
    "LAYOUTS",
    "SCENE_CONFIG_VERSION",
    "STACK_BASE_FAMILIES",
    "STACK_TOP_FAMILIES",
    "default_scene",
    "interpenetration",
    "load_scene_config",
    "min_distance",
    "numpy_rng",
    "rest_pose",
    "sample_scene",
    "scene_from_config",
    "settle",
    "stable_poses",
    "support_points",
]

LAYOUTS = ("single", "cluttered", "very_cluttered", "touching", "stacked")
_COUNTS = {"single": (1, 1), "cluttered": (3, 6), "very_cluttered": (7, 10),
           "touching": (2, 4), "stacked": (2, 2)}
_REGION = {"single": 0.03, "cluttered": 0.12, "very_cluttered": 0.11, "touching": 0.1,
           "stacked": 0.1}
STACK_BASE_FAMILIES = ("box", "flat_box", "book", "foam_block", "metal_box", "dish", "tray")
STACK_TOP_FAMILIES = ("cube", "box", "small_cylinder", "peg", "rock", "capsule", "cup",
                      "hex_prism", "wedge", "foam_block", "l_bracket", "flat_plate", "egg")
_CLEARANCE = 0.0005
_DEFAULT_CAMERA = CameraSpec()
_GAP = 0.004


def numpy_rng(key) -> np.random.Generator:
    """A NumPy generator seeded deterministically from a JAX PRNG key (or a Generator)."""
    if isinstance(key, np.random.Generator):
        return key
    if isinstance(key, int | np.integer):
        raise TypeError("key must be a jax PRNG key (jax.random.key(seed)), not an int")
    try:
        words = jax.random.randint(key, (4,), 0, np.iinfo(np.int32).max, dtype=np.int32)
    except (TypeError, ValueError) as e:
        raise TypeError(f"key must be a jax PRNG key, got {type(key).__name__}: {e}") from e
    return np.random.default_rng([int(w) for w in np.asarray(words)])


@functools.lru_cache(maxsize=1)
def _unit_sphere() -> np.ndarray:
    import trimesh

    return np.asarray(trimesh.creation.icosphere(subdivisions=1).vertices)


def _geom_points(g: GeomSpec) -> np.ndarray:
    """Surface points of one primitive in its own frame."""
    s = g.size
    if g.kind == "box":
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * s
    if g.kind == "sphere":
        return _unit_sphere() * s[0]
    if g.kind == "capsule":
        u = _unit_sphere() * s[0]
        return np.concatenate([u[u[:, 2] >= 0] + [0, 0, s[1]], u[u[:, 2] <= 0] - [0, 0, s[1]]])
    if g.kind == "cylinder":
        t = 2 * np.pi * np.arange(24) / 24
        ring = np.stack([s[0] * np.cos(t), s[0] * np.sin(t)], 1)
        return np.concatenate([np.c_[ring, np.full(24, z)] for z in (-s[1], s[1])])
    return np.asarray(g.vertices, float)


def support_points(obj: ObjectSpec) -> np.ndarray:
    """Points on the surface of every geom of ``obj`` in its body frame, ``[N, 3]``."""
    pts = [_geom_points(g) @ quat_to_matrix(g.quat).T + np.asarray(g.pos) for g in obj.geoms]
    return np.concatenate(pts)


def _core_points(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame points and radii whose swept spheres bound each geom exactly.

    Boxes and meshes: their vertices (radius 0); spheres: the centre (radius r); capsules:
    the two segment ends (radius r); cylinders: 24-gon rings circumscribing the end discs.
    """
    pts, rad = [], []
    for g in obj.geoms:
        rot, pos = quat_to_matrix(g.quat), np.asarray(g.pos)
        if g.kind == "sphere":
            local, r = np.zeros((1, 3)), g.size[0]
        elif g.kind == "capsule":
            local, r = np.array([[0.0, 0.0, -g.size[1]], [0.0, 0.0, g.size[1]]]), g.size[0]
        elif g.kind == "cylinder":
            t = 2 * np.pi * np.arange(24) / 24
            ring = g.size[0] / math.cos(math.pi / 24) * np.stack([np.cos(t), np.sin(t)], 1)
            local = np.concatenate([np.c_[ring, np.full(24, z)] for z in (-g.size[1],
                                                                           g.size[1])])
            r = 0.0
        else:
            local, r = _geom_points(g), 0.0
        pts.append(local @ rot.T + pos)
        rad.append(np.full(len(local), r))
    return np.concatenate(pts), np.concatenate(rad)


def _z_range(placed: PlacedObject) -> tuple[float, float]:
    """Exact (lowest, highest) z of a placed object."""
    pts, rad = _core_points(placed.spec)
    z = (pts @ quat_to_matrix(placed.quat).T)[:, 2] + placed.pos[2]
    return float((z - rad).min()), float((z + rad).max())


def _centre_of_mass(obj: ObjectSpec) -> np.ndarray:
    vol = np.array([geom_volume(g) for g in obj.geoms])
    cen = np.stack([geom_centroid(g) for g in obj.geoms])
    return (vol[:, None] * cen).sum(0) / vol.sum()


@functools.lru_cache(maxsize=512)
def stable_poses(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """Stable resting rotations of ``obj`` on a plane and their probabilities.

    Returns:
      ``(rotations [P, 3, 3], probabilities [P])``: world-from-body rotations of the poses
      (before any yaw), probabilities summing to 1.
    """
    import trimesh

    hull = trimesh.convex.convex_hull(support_points(obj))
    transforms, probs = trimesh.poses.compute_stable_poses(
        hull, center_mass=_centre_of_mass(obj), sigma=0.0, n_samples=1)
    probs = np.asarray(probs, float)
    if len(transforms) == 0 or probs.sum() <= 0:  # degenerate hull: keep the canonical pose
        return np.eye(3)[None], np.ones(1)
    return np.asarray(transforms)[:, :3, :3], probs / probs.sum()


def rest_pose(
    obj: ObjectSpec,
    rng,
    *,
    xy: tuple[float, float] = (0.0, 0.0),
    yaw: float | None = None,
    table_height: float = 0.0,
    clearance: float = _CLEARANCE,
    pose_index: int | None = None,
) -> PlacedObject:
    """Places ``obj`` in a random stable resting orientation on the table.

    Args:
      obj: the object.
      rng: a ``numpy.random.Generator`` or a JAX PRNG key.
      xy: where the body origin goes on the table.
      yaw: rotation about the vertical (radians); uniform in [0, 2 pi) when None.
      table_height: z of the table top.
      clearance: gap between the lowest point and the table (m).
      pose_index: pick this stable pose (sorted by decreasing probability) instead of a draw.

    Returns:
      The :class:`PlacedObject`, its lowest point ``clearance`` above the table.
    """
    if not isinstance(obj, ObjectSpec):
        raise TypeError(f"obj must be an ObjectSpec, got {type(obj).__name__}")
    rng = numpy_rng(rng)
    rots, probs = stable_poses(obj)
    order = np.argsort(-probs, kind="stable")
    if pose_index is None:
        k = order[rng.choice(len(order), p=probs[order])]
    else:
        if not 0 <= pose_index < len(order):
            raise ValueError(f"pose_index must be in [0, {len(order)}), got {pose_index}")
        k = order[pose_index]
    yaw = float(rng.uniform(0, 2 * np.pi)) if yaw is None else float(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ rots[k]
    pts, rad = _core_points(obj)
    z = table_height + clearance - ((pts @ rot.T)[:, 2] - rad).min()
    return PlacedObject(obj, (float(xy[0]), float(xy[1]), float(z)),
                        tuple(float(v) for v in matrix_to_quat(rot)))


def _moved(placed: PlacedObject, delta) -> PlacedObject:
    return dataclasses.replace(placed, pos=tuple(float(v) for v in np.asarray(placed.pos) + delta))


def _footprint(placed: PlacedObject) -> float:
    """Radius of the object's xy shadow around its body origin."""
    pts, rad = _core_points(placed.spec)
    p = (pts @ quat_to_matrix(placed.quat).T)[:, :2]
    return float((np.linalg.norm(p, axis=1) + rad).max())


def _body_geoms(model: mujoco.MjModel, body: int) -> np.ndarray:
    return np.nonzero(model.geom_bodyid == body)[0]


def min_distance(scene: SceneSpec, i: int, j: int | None, *, distmax: float = 0.05) -> float:
    """Smallest signed distance (m) between object i and object j (None: the table).

    Negative values are penetration depths. Distances beyond ``distmax`` read ``distmax``.
    """
    model = build_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return _min_distance(model, data, i, j, distmax)


def _min_distance(model, data, i, j, distmax) -> float:
    ga = _body_geoms(model, i + 1)
    gb = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")] if j is None else (
        _body_geoms(model, j + 1))
    best = distmax
    for a in ga:
        for b in gb:
            best = min(best, mujoco.mj_geomDistance(model, data, int(a), int(b), distmax, None))
    return float(best)


def interpenetration(scene: SceneSpec) -> float:
    """Largest penetration depth (m, >= 0) between any two objects or an object and the table."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    worst = 0.0
    n = len(scene.objects)
    for i in range(n):
        worst = max(worst, -_min_distance(model, data, i, None, 0.01))
        for j in range(i + 1, n):
            worst = max(worst, -_min_distance(model, data, i, j, 0.01))
    return worst


def _simulate(scene: SceneSpec, damped_time: float, damping_time: float,
              max_extra_time: float, rest_speed: float) -> SceneSpec:
    """One settling run from rest at the scene's poses (see :func:`settle`)."""
    model = build_model(scene)
    damping = model.dof_M0 / damping_time if damping_time > 0 else np.zeros(model.nv)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dt = model.opt.timestep
    model.dof_damping[:] = damping
    for _ in range(int(round(damped_time / dt))):
        mujoco.mj_step(model, data)
    model.dof_damping[:] = 0.0
    quiet, need = 0, int(round(0.1 / dt))
    for _ in range(int(round(max_extra_time / dt))):
        mujoco.mj_step(model, data)
        quiet = quiet + 1 if np.abs(data.qvel).max() < rest_speed else 0
        if quiet >= need:
            break
    if not np.all(np.isfinite(data.qpos)):
        raise RuntimeError("simulation became unstable while settling the scene")
    objects = []
    for i, placed in enumerate(scene.objects):
        q = data.xquat[i + 1] / np.linalg.norm(data.xquat[i + 1])
        objects.append(PlacedObject(placed.spec, tuple(map(float, data.xpos[i + 1])),
                                    tuple(map(float, q))))
    return dataclasses.replace(scene, objects=tuple(objects))


def _max_drift(scene: SceneSpec, seconds: float) -> float:
    """Largest displacement of an object when the scene is simulated from rest."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    start = np.array([p.pos for p in scene.objects])
    return float(np.linalg.norm(data.xpos[1:] - start, axis=1).max())


def settle(
    scene: SceneSpec,
    *,
    settle_time: float = 0.8,
    damping_time: float = 0.1,
    max_extra_time: float = 2.0,
    rest_speed: float = 2e-3,
    max_rounds: int = 4,
    tolerance: float = 0.002,
) -> SceneSpec:
    """Simulates the scene in MuJoCo C until the objects rest and returns the settled poses.

    A round starts from rest at the current poses: ``settle_time`` seconds with velocity
    damping on every DoF (``dof_damping = dof_M0 / damping_time``), then undamped until
    every DoF speed stays below ``rest_speed`` (m/s or rad/s) for 0.1 s, at most
    ``max_extra_time`` seconds. Rounds repeat (at most ``max_rounds``) until a restart from
    the settled poses moves no object by more than ``tolerance`` metres in 0.3 s: a restart
    loses the solver's warm start and the velocities, which is what a later user of the
    scene does, and rocking or quasi-static piles show up then.

    Args:
      scene: the scene (initial poses, no interpenetration).
      settle_time: simulated seconds of the damped phase of a round.
      damping_time: time constant (s) of the damping; 0 disables it.
      max_extra_time: longest undamped phase (s).
      rest_speed: speed under which an object counts as resting.
      max_rounds: most rounds.
      tolerance: largest displacement (m) of the restart check.

    Returns:
      The scene with every object at its settled pose.
    """
    for _ in range(max(1, int(max_rounds))):
        scene = _simulate(scene, settle_time, damping_time, max_extra_time, rest_speed)
        if _max_drift(scene, 0.3) < tolerance:
            break
    return scene


def _check_families(families) -> tuple[str, ...]:
    if families is None:
        return tuple(name for name, fam in FAMILIES.items() if fam.sampled)
    if isinstance(families, str):
        families = (families,)
    families = tuple(families)
    if not families:
        raise ValueError("families must not be empty")
    for f in families:
        _check_family(f)
    return families


def _free_spot(rng, placed, radius, region, attempts=200):
    """A random xy in the region whose footprint circle misses the placed ones, or None."""
    for _ in range(attempts):
        xy = rng.uniform(-region, region, size=2)
        if all(np.linalg.norm(xy - np.asarray(p.pos[:2])) > radius + _footprint(p) + _GAP
               for p in placed):
            return xy
    return None


def _drop_above(placed_new: PlacedObject, placed: list[PlacedObject]) -> PlacedObject:
    """Lifts a placed object above every object whose footprint overlaps its own."""
    r = _footprint(placed_new)
    top = None
    for p in placed:
        if np.linalg.norm(np.asarray(placed_new.pos[:2]) - p.pos[:2]) < r + _footprint(p) + _GAP:
            z = _z_range(p)[1]
            top = z if top is None else max(top, z)
    if top is None:
        return placed_new
    low = _z_range(placed_new)[0]
    return _moved(placed_new, (0.0, 0.0, top + 0.002 - low))


def _closest(model, data, i, others) -> tuple[float, np.ndarray]:
    """Distance from object i to the nearest of ``others`` and the vector between them."""
    best, vec = np.inf, np.zeros(3)
    fromto = np.zeros(6)
    for j in others:
        for a in _body_geoms(model, i + 1):
            for b in _body_geoms(model, j + 1):
                dist = mujoco.mj_geomDistance(model, data, int(a), int(b), 0.5, fromto)
                if dist < best:
                    best, vec = dist, fromto[3:] - fromto[:3]
    return float(best), vec


def _touch(objects: list[PlacedObject], index: int, anchor: int, table_half) -> PlacedObject:
    """Slides object ``index`` along the table until it (nearly) touches another object.

    Each step moves it horizontally by the current distance less 0.1 mm along the
    horizontal part of the closest-point vector (towards ``anchor`` where that vector is
    mostly vertical): a move shorter than the distance cannot cause interpenetration.
    """
    objects = list(objects)
    others = [j for j in range(len(objects)) if j != index]
    for _ in range(60):
        model = build_model(SceneSpec(tuple(objects), table_half_size=table_half))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        dist, vec = _closest(model, data, index, others)
        if dist < 0.0003:
            break
        horizontal = np.array([vec[0], vec[1], 0.0])
        if np.linalg.norm(horizontal) < 0.3 * np.linalg.norm(vec):
            horizontal = np.array([*(np.asarray(objects[anchor].pos[:2])
                                     - objects[index].pos[:2]), 0.0])
        if np.linalg.norm(horizontal) < 1e-9:
            break
        step = (dist - 0.0001) * horizontal / np.linalg.norm(horizontal)
        objects[index] = _moved(objects[index], step)
    return objects[index]


def _touching_gaps(scene: SceneSpec) -> list[float]:
    """Each object's distance to its nearest other object."""
    model = build_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n = len(scene.objects)
    return [_closest(model, data, i, [j for j in range(n) if j != i])[0] for i in range(n)]


def sample_scene(
    key,
    *,
    layout: str = "single",
    families=None,
    camera: CameraSpec = _DEFAULT_CAMERA,
    num_objects: int | None = None,
    table_height: float = 0.0,
    settle_time: float = 0.8,
) -> SceneSpec:
    """Samples a tabletop scene whose objects rest on the table (deterministic in ``key``).

    Args:
      key: JAX PRNG key.
      layout: one of :data:`LAYOUTS`.
      families: family names to draw from (uniformly); None = all of ``FAMILIES``. For
        ``stacked`` the base is drawn from the given families that are in
        :data:`STACK_BASE_FAMILIES` (else from that list) and the top from the rest.
      camera: the scene's depth camera.
      num_objects: number of objects; default drawn from the layout's range (single 1,
        cluttered 3-6, very_cluttered 7-10, touching 2-4, stacked 2).
      table_height: z of the table top.
      settle_time: simulated seconds of settling in MuJoCo C (0 = no settling).

    Returns:
      The settled :class:`SceneSpec`.

    Raises:
      ValueError: unknown layout or family, bad ``num_objects``.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; known: {', '.join(LAYOUTS)}")
    families = _check_families(families)
    if not isinstance(camera, CameraSpec):
        raise TypeError(f"camera must be a CameraSpec, got {type(camera).__name__}")
    rng = numpy_rng(key)
    lo, hi = _COUNTS[layout]
    if num_objects is None:
        num_objects = int(rng.integers(lo, hi + 1))
    elif not isinstance(num_objects, int | np.integer) or num_objects < 1:
        raise ValueError(f"num_objects must be a positive int, got {num_objects!r}")
    elif layout == "single" and num_objects != 1:
        raise ValueError(f"layout 'single' takes num_objects=1, got {num_objects}")
    elif layout in ("stacked", "touching") and num_objects < 2:
        raise ValueError(f"layout {layout!r} needs num_objects >= 2, got {num_objects}")
    table_half = (0.5, 0.5)
    region = _REGION[layout]

    def draw(name_pool, index):
        fam = name_pool[int(rng.integers(len(name_pool)))]
        return make_object(fam, rng, name=f"{fam}{index}")

    placed: list[PlacedObject] = []
    if layout == "stacked":
        bases = tuple(f for f in families if f in STACK_BASE_FAMILIES) or STACK_BASE_FAMILIES
        tops = tuple(f for f in families if f in STACK_TOP_FAMILIES) or (
            tuple(f for f in families if f not in bases) or STACK_TOP_FAMILIES)
        base = rest_pose(draw(bases, 0), rng, xy=rng.uniform(-0.03, 0.03, 2),
                         table_height=table_height, pose_index=0)
        top_obj = draw(tops, 1)
        offset = rng.uniform(-0.3, 0.3, 2) * min(_footprint(base), 0.03)
        top = rest_pose(top_obj, rng, xy=np.asarray(base.pos[:2]) + offset,
                        table_height=table_height, pose_index=0)
        placed = [base, _drop_above(top, [base])]
    for index in range(len(placed), num_objects):
        obj = draw(families, index)
        trial = rest_pose(obj, rng, table_height=table_height)
        if layout == "touching" and placed:
            new = None
            for _ in range(48):  # a side of some earlier object that is free
                anchor = int(rng.integers(len(placed)))
                ax, ay = placed[anchor].pos[:2]
                a = float(rng.uniform(0, 2 * np.pi))
                if math.hypot(ax, ay) > 0.03:  # keep the group near the centre of the view
                    a = math.atan2(-ay, -ax) + float(rng.uniform(-0.5, 0.5)) * np.pi
                d = _footprint(trial) + _footprint(placed[anchor]) + 0.01
                xy = np.asarray(placed[anchor].pos[:2]) + d * np.array([math.cos(a),
                                                                          math.sin(a)])
                if all(np.linalg.norm(xy - np.asarray(p.pos[:2])) > _footprint(trial)
                       + _footprint(p) + _GAP for p in placed):
                    new = _moved(trial, (xy[0] - trial.pos[0], xy[1] - trial.pos[1], 0.0))
                    break
            if new is None:
                raise RuntimeError("no free side found for a touching object")
            placed.append(new)
            placed[-1] = _touch(placed, len(placed) - 1, anchor, table_half)
            continue
        xy = _free_spot(rng, placed, _footprint(trial), region)
        if xy is None:  # no free spot: drop it onto the pile
            xy = rng.uniform(-region, region, size=2)
            new = _moved(trial, (xy[0] - trial.pos[0], xy[1] - trial.pos[1], 0.0))
            new = _drop_above(new, placed)
        else:
            new = _moved(trial, (xy[0] - trial.pos[0], xy[1] - trial.pos[1], 0.0))
        placed.append(new)
    scene = SceneSpec(tuple(placed), table_height=table_height, table_half_size=table_half,
                      camera=camera)
    if settle_time > 0:
        scene = settle(scene, settle_time=settle_time)
        for _ in range(3 if layout == "touching" else 0):  # settling may part objects again
            gaps = _touching_gaps(scene)
            if max(gaps) < 0.0005:
                break
            objects = list(scene.objects)
            for i in np.argsort(gaps)[::-1]:
                if gaps[i] >= 0.0005:
                    objects[i] = _touch(objects, int(i), int(np.argsort(
                        [np.linalg.norm(np.asarray(p.pos) - objects[i].pos) if j != i
                         else np.inf for j, p in enumerate(objects)])[0]), table_half)
            scene = settle(dataclasses.replace(scene, objects=tuple(objects)),
                           settle_time=settle_time / 2)
    return scene


# ----------------------------------------------------------------------------- scene configs

SCENE_CONFIG_VERSION = 1

DEFAULT_SCENE_CONFIG: dict = {
    "format_version": SCENE_CONFIG_VERSION,
    "name": "default",
    "objects": [
        {"family": "mug", "seed": 0, "xy": [-0.07, 0.03], "yaw": 0.4, "pose_index": 0},
        {"family": "box", "seed": 1, "xy": [0.06, 0.05], "yaw": 1.1, "pose_index": 0},
        {"family": "cylinder", "seed": 2, "xy": [0.02, -0.07], "yaw": 0.0, "pose_index": 0},
    ],
    "camera": {"height": 120, "width": 160, "fovy": 45.0, "pos": [0.0, -0.35, 0.55],
               "lookat": [0.0, 0.0, 0.0]},
    "settle_time": 0.8,
}
"""The embedded demo scene (``configs/scenes/default.yaml`` holds the same)."""

_CONFIG_KEYS = {"format_version", "name", "layout", "families", "seed", "num_objects",
                "objects", "camera", "table_height", "settle_time", "description"}
_OBJECT_KEYS = {"family", "seed", "sizes", "xy", "yaw", "pose_index", "mass", "name"}


def scene_from_config(config: dict) -> SceneSpec:
    """Builds a scene from a config mapping (the YAML schema of ``configs/scenes``).

    Either ``layout`` (+ optional ``families``, ``seed``, ``num_objects``) for a sampled
    scene, or ``objects``: a list of ``{family, seed, sizes, xy, yaw, pose_index, mass}``
    placed explicitly (rest pose ``pose_index`` or drawn from ``seed``) and then settled.
    ``camera`` holds :class:`CameraSpec` fields; ``table_height`` and ``settle_time``
    (seconds, 0 = no settling) are optional.

    Raises:
      ValueError: unknown keys, both or neither of ``layout``/``objects``, bad values.
    """
    if not isinstance(config, dict):
        raise TypeError(f"scene config must be a mapping, got {type(config).__name__}")
    unknown = sorted(set(config) - _CONFIG_KEYS)
    if unknown:
        raise ValueError(f"unknown scene config key(s) {unknown}; known: {sorted(_CONFIG_KEYS)}")
    version = config.get("format_version", SCENE_CONFIG_VERSION)
    if version != SCENE_CONFIG_VERSION:
        raise ValueError(f"format_version must be {SCENE_CONFIG_VERSION}, got {version!r}")
    if ("layout" in config) == ("objects" in config):
        raise ValueError("scene config needs exactly one of 'layout' and 'objects'")
    cam = dict(config.get("camera") or {})
    fields = {f.name for f in dataclasses.fields(CameraSpec)}
    if set(cam) - fields:
        raise ValueError(f"unknown camera key(s) {sorted(set(cam) - fields)}; known: "
                         f"{sorted(fields)}")
    for k in ("pos", "lookat", "up"):
        if k in cam:
            cam[k] = tuple(float(v) for v in cam[k])
    camera = CameraSpec(**cam)
    table_height = float(config.get("table_height", 0.0))
    settle_time = float(config.get("settle_time", 0.8))
    if "layout" in config:
        return sample_scene(
            jax.random.key(int(config.get("seed", 0))), layout=config["layout"],
            families=config.get("families"), camera=camera,
            num_objects=config.get("num_objects"), table_height=table_height,
            settle_time=settle_time,
        )
    entries = config["objects"]
    if not isinstance(entries, list) or not entries:
        raise ValueError("scene config 'objects' must be a non-empty list")
    placed = []
    for index, entry in enumerate(entries):
        if not isinstance(entry, dict) or "family" not in entry:
            raise ValueError(f"objects[{index}] must be a mapping with a 'family'")
        bad = sorted(set(entry) - _OBJECT_KEYS)
        if bad:
            raise ValueError(f"objects[{index}]: unknown key(s) {bad}; known: "
                             f"{sorted(_OBJECT_KEYS)}")
        rng = np.random.default_rng(int(entry.get("seed", index)))
        overrides = dict(entry.get("sizes") or {})
        if "mass" in entry:
            overrides["mass"] = float(entry["mass"])
        obj = make_object(entry["family"], rng, name=str(entry.get("name", entry["family"]
                                                                    + str(index))), **overrides)
        new = rest_pose(obj, rng, xy=tuple(entry.get("xy", (0.0, 0.0))), yaw=entry.get("yaw"),
                        table_height=table_height, pose_index=entry.get("pose_index"))
        placed.append(_drop_above(new, placed))
    scene = SceneSpec(tuple(placed), table_height=table_height, camera=camera)
    if interpenetration(scene) > 0.0:
        raise ValueError("scene config places objects that interpenetrate; move them apart")
    if settle_time > 0:
        scene = settle(scene, settle_time=settle_time)
    return scene


def load_scene_config(path) -> SceneSpec:
    """Reads a scene YAML (see :func:`scene_from_config`) and builds the settled scene.

    Args:
      path: a ``configs/scenes/*.yaml`` file.

    Returns:
      The :class:`SceneSpec`.
    """
    import pathlib

    import yaml

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scene config not found: {path}")
    with open(path) as f:
        config = yaml.safe_load(f)
    try:
        return scene_from_config(config)
    except (ValueError, TypeError) as e:
        raise ValueError(f"{path}: {e}") from e


@functools.lru_cache(maxsize=1)
def default_scene() -> SceneSpec:
    """The embedded demo scene (:data:`DEFAULT_SCENE_CONFIG`), settled."""
    return scene_from_config(DEFAULT_SCENE_CONFIG)
