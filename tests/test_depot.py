"""The shipped real-map scenario (Nav2 depot): the whole closed loop sees the map.

Checked against the ROS grid itself, not the traced polygons.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from hawheel_core import api
from hawheel_core.params import SimParams
from hawheel_core.vehicle import footprint_corners

REPO = Path(__file__).resolve().parents[1]
DEPOT = REPO / "scenarios" / "maps" / "depot.yaml"


def _grid_boxes(w):
    occ, o, r = w.map.ros_occupancy, w.map.ros_origin, w.map.ros_resolution
    iy, ix = np.nonzero(occ)
    x0, y0 = o[0] + ix * r, o[1] + iy * r
    return shapely.STRtree(shapely.box(x0, y0, x0 + r, y0 + r))


def _near_nonfree(w, pts: np.ndarray, dist: float) -> np.ndarray:
    """(P,) bool: points within ``dist`` [m] of a non-free cell's square (grid lookup)."""
    occ, o, r = w.map.ros_occupancy, w.map.ros_origin, w.map.ros_resolution
    c = np.floor((pts - o) / r).astype(int)
    k = int(math.ceil(dist / r)) + 1
    out = np.zeros(len(pts), bool)
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            q = c + [dx, dy]
            ok = ((q[:, 0] >= 0) & (q[:, 0] < occ.shape[1]) & (q[:, 1] >= 0)
                  & (q[:, 1] < occ.shape[0]))
            lo = o + q * r
            gx = np.maximum(np.maximum(lo[:, 0] - pts[:, 0], pts[:, 0] - lo[:, 0] - r), 0.0)
            gy = np.maximum(np.maximum(lo[:, 1] - pts[:, 1], pts[:, 1] - lo[:, 1] - r), 0.0)
            hit = np.zeros(len(pts), bool)
            hit[ok] = occ[q[ok, 1], q[ok, 0]]
            out |= hit & (np.hypot(gx, gy) <= dist)
    return out


@pytest.fixture(scope="module")
def depot():
    return api.load_world(DEPOT)


def test_depot_walls_are_the_traced_map(depot) -> None:
    assert depot.map.traced_walls == len(depot.map.walls) > 1000
    gp = depot.global_planner
    assert gp is not None and len(depot.pedestrians) >= 3 and depot.crowds


def _mpc_only(depot, start, goal, duration: float, lidar: bool):
    w = dataclasses.replace(
        depot, global_planner=None, goals=(np.asarray(goal, float),), pedestrians=(),
        robot=dataclasses.replace(depot.robot, pose=np.asarray(start, float)),
        sim=dataclasses.replace(depot.sim, duration=duration, lidar=lidar))
    return w, api.run_closed_loop(w)


def _cells_under_footprint(w, trace, boxes) -> int:
    """Non-free cells the footprint covers at the logged poses and half-way between."""
    poses = trace.pose
    mid = 0.5 * (poses[1:] + poses[:-1])
    mid[:, 2] = poses[:-1, 2] + 0.5 * (np.remainder(np.diff(poses[:, 2]) + np.pi, 2 * np.pi)
                                       - np.pi)
    allp = np.vstack([poses, mid])
    fps = shapely.polygons([footprint_corners(p, w.robot.vehicle) for p in allp])
    return int(boxes.query(fps, predicate="intersects").shape[1])


def test_mpc_only_run_behind_a_box_stays_off_the_grid(depot) -> None:
    # In the open hall west of the first column of boxes, facing it; the goal lies
    # behind the box (between the first and second columns): the straight line crosses it.
    start = np.array([12.5, 5.5, 0.0])
    goal = np.array([16.9, 5.5])
    boxes = _grid_boxes(depot)
    line = shapely.LineString([start[:2], goal])
    assert len(boxes.query(line, predicate="intersects")) > 0
    w, trace = _mpc_only(depot, start, goal, 16.0, lidar=True)
    hits = _cells_under_footprint(w, trace, boxes)
    assert hits == 0, f"footprint over {hits} non-free cells"
    assert np.hypot(*(trace.pose[-1, :2] - goal)) < 0.5  # it went round the box
    m = api.run_metrics(trace, w)
    assert m["collisions"] == 0 and m["min_wall_distance_m"] is not None
    # lidar: the returns that hit something lie on the grid's non-free cells
    pts = trace.lidar_hits.reshape(-1, 2).astype(float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    assert len(pts) > 10_000
    near = _near_nonfree(w, pts, 0.1)
    assert near.mean() >= 0.95, f"only {near.mean():.3f} of lidar returns on the map"


@pytest.mark.parametrize("start", [(12.5, 4.3, 0.0), (28.0, 4.3, math.pi)],
                         ids=["from-west", "from-east-past-the-pillar"])
def test_mpc_only_run_into_the_gap_between_box_rows(depot, start) -> None:
    # The goal lies in the 1 m gap between the two rows of boxes (and, from the east,
    # behind the pillar that narrows the gap to 0.6 m): hundreds of wall pieces in
    # range. With the 8 nearest triangles the footprint went over the boxes' cells;
    # the chair must stay off every non-free cell (it may stop where it cannot pass).
    goal = np.array([18.4, 4.3])
    w, trace = _mpc_only(depot, start, goal, 20.0, lidar=False)
    hits = _cells_under_footprint(w, trace, _grid_boxes(depot))
    assert hits == 0, f"footprint over {hits} non-free cells"
    assert not trace.contacts
    assert np.hypot(*(trace.pose[-1, :2] - goal)) <= np.hypot(*(start[:2] - goal)) - 1.0


@pytest.mark.parametrize(("headings", "guard"), [((-0.4, -0.5, -0.61), False), ((-0.5,), True),
                                                 ((-0.61,), True)],
                         ids=["no-guard", "sweep-guard", "sweep-guard-recorded-start"])
def test_mpc_only_spin_between_box_columns_needs_the_sweep_guard(depot, headings, guard) -> None:
    # The realmap sweep's run 6 of seed 0 (22.6, 7.8) -> (27.7, 4.2): without the jerk
    # term the chair turns hard between two box columns and the rear swings over a box;
    # the sweep guard (``mpc.sweep``) keeps every executed step off it. Whether one
    # start heading touches without the guard follows 1e-10 changes of the QP answers
    # (a0f17d5's entering rule, the running-sum rows), so the unguarded case is three
    # headings, most of which touch (~165 cells, 6 contacts each), recorded with the
    # evasion's full-step samples (``evade_jerk`` 0; the ramped ones miss the box there)
    # and the loop's saturation of the turn rate (``turn_row`` off: with the turn row one
    # of the three unguarded starts touches).
    goal = np.array([27.71, 4.24])
    touched = 0
    for heading in headings:
        d = dataclasses.replace(depot, mpc=dataclasses.replace(
            depot.mpc, jerk_weight=0.0, sweep_guard=guard,
            turn_row=depot.mpc.turn_row if guard else False,
            evade_jerk=depot.mpc.evade_jerk if guard else 0.0))
        w, trace = _mpc_only(d, np.array([22.61, 7.77, heading]), goal, 20.0, lidar=False)
        hits = _cells_under_footprint(w, trace, _grid_boxes(depot))
        if guard:
            assert hits == 0 and not trace.contacts, f"footprint over {hits} non-free cells"
        touched += hits > 0 and bool(trace.contacts)
    if not guard:  # the case is real: it touches without the guard
        assert touched >= 2, f"{touched} of {len(headings)} unguarded starts touched"


@pytest.mark.slow
def test_planned_and_tracked_run_reaches_the_goal(depot) -> None:
    w = dataclasses.replace(depot, sim=SimParams(**{**dataclasses.asdict(depot.sim),
                                                    "lidar": False}))
    trace = api.run_pipeline(w)
    m = api.run_metrics(trace, w)
    assert trace.plan is not None and trace.plan.found
    assert trace.reached and m["collisions"] == 0
