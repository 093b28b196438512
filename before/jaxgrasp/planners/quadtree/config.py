"""Static config, cost weights and the YAML loader of the quadtree planner (seed 000)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxgrasp.config import Bound, config_dir, load_yaml, split_config, validate
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.types import pytree_dataclass

__all__ = ["FORMAT_VERSION", "QuadtreeConfig", "QuadtreeParams", "default_params",
           "load_config"]

FORMAT_VERSION = 1
_INT1 = Bound(low=1, integer=True)
_INT0 = Bound(low=0, integer=True)


@dataclasses.dataclass(frozen=True)
class QuadtreeConfig:
    """Static settings of the quadtree planner (hashable; static under jit).

    The paper gives no numbers for these. The gripper's sizes (stroke, finger thickness, pad
    width) are not here: they come with the inputs as a ``GripperGeometry`` in metres and a
    pixel size (an array), and become pixel counts inside ``plan`` (traced), so a new camera
    distance or a new gripper of the kind never compiles again. What stays static are the
    *maxima* that size the loops (``max_stroke_px``, ``max_finger_thickness_px``,
    ``max_pad_width_px``): the march and the finger rectangles are laid out for them and
    masked to the actual sizes. The defaults cover a PR2-like gripper (9 cm stroke, 1 cm
    fingers, 2.2 cm pads) down to 0.35 mm per pixel (256 px stroke); a stroke longer than
    ``max_stroke_px`` pixels is cut to it (``info["stroke_clipped"]`` says so), finger and
    pad sizes above their maxima likewise.

    Attributes:
      threshold: a uint8 pixel is object when ``> threshold`` (bool images are taken as is).
      max_levels: deepest quadtree level (level l has 2^l x 2^l windows); 10 reaches pixel
        level for bounding boxes up to 1024 pixels.
      max_nodes: nodes kept per level (padding + mask).
      num_grasps: K, grasps returned (best first).
      max_cost: the paper's user-specified maximum cost; the search stops at the first level
        whose best feasible cost is below it, and only grasps below it are valid.
      mu: friction coefficient of the friction cone (half-angle atan(mu)).
      cone_margin: b = (1 + cone_margin) / atan(mu) in :func:`default_params`.
      max_stroke_px: the longest stroke (the paper's maximum grip length) in pixels the
        search is laid out for: the opposite-point march has ``max_stroke_px + probe_steps
        + 4`` steps.
      max_finger_thickness_px: the thickest finger (along the closing axis), pixels.
      max_pad_width_px: the widest pad (across the closing axis), pixels.
      finger_clearance_px: gap between a contact and its finger rectangle: skips the shell and
        tolerates a misalignment of atan(clearance / (pad_width / 2)) between the pad and
        the edge (the pad closes onto the edge; only the approach must be free).
      collision_candidates: cheapest feasible candidates per level checked for collision.
      probe_steps: one-pixel steps of the probe that decides the inward sense of a normal.
      cc_max_iterations: bound on the label-propagation iterations of connected components.
    """

    threshold: int = 127
    max_levels: int = 10
    max_nodes: int = 1024
    num_grasps: int = 1
    max_cost: float = 0.3
    mu: float = 0.5
    cone_margin: float = 0.05
    max_stroke_px: int = 256
    max_finger_thickness_px: int = 32
    max_pad_width_px: int = 64
    finger_clearance_px: int = 6
    collision_candidates: int = 64
    probe_steps: int = 6
    cc_max_iterations: int = 256

    def __post_init__(self):
        validate(self, threshold=Bound(low=0, high=254, integer=True),
                 max_levels=Bound(low=1, high=14, integer=True), max_nodes=_INT1,
                 num_grasps=_INT1, max_cost=Bound(), mu=Bound(low=0, open_low=True),
                 cone_margin=Bound(low=0), max_stroke_px=_INT1,
                 max_finger_thickness_px=_INT1, max_pad_width_px=_INT1,
                 finger_clearance_px=_INT0, collision_candidates=_INT1,
                 probe_steps=Bound(low=2, integer=True), cc_max_iterations=_INT1)
        check_num_grasps(self.num_grasps)

    @property
    def march_steps(self) -> int:
        """One-pixel steps of the opposite-point march (covers the longest stroke)."""
        return self.max_stroke_px + self.probe_steps + 4


@pytree_dataclass
class QuadtreeParams:
    """Cost weights (differentiable leaves): cost = a sigma_g + b theta_n + c d_cm.

    Attributes:
      a: weight of the curvature sigma_g (the paper's a), scalar array.
      b: weight of the parallelism theta_n (the paper's b), scalar array.
      c: weight of the centre distance d_cm (the paper's c), scalar array.
    """

    a: Float[Array, ""]
    b: Float[Array, ""]
    c: Float[Array, ""]


def default_params(config: QuadtreeConfig, *, a: float = 0.5, c: float = 0.5,
                   b: float | None = None) -> QuadtreeParams:
    """Default weights; b = (1 + cone_margin) / atan(mu) so pairs outside the cone cost > 1."""
    if b is None:
        b = (1.0 + config.cone_margin) / math.atan(config.mu)
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return QuadtreeParams(a=f32(a), b=f32(b), c=f32(c))


def load_config(*, path: str | Path | None = None, **overrides: Any
                ) -> tuple[QuadtreeConfig, QuadtreeParams]:
    """Reads ``configs/planners/quadtree.yaml`` (or ``path``): returns (config, params).

    The YAML holds a ``config`` mapping of :class:`QuadtreeConfig` fields and a ``params``
    mapping with ``a`` and ``c`` (and optionally ``b``; default from mu). ``overrides``
    replace config fields or weights. The file is parsed once per process
    (:func:`jaxgrasp.config.load_yaml`).
    """
    path = config_dir() / "planners" / "quadtree.yaml" if path is None else Path(path)
    data = load_yaml(path, format_version=FORMAT_VERSION, keys=("config", "params"))
    cfg, prm = split_config(data, config_fields=[f.name for f in dataclasses.fields(
        QuadtreeConfig)], params_fields=("a", "b", "c"), overrides=overrides, where=str(path))
    config = QuadtreeConfig(**cfg)
    return config, default_params(config, **prm)
