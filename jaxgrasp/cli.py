"""The ``jaxgrasp`` command line (argparse; sub-commands live in ``jaxgrasp.commands``)."""

from __future__ import annotations

import argparse
import importlib
import sys

from jaxgrasp.commands import COMMAND_MODULES

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The parser with every available sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="jaxgrasp",
        description="Grasp planning in JAX, checked in MuJoCo MJX.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"jaxgrasp.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"jaxgrasp.commands.{name}":
                continue  # this sub-command is not part of the installed package
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``jaxgrasp`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"jaxgrasp {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
