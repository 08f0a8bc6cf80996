"""`hawheel plan SCENARIO [--planner rrt|lattice] [--iterations N] [--seed S] [--out FILE]
[--database NAME]`.

Plans the scenario's ``global_planner`` problem and writes one JSON object: ``found``,
``planner``, ``cost``, ``crowd_cost``, ``duration_s``, ``path`` (list of [x, y, heading,
speed]), ``waypoints`` (list of [x, y, heading|null]), ``iterations``, ``tree_nodes``,
``seconds``, ``iterations_per_s``, ``anytime`` (list of [iteration, seconds, best_cost]).
Costs of a plan that was not found are null. Output to stdout or atomically to
``--out``; progress on stderr. Exit codes: 0 planned (found or not), 1 bad input
(scenario, options, no global_planner section), 2 unexpected failure.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan", help="global plan of a scenario (RRT* MP or the exact lattice search) as JSON",
        description="Plan the scenario's global_planner problem and write the result as JSON.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("--planner", choices=("rrt", "lattice"), default=None,
                   help="override the scenario's planner")
    p.add_argument("--iterations", type=int, default=None, help="RRT* iterations n_iter")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--database", default=None, metavar="NAME",
                   help="primitive database (wheelchair, thesis or a file) instead of the "
                        "scenario's")
    p.add_argument("--out", metavar="FILE", default=None,
                   help="write the JSON here (atomically) instead of stdout")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_run)


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def plan_json(plan: Any) -> dict[str, Any]:
    """JSON-ready dict of a ``trace.Plan``."""
    secs = float(plan.seconds)
    wp = [[float(a), float(b), None if math.isnan(c) else float(c)]
          for a, b, c in plan.waypoints.tolist()]
    return {
        "found": bool(plan.found),
        "planner": plan.planner,
        "cost": _num(plan.cost),
        "crowd_cost": _num(plan.crowd_cost),
        "duration_s": _num(plan.duration_s),
        "path": [[float(v) for v in row] for row in plan.path.tolist()],
        "waypoints": wp,
        "iterations": int(plan.iterations),
        "tree_nodes": int(plan.tree_nodes),
        "seconds": secs,
        "iterations_per_s": float(plan.iterations) / secs if secs > 0 else None,
        "anytime": [[int(r[0]), float(r[1]), float(r[2])] for r in plan.anytime.tolist()],
    }


def _run(args: argparse.Namespace) -> int:
    import json

    import numpy as np

    from hawheel_core import api
    from hawheel_core.cli.common import Progress, bad_out_or_seed, load_world_or_report
    from hawheel_core.cli.run import write_json_atomic

    if bad_out_or_seed("plan", args.out, args.seed):
        return 1
    if args.iterations is not None and args.iterations < 1:
        print(f"hawheel plan: --iterations must be >= 1, got {args.iterations}",
              file=sys.stderr)
        return 1
    world = load_world_or_report(args.scenario, args.seed)
    if world is None:
        return 1
    if world.global_planner is None:
        print(f"{args.scenario}: the scenario has no global_planner section", file=sys.stderr)
        return 1
    if args.database is not None:
        world = dataclasses.replace(world, global_planner=dataclasses.replace(
            world.global_planner, database=args.database))
    progress = Progress(f"plan {world.name}", args.quiet)
    try:
        plan = api.plan(world, planner=args.planner, iterations=args.iterations,
                        rng=np.random.default_rng(world.seed), progress=progress,
                        status=progress.status)
    except (ValueError, FileNotFoundError) as exc:  # blocked start, no such database ...
        progress.close()
        print(f"{args.scenario}: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:
        progress.close()
        print(f"hawheel plan: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    progress.close()
    out = {"scenario_file": str(args.scenario), **plan_json(plan)}
    if args.out is None:
        print(json.dumps(out, allow_nan=False))
    else:
        from hawheel_core.fileio import FileError

        try:
            write_json_atomic(out, args.out)
        except FileError as exc:  # checked before planning; e.g. the disk filled up since
            print(f"hawheel plan: {exc}", file=sys.stderr)
            return 1
    return 0
