"""Static config and differentiable weights of the template planner (paper defaults)."""

from __future__ import annotations

import dataclasses
import functools

import jax.numpy as jnp
from jaxtyping import Array, Float

from jaxgrasp.config import Bound, validate
from jaxgrasp.grippers import GripperSpec
from jaxgrasp.planners import MAX_NUM_GRASPS
from jaxgrasp.types import pytree_dataclass

__all__ = ["TemplateConfig", "TemplateParams", "default_params"]


@dataclasses.dataclass(frozen=True)
class TemplateConfig:
    """Static settings of the template planner (paper defaults).

    Attributes:
      num_tiles: the paper's n (heightmaps are n x n), 30.
      template_width: side of a heightmap in metres (0.15 PR2, 0.25 Barrett); None takes
        ``GripperSpec.template_width``.
      num_rotations: the paper's r, rotations about each height axis, 16.
      max_facets: hull facets kept per object (16; the paper sets no number), the largest
        first, near-duplicates (same normal within 10 degrees, centres within 1.5 tiles)
        dropped. Measured (issue 13, ``experiments/templates_facet_cap.py``, scipy hulls,
        packaged PR2 library): the cap does change the chosen grasps. On the first seed 004
        test family (banana, seed 0) the capped planner saw 256 candidate heightmaps, the
        uncapped one (1024) 1664, and the top grasp and all of the top 16 differed; the
        run over all 42 test families did not finish on the shared 2-core CPU (the
        uncapped program took 2.5 min to compile), so the default is left for the
        owners of the seed 004 results to decide with the full table.
      max_objects: object clusters planned on.
      num_object_points: object points per cluster used for heightmaps (padded subsample,
        256).
      occlusion_threshold: distance (tiles) of a sight line from a tile centre below which it
        occludes the tile's line S (the paper's threshold on the distance to conv({v} u S)).
      height_range: (low, high) clip of the heights in metres; None takes
        (-template_width, template_width / 2).
      distance: "A" (eq. 4) or "B" (eq. 5); the paper prefers B.
      max_approach_up: a grasp whose approach direction has a component along the table
        normal above this approaches from below the table and is infeasible.
      min_grasp_height: lowest height of the grasp origin above the table (metres).
      table_clearance: a grasp whose open hand (every gripper box, at the grasp and at the
        pre-grasp, :func:`jaxgrasp.grippers.open_hand_corners`) comes closer than this
        to the table plane (metres) is infeasible (a negative value lets the hand below
        the table: no check). Not in the paper's text: its robots
        executed "the best [grasp] that was reachable", with the PR2 pipeline's collision
        check against the table; this is that check for the table.
      max_retreat: a grasp whose hand would come closer than ``table_clearance`` to the
        table is first moved back along its approach until it clears it, by at most this
        (metres, 0.03: the PR2-like jaw's finger reach; 0 disables), provided the approach
        descends (rises at least 0.3 m per metre of retreat). Not in the paper: a
        planner-side stand-in for the compliant approach of its WAM ("a desired force of
        -1 N along the approaching direction") and the stop at the table; without it a
        grasp learned on a taller object puts the fingers into the table under a low one
        (a lying marker).
      workspace_min, workspace_max: box (world frame) the grasp origin must lie in.
      chunk_size: candidates per chunk of the |C| x |L| computation (None: about 2^25 tile
        pairs per chunk).
      finger_clearance, pregrasp_offset: how the rollout protocol opens and places the hand
        (the defaults of ``jaxgrasp.sim.config.SimConfig``, whose values the table check
        assumes; a test keeps them equal): the open hand's boxes are posed with them
        (:func:`jaxgrasp.grippers.open_hand_corners`).
      num_grasps: K, grasps returned per scene (at most ``MAX_NUM_GRASPS``).
    """

    num_tiles: int = 30
    template_width: float | None = None
    num_rotations: int = 16
    max_facets: int = 16
    max_objects: int = 4
    num_object_points: int = 256
    occlusion_threshold: float = 0.5
    height_range: tuple[float, float] | None = None
    distance: str = "B"
    max_approach_up: float = 0.2
    min_grasp_height: float = 0.0
    table_clearance: float = 0.002
    max_retreat: float = 0.03
    workspace_min: tuple[float, float, float] = (-0.6, -0.6, -0.05)
    workspace_max: tuple[float, float, float] = (0.6, 0.6, 0.8)
    chunk_size: int | None = None
    finger_clearance: float = 0.01
    pregrasp_offset: float = 0.05
    num_grasps: int = 16

    def __post_init__(self):
        validate(self, num_tiles=Bound(2, 100, integer=True),
                 num_rotations=Bound(1, 360, integer=True),
                 max_facets=Bound(1, 1024, integer=True),
                 max_objects=Bound(1, 64, integer=True),
                 num_object_points=Bound(4, 1 << 16, integer=True),
                 occlusion_threshold=Bound(0.0, open_low=True),
                 distance=Bound(choices=("A", "B")),
                 max_retreat=Bound(0.0),
                 finger_clearance=Bound(0.0), pregrasp_offset=Bound(0.0),
                 num_grasps=Bound(1, MAX_NUM_GRASPS, integer=True))
        if self.template_width is not None:
            validate(self, template_width=Bound(0.0, open_low=True))
        if self.chunk_size is not None:
            validate(self, chunk_size=Bound(1, integer=True))
        if self.height_range is not None:
            object.__setattr__(self, "height_range", tuple(float(v) for v in self.height_range))
        for name in ("workspace_min", "workspace_max"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))

    def width(self) -> float:
        """The template width (metres); requires it to be set."""
        if self.template_width is None:
            raise ValueError("TemplateConfig.template_width is None; use for_gripper()")
        return float(self.template_width)

    def heights(self) -> tuple[float, float]:
        """(low, high) height clip in metres."""
        if self.height_range is not None:
            return self.height_range
        w = self.width()
        return (-w, 0.5 * w)

    def for_gripper(self, gripper: GripperSpec) -> TemplateConfig:
        """This config with the template width taken from the gripper where unset."""
        if self.template_width is not None:
            return self
        return dataclasses.replace(self, template_width=float(gripper.template_width))


@pytree_dataclass
class TemplateParams:
    """Differentiable weights of the distances and the matching cost.

    Attributes:
      w1, w2: distance A weights (surface-surface, other), the paper's w1 = 50, w2 = 12.
      k_surface, k_void, k_occlusion, k_background: distance B region weights, the paper's
        k_s = 2, k_v = 1, k_o = 0, k_b = 1.
      k0: distance B shape weight, the paper's k0 = 500.
      k1, k2: matching-cost shapes for beta and gamma (eq. 6), f_k(x) = 1 - exp(-k x^2):
        with A the paper's k1 = 3 and k2 = 268 here (the paper's 10); with B k1 = 0.011
        here (the paper's 1) and the paper's k2 = 1. See below.

    Reconstruction (eq. 6 shapes): the paper gives k1 = 3, k2 = 10 for distance A and
    k1 = k2 = 1 for B (section 2.6, Fig. 6) without the magnitudes of its distances, which
    depend on units and tile counts it does not give. Here kappa is about 16 times sigma:
    on development objects (egg, hex prism, mug, bolt, banana, cone; 3-finger hand, 12
    scenes, never a test family) the best match has median sigma_A = 0.185 and median
    kappa = 3.03, and a failure on another pose of the same object lies at beta_B = 4.3
    from the new candidates. With B's k1 = 1, f(beta) is 1 - exp(-18) there, so failures
    changed a ranking only on a retry of the very same view (Fig. 8: the first 12 trials
    identical with and without feedback), while A's k1 = 3 demotes such candidates about
    tenfold. The two papers' settings thus disagree by the scale factor (3.03 / 0.185)^2 =
    268; each distance here takes beta's shape from A's setting and gamma's from B's, each
    moved to its own scale: k1 = 3 (A), 3 / 268 = 0.011 (B); k2 = 268 (A), 1 (B). beta
    acts per candidate (candidates like a failed one are demoted, by about 10 at a typical
    match distance); gamma penalises every candidate of an entry, and at A's k2 = 10 (or
    B's rescaled to 0.037) one failure at a typical distance condemned an entry for good.
    Measured on development families (3-finger hand, Fig. 8 protocol, 30 trials each,
    papers' rule; egg, hex prism, mug, banana): with feedback under A, k2 = 10 lifted 21,
    22, 8, 0 and k2 = 268 21, 22, 15, 1 (no feedback 20, 21, 12, 4); under B, k2 = 0.037
    24, 24, 7 (egg, hex prism, mug) and k2 = 1 24, 24, 13, 1 (no feedback 26, 17, 15, 5).
    Feedback helps some objects and costs others a few trials; it is not a gain on average.
    """

    w1: Float[Array, ""]
    w2: Float[Array, ""]
    k_surface: Float[Array, ""]
    k_void: Float[Array, ""]
    k_occlusion: Float[Array, ""]
    k_background: Float[Array, ""]
    k0: Float[Array, ""]
    k1: Float[Array, ""]
    k2: Float[Array, ""]


# eq. 6 shapes (TemplateParams docstring): beta's from the paper's A setting (k1 = 3),
# gamma's from its B setting (k2 = 1), each moved to the other distance's measured scale.
A_FEEDBACK_K2 = 268.0
B_FEEDBACK_K1 = 0.011
B_FEEDBACK_K2 = 1.0


def default_params(distance: str) -> TemplateParams:
    """The paper's weights (section 3.1.3) for distance "A" or "B"."""
    if distance not in ("A", "B"):
        raise ValueError(f"distance must be 'A' or 'B', got {distance!r}")
    k1, k2 = (3.0, A_FEEDBACK_K2) if distance == "A" else (B_FEEDBACK_K1, B_FEEDBACK_K2)
    f = lambda v: jnp.asarray(v, jnp.float32)
    return TemplateParams(
        w1=f(50.0), w2=f(12.0), k_surface=f(2.0), k_void=f(1.0), k_occlusion=f(0.0),
        k_background=f(1.0), k0=f(500.0), k1=f(k1), k2=f(k2),
    )


@functools.lru_cache(maxsize=2)
def _cached_default_params(distance: str) -> TemplateParams:
    """default_params, made once per distance (its arrays are immutable)."""
    return default_params(distance)

