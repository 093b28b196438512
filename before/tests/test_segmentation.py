"""Tests of the tabletop segmentation (jaxgrasp.perception.segmentation)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from jaxgrasp.perception import segmentation as sg


def _scene(rng, tilt=0.0):
    """A tilted table (400 points, 2 mm noise) with two boxes on it and 40 outliers."""
    table = np.c_[rng.uniform(-0.3, 0.3, (400, 2)), rng.normal(0, 0.002, 400)]
    a = np.c_[rng.uniform(-0.12, -0.08, (60, 2)), rng.uniform(0.02, 0.06, 60)]
    b = np.c_[rng.uniform(0.08, 0.1, (40, 2)), rng.uniform(0.02, 0.05, 40)]
    out = rng.uniform(-0.3, 0.3, (40, 3))
    pts = np.concatenate([table, a, b, out])
    c, s = np.cos(tilt), np.sin(tilt)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return (pts @ rot.T).astype(np.float32), rot[:, 2]


@pytest.fixture(scope="module")
def ransac_jit():
    return jax.jit(lambda k, p, v: sg.fit_plane_ransac(k, p, v, up_hint=jnp.array([0, 0, 1.0]),
                                                       num_iterations=32))


def test_ransac_finds_table_and_matches_lstsq_reference(ransac_jit):
    rng = np.random.default_rng(0)
    pts, normal = _scene(rng, tilt=0.2)
    plane, inliers = ransac_jit(jax.random.key(0), jnp.asarray(pts), jnp.ones(len(pts), bool))
    assert float(jnp.dot(plane.normal, jnp.asarray(normal))) > 0.999
    assert abs(float(plane.offset)) < 0.002
    inl = np.asarray(inliers)
    assert inl[:400].mean() > 0.95 and inl[400:500].sum() == 0
    # NumPy reference of the refinement: SVD plane of the inliers.
    sel = pts[inl].astype(np.float64)
    centroid = sel.mean(0)
    ref_normal = np.linalg.svd(sel - centroid)[2][-1]
    ref_normal *= np.sign(ref_normal[2])
    np.testing.assert_allclose(np.asarray(plane.normal), ref_normal, atol=1e-4)
    assert float(plane.offset) == pytest.approx(ref_normal @ centroid, abs=1e-5)


def test_ransac_same_key_same_result_and_vmap(ransac_jit):
    rng = np.random.default_rng(1)
    p1, _ = _scene(rng)
    p2, n2 = _scene(rng, tilt=-0.3)
    v = jnp.ones(len(p1), bool)
    a, _ = ransac_jit(jax.random.key(3), jnp.asarray(p1), v)
    b, _ = ransac_jit(jax.random.key(3), jnp.asarray(p1), v)
    np.testing.assert_array_equal(np.asarray(a.normal), np.asarray(b.normal))
    batched = jax.vmap(lambda k, p: sg.fit_plane_ransac(
        k, p, v, up_hint=jnp.array([0, 0, 1.0]), num_iterations=32))(
        jax.random.split(jax.random.key(3), 2), jnp.stack([p1, p2]))[0]
    assert float(jnp.dot(batched.normal[1], jnp.asarray(n2))) > 0.999
    assert float(jnp.dot(batched.normal[0], jnp.array([0, 0, 1.0]))) > 0.999


def test_clusters_match_connected_components_reference():
    rng = np.random.default_rng(2)
    pts, _ = _scene(rng)
    objs = jnp.asarray(pts[400:500])
    valid = jnp.ones(100, bool).at[-3:].set(False)
    fn = jax.jit(lambda p, v: sg.cluster_points(p, v, radius=0.02, max_clusters=3,
                                                min_cluster_size=5))
    labels, cvalid, sizes = fn(objs, valid)
    labels = np.asarray(labels)
    assert np.asarray(cvalid).tolist() == [True, True, False]
    assert np.asarray(sizes)[:2].tolist() == [60, 37]
    assert np.all(labels[:60] == 0) and np.all(labels[60:97] == 1) and np.all(labels[97:] == -1)
    # Reference: scipy connected components of the same radius graph.
    p = np.asarray(objs)[:97]
    adj = np.linalg.norm(p[:, None] - p[None], axis=-1) < 0.02
    _, comp = connected_components(csr_matrix(adj), directed=False)
    for c in np.unique(labels[:97]):
        assert len(np.unique(comp[labels[:97] == c])) == 1


def test_segment_scene_separates_objects():
    rng = np.random.default_rng(4)
    pts, _ = _scene(rng)
    pts = pts[:500]  # no outliers
    seg = jax.jit(lambda k, p: sg.segment_scene(k, p, jnp.ones(len(p), bool),
                                                jnp.array([0.0, -0.4, 0.5]), num_points=128,
                                                max_clusters=3, cluster_radius=0.02,
                                                min_cluster_size=10))(jax.random.key(0), pts)
    assert np.asarray(seg.cluster_valid).tolist() == [True, True, False]
    assert np.asarray(seg.cluster_size)[:2].tolist() == [60, 40]
    obj = np.asarray(seg.points)[np.asarray(seg.labels) >= 0]
    assert np.all(obj[:, 2] > 0.01)
