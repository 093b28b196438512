"""Plain descriptions of objects and tabletop scenes (hashable, no MuJoCo inside).

Sizes follow MuJoCo's conventions: a box has half-sizes (hx, hy, hz); a sphere (r,); a
capsule and a cylinder (r, half_length) along the geom's local z axis; a convex mesh piece
carries its vertices in the geom frame. Quaternions are (w, x, y, z). The table top is the
plane z = ``SceneSpec.table_height`` in the world frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = [
    "GEOM_KINDS",
    "CameraSpec",
    "GeomSpec",
    "ObjectSpec",
    "PlacedObject",
    "SceneSpec",
]

GEOM_KINDS = ("box", "sphere", "capsule", "cylinder", "mesh")
_NSIZE = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "mesh": 0}


def _tuple(values, n: int | None, name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in np.asarray(values, dtype=float).ravel())
    if n is not None and len(out) != n:
        raise ValueError(f"{name} must have {n} numbers, got {len(out)}")
    if not all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


@dataclasses.dataclass(frozen=True)
class GeomSpec:
    """One collision/visual primitive of an object, in the object's body frame.

    Attributes:
      kind: one of ``GEOM_KINDS``.
      size: MuJoCo size numbers for the kind (empty for a mesh).
      pos: position in the body frame.
      quat: orientation in the body frame (w, x, y, z).
      vertices: for ``kind == "mesh"``, the convex piece's vertices ``(V, 3)`` as nested
        tuples (V <= 64 keeps MJX collisions cheap).
    """

    kind: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self):
        if self.kind not in GEOM_KINDS:
            raise ValueError(f"GeomSpec.kind must be one of {GEOM_KINDS}, got {self.kind!r}")
        object.__setattr__(
            self, "size", _tuple(self.size, _NSIZE[self.kind] or None, "GeomSpec.size")
        )
        if self.kind != "mesh" and any(s <= 0 for s in self.size):
            raise ValueError(f"GeomSpec.size must be > 0, got {self.size}")
        object.__setattr__(self, "pos", _tuple(self.pos, 3, "GeomSpec.pos"))
        q = np.asarray(_tuple(self.quat, 4, "GeomSpec.quat"))
        if np.linalg.norm(q) < 1e-9:
            raise ValueError("GeomSpec.quat must not be zero")
        object.__setattr__(self, "quat", tuple(float(v) for v in q / np.linalg.norm(q)))
        if self.kind == "mesh":
            if self.vertices is None:
                raise ValueError("GeomSpec of kind 'mesh' needs vertices")
            v = np.asarray(self.vertices, dtype=float)
            if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.all(np.isfinite(v)):
                raise ValueError(f"GeomSpec.vertices must be finite (V>=4, 3), got {v.shape}")
            object.__setattr__(self, "vertices", tuple(tuple(map(float, p)) for p in v))


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """A rigid object made of one or more primitives.

    Attributes:
      name: identifier.
      family: the object family it was drawn from (``box``, ``mug``, ...).
      geoms: its primitives.
      mass: total mass (kg), spread over the geoms by volume.
      friction: sliding friction coefficient.
      ferromagnetic: whether a magnetic gripper can hold it.
      rgba: colour.
    """

    name: str
    family: str
    geoms: tuple[GeomSpec, ...]
    mass: float = 0.2
    friction: float = 1.0
    ferromagnetic: bool = False
    rgba: tuple[float, float, float, float] = (0.8, 0.4, 0.2, 1.0)

    def __post_init__(self):
        if not self.geoms:
            raise ValueError(f"ObjectSpec {self.name!r} needs at least one geom")
        if not (self.mass > 0):
            raise ValueError(f"ObjectSpec.mass must be > 0, got {self.mass!r}")
        if self.friction < 0:
            raise ValueError(f"ObjectSpec.friction must be >= 0, got {self.friction!r}")


@dataclasses.dataclass(frozen=True)
class PlacedObject:
    """An object with its pose in the world (the body frame's origin and orientation)."""

    spec: ObjectSpec
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class CameraSpec:
    """A pinhole camera looking at the table.

    Attributes:
      height, width: image size.
      fovy: vertical field of view in degrees (MuJoCo's convention).
      pos: camera centre in the world.
      lookat: point the optical axis passes through.
      up: world direction that appears up in the image.
    """

    height: int = 120
    width: int = 160
    fovy: float = 45.0
    pos: tuple[float, float, float] = (0.0, -0.35, 0.55)
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """Objects resting on a table.

    Attributes:
      objects: the objects with their poses.
      table_height: z of the table top.
      table_half_size: (hx, hy) of the table top.
      camera: the depth camera.
    """

    objects: tuple[PlacedObject, ...]
    table_height: float = 0.0
    table_half_size: tuple[float, float] = (0.5, 0.5)
    camera: CameraSpec = CameraSpec()
