"""Static config, differentiable params and traced sizes of the planar-slices planner.

Three kinds of values (DESIGN.md, "The planner protocol"):

- :class:`PlanarSlicesConfig`: frozen and hashable, static under jit (angles, counts,
  tolerances, the band's static maximum); the factory is cached on it.
- :class:`PlanarSlicesParams`: the paper's weights (theta, the discount scale) as arrays.
- :class:`Sizes`: what the gripper and the data decide (s_max, delta_max, pad width, the
  band B, the grid resolution) as arrays ``[*batch]``, chosen in the planner's ``prepare``.

Paper defaults are in ``configs/planners/planar_slices.yaml`` (equal to the dataclass
defaults), read once per process by :func:`load_config` through :func:`jaxgrasp.config.load_yaml`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np
from jaxtyping import Float, Int

from jaxgrasp.config import Bound, config_dir, load_yaml, split_config, validate
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import Array as HostOrDeviceArray
from jaxgrasp.types import pytree_dataclass

__all__ = [
    "FORMAT_VERSION",
    "PlanarSlicesConfig",
    "PlanarSlicesParams",
    "Sizes",
    "auto_band",
    "default_config",
    "load_config",
]

FORMAT_VERSION = 1

_POSITIVE = Bound(low=0, open_low=True)
_NON_NEGATIVE = Bound(low=0)
_COUNT = Bound(low=1, integer=True)
_COUNT0 = Bound(low=0, integer=True)
_INTS = ("grid_size", "shadow_steps", "band", "planar_per_angle", "num_samples", "num_interior",
         "num_grasps", "nms_pool", "finger_pixels")
_INTS0 = ("downsample", "fill_iterations", "smooth_radius", "num_exterior")
_POSITIVE_FLOATS = ("grid_resolution", "min_grid_resolution", "max_spread", "desired_spread",
                    "max_grasp_depth",
                    "desired_grasp_depth", "pad_width", "separation_tolerance",
                    "similar_grasp_depth", "similar_spread", "nms_distance",
                    "surrogate_temperature")
_NON_NEGATIVE_FLOATS = ("smooth_sigma", "min_spread", "min_grasp_depth", "pad_margin",
                        "exterior_length", "max_hole_fraction", "pad_standoff", "width_margin",
                        "finger_gap", "finger_reach", "palm_reach", "floor_margin", "wrap_margin",
                        "wrap_fraction", "palm_margin", "shortfall_scale",
                        "overwidth_scale",
                        "min_enclosed")
_ANY_FLOATS = ("min_normal_alignment", "max_pair_cosine", "nms_angle")


@dataclasses.dataclass(frozen=True)
class PlanarSlicesConfig:
    """Static settings of the planar-slices planner (hashable; lengths in metres).

    Attributes:
      angles: search angles in degrees (the paper: 0, 45, 90, 135, the default). Eight
        (22.5 degree steps) are an option, measured in session 7: a lying mug or cup between
        two 45-degree slices is cut along an oblique chord up to 8 % longer than its
        diameter, which for diameters near s_max leaves only chords above the axis; on the
        development seeds 7 and 99 eight angles lifted 6 more objects net (8 trials per
        object, the cells rerun), on seed 2011's
        Table I the papers'-rule mean stayed 65.8 % (strict 54.2 -> 57.5 %), and planning
        took 1.9-2.7 times as long (README, seed 002). The checkout robot pins eight.
      view: ``"top"`` (default) searches a virtual top-down orthographic depth map of the
        scene (the world points binned on a ``grid_size``^2 grid of ``grid_resolution`` metres
        per cell around their centroid, height = highest point per cell; world +z must be the
        table normal), ``"camera"`` searches the camera's own depth map.
      view_tilt, view_azimuths: the rotated views of the paper's 6-DoF search (top view
        only): besides the top view, one virtual orthographic view per azimuth (degrees,
        world xy from +x) whose axis is tilted ``view_tilt`` degrees off world down towards
        that azimuth (:func:`~jaxgrasp.planners.planar_slices.views.view_rotation`). Each view
        is searched like the top view and approached along its own axis (an oblique approach
        from the side opposite the azimuth); the pairs of all views compete in one NMS.
        Empty (the default before issue 13's item 3) = the top view alone.
      canvas: side of the rotated slices' square canvas: ``"inscribed"`` (``max(h, w)`` of
        the searched map, which holds every rotation of the central disc of that diameter:
        half the pixels, so half the search time, of ``"full"``; the map's corners outside
        the disc are searched at 0 and 90 degrees only), ``"full"`` (``ceil(hypot(h, w))``:
        every rotation of the whole map, the layout before issue 12) or ``"auto"`` (default:
        ``"inscribed"`` for the top view, a square grid centred on the scene's points whose
        corners are table, ``"full"`` for the camera view, where an object may fill the
        image's corners). :meth:`canvas_kind` resolves it.
      grid_size: the top view's grid side (cells, static).
      grid_resolution: the top view's metres per cell when the kernel runs on this config
        alone (:meth:`Sizes.of_config`); the planner's ``prepare`` chooses it per scene, as an
        ARRAY (1.3 pixel footprints at the median depth, at least 5 mm), so a new camera
        distance does not compile again.
      min_grid_resolution: the top view's finest cell (metres): the grid follows the camera
        (1.3 pixel footprints at the median depth) down to this size; 3 mm, a 640 x 480
        camera at 0.65 m, resolves a mug's 4-6 mm wall (the 160 x 120 camera gives 6 mm).
      approach: ``"vertical"`` (default, for tabletop scenes: +z is world down, +x the
        horizontal part of c, width the horizontal contact distance) or ``"contacts"`` (the
        paper: +z is u, the normal of the plane of the four contacts).
      band: B_max, the static bucket of the band: the largest pixel separation k = j - i
        along a canvas column that any scene may search (it sizes the padding and the
        interior gathers). The band a scene searches, B = :func:`auto_band` (B pixels span
        s_max: at the grid resolution in the top view, at the nearest valid depth in the
        camera view), is an ARRAY chosen in ``prepare`` and clipped to B_max; the search
        loop runs B steps (a traced trip count) and pairs beyond B are masked. The default
        32 holds s_max up to 0.096 m at the top view's 3 mm cells (the search costs B_max
        steps).
      downsample: integer block size applied to the depth map before searching (camera
        view); 0 (default) picks ``max(1, round(W / 160))`` from the image's static width.
      fill_iterations: hole-filling passes (neighbour averaging).
      smooth_sigma, smooth_radius: Gaussian smoothing of the dense map (pixels).
      max_spread: the paper's s_max (gripper's largest opening).
      min_spread: smallest spread of a planar grasp.
        (``max_spread``, ``min_spread``, ``max_grasp_depth``, ``pad_width``,
        ``pad_standoff`` and ``finger_reach`` describe the gripper: they are the values the
        kernel uses when it runs on this config alone (:meth:`Sizes.of_config`, the
        reference tests); the planner's ``prepare`` takes them from the gripper's
        :class:`~jaxgrasp.grippers.GripperGeometry` as arrays, so another gripper of the
        same kind does not compile again.)
      desired_spread: the paper's s_des.
      max_grasp_depth: the paper's delta_max (fingertip to palm).
      min_grasp_depth: smallest grasp-depth of a planar grasp (something between the fingers).
      desired_grasp_depth: the paper's delta_des.
      min_normal_alignment: smallest first feature min(-n_i.c, n_j.c) of a planar grasp
        (0.5, 60 degrees. 0.75, 41 degrees, was tried in session 6: on the development seeds
        99 and 7 it gave +2 / +1 papers'-rule and -3 / -3 strict successes, and on seed
        2011 it left 7 of 20 foam and 7 of 20 bowl scenes with no grasp; README seed 002).
      max_hole_fraction: largest fraction of a planar grasp's interior that may be holes.
      planar_per_angle: the paper's n for planar grasps, kept per search angle.
      num_samples: number of sampled planar-grasp pairs (the RANSAC-like iterations).
      pad_width: fingertip pad width; pairs are pad_width + pad_margin apart.
      pad_margin: the paper's "slightly larger than the pad width" margin.
      separation_tolerance: allowed deviation of a pair's separation from its target.
      similar_grasp_depth, similar_spread: "similar planar grasps" tolerances.
      max_pair_cosine: largest |cos| between the pair direction v and the closing axis c.
      num_interior: samples of the pair model between the pair (S_int, ends included).
      num_exterior: samples of the pair model past each end (S_ext).
      exterior_length: how far S_ext extends past each end of the pair.
      num_grasps: K, grasps returned per scene (the paper's top n distinct grasps).
      nms_pool: best pairs that enter the non-maximum suppression.
      nms_distance: grasps closer than this (and within nms_angle) are duplicates.
      nms_angle: degrees between closing axes (and approach axes) of duplicates.
      pad_standoff: the grasp origin is this far back (along -z) from the mean contact point,
        so that the fingertips, which reach pad_height / 2 past the origin (the simulator's
        convention), end at the measured contacts; ``plan_from_depth`` uses
        ``gripper.pad_height / 2``.
      placement: ``"wrap"`` (default: as ``"enclose"``, and at least ``wrap_margin`` below
        the object's widest point seen from above, so that fingers close under a lying
        cylinder's axis), ``"enclose"`` (fingertips delta_des below the top, above the
        floor, see the package docstring) or ``"contacts"`` (fingertips at the contacts).
      wrap_margin: with ``placement="wrap"``, how far below the widest point the tips go.
      wrap_fraction: with ``placement="wrap"``, the tips go at least this fraction of the way
        from the object's top down to the lowest surface seen beside it (plus
        ``wrap_margin``; 0 = off). 1/2 is a lying cylinder's axis (issue 13: fingertips below
        a lying cylinder's axis); the palm cap still holds.
      deep_contacts: ``"wall"`` (default): a planar grasp whose contacts lie more than
        delta_max below the highest point between them (a box or cup taller than the fingers,
        seen from above) is the foot of a wall, which the fingers take along its top delta_max:
        its grasp-depth is min(delta, delta_max) and it stays feasible; ``"reject"``: the
        paper's literal constraint delta <= delta_max drops it.
      top_contacts: top view: ``"filled"`` (default) lets contacts go on unseen cells that the
        lowest-neighbour fill filled (the table in the shadow behind an object's far wall, the
        only place a finger closing on that wall can be seen to go); ``"measured"``: on
        measured cells only (the contacts of a far wall then lie on its top edge, with no
        grasp-depth).
      top_fill: top view hole filling, ``"lowest"`` (default: lowest seen 3x3 neighbour),
        ``"shadow"`` (holes in the camera's shadow take the top of the volume the camera
        cannot see, :func:`~jaxgrasp.planners.planar_slices.views.shadow_top`, the rest as
        ``"lowest"``; the checkout robot's setting since session 8) or ``"average"``
        (neighbour averaging of :func:`dense_depth`).
      shadow_steps: with ``top_fill="shadow"``, how many grid cells towards the camera the
        shadow test looks (static; 48 cells of 6 mm are 29 cm, the shadow of a 29 cm tall
        object seen 45 degrees off the vertical).
      width_margin: width = spread + 2 x width_margin (capped below s_max).
      finger_gap, finger_reach: canvas pixels this far outside each contact are under the
        descending finger (``plan_from_depth``: reach = 1 cm clearance + finger thickness).
      palm_reach: pixels up to this far outside each contact are under the palm.
      finger_pixels: static number of pixels scanned outside each contact.
      floor_margin: fingertips (and palm) stay this far above the surfaces below them.
      palm_margin: the palm (delta_max behind the fingertips) stays this far above the
        object's top between the contacts: tip <= top + delta_max - palm_margin.
      min_enclosed: smallest enclosed length ``tip - top`` of a valid grasp.
      shortfall_scale: J_G is divided by ``1 + shortfall / shortfall_scale`` (0 = off, the
        default; our addition, session 7; 0.01 measured +1 cup and -2 domes of 16 on the
        development seeds): the shortfall is how far the fingertips stop above their
        target, min(want, support beside the pair - floor_margin), because the object's own
        flank (a chord too wide to go round), a mug's handle, a neighbour or the palm cap
        holds them up (``pairs._enclose_depth``). Such grasps held lying mugs and cups above
        their axis and dropped them; the paper's J_G does not see the fingers' depth.
      overwidth_scale: J_G is divided by ``1 + overwidth / overwidth_scale`` (0 = off, the
        default; our addition), overwidth = spread + 2 width_margin - s_max: the object
        fills the opening and a finger may land on it.
      surrogate_temperature: softmax temperature of :func:`surrogate_score`.
    """

    angles: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0)
    view: str = "top"
    view_tilt: float = 35.0
    view_azimuths: tuple[float, ...] = ()
    canvas: str = "auto"
    approach: str = "vertical"
    grid_size: int = 160
    grid_resolution: float = 0.006
    min_grid_resolution: float = 0.003
    band: int = 32
    downsample: int = 0
    fill_iterations: int = 16
    smooth_sigma: float = 1.0
    smooth_radius: int = 2
    max_spread: float = 0.09
    min_spread: float = 0.005
    desired_spread: float = 0.05
    max_grasp_depth: float = 0.045
    min_grasp_depth: float = 0.005
    desired_grasp_depth: float = 0.03
    min_normal_alignment: float = 0.5
    max_hole_fraction: float = 0.25
    planar_per_angle: int = 128
    num_samples: int = 256
    pad_width: float = 0.022
    pad_margin: float = 0.008
    separation_tolerance: float = 0.008
    similar_grasp_depth: float = 0.01
    similar_spread: float = 0.01
    max_pair_cosine: float = 0.5
    num_interior: int = 7
    num_exterior: int = 4
    exterior_length: float = 0.03
    num_grasps: int = 16
    nms_pool: int = 64
    nms_distance: float = 0.02
    nms_angle: float = 30.0
    pad_standoff: float = 0.015
    placement: str = "wrap"
    deep_contacts: str = "wall"
    top_contacts: str = "filled"
    top_fill: str = "lowest"
    shadow_steps: int = 48
    width_margin: float = 0.005
    finger_gap: float = 0.0075
    finger_reach: float = 0.02
    palm_reach: float = 0.04
    finger_pixels: int = 12
    floor_margin: float = 0.005
    wrap_margin: float = 0.005
    wrap_fraction: float = 0.5
    palm_margin: float = 0.005
    min_enclosed: float = 0.005
    shortfall_scale: float = 0.0
    overwidth_scale: float = 0.0
    surrogate_temperature: float = 0.1

    def __post_init__(self):
        angles = tuple(float(a) for a in np.atleast_1d(np.asarray(self.angles, float)))
        if not angles or not all(math.isfinite(a) for a in angles):
            raise ValueError(f"PlanarSlicesConfig.angles must be finite numbers, got {angles}")
        object.__setattr__(self, "angles", angles)
        azimuths = tuple(float(a) for a in np.atleast_1d(np.asarray(self.view_azimuths, float)))
        if not all(math.isfinite(a) for a in azimuths):
            raise ValueError(f"PlanarSlicesConfig.view_azimuths must be finite numbers, got "
                             f"{azimuths}")
        object.__setattr__(self, "view_azimuths", azimuths)
        if not (0.0 < float(self.view_tilt) <= 90.0):
            raise ValueError(f"PlanarSlicesConfig.view_tilt must be in (0, 90] degrees, got "
                             f"{self.view_tilt!r}")
        object.__setattr__(self, "view_tilt", float(self.view_tilt))
        validate(self, view=Bound(choices=("top", "camera")),
                 canvas=Bound(choices=("auto", "inscribed", "full")),
                 approach=Bound(choices=("contacts", "vertical")),
                 top_fill=Bound(choices=("lowest", "shadow", "average")),
                 placement=Bound(choices=("wrap", "enclose", "contacts")),
                 deep_contacts=Bound(choices=("wall", "reject")),
                 top_contacts=Bound(choices=("filled", "measured")),
                 **{name: _COUNT for name in _INTS}, **{name: _COUNT0 for name in _INTS0},
                 **{name: _POSITIVE for name in _POSITIVE_FLOATS},
                 **{name: _NON_NEGATIVE for name in _NON_NEGATIVE_FLOATS},
                 **{name: Bound() for name in _ANY_FLOATS})
        for name in (*_INTS, *_INTS0):
            object.__setattr__(self, name, int(getattr(self, name)))
        for name in (*_POSITIVE_FLOATS, *_NON_NEGATIVE_FLOATS, *_ANY_FLOATS):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"PlanarSlicesConfig.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, value)
        check_num_grasps(self.num_grasps)
        if self.min_spread >= self.max_spread:
            raise ValueError("PlanarSlicesConfig.min_spread must be < max_spread")
        if self.min_grasp_depth >= self.max_grasp_depth:
            raise ValueError("PlanarSlicesConfig.min_grasp_depth must be < max_grasp_depth")
        if self.nms_pool < self.num_grasps:
            raise ValueError(f"PlanarSlicesConfig.nms_pool ({self.nms_pool}) must be >= "
                             f"num_grasps ({self.num_grasps})")
        if self.num_samples < self.nms_pool:
            raise ValueError(f"PlanarSlicesConfig.num_samples ({self.num_samples}) must be >= "
                             f"nms_pool ({self.nms_pool})")

    def canvas_kind(self) -> str:
        """``"inscribed"`` or ``"full"``: :attr:`canvas` with ``"auto"`` resolved by the view."""
        if self.canvas != "auto":
            return self.canvas
        return "inscribed" if self.view == "top" else "full"

    def replace(self, **changes: Any) -> PlanarSlicesConfig:
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)


@pytree_dataclass
class PlanarSlicesParams:
    """Differentiable weights of the planar-slices planner.

    Attributes:
      theta: the paper's theta, weights of the planar-grasp features ``[3]``
        (normal alignment, grasp-depth, spread).
      discount_scale: length (metres) that makes the paper's Delta dimensionless, ``[]``:
        discount = 1 / (1 + Delta / discount_scale).
    """

    theta: Float[HostOrDeviceArray, "3"]
    discount_scale: Float[HostOrDeviceArray, ""]

    @classmethod
    def create(cls, *, theta: Sequence[float] = (1.0, 1.0, 1.0),
               discount_scale: float = 0.01) -> PlanarSlicesParams:
        """Params from Python numbers (defaults: theta = (1, 1, 1), discount_scale = 1 cm)."""
        theta = np.asarray(theta, np.float32)
        if theta.shape != (3,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be 3 finite numbers, got {theta!r}")
        if not (np.isfinite(discount_scale) and discount_scale > 0):
            raise ValueError(f"discount_scale must be > 0, got {discount_scale!r}")
        return cls(jnp.asarray(theta), jnp.asarray(discount_scale, jnp.float32))


@pytree_dataclass
class Sizes:
    """The sizes the gripper and the data decide, as arrays ``[*batch]`` (traced).

    Attributes:
      band: B, the band searched (int32, at most the config's static ``band``).
      grid_resolution: the top view's metres per cell.
      max_spread: s_max (``gripper.max_width``).
      min_spread: smallest spread (``max(gripper.min_width, 5 mm)``).
      max_grasp_depth: delta_max (``gripper.finger_depth``).
      pad_width: the fingertip pad width (``gripper.pad_width``).
      pad_standoff: grasp origin behind the fingertips (``gripper.pad_height / 2``).
      finger_reach: floor search outside a contact (``1 cm + gripper.finger_thickness``).
    """

    band: Int[HostOrDeviceArray, "*batch"]
    grid_resolution: Float[HostOrDeviceArray, "*batch"]
    max_spread: Float[HostOrDeviceArray, "*batch"]
    min_spread: Float[HostOrDeviceArray, "*batch"]
    max_grasp_depth: Float[HostOrDeviceArray, "*batch"]
    pad_width: Float[HostOrDeviceArray, "*batch"]
    pad_standoff: Float[HostOrDeviceArray, "*batch"]
    finger_reach: Float[HostOrDeviceArray, "*batch"]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return jnp.shape(self.band)

    @classmethod
    def of_config(cls, config: PlanarSlicesConfig) -> Sizes:
        """The config's own values (batch shape ``()``): the kernel run on a config alone."""
        f32 = lambda name: jnp.asarray(getattr(config, name), jnp.float32)
        return cls(band=jnp.asarray(config.band, jnp.int32),
                   **{f.name: f32(f.name) for f in dataclasses.fields(cls) if f.name != "band"})


def auto_band(max_spread, focal, near_depth, *, multiple: int = 4):
    """Band B: pixels spanned by s_max at ``near_depth``, rounded up to ``multiple`` (NumPy).

    Scalars give a Python int, arrays an int32 array (elementwise).
    """
    max_spread, focal, near_depth = (np.asarray(x, np.float64)
                                     for x in (max_spread, focal, near_depth))
    if not (np.all(focal > 0) and np.all(near_depth > 0) and np.all(max_spread > 0)):
        raise ValueError("auto_band needs focal, near_depth and max_spread > 0")
    band = np.ceil(max_spread * focal / near_depth)
    band = np.maximum(multiple, np.ceil(band / multiple) * multiple).astype(np.int32)
    return int(band) if band.ndim == 0 else band


_CONFIG_FIELDS = {f.name for f in dataclasses.fields(PlanarSlicesConfig)}
_PARAM_FIELDS = {"theta", "discount_scale"}


def load_config(*, path: str | Path | None = None, **overrides: Any
                ) -> tuple[PlanarSlicesConfig, PlanarSlicesParams]:
    """Config and params from ``configs/planners/planar_slices.yaml`` (or ``path``).

    The YAML holds ``format_version``, a ``config`` mapping (PlanarSlicesConfig fields) and a
    ``params`` mapping (theta, discount_scale); keyword overrides go to either. The file is
    parsed once per process (:func:`jaxgrasp.config.load_yaml` caches it).

    Raises:
      ValueError: unknown keys or bad values.
    """
    if path is None:
        path = config_dir() / "planners" / "planar_slices.yaml"
    data = load_yaml(path, format_version=FORMAT_VERSION, keys=("config", "params"))
    cfg, prm = split_config(data, config_fields=_CONFIG_FIELDS, params_fields=_PARAM_FIELDS,
                            overrides=overrides, where=f"path: {str(path)!r}")
    for name in ("angles", "view_azimuths"):  # YAML lists: the config holds tuples
        if name in cfg:
            cfg[name] = tuple(cfg[name])
    return PlanarSlicesConfig(**cfg), PlanarSlicesParams.create(**prm)


def default_config(num_grasps: int = 16) -> PlanarSlicesConfig:
    """The paper's config (the YAML) for K = ``num_grasps``: NMS pool 16 K (at least the
    YAML's), sampled pairs 4 x the pool (at least the YAML's): sample more, reject later, so
    that the K slots fill wherever K distinct grasps exist."""
    num_grasps = check_num_grasps(num_grasps)
    yaml_config, _ = load_config()
    nms_pool = max(yaml_config.nms_pool, 16 * num_grasps)
    config, _ = load_config(num_grasps=num_grasps, nms_pool=nms_pool,
                            num_samples=max(yaml_config.num_samples, 4 * nms_pool))
    return config
