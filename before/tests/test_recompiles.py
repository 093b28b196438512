"""No recompiles: every registered depth planner compiles once, then never again.

Through the one public path, ``plan_from_depth``: after a first call, four more camera
distances, two more grippers of the planner's kind and a second same-shaped call must not
build a single XLA executable (counted with JAX's backend-compile monitoring event,
tests/protocol_toys.py). The counter itself is tested first: on a jitted function called
with a new shape, and on a toy planner whose pixel size is (wrongly) static.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp.planners  # noqa: F401  (fills the registry)
from jaxgrasp.planners import protocol
from tests.protocol_toys import (
    GRIPPERS_OF_KIND,
    TOY_DEPTH,
    TOY_STATIC,
    CompileCounter,
    tabletop,
)

DISTANCES = (0.6, 0.45, 0.8, 1.0, 1.2)  # the first is the warm-up's
NUM_GRASPS = 4
REGISTERED_DEPTH = sorted(name for name, entry in protocol.REGISTRY.items()
                          if entry.input_kind == protocol.InputKind.DEPTH)


@pytest.fixture
def toys():
    """The two toy planners registered for one test."""
    for entry in (TOY_DEPTH, TOY_STATIC):
        protocol.register(entry)
    yield
    for entry in (TOY_DEPTH, TOY_STATIC):
        protocol.REGISTRY.pop(entry.name, None)


def _calls_after_warm_up(name: str) -> CompileCounter:
    """Plans once (compiles), then counts compiles over distances, grippers and a repeat."""
    entry = protocol.get_planner(name)
    kinds = [kind for kind in entry.gripper_kinds if kind in GRIPPERS_OF_KIND]
    assert kinds, f"{name}: no test grippers for kinds {entry.gripper_kinds}"
    first, *others = GRIPPERS_OF_KIND[kinds[0]]()
    plan = lambda batch, gripper, seed: jax.block_until_ready(protocol.plan_from_depth(
        name, batch, gripper=gripper, key=jax.random.key(seed), num_grasps=NUM_GRASPS))
    result = plan(tabletop(DISTANCES[0]), first, 0)
    assert result.grasps.num_grasps == NUM_GRASPS
    with CompileCounter() as counter:
        for distance in DISTANCES[1:]:
            plan(tabletop(distance), first, 1)
        for gripper in others:
            plan(tabletop(DISTANCES[0]), gripper, 2)
        plan(tabletop(DISTANCES[0]), first, 3)  # the same shapes again
    return counter


def test_the_counter_counts_real_compiles():
    f = jax.jit(lambda x: jnp.sin(x) * 2)
    x3, y3, x4 = (np.zeros(3, np.float32), np.ones(3, np.float32), np.zeros(4, np.float32))
    with CompileCounter() as counter:
        f(x3).block_until_ready()
        f(y3).block_until_ready()  # cached: no compile
        f(x4).block_until_ready()  # a new shape: compiles
    assert counter.names == ["jit(<lambda>)"] * 2


def test_the_counter_catches_a_planner_with_a_static_pixel_size(toys):
    counter = _calls_after_warm_up(TOY_STATIC.name)
    assert counter.count >= len(DISTANCES) - 1, counter.names


def test_the_toy_planner_does_not_recompile(toys):
    counter = _calls_after_warm_up(TOY_DEPTH.name)
    assert counter.count == 0, counter.names


@pytest.mark.parametrize("name", REGISTERED_DEPTH)
def test_registered_depth_planner_does_not_recompile(name):
    counter = _calls_after_warm_up(name)
    assert counter.count == 0, (
        f"{name} compiled {counter.count} more times after its first call: {counter.names}")
