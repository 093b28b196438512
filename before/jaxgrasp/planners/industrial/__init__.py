"""Seed 003 (Dini & Failli 2000): industrial multi-gripper grasps rated by RBF networks.

surfaces (YAML or mesh) -> rules (potential grasps per gripper class) -> features (p1..p12)
-> rbf (one network per class, five linguistic outputs) -> planner (task weights, ranked list)
-> poses (an executable hand pose per ranked grasp).

The planner is a :class:`~jaxgrasp.planners.protocol.Planner` value, registered as
``"industrial"`` (input: :attr:`~jaxgrasp.planners.protocol.InputKind.SURFACES`, an
:class:`ObjectDescription`; grippers: two-jaw, three-finger, magnetic, vacuum, expandable):

- :func:`make_industrial` ``(config) -> Planner``, cached on the :class:`IndustrialConfig`;
- ``prepare(part, *, gripper)`` (:func:`prepare_part`): the one host-side step: the rule
  filters of section 4, the executable hand pose of each potential grasp, arrays padded to a
  power-of-two bucket (:func:`candidate_bucket`);
- ``plan(params, inputs, key)``: pure, one part: p1..p12, each class's RBF network, the task
  weights, ``lax.top_k``; the networks and the class weights are the params pytree
  (:class:`PlannerParams`);
- :func:`plan_part` plans a registered surfaces planner by name, the analogue of
  :func:`~jaxgrasp.planners.protocol.plan_from_depth`.

:func:`rank_grasps` stays as the convenience that returns the paper's ranked list.
"""

from typing import Any

import jax

from jaxgrasp.grippers import GripperKind
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial.config import (
    TASK_WEIGHTS,
    IndustrialConfig,
    PlannerParams,
    industrial_default_config,
    load_planner_config,
    make_params,
    packaged_networks,
    packaged_params,
)
from jaxgrasp.planners.industrial.features import (
    INPUT_MASK,
    NUM_PARAMETERS,
    PARAMETER_NAMES,
    GraspArrays,
    ObjectContext,
    grasp_parameters,
    object_context,
    pack_grasps,
    parameters_of,
)
from jaxgrasp.planners.industrial.planner import (
    RankedGrasp,
    make_industrial,
    plan,
    rank_grasps,
)
from jaxgrasp.planners.industrial.poses import (
    SIM_GRIPPERS,
    GraspPose,
    grasp_pose,
    object_points,
    sim_gripper_name,
)
from jaxgrasp.planners.industrial.prepare import (
    CLASS_KINDS,
    PartInputs,
    candidate_bucket,
    candidates_and_poses,
    part_inputs,
    prepare_part,
    resolve_hands,
)
from jaxgrasp.planners.industrial.rbf import (
    JUDGEMENTS,
    LABELS,
    RBFParams,
    TrainConfig,
    TrainReport,
    decode,
    grow_network,
    judgement_level,
    label_targets,
    load_network,
    predict,
    rbf_forward,
    refine_network,
    save_network,
    train_network,
)
from jaxgrasp.planners.industrial.rules import (
    COMBINATIONS,
    GRIPPER_CLASSES,
    PotentialGrasp,
    RuleConfig,
    potential_grasps,
    two_jaw_pair,
)
from jaxgrasp.planners.industrial.surfaces import (
    ObjectDescription,
    Regularity,
    Surface,
    load_object_yaml,
    match_surfaces,
    object_from_dict,
    surfaces_from_mesh,
)

__all__ = [
    "CLASS_KINDS",
    "COMBINATIONS",
    "GRIPPER_CLASSES",
    "INPUT_MASK",
    "JUDGEMENTS",
    "LABELS",
    "NUM_PARAMETERS",
    "PARAMETER_NAMES",
    "TASK_WEIGHTS",
    "GraspArrays",
    "ObjectContext",
    "ObjectDescription",
    "IndustrialConfig",
    "PartInputs",
    "PlannerParams",
    "PotentialGrasp",
    "RBFParams",
    "SIM_GRIPPERS",
    "GraspPose",
    "RankedGrasp",
    "Regularity",
    "RuleConfig",
    "Surface",
    "TrainConfig",
    "TrainReport",
    "candidate_bucket",
    "candidates_and_poses",
    "decode",
    "grasp_parameters",
    "grasp_pose",
    "grow_network",
    "judgement_level",
    "label_targets",
    "industrial_default_config",
    "load_network",
    "load_object_yaml",
    "load_planner_config",
    "make_industrial",
    "make_params",
    "match_surfaces",
    "object_context",
    "object_from_dict",
    "object_points",
    "pack_grasps",
    "packaged_networks",
    "packaged_params",
    "part_inputs",
    "parameters_of",
    "plan",
    "plan_part",
    "potential_grasps",
    "predict",
    "prepare_part",
    "rank_grasps",
    "rbf_forward",
    "refine_network",
    "resolve_hands",
    "save_network",
    "sim_gripper_name",
    "surfaces_from_mesh",
    "train_network",
    "two_jaw_pair",
]

protocol.register(protocol.PlannerEntry(
    name="industrial", make=make_industrial, default_config=industrial_default_config,
    input_kind=protocol.InputKind.SURFACES,
    gripper_kinds=tuple(k.value for k in (GripperKind.PARALLEL_JAW, GripperKind.THREE_FINGER,
                                          GripperKind.MAGNETIC, GripperKind.VACUUM,
                                          GripperKind.EXPANDABLE)),
    paper="seed 003 (Dini & Failli 2000): rule-filtered multi-gripper grasps judged by RBF "
          "networks"))


def plan_part(name: str, part: Any, *, gripper: Any, key: jax.Array, num_grasps: int = 16):
    """Plans with the registered surfaces planner ``name``: make, prepare (host), batched plan.

    The analogue of :func:`~jaxgrasp.planners.protocol.plan_from_depth` for
    :attr:`~jaxgrasp.planners.protocol.InputKind.SURFACES` planners: ``part`` is an
    :class:`ObjectDescription` (or a sequence of them), ``gripper`` as the planner's
    ``prepare`` takes it (industrial: None for the simulator's hand of every class).

    Raises:
      ValueError: ``name`` is not a registered surfaces planner.
    """
    entry = protocol.get_planner(name)
    if entry.input_kind != protocol.InputKind.SURFACES:
        raise ValueError(f"name: planner {name!r} takes {entry.input_kind.value}, not surfaces")
    planner = entry.make(entry.default_config(num_grasps))
    inputs = planner.prepare(part, gripper=gripper)
    return protocol.batched(planner)(planner.init_params(), inputs, key)
