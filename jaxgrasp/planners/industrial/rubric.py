"""The expert rubric: a written-down judgement of a potential grasp (seed 003, sections 4-6).

Dini & Failli train their networks on judgements "given by a human expert (the program
user)" who sees each potential grasp "together with the corresponding parameters and the
localization of surfaces on the object" (section 5) and answers with one of five linguistic
terms, or two adjacent ones (9 levels, :data:`~jaxgrasp.planners.industrial.rbf.JUDGEMENTS`).
The expert's rules are not printed; this module writes one down, from the criteria the paper
names, so that the examples can be labelled deterministically and the networks have a
learnable target. It is a function of the grasp parameters p1..p12 and the gripper class
alone (what the paper's expert saw), so equal inputs never get different labels.

Where the criteria come from (the paper's words):

* Section 1 (Fig. 1): a grasp must be *stable*, *accessible* and *accurate*, and "in most
  cases, these three aspects cannot be optimized simultaneously, but a compromise among the
  different requirements has to be reached".
* Section 6.2 explains every judgement of the case study by the same list: "the wide area of
  grasping [p2], the low value of slenderness [p3], the external approaching of gripper [p6]
  and the central position of grasp with respect to the gravity and assembly axis [p7,
  p9]"; "the internal approach ... can introduce accessibility problems"; "a lower grasping
  area and a higher slenderness"; grasps with p8 = p10 = 1 are "more stable" than those with
  p8 = p10 = 0, which "can increase the possibility of slippage ... due to the weight";
  magnetic and vacuum grasps suffer from "their small and slender area as well as their
  distance from the axis"; a "big hole prevents a good evaluation" (p12).
* Section 5: surface roughness (p11) and regularity (p12) are the surface-quality inputs; Table
  3's functions make the regularity a "strong distinction" between surfaces that can still
  be gripped and those where "grasping is very difficult".

The rubric (the reconstruction, fixed before the case study was evaluated; Table 6 is its
test and was never used to set anything here):

1. Each named criterion becomes a degree c_j in [0, 1] (:data:`CRITERIA` per class):
   area c = p2; compactness c = min(p3, 1) (p3 = 4 sqrt(A) / P, 1 for a square: a low
   slenderness); approach c = 1 external, ``INTERNAL_APPROACH`` = 0.5 internal (an
   accessibility problem, not an impossibility); centring c = p7 and p9; orientation c = p8
   and p10; mutual orientation c = p5 (two-jaw only); roughness c = p11. p1 (which
   combination) and p4 (the distance between the surfaces) enter no judgement in the paper's
   discussion and are left out; so are inputs a class's network does not take.
2. The compromise is the geometric mean of the degrees with equal weights (no criterion is
   said to matter more than another), each floored at ``FLOOR`` = 0.05 so that one failed
   criterion lowers the judgement a lot but does not by itself make every grasp "bad": a
   compromise in which every requirement must be met to some degree, which an arithmetic
   mean would not express (a slippery, off-axis grasp would stay "acceptable" on area
   alone).
3. Surface regularity is not traded against the others: it multiplies the result (Table 3's
   role, "grasping is very difficult"): Q = p12 * geometric mean.
4. The level is the ninth of [0, 1] that Q falls in: level = min(8, floor(9 Q)) (0 bad, 1
   bad-acceptable, ..., 8 optimum): the five terms and the four adjacent pairs the paper
   accepts, with equal widths.

Plain NumPy (host side, labels only); :func:`rubric_levels` is vectorised over examples.
"""

from __future__ import annotations

import numpy as np

from jaxgrasp.planners.industrial.rules import GRIPPER_CLASSES

__all__ = ["CRITERIA", "FLOOR", "INTERNAL_APPROACH", "rubric_levels", "rubric_quality"]

FLOOR = 0.05
INTERNAL_APPROACH = 0.5
# Criteria per class, as 0-based indices of p1..p12 (p3 -> 2, ...). p6 is the approach
# criterion (mapped to 1 / INTERNAL_APPROACH), p12 the multiplier (not listed here).
CRITERIA = {
    "two_jaw": (1, 2, 4, 5, 6, 7, 8, 9, 10),       # p2 p3 p5 p6 p7 p8 p9 p10 p11
    "three_jaw": (1, 2, 5, 6, 7, 8, 9, 10),        # p2 p3 p6 p7 p8 p9 p10 p11
    "magnetic": (1, 2, 6, 7, 8, 9, 10),            # p2 p3 p7 p8 p9 p10 p11
    "vacuum": (1, 2, 6, 7, 8, 9, 10),              # p2 p3 p7 p8 p9 p10 p11
    "expandable": (1, 2, 6, 7, 8, 9, 10),          # p2 p3 p7 p8 p9 p10 p11 (always internal)
}


def _degrees(p: np.ndarray) -> np.ndarray:
    """Degrees c_j [N, 12] of every parameter (criteria not used by a class are ignored)."""
    c = np.clip(p, 0.0, 1.0).copy()
    c[:, 5] = np.where(p[:, 5] >= 0.5, 1.0, INTERNAL_APPROACH)  # p6: external / internal
    return np.maximum(c, FLOOR)


def rubric_quality(parameters, gripper) -> np.ndarray:
    """The rubric's quality Q in [0, 1] of each grasp (see the module docstring).

    Args:
      parameters: float ``[N, 12]`` p1..p12 (:func:`~jaxgrasp.planners.industrial.features.
        parameters_of`).
      gripper: ``[N]`` gripper class names (``GRIPPER_CLASSES``) or one name for all.
    Returns:
      float64 ``[N]``.
    Raises:
      ValueError: parameters not ``[N, 12]`` or not finite; an unknown gripper class.
    """
    p = np.asarray(parameters, np.float64)
    if p.ndim != 2 or p.shape[1] != 12:
        raise ValueError(f"parameters must be [N, 12], got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("parameters must be finite")
    classes = np.broadcast_to(np.asarray(gripper, dtype=object), (len(p),))
    unknown = sorted(set(classes) - set(GRIPPER_CLASSES))
    if unknown:
        raise ValueError(f"gripper: unknown classes {unknown}; known: {GRIPPER_CLASSES}")
    degrees = _degrees(p)
    out = np.zeros(len(p))
    for name, cols in CRITERIA.items():
        rows = classes == name
        if np.any(rows):
            geo = np.exp(np.mean(np.log(degrees[np.ix_(rows, cols)]), axis=1))
            out[rows] = np.clip(p[rows, 11], 0.0, 1.0) * geo
    return out


def rubric_levels(parameters, gripper) -> np.ndarray:
    """The rubric's judgement level 0 (bad) .. 8 (optimum) of each grasp: floor(9 Q), <= 8.

    Args: as :func:`rubric_quality`.
    Returns:
      int64 ``[N]`` (index into ``JUDGEMENTS``).
    """
    return np.minimum(np.floor(9.0 * rubric_quality(parameters, gripper)), 8).astype(np.int64)
