"""jaxgrasp.geometry against NumPy references, under jit and vmap, with finite gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference_geometry as ref
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxgrasp import geometry as geo
from jaxgrasp.types import Camera, DepthBatch

BATCH_SHAPES = [(), (1,), (3, 2)]


def _random_quats(shape, seed=0):
    return np.random.default_rng(seed).normal(size=(*shape, 4))


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_quat_to_matrix_matches_reference(shape):
    q = _random_quats(shape)
    got = np.asarray(geo.quat_to_matrix(jnp.asarray(q)))
    want = np.array([ref.quat_to_matrix(x) for x in q.reshape(-1, 4)]).reshape(*shape, 3, 3)
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_matrix_quat_round_trip_and_sign():
    q = _random_quats((64,), seed=1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    # include rotations by ~pi where the trace branch is ill-conditioned
    q[:4] = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1e-4, 0.6, 0.8, 0]]
    q[:4] /= np.linalg.norm(q[:4], axis=-1, keepdims=True)
    back = np.asarray(geo.matrix_to_quat(geo.quat_to_matrix(jnp.asarray(q))))
    same = np.minimum(np.abs(back - q).max(-1), np.abs(back + q).max(-1))
    assert same.max() < 1e-4
    assert np.all(back[:, 0] >= 0)


def test_quat_multiply_matches_reference_and_composes_matrices():
    a, b = _random_quats((2, 8), seed=2)
    got = np.asarray(geo.quat_multiply(jnp.asarray(a), jnp.asarray(b)))
    want = np.array([ref.quat_multiply(x, y) for x, y in zip(a, b)])
    np.testing.assert_allclose(got, want, atol=1e-5)
    ra, rb, rab = (np.asarray(geo.quat_to_matrix(jnp.asarray(v))) for v in (a, b, got))
    np.testing.assert_allclose(rab, ra @ rb, atol=1e-5)


def test_quat_rotate_and_axis_angle():
    q = geo.axis_angle_to_quat(jnp.array([0.0, 0.0, 2.0]), jnp.array(np.pi / 2))
    v = geo.quat_rotate(q, jnp.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.asarray(v), [0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(
        np.asarray(geo.quat_rotate(geo.quat_conjugate(q), v)), [1.0, 0.0, 0.0], atol=1e-6
    )


def test_zero_quaternion_is_identity_with_finite_gradient():
    np.testing.assert_allclose(np.asarray(geo.quat_to_matrix(jnp.zeros(4))), np.eye(3))
    g = jax.grad(lambda q: geo.quat_to_matrix(q).sum())(jnp.zeros(4))
    assert np.all(np.isfinite(np.asarray(g)))


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_grasp_frame_is_proper_rotation(shape):
    rng = np.random.default_rng(3)
    approach = rng.normal(size=(*shape, 3))
    closing = rng.normal(size=(*shape, 3))
    r = np.asarray(jax.jit(geo.grasp_frame)(jnp.asarray(approach), jnp.asarray(closing)))
    eye = np.broadcast_to(np.eye(3), r.shape)
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, eye, atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-5)
    z = approach / np.linalg.norm(approach, axis=-1, keepdims=True)
    np.testing.assert_allclose(r[..., :, 2], z, atol=1e-5)
    # x lies in the plane of (closing, approach), on the closing side
    assert np.all(np.sum(r[..., :, 0] * closing, -1) > 0)


def test_grasp_frame_degenerate_closing_axis_is_finite():
    approach = jnp.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    r = geo.grasp_frame(approach, approach)
    assert np.all(np.isfinite(np.asarray(r)))
    np.testing.assert_allclose(np.linalg.det(np.asarray(r)), 1.0, atol=1e-6)
    grad = jax.grad(lambda c: geo.grasp_frame(approach, c).sum())(approach)
    assert np.all(np.isfinite(np.asarray(grad)))


def _tilted_plane_depth(h=12, w=16):
    rows, cols = np.mgrid[0:h, 0:w]
    depth = 0.5 + 0.01 * cols + 0.005 * rows
    depth[3, 4] = 0.0
    depth[7, 9] = np.nan
    return depth.astype(np.float32)


def _camera(batch=()):
    cam = Camera.create(fx=20.0, fy=22.0, cx=7.5, cy=5.5, height=12, width=16)
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (*batch, *jnp.shape(x))), cam)


def test_deproject_and_normals_match_reference():
    depth = _tilted_plane_depth()
    cam = _camera()
    got = np.asarray(geo.deproject(jnp.asarray(depth), cam))
    np.testing.assert_allclose(got, ref.deproject(depth, 20.0, 22.0, 7.5, 5.5), atol=1e-6)
    n, valid = geo.normals_from_depth(jnp.asarray(depth), cam)
    n_ref, valid_ref = ref.normals_from_depth(depth, 20.0, 22.0, 7.5, 5.5)
    np.testing.assert_array_equal(np.asarray(valid), valid_ref)
    np.testing.assert_allclose(np.asarray(n), n_ref, atol=1e-5)
    assert not valid[3, 4] and not valid[7, 9] and not valid[0, 0]


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_depth_to_pointcloud_batched_jit_vmap(shape):
    depth = np.broadcast_to(_tilted_plane_depth(), (*shape, 12, 16)).copy()
    batch = DepthBatch(jnp.asarray(depth), _camera(shape))
    cloud = jax.jit(geo.depth_to_pointcloud)(batch)
    assert cloud.points.shape == (*shape, 12 * 16, 3)
    assert cloud.valid.shape == (*shape, 12 * 16)
    assert int(np.asarray(cloud.valid).reshape(-1, 192).sum(-1).min()) == 190
    if shape:
        flat = jax.tree_util.tree_map(lambda x: x.reshape(-1, *x.shape[len(shape) :]), batch)
        vm = jax.vmap(geo.depth_to_pointcloud)(flat)
        np.testing.assert_allclose(
            np.asarray(vm.points).reshape(cloud.points.shape), np.asarray(cloud.points), atol=1e-6
        )


def test_world_frame_deprojection_uses_pose():
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down
    pose[:3, 3] = [0.1, 0.2, 1.0]
    cam = Camera.create(
        fx=20.0, fy=20.0, cx=7.5, cy=5.5, height=12, width=16, world_from_camera=pose
    )
    depth = jnp.full((12, 16), 1.0)
    pts = np.asarray(geo.deproject(depth, cam, world=True))
    np.testing.assert_allclose(pts[..., 2], 0.0, atol=1e-6)  # the plane z = 0
    n, _ = geo.normals_from_depth(depth, cam, world=True)
    np.testing.assert_allclose(np.asarray(n)[5, 5], [0.0, 0.0, 1.0], atol=1e-5)


def test_deprojection_gradients_are_finite_at_holes():
    depth = jnp.asarray(_tilted_plane_depth())
    depth = jnp.where(jnp.isnan(depth), 0.0, depth)
    g = jax.grad(lambda d: geo.normals_from_depth(d, _camera())[0].sum())(depth)
    assert np.all(np.isfinite(np.asarray(g)))


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3),
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=3, max_size=3),
)
def test_grasp_frame_never_nan(approach, closing):
    r = np.asarray(
        geo.grasp_frame(jnp.asarray(approach, jnp.float32), jnp.asarray(closing, jnp.float32))
    )
    assert np.all(np.isfinite(r))


def test_rotation_helpers_stay_numpy_float64_on_host_arrays():
    """One copy serves both: NumPy in, float64 NumPy out; the same numbers as under jit."""
    import jax

    rng = np.random.default_rng(3)
    q = rng.normal(size=(5, 4))
    v = rng.normal(size=(5, 3))
    for name, args in [("quat_to_matrix", (q,)), ("quat_rotate", (q, v)),
                       ("quat_multiply", (q, q[::-1])), ("quat_normalize", (q,)),
                       ("axis_angle_to_quat", (v, q[:, 0])),
                       ("matrix_to_quat", (geo.quat_to_matrix(q),))]:
        fn = getattr(geo, name)
        host = fn(*args)
        assert isinstance(host, np.ndarray) and host.dtype == np.float64, name
        traced = jax.jit(fn)(*[np.asarray(a, np.float32) for a in args])
        np.testing.assert_allclose(host, traced, atol=2e-5, err_msg=name)
    np.testing.assert_allclose(geo.quat_normalize(np.zeros(4)), [1.0, 0.0, 0.0, 0.0])
