"""GripperSpec defaults, YAML configs and validation."""

import dataclasses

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
