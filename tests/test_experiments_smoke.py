"""Every experiment script runs at its ``--smoke`` size (issue 12, item 5).

Each ``experiments/*.py`` is run as a subprocess from the repository root,

    python experiments/NAME.py --smoke [--out TMP/NAME]

with ``JAX_PLATFORMS=cpu``, ``MUJOCO_GL=egl`` and ``JAXGRASP_NO_COMPILE_CACHE=1`` (no warm
cache), and must exit 0, print something, and (where it takes ``--out``) write its files
there. ``--out`` is given as a path that does not exist yet, so a script whose ``--out`` is a
file and one whose ``--out`` is a folder are both checked. A script without a ``--smoke``
option fails here, so a new script cannot slip past CI untested.

The scripts run concurrently, ``JAXGRASP_SMOKE_WORKERS`` at a time (default: the CPU count,
at most 4), once per pytest session for the scripts that the session selected; each test
then checks one script's result. Modules starting with ``_`` are helpers, not scripts.
"""

from __future__ import annotations

import ast
import concurrent.futures
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "experiments"
SCRIPTS = sorted(p for p in EXPERIMENTS.glob("*.py") if not p.name.startswith("_"))
TIMEOUT_S = int(os.environ.get("JAXGRASP_SMOKE_TIMEOUT", "600"))
# CPython 3.11's AST constructor keeps its recursion depth per interpreter, so `ast.parse` from
# two threads at once can fail ("AST constructor recursion depth mismatch"): the runs below
# parse their script from worker threads, one at a time under this lock.
_PARSE_LOCK = threading.Lock()


def _options(path: Path) -> set[str]:
    """The ``--options`` a script's argparse parser declares (read from its source)."""
    found = set()
    with _PARSE_LOCK:
        tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                and node.func.attr == "add_argument":
            found |= {a.value for a in node.args
                      if isinstance(a, ast.Constant) and isinstance(a.value, str)
                      and a.value.startswith("--")}
    return found


def _has_main_guard(path: Path) -> bool:
    with _PARSE_LOCK:
        tree = ast.parse(path.read_text(), filename=str(path))
    return any(isinstance(n, ast.If) and "__main__" in ast.unparse(n.test) for n in tree.body)


def command(path: Path, out: Path) -> list[str]:
    """The smoke command line of one script (``--out`` only where the script takes it)."""
    name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    argv = [sys.executable, str(name), "--smoke"]
    if "--out" in _options(path):
        argv += ["--out", str(out)]
    return argv


def _run(path: Path, out_root: Path) -> dict:
    out = out_root / path.stem
    # unbuffered: a script killed at the timeout still shows how far it got
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl", JAXGRASP_NO_COMPILE_CACHE="1",
               PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("JAXGRASP_JAXTYPING", None)
    argv = command(path, out)
    t0 = time.perf_counter()
    try:
        done = subprocess.run(argv, cwd=str(ROOT), env=env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
        rc, stdout, stderr = done.returncode, done.stdout, done.stderr
    except subprocess.TimeoutExpired as e:
        rc = "timeout"
        stdout = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        stderr = e.stderr.decode() if isinstance(e.stderr, bytes) else (e.stderr or "")
    return dict(argv=argv, rc=rc, stdout=stdout, stderr=stderr, out=out,
                takes_out="--out" in argv, seconds=time.perf_counter() - t0)


def _selected(session) -> list[Path]:
    """The scripts whose run test this session collected (``-k`` selects a few)."""
    names = {item.callspec.params["script"].name for item in session.items
             if getattr(item, "originalname", None) == "test_smoke_run"
             and hasattr(item, "callspec")}
    return [p for p in SCRIPTS if p.name in names and "--smoke" in _options(p)]


@pytest.fixture(scope="module")
def smoke_runs(request, tmp_path_factory) -> dict[str, dict]:
    """Runs every selected script once, concurrently; name -> result."""
    out_root = tmp_path_factory.mktemp("smoke")
    scripts = _selected(request.session)
    workers = int(os.environ.get("JAXGRASP_SMOKE_WORKERS", min(4, os.cpu_count() or 1)))
    t0 = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        runs = dict(zip([p.name for p in scripts],
                        pool.map(lambda p: _run(p, out_root), scripts)))
    total = time.perf_counter() - t0
    summary = ", ".join(f"{n} {r['seconds']:.0f}s" for n, r in
                        sorted(runs.items(), key=lambda kv: -kv[1]["seconds"]))
    print(f"\nsmoke runs: {len(runs)} scripts in {total:.0f} s with {workers} workers: {summary}")
    return runs


def _tail(text: str, n: int = 3000) -> str:
    return text[-n:]


def test_scripts_are_found():
    assert len(SCRIPTS) >= 10, SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_script_has_smoke_option(script):
    options = _options(script)
    assert "--smoke" in options, (
        f"experiments/{script.name} has no --smoke option: every experiment script needs one "
        "(one scene / a few steps, well under a minute on 2 cores) that this test runs")
    assert _has_main_guard(script), f"experiments/{script.name} has no __main__ guard"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_smoke_run(script, smoke_runs):
    if script.name not in smoke_runs:
        pytest.fail(f"experiments/{script.name} was not run (it has no --smoke option)")
    run = smoke_runs[script.name]
    where = f"{' '.join(run['argv'][1:])} ({run['seconds']:.0f} s)"
    assert run["rc"] == 0, (f"{where} exited {run['rc']}\n--- stdout\n{_tail(run['stdout'])}"
                            f"\n--- stderr\n{_tail(run['stderr'])}")
    assert run["stdout"].strip(), f"{where} printed nothing"
    if run["takes_out"]:
        out: Path = run["out"]
        assert out.exists(), f"{where} wrote nothing at --out {out}"
        if out.is_dir():
            files = [p for p in out.rglob("*") if p.is_file()]
            assert files, f"{where}: --out folder {out} is empty"
            assert all(p.stat().st_size > 0 for p in files), f"{where}: empty files {files}"
        else:
            assert out.stat().st_size > 0, f"{where}: --out file {out} is empty"


def test_a_script_without_smoke_is_caught(tmp_path):
    """The option check fails on a script that has no --smoke (the test can fail)."""
    bad = tmp_path / "bad.py"
    bad.write_text("import argparse\np = argparse.ArgumentParser()\n"
                   "p.add_argument('--out')\np.add_argument('--quick', action='store_true')\n"
                   "if __name__ == '__main__':\n    p.parse_args()\n")
    good = tmp_path / "good.py"
    good.write_text(bad.read_text().replace("'--quick'", "'--smoke'"))
    assert "--smoke" not in _options(bad) and "--out" in _options(bad)
    assert "--smoke" in _options(good) and _has_main_guard(good)
    with pytest.raises(AssertionError, match="no --smoke"):
        test_script_has_smoke_option(bad)
    test_script_has_smoke_option(good)


def test_a_failing_script_is_reported(tmp_path):
    """A smoke run that exits non-zero, or writes nothing at --out, fails the run check."""
    script = tmp_path / "broken.py"
    script.write_text("import argparse, sys\np = argparse.ArgumentParser()\n"
                      "p.add_argument('--smoke', action='store_true')\np.add_argument('--out')\n"
                      "a = p.parse_args()\nprint('start')\n"
                      "if __name__ == '__main__':\n    sys.exit(3)\n")
    run = _run(script, tmp_path)
    with pytest.raises(AssertionError, match="exited 3"):
        test_smoke_run(script, {script.name: run})
    script.write_text(script.read_text().replace("sys.exit(3)", "sys.exit(0)"))
    run = _run(script, tmp_path)
    with pytest.raises(AssertionError, match="wrote nothing"):
        test_smoke_run(script, {script.name: run})
