"""Plan a scenario with RRT* over the motion-primitive lattice and plot the result.

    python examples/plan_and_plot.py [SCENARIO] [--iterations N] [--out plan.png]

Draws the walls, the fixed obstacles, the search tree and the plan's path and
waypoints, and prints the plan's cost and size. Needs matplotlib (``pip install -e
'.[bench]'``). The first plan of a database in a process prepares its swept cells
(seconds; cached on disk afterwards).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from hawheel_core import api  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(REPO / "scenarios" / "default.yaml"))
    ap.add_argument("--iterations", type=int, default=3000, help="RRT* iterations")
    ap.add_argument("--out", default="plan.png", help="PNG to write")
    args = ap.parse_args(argv)

    world = api.load_world(args.scenario)
    plan = api.plan(world, planner="rrt", iterations=args.iterations)

    fig, ax = plt.subplots(figsize=(7, 7))
    for c in world.crowds:  # crowd clusters, shaded by occupancy probability
        ax.fill(c.polygon[:, 0], c.polygon[:, 1], color="tab:orange", alpha=0.6 * c.probability)
    for poly in world.map.walls:
        ax.fill(poly[:, 0], poly[:, 1], color="0.35")
    for o in world.map.obstacles:  # fixed obstacles: virtual boxes of this circumradius
        ax.add_patch(plt.Circle(o.position, o.radius, color="0.6"))
    ax.add_collection(LineCollection(plan.tree_segments, colors="tab:blue", linewidths=0.3,
                                     alpha=0.5, label="search tree"))
    if plan.found:
        ax.plot(plan.samples[:, 1], plan.samples[:, 2], color="tab:red", lw=2, label="plan")
        ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "o", color="tab:red", ms=3)
    (x0, y0), (x1, y1) = world.map.bounds
    ax.set(xlim=(x0, x1), ylim=(y0, y1), aspect="equal", xlabel="x [m]", ylabel="y [m]",
           title=f"{world.name}: cost {plan.cost:.2f}" if plan.found else "no path found")
    ax.legend(loc="upper right")
    fig.savefig(args.out, dpi=120)
    print(json.dumps({"found": plan.found, "cost": plan.cost if plan.found else None,
                      "iterations": plan.iterations, "tree_nodes": plan.tree_nodes,
                      "waypoints": len(plan.waypoints), "png": str(args.out)}))


if __name__ == "__main__":
    main()
