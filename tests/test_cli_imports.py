"""``jaxgrasp --help`` imports nothing heavy: the parser is built without JAX or MuJoCo.

The sub-commands import JAX, MuJoCo and the planners inside their ``run`` functions
(``jaxgrasp.commands``), and ``import jaxgrasp`` resolves its re-exports lazily, so help and
argument errors come back at once. Each check runs in a fresh interpreter, where
``sys.modules`` shows exactly what building and using the parser imported.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("jax", "jaxlib", "mujoco", "scipy")

# Builds the parser, prints --help of the top level and of every sub-command (nested ones
# included), and reports the heavy modules then imported, as JSON on the last line.
_PROBE = r"""
import contextlib, io, json, sys
from jaxgrasp.cli import _all_subparsers, build_parser, main
import argparse

def helps(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main(argv)
        except SystemExit as e:
            assert e.code == 0, (argv, e.code)
    return buf.getvalue()

texts = {"": helps(["--help"])}
parser = build_parser()
def walk(action, prefix):
    for name, sub in action.choices.items():
        texts[" ".join([*prefix, name])] = helps([*prefix, name, "--help"])
        for nested in sub._actions:
            if isinstance(nested, argparse._SubParsersAction):
                walk(nested, [*prefix, name])
for a in parser._actions:
    if isinstance(a, argparse._SubParsersAction):
        walk(a, [])
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(HEAVY))
print(json.dumps({"heavy": heavy, "helps": {k: len(v) for k, v in texts.items()}}))
"""


def _probe(code: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", f"HEAVY = {HEAVY!r}\n{code}"], env=env,
                         cwd=str(ROOT), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_of_every_subcommand_imports_no_jax():
    found = _probe(_PROBE)
    assert found["heavy"] == []
    names = set(found["helps"])
    assert {"", "plan", "demo", "evaluate", "render", "templates", "templates plan"} <= names
    assert all(length > 100 for length in found["helps"].values()), found["helps"]


def test_an_argument_error_imports_no_jax():
    code = (
        "import contextlib, io, json, sys\n"
        "from jaxgrasp.cli import main\n"
        "err = io.StringIO()\n"
        "with contextlib.redirect_stderr(err):\n"
        "    try:\n"
        "        main(['plan', '--depth', 'd.npy', '--intrinsics', 'k.json', '--planner', 'x'])\n"
        "    except SystemExit as e:\n"
        "        code = e.code\n"
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & set(HEAVY))\n"
        "print(json.dumps({'heavy': heavy, 'code': code, 'err': err.getvalue()}))\n"
    )
    found = _probe(code)
    assert found["code"] == 2
    assert "invalid choice: 'x'" in found["err"]
    assert found["heavy"] == []


def test_the_probe_sees_a_heavy_import():
    """The check can fail: a parser that imports JAX is reported."""
    found = _probe("import json, sys\nimport jax\n"
                   "print(json.dumps({'heavy': sorted({m.split('.')[0] for m in sys.modules}"
                   " & set(HEAVY))}))")
    assert "jax" in found["heavy"]


def test_the_plan_parser_lists_the_registry():
    """plan's --planner choices and --num-grasps limit, written out so that the parser needs
    no JAX, are the registry's (a planner added to the registry must be added there)."""
    from jaxgrasp.commands import plan as plan_command
    from jaxgrasp.planners import DEPTH_PLANNERS, MAX_NUM_GRASPS

    assert plan_command.DEPTH_PLANNERS == DEPTH_PLANNERS
    assert plan_command.MAX_NUM_GRASPS == MAX_NUM_GRASPS


def test_lazy_top_level_reexports_resolve():
    import jaxgrasp
    from jaxgrasp import types

    assert jaxgrasp.Camera is types.Camera
    assert set(jaxgrasp.__all__) <= set(dir(jaxgrasp))
    assert jaxgrasp.types is types
    try:
        jaxgrasp.not_a_name  # noqa: B018
    except AttributeError as e:
        assert "not_a_name" in str(e)
    else:
        raise AssertionError("an unknown attribute must raise AttributeError")
