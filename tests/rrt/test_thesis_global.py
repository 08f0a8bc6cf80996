"""Thesis 6.2a-d on the shipped scenario files with a real primitive database.

6.2a, 6.2d and the dense re-check run in the default set (~25 s on 2 cores) on the
shipped ``wheelchair`` database, so CI checks them on every machine alike; 6.2b and
6.2c (iteration sweep, ~1 min) are ``slow`` and use the scenario's database when its
file exists (``thesis``, built once into the cache), else ``wheelchair``, else
``data/tiny_wheelchair.npz`` (8 headings, speeds 0.35 and 0.7 m/s, +-1 m, built with
``primitives.build.build_database``); a test never triggers a database build.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import api
from hawheel_core.geometry import point_in_polygon
from hawheel_core.scenario import load_world

ROOT = Path(__file__).resolve().parents[2]
TINY = Path(__file__).resolve().parent / "data" / "tiny_wheelchair.npz"


def world_with_db(name: str, shipped: bool = False, **gp):
    """The thesis scenario ``name`` with the first database file found (``shipped``: skip
    the scenario's own database and start from the shipped ``wheelchair`` one)."""
    from hawheel_core.primitives.database import resolve

    w = load_world(ROOT / "scenarios" / "thesis" / f"{name}.yaml")
    own = () if shipped else (w.global_planner.database,)
    for db in (*own, "wheelchair", str(TINY)):
        if resolve(db).exists():
            return dataclasses.replace(w, global_planner=dataclasses.replace(
                w.global_planner, database=db, **gp))
    raise FileNotFoundError(f"none of {own}, wheelchair, {TINY} exists")


def time_inside(samples: np.ndarray, poly: np.ndarray) -> float:
    inside = point_in_polygon(samples[:, 1:3], poly)
    return float(np.sum(np.diff(samples[:, 0]) * (inside[1:] & inside[:-1])))


def densest(world) -> np.ndarray:
    return max(world.crowds, key=lambda c: c.probability).polygon


def test_6_2a_crowd_aware_plan_avoids_the_dense_cluster() -> None:
    w = world_with_db("6_2a", shipped=True, planner="lattice")
    free_w = dataclasses.replace(w, global_planner=dataclasses.replace(w.global_planner,
                                                                      w_p=0.0))
    crowded = api.plan(w)
    free = api.plan(free_w)
    assert crowded.found and free.found
    dense = densest(w)
    assert time_inside(free.samples, dense) > 1.0
    assert time_inside(crowded.samples, dense) == 0.0
    assert crowded.crowd_cost < 0.5 * free.crowd_cost


@pytest.mark.slow
def test_6_2b_cost_over_iterations_falls_to_the_lattice_optimum() -> None:
    w = world_with_db("6_2b")
    opt = api.plan(w, planner="lattice").cost
    costs = [api.plan(w, iterations=k, rng=np.random.default_rng(0)).cost
             for k in (5_000, 20_000, 80_000)]
    assert all(b <= a for a, b in zip(costs, costs[1:], strict=False))
    assert costs[-1] >= opt - 1e-6
    assert costs[-1] <= 1.05 * opt


@pytest.mark.slow
def test_6_2c_crosses_the_only_passage_by_the_shortest_way() -> None:
    w = world_with_db("6_2c", planner="lattice")
    p = api.plan(w)
    assert p.found
    passage = densest(w)
    depth = float(passage[:, 1].max() - passage[:, 1].min())
    v_max = float(api.planner_database(w.global_planner.database).grid.v_max)
    t_in = time_inside(p.samples, passage)
    assert t_in >= 0.9 * depth / v_max
    assert t_in <= 1.3 * depth / v_max


def test_6_2d_full_pipeline_reaches_the_goal_without_collision() -> None:
    w = world_with_db("6_2d", shipped=True)
    trace = api.run_pipeline(w)
    assert trace.plan is not None and trace.plan.found
    assert trace.reached
    assert not any("collision" in text.lower() for _, text in trace.events)


def test_real_database_plans_are_collision_free_by_dense_recheck() -> None:
    from tests.rrt.synthetic_db import footprint_collides

    w = world_with_db("6_2a", shipped=True)
    for planner in ("lattice", "rrt"):
        p = api.plan(w, planner=planner, iterations=8_000)
        assert p.found
        hit = footprint_collides(p.samples, w.map.walls, w.map.bounds, w.robot.vehicle)
        assert not hit.any()
        # the dense samples are one continuous motion
        assert np.hypot(*np.diff(p.samples[:, 1:3], axis=0).T).max() < 0.2
