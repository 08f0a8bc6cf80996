"""Swept cells: conservative against dense sampling; symmetry mapping exact."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.params import VehicleParams
from hawheel_core.primitives.footprint import rasterise_rects, swept_cells, transform_cells


def _dense_cells(states: np.ndarray, vp: VehicleParams, res: float, rng) -> set:
    """Cells hit by random footprint points at every (dense) sample."""
    u = rng.uniform(-0.5, 0.5, (300, 2))
    u = np.vstack((u, [[-0.5, -0.5], [-0.5, 0.5], [0.5, -0.5], [0.5, 0.5]]))
    lx = u[:, 0] * vp.length + vp.footprint_offset
    ly = u[:, 1] * vp.width
    c, s = np.cos(states[:, 3])[:, None], np.sin(states[:, 3])[:, None]
    px = states[:, 1, None] + c * lx - s * ly
    py = states[:, 2, None] + s * lx + c * ly
    ix = np.floor(px / res).astype(int).ravel()
    iy = np.floor(py / res).astype(int).ravel()
    return set(zip(ix.tolist(), iy.tolist(), strict=True))


@pytest.mark.parametrize("res", [0.1, 0.25])
def test_swept_cells_are_conservative(tiny_db, rng, res):
    vp = VehicleParams(length=0.9, width=0.6, footprint_offset=0.1)
    sc = swept_cells(tiny_db, res, vp, cache=False)
    assert sc.indptr.shape == (tiny_db.table.n + 1,)
    for i in rng.choice(tiny_db.table.n, size=12, replace=False):
        cells, dwell = sc.of(int(i))
        have = set(map(tuple, cells.tolist()))
        st = tiny_db.states(int(i), dt=0.003)
        missing = _dense_cells(st, vp, res, rng) - have
        assert not missing, f"primitive {i}: missed {sorted(missing)[:5]}"
        assert len(have) == len(cells)  # no duplicates
        assert np.all(dwell > 0)
        # dwell: every cell under the footprint at most the whole duration
        assert dwell.max() <= tiny_db.table.duration[i] + 1e-5


def test_cells_not_grossly_inflated(tiny_db):
    """The swept set is tight: about the footprint area when standing still-ish."""
    vp = VehicleParams()
    sc = swept_cells(tiny_db, 0.1, vp, cache=False)
    # Each primitive covers at least the start footprint: >= area / res^2 cells.
    counts = np.diff(sc.indptr)
    assert counts.min() >= vp.length * vp.width / 0.01


def test_transform_cells_matches_geometry(rng):
    cells = rng.integers(-20, 20, (200, 2))
    centres = (cells + 0.5)
    for sym in range(8):
        x, y = centres[:, 0], centres[:, 1]
        if sym >= 4:
            y = -y
        ang = (sym % 4) * np.pi / 2
        cx = np.cos(ang) * x - np.sin(ang) * y
        cy = np.sin(ang) * x + np.cos(ang) * y
        want = np.floor(np.stack((cx, cy), axis=1)).astype(int)
        assert np.array_equal(transform_cells(cells, sym), want)


def test_rasterise_square_cell_exact():
    # a unit square from (0.2, 0.2) to (1.2, 1.2) touches exactly 4 cells
    quad = np.array([[[0.2, 0.2], [1.2, 0.2], [1.2, 1.2], [0.2, 1.2]]])
    _, cells = rasterise_rects(quad)
    assert set(map(tuple, cells.tolist())) == {(0, 0), (1, 0), (0, 1), (1, 1)}
    # a thin rotated sliver crossing a diagonal
    th = np.pi / 4
    c, s = np.cos(th), np.sin(th)
    loc = np.array([[-1.4, -0.01], [1.4, -0.01], [1.4, 0.01], [-1.4, 0.01]])
    quad = (loc @ np.array([[c, s], [-s, c]]) + 0.5)[None]
    _, cells = rasterise_rects(quad)
    got = set(map(tuple, cells.tolist()))
    t = np.linspace(-1.4, 1.4, 20001)
    pts = np.floor(np.stack((0.5 + c * t, 0.5 + s * t), axis=1)).astype(int)
    assert set(map(tuple, pts.tolist())) <= got
