"""Seed 000: a fast planar grasp planner on binary images (quadtree sampling of the boundary).

The paper's pipeline, as pure functions of one image (``plan``, the protocol of
:mod:`jaxgrasp.planners.protocol`; ``protocol.batched`` maps it over any leading axes), one
file per stage: :mod:`.represent` (section II), :mod:`.search` (section III), :mod:`.lift`
(3D), :mod:`.config`, and :mod:`.planner` (inputs, the host-side ``prepare``, ``plan``):

1. Image representation (paper section II). Threshold, keep the largest 8-connected blob,
   eliminate holes (negative of the blob, flood the background from the border with
   4-connectivity, add the unreached holes back), smooth with the 3x3 binomial (Gaussian,
   ``ksize=3``) kernel and take 3x3 Sobel gradients. The final uint8 image has exterior 0,
   interior 255 and a boundary shell two pixels wide (the solid pixels with a 4-neighbour
   outside and the outside pixels with a 4-neighbour inside) whose grey level 1..254 encodes
   the gradient orientation o in [0, pi): ``grey = 1 + floor(o * 254 / pi)``. The smoothed
   binary image holds multiples of 1/16 and its Sobel gradients are exact in float32, so the
   JAX path and the OpenCV reference (``tests/reference_quadtree.py``) agree exactly up to
   the float32 ``atan2`` (grey level +-1 where the angle falls on a quantisation boundary).
   Connected components use max-label propagation with pointer jumping under a
   ``lax.while_loop`` bounded by ``QuadtreeConfig.cc_max_iterations``.
2. Quadtree sampling (section III). Level l splits the object's bounding box into
   2^l x 2^l windows; a window without shell pixels is discarded; each remaining window
   gives the first shell pixel on its x-midline (the column through its centre, scanned
   top to bottom) and on its y-midline (the row through its centre, scanned left to right).
   Levels run breadth-first: the nodes of level l + 1 are the children of the kept nodes of
   level l, compacted to ``max_nodes`` (padding + mask; ``info["truncated"]`` says when
   nodes were dropped). The search stops after the first level whose best cost is below
   ``max_cost``, at pixel level (windows of one pixel), or after ``max_levels``.
3. Features of each sampled point p with grey level g (normal line at angle o(g), the bin
   centre): the inward sense of the normal is the one along which a short probe reaches the
   interior (255) before the exterior (0); the opposite contact is the first non-interior
   pixel after the ray has entered the interior (a vectorised march in one-pixel steps in
   fixed-point arithmetic, the same answer as the paper's binary search on this two-valued
   line; consecutive samples are 8-neighbours, so the march never jumps over a shell pixel,
   and where it steps diagonally from the interior into the exterior, the shell pixel beside
   the step gives the normal).
   - sigma_g (curvature): circular standard deviation of the shell orientations in the
     window, on the doubled angle because orientations have period pi:
     ``sigma_g = sqrt(2 (1 - R)) / 2`` with ``R = |mean(exp(2 i o))|`` (radians, in
     [0, 0.71]). The paper's plain standard deviation of the grey-level histogram would call
     a straight edge at o ~ 0 (grey 1 and 254 mixed) curved; this is the reconstruction.
   - theta_n (parallelism): angle between the two normal lines, in [0, pi / 2].
   - d_cm: perpendicular distance from the centre of area to the grasp line, divided by
     half the diagonal of the object's bounding box (so d_cm <= 1 inside the box).
   - cost = a * sigma_g + b * theta_n + c * d_cm (the paper's a, b, c). The line p -> p' lies
     along the first normal, so the first contact is inside its friction cone; the second is
     inside its cone iff theta_n <= atan(mu). With a, c >= 0, choosing
     ``b = (1 + cone_margin) / atan(mu)`` makes every pair outside the cone cost more than 1
     (the paper: "tuned the parallelism coefficient to return a value greater than unity for
     unstable configurations"). The cone is also checked explicitly.
   - Collision, the paper's linear model of parallel fingers: a rectangle per finger, outside
     each contact along the closing axis, from ``finger_clearance_px`` to
     ``finger_clearance_px`` plus the finger's thickness and the pad's width across, must
     hold no object pixel (shell or interior); the opening must lie within the gripper's
     stroke. The gripper's sizes in pixels are traced values (from its ``GripperGeometry``
     and the pixel size); the march and the rectangles are laid out for the config's static
     maxima (``max_stroke_px``, ``max_finger_thickness_px``, ``max_pad_width_px``) and
     masked to the actual sizes, so the answer is the same as with exact-size loops.
     Only the ``collision_candidates`` cheapest feasible candidates of a level are checked.
4. Output: K grasps (best first) in the image-plane frame (below), the contact pixels and
   features in ``PlanResult.info``, and :func:`lift_to_3d` / the depth entry for 3D.

Two registry entries: ``quadtree`` (``InputKind.DEPTH``: ``prepare`` builds the binary top view
of a top-down depth map, the support frame when the pose is unknown, the pixel size as an
array, and cuts the top view to a crop bucket, ``planner.CROP_SIZES``, that holds every
object pixel: the plan is the full image's, bit for bit, on fewer pixels) and ``quadtree_image`` (``InputKind.BINARY_IMAGE``: image, pixel size, gripper).

Image-plane frame: x = column * pixel_size, y = row * pixel_size, z = 0 on the part's top face
and +z into the image (for a top-down camera, the viewing direction: the approach). A grasp's
closing axis (+x of the grasp frame) runs from contact 1 (the sampled point) to contact 2.
"""
from __future__ import annotations

import functools
from typing import Any

import jax

from jaxgrasp.grippers import GripperKind, pr2_gripper
from jaxgrasp.planners import check_num_grasps, protocol
from jaxgrasp.planners.quadtree.config import (
    FORMAT_VERSION,
    QuadtreeConfig,
    QuadtreeParams,
    default_params,
    load_config,
)
from jaxgrasp.planners.quadtree.lift import lift_to_3d
from jaxgrasp.planners.quadtree.planner import (
    DEFAULT_PIXEL_SIZE,
    DepthInputs,
    ImageInputs,
    RepresentationInputs,
    plan_depth,
    plan_image,
    plan_representation,
    prepare_depth,
    prepare_image,
    prepare_representation,
)
from jaxgrasp.planners.quadtree.represent import (
    ImageRepresentation,
    binarize,
    fill_holes,
    largest_component,
    represent,
    sobel,
)
from jaxgrasp.planners.quadtree.search import grasp_cost
from jaxgrasp.types import DepthBatch, PlanResult

__all__ = [
    "FORMAT_VERSION",
    "DepthInputs",
    "ImageInputs",
    "ImageRepresentation",
    "QuadtreeConfig",
    "QuadtreeParams",
    "RepresentationInputs",
    "binarize",
    "default_params",
    "fill_holes",
    "grasp_cost",
    "largest_component",
    "lift_to_3d",
    "load_config",
    "make_quadtree",
    "make_quadtree_image",
    "plan",
    "plan_from_depth",
    "plan_on_representation",
    "represent",
    "sobel",
]

_PAPER = "seed 000: a fast planar grasp planner on binary images, quadtree sampling of the boundary"


def _check_config(config: Any) -> QuadtreeConfig:
    if not isinstance(config, QuadtreeConfig):
        raise TypeError(f"config must be a QuadtreeConfig, got {type(config).__name__}")
    return config


@functools.cache
def make_quadtree(config: QuadtreeConfig) -> protocol.Planner:
    """The depth planner (top-down camera) as a :class:`~jaxgrasp.planners.protocol.Planner`.

    ``prepare(batch, *, gripper, table_height=None, min_height=0.005)`` is
    :func:`.planner.prepare_depth`; ``plan`` is :func:`.planner.plan_depth`. Cached on the
    config: the same config gives the same planner and so the same compiled program.
    """
    _check_config(config)
    return protocol.Planner(name="quadtree", init_params=lambda: default_params(config),
                            prepare=prepare_depth,
                            plan=functools.partial(plan_depth, config=config), config=config)


@functools.cache
def make_quadtree_image(config: QuadtreeConfig) -> protocol.Planner:
    """The binary-image planner: ``prepare(images, *, gripper, pixel_size)``, ``plan``."""
    _check_config(config)
    return protocol.Planner(name="quadtree_image", init_params=lambda: default_params(config),
                            prepare=prepare_image,
                            plan=functools.partial(plan_image, config=config), config=config)


@functools.cache
def _make_representation(config: QuadtreeConfig) -> protocol.Planner:
    """Stages 2-4 only, on :func:`represent` outputs (the paper's planning time)."""
    return protocol.Planner(name="quadtree_representation",
                            init_params=lambda: default_params(config),
                            prepare=prepare_representation,
                            plan=functools.partial(plan_representation, config=config),
                            config=config)


def _default_config(num_grasps: int) -> QuadtreeConfig:
    """The YAML's config (configs/planners/quadtree.yaml) with ``num_grasps``."""
    return load_config(num_grasps=check_num_grasps(num_grasps))[0]


for _name, _make, _kind in (("quadtree", make_quadtree, protocol.InputKind.DEPTH),
                            ("quadtree_image", make_quadtree_image,
                             protocol.InputKind.BINARY_IMAGE)):
    protocol.register(protocol.PlannerEntry(
        name=_name, make=_make, default_config=_default_config, input_kind=_kind,
        gripper_kinds=(GripperKind.PARALLEL_JAW.value,), paper=_PAPER))


def _params(params: QuadtreeParams | None, config: QuadtreeConfig) -> QuadtreeParams:
    if params is None:
        return default_params(config)
    if not isinstance(params, QuadtreeParams):
        raise TypeError(f"params must be QuadtreeParams or None, got {type(params).__name__}")
    return params


_KEY = jax.random.key(0)  # the planner is deterministic; batched() wants a key


def plan(params: QuadtreeParams | None, images: Any, *, config: QuadtreeConfig | None = None,
         gripper: Any = None, pixel_size: Any = DEFAULT_PIXEL_SIZE,
         key: Any = None) -> PlanResult:
    """Plans planar parallel-jaw grasps on binary images (the ``quadtree_image`` planner).

    Args:
      params: cost weights (``None``: :func:`default_params` of ``config``).
      images: ``[*batch, H, W]`` uint8 (object where ``> config.threshold``) or bool.
      config: static settings (default :class:`QuadtreeConfig`).
      gripper: a parallel-jaw ``GripperSpec`` / ``GripperGeometry`` (default the PR2's).
      pixel_size: metres per pixel, scalar or ``[*batch]``.
      key: unused (the planner is deterministic); accepted for the common signature.
    Returns:
      PlanResult with batch shape ``*batch`` (see :func:`.planner.plan_image`).
    """
    config = _check_config(QuadtreeConfig() if config is None else config)
    planner = make_quadtree_image(config)
    inputs = planner.prepare(images, gripper=pr2_gripper() if gripper is None else gripper,
                             pixel_size=pixel_size)
    return protocol.batched(planner)(_params(params, config), inputs,
                                     _KEY if key is None else key)


def plan_on_representation(params: QuadtreeParams | None, rep: ImageRepresentation, *,
                           config: QuadtreeConfig | None = None, gripper: Any = None,
                           pixel_size: Any = DEFAULT_PIXEL_SIZE) -> PlanResult:
    """Stages 2-4 only (the paper's planning time): :func:`plan` on a :func:`represent` output.

    Returns:
      PlanResult as :func:`plan` (without ``info["cc_converged"]``).
    """
    config = _check_config(QuadtreeConfig() if config is None else config)
    planner = _make_representation(config)
    inputs = planner.prepare(rep, gripper=pr2_gripper() if gripper is None else gripper,
                             pixel_size=pixel_size)
    return protocol.batched(planner)(_params(params, config), inputs, _KEY)


def plan_from_depth(batch: DepthBatch, *, gripper: Any, key: Any = None, num_grasps: int = 1,
                    params: QuadtreeParams | None = None, table_height: float | None = None,
                    min_height: float = 0.005, **options: Any) -> PlanResult:
    """Plans top-down grasps from depth maps seen by a top-down camera (the ``quadtree`` entry).

    Args:
      batch: depth ``[*batch, H, W]`` and camera.
      gripper: a parallel-jaw gripper (stroke, finger thickness, pad width).
      key: unused (deterministic planner).
      num_grasps: K.
      params: cost weights (default :func:`default_params`).
      table_height: z of the table top (default: the median world z of the valid pixels).
      min_height: height above the table that makes a pixel an object pixel.
      **options: QuadtreeConfig fields (over the YAML's).
    Returns:
      PlanResult with grasps ``[*batch, K]`` in the world frame (approach -z), or the camera
      frame without a pose (:func:`.planner.plan_depth`).
    Raises:
      ValueError: the shared depth rule (:mod:`jaxgrasp.perception.validate`), ``num_grasps``
        outside [1, ``MAX_NUM_GRASPS``], a gripper that is not a parallel jaw.
    """
    config = load_config(num_grasps=check_num_grasps(num_grasps), **options)[0]
    planner = make_quadtree(config)
    inputs = planner.prepare(batch, gripper=gripper, table_height=table_height,
                             min_height=min_height)
    return protocol.batched(planner)(_params(params, config), inputs,
                                     _KEY if key is None else key)
