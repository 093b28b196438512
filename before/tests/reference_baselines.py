"""Plain NumPy references of the baseline planners (same algorithms, loops allowed), and an
analytic depth renderer of boxes on a table for the tests.

The random draws (Gumbel noise, RANSAC triples) are taken from ``jax.random`` with the same
key as the JAX planners, so that both sides see the same samples; everything else is NumPy.
"""

from __future__ import annotations

import math

import jax
import numpy as np

# ---------------------------------------------------------------------------------------------
# Analytic scenes


def look_down_pose(height: float, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    """World-from-camera pose of a camera at (x, y, height) looking straight down."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    pose[:3, 3] = [x, y, height]
    return pose


def render_boxes(pose, fx, fy, cx, cy, height, width, boxes, table_height=0.0,
                 table_half=None):
    """Depth ``[H, W]`` (and segmentation) of axis-aligned boxes on the plane z = table_height.

    ``boxes``: list of (centre (3,), half sizes (3,)); ray casting with the slab method.
    Pixels that miss everything (outside ``table_half`` if given) get depth 0, id -1.
    """
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    rays_c = np.stack([(cols - cx) / fx, (rows - cy) / fy, np.ones_like(rows, float)], -1)
    rot, origin = pose[:3, :3], pose[:3, 3]
    rays = rays_c @ rot.T  # world directions, scaled so that t = camera depth
    depth = np.full((height, width), np.inf)
    seg = np.full((height, width), -1, np.int32)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = (table_height - origin[2]) / rays[..., 2]
        hit = t_table > 0
        if table_half is not None:
            p = origin + t_table[..., None] * rays
            hit &= (np.abs(p[..., 0]) <= table_half[0]) & (np.abs(p[..., 1]) <= table_half[1])
        depth = np.where(hit, t_table, depth)
        seg = np.where(hit, 0, seg)
        for i, (centre, half) in enumerate(boxes):
            lo = np.asarray(centre) - np.asarray(half)
            hi = np.asarray(centre) + np.asarray(half)
            t1 = (lo - origin) / rays
            t2 = (hi - origin) / rays
            tmin = np.max(np.minimum(t1, t2), -1)
            tmax = np.min(np.maximum(t1, t2), -1)
            box_hit = (tmax >= tmin) & (tmin > 0) & (tmin < depth)
            depth = np.where(box_hit, tmin, depth)
            seg = np.where(box_hit, i + 1, seg)
    depth = np.where(np.isfinite(depth), depth, 0.0)
    return depth.astype(np.float32), seg


def box_surface_cloud(centre, half, spacing=0.004):
    """Points and outward normals sampled on all six faces of an axis-aligned box."""
    pts, nrm = [], []
    centre = np.asarray(centre, float)
    half = np.asarray(half, float)
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        g0 = np.arange(-half[others[0]], half[others[0]] + 1e-9, spacing)
        g1 = np.arange(-half[others[1]], half[others[1]] + 1e-9, spacing)
        a, b = np.meshgrid(g0[1:-1], g1[1:-1], indexing="ij")
        for sign in (-1.0, 1.0):
            p = np.zeros((a.size, 3))
            p[:, others[0]] = a.ravel()
            p[:, others[1]] = b.ravel()
            p[:, axis] = sign * half[axis]
            n = np.zeros_like(p)
            n[:, axis] = sign
            pts.append(p + centre)
            nrm.append(n)
    return np.concatenate(pts).astype(np.float32), np.concatenate(nrm).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# Shared pieces


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a rotation matrix."""
    tr = np.trace(r)
    diag = [1 + tr, 1 + r[0, 0] - r[1, 1] - r[2, 2], 1 - r[0, 0] + r[1, 1] - r[2, 2],
            1 - r[0, 0] - r[1, 1] + r[2, 2]]
    k = int(np.argmax(diag))
    if k == 0:
        q = [1 + tr, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]
    elif k == 1:
        q = [r[2, 1] - r[1, 2], diag[1], r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]
    elif k == 2:
        q = [r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], diag[2], r[1, 2] + r[2, 1]]
    else:
        q = [r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], diag[3]]
    q = np.asarray(q) / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def grasp_frame(approach, closing):
    """Columns (x, y, z): z = approach, x = closing orthogonalised, y = z x x."""
    z = approach / np.linalg.norm(approach)
    x = closing - np.dot(closing, z) * z
    if np.dot(x, x) < 1e-10:
        alt = np.array([0.0, 1.0, 0.0]) if abs(z[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        x = alt - np.dot(alt, z) * z
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], -1)


def gripper_box_corners(gripper, open_width):
    """Corners (8, 3) of the gripper's bounding box in the grasp frame."""
    hx = max(open_width / 2 + gripper.finger_thickness, gripper.palm_size[0] / 2)
    hy = max(gripper.pad_width, gripper.palm_size[1]) / 2
    z_tip = gripper.pad_height / 2
    z_back = z_tip - gripper.finger_depth - gripper.palm_size[2]
    return np.array([[sx * hx, sy * hy, z_tip if sz else z_back]
                     for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])


def select_top(score, valid, k):
    """Indices of the k best valid candidates, ties by index (like lax.top_k)."""
    s = np.where(valid, score, -np.inf)
    return np.argsort(-s, kind="stable")[:k]


def gumbel_order(key, mask, k):
    """The k indices the JAX sampler draws (same Gumbel noise), and their ok flags."""
    noise = np.asarray(jax.random.gumbel(key, mask.shape))
    logits = np.where(mask, noise, -np.inf)
    idx = np.argsort(-logits, kind="stable")[:k]
    ok = np.isfinite(logits[idx])
    if k > mask.size:
        idx = np.concatenate([idx, np.full(k - mask.size, mask.size - 1)])
        ok = np.concatenate([ok, np.zeros(k - mask.size, bool)])
    return idx, ok


# ---------------------------------------------------------------------------------------------
# PCA planner


def pca_plan(points, valid, table_normal, table_height, *, config, gripper,
             top_down_weight=0.1, theta0=0.0):
    """Reference PCA planner on one cloud; returns dict of K grasps (rotation matrices)."""
    points = np.asarray(points, np.float64)
    valid = np.asarray(valid, bool) & np.all(np.isfinite(points), -1)
    normal = np.asarray(table_normal, float) / np.linalg.norm(table_normal)
    pts = points[valid]
    count = len(pts)
    centroid = pts.mean(0) if count else np.zeros(3)
    centred = pts - centroid
    cov = centred.T @ centred / max(count, 1)
    _, evecs = np.linalg.eigh(cov)
    axis = evecs[:, 2]
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    down = -normal
    u = down - np.dot(down, axis) * axis
    if np.dot(u, u) < 1e-8:
        helper = np.array([0.0, 1.0, 0.0]) if abs(axis[0]) > 0.9 else np.array([1.0, 0, 0])
        u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    r = config.num_rotations
    shadow = []
    for p in centred:
        above = max(np.dot(p + centroid, normal) - table_height, 0.0)
        shadow.append(p - above * normal)
    sets = np.concatenate([centred, np.array(shadow).reshape(-1, 3)]) \
        if config.complete_to_table else centred
    out = {k: [] for k in ("position", "rotation", "width", "score", "valid", "clearance")}
    for i in range(r):
        theta = theta0 + i * 2 * math.pi / r
        z = math.cos(theta) * u + math.sin(theta) * w
        x = np.cross(axis, z)
        rot = np.stack([x, axis, z], -1)
        if count:
            px, pz = sets @ x, sets @ z
            lo_x, hi_x, lo_z, hi_z = px.min(), px.max(), pz.min(), pz.max()
        else:
            lo_x, hi_x, lo_z, hi_z = 1e9, -1e9, 1e9, -1e9
        width = max(hi_x - lo_x, 0.0)
        along = min(0.5 * (lo_z + hi_z), lo_z + gripper.finger_depth - gripper.pad_height / 2)
        base = centroid + 0.5 * (lo_x + hi_x) * x
        descent = np.dot(z, down)
        if descent > 0.1:
            lift = (np.dot(base, normal) - table_height - config.table_clearance) / descent \
                - gripper.pad_height / 2
            along = min(along, lift)
        pos = base + along * z
        open_width = width + config.width_margin
        corners = gripper_box_corners(gripper, open_width) @ rot.T + pos
        clearance = np.min(corners @ normal) - table_height
        clear = clearance >= 0
        score = float(clear) + top_down_weight * np.dot(z, down)
        ok = (open_width <= gripper.max_width) and (width >= gripper.min_width) and \
            count >= config.min_points
        if config.reject_table_collisions:
            ok = ok and clear
        for key, val in zip(out, (pos, rot, width, score, ok, clearance)):
            out[key].append(val)
    out = {k: np.asarray(v) for k, v in out.items()}
    top = select_top(out["score"], out["valid"], config.num_grasps)
    res = {k: v[top] for k, v in out.items()}
    res["score"] = np.where(res["valid"], res["score"], -np.inf)
    res["axis"] = axis
    res["centroid"] = centroid
    return res


# ---------------------------------------------------------------------------------------------
# Antipodal sampler


def depth_edges(depth, threshold, window=2):
    """Near-side edges, outward 2D normals (dv, du) and reading mask of one image."""
    h, w = depth.shape
    ok = np.isfinite(depth) & (depth > 0)
    d = np.where(ok, depth, 0.0).astype(np.float64)
    edge = np.zeros((h, w), bool)
    normal = np.zeros((h, w, 2))
    for v in range(h):
        for u in range(w):
            if not ok[v, u]:
                continue
            nb = [(v, u + 1), (v, u - 1), (v + 1, u), (v - 1, u)]
            if not all(0 <= a < h and 0 <= b < w and ok[a, b] for a, b in nb):
                continue
            gu = 0.5 * (d[v, u + 1] - d[v, u - 1])
            gv = 0.5 * (d[v + 1, u] - d[v - 1, u])
            norm = math.hypot(gv, gu)
            if norm <= 1e-6:
                continue
            n = np.array([gv, gu]) / norm
            qv, qu = v + int(np.round(n[0])), u + int(np.round(n[1]))
            if not (0 <= qv < h and 0 <= qu < w) or not ok[qv, qu]:
                continue
            if d[qv, qu] - d[v, u] > threshold:
                edge[v, u] = True
                normal[v, u] = n
    smooth = np.zeros_like(normal)
    for v, u in zip(*np.nonzero(edge)):
        total = np.zeros(2)
        for a in range(max(v - window, 0), min(v + window + 1, h)):
            for b in range(max(u - window, 0), min(u + window + 1, w)):
                total += normal[a, b]  # zero off the edges
        norm = np.linalg.norm(total)
        mean = total / norm if norm > 1e-6 else np.zeros(2)
        smooth[v, u] = mean if np.dot(mean, normal[v, u]) >= 0.5 else normal[v, u]
    return edge, smooth, ok


def antipodal_depth(depth, fx, fy, cx, cy, pose, key, *, config, gripper, seg=None,
                    antipodality_weight=1.0, width_weight=0.0):
    """Reference antipodal sampler on one depth image; grasps in the world frame."""
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    edge, normal, ok = depth_edges(depth, config.depth_jump_threshold, config.normal_window)
    d = np.where(ok, depth, 0.0)
    if seg is not None:
        edge &= np.asarray(seg) >= 1
    kk = config.num_candidates
    idx, drawn = gumbel_order(key, edge.reshape(-1), kk)
    f = 0.5 * (fx + fy)
    alpha = math.atan(config.friction_coef)
    rows = {k: [] for k in ("position", "rotation", "width", "score", "valid", "pixels")}
    for i, flat in enumerate(idx):
        v1, u1 = divmod(int(flat), w)
        n1, d1 = normal[v1, u1], d[v1, u1]
        max_px = gripper.max_width * f / max(d1, 1e-6) + 2.0
        found, v2, u2 = False, v1, u1
        for s in range(1, config.max_march_steps + 1):
            iv = int(np.round(v1 - s * n1[0]))
            iu = int(np.round(u1 - s * n1[1]))
            if 0 <= iv < h and 0 <= iu < w and s >= config.min_march_pixels and s <= max_px \
                    and edge[iv, iu]:
                found, v2, u2 = True, iv, iu
                break
        n2, d2 = normal[v2, u2], d[v2, u2]
        line = np.array([v1 - v2, u1 - u2], float)
        line = line / np.linalg.norm(line) if np.linalg.norm(line) > 0 else line
        b1 = math.acos(np.clip(np.dot(n1, line), -1 + 1e-6, 1 - 1e-6))
        b2 = math.acos(np.clip(-np.dot(n2, line), -1 + 1e-6, 1 - 1e-6))
        x1 = np.array([(u1 - cx) * d1 / fx, (v1 - cy) * d1 / fy, d1])
        x2 = np.array([(u2 - cx) * d2 / fx, (v2 - cy) * d2 / fy, d2])
        width = np.linalg.norm((x2 - x1)[:2]) + 0.5 * (d1 + d2) / f

        def outside(v, u, n, dd):
            reach = 1.0 + np.round((0.5 * config.width_margin + 0.5 * gripper.finger_thickness)
                                   * f / max(dd, 1e-6))
            ov, ou = int(np.round(v + reach * n[0])), int(np.round(u + reach * n[1]))
            ins = 0 <= ov < h and 0 <= ou < w
            ov, ou = min(max(ov, 0), h - 1), min(max(ou, 0), w - 1)
            return (d[ov, ou] if ok[ov, ou] else 1e9), ins

        out1, ins1 = outside(v1, u1, n1, d1)
        out2, ins2 = outside(v2, u2, n2, d2)
        deeper = max(d1, d2)
        z_c = min(deeper + config.grasp_depth,
                  min(out1, out2) - config.finger_clearance - gripper.pad_height / 2)
        pos_c = np.array([(x1[0] + x2[0]) / 2, (x1[1] + x2[1]) / 2, z_c])
        rot_c = grasp_frame(np.array([0.0, 0.0, 1.0]), x2 - x1)
        valid = bool(drawn[i] and found and b1 <= alpha and b2 <= alpha and ins1 and ins2
                     and d2 > 0 and gripper.min_width <= width
                     and width + config.width_margin <= gripper.max_width
                     and z_c >= deeper + config.min_grasp_depth)
        score = antipodality_weight * (alpha - max(b1, b2)) / alpha \
            - width_weight * width / gripper.max_width
        rows["position"].append(pose[:3, :3] @ pos_c + pose[:3, 3])
        rows["rotation"].append(pose[:3, :3] @ rot_c)
        rows["width"].append(width)
        rows["score"].append(score)
        rows["valid"].append(valid)
        rows["pixels"].append([[v1, u1], [v2, u2]])
    rows = {k: np.asarray(v) for k, v in rows.items()}
    top = select_top(rows["score"], rows["valid"], config.num_grasps)
    return {k: v[top] for k, v in rows.items()}


def antipodal_cloud(points, normals, valid, key, *, config, gripper, antipodality_weight=1.0,
                    width_weight=0.0):
    """Reference antipodal sampler on one cloud with outward normals."""
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    usable = np.asarray(valid, bool) & (np.sum(normals ** 2, -1) > 0.5)
    nrm = normals / np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
    kk = config.num_candidates
    idx1, drawn = gumbel_order(key, usable, kk)
    alpha = math.atan(config.friction_coef)
    rows = {k: [] for k in ("position", "rotation", "width", "score", "valid", "pair")}
    for i, a in enumerate(idx1):
        p1, n1 = points[a], nrm[a]
        best, best_perp = None, np.inf
        for j in np.flatnonzero(usable):
            rel = points[j] - p1
            t = -np.dot(rel, n1)
            perp = np.linalg.norm(rel + t * n1)
            if np.dot(nrm[j], n1) < 0 and 1e-4 < t <= gripper.max_width + config.line_radius \
                    and perp <= config.line_radius and perp < best_perp:
                best, best_perp = j, perp
        b = a if best is None else best
        p2, n2 = points[b], nrm[b]
        line = p1 - p2
        line = line / np.linalg.norm(line) if np.linalg.norm(line) > 0 else line
        b1 = math.acos(np.clip(np.dot(n1, line), -1 + 1e-6, 1 - 1e-6))
        b2 = math.acos(np.clip(-np.dot(n2, line), -1 + 1e-6, 1 - 1e-6))
        width = np.linalg.norm(p2 - p1)
        xdir = (p2 - p1) / max(width, 1e-12)
        app = np.asarray(config.approach, float)
        zdir = app - np.dot(app, xdir) * xdir
        if np.dot(zdir, zdir) <= 1e-8:
            zdir = np.cross(xdir, [0.0, 1.0, 0.0])
        rot = grasp_frame(zdir, xdir)
        valid = bool(drawn[i] and best is not None and b1 <= alpha and b2 <= alpha
                     and gripper.min_width <= width
                     and width + config.width_margin <= gripper.max_width)
        score = antipodality_weight * (alpha - max(b1, b2)) / alpha \
            - width_weight * width / gripper.max_width
        for key_, val in zip(rows, ((p1 + p2) / 2, rot, width, score, valid, [a, b])):
            rows[key_].append(val)
    rows = {k: np.asarray(v) for k, v in rows.items()}
    top = select_top(rows["score"], rows["valid"], config.num_grasps)
    return {k: v[top] for k, v in rows.items()}
