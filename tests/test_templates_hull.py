"""The jitted fixed-size hull (templates/hull.py) against scipy.spatial.ConvexHull.

The NumPy reference is :func:`jaxgrasp.planners.templates.frames.facet_frames` (scipy's
Qhull, outside jit), compared under jit and under vmap, on point sets in general position
(where the two must agree), padded with invalid points, and on degenerate inputs.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from jaxgrasp.planners.templates.frames import candidate_frames, facet_frames
from jaxgrasp.planners.templates.hull import hull_facets, hull_frames

SIZE = 128
VIEWPOINT = np.array([0.3, 0.1, 0.5])


def _cloud(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n Gaussian points (general position) padded to SIZE with garbage marked invalid."""
    rng = np.random.default_rng(seed)
    pts = (rng.normal(size=(n, 3)) * [0.05, 0.03, 0.02]).astype(np.float32)
    padded = rng.normal(size=(SIZE, 3)).astype(np.float32) * 10.0  # never to be used
    padded[:n] = pts
    return pts, padded, np.arange(SIZE) < n


_facets = jax.jit(functools.partial(hull_facets, max_facets=12, tile=0.005))


def _assert_same(reference, got):
    c0, n0, v0 = reference
    c1, n1, v1 = (np.asarray(x) for x in got)
    np.testing.assert_array_equal(v1, v0)
    np.testing.assert_allclose(c1[v0], c0[v0], atol=2e-6)
    np.testing.assert_allclose(n1[v0], n0[v0], atol=2e-5)


@pytest.mark.parametrize("seed,n", [(0, 12), (1, 40), (2, 80), (3, 128)])
def test_matches_scipy_under_jit(seed, n):
    pts, padded, valid = _cloud(seed, n)
    reference = facet_frames(pts, VIEWPOINT, max_facets=12, tile=0.005)
    assert len(ConvexHull(pts.astype(np.float64)).vertices) <= 48  # the exact regime
    _assert_same(reference, _facets(padded, valid, jnp.asarray(VIEWPOINT, jnp.float32)))


def test_matches_scipy_under_vmap():
    clouds = [_cloud(10 + i, n) for i, n in enumerate((20, 50, 90))]
    got = jax.jit(jax.vmap(functools.partial(hull_facets, max_facets=12, tile=0.005),
                           in_axes=(0, 0, None)))(
        jnp.stack([c[1] for c in clouds]), jnp.stack([c[2] for c in clouds]),
        jnp.asarray(VIEWPOINT, jnp.float32))
    for i, (pts, _, _) in enumerate(clouds):
        _assert_same(facet_frames(pts, VIEWPOINT, max_facets=12, tile=0.005),
                     [g[i] for g in got])


def test_duplicate_rule_and_cap_match_scipy():
    """A coarse tile merges neighbouring facets; a small cap keeps the largest."""
    pts, padded, valid = _cloud(5, 60)
    for max_facets, tile in ((3, 0.005), (12, 0.05)):
        reference = facet_frames(pts, VIEWPOINT, max_facets=max_facets, tile=tile)
        got = jax.jit(functools.partial(hull_facets, max_facets=max_facets))(
            padded, valid, jnp.asarray(VIEWPOINT, jnp.float32), tile=jnp.float32(tile))
        _assert_same(reference, got)


def test_frames_match_candidate_frames():
    pts, padded, valid = _cloud(7, 50)
    f0, v0 = candidate_frames(pts, VIEWPOINT, max_facets=12, tile=0.005)
    f1, v1 = jax.jit(functools.partial(hull_frames, max_facets=12, tile=0.005))(
        padded, valid, jnp.asarray(VIEWPOINT, jnp.float32))
    np.testing.assert_array_equal(np.asarray(v1), v0)
    np.testing.assert_allclose(np.asarray(f1), f0, atol=2e-5)  # padding: identity frames


def test_every_facet_is_a_hull_facet_when_vertices_are_many():
    """Points on a sphere: more hull vertices than kept; what is returned is still exact."""
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(SIZE, 3))
    pts = (0.05 * pts / np.linalg.norm(pts, axis=1, keepdims=True)).astype(np.float32)
    c, n, v = (np.asarray(x) for x in _facets(pts, np.ones(SIZE, bool),
                                                 jnp.asarray(VIEWPOINT, jnp.float32)))
    assert v.sum() >= 6
    hull = ConvexHull(pts.astype(np.float64))
    planes = hull.equations  # outward unit normals and offsets
    for centre, normal in zip(c[v], n[v]):
        # the same plane as one of scipy's facets, and no point beyond it
        match = np.abs(planes[:, :3] @ normal - 1.0) < 1e-4
        assert match.any()
        assert np.all(pts @ normal - centre @ normal <= 1e-6)


def test_degenerate_inputs_give_no_facet():
    flat = np.zeros((SIZE, 3), np.float32)
    flat[:, :2] = np.random.default_rng(0).normal(size=(SIZE, 2))  # coplanar: Qhull fails
    vp = jnp.asarray(VIEWPOINT, jnp.float32)
    for points, valid in ((flat, np.ones(SIZE, bool)),
                          (_cloud(0, 3)[1], np.arange(SIZE) < 3),  # fewer than 4 points
                          (np.full((SIZE, 3), np.nan, np.float32), np.ones(SIZE, bool))):
        c, n, v = (np.asarray(x) for x in _facets(points, valid, vp))
        assert not v.any()
        assert np.all(np.isfinite(c)) and np.all(np.isfinite(n))
