"""What joins the planners and the simulator (DESIGN.md: only compose/, checkout/, the CLI and
experiments/ import both).

- :mod:`jaxgrasp.compose.demos`: seed 004's scripted teacher, demonstrations labelled by
  simulation, into template libraries.
- :mod:`jaxgrasp.compose.networks`: seed 003's networks trained on simulator labels.

Submodules are imported on use (they pull in MuJoCo and the simulator).
"""

__all__: list[str] = []  # submodules only
