"""`hawheel schema`: the JSON Schema of the scenario format on stdout."""

from __future__ import annotations

import argparse
import json
import os
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("schema", help="print the JSON Schema of the scenario format",
                       description="Print the scenario file's JSON Schema (for editors).")
    p.add_argument("--indent", type=int, default=2, help="JSON indentation (default 2)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hawheel_core.scenario import scenario_json_schema

    text = json.dumps(scenario_json_schema(), indent=args.indent) + "\n"
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `hawheel schema | head`: quiet, like cat
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0
