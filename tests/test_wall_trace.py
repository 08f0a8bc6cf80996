"""Grid -> wall polygons (wall_trace): bounded error against the grid itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from hawheel_core import wall_trace
from hawheel_core.ros_map import load_ros_map

DEPOT = Path(__file__).resolve().parents[1] / "assets" / "maps" / "depot.yaml"


def _cells(occ: np.ndarray, origin: np.ndarray, res: float):
    """Exact union of the non-free cell squares (independent of the tracer)."""
    iy, ix = np.nonzero(occ)
    x0, y0 = origin[0] + ix * res, origin[1] + iy * res
    return shapely.union_all(shapely.box(x0, y0, x0 + res, y0 + res))


def _check(occ: np.ndarray, origin=(0.0, 0.0), res: float = 0.05) -> wall_trace.TracedWalls:
    origin = np.asarray(origin, float)
    tw = wall_trace.trace_grid(occ, origin, res)
    tol = tw.tolerance
    assert tol == pytest.approx(0.5 * res)
    polys = []
    for k in range(tw.n_polygons):
        rings = [r for r, p in zip(tw.rings, tw.ring_polygon, strict=True) if p == k]
        polys.append(shapely.Polygon(rings[0], rings[1:]))
    traced = shapely.union_all(polys)
    cells = _cells(occ, origin, res)
    eps = 1e-9 * res * res
    # no point of the walls farther than tol from a non-free cell ...
    assert shapely.difference(traced, shapely.buffer(cells, tol)).area <= eps
    # ... and every point of a non-free cell farther than tol from free space inside
    assert shapely.difference(shapely.buffer(cells, -tol), traced).area <= eps
    # every non-free cell centre inside, every free one outside
    iy, ix = np.mgrid[0:occ.shape[0], 0:occ.shape[1]]
    centres = shapely.points(origin[0] + (ix + 0.5) * res, origin[1] + (iy + 0.5) * res)
    shapely.prepare(traced)
    inside = shapely.contains(traced, centres)
    np.testing.assert_array_equal(inside, occ)
    # the convex pieces are the polygons: same area, nothing outside them
    pieces = [shapely.Polygon(p) for p in tw.pieces]
    union = shapely.union_all(pieces)
    assert sum(shapely.area(pieces)) == pytest.approx(traced.area, rel=1e-9, abs=eps)
    assert shapely.symmetric_difference(union, traced).area <= 1e-6 * max(traced.area, res**2)
    for p in tw.pieces:  # convex, counter-clockwise, 3..MAX_CORNERS corners, none straight
        q = np.asarray(p)
        assert 3 <= len(q) <= wall_trace.MAX_CORNERS
        e = np.roll(q, -1, axis=0) - q
        crs = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
        assert np.all(crs > 0)
    return tw


def test_room_with_one_cell_walls_and_a_hole() -> None:
    occ = np.zeros((30, 40), bool)
    occ[2, 2:38] = occ[27, 2:38] = True          # one-cell outer walls
    occ[2:28, 2] = occ[2:28, 37] = True
    occ[2:28, 20] = True                           # one-cell wall between two rooms
    occ[12:15, 20] = False                         # with a door
    occ[8:14, 6:14] = True                         # a box with a free pocket (hole)
    occ[10:12, 9:11] = False
    occ[20, 28] = True                             # a lone cell
    occ[22, 30] = occ[23, 31] = True               # diagonal pair (saddle)
    tw = _check(occ, origin=(-1.0, 2.5), res=0.05)
    assert (tw.ring_polygon == tw.ring_polygon[0]).sum() >= 2 or tw.n_polygons >= 2
    # the pocket is a hole: its ring is not a polygon's first ring
    first = {int(p): i for i, p in reversed(list(enumerate(tw.ring_polygon)))}
    assert len(tw.rings) > len(first)


def test_thin_wall_stays_thin() -> None:
    occ = np.zeros((20, 21), bool)
    occ[:, 10] = True
    res = 0.1
    tw = _check(occ, res=res)
    line = shapely.LineString([(0.0, 1.0), (2.1, 1.0)])
    polys = [shapely.Polygon(p) for p in tw.pieces]
    width = shapely.intersection(shapely.union_all(polys), line).length
    assert res * 0.99 <= width <= res + 2 * tw.tolerance


def test_ring_merges_into_few_long_pieces() -> None:
    # a one-cell box outline (a depot box): its triangulation's slivers merge back into
    # a few long convex strips (4 is the fewest; Hertel-Mehlhorn is within 4x of it)
    occ = np.zeros((30, 30), bool)
    occ[5, 5:25] = occ[24, 5:25] = occ[5:25, 5] = occ[5:25, 24] = True
    tw = _check(occ, res=0.05)
    assert len(wall_trace._triangles(
        np.asarray([shapely.Polygon(tw.rings[0], tw.rings[1:])]))) >= 16
    assert 4 <= len(tw.pieces) <= 8
    extent = sorted(np.ptp(np.asarray(p), axis=0).max() for p in tw.pieces)
    assert min(extent[-4:]) >= 0.5  # the four sides (plus small corner pieces)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_grids(seed: int) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((25, 31)) < 0.3
    _check(occ, origin=(0.3, -2.0), res=0.1)


def test_empty_and_full() -> None:
    tw = wall_trace.trace_grid(np.zeros((5, 5), bool), np.zeros(2), 0.1)
    assert tw.pieces == () and tw.rings == ()
    _check(np.ones((4, 6), bool), res=0.2)


def test_depot_within_tolerance() -> None:
    occ, origin, res = load_ros_map(DEPOT)
    tw = _check(occ, origin, res)
    assert 50 <= tw.n_polygons <= 500 and 1000 <= tw.n_edges <= 10_000
    # merged: far fewer pieces than the triangulation's triangles
    n_tri = len(wall_trace._triangles(np.asarray(
        [shapely.Polygon(tw.rings[i], [r for r, p in zip(tw.rings, tw.ring_polygon, strict=True)
                                       if p == tw.ring_polygon[i]][1:])
         for i in np.flatnonzero(np.r_[True, np.diff(tw.ring_polygon) != 0])])))
    assert len(tw.pieces) <= 0.5 * n_tri


def test_cached_by_content(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HAWHEEL_CACHE", str(tmp_path))
    occ = np.zeros((10, 10), bool)
    occ[3:6, 2:8] = True
    first = wall_trace.traced_walls(occ, np.zeros(2), 0.1)
    files = list((tmp_path / "walls").glob("*.npz"))
    assert len(files) == 1
    calls = []

    def traced(*a: object) -> None:
        calls.append(a)
        raise RuntimeError("traced")

    monkeypatch.setattr(wall_trace, "trace_grid", traced)
    again = wall_trace.traced_walls(occ, np.zeros(2), 0.1)
    assert not calls
    for a, b in zip(first.pieces, again.pieces, strict=True):
        np.testing.assert_array_equal(a, b)
    occ[0, 0] = True  # other content: traced anew
    with pytest.raises(RuntimeError, match="traced"):
        wall_trace.traced_walls(occ, np.zeros(2), 0.1)
    assert len(calls) == 1
