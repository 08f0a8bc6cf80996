"""The one facade the workbench and the CLI call (:data:`__all__`).

Functions here only wire (load, plan, run, measure) and hold no algorithm code:
scenarios (``scenario/``), the closed loop (``sim``, ``metrics``) and global planning
(``rrt``, primitive databases).
"""

from __future__ import annotations

from collections.abc import Callable as _Callable

import numpy as _np

from hawheel_core import rrt as _rrt
from hawheel_core.scenario import (
    Problem,
    Scenario,
    ScenarioError,
    dump_scenario,
    load_scenario,
    load_world,
    parse_scenario,
    save_scenario,
    scenario_json_schema,
    scenario_to_data,
    to_world,
    validate_data,
)
from hawheel_core.scenario.overrides import with_params
from hawheel_core.trace import Plan as _Plan
from hawheel_core.trace import Trace as _Trace
from hawheel_core.world import World as _World

__all__ = [
    # scenarios
    "Problem", "Scenario", "ScenarioError", "dump_scenario", "load_scenario", "load_world",
    "parse_scenario", "save_scenario", "scenario_json_schema", "scenario_to_data",
    "to_world", "validate_data", "with_params",
    # closed loop
    "run_closed_loop", "run_metrics",
    # global planning
    "PREPARING", "plan", "planner_database", "run_pipeline",
]

# --- closed loop (sim, metrics) --------------------------------------------


def run_closed_loop(world: _World, plan: _Plan | None = None,
                    rng: _np.random.Generator | None = None,
                    progress: _Callable[[float], None] | None = None) -> _Trace:
    """Simulate the MPC closed loop on ``plan.waypoints`` (or ``world.goals``);
    ``rng`` defaults to ``numpy.random.default_rng(world.seed)``."""
    from hawheel_core import sim  # here: planning alone never loads the MPC (and scipy)

    if rng is None:
        rng = _np.random.default_rng(world.seed)
    return sim.simulate(world, rng, plan=plan, progress=progress)


def run_metrics(trace: _Trace, world: _World) -> dict:
    """Metrics of one run (``metrics.compute_metrics``; JSON-ready values)."""
    from hawheel_core import metrics

    return metrics.compute_metrics(trace, world)


# --- global planning (rrt, lattice, segmentation) --------------------------

#: Loaded primitive databases by name or path, and swept cells by (db, resolution, vehicle).
_DATABASES: dict[str, object] = {}
_SWEPT: dict[tuple, object] = {}


def planner_database(name: str):
    """The primitive database ``name`` (``wheelchair``, ``thesis`` or a path), loaded once
    per process (``primitives.build.load_database``). Planning's freed temporaries
    go back to the system from here on (``primitives._malloc``)."""
    from hawheel_core.primitives._malloc import release_freed_memory

    release_freed_memory()
    if name not in _DATABASES:
        from hawheel_core.primitives.build import load_database

        _DATABASES[name] = load_database(name)
    return _DATABASES[name]


def _swept_for(db, resolution: float, vehicle) -> object:
    key = (id(db), float(resolution), vehicle)
    if key not in _SWEPT:
        from hawheel_core.primitives.footprint import swept_cells

        _SWEPT[key] = swept_cells(db, float(resolution), vehicle)
    return _SWEPT[key]


#: What ``plan`` reports through ``status`` before its first search of a database in a
#: process (swept cells and run geometry: read from the disk cache, or built once).
PREPARING = "preparing the planner (swept cells, edge geometry; built once, then cached)"


def plan(world: _World, planner: str | None = None, iterations: int | None = None,
         rng: _np.random.Generator | None = None,
         progress: _Callable[[float], None] | None = None,
         status: _Callable[[str], None] | None = None) -> _Plan:
    """Global plan of ``world`` (its ``global_planner`` section): RRT* MP or the exact
    lattice search (``planner`` and ``iterations`` override the scenario's);
    ``rng`` defaults to ``numpy.random.default_rng(world.seed)``. ``progress(fraction)``
    follows the search; ``status(text)`` is told ``PREPARING`` when the first plan of a
    database in this process is about to set it up (seconds, more on a fresh machine)."""
    gp = world.global_planner
    if gp is None:
        raise ValueError("the scenario has no global_planner section")
    from hawheel_core.maps import build_layered_map

    db = planner_database(gp.database)
    layers = build_layered_map(world)
    if status is not None and (id(db), float(layers.resolution),
                               world.robot.vehicle) not in _SWEPT:
        status(PREPARING)
    swept = _swept_for(db, layers.resolution, world.robot.vehicle)
    if rng is None:
        rng = _np.random.default_rng(world.seed)
    return _rrt.plan(world, gp, db, rng, progress, swept=swept, layers=layers,
                     planner=planner, iterations=iterations)


def run_pipeline(world: _World, rng: _np.random.Generator | None = None,
                 progress: _Callable[[float], None] | None = None) -> _Trace:
    """Plan globally, segment, then run the closed loop on the plan's waypoints (6.2d).
    Progress runs 0 -> 0.5 while planning and 0.5 -> 1 while simulating."""
    if rng is None:
        rng = _np.random.default_rng(world.seed)
    half = None if progress is None else (lambda f: progress(0.5 * f))
    p = plan(world, rng=rng, progress=half)
    if not p.found:
        raise ValueError("the global planner found no path to the goal region "
                         f"({p.iterations} iterations, {p.tree_nodes} tree nodes)")
    rest = None if progress is None else (lambda f: progress(0.5 + 0.5 * f))
    return run_closed_loop(world, plan=p, rng=rng, progress=rest)
