"""The stepped-block family: its surfaces, its grasps and the coverage it adds."""

import numpy as np
import pytest

from jaxgrasp.compose.labels import build_examples, example_objects, stepped_block_object
from jaxgrasp.planners.industrial import potential_grasps
from jaxgrasp.planners.industrial.features import parameters_of


@pytest.mark.parametrize("profile,tops", [("L", 2), ("T", 3)])
def test_stepped_block_surfaces_close_the_solid(profile, tops):
    sx, sy, h1, h2, boss = 0.08, 0.05, 0.01, 0.03, 0.3
    obj = stepped_block_object(sx, sy, h1, h2, boss, profile=profile, assembly="boss")
    surfaces = obj.description.surfaces
    up = [s for s in surfaces if np.dot(s.normal, (0, 0, 1)) > 0.99]
    assert len(up) == tops
    # the up-facing faces cover the footprint exactly once; so does the bench face
    np.testing.assert_allclose(sum(s.area for s in up), sx * sy, rtol=1e-9)
    bench = [s for s in surfaces if not s.accessible]
    assert len(bench) == 1 and abs(bench[0].area - sx * sy) < 1e-12
    # every outward normal times area sums to zero for a closed surface
    total = sum(np.asarray(s.normal) * s.area for s in surfaces)
    np.testing.assert_allclose(total, 0.0, atol=1e-12)
    volume = (sx * h1 + boss * sx * h2) * sy
    np.testing.assert_allclose(obj.mass, 7800.0 * volume, rtol=1e-9)
    cog_x = obj.description.centre_of_gravity[0]
    if profile == "L":  # the boss sits at +x: the centroid moves towards it
        assert cog_x > 1e-3
    else:
        assert abs(cog_x) < 1e-9


def test_stepped_block_gives_off_axis_faces_of_unequal_area():
    obj = stepped_block_object(0.08, 0.05, 0.01, 0.03, 0.3, profile="L")
    grasps = potential_grasps(obj.description)
    params = parameters_of(obj.description, grasps)
    mag = np.array([p for g, p in zip(grasps, params) if g.gripper == "magnetic"])
    assert len(mag) == 2
    assert mag[:, 1].min() < 0.6 and mag[:, 1].max() == pytest.approx(1.0)  # p2
    assert mag[:, 6].max() < 0.5  # p7: neither top face is on the gravity axis
    assert sum(g.gripper == "two_jaw" for g in grasps) >= 3


def test_stepped_block_bad_arguments_name_them():
    with pytest.raises(ValueError, match="profile"):
        stepped_block_object(0.04, 0.02, 0.01, 0.01, 0.3, profile="U")
    with pytest.raises(ValueError, match="assembly"):
        stepped_block_object(0.04, 0.02, 0.01, 0.01, 0.3, assembly="top")


def test_families_cover_relative_area_for_magnetic_and_vacuum():
    exs = build_examples(example_objects(families=("box", "stepped_block")))
    for cls in ("magnetic", "vacuum"):
        p2 = np.array([e.parameters[1] for e in exs if e.gripper == cls])
        assert np.mean(p2 < 0.8) > 0.1, cls
    without = build_examples(example_objects(families=("box",)))
    assert all(e.parameters[1] == pytest.approx(1.0) for e in without
               if e.gripper == "magnetic")


def test_boss_of_085_covers_small_relative_areas():
    # the default boss grid reaches p2 < 0.33 (where the valve housing's small faces lie);
    # the former grid (0.3, 0.6) did not
    now = build_examples(example_objects(families=("stepped_block",)))
    before = build_examples(example_objects(families=("stepped_block",),
                                            stepped_bosses=(0.3, 0.6)))
    for cls in ("magnetic", "vacuum"):
        p2_now = np.array([e.parameters[1] for e in now if e.gripper == cls])
        p2_before = np.array([e.parameters[1] for e in before if e.gripper == cls])
        assert p2_before.min() > 0.3, cls
        assert p2_now.min() < 0.15, cls


def test_stepped_bosses_bad_values_name_the_argument():
    for bad in ((), (0.3, 1.0), (0.0,)):
        with pytest.raises(ValueError, match="stepped_bosses"):
            example_objects(stepped_bosses=bad)
