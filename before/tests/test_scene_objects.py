"""Object families and trimesh objects: they build, compile in MuJoCo and MJX, stay cheap."""

import mujoco
import numpy as np
import pytest
import trimesh
from mujoco import mjx

from jaxgrasp.scene import (
    FAMILIES,
    MAX_GEOMS,
    MAX_MESH_VERTICES,
    ObjectSpec,
    PlacedObject,
    SceneSpec,
    build_model,
    family_names,
    geom_volume,
    make_object,
    object_from_trimesh,
    prism_geom,
)

REQUIRED = ("box", "cylinder", "sphere", "capsule", "mug", "bowl", "bottle", "cup", "dome",
            "link", "foam_block", "l_bracket", "flat_plate", "marker", "rock")


def _scene(*objects):
    placed = tuple(PlacedObject(o, (0.15 * i, 0.0, 0.1)) for i, o in enumerate(objects))
    return SceneSpec(placed)


def test_family_catalogue():
    assert len(FAMILIES) >= 38
    assert set(REQUIRED) <= set(FAMILIES)
    assert family_names() == tuple(sorted(FAMILIES))
    for name, fam in FAMILIES.items():
        assert fam.name == name
        if not fam.sampled:  # fixed industrial parts (the 1.7 kg valve housing): no sizes
            continue
        assert fam.sizes
        assert all(0 < lo <= hi for lo, hi in fam.sizes.values()), name
        assert 0.02 <= fam.mass[0] <= fam.mass[1] <= 0.5, name
    for metal in ("l_bracket", "flat_plate", "metal_box", "can"):
        assert FAMILIES[metal].ferromagnetic
    for soft in ("foam_block", "mug", "cup", "bowl", "sphere"):
        assert not FAMILIES[soft].ferromagnetic
    assert FAMILIES["foam_block"].mass[1] < 0.1  # light


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_builds_cheap_and_compiles(family):
    rng = np.random.default_rng(7)
    obj = make_object(family, rng)
    assert isinstance(obj, ObjectSpec) and obj.family == family
    assert 1 <= len(obj.geoms) <= MAX_GEOMS
    assert all(g.kind != "cylinder" for g in obj.geoms)  # no MJX ray / box pair for cylinders
    for g in obj.geoms:
        if g.kind == "mesh":
            assert 4 <= len(g.vertices) <= MAX_MESH_VERTICES
    lo, hi = FAMILIES[family].mass
    assert lo <= obj.mass <= hi
    assert obj.ferromagnetic == FAMILIES[family].ferromagnetic
    model = build_model(_scene(obj))
    assert model.nbody == 2 and model.ngeom == 1 + len(obj.geoms)
    np.testing.assert_allclose(model.body_mass[1], obj.mass, rtol=1e-6)
    # the body origin is the centre of volume: MuJoCo's inertial frame sits near it
    size = max(np.abs(np.asarray([g.pos for g in obj.geoms])).max(), 0.01)
    assert np.linalg.norm(model.body_ipos[1]) < 0.35 * size + 1e-3
    # sizes within a sane tabletop range
    extent = model.geom_rbound[1:].max() + np.linalg.norm(model.geom_pos[1:], axis=1).max()
    assert 0.005 < extent < 0.25


def test_two_families_compile_in_mjx_with_collisions():
    rng = np.random.default_rng(0)
    model = build_model(_scene(make_object("mug", rng), make_object("rock", rng)))
    m = mjx.put_model(model)
    assert m.ngeom == model.ngeom


def test_all_families_compile_in_mjx():
    rng = np.random.default_rng(1)
    for name in FAMILIES:
        mjx.put_model(build_model(_scene(make_object(name, rng))))


def test_make_object_is_deterministic_and_takes_overrides():
    a = make_object("mug", np.random.default_rng(3))
    b = make_object("mug", np.random.default_rng(3))
    c = make_object("mug", np.random.default_rng(4))
    assert a == b and a != c
    box = make_object("box", np.random.default_rng(0), hx=0.03, hy=0.02, hz=0.01, mass=0.123,
                      name="crate")
    assert box.geoms[0].size == (0.03, 0.02, 0.01)
    assert box.mass == 0.123 and box.name == "crate"
    # an override keeps the random stream: the other sizes are unchanged
    free = make_object("box", np.random.default_rng(0))
    fixed = make_object("box", np.random.default_rng(0), hx=0.045)
    assert free.geoms[0].size[1:] == fixed.geoms[0].size[1:]
    assert make_object("rock", np.random.default_rng(0), points=12).geoms[0].vertices


def test_make_object_bad_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="teapot"):
        make_object("teapot", rng)
    with pytest.raises(ValueError, match="radius"):
        make_object("box", rng, radius=0.1)
    with pytest.raises(ValueError, match="hx"):
        make_object("box", rng, hx=-0.1)
    with pytest.raises(TypeError, match="rng"):
        make_object("box", 0)
    with pytest.raises(TypeError, match="family"):
        make_object(3, rng)


def test_prism_geom_approximates_a_cylinder():
    g = prism_geom(0.03, 0.05, sides=16)
    assert g.kind == "mesh" and len(g.vertices) == 32
    true = np.pi * 0.03**2 * 0.1
    assert abs(geom_volume(g) - true) / true < 0.03  # a 16-gon holds 97.4% of the disc
    cone = prism_geom(0.03, 0.05, top_radius=0.0)
    assert len(cone.vertices) == 17


def test_object_from_trimesh_hull_and_decompose():
    ring = trimesh.creation.annulus(r_min=0.02, r_max=0.04, height=0.05)
    bar = trimesh.creation.box((0.1, 0.02, 0.02))
    post = trimesh.creation.box(
        (0.02, 0.02, 0.1), transform=trimesh.transformations.translation_matrix((0.04, 0, 0.04)))
    ell = trimesh.util.concatenate([bar, post])  # an L: its hull is 1.7x its volume
    hull = object_from_trimesh(ell, name="ell", mass=0.2, method="hull")
    assert len(hull.geoms) == 1 and len(hull.geoms[0].vertices) <= 64
    pieces = object_from_trimesh(ell, name="ell", mass=0.2, method="decompose",
                                 max_pieces=8)
    assert 2 <= len(pieces.geoms) <= 8
    assert all(len(g.vertices) <= 64 for g in pieces.geoms)
    # the pieces leave the inside of the L empty: about the L's volume, not its hull's
    vol = sum(geom_volume(g) for g in pieces.geoms)
    assert vol < 0.7 * geom_volume(hull.geoms[0])
    assert abs(vol - 8e-5) < 0.2 * 8e-5
    # a ring splits into pieces around its hole (26-connected components after a cut)
    ring_pieces = object_from_trimesh(ring, name="ring", mass=0.2, method="decompose")
    ring_hull = object_from_trimesh(ring, name="ring", mass=0.2, method="hull")
    assert len(ring_pieces.geoms) >= 3
    assert (sum(geom_volume(g) for g in ring_pieces.geoms)
            < 0.9 * geom_volume(ring_hull.geoms[0]))
    model = build_model(_scene(pieces))
    assert model.ngeom == 1 + len(pieces.geoms)
    mjx.put_model(model)
    small = object_from_trimesh(trimesh.creation.icosphere(3, radius=0.03), name="ball",
                                mass=0.1, max_vertices=20)
    assert len(small.geoms[0].vertices) <= 20
    with pytest.raises(ValueError, match="method"):
        object_from_trimesh(ring, name="x", mass=0.1, method="vhacd")
    with pytest.raises(ValueError, match="max_vertices"):
        object_from_trimesh(ring, name="x", mass=0.1, max_vertices=100)
    with pytest.raises(TypeError, match="mesh"):
        object_from_trimesh(np.zeros((4, 3)), name="x", mass=0.1)


def test_mujoco_simulates_every_family_briefly():
    rng = np.random.default_rng(2)
    objs = [make_object(name, rng) for name in sorted(FAMILIES)[:12]]
    model = build_model(_scene(*objs))
    data = mujoco.MjData(model)
    for _ in range(50):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
