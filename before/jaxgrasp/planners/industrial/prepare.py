"""The industrial planner's one host-side step: surfaces -> padded arrays (``prepare``).

:func:`prepare_part` is the planner's ``prepare``. For each part (an
:class:`~jaxgrasp.planners.industrial.surfaces.ObjectDescription`, from the YAML or extracted
from a mesh) it runs, on the host, once:

1. validation (a ``ValueError`` / ``TypeError`` naming the argument);
2. the rule filters of section 4 (:func:`~jaxgrasp.planners.industrial.rules.potential_grasps`):
   a combinatorial search over the part's surfaces, thresholds from the static
   :class:`~jaxgrasp.planners.industrial.rules.RuleConfig`;
3. the executable hand pose of every potential grasp
   (:func:`~jaxgrasp.planners.industrial.poses.grasp_pose`), with the hand given for its class;
4. packing into arrays padded to a bucket (:func:`candidate_bucket`: the next power of two
   >= the count, at least 8), so that parts with 9..16 potential grasps share one compile.

Grippers: ``gripper=None`` plans every class with the simulator's hand for it
(:data:`~jaxgrasp.planners.industrial.poses.SIM_GRIPPERS`); a
:class:`~jaxgrasp.grippers.GripperSpec` (or a sequence of them) plans only the classes those
hands can perform (:data:`CLASS_KINDS`), their poses computed with the given hand. The hand
enters the inputs as arrays (pose, width, executable), so a new hand of the same kind never
recompiles.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrasp.geometry import matrix_to_quat
from jaxgrasp.grippers import GripperKind, GripperSpec, load_gripper
from jaxgrasp.planners.industrial.config import IndustrialConfig
from jaxgrasp.planners.industrial.features import (
    GraspArrays,
    ObjectContext,
    object_context,
    pack_grasps,
    padded_size,
)
from jaxgrasp.planners.industrial.poses import SIM_GRIPPERS, GraspPose, grasp_pose
from jaxgrasp.planners.industrial.rules import (
    GRIPPER_CLASSES,
    PotentialGrasp,
    RuleConfig,
    potential_grasps,
)
from jaxgrasp.planners.industrial.surfaces import ObjectDescription
from jaxgrasp.types import pytree_dataclass

__all__ = [
    "CLASS_KINDS",
    "PartInputs",
    "candidate_bucket",
    "candidates_and_poses",
    "part_inputs",
    "prepare_part",
    "resolve_hands",
]

CLASS_KINDS = {
    "two_jaw": GripperKind.PARALLEL_JAW,
    "two_jaw_internal": GripperKind.EXPANDABLE,
    "three_jaw": GripperKind.THREE_FINGER,
    "magnetic": GripperKind.MAGNETIC,
    "vacuum": GripperKind.VACUUM,
    "expandable": GripperKind.EXPANDABLE,
}
"""The hand kind that performs each class (internal two-jaw grasps: the expandable gripper)."""


@pytree_dataclass
class PartInputs:
    """Prepared parts: every leaf has the leading axes ``batch_shape``; K0 the bucket.

    Attributes:
      grasps: the potential grasps ``[*b, K0]`` (:class:`~jaxgrasp.planners.industrial.
        features.GraspArrays`; padding rows have ``valid = False``).
      context: gravity and assembly axes ``[*b, 3]``.
      pose_position: ``[*b, K0, 3]`` the executable hand pose's origin (part frame, m).
      pose_quaternion: ``[*b, K0, 4]`` its orientation (wxyz; +z approach, +x closing).
      pose_width: ``[*b, K0]`` opening at contact (m; 0 for surface grippers).
      executable: ``[*b, K0]`` whether the hand can perform the pose
        (:func:`~jaxgrasp.planners.industrial.poses.grasp_pose`).
    """

    grasps: GraspArrays
    context: ObjectContext
    pose_position: Any
    pose_quaternion: Any
    pose_width: Any
    executable: Any

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(jnp.shape(self.executable)[:-1])


def candidate_bucket(count: int) -> int:
    """The padded number of potential-grasp rows for ``count`` of them: the next power of
    two >= count, at least 8 (a documented bucket: few shapes, few compiles)."""
    return padded_size(int(count))


@functools.cache
def _default_hand(name: str) -> GripperSpec:
    return load_gripper(name)


def resolve_hands(gripper: Any) -> dict[str, GripperSpec]:
    """``{class or "two_jaw_internal": hand}`` for ``prepare``'s ``gripper`` argument.

    ``None``: every class with its simulator hand (:data:`SIM_GRIPPERS`); a GripperSpec or a
    sequence of them: only the classes a given hand's kind performs (:data:`CLASS_KINDS`),
    the first hand of that kind for each.

    Raises:
      ValueError: ``gripper`` is not None, a GripperSpec or a non-empty sequence of them.
    """
    if gripper is None:
        return {cls: _default_hand(name) for cls, name in SIM_GRIPPERS.items()}
    specs = [gripper] if isinstance(gripper, GripperSpec) else gripper
    if (not isinstance(specs, Sequence) or not specs
            or not all(isinstance(s, GripperSpec) for s in specs)):
        raise ValueError(f"gripper must be None, a GripperSpec or a non-empty sequence of "
                         f"GripperSpec, got {type(gripper).__name__}")
    hands = {}
    for cls, kind in CLASS_KINDS.items():
        match = [s for s in specs if s.kind == kind]
        if match:
            hands[cls] = match[0]
    return hands


def _hand_for(grasp: PotentialGrasp, hands: dict[str, GripperSpec]) -> GripperSpec | None:
    internal = grasp.gripper == "two_jaw" and not grasp.external
    return hands.get("two_jaw_internal" if internal else grasp.gripper)


def candidates_and_poses(part: ObjectDescription, *, rules: RuleConfig,
                         hands: dict[str, GripperSpec]
                         ) -> tuple[list[PotentialGrasp], list[GraspPose]]:
    """The potential grasps that a given hand can perform, and their executable poses."""
    classes = tuple(c for c in GRIPPER_CLASSES
                    if c in hands or (c == "two_jaw" and "two_jaw_internal" in hands))
    found = potential_grasps(part, config=rules, grippers=classes)
    kept = [(g, h) for g in found if (h := _hand_for(g, hands)) is not None]
    return [g for g, _ in kept], [grasp_pose(g, part, gripper=h) for g, h in kept]


def part_inputs(part: ObjectDescription, grasps: list[PotentialGrasp],
                poses: list[GraspPose], *, size: int) -> PartInputs:
    """One part's :class:`PartInputs` (no batch axes) from its grasps and their poses."""
    position = np.zeros((size, 3), np.float32)
    rotation = np.tile(np.eye(3, dtype=np.float32), (size, 1, 1))
    width = np.zeros((size,), np.float32)
    executable = np.zeros((size,), bool)
    for i, p in enumerate(poses):
        position[i] = p.position
        rotation[i] = p.rotation
        width[i] = p.width
        executable[i] = p.executable
    quaternion = np.asarray(matrix_to_quat(rotation), np.float32)
    return PartInputs(grasps=pack_grasps(grasps, num_grasps=size),
                      context=object_context(part), pose_position=jnp.asarray(position),
                      pose_quaternion=jnp.asarray(quaternion), pose_width=jnp.asarray(width),
                      executable=jnp.asarray(executable))


def prepare_part(part: Any, *, gripper: Any = None, config: IndustrialConfig) -> PartInputs:
    """HOST SIDE, the planner's one un-jitted step: parts -> :class:`PartInputs`.

    See the module docstring (validation, rule filters, poses, the bucket).

    Args:
      part: an ObjectDescription (batch shape ``()``) or a sequence of them (``(n,)``, all
        padded to the bucket of the largest).
      gripper: None (every class, the simulator's hands), a GripperSpec or a sequence of them
        (only the classes those hands perform).
      config: the static config (its rule thresholds).
    Raises:
      ValueError: ``part`` or ``gripper`` is not of the types above.
    """
    single = isinstance(part, ObjectDescription)
    parts = [part] if single else part
    if (not isinstance(parts, Sequence) or isinstance(parts, str) or not parts
            or not all(isinstance(p, ObjectDescription) for p in parts)):
        raise ValueError(f"part must be an ObjectDescription or a non-empty sequence of them, "
                         f"got {type(part).__name__}")
    hands = resolve_hands(gripper)
    found = [candidates_and_poses(p, rules=config.rules, hands=hands) for p in parts]
    size = candidate_bucket(max(len(g) for g, _ in found))
    each = [part_inputs(p, g, q, size=size) for p, (g, q) in zip(parts, found, strict=True)]
    if single:
        return each[0]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *each)
