"""Config (static) and params (differentiable) of seed 003's industrial planner, and its YAML.

The paper's defaults are the dataclass defaults and ``configs/planners/industrial.yaml``
(the tests check that the two agree): the rule thresholds of section 4
(:class:`~jaxgrasp.planners.industrial.rules.RuleConfig`), the training settings of Table 5
(:class:`~jaxgrasp.planners.industrial.rbf.TrainConfig`) and the post-processing weights of
section 3 (d) (:data:`TASK_WEIGHTS`). :func:`industrial_default_config` and
:func:`load_planner_config` read the YAML once per process (:func:`jaxgrasp.config.load_yaml`
caches it).

The params pytree (:class:`PlannerParams`) holds the differentiable leaves: each class's RBF
network (centres, spreads, output weights and bias) and the task's class weights (1.0 jaws,
0.8 expandable, 0.5 magnetic and vacuum for high precision). :func:`packaged_params` gives the
networks shipped in ``jaxgrasp/data/industrial`` (two-jaw, magnetic, vacuum; built by
``python -m jaxgrasp.data.build``); a class without a network is never valid.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxgrasp.config import Bound, config_dir, load_yaml, validate
from jaxgrasp.data import networks_dir
from jaxgrasp.planners import check_num_grasps
from jaxgrasp.planners.industrial.rbf import NUM_OUTPUTS, RBFParams, load_network
from jaxgrasp.planners.industrial.rules import GRIPPER_CLASSES, RuleConfig

__all__ = [
    "TASK_WEIGHTS",
    "IndustrialConfig",
    "PlannerParams",
    "industrial_default_config",
    "load_planner_config",
    "make_params",
    "packaged_networks",
    "packaged_params",
]

# Section 3 (d): post-processing weights per task, in GRIPPER_CLASSES order
# (two_jaw, three_jaw, magnetic, vacuum, expandable). The paper gives only high precision;
# "none" is its case study ("no particular constraint concerning the accuracy").
TASK_WEIGHTS = {
    "none": (1.0, 1.0, 1.0, 1.0, 1.0),
    "high_precision": (1.0, 1.0, 0.5, 0.5, 0.8),
}


@dataclasses.dataclass(frozen=True)
class IndustrialConfig:
    """Static settings of the industrial planner (hashable: the factory is cached on it).

    Attributes:
      num_grasps: K, the ranked candidates returned (best first; fewer potential grasps
        than K are padded with invalid rows).
      threshold: an RBF output counts as active at or above this value (two adjacent active
        outputs give the intermediate judgement).
      task: post-processing task (:data:`TASK_WEIGHTS`), the weights ``init_params`` gives.
      rules: the rule thresholds of section 4, applied in ``prepare``.
    """

    num_grasps: int = 32
    threshold: float = 0.5
    task: str = "none"
    rules: RuleConfig = RuleConfig()

    def __post_init__(self):
        check_num_grasps(self.num_grasps)
        validate(self, threshold=Bound(low=0, high=1, open_low=True),
                 task=Bound(choices=tuple(TASK_WEIGHTS)))
        if not isinstance(self.rules, RuleConfig):
            raise ValueError(f"IndustrialConfig.rules must be a RuleConfig, got "
                             f"{type(self.rules).__name__}")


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


@functools.cache
def packaged_networks() -> dict[str, RBFParams]:
    """``{gripper class: network}`` shipped in ``jaxgrasp/data/industrial`` (read once).

    Raises:
      FileNotFoundError: the package holds no network (run ``python -m jaxgrasp.data.build``).
    """
    folder = networks_dir()
    paths = sorted(Path(folder).glob("*.npz")) if Path(folder).is_dir() else []
    if not paths:
        raise FileNotFoundError(f"networks: no packaged networks in {str(folder)!r}; run "
                                "`python -m jaxgrasp.data.build`")
    nets = {}
    for path in paths:
        params, gripper, _ = load_network(path)
        nets[gripper] = params
    return nets


def packaged_params(*, task: str = "none") -> PlannerParams:
    """The packaged networks and ``task``'s class weights as a :class:`PlannerParams`."""
    return make_params(packaged_networks(), task=task)


_YAML = "planners/industrial.yaml"


def load_planner_config(path: str | Path) -> dict:
    """Reads ``configs/planners/industrial.yaml`` (rules, training and task weights).

    Args:
      path: the file (the repository's is ``config_dir() / "planners/industrial.yaml"``).
    Returns:
      ``{"rules": RuleConfig, "training": {class: dict}, "task_weights": dict}``.
    """
    path = Path(path)
    data = load_yaml(path, what="planner config", keys=("rules", "training", "task_weights"))
    known = {f.name for f in dataclasses.fields(RuleConfig)}
    rules = data.get("rules", {}) or {}
    unknown = sorted(set(rules) - known)
    if unknown:
        raise ValueError(f"planner config: {str(path)!r} rules has unknown keys {unknown}")
    return {"rules": RuleConfig(**rules), "training": data.get("training", {}) or {},
            "task_weights": data.get("task_weights", {}) or {}}


def industrial_default_config(num_grasps: int) -> IndustrialConfig:
    """The paper's config (industrial.yaml's rules) returning ``num_grasps`` grasps."""
    num_grasps = check_num_grasps(num_grasps)
    rules = load_planner_config(config_dir() / _YAML)["rules"]
    return IndustrialConfig(num_grasps=num_grasps, rules=rules)
