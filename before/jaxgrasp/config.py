"""The one YAML loader and the one validation helper for configs.

Every planner config is a frozen dataclass whose ``__post_init__`` states its bounds with
:func:`validate`, and every YAML file under ``configs/`` is read by :func:`load_yaml`
(format version checked, unknown keys named) and split into a config and a params mapping
by :func:`split_config`. Files are parsed once per process and modification time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = [
    "Bound",
    "config_dir",
    "load_yaml",
    "split_config",
    "validate",
]


def config_dir() -> Path:
    """The repository's configs/ folder (next to the package in a source checkout)."""
    return Path(__file__).resolve().parent.parent / "configs"


@dataclasses.dataclass(frozen=True)
class Bound:
    """A field's allowed values: ``low <= value <= high`` (``low < value`` when ``open_low``).

    ``integer`` demands a Python or NumPy integer (not a bool); ``choices`` a member of a set.
    """

    low: float | None = None
    high: float | None = None
    integer: bool = False
    open_low: bool = False
    choices: tuple | None = None

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is outside the bound, or None."""
        if self.choices is not None:
            return None if value in self.choices else f"one of {list(self.choices)}"
        if isinstance(value, bool):
            return "a number, not a bool"
        if self.integer and not isinstance(value, int | np.integer):
            return "an int" + self._range()
        if not isinstance(value, int | float | np.integer | np.floating) or math.isnan(value):
            return "a number" + self._range()
        below = False
        if self.low is not None:
            below = value <= self.low if self.open_low else value < self.low
        above = self.high is not None and value > self.high
        return ("an int" if self.integer else "a number") + self._range() \
            if below or above else None

    def _range(self) -> str:
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.open_low else '>='} {self.low}")
        if self.high is not None:
            parts.append(f"<= {self.high}")
        return (" " + " and ".join(parts)) if parts else ""


POSITIVE = Bound(low=0, open_low=True)
NON_NEGATIVE = Bound(low=0)


def validate(obj: Any, **bounds: Bound) -> None:
    """Raises ValueError ``Class.field must be ..., got value`` for the first bad field."""
    cls = type(obj).__name__
    for name, bound in bounds.items():
        value = getattr(obj, name)
        problem = bound.problem(value)
        if problem:
            raise ValueError(f"{cls}.{name} must be {problem}, got {value!r}")


@functools.lru_cache(maxsize=64)
def _parse(path: Path, mtime_ns: int) -> Any:
    del mtime_ns  # part of the cache key: an edited file is read again
    return yaml.safe_load(path.read_text())


def load_yaml(path: str | Path, *, what: str = "path", format_version: int | None = None,
              keys: Iterable[str] | None = None) -> dict:
    """A YAML mapping, parsed once per file version.

    Args:
      path: the file.
      what: the argument name used in error messages.
      format_version: when given, the file's ``format_version`` (if present) must equal it.
      keys: when given, the allowed top-level keys (``format_version`` always allowed).
    Returns:
      a fresh dict (safe to modify).
    Raises:
      FileNotFoundError / ValueError naming ``what`` and the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what}: no such file {str(path)!r}")
    try:
        data = _parse(path.resolve(), path.stat().st_mtime_ns)
    except yaml.YAMLError as e:
        raise ValueError(f"{what}: {str(path)!r} is not valid YAML: {e}") from e
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{what}: {str(path)!r} must hold a mapping")
    data = _deep_copy(data)
    if format_version is not None:
        version = data.get("format_version", format_version)
        if version != format_version:
            raise ValueError(f"{what}: {str(path)!r} has format_version {version!r}, expected "
                             f"{format_version}")
    if keys is not None:
        unknown = sorted(set(data) - set(keys) - {"format_version"})
        if unknown:
            raise ValueError(f"{what}: {str(path)!r} has unknown keys {unknown}")
    return data


def _deep_copy(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value


def split_config(data: Mapping, *, config_fields: Iterable[str], params_fields: Iterable[str],
                 overrides: Mapping[str, Any] | None = None, where: str = "config"
                 ) -> tuple[dict, dict]:
    """The ``config`` and ``params`` mappings of a planner YAML, with keyword overrides.

    Each override goes to whichever of the two names it; an unknown key (in the file or in
    the overrides) is a ValueError listing the known ones.
    """
    config_fields, params_fields = set(config_fields), set(params_fields)
    cfg = dict(data.get("config") or {})
    prm = dict(data.get("params") or {})
    unknown = sorted(set(cfg) - config_fields) + sorted(set(prm) - params_fields)
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; known: "
                         f"{sorted(config_fields | params_fields)}")
    for name, value in (overrides or {}).items():
        if name in config_fields:
            cfg[name] = value
        elif name in params_fields:
            prm[name] = value
        else:
            raise ValueError(f"{name}: unknown option; known: "
                             f"{sorted(config_fields | params_fields)}")
    return cfg, prm
