"""Conventions of the public API (STYLE.md), and the planner protocol for EVERY registered planner.

Two parts:
- module conventions: explicit ``__all__``; options keyword-only; ``key`` before data;
  docstrings. Jitted and cached callables are inspected through ``__wrapped__`` (every public
  planner entry point is one), so none is skipped;
- the protocol (jaxgrasp/planners/protocol.py), checked by :func:`protocol_problems` on every
  entry of ``protocol.REGISTRY`` (and on a toy entry, so the test never runs on nothing):
  typed entry fields, ``make(default_config(k))`` a cached ``Planner``, ``init_params()`` a
  pytree of float arrays, ``prepare`` giving inputs whose leaves share ``batch_shape``,
  ``plan`` traced for one example (``jax.eval_shape``) giving K grasps and int32 ``status`` and
  ``reason``, ``batched`` for batch shapes ``()``, ``(1,)``, ``(3, 2)``. Deliberately broken
  toy planners show that the checker rejects each kind of mistake.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import math
import pkgutil
import re
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxgrasp
import jaxgrasp.planners  # noqa: F401  (fills the registry)
from jaxgrasp.grippers import GripperKind, expandable_gripper, magnetic_plate, vacuum_cup
from jaxgrasp.planners import protocol
from jaxgrasp.planners.industrial.surfaces import load_object_yaml
from jaxgrasp.types import Grasps, PlanResult, Status
from tests.protocol_toys import GRIPPERS_OF_KIND, TOY_DEPTH, ToyConfig, make_toy, tabletop

ROOT = Path(__file__).resolve().parent.parent

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(jaxgrasp.__path__, "jaxgrasp.")
    if ".commands" not in m.name and not m.name.endswith("__main__")
)

# Entry points whose signature is fixed by convention elsewhere (console scripts).
EXEMPT = {"jaxgrasp.cli.main"}


def _public_functions(module):
    """(name, function) of ``__all__``'s functions defined in ``module``, unwrapped.

    ``jax.jit`` and ``functools.cache``/``wraps`` set ``__wrapped__``: the signature checked
    is the Python function's underneath.
    """
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if not callable(obj) or inspect.isclass(obj):
            continue
        func = inspect.unwrap(obj)
        if (inspect.isfunction(func) and func.__module__ == module.__name__
                and f"{module.__name__}.{name}" not in EXEMPT):
            yield name, func


def test_jitted_and_cached_functions_are_inspected():
    """The module checks see through jit and cache (the old test skipped both)."""
    module = types.ModuleType("fake_module")

    @jax.jit
    def jitted(x, scale=2.0):
        return x * scale

    @functools.cache
    def cached(size, flag=False):
        return size

    for f in (jitted, cached):
        inspect.unwrap(f).__module__ = "fake_module"
    module.jitted, module.cached, module.__all__ = jitted, cached, ["jitted", "cached"]
    assert [name for name, _ in _public_functions(module)] == ["jitted", "cached"]
    assert _option_problems(module) == [
        "jitted: option 'scale' should be keyword-only",
        "cached: option 'flag' should be keyword-only"]


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_every_name_exists(name):
    module = importlib.import_module(name)
    assert hasattr(module, "__all__"), f"{name} has no __all__"
    for exported in module.__all__:
        assert hasattr(module, exported), f"{name}.__all__ names missing {exported!r}"


def _option_problems(module) -> list[str]:
    problems = []
    for fname, func in _public_functions(module):
        for i, p in enumerate(inspect.signature(func).parameters.values()):
            keyword_only = p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD)
            if fname == "default_config" or fname.startswith("make_"):
                continue  # the protocol's factories take their config positionally (optax)
            if p.default is not inspect.Parameter.empty and not keyword_only:
                problems.append(f"{fname}: option {p.name!r} should be keyword-only")
            is_config = p.name == "config" or (
                p.name == "gripper" and "GripperSpec" in str(p.annotation))
            if is_config and i > 0 and not keyword_only:
                problems.append(f"{fname}: {p.name!r} should be keyword-only")
    return problems


@pytest.mark.parametrize("name", MODULES)
def test_options_are_keyword_only(name):
    """A parameter with a default is an option: it must be keyword-only."""
    problems = _option_problems(importlib.import_module(name))
    assert not problems, f"{name}: " + "; ".join(problems)


def _key_problems(module) -> list[str]:
    problems = []
    for fname, func in _public_functions(module):
        params = list(inspect.signature(func).parameters.values())
        positional = [
            p.name for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
        ]
        # the protocol's plan(params, inputs, key) is the one allowed exception
        if "key" in positional and not set(positional[: positional.index("key")]) <= {
                "key", "params", "inputs"}:
            problems.append(f"{fname}: key must come before data")
    return problems


@pytest.mark.parametrize("name", MODULES)
def test_key_comes_before_data(name):
    problems = _key_problems(importlib.import_module(name))
    assert not problems, f"{name}: " + "; ".join(problems)


def test_public_functions_have_docstrings():
    missing = []
    for name in MODULES:
        module = importlib.import_module(name)
        for fname, func in _public_functions(module):
            if not (func.__doc__ or "").strip():
                missing.append(f"{name}.{fname}")
    assert not missing, f"public functions without a docstring: {missing}"


# ---------------------------------------------------------------------------------------------
# The planner protocol

K = 3
BATCH_SHAPES = [(), (1,), (3, 2)]


def _depth_sample(batch_shape):
    return tabletop(0.6, batch_shape=batch_shape)


def _binary_image_sample(batch_shape):
    """A 40 x 60 mm rectangle (255) on 0, ``[*b, 96, 128]`` uint8 (the default pixel size)."""
    image = np.zeros((96, 128), np.uint8)
    image[28:68, 34:94] = 255
    return np.broadcast_to(image, (*batch_shape, 96, 128)).copy()


def _surfaces_sample(batch_shape):
    """The packaged example part (configs/objects/valve_housing.yaml); one part only."""
    if batch_shape != ():
        return None  # a part description has no batch axes: inputs are broadcast instead
    return load_object_yaml(ROOT / "configs" / "objects" / "valve_housing.yaml")


SAMPLES: dict[protocol.InputKind, Callable[[tuple[int, ...]], Any]] = {
    protocol.InputKind.DEPTH: _depth_sample,
    protocol.InputKind.BINARY_IMAGE: _binary_image_sample,
    protocol.InputKind.SURFACES: _surfaces_sample,
}
"""Small synthetic input of each kind, ``sample(batch_shape)`` (None: this kind has no batch)."""


def _gripper(entry):
    for kind in entry.gripper_kinds:
        if kind in GRIPPERS_OF_KIND:
            return GRIPPERS_OF_KIND[kind]()[0]
    surface = {GripperKind.VACUUM.value: vacuum_cup, GripperKind.MAGNETIC.value: magnetic_plate,
               GripperKind.EXPANDABLE.value: expandable_gripper}
    return surface[entry.gripper_kinds[0]]()


def _is_float_array(x) -> bool:
    return isinstance(x, jax.Array | np.ndarray) and jnp.issubdtype(x.dtype, jnp.floating)


def _is_bool_array(x) -> bool:
    return isinstance(x, jax.Array | np.ndarray) and x.dtype == jnp.bool_


def _broadcast(inputs, batch_shape):
    """``inputs`` of batch shape () given the leading axes ``batch_shape``."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (*batch_shape, *jnp.shape(x))), inputs)


def _one_example(inputs):
    """The first example of ``inputs`` (all batch axes indexed away)."""
    rank = len(tuple(inputs.batch_shape))
    return jax.tree.map(lambda x: x[(0,) * rank], inputs)


def _check_result(out, batch_shape, where) -> list[str]:
    if not isinstance(out, PlanResult):
        return [f"{where}: returns {type(out).__name__}, not PlanResult"]
    problems = []
    if not isinstance(out.grasps, Grasps) or out.grasps.position.shape != (*batch_shape, K, 3):
        problems.append(f"{where}: grasps not [*{batch_shape}, K={K}] "
                        f"(position {getattr(out.grasps, 'position', None)})")
    for field in ("status", "reason"):
        value = getattr(out, field)
        if value is None or value.shape != batch_shape or value.dtype != jnp.int32:
            problems.append(f"{where}: {field} must be int32 {batch_shape}, got "
                            f"{None if value is None else (value.shape, value.dtype)}")
    return problems


def protocol_problems(entry: protocol.PlannerEntry) -> list[str]:
    """Everything ``entry`` does against the protocol, as messages (empty: conforms)."""
    p = []
    if not isinstance(entry, protocol.PlannerEntry):
        return [f"{entry!r} is not a PlannerEntry"]
    if not (isinstance(entry.name, str) and entry.name.isidentifier()):
        p.append(f"name {entry.name!r}: an identifier string")
    if not (callable(entry.make) and callable(entry.default_config)):
        p.append("make and default_config must be callable")
    if not isinstance(entry.input_kind, protocol.InputKind):
        p.append(f"input_kind {entry.input_kind!r}: an InputKind")
    if not (isinstance(entry.gripper_kinds, tuple) and entry.gripper_kinds
            and all(k in set(GripperKind) for k in entry.gripper_kinds)):
        p.append(f"gripper_kinds {entry.gripper_kinds!r}: a non-empty tuple of GripperKind")
    if not (isinstance(entry.paper, str) and entry.paper.strip()):
        p.append("paper: a line naming the source")
    if p:
        return p

    config = entry.default_config(K)
    try:
        hash(config)
    except TypeError:
        return [f"default_config({K}) is not hashable (it is static under jit)"]
    planner = entry.make(config)
    if not isinstance(planner, protocol.Planner):
        return [f"make(default_config({K})) returned {type(planner).__name__}, not a Planner"]
    if planner.name != entry.name:
        p.append(f"planner.name {planner.name!r} != entry name {entry.name!r}")
    if entry.make(entry.default_config(K)) is not planner:
        p.append("make is not cached on its config (a second call gives another Planner, so "
                 "batched() would compile again)")
    for fname in ("prepare", "plan"):
        sig = inspect.signature(inspect.unwrap(getattr(planner, fname)))
        if fname == "prepare":
            gripper_param = sig.parameters.get("gripper")
            if gripper_param is None or gripper_param.kind != gripper_param.KEYWORD_ONLY:
                p.append("prepare: gripper must be keyword-only")
        else:  # (params, inputs, key); anything else bound already (a partial's keywords)
            required = [q for q in sig.parameters.values()
                        if q.kind != q.KEYWORD_ONLY or q.default is inspect.Parameter.empty]
            if [q.kind for q in required] != [inspect.Parameter.POSITIONAL_OR_KEYWORD] * 3:
                p.append(f"plan{sig}: must take (params, inputs, key)")

    params = planner.init_params()
    leaves = jax.tree.leaves(params)
    # float leaves are the differentiable weights; bool leaves may mark which exist (masks)
    if not leaves or not any(_is_float_array(x) for x in leaves) or not all(
            _is_float_array(x) or _is_bool_array(x) for x in leaves):
        p.append(f"init_params(): leaves must be float arrays (and bool masks), got "
                 f"{[getattr(x, 'dtype', type(x).__name__) for x in leaves]}")

    gripper = _gripper(entry)
    sample = SAMPLES[entry.input_kind]
    key = jax.random.key(0)
    base = None
    for batch_shape in BATCH_SHAPES:
        where = f"batch shape {batch_shape}"
        data = sample(batch_shape)
        if data is None:
            inputs = _broadcast(base, batch_shape)
        else:
            inputs = planner.prepare(data, gripper=gripper)
            shape = getattr(inputs, "batch_shape", None)
            if shape is None or tuple(shape) != batch_shape:
                p.append(f"{where}: prepare's inputs.batch_shape is {shape}")
                continue
            bad = [x.shape for x in jax.tree.leaves(inputs)
                   if tuple(jnp.shape(x)[:len(batch_shape)]) != batch_shape]
            if bad:
                p.append(f"{where}: inputs leaves without the batch axes: {bad}")
                continue
        try:
            if batch_shape == ():
                base = inputs
                out = jax.eval_shape(planner.plan, params, inputs, key)
                p += _check_result(out, (), "plan for one example")
            out = jax.eval_shape(protocol.batched(planner), params, inputs, key)
        except Exception as e:  # a planner that cannot be traced: reported, not raised
            p.append(f"{where}: tracing plan raised {type(e).__name__}: {e}")
            continue
        p += _check_result(out, batch_shape, f"batched, {where}")
    return p


@pytest.fixture
def toy_registered():
    protocol.register(TOY_DEPTH)
    yield
    protocol.REGISTRY.pop(TOY_DEPTH.name, None)


def _registered_names():
    return sorted(protocol.REGISTRY) + [TOY_DEPTH.name]


@pytest.mark.parametrize("name", _registered_names())
def test_registered_planner_follows_the_protocol(name, toy_registered):
    problems = protocol_problems(protocol.get_planner(name))
    assert not problems, f"{name}: " + "; ".join(problems)


def test_the_toy_runs_through_plan_from_depth(toy_registered):
    """The checked path also runs: real numbers, any batch shape."""
    for batch_shape in BATCH_SHAPES:
        out = protocol.plan_from_depth(TOY_DEPTH.name, tabletop(0.6, batch_shape=batch_shape),
                                       gripper=GRIPPERS_OF_KIND["parallel_jaw"]()[0],
                                       key=jax.random.key(0), num_grasps=K)
        assert out.grasps.score.shape == (*batch_shape, K)
        assert np.all(np.asarray(out.status) == Status.OK)
        # the top points are on the box, 6 cm above the table seen from 0.6 m
        np.testing.assert_allclose(-np.asarray(out.grasps.score), 0.54, atol=1e-4)


# -- the checker rejects each mistake ---------------------------------------------------------


def _broken(**changes) -> protocol.PlannerEntry:
    """The toy entry with a broken planner: ``changes`` replace fields of its Planner."""
    good = make_toy(ToyConfig(K))
    planner = good._replace(**changes)
    return dataclasses.replace(TOY_DEPTH, name="toy_broken", make=lambda config: planner)


def _wrong_k(params, inputs, key):
    result = make_toy(ToyConfig(K)).plan(params, inputs, key)
    return result.replace(grasps=jax.tree.map(lambda x: x[:K - 1], result.grasps))


def _float_status(params, inputs, key):
    result = make_toy(ToyConfig(K)).plan(params, inputs, key)
    return result.replace(status=result.status.astype(jnp.float32))


def _unbatched_leaf_prepare(batch, *, gripper):
    inputs = make_toy(ToyConfig(K)).prepare(batch, gripper=gripper)
    return inputs.replace(pixel_size=jnp.float32(0.001))  # not broadcast to the batch


def _positional_gripper_prepare(batch, gripper):
    return make_toy(ToyConfig(K)).prepare(batch, gripper=gripper)


BROKEN = {
    "K": _broken(plan=_wrong_k),
    # (under the suite's jaxtyping checks PlanResult itself rejects it: either message)
    "status must be int32|parameter 'status'": _broken(plan=_float_status),
    "float arrays": _broken(init_params=lambda: {"height_weight": jnp.int32(1)}),
    "without the batch axes": _broken(prepare=_unbatched_leaf_prepare),
    "gripper must be keyword-only": _broken(prepare=_positional_gripper_prepare),
    "not cached": dataclasses.replace(
        TOY_DEPTH, name="toy_uncached", make=lambda config: make_toy.__wrapped__(config)),
    "gripper_kinds": dataclasses.replace(TOY_DEPTH, gripper_kinds=("two_fingers",)),
    "not a Planner": dataclasses.replace(TOY_DEPTH, make=lambda config: (lambda: None)),
}


@pytest.mark.parametrize("mistake", sorted(BROKEN))
def test_the_checker_rejects_a_broken_planner(mistake):
    problems = protocol_problems(BROKEN[mistake])
    assert any(re.search(mistake, message) for message in problems), problems


def test_every_input_kind_has_a_sample():
    assert set(SAMPLES) == set(protocol.InputKind)
    assert math.prod(_depth_sample((3, 2)).depth.shape[:2]) == 6


def test_plan_from_depth_checks_kind_and_num_grasps_before_making_anything():
    def make_fails(config):
        raise AssertionError("make called before the arguments were checked")

    image_entry = dataclasses.replace(TOY_DEPTH, name="toy_image", make=make_fails,
                                      input_kind=protocol.InputKind.BINARY_IMAGE)
    depth_entry = dataclasses.replace(TOY_DEPTH, name="toy_unmade", make=make_fails)
    gripper = GRIPPERS_OF_KIND["parallel_jaw"]()[0]
    try:
        for entry in (image_entry, depth_entry):
            protocol.register(entry)
        with pytest.raises(ValueError, match="name: planner 'toy_image' plans on binary"):
            protocol.plan_from_depth("toy_image", tabletop(0.6), gripper=gripper,
                                     key=jax.random.key(0))
        with pytest.raises(ValueError, match="name: planner 'toy_unmade' plans on depth"):
            protocol.plan_images("toy_unmade", _binary_image_sample(()), gripper=gripper,
                                 pixel_size=0.001, key=jax.random.key(0))
        for bad in (0, protocol.MAX_NUM_GRASPS + 1, True):  # (a float: test_bad_input)
            with pytest.raises(ValueError, match="num_grasps"):
                protocol.plan_from_depth("toy_unmade", tabletop(0.6), gripper=gripper,
                                         key=jax.random.key(0), num_grasps=bad)
    finally:
        for entry in (image_entry, depth_entry):
            protocol.REGISTRY.pop(entry.name, None)
