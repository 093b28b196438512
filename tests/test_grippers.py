"""GripperSpec defaults, YAML configs and validation."""

import dataclasses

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


def test_yaml_override_and_bad_keys(tmp_path):
    p = tmp_path / "wide.yaml"
    p.write_text(yaml.safe_dump({"kind": "parallel_jaw", "max_width": 0.12}))
    spec = load_gripper(p)
    assert spec.max_width == 0.12 and spec.name == "wide"
    assert spec.finger_depth == GripperSpec().finger_depth
    p.write_text(yaml.safe_dump({"kind": "parallel_jaw", "stroke": 0.12}))
    with pytest.raises(ValueError, match="unknown keys \\['stroke'\\]"):
        load_gripper(p)
    p.write_text(yaml.safe_dump({"kind": "tentacle"}))
    with pytest.raises(ValueError, match="unknown kind 'tentacle'"):
        load_gripper(p)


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
