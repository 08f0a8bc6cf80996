"""The ``hawheel`` command line: one sub-module per sub-command.

Each sub-module exposes ``add_parser(subparsers)`` that registers its parser and
sets ``func(args) -> int`` (the exit code). Bad input is reported as one line per
problem on stderr with exit code 1, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
import typing

#: Sub-command modules, in the order ``hawheel --help`` lists them.
COMMANDS = ("validate", "schema", "run", "plan", "bench", "primitives", "replay")


class _Parser(argparse.ArgumentParser):
    """argparse with bad options reported as one line and exit code 1 (bad input), not 2."""

    def error(self, message: str) -> typing.NoReturn:
        self.exit(1, f"{self.prog}: {message} (see {self.prog} --help)\n")


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM, so the same clean-up runs as for Ctrl-C."""


_EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _on_signal(signum: int, frame: object) -> None:
    # First signal: unwind (worker pools stop, temp files go); later ones during that: ignored.
    for s in _EXIT:
        signal.signal(s, signal.SIG_IGN)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = _Parser(
        prog="hawheel", description="Human-aware wheelchair navigation, headless."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"hawheel_core.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hawheel``; returns the exit code.

    Exit codes: 0 done, 1 bad input (options, files, ``--out``), 2 unexpected failure
    (and 3 for ``bench`` with failed episodes), 130 on SIGINT, 143 on SIGTERM: worker
    processes are stopped and temporary files removed, then one line on stderr.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = {}
    if threading.current_thread() is threading.main_thread():
        previous = {s: signal.signal(s, _on_signal) for s in _EXIT}
    try:
        return int(args.func(args))
    except KeyboardInterrupt as exc:
        code, word = _EXIT[signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT]
        print(f"\nhawheel {args.command}: {word}", file=sys.stderr)
        from hawheel_core.workers import STOPPED

        if STOPPED:  # an interrupted pool's threads may never join: end here (clean-up done)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        return code
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
