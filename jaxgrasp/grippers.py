"""Gripper descriptions shared by planners and the simulator.

A :class:`GripperSpec` is a frozen, hashable dataclass (static under jit). One spec type
covers every kind; fields that a kind does not use keep their defaults. Factories give the
defaults of each kind, and :func:`load_gripper` reads ``configs/grippers/NAME.yaml`` (or any
YAML path) through :func:`gripper_from_mapping`, which also reads the gripper stored in a
grasps file.

A gripper file must state every field its kind uses (:data:`REQUIRED_FIELDS`): a missing
one is an error, never a silent default. Only these fields may be left out:
  - ``name``: the file's stem;
  - ``min_width``: 0 (the fingers close fully) for every kind except the expandable gripper,
    whose collapsed diameter has to be given;
  - ``num_fingers``: fixed by the kind (2 parallel jaw, 3 three-finger hand, 0 vacuum and
    magnetic); the expandable gripper states its jaw count;
  - ``template_width``: seed 004's grasp heightmap side, 0.15 m for the PR2-like jaw and
    0.25 m for the Barrett-like hand (the paper's values);
  - the fields a kind does not use (:func:`unused_fields`: the cup fields on a jaw, the
    finger links on a cup...), which keep the kind's neutral value. They may still be
    given (a grasps file stores every field) and are type-checked like the others.
Unknown fields, wrong types (a string, a bool, a NaN where a number goes) and non-positive
sizes are ``ValueError`` naming the file and the field.

Lengths are metres, forces newtons, masses kilograms.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import yaml
from jaxtyping import Float

from jaxgrasp.types import Array, pytree_dataclass

__all__ = [
    "GRIPPER_NAMES",
    "OPTIONAL_FIELDS",
    "REQUIRED_FIELDS",
    "GripperGeometry",
    "GripperKind",
    "GripperSpec",
    "barrett_hand",
    "box_corners",
    "config_dir",
    "expandable_gripper",
    "gripper_from_mapping",
    "load_gripper",
    "magnetic_plate",
    "open_hand_box",
    "open_hand_corners",
    "pr2_gripper",
    "unused_fields",
    "vacuum_cup",
]


class GripperKind(enum.StrEnum):
    PARALLEL_JAW = "parallel_jaw"
    THREE_FINGER = "three_finger"
    VACUUM = "vacuum"
    MAGNETIC = "magnetic"
    EXPANDABLE = "expandable"


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """Geometry and limits of a gripper.

    Attributes:
      name: identifier (the YAML file's stem).
      kind: one of :class:`GripperKind`.
      max_width: largest opening between the pads (seed 002's s_max); for the expandable
        gripper the largest outward diameter.
      min_width: smallest opening (fully closed); for the expandable gripper the collapsed
        diameter.
      finger_depth: distance from the fingertip to the palm (seed 002's delta_max); the
        deepest part of an object the fingers can enclose.
      pad_width: size of a pad along the grasp frame's y axis (seed 002's pad width).
      pad_height: size of a pad along the approach (z) axis.
      finger_thickness: size of a finger along the closing (x) axis.
      palm_size: (x, y, z) full size of the palm box behind the fingers.
      max_force: grip force limit of the actuator per finger (N).
      mass: mass of the moving hand (kg).
      friction: Coulomb friction coefficient of the pads.
      num_fingers: 2 for a parallel jaw, 3 for the Barrett-like hand, 0 for surface grippers.
      finger_length: link length of a Barrett-like finger (proximal + distal).
      max_spread: largest spread angle of the Barrett-like hand (radians).
      cup_radius: radius of a vacuum cup or of a magnetic plate's pole face.
      max_holding_force: largest attraction (suction or magnetic) force (N).
      max_seal_inclination: largest angle (radians) between the cup/plate axis and the
        surface normal for which a seal or grip forms.
      max_seal_roughness: largest surface deviation (metres) under the cup for a seal.
      template_width: side of the grasp heightmap (seed 004: 0.15 m PR2, 0.25 m Barrett).
    """

    name: str = "pr2"
    kind: GripperKind = GripperKind.PARALLEL_JAW
    max_width: float = 0.09
    min_width: float = 0.0
    finger_depth: float = 0.045
    pad_width: float = 0.022
    pad_height: float = 0.03
    finger_thickness: float = 0.01
    palm_size: tuple[float, float, float] = (0.12, 0.05, 0.04)
    max_force: float = 30.0
    mass: float = 0.5
    friction: float = 1.0
    num_fingers: int = 2
    finger_length: float = 0.0
    max_spread: float = 0.0
    cup_radius: float = 0.0
    max_holding_force: float = 0.0
    max_seal_inclination: float = 0.0
    max_seal_roughness: float = 0.0
    template_width: float = 0.15

    def __post_init__(self):
        object.__setattr__(self, "kind", GripperKind(self.kind))
        object.__setattr__(self, "palm_size", tuple(float(v) for v in self.palm_size))
        positive = ["finger_depth", "pad_width", "pad_height", "finger_thickness", "mass"]
        for name in positive:
            value = getattr(self, name)
            if not (value > 0):
                raise ValueError(f"GripperSpec.{name} must be > 0, got {value!r}")
        if not (self.max_width > self.min_width >= 0):
            raise ValueError(
                f"GripperSpec needs max_width > min_width >= 0, got max_width={self.max_width!r}"
                f", min_width={self.min_width!r}"
            )
        if self.max_force <= 0:
            raise ValueError(f"GripperSpec.max_force must be > 0, got {self.max_force!r}")
        if self.friction < 0:
            raise ValueError(f"GripperSpec.friction must be >= 0, got {self.friction!r}")
        surface = self.kind in (GripperKind.VACUUM, GripperKind.MAGNETIC)
        if surface and not (self.cup_radius > 0 and self.max_holding_force > 0):
            raise ValueError(
                f"a {self.kind.value} gripper needs cup_radius > 0 and max_holding_force > 0"
            )

    @property
    def is_surface_gripper(self) -> bool:
        """Vacuum and magnetic grippers hold by attraction, not by closing fingers."""
        return self.kind in (GripperKind.VACUUM, GripperKind.MAGNETIC)


def pr2_gripper(**overrides: Any) -> GripperSpec:
    """PR2-like parallel-plate gripper: 9 cm stroke, 4.5 cm finger depth, 2.2 cm pads."""
    return GripperSpec(**overrides)


def barrett_hand(**overrides: Any) -> GripperSpec:
    """Barrett-like 3-finger hand: one actuated joint per finger and a spread joint."""
    base = dict(
        name="barrett",
        kind=GripperKind.THREE_FINGER,
        max_width=0.20,
        min_width=0.0,
        finger_depth=0.10,
        pad_width=0.025,
        pad_height=0.05,
        finger_thickness=0.02,
        palm_size=(0.12, 0.12, 0.06),
        max_force=20.0,
        mass=1.2,
        friction=1.0,
        num_fingers=3,
        finger_length=0.12,
        max_spread=3.14159265 / 2,
        template_width=0.25,
    )
    base.update(overrides)
    return GripperSpec(**base)


def vacuum_cup(**overrides: Any) -> GripperSpec:
    """Single suction cup: 2 cm radius, 15 N suction, seal up to 20 degrees off normal."""
    base = dict(
        name="vacuum",
        kind=GripperKind.VACUUM,
        max_width=0.04,
        min_width=0.0,
        finger_depth=0.02,
        pad_width=0.04,
        pad_height=0.02,
        finger_thickness=0.04,
        palm_size=(0.05, 0.05, 0.04),
        max_force=15.0,
        mass=0.3,
        friction=0.8,
        num_fingers=0,
        cup_radius=0.02,
        max_holding_force=15.0,
        max_seal_inclination=0.35,
        max_seal_roughness=0.002,
        template_width=0.10,
    )
    base.update(overrides)
    return GripperSpec(**base)


def magnetic_plate(**overrides: Any) -> GripperSpec:
    """Magnetic plate: 3 cm pole radius, 40 N on ferromagnetic parts only."""
    base = dict(
        name="magnetic",
        kind=GripperKind.MAGNETIC,
        max_width=0.06,
        min_width=0.0,
        finger_depth=0.02,
        pad_width=0.06,
        pad_height=0.02,
        finger_thickness=0.06,
        palm_size=(0.07, 0.07, 0.04),
        max_force=40.0,
        mass=0.5,
        friction=0.5,
        num_fingers=0,
        cup_radius=0.03,
        max_holding_force=40.0,
        max_seal_inclination=0.5,
        max_seal_roughness=0.003,
        template_width=0.10,
    )
    base.update(overrides)
    return GripperSpec(**base)


def expandable_gripper(**overrides: Any) -> GripperSpec:
    """Internal (expanding) gripper: 3 jaws move outwards inside a bore of 1.5-6 cm."""
    base = dict(
        name="expandable",
        kind=GripperKind.EXPANDABLE,
        max_width=0.06,
        min_width=0.015,
        finger_depth=0.04,
        pad_width=0.01,
        pad_height=0.03,
        finger_thickness=0.005,
        palm_size=(0.06, 0.06, 0.04),
        max_force=40.0,
        mass=0.4,
        friction=1.0,
        num_fingers=3,
        template_width=0.10,
    )
    base.update(overrides)
    return GripperSpec(**base)


_FACTORIES = {
    "pr2": pr2_gripper,
    "parallel_jaw": pr2_gripper,
    "barrett": barrett_hand,
    "three_finger": barrett_hand,
    "vacuum": vacuum_cup,
    "magnetic": magnetic_plate,
    "expandable": expandable_gripper,
}
_KIND_FACTORY = {
    GripperKind.PARALLEL_JAW: pr2_gripper,
    GripperKind.THREE_FINGER: barrett_hand,
    GripperKind.VACUUM: vacuum_cup,
    GripperKind.MAGNETIC: magnetic_plate,
    GripperKind.EXPANDABLE: expandable_gripper,
}
GRIPPER_NAMES = tuple(sorted(_FACTORIES))


def config_dir() -> Path:
    """The repository's configs/ folder (next to the package in a source checkout)."""
    return Path(__file__).resolve().parent.parent / "configs"



# ---------------------------------------------------------------------------------------------
# Loading and validating gripper descriptions

_COMMON_REQUIRED = ("kind", "max_width", "finger_depth", "pad_width", "pad_height",
                    "finger_thickness", "palm_size", "max_force", "mass", "friction")
_SURFACE_REQUIRED = ("cup_radius", "max_holding_force", "max_seal_inclination",
                     "max_seal_roughness")
REQUIRED_FIELDS: dict[GripperKind, tuple[str, ...]] = {
    GripperKind.PARALLEL_JAW: _COMMON_REQUIRED,
    GripperKind.THREE_FINGER: (*_COMMON_REQUIRED, "finger_length", "max_spread"),
    GripperKind.VACUUM: (*_COMMON_REQUIRED, *_SURFACE_REQUIRED),
    GripperKind.MAGNETIC: (*_COMMON_REQUIRED, *_SURFACE_REQUIRED),
    GripperKind.EXPANDABLE: (*_COMMON_REQUIRED, "min_width", "num_fingers"),
}
"""Fields a gripper file of each kind must state."""

OPTIONAL_FIELDS: dict[GripperKind, dict[str, Any]] = {
    GripperKind.PARALLEL_JAW: {"min_width": 0.0, "num_fingers": 2, "template_width": 0.15},
    GripperKind.THREE_FINGER: {"min_width": 0.0, "num_fingers": 3, "template_width": 0.25},
    GripperKind.VACUUM: {"min_width": 0.0, "num_fingers": 0},
    GripperKind.MAGNETIC: {"min_width": 0.0, "num_fingers": 0},
    GripperKind.EXPANDABLE: {},
}
"""Fields that may be left out, with the value the kind or the paper gives (module doc)."""

# num_fingers is fixed by these kinds: a file that states another count is an error.
_FIXED_FINGERS = {GripperKind.PARALLEL_JAW: 2, GripperKind.THREE_FINGER: 3,
                  GripperKind.VACUUM: 0, GripperKind.MAGNETIC: 0}
_POSITIVE = {"max_width", "finger_depth", "pad_width", "pad_height", "finger_thickness",
             "max_force", "mass", "finger_length", "max_spread", "cup_radius",
             "max_holding_force", "max_seal_inclination", "max_seal_roughness",
             "template_width"}
_NON_NEGATIVE = {"min_width", "friction"}


def unused_fields(kind: GripperKind | str) -> tuple[str, ...]:
    """Fields that a gripper of ``kind`` does not use (they keep the kind's neutral value)."""
    kind = GripperKind(kind)
    used = {"name", *REQUIRED_FIELDS[kind], *OPTIONAL_FIELDS[kind]}
    return tuple(f.name for f in dataclasses.fields(GripperSpec) if f.name not in used)


def _number(value: Any, where: str) -> float:
    """A finite real number (not a bool, not a string)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return float(value)


def _field_value(name: str, value: Any, kind: GripperKind, where: str) -> Any:
    """One field checked for type and range; the value converted for GripperSpec."""
    w = f"{where}: field {name!r}"
    if name == "name":
        if not isinstance(value, str) or not value:
            raise ValueError(f"{w} must be a non-empty string, got {value!r}")
        return value
    if name == "num_fingers":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{w} must be an int >= 0, got {value!r}")
        fixed = _FIXED_FINGERS.get(kind)
        if fixed is not None and value != fixed:
            raise ValueError(f"{w} must be {fixed} for a {kind.value} gripper, got {value}")
        if kind == GripperKind.EXPANDABLE and value < 2:
            raise ValueError(f"{w} must be >= 2 for an expandable gripper, got {value}")
        return value
    if name == "palm_size":
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise ValueError(f"{w} must be a list of 3 numbers (x, y, z), got {value!r}")
        sizes = tuple(_number(v, f"{w}[{i}]") for i, v in enumerate(value))
        if min(sizes) <= 0:
            raise ValueError(f"{w} must be positive sizes, got {list(sizes)}")
        return sizes
    number = _number(value, w)
    if name in _POSITIVE and name not in unused_fields(kind) and number <= 0:
        raise ValueError(f"{w} must be > 0 for a {kind.value} gripper, got {number!r}")
    if number < 0:
        raise ValueError(f"{w} must be >= 0, got {number!r}")
    return number


def gripper_from_mapping(data: Any, *, source: str, default_name: str | None = None
                         ) -> GripperSpec:
    """A GripperSpec from a mapping of its fields (a YAML file, a grasps file's ``gripper``).

    Args:
      data: mapping of GripperSpec fields; ``kind`` is required and selects which other
        fields are required (:data:`REQUIRED_FIELDS`) or optional (:data:`OPTIONAL_FIELDS`).
      source: what the mapping came from, used in error messages (e.g. ``"gripper file
        'g.yaml'"``).
      default_name: name to use when ``data`` has none (e.g. the file's stem).
    Returns:
      The validated, hashable GripperSpec.
    Raises:
      ValueError naming ``source`` and the field, for a missing required field, an unknown
      field, a wrong type or a value out of range.
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"{source} must hold a mapping of GripperSpec fields, got "
                         f"{type(data).__name__}")
    known = [f.name for f in dataclasses.fields(GripperSpec)]
    unknown = sorted(str(k) for k in data if k not in known)
    if unknown:
        raise ValueError(f"{source}: unknown field(s) {unknown}; known fields: "
                         f"{', '.join(known)}")
    if "kind" not in data:
        raise ValueError(f"{source}: missing required field 'kind' (one of "
                         f"{', '.join(k.value for k in GripperKind)})")
    try:
        kind = GripperKind(data["kind"])
    except ValueError as e:
        raise ValueError(f"{source}: field 'kind' has unknown kind {data['kind']!r} (one of "
                         f"{', '.join(k.value for k in GripperKind)})") from e
    missing = [f for f in REQUIRED_FIELDS[kind] if f not in data]
    if missing:
        raise ValueError(f"{source}: missing required field(s) {missing} for a {kind.value} "
                         f"gripper (no default is assumed)")
    values: dict[str, Any] = {"kind": kind}
    for name in known:
        if name != "kind" and name in data:
            values[name] = _field_value(name, data[name], kind, source)
    for name, default in OPTIONAL_FIELDS[kind].items():
        values.setdefault(name, default)
    if "name" not in values:
        values["name"] = default_name or kind.value
    try:
        return _KIND_FACTORY[kind](**values)
    except ValueError as e:  # cross-field checks of GripperSpec (max_width > min_width...)
        raise ValueError(f"{source}: {e}") from e


def load_gripper(name_or_path: str | Path) -> GripperSpec:
    """A gripper by built-in name (``pr2``, ``barrett``, ``vacuum``, ``magnetic``,
    ``expandable``), by ``configs/grippers/NAME.yaml``, or by a YAML path.

    A YAML file holds the GripperSpec fields; see the module docstring and
    :func:`gripper_from_mapping` for which are required.

    Raises:
      ValueError for an unknown name or a bad file (naming the file and the field);
      FileNotFoundError for a missing path.
    """
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        candidate = config_dir() / "grippers" / f"{name_or_path}.yaml"
        if candidate.exists():
            path = candidate
        elif str(name_or_path) in _FACTORIES:
            return _FACTORIES[str(name_or_path)]()
        else:
            raise ValueError(
                f"gripper: unknown gripper {str(name_or_path)!r}; known: {', '.join(GRIPPER_NAMES)}"
                " or a path to a .yaml file"
            )
    if not path.exists():
        raise FileNotFoundError(f"gripper: no such file {str(path)!r}")
    source = f"gripper file {str(path)!r}"
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{source} is not valid YAML: {e}") from e
    return gripper_from_mapping(data if data is not None else {}, source=source,
                                default_name=path.stem)


# ---------------------------------------------------------------------------------------------
# Geometry as arrays, and the one model of the open hand


@pytree_dataclass
class GripperGeometry:
    """The sizes of a :class:`GripperSpec` as arrays, so that planners trace them.

    A planner that takes its gripper as a ``GripperGeometry`` (in its prepared inputs)
    compiles once for every gripper of a kind, and a batch can vmap over several grippers.
    Every field is ``[*batch]`` metres unless noted; ``palm_size`` is ``[*batch, 3]``.
    The kind, the name and the finger count stay on the spec (static).
    """

    max_width: Float[Array, "*batch"]
    min_width: Float[Array, "*batch"]
    finger_depth: Float[Array, "*batch"]
    pad_width: Float[Array, "*batch"]
    pad_height: Float[Array, "*batch"]
    finger_thickness: Float[Array, "*batch"]
    palm_size: Float[Array, "*batch 3"]
    template_width: Float[Array, "*batch"]
    friction: Float[Array, "*batch"]
    finger_length: Float[Array, "*batch"]
    max_spread: Float[Array, "*batch"]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.max_width)

    @classmethod
    def of(cls, spec: GripperSpec) -> GripperGeometry:
        """The geometry of one spec (float32 arrays, batch shape ``()``): the cached host
        arrays of :meth:`host_arrays` put on the device in one transfer."""
        return cls(**jax.device_put(cls.host_arrays(spec)))

    @staticmethod
    def host_arrays(spec: GripperSpec) -> dict[str, np.ndarray]:
        """The geometry of one spec as float32 NumPy arrays (batch shape ``()``), by field.

        Cached per spec (specs are frozen and hashable): a planner's ``prepare`` builds its
        inputs on the host from these and hands them to the device in one ``device_put``.
        The arrays are read-only; copy before changing one.
        """
        return _geometry_host_arrays(spec)

    @classmethod
    def stack(cls, specs: list[GripperSpec]) -> GripperGeometry:
        """Several specs of one kind along a new leading axis ``[G]``."""
        kinds = {spec.kind for spec in specs}
        if len(kinds) != 1:
            raise ValueError(f"specs: grippers of one kind can be stacked, got {sorted(kinds)}")
        hosts = [cls.host_arrays(spec) for spec in specs]
        return cls(**jax.device_put({k: np.stack([h[k] for h in hosts]) for k in hosts[0]}))


@functools.lru_cache(maxsize=64)
def _geometry_host_arrays(spec: GripperSpec) -> dict[str, np.ndarray]:
    """:meth:`GripperGeometry.host_arrays` (cached; no JAX operation, nothing dispatched)."""
    out = {}
    for field in dataclasses.fields(GripperGeometry):
        value = np.array(getattr(spec, field.name), np.float32)
        value.flags.writeable = False
        out[field.name] = value
    return out


def open_hand_box(geometry: GripperGeometry, opening: Float[Array, "*k"]
                  ) -> tuple[Float[Array, "*k 3"], Float[Array, "*k 3"]]:
    """The open parallel hand's bounding box in the grasp frame, as (lower, upper) corners.

    Fingers opened to ``opening`` (pad inner faces at +-opening/2, fingers
    ``finger_thickness`` thick), pads' tips at z = +pad_height/2 (the grasp origin is midway
    along the pads), palm behind the fingers from z = tip - finger_depth back by its depth.
    """
    half_x = jnp.maximum(opening / 2 + geometry.finger_thickness, geometry.palm_size[..., 0] / 2)
    half_y = jnp.broadcast_to(
        jnp.maximum(geometry.pad_width, geometry.palm_size[..., 1]) / 2, jnp.shape(half_x))
    z_tip = jnp.broadcast_to(geometry.pad_height / 2, jnp.shape(half_x))
    z_back = z_tip - geometry.finger_depth - geometry.palm_size[..., 2]
    lower = jnp.stack([-half_x, -half_y, z_back], -1)
    upper = jnp.stack([half_x, half_y, z_tip], -1)
    return lower, upper


def box_corners(lower: Float[Array, "*k 3"], upper: Float[Array, "*k 3"]
                ) -> Float[Array, "*k 8 3"]:
    """The 8 corners of axis-aligned boxes, x slowest, z fastest (sign order -, +)."""
    signs = np.array([[sx, sy, sz] for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)], bool)
    return jnp.where(jnp.asarray(signs), upper[..., None, :], lower[..., None, :])


# The open hand's boxes, posed as the rollout protocol poses them (jaxgrasp.sim.grippers_mjcf
# builds the same boxes as MuJoCo geoms; its hand_corners is the reference in the tests).
_BARRETT_BEND = math.radians(30.0)  # distal link bent inwards against the proximal one
_BARRETT_OPEN = 0.8  # rad: how far a finger bends outwards past straight
_NEWTON_STEPS = 30


def _rot_z(angle: Array) -> Array:
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero], -1), jnp.stack([s, c, zero], -1),
                      jnp.stack([zero, zero, one], -1)], -2)


def _rot_y(angle: Array) -> Array:
    c, s = jnp.cos(angle), jnp.sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, zero, s], -1), jnp.stack([zero, one, zero], -1),
                      jnp.stack([-s, zero, c], -1)], -2)


def _posed_box(centre: Array, rotation: Array, half: Array) -> Array:
    """``[*k, 8, 3]`` corners of a box (centre ``[*k, 3]``, rotation ``[*k, 3, 3]``, half
    sizes ``[*k, 3]``) in MuJoCo's corner order (x slowest, sign -, +)."""
    signs = jnp.asarray([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                        jnp.float32)
    local = jnp.reshape(signs, (1,) * (half.ndim - 1) + (8, 3)) * half[..., None, :]
    return centre[..., None, :] + jnp.einsum("...ij,...mj->...mi", rotation, local)


def _parallel_jaw_boxes(g: GripperGeometry, width: Array, clearance: float) -> Array:
    """Palm and the two finger boxes of the open parallel jaw, ``[*k, 24, 3]``."""
    shape = jnp.shape(width)
    b = lambda x: jnp.broadcast_to(x, shape)
    px, py, pz = (b(g.palm_size[..., i]) for i in range(3))
    face_z = b(g.pad_height / 2 - g.finger_depth)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (*shape, 3, 3))
    boxes = [_posed_box(jnp.stack([b(0.0 * px), b(0.0 * px), face_z - pz / 2], -1), eye,
                        jnp.stack([px / 2, py / 2, pz / 2], -1))]
    q = jnp.maximum(jnp.minimum(width / 2 + clearance, g.max_width / 2), g.min_width / 2)
    t = b(g.finger_thickness)
    half = jnp.stack([t / 2, b(g.pad_width / 2), b(g.finger_depth / 2)], -1)
    z = b(g.pad_height / 2 - g.finger_depth / 2)
    for angle in (math.pi, 0.0):  # finger 1 at -x, finger 2 at +x
        c, s = math.cos(angle), math.sin(angle)
        radius = q + t / 2
        centre = jnp.stack([radius * c, radius * s, z], -1)
        boxes.append(_posed_box(centre, _rot_z(jnp.full(shape, angle, jnp.float32)), half))
    return jnp.concatenate(boxes, -2)


def _barrett_tip(theta: Array | float, reach: Array, side: Array) -> tuple[Array, Array]:
    """Fingertip (x, z) from the hinge at flexion ``theta`` (finger along +z at 0)."""
    return (reach * jnp.sin(theta) + side * jnp.cos(theta),
            reach * jnp.cos(theta) - side * jnp.sin(theta))


def _barrett_angle(half_opening: Array, base: Array, reach: Array, side: Array) -> Array:
    """Flexion at which the fingertips stand ``2 half_opening`` apart (fixed Newton steps)."""
    target = jnp.clip(base - half_opening, _barrett_tip(-_BARRETT_OPEN, reach, side)[0], reach)

    def step(_, theta):
        x, z = _barrett_tip(theta, reach, side)
        return jnp.clip(theta - (x - target) / jnp.maximum(z, 1e-3), -_BARRETT_OPEN, 1.5)

    return jax.lax.fori_loop(0, _NEWTON_STEPS, step, jnp.zeros_like(target))


def _three_finger_boxes(g: GripperGeometry, width: Array, fingers: Array | None,
                        clearance: float) -> tuple[Array, Array]:
    """Palm, spread and finger boxes of the open Barrett-like hand ``[*k, 72, 3]``, and the
    approach offset ``[*k]`` (the hand moves on until the fingertips reach the contacts)."""
    shape = jnp.shape(width)
    b = lambda x: jnp.broadcast_to(jnp.asarray(x, jnp.float32), shape)
    px, py, pz = (b(g.palm_size[..., i]) for i in range(3))
    length = b(jnp.where(g.finger_length > 0, g.finger_length, g.finger_depth))
    base = b(jnp.minimum(0.75 * g.palm_size[..., 0] / 2, g.max_width / 2))
    reach = 0.6 * length + 0.4 * length * math.cos(_BARRETT_BEND)
    side = 0.4 * length * math.sin(_BARRETT_BEND)
    theta_contact = _barrett_angle(width / 2, base, reach, side)
    theta_open = jnp.maximum(_barrett_angle(width / 2 + clearance, base, reach, side),
                             -_BARRETT_OPEN)
    spread = (b(0.0) if fingers is None
              else jnp.clip(fingers[..., 0], 0.0, b(g.max_spread)))
    proximal, distal = 0.6 * length, 0.4 * length
    t = b(g.finger_thickness)
    pw = b(g.pad_width)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (*shape, 3, 3))
    zero = b(0.0)
    apply = lambda rot, v: jnp.einsum("...ij,...j->...i", rot, v)
    boxes = [_posed_box(jnp.stack([zero, zero, -pz / 2], -1), eye,
                        jnp.stack([px / 2, py / 2, pz / 2], -1))]
    y_off = py / 4
    bend = _rot_y(jnp.full(shape, _BARRETT_BEND, jnp.float32))
    distal_pos = jnp.stack([-t / 2 * math.cos(_BARRETT_BEND) + distal / 2 * math.sin(_BARRETT_BEND),
                            zero, proximal + t / 2 * math.sin(_BARRETT_BEND)
                            + distal / 2 * math.cos(_BARRETT_BEND)], -1)
    placements = [(-base, -y_off, 0.0, 1.0), (-base, y_off, 0.0, -1.0), (base, zero, math.pi, 0.0)]
    for x, y, yaw, spread_sign in placements:
        hinge = jnp.stack([x, y, zero], -1)
        parent = eye
        if spread_sign:  # the two fingers on spread hinges (axis +-z), with a small box
            parent = _rot_z(spread_sign * spread)
            boxes.append(_posed_box(hinge + apply(parent, jnp.stack([zero, zero, b(-0.004)], -1)),
                                    parent, jnp.stack([b(0.008), b(0.008), b(0.004)], -1)))
        finger = parent @ _rot_z(jnp.full(shape, yaw, jnp.float32)) @ _rot_y(theta_open)
        boxes.append(_posed_box(
            hinge + apply(finger, jnp.stack([-t / 2, zero, proximal / 2], -1)), finger,
            jnp.stack([t / 2, pw / 2, proximal / 2], -1)))
        boxes.append(_posed_box(hinge + apply(finger, distal_pos), finger @ bend,
                                jnp.stack([t / 2, pw / 2, distal / 2], -1)))
    _, z_contact = _barrett_tip(theta_contact, reach, side)
    return jnp.concatenate(boxes, -2), -z_contact


def open_hand_corners(
    geometry: GripperGeometry,
    width: Float[Array, "*k"],
    *,
    fingers: Float[Array, "*k F"] | None = None,
    kind: GripperKind | str,
    finger_clearance: float,
    pregrasp_offset: float,
) -> tuple[Float[Array, "*k M 3"], Float[Array, "*k M 3"]]:
    """Corners of every box of the open hand in the grasp frame, at the grasp and at the
    pre-grasp (pure; traceable, so a new gripper of the same kind does not recompile).

    The hand is posed as the rollout protocol poses it: fingers open for the opening plus
    ``finger_clearance`` on each side, the hand at the end of the approach (for the
    Barrett-like hand the fingertips at the contacts) and ``pregrasp_offset`` further back
    along -z. The boxes are those the simulator builds (``jaxgrasp.sim.grippers_mjcf``, whose
    ``hand_corners`` is the reference in the tests): palm and two fingers for the parallel
    jaw (M = 24); palm, two spread knuckles and three bent two-link fingers for the
    three-finger hand (M = 72).

    Args:
      geometry: the gripper's sizes, broadcast against ``width``.
      width: ``[*k]`` opening at contact.
      fingers: ``[*k, F]`` finger configuration (three-finger: spread angle first) or None.
      kind: ``parallel_jaw`` or ``three_finger`` (static).
      finger_clearance, pregrasp_offset: the protocol's values (static, metres).
    Returns:
      (at the grasp ``[*k, M, 3]``, at the pre-grasp ``[*k, M, 3]``).
    """
    kind = GripperKind(kind)
    width = jnp.asarray(width, jnp.float32)
    if kind == GripperKind.PARALLEL_JAW:
        corners, approach = _parallel_jaw_boxes(geometry, width, finger_clearance), 0.0 * width
    elif kind == GripperKind.THREE_FINGER:
        corners, approach = _three_finger_boxes(geometry, width, fingers, finger_clearance)
    else:
        raise ValueError(f"kind: open-hand corners are modelled for parallel_jaw and "
                         f"three_finger grippers, got {kind.value!r}")
    up = jnp.reshape(jnp.asarray([0.0, 0.0, 1.0], jnp.float32), (1,) * (corners.ndim - 1) + (3,))
    at_grasp = corners + approach[..., None, None] * up
    return at_grasp, at_grasp - pregrasp_offset * up
