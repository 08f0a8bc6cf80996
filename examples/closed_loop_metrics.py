"""Run the MPC closed loop of a scenario and read its metrics.

    python examples/closed_loop_metrics.py [SCENARIO] [--seed S] [--duration T]

Simulates the chair (MPC on the scenario's goals, or on its global plan when it has a
``global_planner``) among the scenario's pedestrians, then prints a few of the metrics
``hawheel run`` reports and the first events of the trace.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from hawheel_core import api

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?",
                    default=str(REPO / "scenarios" / "thesis" / "6_1_3.yaml"))
    ap.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds")
    args = ap.parse_args(argv)

    world = api.load_world(args.scenario)
    if args.seed is not None:
        world = dataclasses.replace(world, seed=args.seed)
    if args.duration is not None:
        world = api.with_params(world, sim={"duration": args.duration})
    rng = np.random.default_rng(world.seed)
    if world.global_planner is not None:
        trace = api.run_pipeline(world, rng=rng)
    else:
        trace = api.run_closed_loop(world, rng=rng)
    m = api.run_metrics(trace, world)
    keys = ("success", "collisions", "time_to_goal_s", "path_length_m",
            "min_pedestrian_distance_m", "max_speed_mps", "rms_jerk", "mpc_step_ms_median")
    print(json.dumps({"steps": len(trace.t), **{k: m.get(k) for k in keys}}, indent=1))
    for e in trace.events[:5]:
        print(f"  t = {e.t:5.1f} s  {e.text}")


if __name__ == "__main__":
    main()
