"""Process set-up (jaxgrasp.runtime): compilation cache, logging levels, quiet MJX import.

Whatever changes global state (JAX's cache, the mjx import) runs in a subprocess, so that the
test process keeps the cache off (conftest.py) and its own import order.
"""

import importlib.util
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from jaxgrasp import runtime
from jaxgrasp.cli import build_parser

REPO = Path(__file__).resolve().parents[1]
WARP_ABSENT = importlib.util.find_spec("warp") is None


def _run(code: str, *, env_extra: dict, cwd: Path) -> subprocess.CompletedProcess:
    """``python -c code`` with the test env minus the cache opt-out, plus ``env_extra``."""
    env = {k: v for k, v in os.environ.items()
           if k not in (runtime.COMPILE_CACHE_OPT_OUT_ENV, "JAX_COMPILATION_CACHE_DIR")}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    env.update(env_extra)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=300)


_COMPILE_ONCE = """
import json, jax, jax.numpy as jnp
from jaxgrasp import runtime
path = runtime.enable_compilation_cache()
jax.block_until_ready(jax.jit(lambda x: jnp.sin(x) @ x.T)(jnp.ones((8, 8))))
print(json.dumps({"path": None if path is None else str(path),
                  "jax_dir": jax.config.jax_compilation_cache_dir}))
"""


def test_cache_goes_to_the_user_cache_dir(tmp_path):
    xdg = tmp_path / "xdg"
    r = _run(_COMPILE_ONCE, env_extra={"XDG_CACHE_HOME": str(xdg)}, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    expected = xdg / "jaxgrasp" / "jax"
    assert Path(got["path"]) == expected and Path(got["jax_dir"]) == expected
    assert any(expected.iterdir()), "the jitted function was not written to the cache"


def test_an_explicit_cache_dir_and_a_users_jax_setting_are_honoured(tmp_path):
    code = _COMPILE_ONCE.replace("enable_compilation_cache()",
                                 f"enable_compilation_cache(cache_dir={str(tmp_path / 'mine')!r})")
    r = _run(code, env_extra={"XDG_CACHE_HOME": str(tmp_path / "xdg")}, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert Path(json.loads(r.stdout)["path"]) == tmp_path / "mine"
    assert any((tmp_path / "mine").iterdir())
    assert not (tmp_path / "xdg").exists()
    # A folder chosen through JAX's own setting wins over ours.
    r = _run(_COMPILE_ONCE, env_extra={"XDG_CACHE_HOME": str(tmp_path / "xdg"),
                                       "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "theirs")},
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert Path(json.loads(r.stdout)["path"]) == tmp_path / "theirs"
    assert not (tmp_path / "xdg").exists()


@pytest.mark.parametrize("value", ["1", "yes", "true"])
def test_env_opt_out_leaves_jax_alone(tmp_path, monkeypatch, value):
    monkeypatch.setenv(runtime.COMPILE_CACHE_OPT_OUT_ENV, value)
    before = jax.config.jax_compilation_cache_dir
    assert runtime.enable_compilation_cache(cache_dir=tmp_path / "c") is None
    assert jax.config.jax_compilation_cache_dir == before
    assert not (tmp_path / "c").exists()


def test_enabled_false_leaves_jax_alone(tmp_path, monkeypatch):
    monkeypatch.delenv(runtime.COMPILE_CACHE_OPT_OUT_ENV, raising=False)
    before = jax.config.jax_compilation_cache_dir
    assert runtime.enable_compilation_cache(cache_dir=tmp_path / "c", enabled=False) is None
    assert jax.config.jax_compilation_cache_dir == before
    assert not (tmp_path / "c").exists()


def test_bad_arguments_name_themselves():
    with pytest.raises(TypeError, match="cache_dir"):
        runtime.enable_compilation_cache(cache_dir=3)
    with pytest.raises(TypeError, match="enabled"):
        runtime.enable_compilation_cache(enabled="no")
    with pytest.raises(ValueError, match="verbosity"):
        runtime.configure_logging(2)
    with pytest.raises(ValueError, match="verbosity"):
        runtime.configure_logging(True)


def test_the_tests_run_without_the_cache():
    assert os.environ[runtime.COMPILE_CACHE_OPT_OUT_ENV] == "1"
    assert not jax.config.jax_compilation_cache_dir


def test_importing_the_library_changes_no_global_config(tmp_path):
    code = ("import json, logging, jax, jaxgrasp, jaxgrasp.scene.render, jaxgrasp.sim, "
            "jaxgrasp.planners.planar_slices\n"
            "log = logging.getLogger('jaxgrasp')\n"
            "print(json.dumps({'dir': jax.config.jax_compilation_cache_dir, "
            "'handlers': len(log.handlers), 'level': log.level}))")
    r = _run(code, env_extra={"XDG_CACHE_HOME": str(tmp_path / "xdg")}, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # Only our JSON line on stdout: the mjx import sites print nothing there.
    assert json.loads(r.stdout) == {"dir": None, "handlers": 0, "level": logging.NOTSET}
    assert not (tmp_path / "xdg").exists()


def test_import_mjx_captures_the_warp_lines_and_logs_them_at_debug(tmp_path):
    code = ("import logging, sys\n"
            "logging.basicConfig(level=logging.DEBUG, stream=sys.stderr)\n"
            "from jaxgrasp.runtime import import_mjx\n"
            "mjx = import_mjx()\n"
            "assert mjx is sys.modules['mujoco.mjx'] and hasattr(mjx, 'put_model')\n"
            "assert import_mjx() is mjx\n")
    r = _run(code, env_extra={}, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    if WARP_ABSENT:
        assert "DEBUG:jaxgrasp:mujoco.mjx on import: Failed to import warp" in r.stderr


_CLI = """
import sys
from jaxgrasp.cli import main
rc = main(sys.argv[1:])
print("mjx imported" if "mujoco.mjx" in sys.modules else "mjx not imported", file=sys.stderr)
sys.exit(rc)
"""


def _cli(tmp_path, *argv):
    """``jaxgrasp render`` of a missing scene (imports MJX, then fails cheaply)."""
    r = subprocess.run([sys.executable, "-c", _CLI, *argv], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300,
                       env={**{k: v for k, v in os.environ.items()
                               if k != runtime.COMPILE_CACHE_OPT_OUT_ENV},
                            "PYTHONPATH": str(REPO), "XDG_CACHE_HOME": str(tmp_path / "xdg")})
    assert "mjx imported" in r.stderr, "this command no longer imports MJX: pick another"
    return r


def test_cli_stdout_has_no_warp_text_and_the_flags_work(tmp_path):
    r = _cli(tmp_path, "render", "--scene", "missing.yaml")
    assert r.returncode == 2 and "missing.yaml" in r.stderr
    assert r.stdout == ""
    assert "Failed to import" not in r.stderr  # DEBUG is hidden by default
    assert (tmp_path / "xdg" / "jaxgrasp" / "jax").is_dir()  # the cache is on for commands

    r = _cli(tmp_path, "render", "--scene", "missing.yaml", "--verbose", "--no-compile-cache")
    assert r.returncode == 2 and r.stdout == ""
    if WARP_ABSENT:
        assert "jaxgrasp: mujoco.mjx on import: Failed to import warp" in r.stderr
    assert "persistent compilation cache off" in r.stderr


def test_no_compile_cache_flag_keeps_the_cache_folder_away(tmp_path):
    r = _cli(tmp_path, "--no-compile-cache", "--quiet", "render", "--scene", "missing.yaml")
    assert r.returncode == 2 and r.stdout == ""
    assert not (tmp_path / "xdg").exists()


def test_help_stdout_is_clean():
    r = subprocess.run([sys.executable, "-m", "jaxgrasp.cli", "--help"], capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0
    assert r.stdout.startswith("usage: jaxgrasp") and "Failed to import" not in r.stdout
    assert "--no-compile-cache" in r.stdout


@pytest.mark.parametrize("argv, verbosity, cache", [
    (["demo"], 0, True),
    (["--verbose", "demo"], 1, True),
    (["demo", "-q"], -1, True),
    (["-q", "demo", "--no-compile-cache"], -1, False),
    (["templates", "info", "lib.npz", "-v"], 1, True),
])
def test_global_flags_before_or_after_the_subcommand(argv, verbosity, cache):
    args = build_parser().parse_args(argv)
    assert (args.verbosity, args.compile_cache) == (verbosity, cache)


def test_verbose_and_quiet_together_are_rejected(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["-v", "-q", "demo"])
    assert e.value.code == 2
    assert "--quiet" in capsys.readouterr().err


@pytest.fixture
def restore_logging_and_progress():
    log = logging.getLogger(runtime.LOGGER_NAME)
    level, handlers = log.level, list(log.handlers)
    yield log
    log.setLevel(level)
    log.handlers[:] = handlers
    runtime.set_progress(None)


@pytest.mark.parametrize("verbosity, level", [(-1, logging.WARNING), (0, logging.INFO),
                                              (1, logging.DEBUG)])
def test_logging_levels(restore_logging_and_progress, verbosity, level, capsys):
    log = runtime.configure_logging(verbosity)
    runtime.configure_logging(verbosity)  # twice: still one handler
    assert log is restore_logging_and_progress and log.level == level
    ours = [h for h in log.handlers if isinstance(h, logging.StreamHandler)
            and h.get_name() == "jaxgrasp.runtime.stderr"]
    assert len(ours) == 1
    ours[0].stream = sys.stderr  # capsys swapped stderr after the handler was made
    log.debug("a debug line")
    log.info("an info line")
    log.warning("a warning line")
    err = capsys.readouterr().err
    assert ("a debug line" in err) == (verbosity >= 1)
    assert ("an info line" in err) == (verbosity >= 0)
    assert "jaxgrasp: a warning line" in err


def test_progress_passes_items_through_and_draws_on_stderr(restore_logging_and_progress,
                                                           monkeypatch, capsys):
    monkeypatch.setattr(runtime, "PROGRESS_DELAY_SECS", 0.0)
    runtime.set_progress(True)
    assert list(runtime.progress(range(3), desc="work", unit="scene")) == [0, 1, 2]
    captured = capsys.readouterr()
    assert "work:" in captured.err and "/3 [" in captured.err and captured.out == ""
    runtime.configure_logging(-1)  # --quiet: no bar
    assert list(runtime.progress(iter("ab"), total=2, desc="work")) == ["a", "b"]
    assert "work" not in capsys.readouterr().err
    with pytest.raises(TypeError, match="enabled"):
        runtime.set_progress("yes")
