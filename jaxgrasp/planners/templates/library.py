"""The persistent grasp-template library of seed 004 (Herzog et al. 2014, sections 2.4, 2.6).

An entry is (template heightmap l, hand pose g_l relative to the template frame, finger
configuration). Failed grasps add the candidate heightmap that was matched to an entry to
that entry's failure set F_l. The failure sets live in one pool of fixed capacity P
(``failure_heights [P, T]`` with the owning entry ``failure_entry [P]`` and a ``valid``
mask), so that beta over all failure sets is one batched computation; when the pool is full
the oldest failure is overwritten (a ring buffer).

Files: one ``.npz`` holding the arrays and a JSON header (format name
``jaxgrasp.template_library``, version, static settings, entry names). Saves are atomic: a
temporary file in the same folder, flushed and fsync'ed, then ``os.replace``; a crash mid-save
leaves the previous file intact. A corrupt, truncated or foreign file raises ``ValueError``.
"""

from __future__ import annotations

import json
import os
import time
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from jaxgrasp.grippers import GripperSpec
from jaxgrasp.io import atomic_write, npz_bytes
from jaxgrasp.planners.templates.config import TemplateConfig, TemplateParams, default_params
from jaxgrasp.planners.templates.distances import failure_gamma
from jaxgrasp.planners.templates.frames import frame_from_facet
from jaxgrasp.planners.templates.heightmap import (
    Heightmap,
    TileType,
    extract_heightmap_jit,
    hand_box,
    hand_envelope,
)
from jaxgrasp.types import pytree_dataclass, static_field

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "TemplateLibrary",
    "add_demonstration",
    "add_entry",
    "compact_failures",
    "library_summary",
    "load_library",
    "new_library",
    "record_failure",
    "save_library",
]

FORMAT_NAME = "jaxgrasp.template_library"
FORMAT_VERSION = 1
_PAUSE_ENV = "JAXGRASP_TEST_SAVE_PAUSE"  # test hook: seconds to pause mid-save
_ARRAYS = (
    "heights", "types", "template_from_grasp", "fingers", "envelope", "failure_heights",
    "failure_types", "failure_entry", "failure_valid", "failure_count", "gamma",
)


@pytree_dataclass
class TemplateLibrary:
    """Demonstrated templates with their grasps and the failure pool.

    Attributes:
      heights, types: templates l, ``[L, T]`` (T = n*n).
      template_from_grasp: hand pose g_l in the template frame, ``[L, 4, 4]``.
      fingers: finger configuration ``[L, F]``: index 0 the opening width in metres
        (``Grasps.width``), the rest ``Grasps.fingers`` (for the 3-finger hand the spread
        angle, as the simulator reads it).
      envelope: lower envelope of the hand box over each tile, ``[L, T]``.
      failure_heights, failure_types: failed candidates, ``[P, T]``.
      failure_entry: owning entry of each failure ``[P]``; failure_valid ``[P]``.
      failure_count: ``[]`` failures recorded so far (next slot = count mod P).
      gamma: the paper's gamma(l, F_l) per entry ``[L]`` (inf without failures), with the
        library's ``distance``.
      num_tiles, template_width, height_range, hand_box, gripper, distance,
      occlusion_threshold, palm_depth, names: static settings and the entry names.
    """

    heights: Float[Array, "L T"]
    types: Int[Array, "L T"]
    template_from_grasp: Float[Array, "L 4 4"]
    fingers: Float[Array, "L F"]
    envelope: Float[Array, "L T"]
    failure_heights: Float[Array, "P T"]
    failure_types: Int[Array, "P T"]
    failure_entry: Int[Array, " P"]
    failure_valid: Bool[Array, " P"]
    failure_count: Int[Array, ""]
    gamma: Float[Array, " L"]
    num_tiles: int = static_field(default=30)
    template_width: float = static_field(default=0.15)
    height_range: tuple[float, float] = static_field(default=(-0.15, 0.075))
    hand_box: tuple = static_field(default=((-0.055, -0.025, -0.085), (0.055, 0.025, 0.015)))
    gripper: str = static_field(default="pr2")
    distance: str = static_field(default="B")
    occlusion_threshold: float = static_field(default=0.5)
    palm_depth: float = static_field(default=0.045)
    names: tuple[str, ...] = static_field(default=())

    @property
    def num_entries(self) -> int:
        return int(self.heights.shape[0])

    @property
    def failure_capacity(self) -> int:
        return int(self.failure_valid.shape[0])

    def header(self) -> dict[str, Any]:
        """The JSON header written with the arrays."""
        return {
            "format": FORMAT_NAME, "version": FORMAT_VERSION, "num_tiles": self.num_tiles,
            "template_width": self.template_width, "height_range": list(self.height_range),
            "hand_box": [list(self.hand_box[0]), list(self.hand_box[1])],
            "gripper": self.gripper, "distance": self.distance,
            "occlusion_threshold": self.occlusion_threshold, "palm_depth": self.palm_depth,
            "names": list(self.names),
        }


def new_library(
    gripper: GripperSpec,
    *,
    num_tiles: int = 30,
    template_width: float | None = None,
    height_range: tuple[float, float] | None = None,
    failure_capacity: int = 128,
    num_fingers: int = 2,
    distance: str = "B",
    occlusion_threshold: float = 0.5,
) -> TemplateLibrary:
    """An empty library for ``gripper``.

    Args:
      gripper: sets the template width (``GripperSpec.template_width``) and the hand box.
      num_tiles: n; template_width: override of the gripper's width.
      height_range: height clip; default (-width, width / 2).
      failure_capacity: P, slots of the failure pool.
      num_fingers: F, length of a finger configuration.
      distance: "A" or "B", the distance used for gamma.
    """
    if failure_capacity < 1:
        raise ValueError(f"failure_capacity must be >= 1, got {failure_capacity}")
    if distance not in ("A", "B"):
        raise ValueError(f"distance must be 'A' or 'B', got {distance!r}")
    cfg = TemplateConfig(num_tiles=num_tiles, template_width=template_width,
                            height_range=height_range).for_gripper(gripper)
    t = num_tiles * num_tiles
    box = hand_box(gripper)
    return TemplateLibrary(
        heights=jnp.zeros((0, t), jnp.float32), types=jnp.zeros((0, t), jnp.int32),
        template_from_grasp=jnp.zeros((0, 4, 4), jnp.float32),
        fingers=jnp.zeros((0, num_fingers), jnp.float32),
        envelope=jnp.zeros((0, t), jnp.float32),
        failure_heights=jnp.zeros((failure_capacity, t), jnp.float32),
        failure_types=jnp.full((failure_capacity, t), TileType.VOID, jnp.int32),
        failure_entry=jnp.zeros((failure_capacity,), jnp.int32),
        failure_valid=jnp.zeros((failure_capacity,), bool),
        failure_count=jnp.zeros((), jnp.int32), gamma=jnp.zeros((0,), jnp.float32),
        num_tiles=num_tiles, template_width=cfg.width(), height_range=cfg.heights(),
        hand_box=(tuple(map(float, box[0])), tuple(map(float, box[1]))),
        gripper=gripper.name, distance=distance, occlusion_threshold=occlusion_threshold,
        palm_depth=float(gripper.finger_depth), names=(),
    )


def _gamma(library: TemplateLibrary, params: TemplateParams | None) -> Array:
    """gamma(l, F_l) for every entry with the library's distance."""
    if library.num_entries == 0:
        return jnp.zeros((0,), jnp.float32)
    params = params or default_params(library.distance)
    return failure_gamma(library, params, distance=library.distance)


def add_entry(
    library: TemplateLibrary,
    template: Heightmap,
    template_from_grasp: Any,
    fingers: Any,
    *,
    name: str = "entry",
) -> TemplateLibrary:
    """Appends one entry (template ``[T]``, hand pose ``[4, 4]``, fingers ``[F]``)."""
    t = library.num_tiles ** 2
    heights = jnp.asarray(template.heights, jnp.float32).reshape(-1)
    types = jnp.asarray(template.types, jnp.int32).reshape(-1)
    if heights.shape != (t,) or types.shape != (t,):
        raise ValueError(f"template: expected {t} tiles, got {heights.shape}, {types.shape}")
    pose = jnp.asarray(template_from_grasp, jnp.float32)
    if pose.shape != (4, 4) or not bool(jnp.all(jnp.isfinite(pose))):
        raise ValueError(f"template_from_grasp must be a finite 4x4 pose, got {pose.shape}")
    fingers = jnp.asarray(fingers, jnp.float32).reshape(-1)
    f = library.fingers.shape[1]
    if fingers.shape[0] > f:
        raise ValueError(f"fingers: at most {f} values, got {fingers.shape[0]}")
    fingers = jnp.concatenate([fingers, jnp.zeros((f - fingers.shape[0],), jnp.float32)])
    env = hand_envelope(pose, library.hand_box, num_tiles=library.num_tiles,
                           width=library.template_width, height_range=library.height_range)
    out = library.replace(
        heights=jnp.concatenate([library.heights, heights[None]]),
        types=jnp.concatenate([library.types, types[None]]),
        template_from_grasp=jnp.concatenate([library.template_from_grasp, pose[None]]),
        fingers=jnp.concatenate([library.fingers, fingers[None]]),
        envelope=jnp.concatenate([library.envelope, env[None]]),
        gamma=jnp.concatenate([library.gamma, jnp.full((1,), jnp.inf)]),
        names=(*library.names, str(name)),
    )
    return out


_MAX_FACET_TRIES = 8


def _hull_facets(pts: np.ndarray, viewpoint: np.ndarray):
    """All hull facets of ``pts``: centres, outward normals, facing-the-viewpoint mask and
    triangles ``[S, 3, 3]`` (NumPy/scipy; the facets of ``frames.facet_frames`` before its
    size order, de-duplication and cap)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError) as e:
        raise ValueError(f"points: no convex hull ({e})") from e
    tri = pts[hull.simplices]
    cen = tri.mean(1)
    nrm = hull.equations[:, :3]
    facing = np.sum(nrm * (viewpoint[None] - cen), 1) > 0
    return cen, nrm, facing, tri


def _point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Distance from the point ``p`` ``[3]`` to each triangle ``[S, 3, 3]``, ``[S]``."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    area2 = np.maximum(np.linalg.norm(n, axis=1), 1e-30)
    n = n / area2[:, None]
    h = np.sum((p[None] - a) * n, 1)
    q = p[None] - h[:, None] * n  # projection onto the plane
    # inside when q is on the inner side of all three edges
    inside = np.ones(len(tri), bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.sum(np.cross(v - u, q - u) * n, 1) >= 0

    def seg(u, v):
        d = v - u
        t = np.clip(np.sum((p[None] - u) * d, 1) / np.maximum(np.sum(d * d, 1), 1e-30), 0, 1)
        return np.linalg.norm(p[None] - (u + t[:, None] * d), axis=1)

    edge = np.minimum(np.minimum(seg(a, b), seg(b, c)), seg(c, a))
    return np.where(inside, np.abs(h), edge)
_FACING_COS = float(np.cos(np.deg2rad(45.0)))


def add_demonstration(
    library: TemplateLibrary,
    points: Any,
    viewpoint: Any,
    hand_pose: Any,
    fingers: Any,
    *,
    table: tuple[Any, Any] | None = None,
    name: str = "demo",
) -> TemplateLibrary:
    """Adds a demonstrated grasp: the template at the hull facet closest to the palm.

    Args:
      library: the library.
      points: ``[N, 3]`` world points of the demonstrated object (segmented).
      viewpoint: ``[3]`` camera centre.
      hand_pose: ``[4, 4]`` world-from-grasp pose of the demonstrated grasp (jaxgrasp grasp
        frame: +z approach, +x closing, origin between the contacts).
      fingers: finger configuration ``[<= F]`` (opening width first).
      table: (normal ``[3]``, offset) of the table plane; default: horizontal through the
        lowest point.
      name: a label for the entry.
    Returns:
      The library with one more entry: the template frame is the centre of the visible hull
      facet closest to the palm (``finger_depth`` behind the grasp origin along -z; the
      distance to the facet's triangle, not to its centre) among those with the palm on
      their outer side and, where any is, a normal within 45 degrees of the hand's
      -approach (the paper says only "closest to the robot's palm"; the hull's thin bevel
      facets along an edge are otherwise often closer than the face the hand closes on),
      rotation 0 about the facet normal; where that
      facet's template has no surface tile (a facet tilted down sees only the table in
      front of it), the next closest (up to 8 facets).
    Raises:
      ValueError: bad points or pose, or a template without surface tiles.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), 1)]
    if len(pts) < 4:
        raise ValueError(f"points: need at least 4 finite object points, got {len(pts)}")
    vp = np.asarray(viewpoint, np.float64).reshape(3)
    pose = np.asarray(hand_pose, np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"hand_pose must be a finite 4x4 world-from-grasp pose, got {pose.shape}")
    if table is None:
        normal, offset = np.array([0.0, 0.0, 1.0]), float(pts[:, 2].min())
    else:
        normal, offset = np.asarray(table[0], np.float64), float(table[1])
    centres, normals, valid, triangles = _hull_facets(pts, vp)
    if not valid.any():
        raise ValueError("points: no hull facet faces the viewpoint")
    palm = pose[:3, 3] - library.palm_depth * pose[:3, 2]
    # Facets whose outer side holds the palm (the hand comes from outside the hull).
    outside = np.sum(normals * (palm[None] - centres), 1) > 0
    # Among those, the facets facing the hand (normal within 45 degrees of -approach) where
    # there are any.
    facing = (normals @ -pose[:3, 2]) >= _FACING_COS
    usable = valid & outside & (facing if np.any(valid & outside & facing) else True)
    # "Closest to the palm": the distance from the palm to the facet itself (the nearest
    # point of its triangle), not to its centre. On a lying cylinder the hull's top strips
    # are long and thin, and measured to their centres a strip tilted 5-9 degrees was the
    # closest (the flashlight demonstrations, issue 13); that tilt was then stored in the
    # hand pose relative to the template and carried to every candidate matched to it.
    dist = np.where(usable, _point_triangle_distance(palm, triangles), np.inf)
    if not np.isfinite(dist).any():
        raise ValueError("hand_pose: the palm is inside the object's convex hull")
    # The closest facet whose template shows object surface (a facet tilted towards the
    # table can see only table in front of it: all background).
    for best in np.argsort(dist)[:_MAX_FACET_TRIES]:
        if not np.isfinite(dist[best]):
            break
        frame = frame_from_facet(centres[best], normals[best])
        hm = extract_heightmap_jit(
            jnp.asarray(pts, jnp.float32), jnp.ones(len(pts), bool),
            jnp.asarray(frame, jnp.float32), jnp.asarray(vp, jnp.float32),
            jnp.asarray(normal, jnp.float32), jnp.asarray(offset, jnp.float32),
            num_tiles=library.num_tiles, width=library.template_width,
            height_range=library.height_range, occlusion_threshold=library.occlusion_threshold,
        )
        if bool(jnp.any(hm.types == TileType.SURFACE)):
            break
    else:
        best = None
    if best is None or not bool(jnp.any(hm.types == TileType.SURFACE)):
        raise ValueError("points: no template at the facets closest to the palm has "
                         "surface tiles")
    template_from_grasp = np.linalg.inv(frame) @ pose
    return add_entry(library, hm, template_from_grasp, fingers, name=name)


@jax.jit
def _record(library: TemplateLibrary, heights, types, entry) -> TemplateLibrary:
    """Writes one failure into the ring slot and updates gamma."""
    slot = library.failure_count % library.failure_capacity
    lib = library.replace(
        failure_heights=library.failure_heights.at[slot].set(heights),
        failure_types=library.failure_types.at[slot].set(types),
        failure_entry=library.failure_entry.at[slot].set(entry),
        failure_valid=library.failure_valid.at[slot].set(True),
        failure_count=library.failure_count + 1,
    )
    return lib.replace(gamma=_gamma(lib, None))


def record_failure(
    library: TemplateLibrary, candidate: Heightmap, entry: int
) -> TemplateLibrary:
    """Adds the candidate heightmap of a failed grasp to F_l of ``entry``; updates gamma.

    Args:
      library: the library.
      candidate: the matched candidate heightmap ``[T]`` (``PlanResult.info`` holds them as
        ``candidate_heights`` / ``candidate_types``).
      entry: the library entry whose hand pose was executed (``info["entry"]``).
    Returns:
      The updated library (the oldest failure is overwritten when the pool is full).
    """
    entry = int(entry)
    if not 0 <= entry < library.num_entries:
        raise ValueError(f"entry must be in [0, {library.num_entries}), got {entry}")
    t = library.num_tiles ** 2
    heights = jnp.asarray(candidate.heights, jnp.float32).reshape(-1)
    types = jnp.asarray(candidate.types, jnp.int32).reshape(-1)
    if heights.shape != (t,) or types.shape != (t,):
        raise ValueError(f"candidate: expected {t} tiles, got {heights.shape}")
    return _record(library, heights, types, jnp.int32(entry))


def compact_failures(library: TemplateLibrary) -> TemplateLibrary:
    """The library with its failure pool cut to the valid failures (un-jitted).

    The pool is padded to the next power of two (at least 1) so that planning compiles once
    per size bucket and the beta computation does not pay for empty slots.
    """
    valid = np.asarray(library.failure_valid)
    idx = np.flatnonzero(valid)
    size = 1 << max(0, int(np.ceil(np.log2(max(1, len(idx))))))
    take = np.concatenate([idx, np.zeros(size - len(idx), np.int64)]).astype(np.int32)
    ok = np.arange(size) < len(idx)
    return library.replace(
        failure_heights=library.failure_heights[take],
        failure_types=library.failure_types[take],
        failure_entry=library.failure_entry[take],
        failure_valid=jnp.asarray(ok),
    )


def library_summary(library: TemplateLibrary) -> dict[str, Any]:
    """A JSON-able description (settings, entries, failures per entry, gamma)."""
    owners = np.asarray(library.failure_entry)[np.asarray(library.failure_valid)]
    counts = np.bincount(owners, minlength=library.num_entries) if library.num_entries else []
    gamma = np.asarray(library.gamma)
    header = library.header()
    header.pop("names")
    return {
        **header,
        "num_entries": library.num_entries,
        "failure_capacity": library.failure_capacity,
        "failures_recorded": int(library.failure_count),
        "entries": [
            {"name": n, "width": float(library.fingers[i, 0]), "failures": int(counts[i]),
             "gamma": None if not np.isfinite(gamma[i]) else float(gamma[i])}
            for i, n in enumerate(library.names)
        ],
    }


def save_library(library: TemplateLibrary, path: str | os.PathLike) -> Path:
    """Writes the library to ``path`` (.npz) atomically; returns the path.

    The file is written to a temporary file in the same folder, flushed, fsync'ed and moved
    over ``path`` with ``os.replace``; the folder is fsync'ed afterwards. The archive is
    deflated and its bytes depend only on the library (:func:`jaxgrasp.io.npz_bytes`), so
    saving the same library twice gives identical files.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {name: np.asarray(getattr(library, name)) for name in _ARRAYS}
    arrays["header"] = np.array(json.dumps(library.header()))
    data = npz_bytes(arrays)

    def write(f):
        f.write(data)
        f.flush()
        pause = os.environ.get(_PAUSE_ENV)
        if pause:  # test hook: hold the half-written temp file open
            time.sleep(float(pause))

    atomic_write(path, write)
    return path


def load_library(path: str | os.PathLike) -> TemplateLibrary:
    """Reads a library written by :func:`save_library`.

    Raises:
      FileNotFoundError: no such file.
      ValueError: the file is corrupt, truncated, not a template library, or of a newer
        format version.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"library: no such file {str(path)!r}")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"library: {str(path)!r} is corrupt or truncated (not an .npz archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "header" not in data.files:
                raise ValueError(f"library: {str(path)!r} is not a jaxgrasp template library "
                                 "(no header)")
            header = json.loads(str(data["header"]))
            fmt = header.get("format") if isinstance(header, dict) else None
            if fmt != FORMAT_NAME:
                raise ValueError(f"library: {str(path)!r} is not a jaxgrasp template library "
                                 f"(format {fmt!r})")
            version = header.get("version")
            if not isinstance(version, int) or version > FORMAT_VERSION or version < 1:
                raise ValueError(f"library: {str(path)!r} has format version {version!r}; this "
                                 f"jaxgrasp reads versions 1..{FORMAT_VERSION}")
            missing = [n for n in _ARRAYS if n not in data.files]
            if missing:
                raise ValueError(f"library: {str(path)!r} is missing arrays {missing}")
            arrays = {n: np.asarray(data[n]) for n in _ARRAYS}
    except (zipfile.BadZipFile, EOFError, OSError, json.JSONDecodeError, KeyError) as e:
        raise ValueError(f"library: {str(path)!r} is corrupt or truncated ({e})") from e
    t = int(header["num_tiles"]) ** 2
    num = arrays["heights"].shape[0]
    if arrays["heights"].shape != (num, t) or len(header["names"]) != num:
        raise ValueError(f"library: {str(path)!r} has inconsistent shapes")
    box = header["hand_box"]
    return TemplateLibrary(
        heights=jnp.asarray(arrays["heights"], jnp.float32),
        types=jnp.asarray(arrays["types"], jnp.int32),
        template_from_grasp=jnp.asarray(arrays["template_from_grasp"], jnp.float32),
        fingers=jnp.asarray(arrays["fingers"], jnp.float32),
        envelope=jnp.asarray(arrays["envelope"], jnp.float32),
        failure_heights=jnp.asarray(arrays["failure_heights"], jnp.float32),
        failure_types=jnp.asarray(arrays["failure_types"], jnp.int32),
        failure_entry=jnp.asarray(arrays["failure_entry"], jnp.int32),
        failure_valid=jnp.asarray(arrays["failure_valid"], bool),
        failure_count=jnp.asarray(arrays["failure_count"], jnp.int32),
        gamma=jnp.asarray(arrays["gamma"], jnp.float32),
        num_tiles=int(header["num_tiles"]), template_width=float(header["template_width"]),
        height_range=tuple(float(v) for v in header["height_range"]),
        hand_box=(tuple(map(float, box[0])), tuple(map(float, box[1]))),
        gripper=str(header["gripper"]), distance=str(header["distance"]),
        occlusion_threshold=float(header["occlusion_threshold"]),
        palm_depth=float(header["palm_depth"]), names=tuple(map(str, header["names"])),
    )
