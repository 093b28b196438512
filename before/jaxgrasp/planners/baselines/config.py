"""Configs (static) and params (differentiable) of the baseline planners, and their YAML.

The paper defaults are the dataclass defaults and ``configs/planners/pca.yaml`` /
``antipodal.yaml`` (the tests check that the two agree); :func:`pca_default_config` and
:func:`antipodal_default_config` read the YAML once per process (:func:`jaxgrasp.config.load_yaml`
caches it).
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxgrasp.config import Bound, config_dir, load_yaml, split_config, validate
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import pytree_dataclass

__all__ = [
    "AntipodalConfig",
    "AntipodalParams",
    "PCAConfig",
    "PCAParams",
    "antipodal_default_config",
    "pca_default_config",
]

_POSITIVE = Bound(low=0, open_low=True)
_NON_NEGATIVE = Bound(low=0)
_COUNT = Bound(low=1, integer=True)
_FLAG = Bound(choices=(True, False))


@dataclasses.dataclass(frozen=True)
class PCAConfig:
    """Static settings of the PCA planner (seed 004's baseline).

    Attributes:
      num_rotations: grasps generated about the principal axis (seed 004: 32).
      num_grasps: K returned, best first (<= num_rotations).
      width_margin: extra opening (m) needed around the object's extent for the approach
        (0.02: 1 cm each side, the simulator's pre-grasp ``finger_clearance``).
      min_points: fewer valid points than this gives NO_GRASP_FOUND.
      complete_to_table: assume each visible point extends down to the table (single view).
      table_clearance: gap (m) kept between the fingertips and the table for approaches
        from above (the origin is raised if needed).
      reject_table_collisions: mark table-colliding poses invalid instead of ranking them lower.
      angle_jitter: start the rotations at a random angle in [0, 2 pi / R) drawn from the key.
      object_id: depth path: the segmentation id to grasp (None: the id with the most pixels);
        ignored without a segmentation.
      above_table: depth path without a segmentation: object points lie this far (m) above
        the fitted table.
      plane_iterations: depth path: RANSAC hypotheses of the table fit
        (:func:`jaxgrasp.perception.plane.fit_plane`).
      plane_inlier_threshold: depth path: inlier distance (m) of the table fit.
      max_points: depth path: for images of more than ``4 * max_points`` pixels (a static
        shape), the object's pixels are gathered into a cloud of at most this many points
        before the PCA (an object with more pixels keeps every ceil(count / max_points)-th
        one in raster order); smaller images go to the planner whole (masked).
    """

    num_rotations: int = 32
    num_grasps: int = 32
    width_margin: float = 0.02
    min_points: int = 10
    complete_to_table: bool = True
    table_clearance: float = 0.005
    reject_table_collisions: bool = False
    angle_jitter: bool = False
    object_id: int | None = None
    above_table: float = 0.005
    plane_iterations: int = 64
    plane_inlier_threshold: float = 0.005
    max_points: int = 8192

    def __post_init__(self):
        check_num_grasps(self.num_grasps)
        validate(self, num_rotations=_COUNT,
                 num_grasps=Bound(low=1, high=self.num_rotations, integer=True),
                 width_margin=_NON_NEGATIVE, min_points=_COUNT, complete_to_table=_FLAG,
                 table_clearance=_NON_NEGATIVE, reject_table_collisions=_FLAG,
                 angle_jitter=_FLAG, above_table=_NON_NEGATIVE, plane_iterations=_COUNT,
                 plane_inlier_threshold=_POSITIVE, max_points=_COUNT)
        if self.object_id is not None:
            validate(self, object_id=Bound(low=1, integer=True))


@pytree_dataclass
class PCAParams:
    """Differentiable weights of the PCA planner.

    Attributes:
      top_down_weight: weight of the approach's alignment with "down" (-table normal) in the
        score, a tie-breaker below the table-collision term (scalar, |weight| < 0.5).
    """

    top_down_weight: Float[Array, ""]

    @classmethod
    def default(cls) -> PCAParams:
        return cls(top_down_weight=jnp.asarray(0.1, jnp.float32))


@dataclasses.dataclass(frozen=True)
class AntipodalConfig:
    """Static settings of the antipodal sampler (Dex-Net 2.0 style).

    Attributes:
      num_grasps: K returned, best first.
      samples_per_grasp: M; K * M surface points are sampled and scored.
      friction_coef: mu; friction cone half-angle alpha = atan(mu) (gqcnn ``friction_coef``).
      depth_jump_threshold: depth step (m) to the next pixel along the gradient that makes an
        edge pixel (gqcnn ``depth_grad_thresh``).
      max_march_steps: pixels marched inwards from a sampled edge pixel (static bound).
      min_march_pixels: the opposite edge must be at least this many pixels away.
      normal_window: radius (pixels) of the window over which edge normals are averaged
        (the analogue of gqcnn's ``depth_grad_gaussian_sigma`` smoothing).
      grasp_depth: how far (m) below the deeper contact the grasp origin goes.
      min_grasp_depth: the origin must get at least this far below the deeper contact.
      finger_clearance: gap (m) kept between the fingertips and the surface beside a contact.
      line_radius: point-cloud path: largest distance (m) of the opposite point from the line.
      approach: point-cloud path: preferred approach direction (made perpendicular to the
        closing axis); default straight down.
      width_margin: extra opening (m) the fingers need around the contacts on the approach;
        feasible when ``width + width_margin <= max_width``. The fingers' centres land
        ``width_margin / 2 + finger_thickness / 2`` outside each contact, where the depth is
        checked.
    """

    num_grasps: int = 16
    samples_per_grasp: int = 8
    friction_coef: float = 0.5
    depth_jump_threshold: float = 0.01
    max_march_steps: int = 64
    min_march_pixels: int = 2
    normal_window: int = 2
    grasp_depth: float = 0.015
    min_grasp_depth: float = 0.005
    finger_clearance: float = 0.003
    line_radius: float = 0.004
    approach: tuple[float, float, float] = (0.0, 0.0, -1.0)
    width_margin: float = 0.02

    def __post_init__(self):
        object.__setattr__(self, "approach", tuple(float(v) for v in self.approach))
        check_num_grasps(self.num_grasps)
        validate(self, samples_per_grasp=_COUNT, friction_coef=_POSITIVE,
                 depth_jump_threshold=_POSITIVE, max_march_steps=_COUNT,
                 min_march_pixels=_COUNT, normal_window=Bound(low=0, integer=True),
                 grasp_depth=_NON_NEGATIVE, min_grasp_depth=_NON_NEGATIVE,
                 finger_clearance=_NON_NEGATIVE, line_radius=_POSITIVE,
                 width_margin=_NON_NEGATIVE)
        if len(self.approach) != 3 or not np.linalg.norm(self.approach) > 0:
            raise ValueError(f"AntipodalConfig.approach must be a non-zero 3-vector, got "
                             f"{self.approach}")

    @property
    def num_candidates(self) -> int:
        return self.num_grasps * self.samples_per_grasp

    @property
    def cone_half_angle(self) -> float:
        return math.atan(self.friction_coef)


@pytree_dataclass
class AntipodalParams:
    """Differentiable weights of the antipodal sampler's score.

    Attributes:
      antipodality_weight: weight of the normalised friction-cone margin (scalar).
      width_weight: penalty on width / max_width (scalar).
    """

    antipodality_weight: Float[Array, ""]
    width_weight: Float[Array, ""]

    @classmethod
    def default(cls) -> AntipodalParams:
        return cls(jnp.asarray(1.0, jnp.float32), jnp.asarray(0.0, jnp.float32))


def _yaml_config(name: str, config_cls, params_cls) -> dict:
    """The ``config`` mapping of configs/planners/<name>.yaml (read once per process)."""
    data = load_yaml(config_dir() / "planners" / f"{name}.yaml", what=f"configs/planners/"
                     f"{name}.yaml", keys=("planner", "config", "params"))
    config, _ = split_config(data, config_fields=[f.name for f in dataclasses.fields(config_cls)],
                             params_fields=[f.name for f in dataclasses.fields(params_cls)],
                             where=f"configs/planners/{name}.yaml")
    return config


def pca_default_config(num_grasps: int) -> PCAConfig:
    """The paper's PCA config (pca.yaml) returning ``num_grasps`` grasps.

    ``num_rotations`` is raised to ``num_grasps`` when more grasps than the paper's 32
    rotations are asked for.
    """
    num_grasps = check_num_grasps(num_grasps)
    config = _yaml_config("pca", PCAConfig, PCAParams)
    config["num_rotations"] = max(int(config.get("num_rotations", 32)), num_grasps)
    return PCAConfig(**{**config, "num_grasps": num_grasps})


def antipodal_default_config(num_grasps: int) -> AntipodalConfig:
    """The antipodal sampler's config (antipodal.yaml) returning ``num_grasps`` grasps."""
    num_grasps = check_num_grasps(num_grasps)
    return AntipodalConfig(**{**_yaml_config("antipodal", AntipodalConfig, AntipodalParams),
                              "num_grasps": num_grasps})
