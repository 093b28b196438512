"""Executable 6-DoF gripper poses for seed 003's potential grasps.

The paper (Dini & Failli 2000) stops at the ranked list of surfaces and gripper classes; a
robot needs a hand pose. Each class maps to one of the simulator's grippers
(``SIM_GRIPPERS``) and its pose follows the jaxgrasp grasp frame (origin midway between the
contacts, +z the approach, +x the closing axis):

* two-jaw, external: the PR2-like parallel jaw; origin at the grasp centre point GCP (the
  midpoint of G1 G2), +x along G1 -> G2, +z the rule's approach (perpendicular to the
  closing axis, from above where possible: ``rules.two_jaw_pair``), width u = |G1 G2|;
* two-jaw, internal (the jaws open inside a hole): the expandable gripper, same frame;
* three-jaw: the Barrett-like hand, approaching along the cylinder axis (from above) or, for
  a horizontal axis, from above across it; width the diameter;
* expandable: the expandable gripper on the bore's axis, approaching along it; width the
  bore's diameter;
* magnetic and vacuum: approach along the inward surface normal onto the grasp point (the
  surface's centroid, or the area centroid of a surface with holes), +x any direction in the
  surface (world x made orthogonal, else world y); width 0.

Turn (our addition): a grasp on one cylinder approached along its axis is turned about the
axis so the open fingers miss the rest of the part (``_clear_yaw``).
Reach (our addition; the paper checks no collisions): along -z the origin moves back until
the palm, ``finger_depth - pad_height / 2`` behind it, clears the part's outline points, and
forward again no further than the fingertips staying 2 mm above the workbench (the part's
lowest point along gravity). A pose is ``executable`` when the opening fits the gripper
(``min_width <= width <= max_width``) and the pads, ``pad_height`` long around the origin
along z, still overlap every grasped surface. Host-side NumPy, once per object.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxgrasp.grippers import GripperSpec, load_gripper
from jaxgrasp.planners.industrial.rules import PotentialGrasp
from jaxgrasp.planners.industrial.surfaces import ObjectDescription, Surface

__all__ = ["SIM_GRIPPERS", "GraspPose", "grasp_pose", "object_points", "sim_gripper_name"]

SIM_GRIPPERS = {"two_jaw": "pr2", "two_jaw_internal": "expandable", "three_jaw": "barrett",
                "magnetic": "magnetic", "vacuum": "vacuum", "expandable": "expandable"}
_PALM_CLEARANCE = 0.003  # m between the palm and the part
_BENCH_CLEARANCE = 0.002  # m between the fingertips and the workbench


@dataclasses.dataclass(frozen=True)
class GraspPose:
    """An executable hand pose in the object frame.

    Attributes:
      gripper: the simulator's gripper name (``jaxgrasp.grippers.load_gripper``).
      position: ``(3,)`` grasp-frame origin (m).
      rotation: ``(3, 3)`` object-from-grasp rotation, columns x (closing), y, z (approach).
      width: opening at contact (m); 0 for surface grippers.
      executable: whether the gripper can perform it (opening fits, pads on the surfaces).
      reason: why not, when not executable ("" otherwise).
    """

    gripper: str
    position: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    width: float
    executable: bool
    reason: str = ""


def sim_gripper_name(grasp: PotentialGrasp) -> str:
    """The simulator gripper for a potential grasp (``SIM_GRIPPERS``)."""
    if grasp.gripper == "two_jaw" and not grasp.external:
        return SIM_GRIPPERS["two_jaw_internal"]
    return SIM_GRIPPERS[grasp.gripper]


def _surface_points(s: Surface, samples: int = 24) -> np.ndarray:
    """Outline points of one surface (boundary polygon, or the rims of a round surface)."""
    if s.kind == "flat":
        return np.asarray(s.boundary, float)
    axis = np.asarray(s.axis)
    if s.kind == "curved":
        e1 = np.asarray(s.normal) - (np.asarray(s.normal) @ axis) * axis
        e1 /= np.linalg.norm(e1)
        angles = np.linspace(-0.5 * s.arc_angle, 0.5 * s.arc_angle, samples)
    else:
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        e1 = helper - (helper @ axis) * axis
        e1 /= np.linalg.norm(e1)
        angles = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    e2 = np.cross(axis, e1)
    ring = s.radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
    ends = [np.asarray(s.centre) + t * 0.5 * s.length * axis for t in (-1.0, 1.0)]
    return np.concatenate([ring + e for e in ends])


def object_points(obj: ObjectDescription) -> np.ndarray:
    """``[N, 3]`` outline points of every surface of the object (object frame)."""
    return np.concatenate([_surface_points(s) for s in obj.surfaces])


def _frame(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    """Rotation with z = approach, x = closing made orthogonal (world x or y if parallel)."""
    z = approach / np.linalg.norm(approach)
    x = closing - (closing @ z) * z
    if np.linalg.norm(x) < 1e-6:
        alt = np.array([0.0, 1.0, 0.0]) if abs(z[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
        x = alt - (alt @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], 1)


_YAW_STEPS = 12  # candidate turns about the approach, 15 degrees apart (180 degrees)
_FINGER_MARGIN = 0.005  # m around a finger's sweep


def _dense_points(obj: ObjectDescription, per_edge: int = 6, exclude=()) -> np.ndarray:
    """Outline points of the surfaces not in ``exclude``, flat edges subdivided ``per_edge``."""
    out = [np.zeros((0, 3))]
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
    for s in obj.surfaces:
        if s.id in exclude:
            continue
        out.append(_surface_points(s))
        if s.kind == "flat":
            ring = np.asarray(s.boundary, float)
            nxt = np.roll(ring, -1, axis=0)
            out.append((ring[:, None] + t[None] * (nxt - ring)[:, None]).reshape(-1, 3))
    return np.concatenate(out)


def _clear_yaw(grasp: PotentialGrasp, obj: ObjectDescription, gripper: GripperSpec,
               centre: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The turn about the approach that keeps the open fingers off the rest of the part.

    Only for a grasp on one cylindrical surface approached along its axis (three-jaw on a
    cylinder, two-jaw "1-1"): there the turn about the axis is free (every turn grips the
    same surface), and the rule's closing direction is arbitrary. Each of ``_YAW_STEPS``
    turns counts the outline points of the part's other surfaces inside the fingers'
    sweep: along the closing axis from 1 mm outside the surface (width / 2) to width / 2
    + 1 cm of pre-grasp clearance + the finger's thickness, across it the pad's width (a
    parallel jaw) or the palm's (a hand of three fingers: two fingers side by side), along
    the approach from the palm to the fingertips; the across and outer bounds widened by
    ``_FINGER_MARGIN``. The turn with the fewest points wins,
    ties to the smallest turn (the rule's direction when nothing is in the way). Our
    addition: the paper checks no collisions; on the valve housing the rule's direction
    put a finger on a port (a premature contact in simulation).
    """
    ids = set(grasp.surfaces)
    if len(ids) != 1:
        return rot
    surface = next(s for s in obj.surfaces if s.id in ids)
    if surface.kind != "cylindrical" or abs(float(np.dot(surface.axis, rot[:, 2]))) < 0.99:
        return rot
    # the other surfaces' points in the grasp frame of the rule's direction
    pts = (_dense_points(obj, exclude=ids) - centre) @ rot
    inner = 0.5 * grasp.width + 0.001  # beyond the grasped surface (its rims lie at width / 2)
    outer = 0.5 * grasp.width + 0.01 + gripper.finger_thickness + _FINGER_MARGIN
    lateral = (0.5 * gripper.palm_size[1] if gripper.num_fingers >= 3
               else 0.5 * gripper.pad_width) + _FINGER_MARGIN
    along = (pts[:, 2] >= -gripper.finger_depth) & (pts[:, 2] <= 0.5 * gripper.pad_height)
    best, best_yaw = None, 0.0
    for k in range(_YAW_STEPS):
        yaw = math.pi * k / _YAW_STEPS
        c, s_ = math.cos(yaw), math.sin(yaw)
        x = c * pts[:, 0] + s_ * pts[:, 1]
        y = -s_ * pts[:, 0] + c * pts[:, 1]
        hits = int(np.sum(along & (np.abs(x) >= inner) & (np.abs(x) <= outer)
                          & (np.abs(y) <= lateral)))
        if best is None or hits < best:
            best, best_yaw = hits, yaw
    c, s_ = math.cos(best_yaw), math.sin(best_yaw)
    turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    return rot @ turn


def grasp_pose(grasp: PotentialGrasp, obj: ObjectDescription, *,
               gripper: GripperSpec | None = None) -> GraspPose:
    """The executable pose of ``grasp`` on ``obj`` (see the module docstring).

    Args:
      grasp: a potential grasp of ``obj`` (``rules.potential_grasps``).
      obj: the object description (its surfaces bound the reach).
      gripper: the hand; default ``load_gripper(sim_gripper_name(grasp))``.
    Returns:
      :class:`GraspPose` in the object frame.
    """
    gripper = load_gripper(sim_gripper_name(grasp)) if gripper is None else gripper
    approach = np.asarray(grasp.approach, float)
    approach /= np.linalg.norm(approach)
    rot = _frame(approach, np.asarray(grasp.closing, float))
    centre = np.asarray(grasp.centre, float)
    if not gripper.is_surface_gripper:
        rot = _clear_yaw(grasp, obj, gripper, centre, rot)
    if gripper.is_surface_gripper:
        return GraspPose(gripper.name, tuple(map(float, centre)),
                         tuple(tuple(map(float, r)) for r in rot), 0.0, True)
    pts = object_points(obj)
    behind = float(np.max((pts - centre) @ -approach))
    reach = gripper.finger_depth - 0.5 * gripper.pad_height - _PALM_CLEARANCE
    if behind > reach:  # the palm would enter the part: move back along -z
        centre = centre - (behind - reach) * approach
    up = -np.asarray(obj.gravity, float)
    lowest = float(np.min(pts @ up))
    tip = centre + 0.5 * gripper.pad_height * approach
    below = lowest + _BENCH_CLEARANCE - float(tip @ up)
    if below > 0:  # the fingertips would touch the workbench: move back along -z
        centre = centre - below / max(float(-approach @ up), 1e-6) * approach
    width = grasp.width
    reasons = []
    if not gripper.min_width <= width <= gripper.max_width:
        reasons.append(f"opening {width * 1e3:.1f} mm outside {gripper.name}'s "
                       f"{gripper.min_width * 1e3:.0f}-{gripper.max_width * 1e3:.0f} mm")
    by_id = {s.id: s for s in obj.surfaces}
    for sid in dict.fromkeys(grasp.surfaces):
        along = (_surface_points(by_id[sid]) - centre) @ approach
        if along.max() < -0.5 * gripper.pad_height or along.min() > 0.5 * gripper.pad_height:
            reasons.append(f"the pads miss surface {sid} once the palm clears the part")
    return GraspPose(gripper.name, tuple(map(float, centre)),
                     tuple(tuple(map(float, r)) for r in rot), float(width), not reasons,
                     "; ".join(reasons))
