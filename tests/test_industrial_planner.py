"""Seed 003 post-processing, ranked list, CLI, label CSVs and the example families."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.compose import labels as examples
from jaxgrasp.planners.industrial import features, planner, rbf, rules, surfaces
from jaxgrasp.types import Status

YAML = "configs/objects/valve_housing.yaml"


def constant_net(level_output: int = 0, m: int = 4) -> rbf.RBFParams:
    """A network whose output is one-hot at ``level_output`` (0 = optimum) everywhere."""
    bias = np.zeros(5, np.float32)
    bias[level_output] = 1.0
    return rbf.RBFParams(jnp.zeros((m, 12)), jnp.zeros((m,)), jnp.zeros((m, 5)),
                         jnp.asarray(bias), jnp.zeros((m,), bool))


@pytest.fixture(scope="module")
def valve():
    return surfaces.load_object_yaml(YAML)


def test_high_precision_weights_reorder(valve):
    nets = {c: constant_net() for c in rules.GRIPPER_CLASSES}
    plain = planner.rank_grasps(valve, nets, task="none")
    precise = planner.rank_grasps(valve, nets, task="high_precision")
    assert len(plain) == len(precise) == len(rules.potential_grasps(valve))
    assert {r.judgement for r in plain} == {"optimum"}
    order = [r.gripper for r in precise]
    first_surface = order.index("magnetic")
    assert all(g in ("two_jaw", "three_jaw", "expandable") for g in order[:first_surface])
    assert order.index("expandable") < first_surface
    weights = {r.gripper: r.weighted_score / r.score for r in precise}
    assert weights == pytest.approx({"two_jaw": 1.0, "three_jaw": 1.0, "expandable": 0.8,
                                     "magnetic": 0.5, "vacuum": 0.5})


def test_plan_jit_fixed_shapes_and_status(valve):
    grasps = rules.potential_grasps(valve)
    nets = {"two_jaw": constant_net(0), "magnetic": constant_net(4)}
    params = planner.make_params(nets, task="none")
    inputs = planner.PlannerInputs(features.pack_grasps(grasps, num_grasps=64),
                                   features.object_context(valve))
    cfg = planner.PlannerConfig(num_grasps=16)
    plan = jax.jit(planner.plan, static_argnames="config")
    result = plan(params, inputs, config=cfg, key=jax.random.key(0))
    assert result.grasps.score.shape == (16,) and int(result.status) == Status.OK
    scores = np.asarray(result.grasps.score)[np.asarray(result.grasps.valid)]
    assert np.all(np.diff(scores) <= 1e-7)
    kinds = np.asarray(result.info["gripper"])[np.asarray(result.grasps.valid)]
    assert set(kinds.tolist()) <= {0, 2}  # only classes with a network
    assert int(np.asarray(result.info["level"])[0]) == 8
    empty = params._replace(has_network=jnp.zeros(5, bool))  # same shapes: no recompile
    none = plan(empty, inputs, config=cfg, key=jax.random.key(0))
    assert int(none.status) == Status.NO_GRASP_FOUND and not np.any(none.grasps.valid)
    with pytest.raises(ValueError, match="task"):
        planner.make_params(nets, task="fast")


def test_cli_prints_ranked_list(tmp_path, capsys):
    from jaxgrasp.cli import main

    for c in rules.GRIPPER_CLASSES:
        rbf.save_network(tmp_path / f"{c}.npz", constant_net(0 if c == "two_jaw" else 2),
                         gripper=c)
    code = main(["industrial", "--object", YAML, "--networks", str(tmp_path), "--task",
                 "high_precision", "--top", "5", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 0
    lines = out.strip().splitlines()
    rows = [ln for ln in lines if ln.split()[0].isdigit()]
    assert len(rows) == 5 and rows[0] == lines[2]
    assert "two_jaw" in lines[2] and "optimum" in lines[2]
    written = [ln for ln in lines if ln.startswith("wrote ")]
    assert len(written) == len(list((tmp_path / "out").glob("grasps_*.json"))) >= 4
    assert main(["industrial", "--object", YAML, "--networks", str(tmp_path / "none")]) == 2
    assert main(["industrial", "--object", YAML, "--networks", str(tmp_path), "--task",
                 "x"]) == 2


def test_labels_csv_roundtrip_and_errors(tmp_path):
    good = tmp_path / "labels.csv"
    good.write_text("# a comment\nexample_id,gripper,label\nbox_a/two_jaw/1-3,two_jaw,good\n"
                    "box_a/magnetic/5,magnetic,good-optimum\n")
    labels = examples.load_labels_csv(good)
    assert labels == {("box_a/two_jaw/1-3", "two_jaw"): 6, ("box_a/magnetic/5", "magnetic"): 7}
    out = examples.write_labels_csv(tmp_path / "sub" / "copy.csv", labels)
    assert examples.load_labels_csv(out) == labels
    cases = {
        "id,gripper,label\nx,two_jaw,good\n": "columns",
        "example_id,gripper,label\nx,robot,good\n": "line 2: unknown gripper",
        "example_id,gripper,label\nx,two_jaw,great\n": "line 2: .*unknown judgement",
        "example_id,gripper,label\nx,two_jaw,good\nx,two_jaw,bad\n": "line 3: duplicate",
        "example_id,gripper,label\n,two_jaw,good\n": "empty example_id",
        "example_id,gripper,label\n": "no labels",
    }
    for i, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.csv"
        path.write_text(text)
        with pytest.raises(ValueError, match=message):
            examples.load_labels_csv(path)
    with pytest.raises(FileNotFoundError):
        examples.load_labels_csv(tmp_path / "missing.csv")


def test_binning():
    got = [examples.bin_success_rate(r) for r in (1.0, 0.9, 0.8, 0.5, 0.3, 0.1)]
    assert got == ["optimum", "optimum", "good", "quite_good", "acceptable", "bad"]
    with pytest.raises(ValueError):
        examples.bin_success_rate(float("nan"))


def test_example_families_counts():
    objs = examples.example_objects(families=("prism",))
    assert len(objs) == 32
    exs = examples.build_examples(objs)
    two_jaw = [e for e in exs if e.gripper == "two_jaw"]
    assert len(two_jaw) == examples.PAPER_COUNTS["prism"]
    assert len({e.example_id for e in exs}) == len(exs)
    assert all(len(e.parameters) == 12 for e in exs)
    hc = examples.hollow_cylinder_object(0.04, 0.02, 0.08, axis="horizontal")
    labels = {(g.gripper, g.label) for g in rules.potential_grasps(hc.description)}
    assert {("two_jaw", "1-1"), ("two_jaw", "2-2"), ("two_jaw", "1-2"), ("two_jaw", "3-4"),
            ("three_jaw", "1"), ("expandable", "2")} <= labels


def test_yaml_defaults_match_dataclasses():
    cfg = planner.load_planner_config("configs/planners/industrial.yaml")
    assert cfg["rules"] == rules.RuleConfig()
    for task, weights in cfg["task_weights"].items():
        assert tuple(weights[c] for c in rules.GRIPPER_CLASSES) == planner.TASK_WEIGHTS[task]
    common = cfg["training"]["common"]
    defaults = rbf.TrainConfig()
    assert all(getattr(defaults, k) == v for k, v in common.items())
    assert cfg["training"]["two_jaw"] == {"error_goal": 4.0, "max_neurons": 250}
    assert (defaults.error_goal, defaults.max_neurons) == (4.0, 250)
