"""Checkout scenes: one item in 5 orientations (Table II) and cluttered / very cluttered piles
of 4-7 items, touching or stacked (Fig. 12, Table III).

Orientation k of a single item is the item's k-th stable resting pose (sorted by probability,
``jaxgrasp.scene.sampler.stable_poses``), cycled when an item has fewer than five, each at
its own yaw (k x 72 degrees plus a seeded jitter), so the five trials show the item on
different faces and headings. Cluttered scenes hold 4-5 items side by side with 2-6 mm
gaps or touching; very cluttered ones 5-7, closer and with one item stacked on another.
Scenes 0-4 of each kind hold as many items as the paper's Table III scenes
(:data:`PAPER_ITEM_COUNTS`: 21 cluttered and 29 very cluttered, 50 in all); further scenes
draw 4-5 and 5-7. The scenes are settled in MuJoCo C (``jaxgrasp.scene.sampler.settle``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxgrasp.checkout.items import ITEMS, Item
from jaxgrasp.scene.sampler import rest_pose, settle, stable_poses
from jaxgrasp.scene.spec import CameraSpec, PlacedObject, SceneSpec

__all__ = ["CLUTTER_KINDS", "PAPER_ITEM_COUNTS", "CheckoutScene", "clutter_scene", "single_scene"]

CLUTTER_KINDS = ("cluttered", "very_cluttered")
PAPER_ITEM_COUNTS = {"cluttered": (4, 4, 4, 5, 4), "very_cluttered": (6, 5, 5, 6, 7)}
"""Items in the paper's Table III scenes 1-5 of each kind (the denominators of its cells)."""
CAMERA = CameraSpec(height=240, width=320, fovy=45.0, pos=(0.0, -0.35, 0.55),
                    lookat=(0.0, 0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class CheckoutScene:
    """Items posed on the table: ``scene.objects[i]`` is ``items[i]``."""

    name: str
    items: tuple[Item, ...]
    scene: SceneSpec


def single_scene(item: Item, orientation: int, *, seed: int = 0) -> CheckoutScene:
    """Item ``item`` alone at orientation ``orientation`` (0-4) near the table centre."""
    if not isinstance(item, Item):
        raise TypeError(f"item must be an Item, got {type(item).__name__}")
    if not isinstance(orientation, int) or not 0 <= orientation < 5:
        raise ValueError(f"orientation must be an int in [0, 5), got {orientation!r}")
    rng = np.random.default_rng([seed, orientation, ITEMS.index(item) if item in ITEMS else 99])
    rots, _ = stable_poses(item.spec)
    pose = orientation % len(rots)
    yaw = math.radians(72.0 * orientation + rng.uniform(-15.0, 15.0))
    placed = rest_pose(item.spec, rng, xy=tuple(rng.uniform(-0.02, 0.02, 2)), yaw=yaw,
                       pose_index=pose)
    scene = settle(SceneSpec((placed,), camera=CAMERA))
    return CheckoutScene(f"{item.name}_{orientation}", (item,), scene)


def _radius(placed: PlacedObject) -> np.ndarray:
    """Half extents of the item's xy footprint (world axes) from its support points."""
    from jaxgrasp.geometry import quat_to_matrix
    from jaxgrasp.scene.sampler import support_points

    pts = support_points(placed.spec) @ quat_to_matrix(np.asarray(placed.quat)).T
    return np.abs(pts[:, :2]).max(0)


def clutter_scene(kind: str, index: int, *, seed: int = 0) -> CheckoutScene:
    """Scene ``index`` of ``kind`` (``cluttered``: 4-5 items; ``very_cluttered``: 5-7, one
    stacked), drawn without replacement from the ten items (deterministic in the seed).
    Scenes 0-4 hold the paper's counts (:data:`PAPER_ITEM_COUNTS`)."""
    if kind not in CLUTTER_KINDS:
        raise ValueError(f"kind must be one of {CLUTTER_KINDS}, got {kind!r}")
    if not isinstance(index, int) or index < 0:
        raise ValueError(f"index must be an int >= 0, got {index!r}")
    rng = np.random.default_rng([seed, index, CLUTTER_KINDS.index(kind)])
    n = int(rng.integers(4, 6)) if kind == "cluttered" else int(rng.integers(5, 8))
    if index < len(PAPER_ITEM_COUNTS[kind]):
        n = PAPER_ITEM_COUNTS[kind][index]
    items = tuple(ITEMS[i] for i in rng.permutation(len(ITEMS))[:n])
    if kind == "very_cluttered":  # the stacked one (last) is a box: a cylinder rolls off
        boxes = [k for k, it in enumerate(items) if it.spec.geoms[0].kind == "box"]
        if boxes:
            k = boxes[-1]
            items = items[:k] + items[k + 1:] + (items[k],)
    gap = (0.002, 0.006) if kind == "cluttered" else (0.0, 0.002)
    placed: list[PlacedObject] = []
    stack = kind == "very_cluttered"
    for k, item in enumerate(items):
        p = rest_pose(item.spec, rng, xy=(0.0, 0.0), yaw=float(rng.uniform(0, 2 * math.pi)))
        if stack and k == n - 1:  # the last one lies on top of a flat earlier one
            base = max(range(k), key=lambda j: np.prod(_radius(placed[j])))
            bx, by = placed[base].pos[:2]
            # Above every item under its footprint, not only the base: dropped onto a taller
            # neighbour's inside, it started interpenetrating (MuJoCo's unstable QACC steps).
            r = _radius(p)
            under = [q for q in placed
                     if np.all(np.abs(np.asarray(q.pos[:2]) - (bx, by)) < _radius(q) + r)]
            top = max([_z_top(q) for q in under] + [0.0])
            low = _z_low(p)
            p = dataclasses.replace(p, pos=(bx, by, p.pos[2] - low + top + 0.003))
            placed.append(p)
            continue
        r = _radius(p)
        # A row layout: items side by side along x in two rows, gaps from `gap`.
        row = k % 2
        same = [q for j, q in enumerate(placed) if j % 2 == row]
        if same:
            last = same[-1]
            x = last.pos[0] + _radius(last)[0] + r[0] + rng.uniform(*gap)
        else:
            x = -0.12 + r[0]
        # Row 0 below y = 0, row 1 above: the rows touch or nearly touch across y = 0.
        y = (-1 if row == 0 else 1) * (r[1] + 0.5 * rng.uniform(*gap))
        p = dataclasses.replace(p, pos=(x, y, p.pos[2]))
        placed.append(p)
    centre = np.mean([q.pos[:2] for q in placed], axis=0)
    placed = [dataclasses.replace(q, pos=(q.pos[0] - centre[0], q.pos[1] - centre[1],
                                          q.pos[2])) for q in placed]
    scene = settle(SceneSpec(tuple(placed), camera=CAMERA))
    return CheckoutScene(f"{kind}_{index}", items, scene)


def _z_low(p: PlacedObject) -> float:
    from jaxgrasp.geometry import quat_to_matrix
    from jaxgrasp.scene.sampler import support_points

    return float((support_points(p.spec) @ quat_to_matrix(np.asarray(p.quat)).T)[:, 2].min()
                 + p.pos[2])


def _z_top(p: PlacedObject) -> float:
    from jaxgrasp.geometry import quat_to_matrix
    from jaxgrasp.scene.sampler import support_points

    return float((support_points(p.spec) @ quat_to_matrix(np.asarray(p.quat)).T)[:, 2].max()
                 + p.pos[2])
