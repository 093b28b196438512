"""The expert rubric on hand-made cases from the paper's discussion (section 6.2)."""

import numpy as np
import pytest

from jaxgrasp.planners.industrial.features import INPUT_MASK, regularity_parameter
from jaxgrasp.planners.industrial.rbf import JUDGEMENTS, judgement_level
from jaxgrasp.planners.industrial.rubric import rubric_levels, rubric_quality
from jaxgrasp.planners.industrial.rules import GRIPPER_CLASSES

# p1..p12 of an ideal external two-jaw grasp: widest area, compact (a square: p3 = 1),
# parallel faces, external, on the gravity and assembly axes, jaws across them, finished
# (p11 = 0.8), regular
IDEAL_JAW = [0.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.8, 1.0]


def _masked(p, gripper):
    return np.asarray(p, float) * INPUT_MASK[GRIPPER_CLASSES.index(gripper)]


def _level(p, gripper):
    return int(rubric_levels(_masked(p, gripper)[None], gripper)[0])


def _p12(gripper, kind, ratio, count, distribution):
    return float(regularity_parameter(GRIPPER_CLASSES.index(gripper), kind, ratio, count,
                                      distribution))


def test_surface_one_wide_compact_external_on_axis_is_optimum():
    assert JUDGEMENTS[_level(IDEAL_JAW, "two_jaw")] == "optimum"


def test_internal_approach_and_a_smaller_slenderer_area_rank_below_surface_one():
    quality = lambda p: float(rubric_quality(_masked(p, "two_jaw")[None], "two_jaw")[0])
    internal = [*IDEAL_JAW[:5], 0.0, *IDEAL_JAW[6:]]  # 5-5: the same, approached inside
    smaller = list(IDEAL_JAW)
    smaller[1], smaller[2] = 0.15, 0.6  # 3-15: lower area, higher slenderness (lower p3)
    assert quality(internal) < quality(IDEAL_JAW) and quality(smaller) < quality(IDEAL_JAW)
    assert _level(smaller, "two_jaw") < _level(IDEAL_JAW, "two_jaw")
    # an accessibility problem, not a failure
    assert _level(internal, "two_jaw") >= judgement_level("good")


def test_jaws_across_the_axis_beat_jaws_along_it_off_axis():
    # the paper's 8-5 (p8 = p10 = 1) is better than 7-9 (p8 = p10 = 0): slippage by weight
    off_axis = [0.4, 0.1, 0.9, 0.3, 1.0, 1.0, 0.1, 1.0, 0.1, 1.0, 0.6, 1.0]
    across = _level(off_axis, "two_jaw")
    along = _level([*off_axis[:7], 0.0, off_axis[8], 0.0, *off_axis[10:]], "two_jaw")
    assert across > along
    assert along <= judgement_level("acceptable")
    # and both are below the same grasp on the axis ("GCP not positioned on the axis")
    on_axis = _level([*off_axis[:6], 1.0, 1.0, 1.0, 1.0, *off_axis[10:]], "two_jaw")
    assert on_axis > across


def test_surface_two_big_centred_hole_spoils_vacuum_more_than_magnetic():
    # surface 2: widest flat face, centred on the axis, with the bore's hole in its centre
    face = [0.0, 1.0, 0.8, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.6]
    holes, centred = 1, 0
    vac = _level(face + [_p12("vacuum", holes, 0.16, 1, centred)], "vacuum")
    mag = _level(face + [_p12("magnetic", holes, 0.16, 1, centred)], "magnetic")
    vac_plain = _level(face + [1.0], "vacuum")
    mag_plain = _level(face + [1.0], "magnetic")
    assert vac_plain >= judgement_level("good") and mag_plain >= judgement_level("good")
    assert vac <= judgement_level("bad-acceptable")  # "prevents a good evaluation"
    assert mag > vac and mag >= judgement_level("quite_good")  # the paper's 4th grasp


def test_small_slender_off_axis_surface_grippers_are_poor():
    small = [0.0, 0.13, 0.5, 0.0, 0.0, 0.0, 0.05, 1.0, 0.05, 1.0, 0.6, 1.0]  # 4, 16
    for g in ("magnetic", "vacuum"):
        assert _level(small, g) <= judgement_level("acceptable")


def test_levels_cover_the_nine_judgements_and_are_deterministic():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 1, (400, 12))
    classes = rng.choice(GRIPPER_CLASSES, 400)
    a, b = rubric_levels(p, classes), rubric_levels(p.copy(), list(classes))
    np.testing.assert_array_equal(a, b)
    assert a.min() >= 0 and a.max() <= 8
    q = rubric_quality(p, classes)
    np.testing.assert_array_equal(a, np.minimum(np.floor(9 * q), 8))
    # monotone in every criterion: raising p2 never lowers the judgement
    up = p.copy()
    up[:, 1] = np.minimum(up[:, 1] + 0.2, 1.0)
    assert np.all(rubric_quality(up, classes) >= q - 1e-12)


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="parameters"):
        rubric_levels(np.zeros((3, 11)), "two_jaw")
    with pytest.raises(ValueError, match="parameters"):
        rubric_levels(np.full((1, 12), np.nan), "two_jaw")
    with pytest.raises(ValueError, match="gripper"):
        rubric_levels(np.zeros((1, 12)), "four_jaw")
