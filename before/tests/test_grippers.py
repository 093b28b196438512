"""GripperSpec defaults, YAML configs and validation."""

import dataclasses
import re

import numpy as np
import pytest
import yaml

from jaxgrasp import grippers
from jaxgrasp.grippers import GripperKind, GripperSpec, load_gripper


@pytest.mark.parametrize("name", ["pr2", "barrett", "vacuum", "magnetic", "expandable"])
def test_yaml_configs_equal_the_dataclass_defaults(name):
    from_yaml = load_gripper(grippers.config_dir() / "grippers" / f"{name}.yaml")
    builtin = grippers._FACTORIES[name]()
    assert from_yaml == builtin
    assert hash(from_yaml) == hash(builtin)  # usable as a static jit argument


def test_kinds():
    assert load_gripper("pr2").kind is GripperKind.PARALLEL_JAW
    assert load_gripper("barrett").num_fingers == 3
    assert load_gripper("vacuum").is_surface_gripper
    assert not load_gripper("expandable").is_surface_gripper


def test_unknown_gripper_names_the_argument():
    with pytest.raises(ValueError, match="gripper: unknown gripper 'robotiq'"):
        load_gripper("robotiq")
    with pytest.raises(FileNotFoundError, match="gripper"):
        load_gripper("/nonexistent/g.yaml")


def _pr2_fields():
    """Every field of the shipped pr2.yaml, as a dict."""
    return yaml.safe_load((grippers.config_dir() / "grippers" / "pr2.yaml").read_text())


def _write(tmp_path, data, name="g.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_yaml_override_of_a_full_description(tmp_path):
    data = _pr2_fields() | {"max_width": 0.12}
    del data["name"]
    spec = load_gripper(_write(tmp_path, data, "wide.yaml"))
    assert spec.max_width == 0.12 and spec.name == "wide"
    assert spec.finger_depth == GripperSpec().finger_depth


def test_only_documented_fields_may_be_left_out(tmp_path):
    required = {"kind", "max_width", "finger_depth", "pad_width", "pad_height",
                "finger_thickness", "palm_size", "max_force", "mass", "friction"}
    data = {k: v for k, v in _pr2_fields().items() if k in required}
    spec = load_gripper(_write(tmp_path, data))
    # the left-out fields take the kind's values: min 0, 2 fingers, seed 004's 0.15 m template
    assert spec == dataclasses.replace(grippers.pr2_gripper(), name="g")
    assert set(grippers.unused_fields("parallel_jaw")) == {
        "finger_length", "max_spread", "cup_radius", "max_holding_force",
        "max_seal_inclination", "max_seal_roughness"}
    assert "cup_radius" in grippers.REQUIRED_FIELDS[GripperKind.VACUUM]
    assert "min_width" in grippers.REQUIRED_FIELDS[GripperKind.EXPANDABLE]


@pytest.mark.parametrize("kind, field", [
    ("parallel_jaw", "max_width"), ("parallel_jaw", "friction"), ("parallel_jaw", "palm_size"),
    ("three_finger", "finger_length"), ("vacuum", "max_holding_force"),
    ("magnetic", "cup_radius"), ("expandable", "min_width"), (None, "kind")])
def test_a_missing_required_field_names_the_file_and_the_field(tmp_path, kind, field):
    name = {"parallel_jaw": "pr2", "three_finger": "barrett", "vacuum": "vacuum",
            "magnetic": "magnetic", "expandable": "expandable", None: "pr2"}[kind]
    data = yaml.safe_load((grippers.config_dir() / "grippers" / f"{name}.yaml").read_text())
    del data[field]
    path = _write(tmp_path, data)
    with pytest.raises(ValueError, match=f"g.yaml.*missing required field.*'{field}'"):
        load_gripper(path)


@pytest.mark.parametrize("field, value, message", [
    ("stroke", 0.12, r"unknown field\(s\) \['stroke'\]"),
    ("kind", "tentacle", "field 'kind' has unknown kind 'tentacle'"),
    ("max_width", "wide", "field 'max_width' must be a number, got 'wide'"),
    ("max_width", True, "field 'max_width' must be a number"),
    ("mass", float("nan"), "field 'mass' must be finite"),
    ("pad_width", 0.0, "field 'pad_width' must be > 0"),
    ("finger_depth", -0.01, "field 'finger_depth' must be > 0"),
    ("friction", -1.0, "field 'friction' must be >= 0"),
    ("palm_size", [0.1, 0.05], "field 'palm_size' must be a list of 3"),
    ("palm_size", [0.1, 0.0, 0.04], "field 'palm_size' must be positive"),
    ("num_fingers", 3, "field 'num_fingers' must be 2 for a parallel_jaw"),
    ("num_fingers", 2.0, "field 'num_fingers' must be an int"),
    ("name", "", "field 'name' must be a non-empty string"),
    ("cup_radius", -0.01, "field 'cup_radius' must be >= 0"),
    ("min_width", 0.2, "max_width > min_width"),
])
def test_bad_fields_name_the_file_and_the_field(tmp_path, field, value, message):
    path = _write(tmp_path, _pr2_fields() | {field: value})
    with pytest.raises(ValueError, match="g.yaml") as e:
        load_gripper(path)
    assert re.search(message, str(e.value)), str(e.value)


def test_non_mapping_and_bad_yaml_files(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="g.yaml.*mapping"):
        load_gripper(path)
    path.write_text("kind: [unclosed\n")
    with pytest.raises(ValueError, match="g.yaml.*not valid YAML"):
        load_gripper(path)
    path.write_text("")
    with pytest.raises(ValueError, match="missing required field 'kind'"):
        load_gripper(path)


def test_gripper_from_mapping_round_trips_every_kind():
    for name in ("pr2", "barrett", "vacuum", "magnetic", "expandable"):
        spec = grippers._FACTORIES[name]()
        data = dataclasses.asdict(spec) | {"kind": spec.kind.value,
                                           "palm_size": list(spec.palm_size)}
        assert grippers.gripper_from_mapping(data, source="test") == spec


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("max_width", -0.1, "max_width"),
        ("finger_depth", 0.0, "finger_depth"),
        ("max_force", 0.0, "max_force"),
        ("friction", -1.0, "friction"),
    ],
)
def test_invalid_specs_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(GripperSpec(), **{field: value})


def test_surface_gripper_needs_a_holding_force():
    with pytest.raises(ValueError, match="max_holding_force"):
        grippers.vacuum_cup(max_holding_force=0.0)


def test_gripper_geometry_is_arrays_and_stacks_by_kind():
    import jax.numpy as jnp

    from jaxgrasp.grippers import GripperGeometry, barrett_hand, pr2_gripper

    narrow = pr2_gripper(name="narrow", max_width=0.05)
    geometry = GripperGeometry.stack([pr2_gripper(), narrow])
    assert geometry.batch_shape == (2,)
    assert geometry.palm_size.shape == (2, 3)
    np.testing.assert_allclose(geometry.max_width, [0.09, 0.05])
    assert geometry.max_width.dtype == jnp.float32
    with pytest.raises(ValueError, match="specs"):
        GripperGeometry.stack([pr2_gripper(), barrett_hand()])


def test_open_hand_box_corners_match_the_numpy_reference():
    import jax

    from jaxgrasp.grippers import GripperGeometry, box_corners, open_hand_box, pr2_gripper

    spec = pr2_gripper()
    opening = np.array([0.02, 0.05, 0.09], np.float32)
    corners = jax.jit(lambda g, w: box_corners(*open_hand_box(g, w)))(
        GripperGeometry.of(spec), opening)
    for k, w in enumerate(opening):  # reference: the box written out by hand
        half_x = max(w / 2 + spec.finger_thickness, spec.palm_size[0] / 2)
        half_y = max(spec.pad_width, spec.palm_size[1]) / 2
        tip = spec.pad_height / 2
        back = tip - spec.finger_depth - spec.palm_size[2]
        expected = [[sx * half_x, sy * half_y, tip if sz > 0 else back]
                    for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        np.testing.assert_allclose(corners[k], expected, atol=1e-6)
    batched = jax.vmap(lambda g: box_corners(*open_hand_box(g, opening)))(
        GripperGeometry.stack([spec, spec]))
    np.testing.assert_allclose(batched[1], corners, atol=1e-6)


def test_the_gripper_stored_in_a_grasps_file_reads_back(tmp_path):
    import json

    import jax.numpy as jnp

    from jaxgrasp import io
    from jaxgrasp.types import Grasps

    g = Grasps(position=jnp.zeros((2, 3)), quaternion=jnp.tile(jnp.array([1.0, 0, 0, 0]), (2, 1)),
               width=jnp.full(2, 0.05), score=jnp.ones(2), valid=jnp.ones(2, bool))
    wide = dataclasses.replace(grippers.barrett_hand(), name="wide", max_width=0.25)
    path = tmp_path / "grasps.json"
    io.write_grasps_json(path, g, gripper=wide)
    assert io.read_grasps_gripper(path) == wide
    io.write_grasps_json(path, g)
    assert io.read_grasps_gripper(path) is None
    io.write_grasps_json(path, g, gripper=wide)
    doc = json.loads(path.read_text())
    del doc["gripper"]["finger_length"]
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="grasps.json.*'gripper'.*missing required.*"
                                         "'finger_length'"):
        io.read_grasps_gripper(path)


@pytest.mark.parametrize("name", ["pr2", "barrett"])
def test_open_hand_corners_match_the_simulators_hand(name):
    """The pure hand model (planners) against the MuJoCo gripper's geoms (sim), both kinds,
    under jit and vmap over grippers."""
    import jax

    from jaxgrasp.grippers import GripperGeometry, open_hand_corners
    from jaxgrasp.sim.config import SimConfig
    from jaxgrasp.sim.grippers_mjcf import hand_corners

    sim = SimConfig()
    base = load_gripper(name)
    other = dataclasses.replace(base, name=f"{name}_2", max_width=base.max_width * 0.9,
                                finger_thickness=base.finger_thickness * 1.3)
    width = np.array([0.0, 0.3, 0.6, 0.95]) * other.max_width
    fingers = (None if base.kind == GripperKind.PARALLEL_JAW
               else np.array([[0.0], [0.4], [1.2], [1.7]], np.float32))
    fn = jax.jit(jax.vmap(
        lambda geometry: open_hand_corners(geometry, width, fingers=fingers, kind=base.kind,
                                           finger_clearance=sim.finger_clearance,
                                           pregrasp_offset=sim.pregrasp_offset)))
    at_grasp, at_pregrasp = fn(GripperGeometry.stack([base, other]))
    for i, spec in enumerate((base, other)):
        ref_grasp, ref_pregrasp = hand_corners(width, fingers, gripper=spec)
        np.testing.assert_allclose(at_grasp[i], ref_grasp, atol=1e-6)
        np.testing.assert_allclose(at_pregrasp[i], ref_pregrasp, atol=1e-6)


def test_open_hand_corners_names_an_unmodelled_kind():
    from jaxgrasp.grippers import GripperGeometry, open_hand_corners, vacuum_cup

    with pytest.raises(ValueError, match="kind"):
        open_hand_corners(GripperGeometry.of(vacuum_cup()), np.zeros(2), kind="vacuum",
                          finger_clearance=0.01, pregrasp_offset=0.05)
