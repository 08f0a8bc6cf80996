"""The reachable-set certificate: its pieces against brute force, its verdicts on scenes
whose answer is known analytically, and its soundness (every real chair's trajectory --
the oracle's witnesses and the MPC's, judged by the loop -- lies inside its sets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from hawheel_core.bench.episode import run_episode
from hawheel_core.bench.scenes import _box, make_scene
from hawheel_core.oracle.certificate import (
    Grid,
    centre_of,
    certify,
    dilate,
    people_blocked,
    reach_sets,
    wall_blocked,
)
from hawheel_core.oracle.policy import run_oracle
from hawheel_core.oracle.search import solve
from tests.oracle.handmade import crossing, scene, sweep, walker

SAMPLES = np.linspace(0.0, 1.0, 6)
"""Points per cell side of the brute-force checks (corners included)."""


def _square_gap(i: int, j: int, a: np.ndarray) -> float:
    """Least distance [cells] between the squares of cell (i, j) and any cell of a."""
    ai, aj = np.nonzero(a)
    gx = np.maximum(np.abs(ai - i) - 1, 0)
    gy = np.maximum(np.abs(aj - j) - 1, 0)
    return float(np.min(np.hypot(gx, gy)))


def test_dilation_is_the_square_distance_rounded_outward():
    rng = np.random.default_rng(3)
    for r in (0.0, 0.4, 1.0, 2.8, 4.5):
        a = rng.random((23, 19)) < 0.02
        a[11, 9] = True
        d = dilate(a, r)
        for i in range(a.shape[0]):
            for j in range(a.shape[1]):
                assert d[i, j] == (_square_gap(i, j, a) <= r + 1e-9), (r, i, j)


def _grid() -> Grid:
    return Grid(x0=-1.03, y0=-0.97, g=0.05, nx=44, ny=40, ring=0)


def _cell_points(grid: Grid, i: int, j: int) -> np.ndarray:
    x = grid.x0 + (i + SAMPLES) * grid.g
    y = grid.y0 + (j + SAMPLES) * grid.g
    return np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2)


def test_people_and_walls_remove_only_cells_they_wholly_cover():
    grid = _grid()
    centres = np.array([[0.02, 0.01], [-0.41, 0.33]])
    rho = 0.58
    blocked = people_blocked(grid, centres, rho)
    wall = np.array([[0.3, -0.9], [0.9, -0.9], [0.9, -0.5], [0.5, -0.2]])
    wb = wall_blocked(grid, (wall,), 0.33)
    poly = shapely.Polygon(wall)
    assert blocked.sum() > 300 and wb.sum() > 50
    for i in range(grid.nx):
        for j in range(grid.ny):
            pts = _cell_points(grid, i, j)
            inside = [bool(np.all(np.hypot(*(pts - c).T) < rho)) for c in centres]
            assert blocked[i, j] == any(inside), (i, j)  # a disc is convex: the corners
            if wb[i, j]:
                assert np.all(shapely.distance(poly, shapely.points(pts)) < 0.33)


def _empty(goal_x: float, time_limit: float):
    return scene([], (0.0, 0.0), (goal_x, 0.0), time_limit)


def test_empty_scene_bound_is_the_straight_line_at_v_max():
    # 5.8 m to the goal disc at 0.7 m/s: 8.29 s, so the goal is first possible at step 42
    # (8.4 s); the grid's outward rounding may bring it one step earlier, never later
    sc = _empty(6.1, 9.0)
    cert = certify(sc)
    assert not cert.infeasible and cert.first_goal_step in (41, 42)
    # with the acceleration limit the real chair needs 2 s + 5.1 m / 0.7 m/s = 9.29 s: the
    # witness search fails, the proof fails too -> unknown (the bound's gap)
    v = solve(sc, max_nodes=30_000)
    assert v.status == "unknown" and v.outcomes == ("budget", "budget")
    assert solve(_empty(6.1, 10.0)).status == "solved"
    # last step 40 (8.0 s): 5.6 m < 5.8 m minus the rounding (2 cells): certified
    assert certify(_empty(6.1, 8.2)).infeasible
    assert solve(_empty(6.1, 8.2)).status == "infeasible"


def test_empty_scene_sets_are_discs_within_the_rounding():
    sc = _empty(6.1, 9.0)
    grid, pr, sets = reach_sets(sc, stop_at_goal=False)
    cx, cy = grid.centres()
    far = np.hypot(np.abs(cx) + grid.g / 2, np.abs(cy) + grid.g / 2)  # farthest point
    near = np.hypot(np.maximum(np.abs(cx) - grid.g / 2, 0), np.maximum(np.abs(cy) - grid.g / 2, 0))
    ring = np.ones_like(sets[0])
    ring[grid.ring:-grid.ring, grid.ring:-grid.ring] = False
    for k in (1, 5, 20, 40):
        r = k * pr.speed * pr.tau
        assert np.all(sets[k][far <= r])  # every point a chair can reach is in
        # and not much more, but for the outer ring once the disc reaches it (outside the
        # grid R is unknown, so the whole ring is in R from then on)
        assert not np.any(sets[k][(near > r + 2 * grid.g * math.sqrt(2)) & ~ring])
        assert np.all(sets[k][ring]) == bool(np.any(ring & (near <= r)))


def test_wall_of_people_sweeping_the_corridor_is_certified_infeasible():
    cert = certify(sweep())
    assert cert.infeasible and cert.empty_step > 0  # the row leaves the chair no place
    assert solve(sweep()).status == "infeasible"


@pytest.mark.parametrize("drop", [0, 1, 2])
def test_removing_one_person_of_the_row_lifts_the_certificate(drop):
    cert = certify(sweep(drop=drop))
    assert not cert.infeasible
    if drop == 1:  # the gap in the middle: the witness drives through it
        assert solve(sweep(drop=1)).status == "solved"


def test_a_row_too_far_apart_to_block_is_not_certified():
    # the sweep with the row 1.1 m apart: 1.1 - 2 (0.33 + 0.25) < 0 still blocks the
    # inscribed disc, 1.3 m does not (a 0.14 m gap for its centre)
    h = 1.35
    walls = (_box(-0.5, -h - 0.2, 8.0, -h), _box(-0.5, h, 8.0, h + 0.2), _box(-0.5, -h, 0.2, h))

    def row(dy: float):
        return scene([walker(f"r{i}", (3.8, y), (-1.0, 0.0), 12.0)
                      for i, y in enumerate((-dy, 0.0, dy))], (1.0, 0.0), (3.0, 0.0), 10.0,
                     walls=walls)

    assert certify(row(1.1)).infeasible
    assert not certify(row(1.3)).infeasible


def _inside(sets, grid, pr, poses: np.ndarray) -> list[int]:
    """Steps k at which the chair's F at poses[k] lies in no cell of R_k."""
    out = []
    for k, pose in enumerate(poses[: len(sets)]):
        i, j = grid.index(centre_of(pose, pr))
        if not (0 <= i < grid.nx and 0 <= j < grid.ny and sets[k][i, j]):
            out.append(k)
    return out


def _check_trajectory(sc, poses: np.ndarray) -> None:
    grid, pr, sets = reach_sets(sc, stop_at_goal=False)
    assert len(sets) >= len(poses)
    assert _inside(sets, grid, pr, poses) == []


@pytest.mark.parametrize("make", [crossing, lambda: sweep(drop=1),
                                  lambda: make_scene("circle_blind", 10003),
                                  lambda: make_scene("ethucy", 4)])
def test_the_witness_lies_inside_every_reachable_set(make):
    sc = make()
    res = run_oracle(sc)
    assert res.episode is not None and res.episode.outcome.value == "success"
    _check_trajectory(sc, res.episode.trace.pose)
    cert = res.verdict.certificate
    assert cert.lower_bound_s <= res.verdict.arrival_s + 1e-9


def test_the_mpc_trajectory_lies_inside_every_reachable_set():
    sc = make_scene("circle_blind", 10003)
    ep = run_episode(sc, "mpc")
    assert ep.outcome.value == "success"
    _check_trajectory(sc, ep.trace.pose[np.isclose(ep.trace.t / 0.2, np.round(ep.trace.t / 0.2))])
