"""Seed 003 RBF networks: forward pass against NumPy, decoding, growing, training, files."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_industrial import rbf_forward_np

from jaxgrasp.planners.industrial import rbf


def random_net(rng, m=7, d=12, active=5):
    return rbf.RBFParams(
        centres=jnp.asarray(rng.uniform(size=(m, d)), jnp.float32),
        log_spread=jnp.asarray(np.log(rng.uniform(0.3, 1.0, m)), jnp.float32),
        weights=jnp.asarray(rng.normal(size=(m, 5)), jnp.float32),
        bias=jnp.asarray(rng.normal(size=5), jnp.float32),
        active=jnp.asarray(np.arange(m) < active))


def test_forward_matches_numpy_jit_vmap():
    rng = np.random.default_rng(0)
    net = random_net(rng)
    x = rng.uniform(size=(6, 12)).astype(np.float32)
    ref = rbf_forward_np(*(np.asarray(a) for a in net), x)
    eager = np.stack([np.asarray(rbf.rbf_forward(net, jnp.asarray(p))) for p in x])
    batched = jax.jit(jax.vmap(rbf.rbf_forward, in_axes=(None, 0)))(net, jnp.asarray(x))
    np.testing.assert_allclose(eager, ref, atol=1e-5)
    np.testing.assert_allclose(batched, ref, atol=1e-5)


def test_decode_levels():
    out = lambda *v: jnp.asarray(v, jnp.float32)
    assert int(rbf.decode(out(1, 0, 0, 0, 0))) == 8  # optimum
    assert int(rbf.decode(out(0.9, 0.8, 0, 0, 0))) == 7  # good-optimum
    assert int(rbf.decode(out(0, 0, 0, 0.2, 1.0))) == 0  # bad
    assert int(rbf.decode(out(0, 0, 0.7, 0.6, 0))) == 3  # acceptable-quite good
    assert int(rbf.decode(out(0.9, 0, 0.8, 0, 0))) == 8  # non-adjacent: the strongest
    assert rbf.JUDGEMENTS[7] == "good-optimum"
    assert rbf.judgement_level("optimum-good") == 7 == rbf.judgement_level("good_optimum")
    np.testing.assert_array_equal(rbf.label_targets([8, 7, 0]),
                                  [[1, 0, 0, 0, 0], [1, 1, 0, 0, 0], [0, 0, 0, 0, 1]])
    with pytest.raises(ValueError, match="unknown judgement"):
        rbf.judgement_level("excellent")


def small_set(n=40, seed=1):
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, 12)).astype(np.float32)
    levels = (2 * np.clip((x[:, 0] * 5).astype(int), 0, 4)).astype(int)
    return x, levels


def test_growing_reaches_error_goal():
    x, levels = small_set()
    cfg = rbf.TrainConfig(max_neurons=40, error_goal=0.5, spread=0.5)
    params, sse = rbf.grow_network(x, rbf.label_targets(levels), config=cfg)
    assert sse <= 0.5
    assert 1 <= params.num_neurons <= 40
    # The first neuron sits on one of the training examples.
    assert np.any(np.all(np.isclose(x, np.asarray(params.centres[0])), axis=1))
    loose = rbf.TrainConfig(max_neurons=40, error_goal=1e9)
    params0, _ = rbf.grow_network(x, rbf.label_targets(levels), config=loose)
    assert params0.num_neurons == 0  # goal met before any neuron


def test_train_network_same_key_same_network_and_refinement():
    x, levels = small_set(40)
    cfg = rbf.TrainConfig(max_neurons=40, error_goal=0.5, refine_steps=30)
    a, report = rbf.train_network(jax.random.key(3), x, levels, config=cfg)
    b, _ = rbf.train_network(jax.random.key(3), x, levels, config=cfg)
    for u, v in zip(a, b):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    assert report.goal_reached and report.sse <= 0.5
    assert report.sse_refined <= report.sse + 1e-6
    assert report.training_set_size <= 40 and report.rounds >= 1
    _, pred, score = rbf.predict(a, jnp.asarray(x))
    seen = np.zeros(40, bool)
    assert np.mean(np.abs(np.asarray(pred) - levels) <= 1) > 0.5
    assert score.shape == (40,) and not seen.any()


def test_save_load_roundtrip(tmp_path):
    net = random_net(np.random.default_rng(2))
    path = rbf.save_network(tmp_path / "two_jaw.npz", net, gripper="two_jaw",
                            metadata={"neurons": 5})
    back, gripper, meta = rbf.load_network(path)
    assert gripper == "two_jaw" and meta == {"neurons": 5}
    for u, v in zip(net, back):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
    assert [p.name for p in tmp_path.iterdir()] == ["two_jaw.npz"]  # no temp file left
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a jaxgrasp RBF network"):
        rbf.load_network(bad)
    with pytest.raises(FileNotFoundError):
        rbf.load_network(tmp_path / "missing.npz")


def test_bad_training_input():
    with pytest.raises(ValueError, match="levels"):
        rbf.label_targets([9])
    with pytest.raises(ValueError, match="x must be"):
        rbf.train_network(jax.random.key(0), np.zeros((4, 12)), np.zeros(3, int))
    with pytest.raises(ValueError, match="max_neurons"):
        rbf.TrainConfig(max_neurons=0)


def test_growth_stops_at_the_goal_on_a_separable_toy_set():
    # two tight, well separated clusters per label: a few neurons separate them exactly
    rng = np.random.default_rng(1)
    centres = np.array([[0.1, 0.1], [0.9, 0.1], [0.1, 0.9], [0.9, 0.9]], np.float32)
    labels = np.array([8, 6, 2, 0])
    x = np.concatenate([c + 0.01 * rng.standard_normal((10, 2)) for c in centres])
    levels = np.repeat(labels, 10)
    targets = rbf.label_targets(levels)
    cfg = rbf.TrainConfig(max_neurons=40, error_goal=0.5, spread=0.2, ridge=1e-6)
    params, sse = rbf.grow_network(x.astype(np.float32), targets, config=cfg)
    n = params.num_neurons
    assert sse <= 0.5 and 1 <= n <= len(x) // 2
    # it stopped at the first neuron count that meets the goal
    fewer = rbf.TrainConfig(max_neurons=n - 1, error_goal=0.5, spread=0.2, ridge=1e-6)
    _, sse_fewer = rbf.grow_network(x.astype(np.float32), targets, config=fewer)
    assert sse_fewer > 0.5
    _, pred, _ = rbf.predict(params, jnp.asarray(x, jnp.float32))
    np.testing.assert_array_equal(np.asarray(pred), levels)


def test_growth_never_centres_two_neurons_on_one_input():
    # 6 distinct inputs, each repeated 5 times with its one label: at most 6 neurons, all on
    # distinct inputs, and the solve stays finite (a copied neuron made it singular)
    rng = np.random.default_rng(4)
    distinct = rng.uniform(size=(6, 3)).astype(np.float32)
    x = np.repeat(distinct, 5, axis=0)
    levels = np.repeat(np.array([0, 2, 4, 6, 8, 3]), 5)
    cfg = rbf.TrainConfig(max_neurons=30, error_goal=0.0, spread=0.05, ridge=1e-9)
    params, sse = rbf.grow_network(x, rbf.label_targets(levels), config=cfg)
    n = params.num_neurons
    assert 1 <= n <= 6 and np.isfinite(sse)
    centres = np.asarray(params.centres)[np.asarray(params.active)]
    assert len(np.unique(centres.round(6), axis=0)) == n
    _, pred, _ = rbf.predict(params, jnp.asarray(x))
    np.testing.assert_array_equal(np.asarray(pred), levels)


def test_growth_output_layer_matches_a_float64_lstsq_reference_at_a_wide_spread():
    # the output layer of the grown network is the ridge least squares on its centres,
    # solved here independently by np.linalg.lstsq on the augmented design matrix; at spread
    # 1.0 the float32 normal equations used before lost the fit (SSE 455 on magnetic)
    rng = np.random.default_rng(7)
    x = rng.uniform(size=(80, 6)).astype(np.float32)
    q = x[:, :3].mean(1)
    levels = np.minimum(np.floor(9 * q), 8).astype(int)
    targets = rbf.label_targets(levels)
    ridge, spread, m = 1e-6, 1.0, 60
    cfg = rbf.TrainConfig(max_neurons=m, error_goal=0.0, spread=spread, ridge=ridge)
    params, sse = rbf.grow_network(x, targets, config=cfg)
    k = params.num_neurons
    assert k == m  # goal 0: grows to the limit
    c = np.asarray(params.centres, np.float64)[:k]
    x64 = x.astype(np.float64)
    h = np.exp(-np.log(2) * ((x64[:, None] - c[None]) ** 2).sum(-1) / spread ** 2)
    phi = np.concatenate([h, np.ones((len(x), 1))], 1)
    scale = ((h * h).sum() + len(x)) / (m + 1)
    pen = np.sqrt(np.concatenate([np.full(k, ridge * scale), [1e-9 * scale]]))
    a = np.concatenate([phi, np.diag(pen)])
    b = np.concatenate([targets, np.zeros((k + 1, targets.shape[1]))])
    ref = np.linalg.lstsq(a, b, rcond=None)[0]
    ref_sse = float(((phi @ ref - targets) ** 2).sum())
    assert abs(sse - ref_sse) <= 1e-3 * max(ref_sse, 1.0)
    out = np.asarray(jax.jit(jax.vmap(rbf.rbf_forward, in_axes=(None, 0)))(params, x))
    np.testing.assert_allclose(out, phi @ ref, atol=2e-3)
    assert sse < 0.5 * float(((targets - targets.mean(0)) ** 2).sum())  # it fits at all


@pytest.mark.parametrize("steps", [30, 400])
def test_refinement_kept_only_if_the_pool_is_judged_no_worse(steps):
    x, levels = small_set(60)
    key = jax.random.key(4)
    grown, _ = rbf.train_network(key, x, levels,
                                 config=rbf.TrainConfig(max_neurons=20, error_goal=0.5,
                                                        refine_steps=0))
    out, report = rbf.train_network(key, x, levels,
                                    config=rbf.TrainConfig(max_neurons=20, error_goal=0.5,
                                                           refine_steps=steps,
                                                           learning_rate=0.05))

    def wrong(params):
        return int(np.sum(np.asarray(rbf.predict(params, jnp.asarray(x))[1]) != levels))

    assert isinstance(report.refined_kept, bool)
    assert wrong(out) <= wrong(grown)
    if not report.refined_kept:
        for u, v in zip(out, grown):
            np.testing.assert_array_equal(np.asarray(u), np.asarray(v))
