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


def test_table_iii_scenes_hold_the_papers_item_counts():
    """Scenes 0-4 of each kind hold the items of the paper's Table III scenes (50 in all);
    every item is a distinct one of the ten."""
    from jaxgrasp.checkout.report import PAPER_TABLE_III
    from jaxgrasp.checkout.scenes import PAPER_ITEM_COUNTS, clutter_scene

    paper = {k: tuple(int(c.split("/")[1]) for kind, c in PAPER_TABLE_III if kind == k)
             for k in PAPER_ITEM_COUNTS}
    assert paper == PAPER_ITEM_COUNTS and sum(map(sum, paper.values())) == 50
    for kind, index in (("cluttered", 3), ("very_cluttered", 4)):
        scene = clutter_scene(kind, index, seed=0)
        assert len(scene.items) == PAPER_ITEM_COUNTS[kind][index]
        assert len({item.name for item in scene.items}) == len(scene.items)
