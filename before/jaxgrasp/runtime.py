"""Process set-up for the ``jaxgrasp`` command and the experiment scripts (impure, host-side).

Nothing here runs on ``import jaxgrasp``: a library must not change global JAX or logging
configuration on import. The command line (:mod:`jaxgrasp.cli`) and the scripts in
``experiments/`` call these helpers once, at start-up, before anything is compiled:

- :func:`enable_compilation_cache`: JAX's persistent compilation cache in the user's cache
  folder (``platformdirs.user_cache_dir("jaxgrasp")/jax``), so that the second
  ``jaxgrasp demo`` loads the planner and rollout executables instead of compiling them again
  (10-30 s per compile on 2 CPU cores). Opt out with ``JAXGRASP_NO_COMPILE_CACHE=1`` or the
  CLI's ``--no-compile-cache``; a cache folder the user gave JAX (``JAX_COMPILATION_CACHE_DIR``)
  is left as it is. Clear the cache by deleting the folder.
- :func:`configure_logging`: ``--verbose`` / ``--quiet`` as levels of the ``"jaxgrasp"``
  logger, written to stderr.
- :func:`import_mjx`: imports ``mujoco.mjx`` with its import-time prints captured (mujoco-mjx
  3.17's ``mujoco/mjx/warp/__init__.py`` prints "Failed to import warp: ..." and "Failed to
  import mujoco_warp: ..." to stdout when the optional ``warp`` package is absent, which
  reads as a broken install and breaks JSON on stdout) and re-logs them at DEBUG. Every
  library module that needs MJX imports it through this helper.
- :func:`progress`: a tqdm progress bar on stderr for loops that take more than a few
  seconds; off under ``--quiet``, when stderr is not a terminal, or with
  :func:`set_progress` ``(False)``.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType
from typing import TypeVar

__all__ = [
    "COMPILE_CACHE_OPT_OUT_ENV",
    "LOGGER_NAME",
    "MIN_COMPILE_TIME_SECS",
    "PROGRESS_DELAY_SECS",
    "configure_logging",
    "default_cache_dir",
    "enable_compilation_cache",
    "import_mjx",
    "progress",
    "set_progress",
]

LOGGER_NAME = "jaxgrasp"
COMPILE_CACHE_OPT_OUT_ENV = "JAXGRASP_NO_COMPILE_CACHE"
# Compiles shorter than this are not written to the cache. The planner and rollout compiles
# take seconds; the many small eager-op compiles of a command (10-200 ms each on 2 cores) add
# up to seconds too, so they are cached as well.
MIN_COMPILE_TIME_SECS = 0.0
PROGRESS_DELAY_SECS = 2.0  # a bar appears only once a loop has run this long

_T = TypeVar("_T")
_FALSE_WORDS = ("", "0", "false", "no", "off")
_HANDLER_NAME = "jaxgrasp.runtime.stderr"
_progress_enabled: bool | None = None  # None: on when stderr is a terminal

logger = logging.getLogger(LOGGER_NAME)


def default_cache_dir() -> Path:
    """``platformdirs.user_cache_dir("jaxgrasp") / "jax"`` (honours ``XDG_CACHE_HOME``)."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("jaxgrasp")) / "jax"


def _opted_out() -> bool:
    return os.environ.get(COMPILE_CACHE_OPT_OUT_ENV, "").strip().lower() not in _FALSE_WORDS


def enable_compilation_cache(*, cache_dir: str | os.PathLike | None = None,
                             enabled: bool = True) -> Path | None:
    """Turns on JAX's persistent compilation cache for this process (impure: global config).

    Call it once at process start-up, before the first compile (a compile that already
    happened without the cache is not cached afterwards).

    Args:
      cache_dir: the cache folder; None: :func:`default_cache_dir`.
      enabled: False (the CLI's ``--no-compile-cache``) leaves JAX's configuration alone.
    Returns:
      The folder in use, or None when the cache stays off: ``enabled=False``, the
      ``JAXGRASP_NO_COMPILE_CACHE`` environment variable set (to anything but 0/false/no/off),
      or a folder already chosen through JAX's own ``jax_compilation_cache_dir`` setting
      (then that folder is returned and nothing is changed).
    """
    if not isinstance(enabled, bool):
        raise TypeError(f"enabled must be a bool, got {type(enabled).__name__}")
    if not isinstance(cache_dir, (str, os.PathLike, type(None))):
        raise TypeError(f"cache_dir must be a path or None, got {type(cache_dir).__name__}")
    if not enabled or _opted_out():
        logger.debug("persistent compilation cache off")
        return None
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    existing = jax.config.jax_compilation_cache_dir
    if existing:
        logger.debug("persistent compilation cache already set by JAX config: %s", existing)
        return Path(existing)
    path = default_cache_dir() if cache_dir is None else Path(cache_dir)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a read-only home must not stop a command
        logger.warning("compilation cache disabled: cannot create %s (%s)", path, e)
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_SECS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)  # no size floor
    compilation_cache.reset_cache()  # take the new folder even if JAX already compiled
    logger.debug("persistent compilation cache: %s", path)
    return path


def configure_logging(verbosity: int) -> logging.Logger:
    """Levels of the ``"jaxgrasp"`` logger for a command (impure: global logging state).

    Args:
      verbosity: -1 (``--quiet``: warnings and errors only, no progress bars), 0 (info), 1
        (``--verbose``: debug, including the text mujoco-mjx printed on import).
    Returns:
      The ``"jaxgrasp"`` logger, with one stderr handler (added once per process).
    """
    if isinstance(verbosity, bool) or not isinstance(verbosity, int) or not -1 <= verbosity <= 1:
        raise ValueError(f"verbosity must be -1, 0 or 1, got {verbosity!r}")
    level = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}[verbosity]
    logger.setLevel(level)
    handler = next((h for h in logger.handlers if h.get_name() == _HANDLER_NAME), None)
    if handler is None:
        handler = logging.StreamHandler(sys.stderr)
        handler.set_name(_HANDLER_NAME)
        handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        logger.addHandler(handler)
    handler.setLevel(level)
    if verbosity < 0:
        set_progress(False)
    return logger


def import_mjx() -> ModuleType:
    """``mujoco.mjx``, imported with what it prints on stdout captured and logged at DEBUG."""
    module = sys.modules.get("mujoco.mjx")
    if module is not None:
        return module
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        from mujoco import mjx
    for line in captured.getvalue().splitlines():
        if line.strip():
            logger.debug("mujoco.mjx on import: %s", line.strip())
    return mjx


def set_progress(enabled: bool | None) -> None:
    """Progress bars on (True), off (False) or on only when stderr is a terminal (None)."""
    global _progress_enabled
    if enabled is not None and not isinstance(enabled, bool):
        raise TypeError(f"enabled must be a bool or None, got {type(enabled).__name__}")
    _progress_enabled = enabled


def progress(iterable: Iterable[_T], *, total: int | None = None, desc: str | None = None,
             unit: str = "it") -> Iterable[_T]:
    """``iterable`` with a tqdm bar on stderr, shown once the loop has run a few seconds.

    Args:
      iterable: what to loop over.
      total: its length when ``len(iterable)`` does not work.
      desc: a short label.
      unit: what one item is ("scene", "grasp", "chunk").
    Returns:
      An iterable of the same items; the bar is off under ``--quiet``, after
      ``set_progress(False)``, and (by default) when stderr is not a terminal.
    """
    from tqdm import tqdm

    disable = None if _progress_enabled is None else not _progress_enabled
    return tqdm(iterable, total=total, desc=desc, unit=unit, file=sys.stderr, disable=disable,
                delay=PROGRESS_DELAY_SECS, leave=False, dynamic_ncols=True)
