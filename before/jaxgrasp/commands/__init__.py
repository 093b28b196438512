"""Sub-commands of the ``jaxgrasp`` CLI.

Each module here defines ``register(subparsers)``, adding one or more sub-commands whose
``func(args) -> int`` is stored with ``set_defaults(func=...)``. Modules are imported only
when the CLI starts, and heavy imports (JAX, MuJoCo) stay inside the command functions so
that ``jaxgrasp --help`` is instant.
"""

COMMAND_MODULES = (
    "demo",
    "plan",
    "render",
    "evaluate",
    "industrial",
    "templates",
)
