"""`hawheel plan`: not built yet (its issue fills this in)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="(not built yet)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    print("hawheel plan: not built yet", file=sys.stderr)
    return 2
