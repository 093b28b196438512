"""Force closure and Ferrari-Canny epsilon against NumPy/scipy references, jit and vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from reference_metrics import epsilon_ref, force_closure_ref, wrenches_ref

from jaxgrasp.sim import metrics as M


def _pairs(rng, n):
    """Random contact pairs on a sphere (some antipodal, some not) with outward normals."""
    a = rng.normal(size=(n, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = -a + rng.normal(0, 0.4, (n, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    p1, p2 = 0.05 * a, 0.05 * b
    n1 = a + rng.normal(0, 0.1, (n, 3))
    n2 = b + rng.normal(0, 0.1, (n, 3))
    return p1, n1, p2, n2


@pytest.mark.parametrize("use_abs", [True, False])
def test_force_closure_matches_reference(use_abs):
    rng = np.random.default_rng(0)
    p1, n1, p2, n2 = _pairs(rng, 200)
    n2[:20] *= -1  # wrongly oriented normals
    for mu in (0.2, 0.5, 1.0):
        got = np.asarray(M.force_closure(jnp.asarray(p1), jnp.asarray(n1), jnp.asarray(p2),
                                         jnp.asarray(n2), mu=mu, use_abs_value=use_abs))
        ref = np.array([force_closure_ref(*row, mu, use_abs) for row in zip(p1, n1, p2, n2)])
        np.testing.assert_array_equal(got, ref)
        assert 0 < ref.sum() < len(ref)  # both outcomes occur


def test_force_closure_edge_cases_jit_and_vmap():
    p = jnp.array([[0.0, 0, 0], [0.0, 0, 0], [-0.02, 0, 0]])
    q = jnp.array([[0.0, 0, 0], [0.04, 0, 0], [0.02, 0, 0]])
    n1 = jnp.array([[-1.0, 0, 0], [0.0, 0, 0], [-1.0, 0, 0]])
    n2 = jnp.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    fn = jax.jit(lambda a, b, c, d: M.force_closure(a, b, c, d, mu=0.3))
    # coincident points, zero normal, antipodal
    np.testing.assert_array_equal(np.asarray(fn(p, n1, q, n2)), [False, False, True])
    per_row = jax.vmap(lambda a, b, c, d: M.force_closure(a, b, c, d, mu=0.3))
    np.testing.assert_array_equal(np.asarray(per_row(p, n1, q, n2)), [False, False, True])
    g = jax.grad(lambda x: jnp.sum(M.primitive_wrenches(
        x[None], -x[None], mu=0.5, center=jnp.zeros(3))))(jnp.array([0.0, 0.0, 0.0]))
    assert np.all(np.isfinite(np.asarray(g)))


def _contact_sets(rng, n):
    sets = []
    for _ in range(n):
        c = int(rng.integers(3, 5))
        d = rng.normal(size=(c, 3))
        pts = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
        normals_in = -pts / 0.05 + rng.normal(0, 0.2, (c, 3))
        sets.append((pts, normals_in))
    return sets


def test_wrenches_match_reference():
    rng = np.random.default_rng(1)
    for pts, nin in _contact_sets(rng, 5):
        ref = wrenches_ref(pts, nin, 0.6, np.array([0.0, 0.0, 0.01]), 8, 20.0)
        got = M.primitive_wrenches(jnp.asarray(pts), jnp.asarray(nin), mu=0.6,
                                   center=jnp.array([0.0, 0.0, 0.01]), torque_scaling=20.0)
        np.testing.assert_allclose(np.asarray(got), ref, atol=1e-5)


@pytest.fixture(scope="module")
def epsilon_cases():
    rng = np.random.default_rng(2)
    sets = _contact_sets(rng, 12)
    # four contacts in one set: pad to a common count by repeating the first contact
    ws = [wrenches_ref(p, n, 0.5, np.zeros(3), 8, 20.0) for p, n in sets]
    n = max(w.shape[0] for w in ws)
    padded = np.stack([np.concatenate([w, np.repeat(w[:1], n - w.shape[0], 0)]) for w in ws])
    exact = np.array([epsilon_ref(w) for w in ws])
    return padded, exact


def test_epsilon_facets_exact(epsilon_cases):
    padded, exact = epsilon_cases
    offs, valid = zip(*[M.hull_facets(w) for w in padded])
    got = jax.jit(M.epsilon_from_facets)(jnp.asarray(np.stack(offs)), jnp.asarray(np.stack(valid)))
    np.testing.assert_allclose(np.asarray(got), exact, atol=1e-5)
    assert np.sum(exact > 0) >= 3 and np.sum(exact == 0) >= 2


def test_epsilon_support_bounds_and_approximates(epsilon_cases):
    padded, exact = epsilon_cases
    dirs = M.wrench_directions(256)
    fn = jax.jit(jax.vmap(lambda w: M.epsilon_support(w, directions=dirs)))
    got = np.asarray(fn(jnp.asarray(padded, jnp.float32)))
    scale = np.max(np.linalg.norm(padded, axis=-1), axis=-1)
    assert np.all(got >= exact - 1e-4)  # an upper bound
    assert np.all(got <= exact + 0.01 * scale), (got, exact)
    single = float(M.epsilon_support(jnp.asarray(padded[0], jnp.float32), directions=dirs))
    np.testing.assert_allclose(single, got[0], rtol=1e-5, atol=1e-6)


def test_ferrari_canny_antipodal_pair_is_zero_and_box_grip_positive():
    # two point contacts cannot resist torque about their line: epsilon 0
    pts = jnp.array([[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]])
    nin = jnp.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    assert float(M.ferrari_canny(pts, nin, mu=0.5, center=jnp.zeros(3))) < 1e-3
    # four contacts of two pads on a box: force closure, epsilon > 0 (checked with scipy)
    pts4 = jnp.array([[-0.02, -0.01, -0.01], [-0.02, 0.01, 0.01], [0.02, -0.01, 0.01],
                      [0.02, 0.01, -0.01]])
    nin4 = jnp.array([[1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]])
    eps = float(M.ferrari_canny(pts4, nin4, mu=0.5, center=jnp.zeros(3), torque_scaling=20.0))
    ref = epsilon_ref(wrenches_ref(np.asarray(pts4), np.asarray(nin4), 0.5, np.zeros(3), 8,
                                   20.0))
    assert ref > 0
    assert ref - 1e-4 <= eps <= ref + 0.02
