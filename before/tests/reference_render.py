"""A plain NumPy ray caster of SceneSpecs: the reference for jaxgrasp.scene.render.

Independent of MuJoCo and of the JAX renderer: it reads the geometry straight from the
SceneSpec (geom poses composed with the object poses), builds the pinhole rays from the
CameraSpec itself, and intersects boxes (slabs), spheres, capsules (cylinder side + two
spheres), cylinders (side + caps) and convex mesh pieces (half-space clipping against the
hull's facet planes) and the table box. Returns depth along the optical axis (0 = no hit)
and segmentation (-1 none, 0 table, i + 1 object i).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

TABLE_THICKNESS = 0.04


def quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def camera_rays(cam):
    """Origin [3] and world directions [H, W, 3] with unit optical-axis component."""
    f = 0.5 * cam.height / np.tan(np.deg2rad(cam.fovy) / 2)
    cx, cy = (cam.width - 1) / 2, (cam.height - 1) / 2
    pos = np.asarray(cam.pos, float)
    fwd = np.asarray(cam.lookat, float) - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(cam.up, float))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    v, u = np.meshgrid(np.arange(cam.height), np.arange(cam.width), indexing="ij")
    local = np.stack([(u - cx) / f, (v - cy) / f, np.ones(u.shape)], -1)
    return pos, local @ np.stack([right, down, fwd], 1).T


def _box(size, o, d):
    size = np.asarray(size)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-size - o) / d
        t2 = (size - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= np.maximum(tmin, 0)) & (tmin >= 0)
    return np.where(hit, tmin, np.inf)


def _sphere(r, o, d):
    a = np.sum(d * d, -1)
    b = np.sum(d * o, -1)
    c = np.sum(o * o, -1) - r * r
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0))
    t0, t1 = (-b - sq) / a, (-b + sq) / a
    t = np.where(t0 >= 0, t0, np.where(t1 >= 0, t1, np.inf))
    return np.where(disc >= 0, t, np.inf)


def _cyl_side(r, h, o, d):
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = d[..., 0] * o[..., 0] + d[..., 1] * o[..., 1]
    c = o[..., 0] ** 2 + o[..., 1] ** 2 - r * r
    disc = b * b - a * c
    sq = np.sqrt(np.maximum(disc, 0))
    best = np.full(a.shape, np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in ((-b - sq) / a, (-b + sq) / a):
            ok = (disc >= 0) & (a > 1e-12) & (t >= 0) & (np.abs(o[..., 2] + t * d[..., 2]) <= h)
            best = np.where(ok & (t < best), t, best)
    return best


def _cylinder(r, h, o, d):
    best = _cyl_side(r, h, o, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        for z in (-h, h):
            t = (z - o[..., 2]) / d[..., 2]
            p = o[..., :2] + t[..., None] * d[..., :2]
            ok = (t >= 0) & (np.sum(p * p, -1) <= r * r)
            best = np.where(ok & (t < best), t, best)
    return best


def _capsule(r, h, o, d):
    best = _cyl_side(r, h, o, d)
    for z in (-h, h):
        best = np.minimum(best, _sphere(r, o - np.array([0.0, 0.0, z]), d))
    return best


def _convex(vertices, o, d):
    eq = ConvexHull(np.asarray(vertices)).equations  # n . x + c <= 0 inside
    n, c = eq[:, :3], eq[:, 3]
    num = -(o @ n.T + c)  # [..., F]
    den = d @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    enter = np.where(den < 0, t, -np.inf).max(-1)
    leave = np.where(den > 0, t, np.inf).min(-1)
    parallel_out = np.any((np.abs(den) < 1e-15) & (num < 0), -1)
    hit = (enter <= leave) & (leave >= 0) & ~parallel_out & (enter >= 0)
    return np.where(hit, enter, np.inf)


def _intersect(kind, size, vertices, o, d):
    if kind == "box":
        return _box(size, o, d)
    if kind == "sphere":
        return _sphere(size[0], o, d)
    if kind == "capsule":
        return _capsule(size[0], size[1], o, d)
    if kind == "cylinder":
        return _cylinder(size[0], size[1], o, d)
    if kind == "mesh":
        return _convex(vertices, o, d)
    raise ValueError(kind)


def render_reference(scene):
    """(depth [H, W], segmentation [H, W]) of a SceneSpec by brute-force ray casting."""
    origin, dirs = camera_rays(scene.camera)
    depth = np.full(dirs.shape[:2], np.inf)
    seg = np.full(dirs.shape[:2], -1, np.int32)

    def add(kind, size, vertices, pos, rot, label):
        o = rot.T @ (origin - pos)
        d = dirs @ rot  # rows: R^T d
        t = _intersect(kind, size, vertices, np.broadcast_to(o, d.shape), d)
        closer = t < depth
        depth[closer] = t[closer]
        seg[closer] = label

    hx, hy = scene.table_half_size
    add("box", (hx, hy, TABLE_THICKNESS / 2), None,
        np.array([0.0, 0.0, scene.table_height - TABLE_THICKNESS / 2]), np.eye(3), 0)
    for i, placed in enumerate(scene.objects):
        r_body = quat_to_matrix(placed.quat)
        for g in placed.spec.geoms:
            pos = np.asarray(placed.pos) + r_body @ np.asarray(g.pos)
            rot = r_body @ quat_to_matrix(g.quat)
            add(g.kind, g.size, g.vertices, pos, rot, i + 1)
    depth = np.where(np.isfinite(depth), depth, 0.0)
    return depth.astype(np.float32), seg
