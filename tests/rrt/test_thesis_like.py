"""Thesis 6.2a-c behaviours on small maps with the synthetic database (fast versions;
``test_thesis_global.py`` runs the shipped scenario files with the real database)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hawheel_core.geometry import point_in_polygon
from hawheel_core.rrt.exact import exact_search
from hawheel_core.rrt.planner import plan, problem_for_world
from hawheel_core.rrt.rrt_star import rrt_star
from tests.rrt.synthetic_db import V, rect, room_world


def time_inside(samples: np.ndarray, poly: np.ndarray) -> float:
    """Seconds the odometric centre spends inside ``poly`` (dense samples)."""
    inside = point_in_polygon(samples[:, 1:3], poly)
    dt = np.diff(samples[:, 0])
    return float(np.sum(dt * (inside[1:] & inside[:-1])))


def without_crowd_cost(world):
    return dataclasses.replace(world, global_planner=dataclasses.replace(
        world.global_planner, w_p=0.0))


def test_6_2a_crowd_aware_plan_avoids_the_dense_cluster(db, swept) -> None:
    dense = rect(4.0, 1.5, 6.0, 4.5)
    w = room_world((10.0, 6.0), [], crowds=[(dense, 0.8)], start=(1.0, 3.0, 0.0),
                   goal=(9.0, 3.0))
    crowded = plan(w, w.global_planner, db, np.random.default_rng(0), swept=swept,
                   iterations=15_000)
    free = plan(without_crowd_cost(w), without_crowd_cost(w).global_planner, db,
                np.random.default_rng(0), swept=swept, iterations=15_000)
    assert crowded.found and free.found
    assert free.crowd_cost > 0
    assert crowded.crowd_cost < 0.25 * free.crowd_cost
    assert time_inside(free.samples, dense) > 2.0
    assert time_inside(crowded.samples, dense) == 0.0
    # the detour costs time, the crowd-free route is the faster one
    assert crowded.duration_s > free.duration_s


def test_6_2b_cost_over_an_iteration_sweep_falls_to_the_optimum(db, swept) -> None:
    walls = [rect(3.9, 0.0, 4.1, 2.2), rect(3.9, 3.8, 4.1, 8.0), rect(7.9, 0.0, 8.1, 5.0),
             rect(7.9, 6.6, 8.1, 8.0)]
    w = room_world((12.0, 8.0), walls,
                   crowds=[(rect(1.5, 2.5, 3.0, 5.5), 0.6), (rect(5.0, 1.0, 7.0, 4.0), 0.3)],
                   start=(1.0, 1.0, 0.0), goal=(10.5, 1.5))
    pb = problem_for_world(w, w.global_planner, db, swept=swept)
    opt = exact_search(pb, v_max=db.grid.v_max).cost
    sweep = [2_000, 4_000, 6_000, 12_000]
    costs = [rrt_star(pb, k, np.random.default_rng(0)).cost for k in sweep]
    assert all(b <= a for a, b in zip(costs, costs[1:], strict=False))
    assert costs[0] > 1.05 * opt
    assert costs[-1] <= 1.01 * opt and costs[-1] >= opt - 1e-6


def test_6_2c_crosses_the_only_passage_by_the_shortest_way(db, swept) -> None:
    # a 2 m thick wall at x in [4, 6] with one passage y in [2, 6], full of crowd
    passage = rect(4.0, 2.0, 6.0, 6.0)
    walls = [rect(4.0, 0.0, 6.0, 2.0), rect(4.0, 6.0, 6.0, 8.0)]
    w = room_world((10.0, 8.0), walls, crowds=[(passage, 0.9)], start=(1.0, 6.5, 0.0),
                   goal=(9.0, 1.5))
    p = plan(w, w.global_planner, db, np.random.default_rng(1), swept=swept,
             iterations=15_000)
    free = plan(without_crowd_cost(w), without_crowd_cost(w).global_planner, db,
                np.random.default_rng(1), swept=swept, iterations=15_000)
    assert p.found and free.found
    t_min = 2.0 / V  # straight across the 2 m deep passage at full speed
    t_in = time_inside(p.samples, passage)
    assert t_in >= t_min - 0.1          # it does go through
    assert t_in <= 1.1 * t_min          # ... by the shortest way
    # the crowd-free optimum is indifferent to the time inside: of its tied optima (4.05 s
    # and 5.71 s inside for seeds 1 and 2) none spends less time there or less exposure
    assert time_inside(free.samples, passage) >= t_in - 1e-9
    assert p.crowd_cost <= free.crowd_cost + 1e-9


@pytest.mark.parametrize("mode", ["exposure", "thesis"])
def test_both_crowd_cost_modes_plan(db, swept, mode) -> None:
    w = room_world((10.0, 6.0), [], crowds=[(rect(4.0, 1.5, 6.0, 4.5), 0.8)],
                   start=(1.0, 3.0, 0.0), goal=(9.0, 3.0), crowd_cost=mode)
    p = plan(w, w.global_planner, db, np.random.default_rng(0), swept=swept, iterations=6000)
    assert p.found and np.isfinite(p.cost)
