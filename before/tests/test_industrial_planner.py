"""Seed 003 post-processing, ranked list, CLI, label CSVs and the example families."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.compose import labels as examples
from jaxgrasp.grippers import pr2_gripper
from jaxgrasp.planners import industrial as package
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial import config, planner, rbf, rules, surfaces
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
    nets = {"two_jaw": constant_net(0), "magnetic": constant_net(4)}
    params = config.make_params(nets, task="none")
    cfg = config.IndustrialConfig(num_grasps=16)
    industrial = planner.make_industrial(cfg)
    inputs = industrial.prepare(valve, gripper=None)
    assert inputs.batch_shape == () and inputs.executable.shape == (64,)  # 41 -> bucket 64
    plan = jax.jit(industrial.plan)
    result = plan(params, inputs, jax.random.key(0))
    assert result.grasps.score.shape == (16,) and int(result.status) == Status.OK
    judged = np.asarray(result.info["judged"])
    scores = np.asarray(result.grasps.score)[judged]
    assert np.all(np.diff(scores) <= 1e-7)
    kinds = np.asarray(result.info["gripper"])[judged]
    assert set(kinds.tolist()) <= {0, 2}  # only classes with a network
    assert int(np.asarray(result.info["level"])[0]) == 8
    # valid = judged and executable; the grasp is the hand pose of prepare
    valid = np.asarray(result.grasps.valid)
    np.testing.assert_array_equal(valid, judged & np.asarray(result.info["executable"]))
    idx = np.asarray(result.info["index"])
    np.testing.assert_allclose(result.grasps.position[valid],
                               np.asarray(inputs.pose_position)[idx][valid])
    empty = params._replace(has_network=jnp.zeros(5, bool))  # same shapes: no recompile
    none = plan(empty, inputs, jax.random.key(0))
    assert int(none.status) == Status.NO_GRASP_FOUND and not np.any(none.grasps.valid)
    assert plan._cache_size() == 1
    with pytest.raises(ValueError, match="task"):
        config.make_params(nets, task="fast")


def test_planner_protocol_batches_and_does_not_recompile(valve):
    """A same-shaped batch, a new hand of the same kind, new params: one compile each shape."""
    industrial = planner.make_industrial(config.IndustrialConfig(num_grasps=8))
    assert planner.make_industrial(config.IndustrialConfig(num_grasps=8)) is industrial
    params = config.make_params({c: constant_net(1) for c in rules.GRIPPER_CLASSES})
    run = protocol.batched(industrial)
    key = jax.random.key(1)
    one = run(params, industrial.prepare(valve, gripper=None), key)
    batch = industrial.prepare([valve, valve], gripper=None)
    assert batch.batch_shape == (2,)
    both = run(params, batch, key)
    for i in range(2):  # the batch equals the single call
        np.testing.assert_allclose(both.grasps.position[i], one.grasps.position, atol=1e-6)
        np.testing.assert_array_equal(both.grasps.valid[i], one.grasps.valid)
    run(params, industrial.prepare([valve, valve], gripper=pr2_gripper()), key)
    size = run._cache_size()  # two shapes: all classes (bucket 64), two-jaw only (32)
    run(params, industrial.prepare([valve, valve], gripper=None), key)  # same shapes
    wide = pr2_gripper(name="pr2_long", max_width=0.2, finger_depth=0.1)  # same kind, new hand
    pr2_only = run(params, industrial.prepare([valve, valve], gripper=wide), key)
    run(params._replace(task_weights=params.task_weights * 0.5), batch, key)
    assert run._cache_size() == size == 3  # and the single part of the first call
    # a parallel jaw only: two-jaw grasps only; the wide hand performs the 114 mm grasp
    # 3-15 across the flange (deep in, from above) that the PR2 (90 mm, 45 mm fingers) cannot
    assert set(np.asarray(pr2_only.info["gripper"])[np.asarray(pr2_only.info["judged"])]
               .tolist()) == {0}
    nets = {"two_jaw": constant_net(0)}
    by_hand = {h: {r.surfaces: r.pose.executable for r in planner.rank_grasps(
        valve, nets, gripper=h)} for h in (None, wide)}
    assert by_hand[None]["3-15"] is False and by_hand[wide]["3-15"] is True


def test_plan_is_differentiable_in_the_weights(valve):
    industrial = planner.make_industrial(config.IndustrialConfig(num_grasps=8))
    inputs = industrial.prepare(valve, gripper=None)
    params = config.packaged_params(task="high_precision")

    def total(p):
        r = industrial.plan(p, inputs, jax.random.key(0))
        return jnp.sum(jnp.where(r.grasps.valid, r.grasps.score, 0.0))

    grad = jax.jit(jax.grad(total, allow_int=True))(params)  # the masks are bool leaves
    leaves = [g for g in jax.tree.leaves(grad) if jnp.issubdtype(g.dtype, jnp.floating)]
    assert len(leaves) == 5 * 4 + 1 and all(np.all(np.isfinite(np.asarray(g))) for g in leaves)
    assert float(jnp.abs(grad.task_weights).sum()) > 0
    assert float(jnp.abs(grad.networks[0].weights).sum()) > 0  # two-jaw network


def test_plan_part_and_prepare_errors(valve):
    result = package.plan_part("industrial", valve, gripper=None, key=jax.random.key(0),
                               num_grasps=4)
    assert result.grasps.valid.shape == (4,) and int(result.status) == Status.OK
    industrial = planner.make_industrial(config.IndustrialConfig())
    with pytest.raises(ValueError, match="part"):
        industrial.prepare("valve", gripper=None)
    with pytest.raises(ValueError, match="gripper"):
        industrial.prepare(valve, gripper="pr2")
    with pytest.raises(ValueError, match="name"):
        package.plan_part("pca", valve, gripper=None, key=jax.random.key(0))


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
    cfg = config.load_planner_config("configs/planners/industrial.yaml")
    assert cfg["rules"] == rules.RuleConfig()
    for task, weights in cfg["task_weights"].items():
        assert tuple(weights[c] for c in rules.GRIPPER_CLASSES) == config.TASK_WEIGHTS[task]
    common = cfg["training"]["common"]
    defaults = rbf.TrainConfig()
    assert all(getattr(defaults, k) == v for k, v in common.items())
    assert cfg["training"]["two_jaw"] == {"error_goal": 4.0, "max_neurons": 250}
    assert (defaults.error_goal, defaults.max_neurons) == (4.0, 250)
