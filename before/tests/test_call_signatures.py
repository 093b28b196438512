"""Every call from experiments/ and jaxgrasp/commands/ into jaxgrasp binds to the callee.

A script that calls a library function with a keyword that was renamed, or with one
positional argument too many, only fails when someone runs it. This test reads each script's
source (without running it), resolves the names it imported from ``jaxgrasp``, and binds
every call's arguments to the callee's signature with ``inspect.Signature.bind``.
Calls with ``*args`` or ``**kwargs`` splats are bound as far as they can be (known keywords
must exist; the count of positionals is not checked).
"""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sorted([*ROOT.glob("experiments/*.py"), *ROOT.glob("jaxgrasp/commands/*.py")])


def _bindings(tree: ast.Module) -> dict[str, tuple[str, str | None]]:
    """Local name -> (module, attribute or None for a module) for jaxgrasp imports."""
    names: dict[str, tuple[str, str | None]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "jaxgrasp":
            for alias in node.names:
                names[alias.asname or alias.name] = (node.module, alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "jaxgrasp" and alias.asname:
                    names[alias.asname] = (alias.name, None)
    return names


def _resolve(binding: tuple[str, str | None]):
    module_name, attr = binding
    module = importlib.import_module(module_name)
    if attr is None:
        return module
    if hasattr(module, attr):
        return getattr(module, attr)
    return importlib.import_module(f"{module_name}.{attr}")  # a sub-module


def _callee(func: ast.expr, names, cache):
    """The object a call's func expression refers to, or None when it is not jaxgrasp's."""
    chain: list[str] = []
    while isinstance(func, ast.Attribute):
        chain.append(func.attr)
        func = func.value
    if not isinstance(func, ast.Name) or func.id not in names:
        return None
    if func.id not in cache:
        cache[func.id] = _resolve(names[func.id])
    obj = cache[func.id]
    for attr in reversed(chain):
        if not inspect.ismodule(obj) and not inspect.isclass(obj):
            return None  # a method of an instance: its type is not known statically
        if not hasattr(obj, attr):
            if inspect.ismodule(obj):
                raise AttributeError(f"{obj.__name__} has no attribute {attr!r}")
            return None
        obj = getattr(obj, attr)
    return obj if callable(obj) else None


def _calls(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    names = _bindings(tree)
    cache: dict = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node, _callee(node.func, names, cache)


def _check_call(node: ast.Call, callee) -> str | None:
    try:
        signature = inspect.signature(callee)
    except (TypeError, ValueError):
        return None  # builtins and C functions without a signature
    star_args = any(isinstance(a, ast.Starred) for a in node.args)
    star_kwargs = any(k.arg is None for k in node.keywords)
    keywords = {k.arg: object() for k in node.keywords if k.arg is not None}
    if star_args or star_kwargs:
        params = signature.parameters
        takes_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
        unknown = [k for k in keywords if k not in params and not takes_any]
        return f"unknown keywords {unknown}" if unknown else None
    args = [object() for _ in node.args]
    try:
        signature.bind(*args, **keywords)
    except TypeError as e:
        return str(e)
    return None


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_call_binds_to_its_callee(path):
    problems = []
    for node, callee in _calls(path):
        if callee is None:
            continue
        problem = _check_call(node, callee)
        if problem:
            name = getattr(callee, "__qualname__", repr(callee))
            problems.append(f"{path.name}:{node.lineno}: {name}(...): {problem}")
    assert not problems, "\n".join(problems)


def test_the_checker_catches_a_bad_keyword_and_a_missing_argument(tmp_path):
    script = tmp_path / "bad.py"
    script.write_text(
        "from jaxgrasp.grippers import load_gripper\n"
        "from jaxgrasp import io\n"
        "load_gripper('pr2', colour='red')\n"
        "io.read_intrinsics()\n"
        "load_gripper('pr2')\n"
    )
    found = [(node.lineno, _check_call(node, callee)) for node, callee in _calls(script)
             if callee is not None]
    assert [line for line, problem in found if problem] == [3, 4]


def test_the_scripts_are_found_and_their_calls_resolved():
    assert len(SCRIPTS) >= 10
    resolved = sum(1 for path in SCRIPTS for _, callee in _calls(path) if callee is not None)
    assert resolved >= 100  # 215 when this test was written
