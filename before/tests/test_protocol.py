"""The planner protocol: batched() over any leading axes, one compile, the registry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrasp.planners import protocol
from jaxgrasp.types import Grasps, PlanResult, Status, pytree_dataclass


@pytree_dataclass
class _Points:
    values: jax.Array  # [*b, N]

    @property
    def batch_shape(self):
        return self.values.shape[:-1]


def _toy_plan(params, inputs, key):
    """Best K=2 'grasps' at the largest weighted values (one example)."""
    score = params["w"] * inputs.values
    top, index = jax.lax.top_k(score, 2)
    grasps = Grasps.empty(2).replace(score=top, valid=jnp.isfinite(top),
                                     width=index.astype(jnp.float32))
    return PlanResult(grasps=grasps, status=jnp.int32(Status.OK), reason=jnp.int32(0))


TOY = protocol.Planner(name="toy", init_params=lambda: {"w": jnp.float32(2.0)},
                       prepare=lambda data, *, gripper=None: _Points(jnp.asarray(data)),
                       plan=_toy_plan, config=None)


@pytest.mark.parametrize("shape", [(), (1,), (3, 2)])
def test_batched_matches_a_loop_for_any_batch_shape(shape):
    rng = np.random.default_rng(0)
    values = rng.normal(size=(*shape, 5)).astype(np.float32)
    out = protocol.batched(TOY)(TOY.init_params(), TOY.prepare(values), jax.random.key(0))
    assert out.grasps.score.shape == (*shape, 2)
    assert out.status.shape == shape
    flat = values.reshape(-1, 5)
    expected = -np.sort(-2.0 * flat, axis=-1)[:, :2].reshape(*shape, 2)
    np.testing.assert_allclose(out.grasps.score, expected, rtol=1e-6)


def test_batched_is_cached_and_does_not_recompile():
    run = protocol.batched(TOY)
    assert protocol.batched(TOY) is run
    params = TOY.init_params()
    run(params, TOY.prepare(np.zeros((4, 5), np.float32)), jax.random.key(0))
    before = run._cache_size()
    run(params, TOY.prepare(np.ones((4, 5), np.float32)), jax.random.key(1))
    run({"w": jnp.float32(3.0)}, TOY.prepare(np.ones((4, 5), np.float32)), jax.random.key(2))
    assert run._cache_size() == before


def test_register_rejects_a_second_planner_of_the_same_name():
    entry = protocol.PlannerEntry(name="toy_test", make=lambda c: TOY,
                                  default_config=lambda k: None,
                                  input_kind=protocol.InputKind.DEPTH,
                                  gripper_kinds=("parallel_jaw",), paper="none")
    try:
        protocol.register(entry)
        protocol.register(entry)  # the same entry again is fine
        with pytest.raises(ValueError, match="name"):
            protocol.register(protocol.PlannerEntry(**{**entry.__dict__, "paper": "other"}))
        with pytest.raises(ValueError, match="planner: unknown"):
            protocol.get_planner("no_such_planner")
    finally:
        protocol.REGISTRY.pop("toy_test", None)
