"""OpenCV/NumPy reference of the seed 000 quadtree planner (one image, plain loops).

The same algorithm as ``jaxgrasp.planners.quadtree``, written the straightforward way:
``cv2.connectedComponentsWithStats`` for the blob, ``cv2.floodFill`` for hole elimination,
``cv2.GaussianBlur`` and ``cv2.Sobel`` for the gradients, ``cv2.dilate``/``cv2.erode`` for the
shell, then a Python breadth-first quadtree with a per-window histogram, a per-point march
and a per-candidate collision check. Used by the tests and by the benchmark (speed-up).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

FIX = 4096
HALF = 2048


def _grey_theta(g: int) -> float:
    return (g - 0.5) * math.pi / 254.0


def _fixed(x: float, scale: int) -> int:
    return int(math.floor(x * scale + 0.5))


THETA = np.array([0.0] + [_grey_theta(g) for g in range(1, 255)] + [0.0])
COS2 = np.array([0] + [_fixed(math.cos(2 * _grey_theta(g)), FIX) for g in range(1, 255)] + [0])
SIN2 = np.array([0] + [_fixed(math.sin(2 * _grey_theta(g)), FIX) for g in range(1, 255)] + [0])
NX = np.array([_fixed(math.cos(THETA[g]), FIX) for g in range(256)])
NY = np.array([_fixed(math.sin(THETA[g]), FIX) for g in range(256)])


# ---------------------------------------------------------------------------- stage 1

def binarize(image: np.ndarray, threshold: int = 127) -> np.ndarray:
    if image.dtype == bool:
        return image.copy()
    _, out = cv2.threshold(image, threshold, 1, cv2.THRESH_BINARY)
    return out.astype(bool)


def largest_component(mask: np.ndarray) -> np.ndarray:
    """Largest 8-connected blob; ties: the component whose last raster pixel comes first."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(mask, bool)
    flat = labels.ravel()
    last = np.zeros(n, np.int64)
    np.maximum.at(last, flat, np.arange(flat.size))
    areas = stats[1:, cv2.CC_STAT_AREA]
    best_area = areas.max()
    ties = [i + 1 for i in range(n - 1) if areas[i] == best_area]
    best = min(ties, key=lambda i: last[i])
    return labels == best


def fill_holes(blob: np.ndarray) -> np.ndarray:
    """Negative, flood the background from the border (4-connected), add the holes back."""
    h, w = blob.shape
    negative = np.pad((~blob).astype(np.uint8) * 255, 1, constant_values=255)
    mask = np.zeros((h + 4, w + 4), np.uint8)
    cv2.floodFill(negative, mask, (0, 0), 128, flags=4)
    holes = negative[1:-1, 1:-1] == 255
    return blob | holes


def sobel(solid: np.ndarray):
    smooth = cv2.GaussianBlur(solid.astype(np.float32), (3, 3), 0,
                              borderType=cv2.BORDER_REFLECT_101)
    gx = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REFLECT_101)
    gy = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REFLECT_101)
    return gx, gy


def represent(image: np.ndarray, threshold: int = 127):
    """(final uint8, solid bool, orientation float32) of one image."""
    solid = fill_holes(largest_component(binarize(image, threshold)))
    gx, gy = sobel(solid)
    gx = np.where(gx == 0, np.float32(0), gx)
    gy = np.where(gy == 0, np.float32(0), gy)
    theta = np.arctan2(gy, gx).astype(np.float32)
    theta = np.where(theta < 0, theta + np.float32(np.pi), theta).astype(np.float32)
    theta = np.where(theta >= np.float32(np.pi), theta - np.float32(np.pi), theta)
    grey = 1 + np.clip(np.floor(theta * np.float32(254.0 / np.pi)), 0, 253)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    s8 = solid.astype(np.uint8)
    dil = cv2.dilate(s8, cross, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    ero = cv2.erode(s8, cross, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    shell = dil & ~ero
    final = np.where(shell, grey, np.where(solid, 255, 0)).astype(np.uint8)
    return final, solid, theta


# ---------------------------------------------------------------------------- stages 2-3

def _px(v: int) -> int:
    return (v + HALF) >> 12


class Reference:
    """The sampler on one final image (plain Python)."""

    def __init__(self, final: np.ndarray, solid: np.ndarray, *, max_opening_px=180,
                 min_opening_px=0, finger_thickness_px=20, pad_width_px=44,
                 finger_clearance_px=6, probe_steps=6, mu=0.5):
        self.final = final
        self.h, self.w = final.shape
        self.max_opening_px = max_opening_px
        self.min_opening_px = min_opening_px
        self.finger_thickness_px = finger_thickness_px
        self.pad_width_px = pad_width_px
        self.finger_clearance_px = finger_clearance_px
        self.probe_steps = probe_steps
        self.march_steps = max_opening_px + probe_steps + 4
        self.mu = mu
        rows, cols = np.nonzero(solid)
        if rows.size:
            self.bbox = (rows.min(), cols.min(), rows.max() - rows.min() + 1,
                         cols.max() - cols.min() + 1)
            self.centre = (rows.mean(), cols.mean())
        else:
            self.bbox = (0, 0, 0, 0)
            self.centre = (0.0, 0.0)
        self.area = rows.size
        self.size = max(0.5 * math.hypot(self.bbox[2], self.bbox[3]), 0.5)

    def value(self, r, c):
        if 0 <= r < self.h and 0 <= c < self.w:
            return int(self.final[r, c])
        return 0

    @staticmethod
    def is_shell(v):
        return 1 <= v <= 254

    def window(self, i, j, level):
        r0b, c0b, hb, wb = self.bbox
        return (r0b + ((i * hb) >> level), r0b + (((i + 1) * hb) >> level),
                c0b + ((j * wb) >> level), c0b + (((j + 1) * wb) >> level))

    def has_shell(self, r0, r1, c0, c1):
        win = self.final[r0:r1, c0:c1]
        return bool(np.any((win >= 1) & (win <= 254)))

    def sigma(self, r0, r1, c0, c1):
        win = self.final[r0:r1, c0:c1].ravel()
        hist = np.bincount(win, minlength=256)
        n = hist[1:255].sum()
        sc = float((hist * COS2).sum())
        ss = float((hist * SIN2).sum())
        res = min(math.hypot(sc, ss) / (max(n, 1) * FIX), 1.0)
        return 0.5 * math.sqrt(2.0 * (1.0 - res))

    def midline_points(self, r0, r1, c0, c1):
        """[(row, col) or None for the x-midline, the same for the y-midline]."""
        out = []
        mc = (c0 + c1 - 1) // 2
        pt = None
        for r in range(r0, r1):
            if self.is_shell(self.value(r, mc)):
                pt = (r, mc)
                break
        out.append(pt)
        mr = (r0 + r1 - 1) // 2
        pt = None
        for c in range(c0, c1):
            if self.is_shell(self.value(mr, c)):
                pt = (mr, c)
                break
        out.append(pt)
        return out

    def march(self, r, c, nx, ny, steps):
        out = []
        for k in range(steps):
            rr = _px(r * FIX + k * ny)
            cc = _px(c * FIX + k * nx)
            out.append((rr, cc, self.value(rr, cc)))
        return out

    def opposite(self, r, c):
        """(row2, col2, grey1, grey2) or None."""
        g1 = self.value(r, c)
        nx, ny = int(NX[g1]), int(NY[g1])

        def probe(sx):
            vals = [v for _, _, v in self.march(r, c, sx * nx, sx * ny, self.probe_steps)]
            k_in = next((k for k, v in enumerate(vals) if v == 255), None)
            k_out = next((k for k, v in enumerate(vals) if v == 0), None)
            if k_in is None:
                return None
            if k_out is not None and k_out < k_in:
                return None
            return k_in

        plus, minus = probe(1), probe(-1)
        if plus is None and minus is None:
            return None
        sense = 1 if plus is not None and (minus is None or plus <= minus) else -1
        path = self.march(r, c, sense * nx, sense * ny, self.march_steps)
        k_in = next((k for k, (_, _, v) in enumerate(path) if v == 255), None)
        if k_in is None:
            return None
        k_out = next((k for k in range(k_in + 1, len(path)) if path[k][2] != 255), None)
        if k_out is None:
            return None
        r2, c2, v2 = path[k_out]
        if self.is_shell(v2):
            return r2, c2, g1, v2
        pr, pc, _ = path[k_out - 1]
        side = self.value(pr, c2)
        if self.is_shell(side):
            return r2, c2, g1, side
        side = self.value(r2, pc)
        if self.is_shell(side):
            return r2, c2, g1, side
        return None

    def features(self, r1, c1, r2, c2, g1, g2):
        t1 = float(np.float32(THETA[g1]))
        t2 = float(np.float32(THETA[g2]))
        diff = abs(t1 - t2)
        theta_n = min(diff, math.pi - diff)
        dr, dc = r2 - r1, c2 - c1
        opening = math.hypot(dr, dc)
        er, ec = self.centre[0] - r1, self.centre[1] - c1
        dist = abs(dc * er - dr * ec) / opening if opening > 0 else math.hypot(er, ec)
        return theta_n, dist / self.size, opening

    def collides(self, r1, c1, r2, c2):
        dr = np.float32(r2 - r1)
        dc = np.float32(c2 - c1)
        norm = np.sqrt(dr * dr + dc * dc)
        inv = np.float32(1.0) / norm if norm > 0 else np.float32(0.0)
        uy = int(np.floor(dr * inv * np.float32(HALF) + np.float32(0.5)))
        ux = int(np.floor(dc * inv * np.float32(HALF) + np.float32(0.5)))
        half_pad = self.pad_width_px // 2
        a_range = range(self.finger_clearance_px,
                        self.finger_clearance_px + self.finger_thickness_px + 1)
        for (r, c, sign) in ((r1, c1, -1), (r2, c2, 1)):
            for a in a_range:
                for b in range(-half_pad, half_pad + 1):
                    rr = _px(r * FIX + 2 * (sign * a * uy + b * ux))
                    cc = _px(c * FIX + 2 * (sign * a * ux - b * uy))
                    if self.value(rr, cc) != 0:
                        return True
        return False

    def candidates(self, nodes, level, a, b, c):
        """Every candidate of one level, in the JAX order (node-major, x then y midline)."""
        out = []
        cone = math.atan(self.mu)
        for (i, j) in nodes:
            r0, r1, c0, c1 = self.window(i, j, level)
            empty = r1 <= r0 or c1 <= c0
            sig = self.sigma(r0, r1, c0, c1) if not empty else 0.0
            pts = self.midline_points(r0, r1, c0, c1) if not empty else [None, None]
            for pt in pts:
                cand = dict(point=pt, sigma_g=sig, found=False, feasible=False,
                            cost=math.inf)
                if pt is not None:
                    opp = self.opposite(*pt)
                    if opp is not None:
                        r2, c2, g1, g2 = opp
                        theta_n, d_cm, opening = self.features(pt[0], pt[1], r2, c2, g1, g2)
                        cost = a * sig + b * theta_n + c * d_cm
                        feasible = (theta_n <= cone + 1e-7
                                    and self.min_opening_px <= opening <= self.max_opening_px)
                        cand.update(found=True, contact2=(r2, c2), theta_n=theta_n,
                                    d_cm=d_cm, opening_px=opening, cost=cost,
                                    feasible=feasible)
                out.append(cand)
        return out

    def plan(self, *, a, b, c, max_cost=0.5, max_levels=10, max_nodes=1024):
        """Breadth-first quadtree; returns (best candidate or None, per-level stats)."""
        stats = []
        if self.area == 0:
            return None, stats
        nodes = [(0, 0)]
        best = None
        pixel_level = max(self.bbox[2], self.bbox[3])
        level = 0
        while True:
            level += 1
            children = []
            for (i, j) in nodes:
                for di, dj in ((0, 0), (0, 1), (1, 0), (1, 1)):
                    ci, cj = 2 * i + di, 2 * j + dj
                    if self.has_shell(*self.window(ci, cj, level)):
                        children.append((ci, cj))
            total = len(children)
            nodes = children[:max_nodes]
            cands = self.candidates(nodes, level, a, b, c)
            level_best = None
            for cand in cands:
                if not cand["feasible"]:
                    continue
                if level_best is not None and cand["cost"] >= level_best["cost"]:
                    continue
                if self.collides(*cand["point"], *cand["contact2"]):
                    continue
                level_best = cand
            best_cost = level_best["cost"] if level_best else math.inf
            stats.append(dict(level=level, nodes=min(total, max_nodes), best_cost=best_cost))
            if level_best is not None and (best is None or level_best["cost"] < best["cost"]):
                best = dict(level_best, level=level)
            if (best_cost < max_cost or (1 << level) >= pixel_level or level >= max_levels
                    or total == 0):
                break
        return best, stats


def plan_reference(image: np.ndarray, *, a, b, c, threshold=127, max_cost=0.5, max_levels=10,
                   max_nodes=1024, **kwargs):
    """The whole reference planner on one image: (best candidate or None, stats)."""
    final, solid, _ = represent(image, threshold)
    ref = Reference(final, solid, **kwargs)
    return ref.plan(a=a, b=b, c=c, max_cost=max_cost, max_levels=max_levels,
                    max_nodes=max_nodes)


__all__ = ["Reference", "plan_reference", "represent"]
