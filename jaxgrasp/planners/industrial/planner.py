"""Post-processing and the ranked list of grasps (seed 003, section 3 (d)-(e), Table 6).

Each potential grasp is judged by its gripper class's RBF network; the judgement's score is
multiplied by the task's weight for that class (section 3 (d): for high-precision grasping
1.0 for two- and three-jaw grippers, 0.8 for expandable, 0.5 for magnetic and vacuum) and the
grasps are sorted: the first is the system's best solution, the others alternatives.

:func:`plan` is the jitted planner ``plan(params, inputs, *, config, key) -> PlanResult``
(K candidates with a valid mask, ``lax.top_k``); :func:`rank_grasps` is the un-jitted
convenience that goes from an :class:`ObjectDescription` to the list of
:class:`RankedGrasp` (gripper type, surfaces, judgement, score).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from jaxgrasp.geometry import grasp_frame, matrix_to_quat
from jaxgrasp.perception.validate import plan_status
from jaxgrasp.planners.industrial.features import (
    GraspArrays,
    ObjectContext,
    grasp_parameters,
    object_context,
    pack_grasps,
    padded_size,
)
from jaxgrasp.planners.industrial.poses import GraspPose, grasp_pose
from jaxgrasp.planners.industrial.rbf import (
    JUDGEMENTS,
    NUM_OUTPUTS,
    RBFParams,
    _quality,
    decode,
    rbf_forward,
)
from jaxgrasp.planners.industrial.rules import (
    GRIPPER_CLASSES,
    PotentialGrasp,
    RuleConfig,
    potential_grasps,
)
from jaxgrasp.planners.industrial.surfaces import ObjectDescription
from jaxgrasp.types import Grasps, PlanResult, Reason

__all__ = [
    "TASK_WEIGHTS",
    "PlannerConfig",
    "PlannerInputs",
    "PlannerParams",
    "RankedGrasp",
    "load_planner_config",
    "make_params",
    "plan",
    "rank_grasps",
]

# Section 3 (d): post-processing weights per task, in GRIPPER_CLASSES order
# (two_jaw, three_jaw, magnetic, vacuum, expandable). The paper gives only high precision;
# "none" is its case study ("no particular constraint concerning the accuracy").
TASK_WEIGHTS = {
    "none": (1.0, 1.0, 1.0, 1.0, 1.0),
    "high_precision": (1.0, 1.0, 0.5, 0.5, 0.8),
}


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Static configuration of :func:`plan`.

    Attributes:
      num_grasps: K, the number of ranked candidates returned.
      threshold: an output counts as active at or above this value (two adjacent active
        outputs give the intermediate judgement).
    """

    num_grasps: int = 32
    threshold: float = 0.5


class PlannerParams(NamedTuple):
    """Differentiable parameters: one network per gripper class and the task weights.

    Fields:
      networks: tuple of 5 :class:`RBFParams` in ``GRIPPER_CLASSES`` order.
      has_network: bool [5], classes with a trained network (others are never valid).
      task_weights: float32 [5], post-processing weight per class.
    """

    networks: tuple[RBFParams, ...]
    has_network: jax.Array
    task_weights: jax.Array


class PlannerInputs(NamedTuple):
    """One object's potential grasps (padded) and its task context."""

    grasps: GraspArrays
    context: ObjectContext


@dataclasses.dataclass(frozen=True)
class RankedGrasp:
    """One entry of the final list.

    Attributes:
      rank: 1 = best.
      gripper: gripper class.
      surfaces: the paper's notation ('1-1', '3-15', '2').
      judgement: one of the nine ``JUDGEMENTS``.
      score: network score (level / 8 + tie-break) before post-processing.
      weighted_score: after the task weight.
      parameters: the grasp parameters p1..p12.
      pose: the executable hand pose of the simulator's gripper for this class
        (:func:`~jaxgrasp.planners.industrial.poses.grasp_pose`), object frame.
    """

    rank: int
    gripper: str
    surfaces: str
    judgement: str
    score: float
    weighted_score: float
    parameters: tuple[float, ...]
    pose: GraspPose | None = None


def make_params(networks: dict[str, RBFParams], *, task: str = "none",
                num_inputs: int = 12) -> PlannerParams:
    """PlannerParams from a dict ``{gripper class: network}`` and a task name.

    Raises:
      ValueError: unknown task or gripper class.
    """
    if task not in TASK_WEIGHTS:
        raise ValueError(f"task: unknown task {task!r}; known: {sorted(TASK_WEIGHTS)}")
    unknown = sorted(set(networks) - set(GRIPPER_CLASSES))
    if unknown:
        raise ValueError(f"networks: unknown gripper classes {unknown}")
    empty = RBFParams(jnp.zeros((1, num_inputs)), jnp.zeros((1,)),
                      jnp.zeros((1, NUM_OUTPUTS)), jnp.zeros((NUM_OUTPUTS,)),
                      jnp.zeros((1,), bool))
    nets = tuple(networks.get(c, empty) for c in GRIPPER_CLASSES)
    has = jnp.asarray([c in networks for c in GRIPPER_CLASSES])
    return PlannerParams(nets, has, jnp.asarray(TASK_WEIGHTS[task], jnp.float32))


def _forward_all(networks, x, gripper):
    """Outputs [K, 5] of each grasp's own class network."""
    outs = jnp.stack([jax.vmap(rbf_forward, in_axes=(None, 0))(net, x) for net in networks])
    return jnp.take_along_axis(outs, gripper[None, :, None], axis=0)[0]


def plan(params: PlannerParams, inputs: PlannerInputs, *, config: PlannerConfig,
         key: jax.Array | None = None) -> PlanResult:
    """Judges, weights and ranks one object's potential grasps (pure, jittable).

    Args:
      params: networks and task weights.
      inputs: K0 padded potential grasps and the object context.
      config: static ``num_grasps`` (K) and output threshold.
      key: unused (the planner is deterministic); accepted for the common signature.
    Returns:
      :class:`PlanResult` with K grasps best first: position = the grasp centre point GCP,
      +x the closing axis q, +z the approach, width = u; ``score`` = weighted score.
      ``info`` holds ``index`` (row in ``inputs``), ``level`` (0..8), ``gripper``,
      ``raw_score`` and ``parameters`` [K, 12], and the stage counts ``num_candidates``
      (potential grasps), ``num_judged`` (a network for the class and a finite score) and
      ``num_valid``. Status and reason: BAD_INPUT with BAD_SURFACES when a potential grasp
      has non-finite geometry; NO_GRASP_FOUND with NO_CANDIDATES when there is no potential
      grasp, ALL_REJECTED when none could be judged.
    """
    del key
    g = inputs.grasps
    x = grasp_parameters(g, inputs.context)
    outputs = _forward_all(params.networks, x, g.gripper)
    level = jax.vmap(lambda o: decode(o, threshold=config.threshold))(outputs)
    raw = level.astype(jnp.float32) / 8.0 + 0.01 * jax.vmap(_quality)(outputs)
    weighted = raw * params.task_weights[g.gripper]
    valid = g.valid & params.has_network[g.gripper] & jnp.isfinite(weighted)
    k = min(config.num_grasps, g.valid.shape[0])
    top, idx = jax.lax.top_k(jnp.where(valid, weighted, -jnp.inf), k)
    centre = 0.5 * (g.contact_1 + g.contact_2)
    rot = grasp_frame(g.approach, g.closing)
    width = jnp.linalg.norm(g.contact_2 - g.contact_1, axis=-1)
    grasps = Grasps(position=centre[idx], quaternion=matrix_to_quat(rot)[idx],
                    width=width[idx], score=jnp.where(valid[idx], top, -jnp.inf),
                    valid=valid[idx]).sanitized()
    if k < config.num_grasps:  # fewer rows than K: pad with invalid grasps
        pad = Grasps.empty(config.num_grasps - k)
        grasps = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), grasps, pad)
        idx = jnp.concatenate([idx, jnp.zeros((config.num_grasps - k,), idx.dtype)])
    # a potential grasp whose geometry is not finite: the description has no usable surface
    geometry = (g.contact_1, g.contact_2, g.normal_1, g.normal_2, g.closing, g.approach)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(a), -1) for a in geometry]), 0)
    bad = jnp.any(g.valid & ~finite)
    grasps = grasps.replace(valid=grasps.valid & ~bad)
    count = lambda a: jnp.sum(a).astype(jnp.int32)
    info = {"index": idx, "level": level[idx], "gripper": g.gripper[idx], "raw_score": raw[idx],
            "parameters": x[idx],
            # stage counts: potential grasps (passed the rule filters), judged (a trained
            # network for their class and a finite weighted score), returned
            "num_candidates": count(g.valid),
            "num_judged": count(valid),
            "num_valid": count(grasps.valid)}
    status, reason = plan_status(bad, Reason.BAD_SURFACES, info["num_candidates"],
                                 jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


_plan_jit = jax.jit(plan, static_argnames=("config",))


def rank_grasps(obj: ObjectDescription, networks: dict[str, RBFParams], *, task: str = "none",
                rules: RuleConfig | None = None, grippers: tuple[str, ...] | None = None
                ) -> list[RankedGrasp]:
    """The final ranked list of an object's grasps (section 3 (e), Table 6).

    Args:
      obj: the object description (YAML or mesh extraction).
      networks: ``{gripper class: trained network}``; classes without one are left out.
      task: post-processing task (``TASK_WEIGHTS``).
      rules: thresholds of the potential-grasp rules.
      grippers: classes to consider (default: those with a network).
    Returns:
      Every potential grasp of the considered classes, best first, each with its
      executable hand pose (``RankedGrasp.pose``).
    """
    if not isinstance(obj, ObjectDescription):
        raise TypeError(f"obj must be an ObjectDescription, got {type(obj).__name__}")
    classes = tuple(networks) if grippers is None else tuple(grippers)
    rules = RuleConfig() if rules is None else rules
    candidates: list[PotentialGrasp] = potential_grasps(obj, config=rules, grippers=tuple(
        c for c in GRIPPER_CLASSES if c in classes))
    candidates = [c for c in candidates if c.gripper in networks]
    if not candidates:
        return []
    size = padded_size(len(candidates))
    params = make_params(networks, task=task)
    inputs = PlannerInputs(pack_grasps(candidates, num_grasps=size), object_context(obj))
    result = _plan_jit(params, inputs, config=PlannerConfig(num_grasps=size))
    valid = np.asarray(result.grasps.valid)
    idx = np.asarray(result.info["index"])
    level = np.asarray(result.info["level"])
    raw = np.asarray(result.info["raw_score"])
    weighted = np.asarray(result.grasps.score)
    x = np.asarray(result.info["parameters"])
    out = []
    for row in range(len(valid)):
        if not valid[row]:
            continue
        c = candidates[int(idx[row])]
        out.append(RankedGrasp(rank=len(out) + 1, gripper=c.gripper, surfaces=c.label,
                               judgement=JUDGEMENTS[int(level[row])], score=float(raw[row]),
                               weighted_score=float(weighted[row]),
                               parameters=tuple(float(v) for v in x[row]),
                               pose=grasp_pose(c, obj)))
    return out


def load_planner_config(path: str | Path) -> dict:
    """Reads ``configs/planners/industrial.yaml`` (rules, training and task weights).

    Returns:
      ``{"rules": RuleConfig, "training": {class: dict}, "task_weights": dict}``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"planner config: no such file {str(path)!r}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"planner config: {str(path)!r} must hold a mapping")
    known = {f.name for f in dataclasses.fields(RuleConfig)}
    rules = data.get("rules", {}) or {}
    unknown = sorted(set(rules) - known)
    if unknown:
        raise ValueError(f"planner config: {str(path)!r} rules has unknown keys {unknown}")
    return {"rules": RuleConfig(**rules), "training": data.get("training", {}) or {},
            "task_weights": data.get("task_weights", {}) or {}}
