"""Seed 004: grasp selection by shape-template heightmaps (Herzog et al. 2014).

Pipeline (paper section 2, Fig. 2):

1. Segment the table and the objects (:mod:`jaxgrasp.perception.segmentation`).
2. Candidate frames (2.2): the convex hull of each object's points (the fixed-size jitted
   hull of :mod:`.hull`, in ``prepare``, padded to ``max_facets`` with a mask); facets
   whose outward normal faces the viewpoint give a height axis at their centre;
   ``num_rotations`` (the paper's r) rotations about it.
3. Heightmaps (2.3, :func:`extract_heightmap`, jitted and vmapped over all frames): an
   n x n grid of side ``template_width`` in the plane Z through the facet centre, heights
   measured along the height axis (outwards positive, so object points are <= 0):

   - surface: the highest object point projecting into the tile;
   - occlusion: otherwise, if an object point p lies between the viewpoint v and the tile's
     line S (the sight line v->p, projected along the height axis onto Z, passes within
     ``occlusion_threshold`` of the tile centre, beyond p), the height where the sight line
     through p meets S; the highest such value;
   - void: otherwise; height = the lower height bound (the hand box clamps it later);
   - background: the table plane's intersection with S (and points of other objects); it
     overwrites a tile whose current height is lower. A table intersection above the upper
     height bound in front of a plane tilted towards the table is ignored, as in the
     authors' code (``HeightmapSampling::addTable`` skips ``z > max_z_value``; we keep it
     where the plane is tilted up, since there the whole column lies inside the table).

   Heights are clipped to ``height_range``.
4. Matching (2.5, 2.6): for library entry l, the hand's bounding box (``hand_box``, placed
   by the entry's hand pose) gives a lower envelope per tile; in both c and l every tile
   below it, and every void tile, becomes void at the envelope height ("tiles with exceeding
   values are set to type void"). Distances A (eqs. 1-4) or B (eq. 5) of the masked pair;
   beta and gamma over the failure pool; matching cost m (eq. 6). The |C| x |L| matrix and
   beta over all failures are batched computations (:func:`match_costs`).
5. Ranking: each candidate takes its cheapest feasible entry; the hand pose of that entry is
   moved into the candidate frame (world ``Grasps``); approaches from below the table and
   hand positions outside the workspace box are infeasible; with the gripper known
   (:func:`jaxgrasp.grippers.open_hand_corners`), a hand that would enter the table is moved
   back along its approach by up to ``max_retreat`` until every box of the open hand clears
   it, else infeasible (the paper's robots executed "the best [grasp] that was reachable");
   ``lax.top_k`` gives K.

Reconstructions (the extracted text lost or left open these; see also the module report):

- eq. (1) is used as a mean: ``s_sigma = (1/n^2) sum_i W_i |c_i - l_i|`` (the authors' code,
  ``TemplateDissimilarity::getScore`` of the first version, divides the weighted sum by the
  number of tiles); without it beta and gamma are O(100) and ``f_3``/``f_10`` of eq. (6) would
  be 1 for every failure, so feedback would have no effect.
- eq. (3): when no surface tile overlaps, ``o_sigma`` is capped at 1000 (the code's 0.001
  floor of the overlap ratio); when neither map has a surface tile, too.
- eq. (6): each factor ``1 - exp(-k x^2)`` is floored at 1e-4 (as in the code) so that m
  stays finite; an empty failure set gives the factor 1 (``beta = gamma = inf``).
- A candidate (or template) with no surface tile left inside the hand envelope gets
  sigma = inf (not in the paper: with distance A, s_sigma = 0 between two all-void maps
  would otherwise beat every real match despite the o_sigma cap).
- Heights in metres. The hand box and the envelope follow ``DismatchMeasure::computeMask``:
  outside the hand's footprint every tile is void (nothing there can touch the hand).
- A library hand pose is the world-from-grasp pose of the demonstrated grasp in the jaxgrasp
  grasp frame (+z approach, +x closing), stored relative to its template frame.
- Background: a table intersection above the upper height bound in front of a facet tilted
  towards the table is ignored (the authors' ``addTable``); without this such a facet saw
  only "background".
- Not in the paper: the table check and the retreat of step 5 (``table_clearance``,
  ``max_retreat``), and (in ``library.add_demonstration``) the demonstration's facet
  is the closest to the palm among those facing the hand.

Layout (one file per stage): :mod:`.config` (TemplateConfig, TemplateParams),
:mod:`.frames` (2.2), :mod:`.heightmap` (2.3, hand box and envelope), :mod:`.distances`
(2.5, 2.6: eqs. 1-6), :mod:`.library` (2.4, 2.6: the persistent library), :mod:`.plan`
(the host-side ``prepare`` and the pure one-scene ``plan``).

As a value (``jaxgrasp.planners.protocol``): ``make_templates(config)`` returns a
``Planner``; ``planner.prepare(batch, gripper=..., library=None)`` is the one host-side step
(the library is data: a TemplateLibrary, a path, or None for the packaged library of the
gripper's kind, carried in the inputs as arrays, so a new library of the same size bucket
or a new gripper of the same kind does not compile again); ``batched(planner)(params,
inputs, key)`` plans any batch.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from typing import Any

import jax

from jaxgrasp.config import config_dir, load_yaml, split_config
from jaxgrasp.data import DATA_DIR
from jaxgrasp.grippers import GripperSpec
from jaxgrasp.planners import check_num_grasps, protocol
from jaxgrasp.planners.templates.config import TemplateConfig, TemplateParams, default_params
from jaxgrasp.planners.templates.distances import (
    distance_a,
    distance_b,
    failure_gamma,
    match_costs,
    matching_cost,
    pair_distance,
)
from jaxgrasp.planners.templates.frames import (
    candidate_frames,
    facet_frames,
    frame_from_facet,
    rotation_frames,
)
from jaxgrasp.planners.templates.heightmap import (
    Heightmap,
    TileType,
    apply_envelope,
    extract_heightmap,
    extract_heightmap_jit,
    extract_heightmaps,
    hand_box,
    hand_envelope,
    tile_centres,
)
from jaxgrasp.planners.templates.library import TemplateLibrary
from jaxgrasp.planners.templates.plan import (
    GRIPPER_KINDS,
    LibraryArrays,
    TemplateInputs,
    default_library_path,
    library_arrays,
    library_hand_corners,
    plan,
    prepare,
    prepare_inputs,
)
from jaxgrasp.types import DepthBatch, PlanResult

__all__ = [
    "DEFAULT_LIBRARY_DIR",
    "GRIPPER_KINDS",
    "Heightmap",
    "LibraryArrays",
    "TemplateConfig",
    "TemplateInputs",
    "TemplateLibrary",
    "TemplateParams",
    "TileType",
    "apply_envelope",
    "candidate_frames",
    "default_config",
    "default_library_path",
    "default_params",
    "distance_a",
    "distance_b",
    "extract_heightmap",
    "extract_heightmap_jit",
    "extract_heightmaps",
    "facet_frames",
    "failure_gamma",
    "frame_from_facet",
    "hand_box",
    "hand_envelope",
    "library_arrays",
    "library_hand_corners",
    "make_templates",
    "match_costs",
    "matching_cost",
    "pair_distance",
    "plan",
    "plan_from_depth",
    "prepare",
    "prepare_inputs",
    "rotation_frames",
    "tile_centres",
]

DEFAULT_LIBRARY_DIR = DATA_DIR / "templates"  # the packaged libraries (jaxgrasp/data)
_CONFIG_FIELDS = tuple(f.name for f in dataclasses.fields(TemplateConfig))
_PARAMS_FIELDS = tuple(f.name for f in dataclasses.fields(TemplateParams))


def default_config(num_grasps: int = 16) -> TemplateConfig:
    """The paper's config (configs/planners/templates.yaml, read once) with K grasps."""
    data = load_yaml(config_dir() / "planners" / "templates.yaml", what="config",
                     keys=("planner", "config", "params", "library"))
    cfg, _ = split_config({"config": data.get("config")}, config_fields=_CONFIG_FIELDS,
                          params_fields=_PARAMS_FIELDS, where="configs/planners/templates.yaml")
    for name in ("workspace_min", "workspace_max", "height_range"):
        if isinstance(cfg.get(name), list):
            cfg[name] = tuple(cfg[name])
    return TemplateConfig(**{**cfg, "num_grasps": check_num_grasps(num_grasps)})


@functools.cache
def make_templates(config: TemplateConfig) -> protocol.Planner:
    """The template planner as a :class:`~jaxgrasp.planners.protocol.Planner` (cached).

    ``init_params()`` gives the paper's weights for ``config.distance``;
    ``prepare(data, *, gripper, library=None, key=None)`` is :func:`prepare` (host side;
    the library is data, carried in the inputs); ``plan(params, inputs, key)`` is
    :func:`plan` for one scene.
    """
    if not isinstance(config, TemplateConfig):
        raise TypeError(f"config must be a TemplateConfig, got {type(config).__name__}")
    params = default_params(config.distance)

    def prepare_bound(data, *, gripper, library=None, key=None):
        return prepare(data, gripper=gripper, config=config, library=library, key=key)

    prepare_bound.__doc__ = prepare.__doc__
    return protocol.Planner(
        name="templates", init_params=lambda: params, prepare=prepare_bound,
        plan=functools.partial(plan, config=config), config=config)


protocol.register(protocol.PlannerEntry(
    name="templates", make=make_templates, default_config=default_config,
    input_kind=protocol.InputKind.DEPTH, gripper_kinds=GRIPPER_KINDS,
    paper="Herzog et al. 2014, Template-based learning of grasp selection (seed 004)"))


def plan_from_depth(
    batch: DepthBatch,
    *,
    gripper: GripperSpec,
    key: jax.Array,
    num_grasps: int = 16,
    library: TemplateLibrary | str | os.PathLike | None = None,
    distance: str | None = None,
    params: TemplateParams | None = None,
    config: TemplateConfig | None = None,
    **options: Any,
) -> PlanResult:
    """Plans template grasps on one depth image (the convenience entry point).

    A thin wrapper of the protocol path: ``make_templates(config)``, ``prepare`` and
    ``batched(planner)``.

    Args:
      batch: a DepthBatch with batch shape ``()`` (one image).
      gripper: the gripper; its ``template_width`` sets the heightmap size.
      key: PRNG key.
      num_grasps: K.
      library: a TemplateLibrary, a path to one, or None for the packaged library of the
        gripper (:func:`default_library_path`).
      distance: "A" or "B" (default: the config's, "B").
      params: weights (default: the paper's for the distance).
      config: a TemplateConfig; other ``options`` override its fields.
    Returns:
      PlanResult with ``[K]`` grasps (see :func:`plan`): in the world frame with a camera
      pose (``batch.camera.pose_known``), else in the camera frame, planned in a frame built
      on the support plane found in the depth (:mod:`jaxgrasp.perception.frames`; status
      BAD_INPUT with reason NO_SUPPORT_PLANE where none is found); BAD_INPUT with
      ``Reason.EMPTY_DEPTH`` for a depth map without any reading.
    Raises:
      ValueError: bad options, an empty library, or a library built for another heightmap
        size; the shared depth rule of :mod:`jaxgrasp.perception.validate` (inf, negative,
        not-metres depth, bad camera); ``num_grasps`` outside [1, ``MAX_NUM_GRASPS``].
    """
    if not isinstance(batch, DepthBatch):
        raise TypeError(f"batch must be a DepthBatch, got {type(batch).__name__}")
    if batch.batch_shape != ():
        raise ValueError(f"batch: expected one depth image (batch shape ()), got "
                         f"{batch.batch_shape}")
    if not isinstance(gripper, GripperSpec):
        raise TypeError(f"gripper must be a GripperSpec, got {type(gripper).__name__}")
    num_grasps = check_num_grasps(num_grasps)
    unknown = sorted(set(options) - set(_CONFIG_FIELDS))
    if unknown:
        raise ValueError(f"options: unknown template planner options {unknown}")
    if distance is not None:
        options["distance"] = distance
    config = dataclasses.replace(config or TemplateConfig(), num_grasps=num_grasps, **options)
    planner = make_templates(config)
    k_prep, k_plan = jax.random.split(key)
    inputs = planner.prepare(batch, gripper=gripper, library=library, key=k_prep)
    return protocol.batched(planner)(params or planner.init_params(), inputs, k_plan)
