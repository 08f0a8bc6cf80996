"""Cross-field checks of a scenario whose fields are individually valid.

Each check yields ``(loc, message)`` with ``loc`` a field path like
``("pedestrians", 1, "position")``; all of them are reported together.
Inside a wall or a fixed obstacle means inside or on its boundary (a start,
goal or pedestrian there can never be valid). Bounds are closed.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import shapely

from hawheel_core import geometry
from hawheel_core.scenario.models import (
    MAX_GRID_CELLS,
    MAX_LIDAR_BEAMS,
    MAX_STEPS,
    MAX_TOTAL_VERTICES,
    Scenario,
)

Finding = tuple[tuple[str | int, ...], str]


def check_scenario(s: Scenario) -> list[Finding]:
    """Every cross-field problem of ``s`` (empty when it is consistent)."""
    out: list[Finding] = list(check_limits(s))
    lo, hi = np.asarray(s.map.bounds[0], float), np.asarray(s.map.bounds[1], float)
    if np.any(lo >= hi):
        out.append((("map", "bounds"), "min must be < max on both axes "
                    f"(got [{lo[0]:g}, {lo[1]:g}] .. [{hi[0]:g}, {hi[1]:g}])"))
        bounds_ok = False
    else:
        bounds_ok = True

    places: list[tuple[tuple[str | int, ...], tuple[float, ...], str]] = [
        (("robot", "pose"), s.robot.pose, "start")]
    places += [(("goals", i), g, "goal") for i, g in enumerate(s.goals)]
    places += [(("pedestrians", i, "position"), ped.position, "pedestrian")
               for i, ped in enumerate(s.pedestrians) if ped.position is not None]
    out += _place_findings(s, places, lo, hi, bounds_ok)

    seen: dict[str, int] = {}
    for i, ped in enumerate(s.pedestrians):
        if ped.id in seen:
            out.append((("pedestrians", i, "id"),
                        f"duplicate id {ped.id!r} (also pedestrians[{seen[ped.id]}])"))
        else:
            seen[ped.id] = i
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
            for i in _walls_containing(s, c[None])[1]:
                out.append((("global_planner", "goal_region", "center"),
                            f"goal region centre is inside map.walls[{i}]"))
    return out


def check_limits(s: Scenario) -> Iterator[Finding]:
    """The size limits that span fields (``models.MAX_*``; single fields are bounded there)."""
    total = sum(len(w) for w in s.map.walls) + sum(len(c.polygon) for c in s.crowds)
    if total > MAX_TOTAL_VERTICES:
        yield (("map", "walls"), f"{total} polygon vertices in walls and crowds; at most "
               f"{MAX_TOTAL_VERTICES}")
    ext = np.asarray(s.map.bounds[1], float) - np.asarray(s.map.bounds[0], float)
    with np.errstate(over="ignore", invalid="ignore"):
        cells = float(np.prod(np.maximum(ext, 0.0) / s.map.resolution))
    if not cells <= MAX_GRID_CELLS:
        yield (("map", "resolution"), f"the grid would have {cells:.3g} cells (bounds / "
               f"resolution); at most {MAX_GRID_CELLS}")
    beams = s.lidar.fov / s.lidar.resolution
    if not beams <= MAX_LIDAR_BEAMS:
        yield (("lidar", "resolution"), f"{beams:.3g} beams per scan (fov / resolution); at "
               f"most {MAX_LIDAR_BEAMS}")
    steps = s.sim.duration / s.mpc.tau
    if not steps <= MAX_STEPS:
        yield (("sim", "duration"), f"{steps:.3g} controller steps (duration / mpc.tau); at "
               f"most {MAX_STEPS}")


def _walls_containing(s: Scenario, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point index, wall index) pairs with the point inside or within TOL of the wall."""
    if not s.map.walls or len(pts) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    tree = shapely.STRtree([shapely.Polygon(w) for w in s.map.walls])
    pi, wi = tree.query(shapely.points(pts), predicate="dwithin", distance=geometry.TOL)
    order = np.lexsort((wi, pi))
    return pi[order], wi[order]


def _place_findings(s: Scenario, places: list, lo: np.ndarray, hi: np.ndarray,
                    bounds_ok: bool) -> list[Finding]:
    """Start, goals and pedestrians outside the bounds, inside a wall or an obstacle.

    One spatial-index query for all points against all walls (O((m + n) log n) instead
    of every point against every wall), obstacles by one distance matrix in blocks.
    """
    if not places:
        return []
    pts = np.array([xy[:2] for _, xy, _ in places], float)
    found: list[list[str]] = [[] for _ in places]
    if bounds_ok:
        for k in np.flatnonzero(np.any((pts < lo) | (pts > hi), axis=1)):
            found[k].append("is outside the map bounds")
    for k, i in zip(*_walls_containing(s, pts), strict=True):
        found[k].append(f"is inside map.walls[{i}]")
    if s.map.obstacles:
        centres = np.array([o.position for o in s.map.obstacles], float)
        radii = np.array([o.radius for o in s.map.obstacles], float)
        for a in range(0, len(pts), 256):
            d = np.hypot(*(pts[a:a + 256, None, :] - centres[None]).transpose(2, 0, 1))
            for k, i in zip(*np.nonzero(d <= radii[None]), strict=True):
                found[a + k].append(f"is inside map.obstacles[{i}]")
    out: list[Finding] = []
    for (loc, _, what), msgs, p in zip(places, found, pts, strict=True):
        out += [(loc, f"{what} ({p[0]:g}, {p[1]:g}) {m}") for m in msgs]
    return out
