"""Cross-field checks of a scenario whose fields are individually valid.

Each check yields ``(loc, message)`` with ``loc`` a field path like
``("pedestrians", 1, "position")``; all of them are reported together.
Inside a wall or a fixed obstacle means inside or on its boundary (a start,
goal or pedestrian there can never be valid). Bounds are closed.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from hawheel_core import geometry
from hawheel_core.scenario.models import Scenario

Finding = tuple[tuple[str | int, ...], str]


def check_scenario(s: Scenario) -> list[Finding]:
    """Every cross-field problem of ``s`` (empty when it is consistent)."""
    out: list[Finding] = []
    lo, hi = np.asarray(s.map.bounds[0], float), np.asarray(s.map.bounds[1], float)
    if np.any(lo >= hi):
        out.append((("map", "bounds"), "min must be < max on both axes "
                    f"(got [{lo[0]:g}, {lo[1]:g}] .. [{hi[0]:g}, {hi[1]:g}])"))
        bounds_ok = False
    else:
        bounds_ok = True
    walls = [np.asarray(w, float) for w in s.map.walls]

    def place(loc: tuple[str | int, ...], xy: tuple[float, ...], what: str) -> Iterator[Finding]:
        p = np.asarray(xy[:2], float)
        if bounds_ok and (np.any(p < lo) or np.any(p > hi)):
            yield loc, f"{what} ({p[0]:g}, {p[1]:g}) is outside the map bounds"
        for i, w in enumerate(walls):
            if geometry.point_in_polygon(p[None], w)[0]:
                yield loc, f"{what} ({p[0]:g}, {p[1]:g}) is inside map.walls[{i}]"
        for i, ob in enumerate(s.map.obstacles):
            if np.hypot(*(p - np.asarray(ob.position))) <= ob.radius:
                yield loc, f"{what} ({p[0]:g}, {p[1]:g}) is inside map.obstacles[{i}]"

    out += place(("robot", "pose"), s.robot.pose, "start")
    for i, g in enumerate(s.goals):
        out += place(("goals", i), g, "goal")
    seen: dict[str, int] = {}
    for i, ped in enumerate(s.pedestrians):
        if ped.id in seen:
            out.append(((("pedestrians", i, "id")),
                        f"duplicate id {ped.id!r} (also pedestrians[{seen[ped.id]}])"))
        else:
            seen[ped.id] = i
        if ped.position is not None:
            out += place(("pedestrians", i, "position"), ped.position, "pedestrian")
        if ped.goal is not None and bounds_ok:
            g = np.asarray(ped.goal)
            if np.any(g < lo) or np.any(g > hi):
                out.append((("pedestrians", i, "goal"), "goal is outside the map bounds"))
    if s.global_planner is not None and bounds_ok:
        gr = s.global_planner.goal_region
        c, half = np.asarray(gr.center, float), np.asarray(gr.size, float) / 2
        if np.any(c - half < lo) or np.any(c + half > hi):
            out.append((("global_planner", "goal_region"),
                        "goal region is not inside the map bounds"))
        else:
            for i, w in enumerate(walls):
                if geometry.point_in_polygon(c[None], w)[0]:
                    out.append((("global_planner", "goal_region", "center"),
                                f"goal region centre is inside map.walls[{i}]"))
    return out
