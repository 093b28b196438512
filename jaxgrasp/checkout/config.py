"""Settings of the checkout application (defaults in configs/checkout/default.yaml)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

__all__ = ["CONFIG_VERSION", "CheckoutConfig", "default_config_path"]

CONFIG_VERSION = 1


def default_config_path() -> Path:
    """configs/checkout/default.yaml of the repository."""
    return Path(__file__).resolve().parents[2] / "configs" / "checkout" / "default.yaml"


@dataclasses.dataclass(frozen=True)
class CheckoutConfig:
    """The checkout pipeline's settings (seed 002, section III-B; paper values noted).

    Attributes:
      scan_width, scan_height: scan camera image (the paper's 2 MP webcam: 1600 x 1200).
      scan_fovy: scan camera vertical field of view (degrees; not in the paper).
      scan_distance: camera to the presented item (m; not in the paper).
      scan_point: where the item is presented, world frame (m).
      scan_samples: multisample anti-aliasing samples of the offscreen renders (MuJoCo's
        ``offsamples``; 0 = off). Ours: 0 since session 7 (was 4): with llvmpipe the 4x
        buffers made a 1600x1200 view about 1.5x slower (0.95 -> 0.61 s per view at load
        13-16, 42 dev views, the same 4 read either way; see README "Checkout robot").
      scan_region: render only the held items' projected box (``World.scan_roi``, the
        region the decoders search) through a narrowed frustum and a viewport of the box's
        size, instead of the whole frame then a crop. Ours (the pixels inside the box are
        the full render's; the paper's camera captured whole frames).
      scan_shadows: draw shadows in the scan views. Ours: off since session 7: the two
        lights' 4096^2 shadow maps took about 90 of the 95 ms of CPU time of a view
        (llvmpipe, dev seed 7), and the same views read without them (README).
      wrist_step: wrist rotation increment (the paper's 30 degrees; 12 views).
      expose_pitches: wrist pitches of the exposing maneuver (degrees; the paper's Fig.
        13(g) shows one maneuver that exposes the faces hidden during the rotations; we turn
        the far end of the item towards the camera at these pitches).
      rotation_step: in-plane image rotation increment before decoding (the paper's 45).
      decoders: barcode readers used (zxing-cpp and OpenCV).
      workers: decoding worker processes (0 = decode in the main process).
      depth_width, depth_height: depth camera image for planning.
      num_grasps: K planned candidates; the best valid one is executed.
      max_attempts: the attempt budget of one machine run: every recovery edge of Fig. 14
        back to perception (no grasp, a grasp that lifted nothing, an item dropped on the
        way, a scan that found no code and put the item back, a missed bag) counts one;
        at ``max_attempts`` the run gives up (the paper's loop runs "until the barcode is
        found"; a bound keeps a trial finite; ours, 6: with 4, 2 of 50 single-item
        trials of dev seed 7 gave up holding the item after two put-backs). A run that
        gave up in clutter leaves one more run for the items still on the table. Within
        a scene no grasp pose is executed twice on an item that lies as it did
        (:class:`~jaxgrasp.checkout.pipeline.GraspMemory`): the next attempt takes the
        next-ranked distinct candidate, or a re-plan of a scene that changed.
      move_time: seconds of a hand transfer (table to camera, camera to bag).
      turn_time: seconds of one wrist step (``wrist_step`` degrees); a larger turn takes
        proportionally longer (``World.wrist_move``).
      settle_time: seconds held still before each render.
      bag_center, bag_half_size: the bag's opening (world, m) and its inner half sizes.
      rolling_friction: rolling resistance of the items and the table top (m: MuJoCo's
        rolling friction, the lever arm of the resisting torque; contacts of the items get
        ``condim`` 6; the hand's contacts keep the grasp protocol's ``condim`` 4 and
        friction, by geom priority). Ours, since session 8 (not in the paper): the scene builder's
        ``condim`` 4 has none, and a lying cylinder nudged at 0.1 m/s kept rolling, even
        speeding up (the glue stick: 0.10 -> 0.16 m/s within 1 s, 0.44 m in 3 s; the soft
        contacts feed it energy), across the 1 m table while the robot scanned another
        item, and fell off (dev seed 7, Table III:
        4 of the 5 items "knocked off the table" left it during a later wrist turn, the two
        glue sticks rolling at 0.10 m/s, one soda bottle during its own grasp). 0.3 mm is the textbook lever arm of wood on wood (steel on steel
        0.05 mm); with the pyramidal cone and soft contacts MuJoCo delivers about a fifth of
        the nominal deceleration (glue stick, 0.029 vs 0.135 m/s^2, measured), i.e. an
        effective arm near steel on steel's. 0 keeps the scene builder's ``condim`` 4.
      planner: the registered depth planner (the paper's planar_slices).
      planner_settings: the planner's settings pinned for the checkout robot, a mapping
        ``{"config": {...}, "params": {...}}`` of ``PlanarSlicesConfig`` fields (every one
        but ``num_grasps``, which is K above) and ``PlanarSlicesParams`` values (the paper's
        theta, the discount scale); the YAML lists them in full, so that the checkout
        tables do not move when the planner's own defaults change. ``None`` (the dataclass
        default): the planner's current defaults (``plan_from_depth``). Only planar_slices
        can be pinned.
    """

    scan_width: int = 1600
    scan_height: int = 1200
    scan_fovy: float = 30.0
    scan_distance: float = 0.25
    scan_point: tuple[float, float, float] = (0.0, 0.2, 0.45)
    scan_samples: int = 0
    scan_region: bool = True
    scan_shadows: bool = False
    wrist_step: float = 30.0
    expose_pitches: tuple[float, ...] = (90.0, 45.0)
    rotation_step: float = 45.0
    decoders: tuple[str, ...] = ("zxing", "opencv")
    workers: int = 2
    depth_width: int = 320
    depth_height: int = 240
    num_grasps: int = 16
    max_attempts: int = 6
    move_time: float = 0.6
    turn_time: float = 0.2
    settle_time: float = 0.12
    bag_center: tuple[float, float, float] = (0.8, 0.0, -0.1)
    bag_half_size: tuple[float, float, float] = (0.16, 0.16, 0.1)
    rolling_friction: float = 0.0003
    planner: str = "planar_slices"
    planner_settings: Mapping[str, Mapping[str, Any]] | None = None

    def __post_init__(self):
        for name in ("scan_width", "scan_height", "depth_width", "depth_height", "num_grasps",
                     "max_attempts"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"CheckoutConfig.{name} must be a positive int, got {v!r}")
        if not isinstance(self.scan_samples, int) or not 0 <= self.scan_samples <= 16:
            raise ValueError("CheckoutConfig.scan_samples must be an int in [0, 16], got "
                             f"{self.scan_samples!r}")
        for name in ("scan_region", "scan_shadows"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"CheckoutConfig.{name} must be a bool, got "
                                 f"{getattr(self, name)!r}")
        if not isinstance(self.workers, int) or self.workers < 0:
            raise ValueError(f"CheckoutConfig.workers must be an int >= 0, got {self.workers!r}")
        for name in ("wrist_step", "rotation_step"):
            v = getattr(self, name)
            if not (0 < v <= 360):
                raise ValueError(f"CheckoutConfig.{name} must be in (0, 360], got {v!r}")
        for name in ("scan_fovy",):
            if not (0 < getattr(self, name) < 180):
                raise ValueError(f"CheckoutConfig.{name} must be in (0, 180)")
        if not (0 <= self.rolling_friction < 0.01):
            raise ValueError("CheckoutConfig.rolling_friction must be in [0, 0.01) m, got "
                             f"{self.rolling_friction!r}")
        for name in ("scan_distance", "move_time", "turn_time", "settle_time"):
            if not (getattr(self, name) > 0):
                raise ValueError(f"CheckoutConfig.{name} must be > 0, got {getattr(self, name)!r}")
        object.__setattr__(self, "scan_point", tuple(float(v) for v in self.scan_point))
        object.__setattr__(self, "bag_center", tuple(float(v) for v in self.bag_center))
        object.__setattr__(self, "bag_half_size", tuple(float(v) for v in self.bag_half_size))
        object.__setattr__(self, "expose_pitches", tuple(float(v) for v in self.expose_pitches))
        object.__setattr__(self, "decoders", tuple(self.decoders))
        if self.planner_settings is not None:
            settings = self.planner_settings
            if self.planner != "planar_slices":
                raise ValueError("CheckoutConfig.planner_settings: only planar_slices settings "
                                 f"can be pinned, planner is {self.planner!r}")
            if not isinstance(settings, Mapping) or set(settings) - {"config", "params"}:
                raise ValueError("CheckoutConfig.planner_settings must be a mapping with keys "
                                 f"'config' and 'params', got {settings!r}")
            pinned = {k: MappingProxyType(dict(settings.get(k) or {}))
                      for k in ("config", "params")}
            if "num_grasps" in pinned["config"]:
                raise ValueError("CheckoutConfig.planner_settings.config: num_grasps is "
                                 "CheckoutConfig.num_grasps, not a pinned setting")
            object.__setattr__(self, "planner_settings", MappingProxyType(pinned))
            self.planner_config()  # named errors now, not at the first plan

    def planner_config(self):
        """``(PlanarSlicesConfig, PlanarSlicesParams)`` of the pinned settings (K =
        ``num_grasps``), or None without pinned settings."""
        if self.planner_settings is None:
            return None
        from jaxgrasp.planners.planar_slices import PlanarSlicesConfig, PlanarSlicesParams

        cfg = dict(self.planner_settings["config"])
        fields = {f.name for f in dataclasses.fields(PlanarSlicesConfig)}
        unknown = set(cfg) - fields
        if unknown:
            raise ValueError(f"CheckoutConfig.planner_settings.config: unknown keys "
                             f"{sorted(unknown)}")
        cfg = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg.items()}
        params = dict(self.planner_settings["params"])
        unknown = set(params) - {"theta", "discount_scale"}
        if unknown:
            raise ValueError(f"CheckoutConfig.planner_settings.params: unknown keys "
                             f"{sorted(unknown)}")
        return (PlanarSlicesConfig(num_grasps=self.num_grasps, **cfg),
                PlanarSlicesParams.create(**params))

    @property
    def num_views(self) -> int:
        """Wrist rotations plus the exposing maneuver's views."""
        return int(round(360.0 / self.wrist_step)) + len(self.expose_pitches)

    @classmethod
    def from_yaml(cls, path: str | Path | None = None, **overrides) -> CheckoutConfig:
        """Reads ``path`` (default :func:`default_config_path`), then applies ``overrides``."""
        path = Path(path) if path is not None else default_config_path()
        data = yaml.safe_load(path.read_text()) or {}
        version = data.pop("format_version", None)
        if version != CONFIG_VERSION:
            raise ValueError(f"{path}: format_version must be {CONFIG_VERSION}, got {version!r}")
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - fields
        if unknown:
            raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
        data.update(overrides)
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    def as_dict(self) -> dict[str, Any]:
        """The settings as plain JSON-ready values (for the logs)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Mapping):
                v = {k: dict(m) for k, m in v.items()}
            out[f.name] = v
        return out
