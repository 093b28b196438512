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
        with B the paper's k1 = k2 = 1; with A 417 and 417 here (the paper's 3 and 10),
        B's setting moved to A's scale. See below.

    Reconstruction (eq. 6 shapes, issue 13, session 7). The paper gives k1 = 3, k2 = 10 for
    distance A and k1 = k2 = 1 for B (section 2.6, section 3.1.3) without the magnitudes
    of its distances. k1 sets how far a failure's demotion reaches. With a new pose every
    trial (the Fig. 8 protocol) the candidates of another pose of the same object lie at
    about beta = 4.3 from a stored failure (session 6's measurement, against a median best
    match of kappa = 3.0), and at session 6's k1 = 0.011, f(4.3) = 0.18: one failure made an
    entry about five times dearer on every pose of the object. As the simulated grasps of
    the best entry lift 70-90 % of the poses, not all, feedback moved the planner from the
    best entry to worse ones (the rock: the flashlight entries demoted after single
    failures, then the bowl entry, 0 of 7, and the bottle entry, 0 of 5). Measured on
    development families (egg, hex prism, mug, banana; 30 trials each, 3-finger hand,
    distance B, papers' rule), lifts with feedback over the 120 trials: k1 = 0.011 (session
    6's choice, A's 3 moved to B's scale) 48, 0.0755 59, 0.302 72, the paper's 1.0 80; no
    feedback 77 (``experiments/seed004_fig8.py --dev ... --feedback-k K1,1``). So B keeps
    the paper's 1, 1: f(beta) = 1/2 at beta = 0.83 while the median best match is
    kappa = 2.55 (12 development scenes: egg, hex prism, mug, bolt, banana, cone; packaged
    3-finger library), so only candidates much closer to a failure than to any template
    (a retry of the same view, as in Table 1 rows e and f) are demoted. For A the same
    shapes at A's scale: the median best match there is sigma = 0.125 on those scenes, so
    k = 1 x (2.55 / 0.125)^2 = 417 for both (the paper's A values 3 and 10 would demote
    every candidate within several typical match distances). The parallel jaw's distances
    are smaller still (median 0.0185 A, 0.435 B on the same scenes), so there a failure
    reaches further: the marker and rock runs of Fig. 8 measure that.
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


# eq. 6 shapes (TemplateParams docstring): the paper's B setting (k1 = k2 = 1), and for A
# the same shapes moved to A's measured scale, (2.55 / 0.125)^2 = 417.
A_FEEDBACK_K1 = 417.0
A_FEEDBACK_K2 = 417.0
B_FEEDBACK_K1 = 1.0
B_FEEDBACK_K2 = 1.0


def default_params(distance: str) -> TemplateParams:
    """The paper's weights (section 3.1.3) for distance "A" or "B"."""
    if distance not in ("A", "B"):
        raise ValueError(f"distance must be 'A' or 'B', got {distance!r}")
    k1, k2 = ((A_FEEDBACK_K1, A_FEEDBACK_K2) if distance == "A"
              else (B_FEEDBACK_K1, B_FEEDBACK_K2))
    f = lambda v: jnp.asarray(v, jnp.float32)
    return TemplateParams(
        w1=f(50.0), w2=f(12.0), k_surface=f(2.0), k_void=f(1.0), k_occlusion=f(0.0),
        k_background=f(1.0), k0=f(500.0), k1=f(k1), k2=f(k2),
    )


@functools.lru_cache(maxsize=2)
def _cached_default_params(distance: str) -> TemplateParams:
    """default_params, made once per distance (its arrays are immutable)."""
    return default_params(distance)

