"""The checkout settings: the YAML pins every planar_slices setting the robot plans with."""

import dataclasses

import pytest

from jaxgrasp.checkout.config import CheckoutConfig
from jaxgrasp.planners.planar_slices import PlanarSlicesConfig


def test_yaml_pins_every_planar_slices_field():
    config = CheckoutConfig.from_yaml()
    pinned = dict(config.planner_settings["config"])
    fields = {f.name for f in dataclasses.fields(PlanarSlicesConfig)}
    assert set(pinned) == fields - {"num_grasps"}
    planner_config, params = config.planner_config()
    assert planner_config.num_grasps == config.num_grasps
    for name, value in pinned.items():
        got = getattr(planner_config, name)
        assert (tuple(got) if isinstance(got, tuple) else got) == (
            tuple(value) if isinstance(value, (list, tuple)) else value), name
    assert params.theta.shape == (3,)
    assert config.as_dict()["planner_settings"]["config"]["nms_pool"] == pinned["nms_pool"]


def test_unpinned_default_uses_the_planner_defaults():
    assert CheckoutConfig().planner_config() is None


@pytest.mark.parametrize("settings, match", [
    ({"config": {"no_such_field": 1}}, "unknown keys"),
    ({"params": {"gamma": 1.0}}, "unknown keys"),
    ({"config": {"num_grasps": 8}}, "num_grasps"),
    ({"other": {}}, "keys 'config' and 'params'"),
])
def test_bad_pinned_settings_are_named(settings, match):
    with pytest.raises(ValueError, match=match):
        CheckoutConfig(planner_settings=settings)


def test_pinning_another_planner_is_refused():
    with pytest.raises(ValueError, match="only planar_slices"):
        CheckoutConfig(planner="pca", planner_settings={"config": {}})
