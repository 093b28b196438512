"""Data shipped with the package: default template libraries and industrial RBF networks.

Built by ``python -m jaxgrasp.data.build`` (:mod:`jaxgrasp.data.build`, deterministic from
its seed; ``manifest.json`` records how each file was made and its SHA-256):

- ``templates/<gripper>.npz``: seed 004 template libraries (:mod:`jaxgrasp.planners.
  template_library` format) for the PR2-like parallel jaw (``pr2``) and the Barrett-like
  3-finger hand (``barrett``), demonstrations by the scripted teacher
  (:mod:`jaxgrasp.compose.demos`);
- ``industrial/<class>.npz``: seed 003 RBF networks (:mod:`jaxgrasp.planners.industrial.rbf`
  format) for the two-jaw, magnetic and vacuum classes (Table 5), trained on simulator labels
  (:mod:`jaxgrasp.compose.networks`).

This module only locates files (no JAX, no simulator).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "DATA_DIR",
    "MANIFEST",
    "NETWORK_CLASSES",
    "TEMPLATE_GRIPPERS",
    "networks_dir",
    "template_library_path",
]

DATA_DIR = Path(__file__).resolve().parent
MANIFEST = "manifest.json"
TEMPLATE_GRIPPERS = ("pr2", "barrett")
NETWORK_CLASSES = ("two_jaw", "magnetic", "vacuum")


def template_library_path(gripper: str) -> Path:
    """The packaged template library of ``gripper`` (a gripper name, e.g. ``"pr2"``).

    Raises:
      ValueError: no library ships for this gripper (the message lists those that do).
      FileNotFoundError: the package is missing its data file (a broken install).
    """
    name = str(gripper)
    if name not in TEMPLATE_GRIPPERS:
        raise ValueError(f"gripper: no default template library for {name!r}; packaged "
                         f"libraries exist for {', '.join(TEMPLATE_GRIPPERS)} (pass a library "
                         "file for other grippers)")
    path = DATA_DIR / "templates" / f"{name}.npz"
    if not path.is_file():
        raise FileNotFoundError(f"library: the packaged library {str(path)!r} is missing; "
                                "rebuild it with `python -m jaxgrasp.data.build`")
    return path


def networks_dir() -> Path:
    """The folder of the packaged industrial networks (``<class>.npz``)."""
    return DATA_DIR / "industrial"
