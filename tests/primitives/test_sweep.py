"""Batched swept cells: equal to the one-at-a-time reference; exact rasterisation."""

from __future__ import annotations

import os

import numpy as np
import pytest

from hawheel_core.params import VehicleParams
from hawheel_core.primitives import sweep
from hawheel_core.primitives.database import open_database
from hawheel_core.primitives.footprint import (
    compute_rep_cells,
    rasterise_rects,
    reference_rep_cells,
)
from hawheel_core.primitives.tpbvp import seg_integrals

F32_ULP = 2.0**-23  # relative spacing of float32


def _rects(rng, n: int, hl=5.375, hw=3.425) -> np.ndarray:
    th = rng.uniform(0, 2 * np.pi, n)
    th[: n // 4] = np.round(th[: n // 4] / (np.pi / 4)) * np.pi / 4  # axis-aligned, 45 deg
    cx, cy = rng.uniform(-20, 20, (2, n))
    loc = np.array([[hl, -hw], [hl, hw], [-hl, hw], [-hl, -hw]])
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    X = cx[:, None] + c * loc[:, 0] - s * loc[:, 1]
    Y = cy[:, None] + s * loc[:, 0] + c * loc[:, 1]
    return np.stack((X, Y), axis=2)


def _quad_meets_cell(q: np.ndarray, ix: int, iy: int, tol: float = 1e-6) -> bool:
    """Separating-axis test of convex quad q (4, 2) against the unit cell (ix, iy)."""
    sq = np.array([[ix, iy], [ix + 1, iy], [ix + 1, iy + 1], [ix, iy + 1]], float)
    edges = np.roll(q, -1, axis=0) - q
    axes = np.vstack(([1.0, 0.0], [0.0, 1.0], np.column_stack((-edges[:, 1], edges[:, 0]))))
    for ax in axes:
        a, b = q @ ax, sq @ ax
        gap = tol * np.linalg.norm(ax)
        if a.max() < b.min() - gap or b.max() < a.min() - gap:
            return False
    return True


def test_rasterise_rects_is_tight_and_complete(rng):
    """Every cell returned meets the rectangle (not its bounding box), none is missed."""
    quads = _rects(rng, 40)
    pose, cells = rasterise_rects(quads)
    for p in range(len(quads)):
        got = {tuple(c) for c in cells[pose == p].tolist()}
        assert all(_quad_meets_cell(quads[p], *c) for c in got)
        u = rng.uniform(0, 1, (4000, 2))  # dense points of the rectangle
        a, b, d = quads[p, 0], quads[p, 1], quads[p, 3]
        pts = a + u[:, :1] * (b - a) + u[:, 1:] * (d - a)
        assert {tuple(c) for c in np.floor(pts).astype(int).tolist()} <= got
    # a 45-degree square covers about its area, not twice it (its bounding box)
    sq = _rects(np.random.default_rng(1), 1, hl=5.0, hw=5.0)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    sq[0] = np.array([[5, -5], [5, 5], [-5, 5], [-5, -5]]) @ np.array([[c, s], [-s, c]]) + 0.3
    assert len(rasterise_rects(sq)[1]) < 1.5 * 100


def test_rect_column_spans_equal_rasterise_rects(rng):
    quads = _rects(rng, 3000)
    pose, cells = rasterise_rects(quads)
    want = set(zip(pose.tolist(), cells[:, 0].tolist(), cells[:, 1].tolist(), strict=True))
    x0, valid, r0, r1 = sweep.rect_column_spans(quads)
    p, j = np.nonzero(valid)
    n = r1[p, j] - r0[p, j] + 1
    assert n.min() >= 1
    pp = np.repeat(p, n)
    ix = np.repeat(x0[p] + j, n)
    iy = np.repeat(r0[p, j], n) + np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    got = set(zip(pp.tolist(), ix.tolist(), iy.tolist(), strict=True))
    assert got == want


def test_segment_integrals_match_quadrature():
    x = np.concatenate([np.linspace(-1.6, 1.6, 4001), [0.0, 1e-300, -1e-12, 1.5, -1.5]])
    E0, E1, cx, sx = sweep.e01(x)
    ref = seg_integrals(x)
    assert np.allclose(E0, ref[0], rtol=4e-15, atol=0)
    assert np.allclose(E1, ref[1], rtol=4e-15, atol=0)
    assert np.allclose(cx, np.cos(x), rtol=0, atol=4e-16)
    assert np.allclose(sx, np.sin(x), rtol=0, atol=4e-16)


def _wheelchair():
    return open_database("wheelchair")


@pytest.fixture(scope="module")
def wheelchair_db():
    return _wheelchair()


def test_batch_states_match_sample_states(tiny_db, wheelchair_db, rng):
    for db, reps in ((tiny_db, np.arange(len(tiny_db.reps.key))),
                     (wheelchair_db, rng.choice(len(wheelchair_db.reps.key), 80, False))):
        reps = reps[db.reps.status[reps] == 0]
        dt = sweep.sample_dt(db, reps, db.vehicle, 0.025)
        ptr, t, pos, th, rot = sweep.batch_states(db, reps, dt)
        for b, r in enumerate(reps):
            st = db.rep_states(int(r), float(dt[b]))
            sl = slice(ptr[b], ptr[b + 1])
            assert np.array_equal(t[sl], st[:, 0])
            assert np.allclose(pos[sl].real, st[:, 1], rtol=0, atol=1e-12)
            assert np.allclose(pos[sl].imag, st[:, 2], rtol=0, atol=1e-12)
            assert np.allclose(th[sl], st[:, 3], rtol=0, atol=1e-12)
            assert np.allclose(rot[sl], np.exp(1j * st[:, 3]), rtol=0, atol=1e-12)


def _assert_same(got, want):
    ip, c, d = got
    rip, rc, rd = want
    assert np.array_equal(ip, rip)
    assert np.array_equal(c, rc)  # cell for cell, in the same order
    assert c.dtype == rc.dtype == np.int16 and d.dtype == rd.dtype == np.float32
    assert np.all(np.abs(d - rd) <= F32_ULP * np.abs(rd))  # float32 rounding


@pytest.mark.parametrize("res", [0.1, 0.25, 0.5])
def test_batched_equals_reference_tiny(tiny_db, res, monkeypatch):
    vp = VehicleParams(length=0.9, width=0.6, footprint_offset=0.1)
    want = reference_rep_cells(tiny_db, res, vp)
    _assert_same(compute_rep_cells(tiny_db, res, vp), want)
    monkeypatch.setattr(sweep, "SAMPLES_PER_BATCH", 50)  # many small batches
    _assert_same(compute_rep_cells(tiny_db, res, vp), want)
    _assert_same(sweep.batched_rep_cells(tiny_db, res, vp, workers=1), want)
    monkeypatch.setattr(sweep, "CUT_BAND", (-np.inf, np.inf))  # integer pose counts
    _assert_same(sweep.batched_rep_cells(tiny_db, res, vp), want)


def test_batched_equals_reference_wheelchair_subset(wheelchair_db, rng):
    db = wheelchair_db
    reps = np.sort(rng.choice(len(db.reps.key), 60, replace=False))
    for res, vp in ((0.1, db.vehicle), (0.05, VehicleParams(footprint_offset=0.12))):
        reps = reps[: 60 if res == 0.1 else 15]
        want = reference_rep_cells(db, res, vp, reps=reps)
        _assert_same(sweep.batched_rep_cells(db, res, vp, reps=reps), want)


def test_swept_cells_cache_round_trip(tiny_db, tmp_path, monkeypatch):
    from hawheel_core.primitives import footprint

    monkeypatch.setattr(footprint, "CACHE", tmp_path)
    vp = VehicleParams()
    first = footprint.swept_cells(tiny_db, 0.25, vp)
    footprint.wait_for_cache_writes()
    files = sorted(tmp_path.iterdir())
    # one .npy per array, no temporary left behind
    assert sorted(p.name.split(".")[-2] for p in files) == ["cells", "dwell", "indptr", "total"]
    assert all(p.suffix == ".npy" for p in files)
    again = footprint.swept_cells(tiny_db, 0.25, vp)
    assert len(again.maps) == 2   # cells and dwell mapped from the files
    assert not again.rep_cells.flags.writeable and not again.rep_dwell.flags.writeable
    assert again.key == first.key != ""
    for name in ("rep_indptr", "rep_cells", "rep_dwell", "rep_total"):
        assert np.array_equal(getattr(first, name), getattr(again, name))
    assert np.array_equal(first.rep_total, footprint.rep_dwell_totals(first.rep_indptr,
                                                                      first.rep_dwell))
    cells = next(p for p in files if p.name.endswith(".cells.npy"))
    # a damaged cache is rebuilt (damaged by replacing the file: writing into a file a
    # process has mapped would pull the pages from under it; the cache never does that)
    bad = tmp_path / "bad"
    bad.write_bytes(b"not an array")
    os.replace(bad, cells)
    assert np.array_equal(footprint.swept_cells(tiny_db, 0.25, vp).rep_cells, first.rep_cells)
    footprint.wait_for_cache_writes()
    cells.unlink()  # an incomplete one too
    assert np.array_equal(footprint.swept_cells(tiny_db, 0.25, vp).rep_cells, first.rep_cells)
    footprint.wait_for_cache_writes()


def test_cells_written_to_files_equal_the_in_memory_ones(tiny_db, tmp_path):
    vp = VehicleParams()
    want = sweep.batched_rep_cells(tiny_db, 0.25, vp)
    for workers in (1, 2):
        c, d = tmp_path / f"c{workers}.npy", tmp_path / f"d{workers}.npy"
        indptr = sweep.write_rep_cells(tiny_db, 0.25, vp, c, d, workers=workers)
        _assert_same((indptr, np.load(c), np.load(d)), want)
        assert np.load(c).dtype == np.int16 and np.load(d).dtype == np.float32
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".npy"] * 4  # no raw/tmp left


def test_swept_cells_with_and_without_cache_agree(tiny_db, tmp_path, monkeypatch):
    from hawheel_core.primitives import footprint

    monkeypatch.setattr(footprint, "CACHE", tmp_path)
    vp = VehicleParams()
    mem = footprint.swept_cells(tiny_db, 0.25, vp, cache=False)
    built = footprint.swept_cells(tiny_db, 0.25, vp)   # computed into the cache files
    assert len(built.maps) == 2 and mem.maps == ()
    for name in ("rep_indptr", "rep_cells", "rep_dwell", "rep_total"):
        assert np.array_equal(getattr(mem, name), getattr(built, name))
    built.release_pages()   # pages dropped, the arrays read them back
    for name in ("rep_cells", "rep_dwell"):
        assert np.array_equal(getattr(mem, name), getattr(built, name))


def test_rep_dwell_totals_sums_each_representative():
    from hawheel_core.primitives.footprint import rep_dwell_totals

    indptr = np.array([0, 0, 2, 2, 5, 5, 5])   # empty first, middle and trailing reps
    dwell = np.array([0.5, 0.25, 1.0, 2.0, 4.0], dtype=np.float32)
    assert rep_dwell_totals(indptr, dwell).tolist() == [0.0, 0.75, 0.0, 7.0, 0.0, 0.0]
    assert rep_dwell_totals(np.zeros(3, np.int64), np.zeros(0, np.float32)).tolist() == [0, 0]


def test_unsolved_representatives_have_no_cells(tiny_db):
    import dataclasses

    from hawheel_core.primitives.database import PRUNED, PrimitiveDatabase

    status = tiny_db.reps.status.copy()
    status[::3] = PRUNED
    db = PrimitiveDatabase(tiny_db.meta, dataclasses.replace(tiny_db.reps, status=status))
    vp = VehicleParams()
    got = sweep.batched_rep_cells(db, 0.25, vp)
    _assert_same(got, reference_rep_cells(db, 0.25, vp))
    assert np.all(np.diff(got[0])[::3] == 0) and np.all(np.diff(got[0])[1::3] > 0)
    empty = sweep.batched_rep_cells(db, 0.25, vp, reps=np.zeros(0, dtype=np.int64))
    assert empty[0].tolist() == [0] and empty[1].shape == (0, 2)


@pytest.mark.slow
def test_batched_equals_reference_whole_wheelchair_db(wheelchair_db):
    """The whole bundled database at its default resolution (~70 s of reference)."""
    db = wheelchair_db
    _assert_same(compute_rep_cells(db, 0.1, db.vehicle),
                 reference_rep_cells(db, 0.1, db.vehicle))
