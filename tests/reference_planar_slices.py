"""Plain NumPy reference of the planar-slices planner (seed 002), for tests and benchmarks.

The same algorithm as ``jaxgrasp.planners.planar_slices`` written independently with NumPy
loops: dense depth (block mean, neighbour-averaging fill, normalised Gaussian), nearest
rotation onto a square canvas, the banded column search (a loop over the offsets k), scalar
evaluation of a planar grasp, and the pair score J_G with its pose.
"""

from __future__ import annotations

import math

import numpy as np

# --------------------------------------------------------------------------- dense depth


def downsample(depth, factor):
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0)
    if factor == 1:
        return d.astype(np.float64), valid
    height, width = depth.shape
    h, w = -(-height // factor), -(-width // factor)
    out = np.zeros((h, w))
    ok = np.zeros((h, w), bool)
    for r in range(h):
        for c in range(w):
            block_d = d[r * factor:(r + 1) * factor, c * factor:(c + 1) * factor]
            block_v = valid[r * factor:(r + 1) * factor, c * factor:(c + 1) * factor]
            count = block_v.sum()
            if 2 * count >= factor * factor:
                ok[r, c] = True
                out[r, c] = block_d[block_v].mean()
    return out, ok


def fill_holes(depth, valid, iterations):
    d = np.where(valid, depth, 0.0).astype(np.float64)
    known = valid.copy()
    h, w = d.shape
    for _ in range(iterations):
        pd = np.pad(d * known, 1)
        pk = np.pad(known.astype(np.float64), 1)
        total = sum(pd[a:a + h, b:b + w] for a in range(3) for b in range(3))
        count = sum(pk[a:a + h, b:b + w] for a in range(3) for b in range(3))
        grow = (~known) & (count > 0)
        d = np.where(grow, total / np.maximum(count, 1.0), d)
        known = known | grow
    background = np.max(np.where(known, d, 0.0))
    return np.where(known, d, background), known


def gaussian_smooth(depth, weight, sigma, radius):
    if radius == 0 or sigma <= 0:
        taps = np.array([1.0])
    else:
        x = np.arange(-radius, radius + 1)
        taps = np.exp(-0.5 * (x / sigma) ** 2)
        taps /= taps.sum()
    w = weight.astype(np.float64)
    h, wd = depth.shape
    r = len(taps) // 2

    def conv(img):
        p = np.pad(img, ((r, r), (0, 0)))
        img = sum(t * p[i:i + h] for i, t in enumerate(taps))
        p = np.pad(img, ((0, 0), (r, r)))
        return sum(t * p[:, i:i + wd] for i, t in enumerate(taps))

    num, den = conv(depth * w), conv(w)
    return np.where(den > 1e-6, num / np.where(den > 1e-6, den, 1.0), depth)


def dense_depth(depth, factor, iterations, sigma, radius):
    d, measured = downsample(np.asarray(depth, np.float64), factor)
    filled, known = fill_holes(d, measured, iterations)
    return gaussian_smooth(filled, known, sigma, radius), measured, known


def deproject(depth, fx, fy, cx, cy):
    h, w = depth.shape
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    return np.stack([(u - cx) * depth / fx, (v - cy) * depth / fy, depth], -1)


def normals(depth, fx, fy, cx, cy):
    """Central-difference normals towards the camera; valid needs the 4 neighbours inside."""
    pts = deproject(depth, fx, fy, cx, cy)
    h, w = depth.shape
    n = np.zeros_like(pts)
    valid = np.zeros((h, w), bool)
    for r in range(1, h - 1):
        for c in range(1, w - 1):
            du = pts[r, c + 1] - pts[r, c - 1]
            dv = pts[r + 1, c] - pts[r - 1, c]
            m = np.cross(du, dv)
            if np.dot(m, pts[r, c]) > 0:
                m = -m
            norm = np.linalg.norm(m)
            if norm > 1e-6 and depth[r, c] > 0:
                n[r, c] = m / norm
                valid[r, c] = True
    return n, valid


def prepare(depth, fx, fy, cx, cy, cfg):
    """Dense map, points, normals, contact and measured masks at the working resolution."""
    f = cfg.downsample
    dense, measured, known = dense_depth(depth, f, cfg.fill_iterations, cfg.smooth_sigma,
                                         cfg.smooth_radius)
    dense = np.where(known, dense, dense.max())
    off = 0.5 * (f - 1)
    fx, fy, cx, cy = fx / f, fy / f, (cx - off) / f, (cy - off) / f
    pts = deproject(dense, fx, fy, cx, cy)
    nrm, nvalid = normals(dense, fx, fy, cx, cy)
    return dense, pts, nrm, measured & nvalid, measured


def canvas_side(h, w, canvas="full"):
    """The canvas side: the whole image's diagonal ("full") or max(h, w) ("inscribed")."""
    return int(math.ceil(math.hypot(h, w))) if canvas == "full" else int(max(h, w))


def rotate(dense, points, nrm, contact, measured, angles, canvas="full"):
    h, w = dense.shape
    size = canvas_side(h, w, canvas)
    centre = 0.5 * (size - 1)
    out = {k: [] for k in ("depth", "points", "normals", "contact", "hole")}
    for angle in angles:
        a = math.radians(angle)
        depth_c = np.zeros((size, size))
        pts_c = np.zeros((size, size, 3))
        nrm_c = np.zeros((size, size, 3))
        contact_c = np.zeros((size, size), bool)
        hole_c = np.zeros((size, size), bool)
        for r in range(size):
            for q in range(size):
                dr, dq = r - centre, q - centre
                sr = 0.5 * (h - 1) + math.cos(a) * dr - math.sin(a) * dq
                sc = 0.5 * (w - 1) + math.sin(a) * dr + math.cos(a) * dq
                ri, ci = int(math.floor(sr + 0.5)), int(math.floor(sc + 0.5))
                if 0 <= ri < h and 0 <= ci < w:
                    depth_c[r, q] = dense[ri, ci]
                    pts_c[r, q] = points[ri, ci]
                    nrm_c[r, q] = nrm[ri, ci]
                    contact_c[r, q] = contact[ri, ci]
                    hole_c[r, q] = not measured[ri, ci]
        for k, v in zip(out, (depth_c, pts_c, nrm_c, contact_c, hole_c)):
            out[k].append(v)
    return {k: np.stack(v) for k, v in out.items()}


# --------------------------------------------------------------------------- planar grasps


def features(theta, cfg, p_i, n_i, p_j, n_j, interior_min, holes, offset, contact_ok):
    """Vectorised planar-grasp features (NumPy broadcasting); mirrors the paper's f."""
    diff = p_j - p_i
    spread = np.sqrt(np.sum(diff * diff, -1))
    safe = np.where(spread > 1e-6, spread, 1.0)
    closing = diff / safe[..., None]
    align = np.minimum(-np.sum(n_i * closing, -1), np.sum(n_j * closing, -1))
    with np.errstate(invalid="ignore"):
        grasp_depth = np.where(np.isfinite(interior_min),
                               np.minimum(p_i[..., 2], p_j[..., 2]) - interior_min, -1.0)
    depth_ok = grasp_depth >= cfg.min_grasp_depth
    if cfg.deep_contacts == "wall":  # deeper than delta_max below the top: a wall's foot
        grasp_depth = np.minimum(grasp_depth, cfg.max_grasp_depth)
    spread_ok = spread >= cfg.min_spread
    dd, sd = cfg.desired_grasp_depth, cfg.desired_spread
    gd = np.where(depth_ok, grasp_depth, dd)
    f2 = np.where(depth_ok, np.minimum(gd / dd, dd / gd), 0.0)
    sp = np.where(spread_ok, spread, sd)
    f3 = np.where(spread_ok, np.minimum(sp / sd, sd / sp), 0.0)
    score = theta[0] * align + theta[1] * f2 + theta[2] * f3
    hole_ok = holes <= cfg.max_hole_fraction * np.maximum(offset - 1, 0)
    exists = contact_ok & depth_ok & spread_ok & hole_ok & (align >= cfg.min_normal_alignment)
    feasible = exists & (grasp_depth <= cfg.max_grasp_depth) & (spread <= cfg.max_spread)
    top = np.where(np.isfinite(interior_min), interior_min, 0.0)
    return dict(features=np.stack([align, f2, f3], -1), score=score, grasp_depth=grasp_depth,
                spread=spread, closing=closing, exists=exists, feasible=feasible, top=top)


def planar_search(theta, canvas, cfg):
    """Best partner of every start pixel: loop over offsets k, vectorised over pixels."""
    depth, pts, nrm = canvas["depth"], canvas["points"], canvas["normals"]
    contact, hole = canvas["contact"], canvas["hole"]
    a, size, _ = depth.shape
    best = np.full((a, size, size), -np.inf)
    best_k = np.zeros((a, size, size), np.int32)
    interior = np.full((a, size, size), np.inf)
    holes = np.zeros((a, size, size))
    for k in range(1, cfg.band + 1):
        if k >= 2:
            shifted = np.full((a, size, size), np.inf)
            shifted[:, : size - (k - 1)] = depth[:, k - 1:]
            interior = np.minimum(interior, shifted)
            hs = np.zeros((a, size, size))
            hs[:, : size - (k - 1)] = hole[:, k - 1:]
            holes = holes + hs
        pj = np.zeros_like(pts)
        nj = np.zeros_like(nrm)
        cj = np.zeros_like(contact)
        if k < size:
            pj[:, : size - k] = pts[:, k:]
            nj[:, : size - k] = nrm[:, k:]
            cj[:, : size - k] = contact[:, k:]
        f = features(theta, cfg, pts, nrm, pj, nj, interior, holes, k, contact & cj)
        better = f["feasible"] & (f["score"] > best)
        best = np.where(better, f["score"], best)
        best_k = np.where(better, k, best_k)
    return best, best_k


def evaluate_planar(theta, canvas, cfg, angle, column, row_i, row_j):
    """One planar grasp, scalar loops (dict of features; exists False outside the band)."""
    depth = canvas["depth"]
    size = depth.shape[1]
    k = row_j - row_i
    inside = 0 <= row_i and row_j < size and 0 <= column < size and 1 <= k <= cfg.band
    ri, rj = min(max(row_i, 0), size - 1), min(max(row_j, 0), size - 1)
    q = min(max(column, 0), size - 1)
    interior = np.inf
    holes = 0.0
    for m in range(1, k):
        r = ri + m
        if r < size:
            interior = min(interior, depth[angle, r, q])
            holes += float(canvas["hole"][angle, r, q])
    ok = inside and canvas["contact"][angle, ri, q] and canvas["contact"][angle, rj, q]
    f = features(theta, cfg, canvas["points"][angle, ri, q], canvas["normals"][angle, ri, q],
                 canvas["points"][angle, rj, q], canvas["normals"][angle, rj, q],
                 np.float64(interior), np.float64(holes), k, np.bool_(ok))
    f = {name: np.asarray(v) for name, v in f.items()}
    f["point_i"] = canvas["points"][angle, ri, q]
    f["point_j"] = canvas["points"][angle, rj, q]
    return f


# --------------------------------------------------------------------------- pairs


def pair_t(sep, cfg):
    t = list(np.linspace(0.0, 1.0, cfg.num_interior))
    if cfg.num_exterior:
        ext = cfg.exterior_length / (sep if sep > 1e-6 else 1.0)
        frac = np.arange(1, cfg.num_exterior + 1) / cfg.num_exterior
        t += list(1.0 + ext * frac) + list(-ext * frac)
    return np.asarray(t)


def score_pair(theta, discount_scale, canvas, cfg, mu, eta):
    """J_G (or -inf) and pose (camera frame) of one pair; mu/eta: dicts of planar grasps."""
    c_mu = 0.5 * (mu["point_i"] + mu["point_j"])
    c_eta = 0.5 * (eta["point_i"] + eta["point_j"])
    sep = np.linalg.norm(c_eta - c_mu)
    total = 0.0
    broken = False
    for n, t in enumerate(pair_t(sep, cfg)):
        def lerp(x, y, t=t):
            return x + t * (y - x)

        def rnd(x):
            return int(math.floor(x + 0.5))

        col = rnd(lerp(float(mu["column"]), float(eta["column"])))
        ri = rnd(lerp(float(mu["row_i"]), float(eta["row_i"])))
        rj = rnd(lerp(float(mu["row_j"]), float(eta["row_j"])))
        g = evaluate_planar(theta, canvas, cfg, int(mu["angle"]), col, ri, rj)
        if not g["exists"]:
            continue
        if n < cfg.num_interior and not g["feasible"]:
            broken = True
        delta = (abs(g["point_i"][2] - lerp(mu["point_i"][2], eta["point_i"][2]))
                 + abs(g["point_j"][2] - lerp(mu["point_j"][2], eta["point_j"][2]))
                 + abs(g["grasp_depth"] - lerp(mu["grasp_depth"], eta["grasp_depth"]))
                 + abs(g["spread"] - lerp(mu["spread"], eta["spread"])))
        total += float(g["score"]) / (1.0 + delta / max(discount_scale, 1e-6))
    closing = mu["closing"] + eta["closing"]
    closing = closing / np.linalg.norm(closing)
    normal = np.cross(closing, c_eta - c_mu)
    normal = normal / np.linalg.norm(normal)
    centre = 0.5 * (c_mu + c_eta)
    if np.dot(normal, centre) < 0:
        normal = -normal
    x = closing - np.dot(closing, normal) * normal
    x /= np.linalg.norm(x)
    rotation = np.stack([x, np.cross(normal, x), normal], -1)
    score = -np.inf if broken else total
    width = 0.5 * (float(mu["spread"]) + float(eta["spread"]))
    if cfg.placement == "contacts":
        return dict(score=score, raw=total, position=centre - cfg.pad_standoff * normal,
                    rotation=rotation, width=width)
    top = min(float(g["top"]) for g in (mu, eta))
    floor = min(finger_floor(canvas, cfg, g) for g in (mu, eta))
    want = top + cfg.desired_grasp_depth
    if cfg.placement == "wrap":  # below the widest point: the interior pixels by the contacts
        edge = max(edge_depth(canvas, g) for g in (mu, eta))
        want = max(want, edge + cfg.wrap_margin)
        lowest = max(support_beside(canvas, cfg, g) for g in (mu, eta))
        if cfg.wrap_fraction > 0 and np.isfinite(lowest):
            want = max(want, top + cfg.wrap_fraction * (lowest - top) + cfg.wrap_margin)
    tip = min(want, top + cfg.max_grasp_depth - cfg.palm_margin, floor - cfg.floor_margin)
    if tip - top < cfg.min_enclosed:
        score = -np.inf
    # shortfall: the tips stop above min(want, the support beside the pair - floor_margin)
    support = max(support_beside(canvas, cfg, g) for g in (mu, eta))
    reachable = min(want, support - cfg.floor_margin) if np.isfinite(support) else want
    shortfall = max(reachable - tip, 0.0)
    if cfg.shortfall_scale > 0:
        score = score / (1.0 + shortfall / cfg.shortfall_scale)
    overwidth = max(width + 2 * cfg.width_margin - cfg.max_spread, 0.0)
    if cfg.overwidth_scale > 0:
        score = score / (1.0 + overwidth / cfg.overwidth_scale)
    target = centre.copy()
    target[2] = tip
    return dict(score=score, raw=total, position=target - cfg.pad_standoff * normal,
                rotation=rotation, width=min(width + 2 * cfg.width_margin, cfg.max_spread - 1e-4),
                shortfall=shortfall)


def edge_depth(canvas, g):
    """The deeper of the two interior pixels next to the contacts (the widest point)."""
    size = canvas["depth"].shape[1]
    ri, rj, q, a = int(g["row_i"]), int(g["row_j"]), int(g["column"]), int(g["angle"])
    inner_i, inner_j = min(max(ri + 1, 0), size - 1), min(max(rj - 1, 0), size - 1)
    return max(float(canvas["depth"][a, inner_i, q]), float(canvas["depth"][a, inner_j, q]))


def finger_floor(canvas, cfg, g):
    """Nearest depth under a finger (column pixels finger_gap..finger_reach outside i and
    j), or under the palm (pixels up to palm_reach outside) plus delta_max, the nearer."""
    size = canvas["depth"].shape[1]
    ri, rj, q, a = int(g["row_i"]), int(g["row_j"]), int(g["column"]), int(g["angle"])
    pixel = float(g["spread"]) / max(rj - ri, 1)
    finger = palm = np.inf
    for m in range(1, cfg.finger_pixels + 1):
        dist = m * pixel
        for r in (ri - m, rj + m):
            if not (0 <= r < size and canvas["depth"][a, r, q] > 0):
                continue
            d = float(canvas["depth"][a, r, q])
            if dist >= cfg.finger_gap and dist - pixel <= cfg.finger_reach:
                finger = min(finger, d)
            if dist - pixel <= cfg.palm_reach:
                palm = min(palm, d)
    return min(finger, palm + cfg.max_grasp_depth)


def support_beside(canvas, cfg, g):
    """Deepest depth within palm_reach outside i and j (the support beside the object), or
    -inf where none is on the canvas."""
    size = canvas["depth"].shape[1]
    ri, rj, q, a = int(g["row_i"]), int(g["row_j"]), int(g["column"]), int(g["angle"])
    pixel = float(g["spread"]) / max(rj - ri, 1)
    lowest = -np.inf
    for m in range(1, cfg.finger_pixels + 1):
        for r in (ri - m, rj + m):
            if (0 <= r < size and canvas["depth"][a, r, q] > 0
                    and m * pixel - pixel <= cfg.palm_reach):
                lowest = max(lowest, float(canvas["depth"][a, r, q]))
    return lowest


def rotate_fast(dense, points, nrm, contact, measured, angles, canvas="full"):
    """:func:`rotate` with NumPy index arrays instead of pixel loops (same result)."""
    h, w = dense.shape
    size = canvas_side(h, w, canvas)
    centre = 0.5 * (size - 1)
    dr, dq = np.meshgrid(np.arange(size) - centre, np.arange(size) - centre, indexing="ij")
    out = {k: [] for k in ("depth", "points", "normals", "contact", "hole")}
    for angle in angles:
        a = math.radians(angle)
        sr = 0.5 * (h - 1) + math.cos(a) * dr - math.sin(a) * dq
        sc = 0.5 * (w - 1) + math.sin(a) * dr + math.cos(a) * dq
        ri, ci = np.floor(sr + 0.5).astype(int), np.floor(sc + 0.5).astype(int)
        inside = (ri >= 0) & (ri < h) & (ci >= 0) & (ci < w)
        ri, ci = np.clip(ri, 0, h - 1), np.clip(ci, 0, w - 1)
        out["depth"].append(np.where(inside, dense[ri, ci], 0.0))
        out["points"].append(np.where(inside[..., None], points[ri, ci], 0.0))
        out["normals"].append(np.where(inside[..., None], nrm[ri, ci], 0.0))
        out["contact"].append(inside & contact[ri, ci])
        out["hole"].append(inside & ~measured[ri, ci])
    return {k: np.stack(v) for k, v in out.items()}


def normals_fast(depth, fx, fy, cx, cy):
    """:func:`normals` vectorised (same result), for the benchmark."""
    pts = deproject(depth, fx, fy, cx, cy)
    n = np.zeros_like(pts)
    du = pts[1:-1, 2:] - pts[1:-1, :-2]
    dv = pts[2:, 1:-1] - pts[:-2, 1:-1]
    m = np.cross(du, dv)
    flip = np.sum(m * pts[1:-1, 1:-1], -1, keepdims=True) > 0
    m = np.where(flip, -m, m)
    norm = np.linalg.norm(m, axis=-1, keepdims=True)
    ok = (norm[..., 0] > 1e-6) & (depth[1:-1, 1:-1] > 0)
    n[1:-1, 1:-1] = np.where(ok[..., None], m / np.where(norm > 1e-6, norm, 1.0), 0.0)
    valid = np.zeros(depth.shape, bool)
    valid[1:-1, 1:-1] = ok
    return n, valid


def downsample_fast(depth, factor):
    """:func:`downsample` vectorised (same result), for the benchmark."""
    valid = np.isfinite(depth) & (depth > 0)
    d = np.where(valid, depth, 0.0).astype(np.float64)
    if factor == 1:
        return d, valid
    height, width = depth.shape
    h, w = -(-height // factor), -(-width // factor)
    d = np.pad(d, ((0, h * factor - height), (0, w * factor - width)))
    v = np.pad(valid, ((0, h * factor - height), (0, w * factor - width))).astype(np.float64)
    total = d.reshape(h, factor, w, factor).sum((1, 3))
    count = v.reshape(h, factor, w, factor).sum((1, 3))
    ok = 2 * count >= factor * factor
    return np.where(ok, total / np.maximum(count, 1.0), 0.0), ok


def search_reference_fast(depth, fx, fy, cx, cy, cfg, theta):
    """The benchmark reference: vectorised NumPy of dense depth, rotation and the search."""
    f = cfg.downsample
    d, measured = downsample_fast(np.asarray(depth, np.float64), f)
    filled, known = fill_holes(d, measured, cfg.fill_iterations)
    dense = gaussian_smooth(filled, known, cfg.smooth_sigma, cfg.smooth_radius)
    dense = np.where(known, dense, dense.max())
    off = 0.5 * (f - 1)
    fx, fy, cx, cy = fx / f, fy / f, (cx - off) / f, (cy - off) / f
    pts = deproject(dense, fx, fy, cx, cy)
    nrm, nvalid = normals_fast(dense, fx, fy, cx, cy)
    canvas = rotate_fast(dense, pts, nrm, measured & nvalid, measured, cfg.angles,
                         cfg.canvas_kind())
    return planar_search(np.asarray(theta, np.float64), canvas, cfg)


def fill_lowest(depth, known, iterations):
    """Top-view hole filling: unknown cells take their deepest known 3x3 neighbour (loops)."""
    d = np.asarray(depth, np.float64).copy()
    k = np.asarray(known, bool).copy()
    h, w = d.shape
    for _ in range(max(iterations, 1)):
        new_d, new_k = d.copy(), k.copy()
        for r in range(h):
            for c in range(w):
                if k[r, c]:
                    continue
                vals = [d[rr, cc] for rr in range(r - 1, r + 2) for cc in range(c - 1, c + 2)
                        if 0 <= rr < h and 0 <= cc < w and k[rr, cc]]
                if vals:
                    new_d[r, c], new_k[r, c] = max(vals), True
        d, k = new_d, new_k
    return d, k


def inverse_cdf_draw(log_weight, u):
    """Plain-NumPy inverse-CDF draw (the pair stage's sampler): for each uniform u in (0, 1],
    the first index whose cumulative weight reaches u x the total. ``log_weight`` ``[n]`` (one
    distribution for every u) or ``[S, n]`` (one per row); -inf = weight 0."""
    log_weight = np.asarray(log_weight, np.float64)
    rows = (log_weight if log_weight.ndim == 2
            else np.broadcast_to(log_weight, (len(u), len(log_weight))))
    out = []
    for lw, x in zip(rows, np.asarray(u, np.float64)):
        finite = np.isfinite(lw)
        top = lw[finite].max() if finite.any() else 0.0
        cdf = np.cumsum(np.where(finite, np.exp(np.where(finite, lw, 0.0) - top), 0.0))
        out.append(min(int(np.sum(cdf < x * cdf[-1])), len(lw) - 1))
    return np.asarray(out)


# --------------------------------------------------------------------------- tilted views


def view_rotation(tilt_deg, azimuth_deg):
    """World-from-view rotation of a view tilted ``tilt_deg`` off world down towards the
    azimuth (written from the geometry, not the kernel's Rodrigues form): columns x_v, y_v,
    z_v with z_v = (cos az sin b, sin az sin b, -cos b), y_v the top view's -y turned with
    it about the horizontal axis perpendicular to the azimuth."""
    b, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    z = np.array([math.cos(a) * math.sin(b), math.sin(a) * math.sin(b), -math.cos(b)])
    axis = np.array([math.sin(a), -math.cos(a), 0.0])  # fixed by the tilt
    # the top view's x_v = world x and y_v = -world y, turned by b about ``axis``
    def turn(v):
        return (v * math.cos(b) + np.cross(axis, v) * math.sin(b)
                + axis * (axis @ v) * (1 - math.cos(b)))
    x, y = turn(np.array([1.0, 0.0, 0.0])), turn(np.array([0.0, -1.0, 0.0]))
    return np.stack([x, y, z], 1)


def bin_view(points_world, valid, rotation, res, size):
    """Orthographic binning (loops): view-frame points R^T p on a ``size`` grid centred on
    their mean, the nearest (smallest z_v) per cell; returns raw (z - near, 0 unseen),
    measured, x0, y0, near (= min z - 0.1)."""
    q = np.asarray(points_world, np.float64) @ np.asarray(rotation, np.float64)
    valid = np.asarray(valid, bool)
    cx, cy = q[valid, 0].mean(), q[valid, 1].mean()
    x0, y0 = cx - 0.5 * size * res, cy - 0.5 * size * res
    nearest = np.full((size, size), np.inf)
    for (r0, c0) in zip(*np.nonzero(valid)):
        x, y, z = q[r0, c0]
        col, row = int(math.floor((x - x0) / res)), int(math.floor((y - y0) / res))
        if 0 <= row < size and 0 <= col < size:
            nearest[row, col] = min(nearest[row, col], z)
    measured = np.isfinite(nearest)
    near = nearest[measured].min() - 0.1
    raw = np.where(measured, nearest - near, 0.0)
    return raw, measured, x0, y0, near


def shadow_top(depth, measured, eye, res, steps):
    """Top of the volume hidden from the camera above each top-view cell (loops; inf: the
    column is not in a shadow). See ``views.shadow_top``."""
    depth = np.asarray(depth, np.float64)
    measured = np.asarray(measured, bool)
    ex, ey, ez = (float(v) for v in eye)
    size = depth.shape[0]
    out = np.full((size, size), np.inf)
    for r in range(size):
        for c in range(size):
            x, y = (c + 0.5) * res, (r + 0.5) * res
            dist = np.hypot(ex - x, ey - y)
            if dist <= 0:
                continue
            ux, uy = (ex - x) / dist, (ey - y) / dist
            for k in range(1, steps + 1):
                s = k * res
                if s >= dist:
                    break
                cc, rr = int(np.floor((x + s * ux) / res)), int(np.floor((y + s * uy) / res))
                if not (0 <= rr < size and 0 <= cc < size) or (rr, cc) == (r, c):
                    continue
                if measured[rr, cc]:
                    out[r, c] = min(out[r, c], (depth[rr, cc] * dist - ez * s) / (dist - s))
    return out
