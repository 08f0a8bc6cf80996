"""The ``hawheel`` command line: one sub-module per sub-command.

Each sub-module exposes ``add_parser(subparsers)`` that registers its parser and
sets ``func(args) -> int`` (the exit code). Bad input is reported as one line per
problem on stderr with exit code 1, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Sub-command modules, in the order ``hawheel --help`` lists them.
COMMANDS = ("validate", "schema", "run", "plan", "bench", "primitives")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = argparse.ArgumentParser(
        prog="hawheel", description="Human-aware wheelchair navigation, headless."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"hawheel_core.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hawheel``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
