"""`hawheel run SCENARIO [--seed S] [--out FILE]`: one closed-loop run -> metrics JSON.

The JSON object holds the keys of ``metrics.compute_metrics`` (plus ``scenario_file``
and ``events``). It goes to stdout, or atomically to ``--out`` (temporary file in the
same folder, then rename). Progress goes to stderr. Exit codes: 0 when the run
completed, whatever its outcome (collisions, goal missed); 1 on bad input (the
scenario file, the seed, the output path), one line per problem; 2 when the run
itself failed unexpectedly.

A scenario with a ``global_planner`` runs the full pipeline (the steps of
``api.run_pipeline``: ``api.plan``, then the closed loop on the plan's waypoints); a
plan that finds no path is a failed outcome (``success`` false, ``plan_found`` false,
exit 0). Without one it runs on the scenario's ``goals``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="simulate one scenario closed-loop and print its metrics as JSON",
        description="Simulate a scenario (MPC closed loop, or the full pipeline when it has a "
                    "global planner) and write its metrics as one JSON object.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario YAML file")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--out", metavar="FILE", default=None,
                   help="write the JSON here (atomically) instead of stdout")
    p.add_argument("--mcap", metavar="FILE", default=None,
                   help="also write the run as MCAP (ROS 2 schemas: tf, LaserScan, Odometry, "
                        "Path, markers) for Foxglove/RViz")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_run)


def write_json_atomic(obj: Any, path: str | os.PathLike) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (``fileio.atomic_write``: the target's
    mode kept, a symlink written through, a non-regular file refused)."""
    from hawheel_core.fileio import atomic_write

    atomic_write(path, json.dumps(obj, indent=2, allow_nan=False) + "\n", what="--out")


def _run(args: argparse.Namespace) -> int:
    import numpy as np

    from hawheel_core import api
    from hawheel_core.cli.common import Progress, bad_out_or_seed, load_world_or_report

    if bad_out_or_seed("run", args.out, args.seed):
        return 1
    from hawheel_core.cli.common import bad_out_file
    if args.mcap is not None and bad_out_file("run", args.mcap, "--mcap"):
        return 1
    world = load_world_or_report(args.scenario, args.seed)
    if world is None:
        return 1
    rng = np.random.default_rng(world.seed)
    progress = Progress(f"run {world.name}", args.quiet)
    plan = None
    try:
        if world.global_planner is not None:
            # api.run_pipeline's steps, so that "no path found" is an outcome (exit 0)
            plan = api.plan(world, rng=rng, progress=lambda f: progress(0.5 * f))
            if not plan.found:
                progress.close()
                return _emit(_no_plan_result(world, plan, args), args)
            trace = api.run_closed_loop(world, plan=plan, rng=rng,
                                        progress=lambda f: progress(0.5 + 0.5 * f))
        else:
            if not world.goals:
                print(f"{args.scenario}: nothing to run: no goals and no global planner",
                      file=sys.stderr)
                return 1
            trace = api.run_closed_loop(world, rng=rng, progress=progress)
        result = api.run_metrics(trace, world)
    except ValueError as exc:
        progress.close()
        print(f"{args.scenario}: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:
        progress.close()
        print(f"hawheel run: run failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    progress.close()
    result["scenario_file"] = str(args.scenario)
    if plan is not None:
        result.update(_plan_fields(plan))
    result["events"] = [[round(float(e.t), 6), e.text] for e in trace.events]
    if args.mcap is not None:
        from hawheel_core import mcap_out
        try:
            mcap_out.write_run(args.mcap, trace, world)
        except OSError as exc:
            print(f"hawheel run: --mcap {args.mcap}: {exc.strerror or exc}", file=sys.stderr)
            return 1
    return _emit(result, args)


def _plan_fields(plan: Any) -> dict[str, Any]:
    return {"plan_found": bool(plan.found), "plan_cost": _num(plan.cost),
            "plan_seconds": _num(plan.seconds), "plan_iterations": int(plan.iterations)}


def _num(x: Any) -> float | None:
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def _no_plan_result(world: Any, plan: Any, args: argparse.Namespace) -> dict[str, Any]:
    """The result of a run whose global planner found no path: a failed outcome."""
    return {"scenario": world.name, "seed": int(world.seed), "steps": 0, "success": False,
            "reached": False, "collisions": 0, "time_to_goal_s": None,
            "scenario_file": str(args.scenario), **_plan_fields(plan),
            "events": [[0.0, "the global planner found no path"]]}


def _emit(result: dict[str, Any], args: argparse.Namespace) -> int:
    if args.out is None:
        json.dump(result, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        from hawheel_core.fileio import FileError

        try:
            write_json_atomic(result, args.out)
        except FileError as exc:  # checked before the run; e.g. the disk filled up since
            print(f"hawheel run: {exc}", file=sys.stderr)
            return 1
    return 0
