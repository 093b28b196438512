"""Seed 003 surfaces and rules: hand-built surface pairs, YAML errors, mesh extraction."""

import math

import numpy as np
import pytest
import trimesh

from jaxgrasp.compose.labels import box_object, valve_housing_mesh
from jaxgrasp.planners.industrial import rules, surfaces
from jaxgrasp.planners.industrial.surfaces import Surface


def square(sid, centre, normal, half=0.02, **kw):
    """A square flat surface of side 2*half centred at ``centre`` with outward ``normal``."""
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    e1, e2 = surfaces._basis(n)
    c = np.asarray(centre, float)
    pts = [c + half * (a * e1 + b * e2) for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    return Surface(id=sid, kind="flat", area=4 * half * half, centroid=tuple(c),
                   normal=tuple(n), boundary=tuple(map(tuple, pts)), **kw)


def test_parallel_opposed_flats_pass():
    a = square(1, (0.03, 0, 0), (1, 0, 0))
    b = square(2, (-0.03, 0, 0), (-1, 0, 0))
    g = rules.two_jaw_pair(a, b)
    assert g is not None and g.external
    assert g.area == pytest.approx(0.04 * 0.04, rel=1e-6)
    assert g.width == pytest.approx(0.06, rel=1e-6)
    np.testing.assert_allclose(g.closing, (-1, 0, 0), atol=1e-9)


def test_sixty_degree_flats_fail():
    a = square(1, (0.03, 0, 0), (1, 0, 0))
    n = (-math.cos(math.radians(60)), math.sin(math.radians(60)), 0)  # theta = 120 degrees
    b = square(2, (-0.03, 0, 0), n)
    assert not rules.mutual_orientation_ok(a.normal, b.normal)
    assert rules.two_jaw_pair(a, b) is None


def test_small_misalignment_within_phi_over_k_passes():
    cfg = rules.RuleConfig()
    tilt = math.radians(0.9 * cfg.max_jaw_misalignment_deg)
    a = square(1, (0.03, 0, 0), (1, 0, 0))
    b = square(2, (-0.03, 0, 0), (-math.cos(tilt), math.sin(tilt), 0))
    assert rules.two_jaw_pair(a, b, config=cfg) is not None


def test_invisible_pair_fails():
    a = square(1, (0.03, 0, 0), (1, 0, 0))
    b = square(2, (-0.03, 0.1, 0), (-1, 0, 0))  # shifted 10 cm sideways: no overlap
    assert rules.mutual_orientation_ok(a.normal, b.normal)
    assert rules.two_jaw_pair(a, b) is None


def test_magnetic_and_vacuum_rules():
    top = square(1, (0, 0, 0.02), (0, 0, 1), ferromagnetic=True)
    side = square(2, (0.02, 0, 0.01), (1, 0, 0), ferromagnetic=True)
    plastic = square(3, (0, 0, 0.02), (0, 0, 1), ferromagnetic=False, porous=True)
    obj = surfaces.ObjectDescription("t", (top, side))
    kinds = {(g.gripper, g.surfaces) for g in rules.potential_grasps(
        obj, grippers=("magnetic", "vacuum"))}
    assert kinds == {("magnetic", (1,)), ("vacuum", (1,))}
    obj2 = surfaces.ObjectDescription("p", (plastic,))
    assert rules.potential_grasps(obj2, grippers=("magnetic", "vacuum")) == []


def test_three_jaw_curved_arc_rule():
    common = dict(kind="curved", centroid=(0, 0, 0), axis=(0, 0, 1), centre=(0, 0, 0),
                  normal=(1, 0, 0), radius=0.02, length=0.02, convex=True)
    wide = Surface(id=1, area=1e-3, arc_angle=math.radians(200), **common)
    narrow = Surface(id=2, area=1e-3, arc_angle=math.radians(170), **common)
    got = rules.potential_grasps(surfaces.ObjectDescription("a", (wide,)), grippers=(
        "three_jaw",))
    assert [g.surfaces for g in got] == [(1,)]
    assert rules.potential_grasps(surfaces.ObjectDescription("b", (narrow,)), grippers=(
        "three_jaw",)) == []


def test_three_jaw_coaxial_pair_needs_120_degrees():
    make = lambda sid, nx, ny, arc: Surface(
        id=sid, kind="curved", area=1e-3, centroid=(0, 0, 0), axis=(0, 0, 1),
        centre=(0, 0, 0), normal=(nx, ny, 0), radius=0.02, length=0.02, convex=True,
        arc_angle=math.radians(arc))
    # Two opposite 150-degree arcs hold three points 120 degrees apart; two 100-degree do not.
    good = (make(1, 1, 0, 150), make(2, -1, 0, 150))
    bad = (make(1, 1, 0, 100), make(2, -1, 0, 100))
    got = rules.potential_grasps(surfaces.ObjectDescription("g", good), grippers=("three_jaw",))
    assert [g.combination for g in got] == ["coaxial"]
    assert rules.potential_grasps(surfaces.ObjectDescription("b", bad),
                                  grippers=("three_jaw",)) == []


def test_box_grasps_and_bench_surface():
    obj = box_object(0.1, 0.06, 0.04).description
    grasps = rules.potential_grasps(obj)
    labels = {(g.gripper, g.label) for g in grasps}
    # sides 1..4 are -y, +x, +y, -x; 5 top; 6 bottom (on the bench, never used)
    assert labels == {("two_jaw", "1-3"), ("two_jaw", "2-4"), ("magnetic", "5"),
                      ("vacuum", "5")}


def test_valve_housing_yaml_has_paper_grasps():
    obj = surfaces.load_object_yaml("configs/objects/valve_housing.yaml")
    assert not obj.surface(6).accessible
    labels = {(g.gripper, g.label) for g in rules.potential_grasps(obj)}
    paper = {("two_jaw", "1-1"), ("two_jaw", "5-5"), ("two_jaw", "3-15"), ("magnetic", "2"),
             ("two_jaw", "5-8"), ("two_jaw", "5-12"), ("two_jaw", "3-5"), ("two_jaw", "5-15"),
             ("two_jaw", "8-12"), ("two_jaw", "1-5"), ("magnetic", "10"), ("vacuum", "14"),
             ("two_jaw", "7-9"), ("two_jaw", "11-13"), ("magnetic", "4"), ("vacuum", "16"),
             ("vacuum", "2")}
    assert paper <= labels
    assert not any("6" in g.split("-") for _, g in labels)
    # The port end 17 hides the body behind it from a jaw: no body-to-port-end pinch.
    assert ("two_jaw", "1-17") not in labels and ("two_jaw", "17-18") in labels


@pytest.mark.parametrize("bad, message", [
    ({"surfaces": []}, "non-empty list"),
    ({"surfaces": [{"id": 1, "kind": "blob", "centroid": [0, 0, 0], "area": 1}]}, "kind"),
    ({"surfaces": [{"id": 1, "kind": "flat", "centroid": [0, 0, 0]}]}, "boundary"),
    ({"surfaces": [{"id": 1, "kind": "cylindrical", "centroid": [0, 0, 0], "axis": [0, 0, 1],
                    "radius": 1}]}, "length"),
    ({"surfaces": [{"id": 1, "kind": "flat", "centroid": [0, 0, 0], "colour": 1}]},
     "unknown keys"),
    ({"units": "inch", "surfaces": [{"id": 1}]}, "units"),
    ({"surfaces": [{"id": 1, "kind": "cylindrical", "centroid": [0, 0, 0], "axis": [0, 0, 1],
                    "radius": 1, "length": 1, "roughness": "shiny"}]}, "roughness"),
])
def test_yaml_bad_input(tmp_path, bad, message):
    import yaml

    path = tmp_path / "obj.yaml"
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(ValueError, match=message):
        surfaces.load_object_yaml(path)


def test_yaml_missing_file_and_bad_yaml(tmp_path):
    with pytest.raises(FileNotFoundError):
        surfaces.load_object_yaml(tmp_path / "none.yaml")
    path = tmp_path / "bad.yaml"
    path.write_text("surfaces: [unclosed")
    with pytest.raises(ValueError, match="not valid YAML"):
        surfaces.load_object_yaml(path)


def test_extract_box_mesh():
    mesh = trimesh.creation.box((0.1, 0.06, 0.04))
    mesh.apply_translation((0, 0, 0.02))
    obj = surfaces.surfaces_from_mesh(mesh)
    assert [s.kind for s in obj.surfaces] == ["flat"] * 6
    areas = sorted(round(s.area * 1e4, 6) for s in obj.surfaces)
    assert areas == [24.0, 24.0, 40.0, 40.0, 60.0, 60.0]
    bench = [s for s in obj.surfaces if not s.accessible]
    assert len(bench) == 1 and bench[0].normal[2] == pytest.approx(-1.0)


def test_extract_cylinder_mesh():
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=32)
    mesh.apply_translation((0, 0, 0.025))
    obj = surfaces.surfaces_from_mesh(mesh)
    kinds = sorted(s.kind for s in obj.surfaces)
    assert kinds == ["cylindrical", "flat", "flat"]
    cyl = next(s for s in obj.surfaces if s.kind == "cylindrical")
    assert cyl.convex and cyl.radius == pytest.approx(0.02, rel=1e-3)
    assert abs(cyl.axis[2]) == pytest.approx(1.0, abs=1e-6)
    assert cyl.length == pytest.approx(0.05, rel=1e-6)


def test_extract_valve_housing_matches_yaml():
    ref = surfaces.load_object_yaml("configs/objects/valve_housing.yaml")
    ext = surfaces.surfaces_from_mesh(valve_housing_mesh())
    mapping = surfaces.match_surfaces(ext, ref)
    assert sorted(mapping.values()) == sorted(s.id for s in ref.surfaces)
    by_ref = {mapping[s.id]: s for s in ext.surfaces}
    assert by_ref[1].kind == "cylindrical" and by_ref[1].convex
    assert by_ref[5].kind == "cylindrical" and not by_ref[5].convex
    assert by_ref[3].kind == "curved" and by_ref[3].convex
    assert not by_ref[6].accessible
    assert by_ref[2].regularity.kind == "holes"
    assert by_ref[2].regularity.distribution == "centred"
    assert by_ref[2].regularity.area_ratio == pytest.approx(0.16, abs=0.01)
