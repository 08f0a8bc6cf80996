"""The shipped scenarios set up what SPEC section 10 says they must show.

Checks the thesis numbers (starts, goals, pedestrians) and the geometry we drew:
straight lines that cross walls, passages wide enough for the chair, the crowd that
the human-free route crosses, the only passage. Paths are computed with Dijkstra on
the layered map (8-connected cells; cost per metre ``1 + w_p p`` = exposure at
constant speed), independent of the planners under test.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from hawheel_core import geometry, maps
from hawheel_core.scenario import load_scenario, load_world
from hawheel_core.world import World

THESIS = Path(__file__).resolve().parents[1] / "scenarios" / "thesis"
DEFAULT = THESIS.parent / "default.yaml"
#: Clearance [m] from the chair's centre: half its width (0.33 m) and a margin.
CHAIR_CLEARANCE = 0.6


def _world(name: str) -> World:
    return load_world(THESIS / f"{name}.yaml")


def _peds(w: World) -> list[tuple[list[float], list[float]]]:
    return [(p.position.tolist(), p.velocity.tolist()) for p in w.pedestrians]


# --- the thesis's numbers ---------------------------------------------------------------


def test_6_1_1_numbers() -> None:
    w = _world("6_1_1")
    assert w.robot.pose[:2].tolist() == [1.5, 8]
    assert [g.tolist() for g in w.goals] == [[3, 2], [7, 5.5]]
    assert not w.pedestrians


def test_6_1_2_limits() -> None:
    w = _world("6_1_2")
    assert (w.mpc.v_max, w.mpc.a_max) == (0.7, 0.35)


@pytest.mark.parametrize("name", ["6_1_3", "6_1_4_slack", "6_1_4_noslack"])
def test_6_1_3_and_4_numbers(name: str) -> None:
    w = _world(name)
    assert _peds(w) == [([5.5, 5.5], [-0.5, -0.5])]
    assert w.robot.pose[:2].tolist() == [2, 2]
    assert [g.tolist() for g in w.goals] == [[6, 6]]


def test_6_1_4_pair_differs_only_in_the_slack() -> None:
    a = load_scenario(THESIS / "6_1_4_slack.yaml")
    b = load_scenario(THESIS / "6_1_4_noslack.yaml")
    assert a.mpc.soft_position is True and b.mpc.soft_position is False
    assert a.mpc.dl_sl == b.mpc.dl_sl == 0.5
    skip = {"name", "description", "mpc"}
    assert a.model_dump(exclude=skip) == b.model_dump(exclude=skip)
    assert a.mpc.model_dump(exclude={"soft_position"}) == b.mpc.model_dump(
        exclude={"soft_position"})


def test_6_1_5_numbers() -> None:
    a = _world("6_1_5a")
    assert _peds(a) == [([6, 5], [-0.5, 0]), ([6.5, 7], [-0.5, -0.3]), ([5, 8], [0, -1]),
                        ([1.5, 3], [0.9, -0.3])]
    assert a.robot.pose[:2].tolist() == [2, 4] and [g.tolist() for g in a.goals] == [[7, 7]]
    b = _world("6_1_5b")
    assert _peds(b) == [([5.8, 5], [-0.7, 0])]
    assert b.robot.pose[:2].tolist() == [1.5, 5] and [g.tolist() for g in b.goals] == [[6.5, 5]]
    c = _world("6_1_5c")
    assert _peds(c) == [([1.5, 7], [0, -0.3]), ([4, 7.5], [-0.1, -0.5]),
                        ([5.5, 6.5], [0.3, -0.6])]
    assert c.robot.pose[:2].tolist() == [1.5, 8.5]
    assert [g.tolist() for g in c.goals] == [[1.5, 1.5], [4, 1.5], [4, 8.5], [6.5, 2]]
    assert len(c.map.obstacles) == 1


@pytest.mark.parametrize("name", ["6_2a", "6_2b", "6_2c", "6_2d", "default"])
def test_6_2_start_and_goal_region(name: str) -> None:
    w = load_world(DEFAULT) if name == "default" else _world(name)
    assert w.robot.pose.tolist() == [1, 18, 0]
    np.testing.assert_array_equal(w.map.bounds, [[0, 0], [20, 20]])
    gr = w.global_planner.goal_region
    assert (tuple(gr.center), tuple(gr.size), gr.heading) == ((17.5, 2.5), (1, 1), None)
    assert w.crowds


def test_databases_and_the_default() -> None:
    for name in ("6_2a", "6_2b", "6_2c"):
        assert _world(name).global_planner.database == "thesis"
    d, full = load_world(DEFAULT), _world("6_2d")
    assert d.global_planner.database == full.global_planner.database == "wheelchair"
    assert d.global_planner.iterations <= 50_000
    assert 6 <= len(d.pedestrians) <= 10
    assert all(p.behaviour == "constant" for p in d.pedestrians)
    assert full.pedestrians


# --- the geometry we drew ---------------------------------------------------------------


def _crosses_a_wall(w: World, a: np.ndarray, b: np.ndarray) -> bool:
    for poly in w.map.walls:
        e = geometry.polygon_edges(poly)
        if np.any(geometry.segments_intersect(a[:2], b[:2], e[:, 0], e[:, 1])):
            return True
    return False


def _free(w: World, clearance: float) -> tuple[maps.LayeredMap, np.ndarray]:
    m = maps.build_layered_map(w)
    return m, ~m.inflate(clearance).occupancy


def _cell(m: maps.LayeredMap, xy: np.ndarray) -> tuple[int, int]:
    ix, iy = m.world_to_cell(np.asarray(xy[:2], float))
    return int(iy), int(ix)


def _connected(w: World, points: list[np.ndarray], clearance: float) -> bool:
    m, free = _free(w, clearance)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3)))
    ids = {labels[_cell(m, p)] for p in points}
    return 0 not in ids and len(ids) == 1


def _path(w: World, start: np.ndarray, goal: np.ndarray, w_p: float,
          free: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Cells (k, 2) [iy, ix] of the cheapest 8-connected path and its length [m]."""
    m, free0 = _free(w, CHAIR_CLEARANCE)
    free = free0 if free is None else free
    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    cost = 1.0 + w_p * m.probability
    rows, cols, vals = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, ny - dy), slice(max(0, -dx), nx - max(0, dx)))
        b = (slice(dy, ny), slice(max(0, dx), nx - max(0, -dx)))
        ok = free[a] & free[b]
        step = m.resolution * math.hypot(dx, dy) * 0.5 * (cost[a] + cost[b])
        rows.append(idx[a][ok])
        cols.append(idx[b][ok])
        vals.append(step[ok])
    r, c, v = (np.concatenate(x) for x in (rows, cols, vals))
    graph = coo_matrix((np.r_[v, v], (np.r_[r, c], np.r_[c, r])), shape=(ny * nx,) * 2).tocsr()
    s, g = idx[_cell(m, start)], idx[_cell(m, goal)]
    dist, pred = dijkstra(graph, indices=s, return_predecessors=True)
    assert np.isfinite(dist[g]), "goal unreachable"
    cells = [g]
    while cells[-1] != s:
        cells.append(pred[cells[-1]])
    cells = np.array(cells[::-1])
    out = np.stack([cells // nx, cells % nx], axis=1)
    length = float(np.sum(np.hypot(*np.diff(out, axis=0).T)) * m.resolution)
    return out, length


def _length_inside(w: World, cells: np.ndarray, polygon: np.ndarray) -> float:
    m = maps.build_layered_map(w)
    xy = m.cell_to_world(cells[:, ::-1]) + m.resolution / 2
    inside = geometry.point_in_polygon(xy, polygon)
    steps = np.hypot(*np.diff(cells, axis=0).T) * m.resolution
    return float(np.sum(steps[inside[1:] & inside[:-1]]))


def test_6_1_1_straight_lines_cross_walls_but_a_wide_path_exists() -> None:
    w = _world("6_1_1")
    legs = [w.robot.pose[:2], *w.goals]
    for a, b in zip(legs[:-1], legs[1:], strict=True):
        assert _crosses_a_wall(w, a, b), (a, b)
    # a path for the chair's centre keeping 1 m from every wall
    assert _connected(w, legs, clearance=1.0)


def test_6_1_2_and_6_1_5_legs_are_free_of_walls() -> None:
    for name in ("6_1_2", "6_1_5b"):
        w = _world(name)
        legs = [w.robot.pose[:2], *w.goals]
        for a, b in zip(legs[:-1], legs[1:], strict=True):
            assert not _crosses_a_wall(w, a, b), (name, a, b)


def test_6_1_5b_corridor_is_2_5_m_wide() -> None:
    w = _world("6_1_5b")
    for x in (1.5, 4.0, 6.5):
        p = np.array([[x, 5.0]])
        d = [float(geometry.distance_point_polygon(p, poly)[0]) for poly in w.map.walls]
        assert sorted(d) == pytest.approx([1.25, 1.25])


def test_6_1_5c_obstacle_blocks_the_last_leg() -> None:
    w = _world("6_1_5c")
    ob = w.map.obstacles[0]
    a, b = w.goals[2], w.goals[3]
    d = float(geometry.distance_point_segment(ob.position, a, b))
    inradius = ob.radius * math.cos(math.pi / ob.n_sides)
    assert d < inradius  # the straight leg runs through the box, whatever its orientation
    # and pedestrian p1 starts ahead of the chair on its first leg, slower than v_max
    p1 = w.pedestrians[0]
    assert p1.position[0] == w.robot.pose[0] and p1.position[1] < w.robot.pose[1]
    assert 0 < np.hypot(*p1.velocity) < w.mpc.v_max


@pytest.mark.parametrize("name", ["6_2a", "6_2d", "default"])
def test_building_route_avoids_the_crowd_the_human_free_route_crosses(name: str) -> None:
    w = load_world(DEFAULT) if name == "default" else _world(name)
    start, goal = w.robot.pose[:2], np.asarray(w.global_planner.goal_region.center)
    assert _connected(w, [start, goal], CHAIR_CLEARANCE)  # doors fit the chair
    dense = max(w.crowds, key=lambda c: c.probability).polygon
    free_cells, free_len = _path(w, start, goal, w_p=0.0)
    aware_cells, aware_len = _path(w, start, goal, w_p=w.global_planner.w_p)
    assert _length_inside(w, free_cells, dense) > 2.0
    assert _length_inside(w, aware_cells, dense) < 0.5
    assert aware_len > free_len


def test_6_2c_the_crowd_is_on_the_only_passage_and_is_crossed_the_short_way() -> None:
    w = _world("6_2c")
    start, goal = w.robot.pose[:2], np.asarray(w.global_planner.goal_region.center)
    dense = max(w.crowds, key=lambda c: c.probability).polygon
    m, free = _free(w, CHAIR_CLEARANCE)
    xy = m.cell_centres().reshape(-1, 2)
    no_crowd = free & ~geometry.point_in_polygon(xy, dense).reshape(free.shape)
    labels, _ = ndimage.label(no_crowd, structure=np.ones((3, 3)))
    assert labels[_cell(m, start)] != labels[_cell(m, goal)]  # only passage
    free_cells, _ = _path(w, start, goal, w_p=0.0)
    aware_cells, _ = _path(w, start, goal, w_p=w.global_planner.w_p)
    ys = dense[:, 1]
    thickness = ys.max() - ys.min()
    assert _length_inside(w, aware_cells, dense) < thickness + 0.3
    assert _length_inside(w, free_cells, dense) > thickness + 1.0
