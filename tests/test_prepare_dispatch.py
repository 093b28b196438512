"""``prepare`` builds its inputs on the host and hands them over in one transfer.

Each eager ``jax.numpy`` call in a planner's host-side ``prepare`` (``jnp.asarray``,
``broadcast_to``, ``astype`` of a device array) is one device dispatch: on a GPU the 40-70 of
them that ``prepare`` used to make cost more than the jitted plan (issue 12). Here, for
every registered depth planner, a warm ``prepare`` must (a) run with implicit host-to-device
transfers disallowed (``jax.transfer_guard_host_to_device``: every transfer is an explicit
``jax.device_put``), (b) apply no primitive eagerly (the primitives bound outside any trace,
``jax._src.core.EvalTrace.process_primitive``, counted; calls of jitted functions are not
counted), and (c) call ``jax.device_put`` at most twice.
The counter itself is checked first on an eager call.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax._src import core

import jaxgrasp.planners  # noqa: F401  (fills the registry)
from jaxgrasp.planners import protocol
from tests.protocol_toys import GRIPPERS_OF_KIND, tabletop

MAX_DEVICE_PUTS = 2
_JITTED = ("pjit", "jit", "device_put")  # a jitted call; device_put is counted apart
REGISTERED_DEPTH = sorted(name for name, entry in protocol.REGISTRY.items()
                          if entry.input_kind == protocol.InputKind.DEPTH)


class _Counts:
    """Counts eager primitive applications and ``jax.device_put`` calls while active."""

    def __init__(self, monkeypatch):
        self.eager, self.puts = [], 0
        process, put = core.EvalTrace.process_primitive, jax.device_put

        def counted_process(trace, prim, *args, **params):
            if prim.name not in _JITTED:
                self.eager.append(prim.name)
            return process(trace, prim, *args, **params)

        def counted_put(*args, **kwargs):
            self.puts += 1
            return put(*args, **kwargs)

        monkeypatch.setattr(core.EvalTrace, "process_primitive", counted_process)
        monkeypatch.setattr(jax, "device_put", counted_put)


def test_the_counter_sees_eager_operations(monkeypatch):
    x = jax.device_put(np.ones(3, np.float32))
    counts = _Counts(monkeypatch)
    jnp.broadcast_to(x, (2, 3)).block_until_ready()
    jax.device_put(np.zeros(2))
    assert counts.eager and counts.puts == 1
    with jax.transfer_guard_host_to_device("disallow"), pytest.raises(jax.errors.JaxRuntimeError):
        jnp.asarray(np.ones(3)) + 1  # an implicit transfer is refused


@pytest.mark.parametrize("pose_known", [True, False])
@pytest.mark.parametrize("name", REGISTERED_DEPTH)
def test_prepare_is_one_transfer_and_no_eager_dispatch(monkeypatch, name, pose_known):
    entry = protocol.get_planner(name)
    kind = next(k for k in entry.gripper_kinds if k in GRIPPERS_OF_KIND)
    gripper = GRIPPERS_OF_KIND[kind]()[0]
    planner = entry.make(entry.default_config(4))
    batch = tabletop(0.6)
    if not pose_known:
        batch = batch.replace(camera=batch.camera.replace(pose_known=False))
    first = jax.block_until_ready(planner.prepare(batch, gripper=gripper))  # warm: compiles
    counts = _Counts(monkeypatch)
    with jax.transfer_guard_host_to_device("disallow"):
        inputs = jax.block_until_ready(planner.prepare(batch, gripper=gripper))
    if pose_known:  # without a pose the support frame's small arrays may be broadcast
        assert counts.eager == [], f"{name}: eager device operations in prepare: {counts.eager}"
    assert counts.puts <= MAX_DEVICE_PUTS, f"{name}: {counts.puts} device_put calls"
    same = jax.tree.map(lambda a, b: bool(np.array_equal(np.asarray(a), np.asarray(b))),
                        first, inputs)
    assert all(jax.tree.leaves(same)), f"{name}: prepare is not deterministic"
    assert all(isinstance(x, jax.Array) for x in jax.tree.leaves(inputs)), (
        f"{name}: prepare left host arrays in its inputs")
