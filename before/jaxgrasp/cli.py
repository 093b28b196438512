"""The ``jaxgrasp`` command line (argparse; sub-commands live in ``jaxgrasp.commands``).

Global options (before or after the sub-command): ``--verbose`` / ``--quiet`` set the level
of the ``"jaxgrasp"`` logger (stderr) and ``--quiet`` hides progress bars;
``--no-compile-cache`` (or ``JAXGRASP_NO_COMPILE_CACHE=1``) turns off JAX's persistent
compilation cache, which is otherwise on for every command (:mod:`jaxgrasp.runtime`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from jaxgrasp import runtime
from jaxgrasp.commands import COMMAND_MODULES

__all__ = ["build_parser", "main"]


def _add_global_options(parser: argparse.ArgumentParser, *, default) -> None:
    """--verbose / --quiet / --no-compile-cache on ``parser`` (sub-parsers: default SUPPRESS)."""
    group = parser.add_argument_group("global options")
    loudness = group.add_mutually_exclusive_group()
    loudness.add_argument("-v", "--verbose", action="store_const", const=1, dest="verbosity",
                          default=default(0), help="debug messages on stderr")
    loudness.add_argument("-q", "--quiet", action="store_const", const=-1, dest="verbosity",
                          default=default(0), help="warnings and errors only, no progress bars")
    group.add_argument("--no-compile-cache", action="store_false", dest="compile_cache",
                       default=default(True),
                       help="do not use JAX's persistent compilation cache "
                            f"(also: {runtime.COMPILE_CACHE_OPT_OUT_ENV}=1)")


def build_parser() -> argparse.ArgumentParser:
    """The parser with every available sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="jaxgrasp",
        description="Grasp planning in JAX, checked in MuJoCo MJX.",
        epilog="JAX's persistent compilation cache is kept in "
               f"{runtime.default_cache_dir()} (delete it to clear it).",
    )
    _add_global_options(parser, default=lambda value: value)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"jaxgrasp.commands.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"jaxgrasp.commands.{name}":
                continue  # this sub-command is not part of the installed package
            raise
        module.register(sub)
    # The global options are accepted after the sub-command too; SUPPRESS keeps a sub-parser
    # from overwriting a value given before the sub-command with its default.
    for subparser in _all_subparsers(sub):
        _add_global_options(subparser, default=lambda value: argparse.SUPPRESS)
    return parser


def _all_subparsers(action) -> list[argparse.ArgumentParser]:
    """Every parser below a sub-parsers action (nested sub-commands included), once each."""
    found: list[argparse.ArgumentParser] = []
    for parser in action.choices.values():
        if any(parser is p for p in found):
            continue  # aliases map to the same parser
        found.append(parser)
        for nested in parser._actions:
            if isinstance(nested, argparse._SubParsersAction):
                found.extend(p for p in _all_subparsers(nested) if not any(p is q for q in found))
    return found


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``jaxgrasp`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    runtime.configure_logging(args.verbosity)
    runtime.enable_compilation_cache(enabled=args.compile_cache)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"jaxgrasp {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
