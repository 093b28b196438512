"""Tests of gradient tuning (jaxgrasp.compose.tune and the planners' tuning modules)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxgrasp.compose import tune as tn
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial import tuning as industrial_tuning
from jaxgrasp.planners.planar_slices import tuning as planar_tuning
from jaxgrasp.planners.quadtree import tuning as quadtree_tuning
from jaxgrasp.planners.templates import tuning as templates_tuning

S, K = 12, 6


def planner_of(name: str) -> protocol.Planner:
    entry = protocol.get_planner(name)
    return entry.make(entry.default_config(K))


# ----------------------------------------------------------------------------- references


def ref_scene_objective(scores, valid, success, temperature):
    """NumPy reference of tn.scene_objective."""
    ok = valid & np.isfinite(scores)
    if not ok.any():
        return 0.0
    s = scores[ok].astype(np.float64)
    std = s.std()
    z = (s - s.mean()) / std if std ** 2 > 1e-12 else np.zeros_like(s)
    p = np.exp(z / temperature - np.max(z / temperature))
    p /= p.sum()
    return float(np.sum(p * success[ok]))


def ref_planar_scores(weights, f):
    theta = np.asarray(weights["theta"], np.float64)
    scale = max(float(weights["discount_scale"]), 1e-6)
    planar, delta, ex = (np.asarray(a, np.float64) for a in f)
    ex = ex.astype(bool)
    terms = np.where(ex, (planar @ theta) / (1 + np.where(ex, delta, 0) / scale), 0.0)
    return terms.sum(-1)


# ----------------------------------------------------------------------------- synthetic data


def planar_features(key, num=S):
    k1, k2, k3 = jax.random.split(key, 3)
    m = 7
    return planar_tuning.PairFeatures(
        planar=jax.random.uniform(k1, (num, K, m, 3)),
        delta=0.02 * jax.random.uniform(k2, (num, K, m)),
        exists=jax.random.uniform(k3, (num, K, m)) > 0.2)


def quadtree_features(key, num=S):
    k1, k2, k3 = jax.random.split(key, 3)
    return quadtree_tuning.CostFeatures(
        sigma_g=0.7 * jax.random.uniform(k1, (num, K)),
        theta_n=0.5 * jax.random.uniform(k2, (num, K)),
        d_cm=jax.random.uniform(k3, (num, K)))


def templates_features(key, num=S, p=4):
    ks = jax.random.split(key, 4)
    w = len(templates_tuning.DISTANCE_WEIGHTS["B"])
    scale = jnp.array([0.3, 0.2, 0.2, 0.2, 0.001])
    return templates_tuning.MatchFeatures(
        sigma=jax.random.uniform(ks[0], (num, K, w)) * scale[None, None, :],
        beta=jax.random.uniform(ks[1], (num, K, p, w)) * scale[None, None, None, :],
        gamma=jax.random.uniform(ks[2], (num, K, p, w)) * scale[None, None, None, :],
        owned=jax.random.uniform(ks[3], (num, K, p)) > 0.5)


def industrial_features(key, num=S):
    k1, k2 = jax.random.split(key)
    return industrial_tuning.PostFeatures(raw=jax.random.uniform(k1, (num, K)),
                                          gripper=jax.random.randint(k2, (num, K), 0, 5))


FEATURES = {"planar_slices": planar_features, "quadtree": quadtree_features,
            "templates": templates_features, "industrial": industrial_features}


def synthetic(name, key, num=S):
    k1, k2, k3 = jax.random.split(key, 3)
    features = FEATURES[name](k1, num)
    valid = jax.random.uniform(k2, (num, K)) > 0.25
    valid = valid.at[0].set(False).at[1].set(jnp.arange(K) == 2)  # empty and single sets
    success = (jax.random.uniform(k3, (num, K)) > 0.5).astype(jnp.float32)
    return tn.CandidateSet(features=features, valid=valid), success


# ----------------------------------------------------------------------------- kernels


def test_scene_objective_matches_reference_jit_vmap():
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(10, K)).astype(np.float32)
    scores[3] = 1.5  # ties
    valid = rng.random((10, K)) > 0.3
    valid[0] = False
    valid[1] = np.arange(K) == 4
    success = (rng.random((10, K)) > 0.5).astype(np.float32)
    want = np.array([ref_scene_objective(s, v, y, 0.3) for s, v, y in zip(scores, valid,
                                                                            success)])
    fn = jax.jit(jax.vmap(lambda s, v, y: tn.scene_objective(s, v, y, temperature=0.3)))
    np.testing.assert_allclose(np.asarray(fn(scores, valid, success)), want, atol=1e-5)
    one = tn.scene_objective(jnp.asarray(scores[5]), jnp.asarray(valid[5]),
                             jnp.asarray(success[5]), temperature=0.3)
    np.testing.assert_allclose(float(one), want[5], atol=1e-5)
    grads = jax.vmap(jax.grad(lambda s, v, y: tn.scene_objective(s, v, y, temperature=0.3)))(
        jnp.asarray(scores), jnp.asarray(valid), jnp.asarray(success))
    assert np.all(np.isfinite(np.asarray(grads)))
    assert np.all(np.asarray(grads)[0] == 0) and np.all(np.asarray(grads)[1] == 0)


def test_planar_scores_match_reference_jit_vmap():
    f = planar_features(jax.random.key(1), num=3)
    w = {"theta": jnp.array([1.0, 2.0, 0.5]), "discount_scale": jnp.float32(0.01)}
    want = ref_planar_scores(w, f)
    got = jax.jit(jax.vmap(lambda x: planar_tuning.candidate_scores(w, x)))(f)
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(planar_tuning.candidate_scores(w, f)), want,
                               rtol=1e-5)


def test_quadtree_industrial_templates_scores_match_reference():
    q = quadtree_features(jax.random.key(2), num=2)
    wq = {"a": jnp.float32(0.5), "b": jnp.float32(2.0), "c": jnp.float32(0.3)}
    want = -(0.5 * np.asarray(q.sigma_g) + 2.0 * np.asarray(q.theta_n) + 0.3 * np.asarray(q.d_cm))
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(
        lambda x: quadtree_tuning.candidate_scores(wq, x)))(q)), want, rtol=1e-5)
    i = industrial_features(jax.random.key(3), num=2)
    wi = {"task_weights": jnp.array([1.0, 0.9, 0.5, 0.4, 0.8])}
    want = np.asarray(i.raw) * np.asarray(wi["task_weights"])[np.asarray(i.gripper)]
    np.testing.assert_allclose(np.asarray(jax.vmap(
        lambda x: industrial_tuning.candidate_scores(wi, x))(i)), want, rtol=1e-6)
    t = templates_features(jax.random.key(4), num=2)
    wt = templates_tuning.tunable(planner_of("templates").init_params())
    w = np.array([float(wt[k]) for k in templates_tuning.DISTANCE_WEIGHTS["B"]])
    sigma = np.asarray(t.sigma) @ w

    def min_owned(phi):
        d = np.where(np.asarray(t.owned), np.asarray(phi) @ w, np.inf)
        return d.min(-1)

    def factor(x, k):
        return np.where(np.isfinite(x), np.maximum(1 - np.exp(-k * np.where(
            np.isfinite(x), x, 0) ** 2), 1e-4), 1.0)

    m = sigma / (factor(min_owned(t.beta), float(wt["k1"]))
                 * factor(min_owned(t.gamma), float(wt["k2"])))
    got = jax.jit(jax.vmap(lambda x: templates_tuning.candidate_scores(wt, x, distance="B")))(t)
    np.testing.assert_allclose(np.asarray(got), -m, rtol=1e-4)


# ----------------------------------------------------------------------------- gradients


@pytest.mark.parametrize("name", ["planar_slices", "quadtree", "templates", "industrial"])
def test_objective_gradient_matches_central_differences(name):
    planner = planner_of(name)
    spec = tn.tuning_spec(planner)
    data, success = synthetic(name, jax.random.key(5))
    anchor = spec.tunable(planner.init_params())
    # a point away from the anchor, so the regulariser's gradient is not zero
    weights = {k: v * 1.1 + 0.05 for k, v in anchor.items()}

    def loss(w):
        return tn.objective(spec, w, anchor, data.features, data.valid, success,
                            temperature=0.5, regularization=0.1)[0]

    grad = jax.jit(jax.grad(loss))(weights)
    for k, v in weights.items():
        flat = np.asarray(v, np.float64).ravel()
        g = np.asarray(grad[k]).ravel()
        assert np.all(np.isfinite(g)), k
        for i in range(flat.size):
            h = 1e-3 * max(abs(flat[i]), 1.0)

            def at(x, i=i, k=k, flat=flat, v=v):
                arr = flat.copy()
                arr[i] = x
                return float(loss({**weights, k: jnp.asarray(arr.reshape(np.shape(v)),
                                                              jnp.float32)}))

            fd = (at(flat[i] + h) - at(flat[i] - h)) / (2 * h)
            np.testing.assert_allclose(g[i], fd, rtol=0.05, atol=2e-4, err_msg=f"{k}[{i}]")


def test_gradients_finite_without_candidates():
    planner = planner_of("planar_slices")
    spec = tn.tuning_spec(planner)
    data, success = synthetic("planar_slices", jax.random.key(6))
    valid = jnp.zeros_like(data.valid)
    anchor = spec.tunable(planner.init_params())
    grad = jax.grad(lambda w: tn.objective(spec, w, anchor, data.features, valid, success,
                                           temperature=0.3, regularization=0.0)[0])(anchor)
    assert all(np.all(np.asarray(g) == 0) for g in grad.values())


# ----------------------------------------------------------------------------- tune


def bad_weight_set(num=48, seed=7):
    """Synthetic planar_slices candidates whose successes follow the paper's ranking.

    Feature 0 is noise that never predicts success; features 1 and 2 are what the paper's
    theta = (1, 1, 1) reads. Success = the candidate is the best under the paper's J_G.
    """
    planner = planner_of("planar_slices")
    spec = tn.tuning_spec(planner)
    features = planar_features(jax.random.key(seed), num)
    paper = spec.tunable(planner.init_params())
    scores = jax.vmap(lambda f: spec.scores(paper, f))(features)
    valid = jnp.ones((num, K), bool)
    success = (scores == jnp.max(scores, -1, keepdims=True)).astype(jnp.float32)
    return planner, spec, tn.CandidateSet(features=features, valid=valid), success


def test_bad_weight_recovered_by_tuning():
    planner, spec, data, success = bad_weight_set()
    paper = planner.init_params()
    bad = paper.replace(theta=paper.theta.at[0].multiply(10.0))
    top = lambda p: float(jnp.mean(tn.top_success(spec, spec.tunable(p), data.features,  # noqa: E731
                                                   data.valid, success)))
    assert top(paper) == 1.0 and top(bad) <= 0.8
    tuned, history = tn.tune(planner, bad, data, success, steps=150, key=jax.random.key(0),
                             optimizer=optax.adam(0.1), regularization=0.0,
                             validation_fraction=0.25, patience=30, temperature=0.3)
    # no pull towards the paper's weights (regularization 0): the outcomes alone fix it
    assert top(tuned) >= 0.9 and top(tuned) >= top(bad) + 0.1
    assert history.val_top_success.max() >= history.val_top_success[0]
    assert float(tuned.theta[0]) < float(bad.theta[0])
    assert np.all(np.isfinite(history.loss))


def test_tune_deterministic_for_a_key():
    planner, spec, data, success = bad_weight_set(num=24, seed=8)
    start = planner.init_params()
    start = start.replace(theta=start.theta.at[0].multiply(5.0))
    run = lambda key: tn.tune(planner, start, data, success, steps=20, key=key,  # noqa: E731
                              eval_every=2)
    a, ha = run(jax.random.key(1))
    b, hb = run(jax.random.key(1))
    np.testing.assert_array_equal(np.asarray(a.theta), np.asarray(b.theta))
    np.testing.assert_array_equal(ha.loss, hb.loss)
    assert ha.best_step == hb.best_step


def test_early_stopping_and_refresh():
    planner, spec, data, success = bad_weight_set(num=16, seed=9)
    calls = []

    def refresh(params, key):
        calls.append(params)
        return data, success

    _, history = tn.tune(planner, planner.init_params(), data, success, steps=200,
                         key=jax.random.key(2), eval_every=1, patience=3, refresh=refresh,
                         refresh_every=2)
    assert history.stopped_early and len(history.step) < 200
    assert len(calls) == len(history.refreshes) > 0


def test_tune_bad_arguments_named():
    planner, spec, data, success = bad_weight_set(num=8, seed=10)
    with pytest.raises(ValueError, match="steps"):
        tn.tune(planner, planner.init_params(), data, success, steps=0, key=jax.random.key(0))
    with pytest.raises(ValueError, match="outcomes"):
        tn.tune(planner, planner.init_params(), data, success[:, :2], steps=1,
                key=jax.random.key(0))
    with pytest.raises(ValueError, match="planner"):
        tn.tuning_spec(planner_of("pca"))


# ----------------------------------------------------------------------------- YAML


def test_weights_yaml_round_trip(tmp_path):
    planner = planner_of("quadtree")
    params = planner.init_params()
    tuned = params.replace(a=jnp.float32(0.25))
    path = tn.save_weights(tmp_path / "w.yaml", planner, tuned, metadata={"steps": 3})
    name, weights = tn.load_weights(path)
    assert name == "quadtree" and float(weights["a"]) == 0.25
    back = tn.apply_weights(planner, params, path)
    assert float(back.a) == 0.25 and float(back.b) == float(params.b)
    with pytest.raises(ValueError, match="params"):
        tn.apply_weights(planner_of("planar_slices"), planner_of("planar_slices").init_params(),
                         path)
    (tmp_path / "bad.yaml").write_text("format_version: 99\nplanner: quadtree\nweights: {}\n")
    with pytest.raises(ValueError, match="format_version"):
        tn.load_weights(tmp_path / "bad.yaml")
