"""The depth rule and the scene statistics on a device-resident batch (no host copy).

`check_depth` and `valid_percentile` take a ``jax.Array`` depth on its device; they must give
what the NumPy path gives: the same reason codes, the same error messages, the same
percentiles as a plain NumPy loop (the reference below).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.perception import validate
from jaxgrasp.types import Reason


def reference_percentile(depth: np.ndarray, q: float, stride: int) -> np.ndarray:
    """Plain NumPy: per scene, the q-th percentile of the valid readings of the strided
    subsample, else of all pixels, else 1 m."""
    flat = depth.reshape(-1, *depth.shape[-2:])
    out = []
    for scene in flat:
        value = 1.0
        for sample in (scene[::stride, ::stride], scene):
            values = sample[np.isfinite(sample) & (sample > 0)]
            if values.size:
                value = float(np.percentile(values.astype(np.float64), q))
                break
        out.append(value)
    return np.asarray(out).reshape(depth.shape[:-2])


def _scenes() -> np.ndarray:
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.4, 1.2, (5, 24, 32)).astype(np.float32)
    depth[0, rng.random((24, 32)) < 0.3] = 0.0       # holes
    depth[1, rng.random((24, 32)) < 0.3] = np.nan    # NaN holes
    depth[2] = 0.0                                   # empty scene
    depth[3, ::4, ::4] = 0.0                         # subsample empty: all pixels used
    return depth


@pytest.mark.parametrize("q", [2.0, 50.0])
def test_valid_percentile_matches_numpy_reference_on_host_and_device(q):
    depth = _scenes()
    want = reference_percentile(depth, q, 4)
    np.testing.assert_allclose(validate.valid_percentile(depth, q), want, rtol=1e-6)
    got = validate.valid_percentile(jnp.asarray(depth), q)
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert got[2] == 1.0 and np.isfinite(got).all()
    batched = jnp.asarray(depth.reshape(5, 1, 24, 32))
    np.testing.assert_allclose(validate.valid_percentile(batched, q), want[:, None], rtol=1e-6)


def test_device_kernels_under_jit_and_vmap():
    depth = _scenes()
    value, found = jax.vmap(lambda d: validate._device_percentile(d, 50.0, 4))(
        jnp.asarray(depth))
    want = reference_percentile(depth, 50.0, 4)
    ok = np.asarray(found)
    assert ok.tolist() == [True, True, False, False, True]
    np.testing.assert_allclose(np.asarray(value)[ok], want[ok], rtol=1e-6)
    reasons = jax.jit(jax.vmap(validate._device_reasons))(jnp.asarray(depth[:, None]))
    np.testing.assert_array_equal(np.asarray(reasons)[:, 0],
                                  validate._scene_reasons(np, depth, np.ones(5, bool)))


@pytest.mark.parametrize("fault, reason", [
    ("inf", Reason.NON_FINITE_DEPTH), ("negative", Reason.NEGATIVE_DEPTH),
    ("mm", Reason.DEPTH_NOT_METRES)])
def test_check_depth_raises_the_same_message_for_a_device_batch(fault, reason):
    depth = _scenes()
    if fault == "inf":
        depth[4, 3, 3] = np.inf
    elif fault == "negative":
        depth[4, 3, 3] = -0.5
    else:
        depth[4] *= 1000.0
    with pytest.raises(ValueError) as host:
        validate.check_depth(depth)
    with pytest.raises(ValueError) as device:
        validate.check_depth(jnp.asarray(depth))
    assert str(host.value) == str(device.value)
    assert "batch.depth" in str(device.value) and "(scene (4,))" in str(device.value)
    assert validate._scene_reasons(np, depth, np.ones(5, bool))[4] == reason


def test_check_depth_returns_empty_depth_reason_from_the_device():
    reason = validate.check_depth(jnp.asarray(_scenes()))
    assert isinstance(reason, np.ndarray)
    assert reason.tolist() == [0, 0, int(Reason.EMPTY_DEPTH), 0, 0]
