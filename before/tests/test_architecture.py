"""The architecture of DESIGN.md, enforced: import-linter's contracts, and no test imports."""

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_import_linter_contracts_hold():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    if not Path(exe).exists():
        pytest.fail("lint-imports not found: install the dev extras (import-linter)")
    run = subprocess.run([exe, "--config", str(ROOT / ".importlinter")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]


def _scripts(folder):
    """The library's modules; the experiments except the benchmarks.

    Benchmarks (experiments/bench_*.py) time the JAX kernels against the NumPy/OpenCV
    references that live in tests/, so they alone load them.
    """
    paths = sorted((ROOT / folder).rglob("*.py"))
    return [p for p in paths if folder == "jaxgrasp" or not p.name.startswith("bench_")]


@pytest.mark.parametrize("folder", ["jaxgrasp", "experiments"])
def test_library_and_experiments_never_import_tests(folder):
    offenders = []
    for path in _scripts(folder):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            offenders += [f"{path.relative_to(ROOT)}:{node.lineno}" for n in names
                          if n.split(".")[0] in ("tests", "conftest")
                          or n.split(".")[0].startswith("reference_")]
    assert not offenders


def test_jaxtyping_checks_are_active_on_the_checked_modules():
    """tests/conftest.py's import hook: a wrong shape at a checked function fails loudly."""
    import os

    import jaxtyping
    import numpy as np

    from jaxgrasp.perception import plane

    if os.environ.get("JAXGRASP_NO_JAXTYPING") == "1":
        pytest.skip("runtime shape checks turned off (JAXGRASP_NO_JAXTYPING=1)")
    points = np.zeros((10, 2), np.float32)  # [N, 3] expected
    with pytest.raises(jaxtyping.TypeCheckError):
        plane.least_squares_plane(points, np.ones(10, np.float32))
