"""Post-processing and the ranked list of grasps (seed 003, section 3 (d)-(e), Table 6).

Each potential grasp is judged by its gripper class's RBF network; the judgement's score is
multiplied by the task's weight for that class (section 3 (d): for high-precision grasping
1.0 for two- and three-jaw grippers, 0.8 for expandable, 0.5 for magnetic and vacuum) and the
grasps are sorted: the first is the system's best solution, the others alternatives.

:func:`make_industrial` is the planner as a :class:`~jaxgrasp.planners.protocol.Planner`:
``prepare`` (:func:`~jaxgrasp.planners.industrial.prepare.prepare_part`, host side: rules,
poses, the bucket), ``plan`` (:func:`plan`: pure, one part, K candidates with a valid mask,
``lax.top_k``) and ``init_params`` (the packaged networks, the task's class weights).
:func:`rank_grasps` is the convenience that goes from an :class:`ObjectDescription` to the
list of :class:`RankedGrasp` (gripper type, surfaces, judgement, score, pose) through that
same planner.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.perception.validate import plan_status
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial.config import (
    TASK_WEIGHTS,
    IndustrialConfig,
    PlannerParams,
    make_params,
    packaged_params,
)
from jaxgrasp.planners.industrial.features import grasp_parameters
from jaxgrasp.planners.industrial.poses import GraspPose
from jaxgrasp.planners.industrial.prepare import (
    PartInputs,
    candidate_bucket,
    candidates_and_poses,
    part_inputs,
    prepare_part,
    resolve_hands,
)
from jaxgrasp.planners.industrial.rbf import JUDGEMENTS, RBFParams, _quality, decode, rbf_forward
from jaxgrasp.planners.industrial.rules import RuleConfig
from jaxgrasp.planners.industrial.surfaces import ObjectDescription
from jaxgrasp.types import Grasps, PlanResult, Reason

__all__ = [
    "RankedGrasp",
    "make_industrial",
    "plan",
    "rank_grasps",
]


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


def _forward_all(networks, x, gripper):
    """Outputs [K, 5] of each grasp's own class network."""
    outs = jnp.stack([jax.vmap(rbf_forward, in_axes=(None, 0))(net, x) for net in networks])
    return jnp.take_along_axis(outs, gripper[None, :, None], axis=0)[0]


def plan(params: PlannerParams, inputs: PartInputs, key: jax.Array, *,
         config: IndustrialConfig) -> PlanResult:
    """Judges, weights and ranks ONE part's potential grasps (pure, no batch axes).

    Args:
      params: networks and task weights (the differentiable leaves).
      inputs: one part's K0 padded potential grasps, their poses and the part's context.
      key: unused (the planner is deterministic); accepted for the common signature.
      config: static ``num_grasps`` (K) and output threshold.
    Returns:
      :class:`PlanResult` with K grasps best first by weighted score: the executable hand
      pose (part frame; +z the approach, +x the closing axis q), width the opening,
      ``score`` the weighted score, ``valid`` judged and executable. ``info`` holds
      ``index`` (row in ``inputs``), ``level`` (0..8), ``gripper``, ``raw_score``,
      ``parameters`` [K, 12], ``judged`` and ``executable`` [K], ``centre`` [K, 3] (the grasp
      centre point GCP), and the stage counts ``num_candidates`` (potential grasps),
      ``num_judged`` (a network for the class and a finite score) and ``num_valid``. Status
      and reason: BAD_INPUT with BAD_SURFACES when a potential grasp has non-finite
      geometry; NO_GRASP_FOUND with NO_CANDIDATES when there is no potential grasp,
      ALL_REJECTED when none could be judged and performed.
    """
    del key
    g = inputs.grasps
    x = grasp_parameters(g, inputs.context)
    outputs = _forward_all(params.networks, x, g.gripper)
    level = jax.vmap(lambda o: decode(o, threshold=config.threshold))(outputs)
    raw = level.astype(jnp.float32) / 8.0 + 0.01 * jax.vmap(_quality)(outputs)
    weighted = raw * params.task_weights[g.gripper]
    judged = g.valid & params.has_network[g.gripper] & jnp.isfinite(weighted)
    rows = g.valid.shape[0]
    k = min(config.num_grasps, rows)
    top, idx = jax.lax.top_k(jnp.where(judged, weighted, -jnp.inf), k)
    if k < config.num_grasps:  # fewer rows than K: pad with invalid rows (index 0, masked)
        pad = config.num_grasps - k
        top = jnp.concatenate([top, jnp.full((pad,), -jnp.inf, top.dtype)])
        idx = jnp.concatenate([idx, jnp.zeros((pad,), idx.dtype)])
    real = jnp.arange(config.num_grasps) < k
    judged_k = judged[idx] & real
    executable_k = inputs.executable[idx] & real
    # a potential grasp whose geometry is not finite: the description has no usable surface
    geometry = (g.contact_1, g.contact_2, g.normal_1, g.normal_2, g.closing, g.approach)
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(a), -1) for a in geometry]), 0)
    bad = jnp.any(g.valid & ~finite)
    valid = judged_k & executable_k & ~bad
    grasps = Grasps(position=inputs.pose_position[idx], quaternion=inputs.pose_quaternion[idx],
                    width=inputs.pose_width[idx], score=jnp.where(judged_k, top, -jnp.inf),
                    valid=valid).sanitized()
    count = lambda a: jnp.sum(a).astype(jnp.int32)
    info = {"index": idx, "level": level[idx], "gripper": g.gripper[idx], "raw_score": raw[idx],
            "parameters": x[idx], "judged": judged_k & ~bad, "executable": executable_k,
            "centre": 0.5 * (g.contact_1 + g.contact_2)[idx],
            # stage counts: potential grasps (passed the rule filters), judged (a trained
            # network for their class and a finite weighted score), returned
            "num_candidates": count(g.valid),
            "num_judged": count(judged),
            "num_valid": count(grasps.valid)}
    status, reason = plan_status(bad, Reason.BAD_SURFACES, info["num_candidates"],
                                 jnp.any(grasps.valid))
    return PlanResult(grasps=grasps, status=status, info=info, reason=reason)


@functools.cache
def make_industrial(config: IndustrialConfig) -> protocol.Planner:
    """Seed 003's industrial planner as a :class:`~jaxgrasp.planners.protocol.Planner`.

    ``prepare(part, *, gripper)`` is :func:`~jaxgrasp.planners.industrial.prepare.prepare_part`
    (host side), ``plan`` :func:`plan`, ``init_params`` the packaged networks with the class
    weights of ``config.task``. Cached on the config: the same config gives the same value
    (and one compile per input shape in ``batched``).
    """
    if not isinstance(config, IndustrialConfig):
        raise TypeError(f"config must be an IndustrialConfig, got {type(config).__name__}")
    return protocol.Planner(
        name="industrial", init_params=functools.partial(packaged_params, task=config.task),
        prepare=functools.partial(prepare_part, config=config),
        plan=functools.partial(plan, config=config), config=config)


def rank_grasps(obj: ObjectDescription, networks: dict[str, RBFParams], *, task: str = "none",
                rules: RuleConfig | None = None, grippers: tuple[str, ...] | None = None,
                gripper=None) -> list[RankedGrasp]:
    """The final ranked list of an object's grasps (section 3 (e), Table 6).

    Goes through the planner protocol: the host-side rules and poses of ``prepare``, then
    ``batched(make_industrial(config))`` with ``networks`` as the params.

    Args:
      obj: the object description (YAML or mesh extraction).
      networks: ``{gripper class: trained network}``; classes without one are left out.
      task: post-processing task (``TASK_WEIGHTS``).
      rules: thresholds of the potential-grasp rules.
      grippers: classes to consider (default: those with a network).
      gripper: the hands (``prepare``'s ``gripper``: None for the simulator's hand of each
        class).
    Returns:
      Every potential grasp of the considered classes that has a network, best first, each
      with its executable hand pose (``RankedGrasp.pose``).
    """
    if not isinstance(obj, ObjectDescription):
        raise TypeError(f"obj must be an ObjectDescription, got {type(obj).__name__}")
    if task not in TASK_WEIGHTS:
        raise ValueError(f"task: unknown task {task!r}; known: {sorted(TASK_WEIGHTS)}")
    classes = set(networks) if grippers is None else set(grippers)
    rules = RuleConfig() if rules is None else rules
    hands = {c: h for c, h in resolve_hands(gripper).items()
             if (c if c != "two_jaw_internal" else "two_jaw") in classes & set(networks)}
    candidates, poses = candidates_and_poses(obj, rules=rules, hands=hands)
    if not candidates:
        return []
    size = candidate_bucket(len(candidates))
    planner = make_industrial(IndustrialConfig(num_grasps=size, task=task, rules=rules))
    inputs = part_inputs(obj, candidates, poses, size=size)
    result = protocol.batched(planner)(make_params(networks, task=task), inputs,
                                       jax.random.key(0))
    judged = np.asarray(result.info["judged"])
    idx = np.asarray(result.info["index"])
    level = np.asarray(result.info["level"])
    raw = np.asarray(result.info["raw_score"])
    weighted = np.asarray(result.grasps.score)
    x = np.asarray(result.info["parameters"])
    out = []
    for row in np.flatnonzero(judged):
        i = int(idx[row])
        c = candidates[i]
        out.append(RankedGrasp(rank=len(out) + 1, gripper=c.gripper, surfaces=c.label,
                               judgement=JUDGEMENTS[int(level[row])], score=float(raw[row]),
                               weighted_score=float(weighted[row]),
                               parameters=tuple(float(v) for v in x[row]), pose=poses[i]))
    return out
