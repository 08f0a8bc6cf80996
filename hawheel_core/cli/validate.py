"""`hawheel validate FILE...`: check scenario files, one line per problem.

Exit code 0 when every file is valid (and converts to a World: replay tracks and
ROS maps resolve), 1 otherwise. Never a traceback: any unexpected error is
reported as one line naming the file.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "validate", help="check scenario files (exit 0 when all are valid)",
        description="Validate scenario YAML files: one line per problem on stderr.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="scenario YAML files")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing for valid files")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hawheel_core.scenario import ScenarioError, load_world

    bad = 0
    for name in args.files:
        try:
            load_world(name)
        except ScenarioError as exc:
            bad += 1
            for problem in exc.problems:
                print(str(problem), file=sys.stderr)
        except Exception as exc:  # never a traceback for a bad file
            bad += 1
            print(f"{name}: cannot validate: {type(exc).__name__}: {exc}", file=sys.stderr)
        else:
            if not args.quiet:
                print(f"{name}: ok")
    if len(args.files) > 1 and not args.quiet:
        print(f"{len(args.files) - bad} of {len(args.files)} valid",
              file=sys.stderr if bad else sys.stdout)
    return 1 if bad else 0
