"""Planar part library: shapes, rasterisation, convex pieces, extrusion into the simulator."""

import numpy as np
import pytest
from shapely.geometry import Point

from jaxgrasp.scene import planar_parts as pp
from jaxgrasp.scene.build import build_model
from jaxgrasp.scene.spec import PlacedObject, SceneSpec


@pytest.mark.parametrize("family", sorted(pp.FAMILIES))
def test_family_shape_pieces_and_prism(family):
    part = pp.make_part(family)
    poly = part.polygon
    assert poly.is_valid and part.area > 0
    c = poly.centroid
    assert abs(c.x) < 1e-9 and abs(c.y) < 1e-9  # centred on the centre of area
    has_holes = family in ("washer", "plate_with_holes")
    assert bool(part.holes) == has_holes
    convex = family in ("square", "rectangle", "hexagon")
    assert (poly.convex_hull.area - poly.area < 1e-12) == convex
    pieces = pp.convex_pieces(part)
    assert (len(pieces) == 1) == convex
    assert sum(p.area for p in pieces) == pytest.approx(part.area, rel=1e-9)
    for p in pieces:
        assert p.convex_hull.area == pytest.approx(p.area, rel=1e-9)
        assert poly.buffer(1e-9).contains(p)
    obj = pp.extrude(part, thickness=0.03)
    assert obj.mass == pytest.approx(1200 * part.area * 0.03)
    for g in obj.geoms:
        if g.kind == "mesh":
            v = np.asarray(g.vertices)
            assert len(v) <= 64
            np.testing.assert_allclose(sorted(set(np.round(v[:, 2], 9))), [-0.015, 0.015])
    mesh = pp.prism_mesh(part, thickness=0.03)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(part.area * 0.03, rel=1e-6)


def test_square_is_one_exact_box_and_simulates():
    obj = pp.extrude(pp.square(side=0.05), thickness=0.02)
    assert len(obj.geoms) == 1 and obj.geoms[0].kind == "box"
    np.testing.assert_allclose(obj.geoms[0].size, [0.025, 0.025, 0.01])
    scene = SceneSpec(objects=(PlacedObject(pp.extrude(pp.u_bracket(), thickness=0.02),
                                            (0.0, 0.0, 0.01)),))
    model = build_model(scene)
    assert model.ngeom == 1 + len(scene.objects[0].spec.geoms)
    assert model.body_mass[1] == pytest.approx(scene.objects[0].spec.mass, rel=1e-6)


def test_rasterize_matches_polygon():
    part = pp.plate_with_holes(length=0.08, width=0.05, hole=0.008, holes=2)
    res = 0.0005
    img = pp.rasterize(part, resolution=res, yaw=0.3)
    assert img.dtype == bool and img.shape[0] % 2 == 1
    h, w = img.shape
    ox, oy = pp.image_origin(img.shape, res)
    from shapely import affinity

    poly = affinity.rotate(part.polygon, 0.3, origin=(0, 0), use_radians=True)
    rng = np.random.default_rng(0)
    rows, cols = rng.integers(0, h, 2000), rng.integers(0, w, 2000)
    inside = np.array([poly.contains(Point(ox + c * res, oy - r * res))
                       for r, c in zip(rows, cols)])
    near_edge = np.array([poly.exterior.distance(Point(ox + c * res, oy - r * res)) < 1.5 * res
                          or any(hole.distance(Point(ox + c * res, oy - r * res)) < 1.5 * res
                                 for hole in poly.interiors) for r, c in zip(rows, cols)])
    agree = img[rows, cols] == inside
    assert np.all(agree | near_edge)
    assert img.sum() * res**2 == pytest.approx(part.area, rel=0.05)
    # The holes are holes: the pixel at each hole's centre is background.
    for hole in poly.interiors:
        hc = hole.centroid
        assert not img[int(round((oy - hc.y) / res)), int(round((hc.x - ox) / res))]
    assert pp.rasterize(part, resolution=res, shape=(64, 80)).shape == (64, 80)


def test_sample_part_is_deterministic():
    a = [pp.sample_part(np.random.default_rng(5)) for _ in range(3)]
    b = [pp.sample_part(np.random.default_rng(5)) for _ in range(3)]
    assert a == b
    parts = [pp.sample_part(np.random.default_rng(s)) for s in range(40)]
    assert len({p.family for p in parts}) >= 9
    assert pp.sample_part(np.random.default_rng(1), family="washer").family == "washer"


def test_bad_arguments():
    with pytest.raises(ValueError, match="side"):
        pp.square(side=-1.0)
    with pytest.raises(ValueError, match="family"):
        pp.make_part("teapot")
    with pytest.raises(TypeError, match="rng"):
        pp.sample_part(5)
    with pytest.raises(ValueError, match="resolution"):
        pp.rasterize(pp.square(), resolution=0.0)
    with pytest.raises(ValueError, match="thickness"):
        pp.extrude(pp.square(), thickness=0.0)
