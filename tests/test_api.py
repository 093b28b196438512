"""Conventions of the public API (STYLE.md): explicit __all__, keyword-only options."""

import importlib
import inspect
import pkgutil

import pytest

import jaxgrasp

MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(jaxgrasp.__path__, "jaxgrasp.")
    if ".commands" not in m.name and not m.name.endswith("__main__")
)


# Entry points whose signature is fixed by convention elsewhere (console scripts).
EXEMPT = {"jaxgrasp.cli.main"}


def _public_functions(module):
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if (inspect.isfunction(obj) and obj.__module__ == module.__name__
                and f"{module.__name__}.{name}" not in EXEMPT):
            yield name, obj


@pytest.mark.parametrize("name", MODULES)
def test_module_declares_all_and_every_name_exists(name):
    module = importlib.import_module(name)
    assert hasattr(module, "__all__"), f"{name} has no __all__"
    for exported in module.__all__:
        assert hasattr(module, exported), f"{name}.__all__ names missing {exported!r}"


@pytest.mark.parametrize("name", MODULES)
def test_options_are_keyword_only(name):
    """A parameter with a default is an option: it must be keyword-only."""
    module = importlib.import_module(name)
    problems = []
    for fname, func in _public_functions(module):
        for i, p in enumerate(inspect.signature(func).parameters.values()):
            keyword_only = p.kind in (p.KEYWORD_ONLY, p.VAR_KEYWORD)
            if p.default is not inspect.Parameter.empty and not keyword_only:
                problems.append(f"{fname}: option {p.name!r} should be keyword-only")
            is_config = p.name == "config" or (
                p.name == "gripper" and "GripperSpec" in str(p.annotation))
            if is_config and i > 0 and not keyword_only:
                problems.append(f"{fname}: {p.name!r} should be keyword-only")
    assert not problems, f"{name}: " + "; ".join(problems)


@pytest.mark.parametrize("name", MODULES)
def test_key_comes_before_data(name):
    module = importlib.import_module(name)
    for fname, func in _public_functions(module):
        params = list(inspect.signature(func).parameters.values())
        positional = [
            p.name for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
        ]
        if "key" in positional:
            allowed = {"key", "params", "inputs"}  # the protocol's plan(params, inputs, key)
            before = positional[: positional.index("key")]
            assert set(before) <= allowed, f"{name}.{fname}: key must come before data"


def test_public_functions_have_docstrings():
    missing = []
    for name in MODULES:
        module = importlib.import_module(name)
        for fname, func in _public_functions(module):
            if not (func.__doc__ or "").strip():
                missing.append(f"{name}.{fname}")
    assert not missing, f"public functions without a docstring: {missing}"
