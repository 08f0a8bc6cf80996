"""Database: symmetry, re-integration of every primitive, file format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.build import limits
from hawheel_core.primitives.database import open_database, read_file
from hawheel_core.primitives.tpbvp import solve_pair
from hawheel_core.primitives.verify import check_primitive


def test_symmetry_maps_every_pair_exactly(tiny_db):
    g = tiny_db.grid
    keys = pg.all_keys(g)
    rep, sym = pg.representatives(g, keys)
    hs, vs, dx, dy, he, ve = pg.decode(g, rep)
    h1, x1, y1, e1 = pg.apply_sym(g, sym, hs, dx, dy, he)
    assert np.array_equal(pg.encode(g, h1, vs, x1, y1, e1, ve), keys)
    # every solved representative's images are all in the table
    assert tiny_db.table.n == int(np.sum(np.isin(rep, tiny_db.reps.key[tiny_db.reps.status == 0])))


def test_every_table_primitive_reintegrates_to_its_lattice_end(tiny_db):
    from hawheel_core.primitives.verify import check_batch

    g, t = tiny_db.grid, tiny_db.table
    assert t.n > 0
    # the transformed controls (mirror flips w), re-integrated by RK4 from the
    # transformed start state, reach the transformed end state; bounds hold
    a = tiny_db.reps.a[t.rep]
    w = tiny_db.reps.w[t.rep] * np.where(t.sym >= 4, -1.0, 1.0)[:, None]
    th0, v0 = g.headings[t.start_heading], g.speeds[t.start_speed]
    target = np.stack((t.dx * g.cell, t.dy * g.cell, g.headings[t.end_heading],
                       g.speeds[t.end_speed]), axis=1)
    assert check_batch(th0, v0, target, t.duration, a, w, g.a_max, g.w_max, g.v_max,
                       g.t_max).all()
    for i in range(0, t.n, 7):
        assert check_primitive(float(th0[i]), float(v0[i]), tuple(target[i]),
                               float(t.duration[i]), a[i], w[i], g.a_max, g.w_max, g.v_max,
                               g.t_max) == []
    for i in range(t.n):
        st = tiny_db.states(i)
        # the sampled (transformed) states start and end on the lattice
        assert np.allclose(st[0, 1:3], 0.0) and abs(st[0, 4] - v0[i]) < 1e-12
        assert np.hypot(st[-1, 1] - target[i, 0], st[-1, 2] - target[i, 1]) < 1e-3
        dth = (st[-1, 3] - target[i, 2] + np.pi) % (2 * np.pi) - np.pi
        assert abs(dth) < 1e-3 and abs(st[-1, 4] - target[i, 3]) < 1e-3
        assert abs(st[-1, 0] - t.duration[i]) < 1e-12
        assert st[:, 4].min() >= -1e-9 and st[:, 4].max() <= g.v_max + 1e-9


def test_transformed_primitive_equals_direct_solve(tiny_db, rng):
    g, t = tiny_db.grid, tiny_db.table
    lim = limits(g)
    cand = np.flatnonzero(t.sym != 0)
    for i in rng.choice(cand, size=min(8, cand.size), replace=False):
        st, p = solve_pair(float(g.headings[t.start_heading[i]]),
                           float(g.speeds[t.start_speed[i]]), t.dx[i] * g.cell,
                           t.dy[i] * g.cell, float(g.headings[t.end_heading[i]]),
                           float(g.speeds[t.end_speed[i]]), lim, n_seg=tiny_db.n_seg)
        assert st == "solved"
        assert abs(p.cost - t.cost[i]) <= 2e-3 * t.cost[i]


def test_file_roundtrip_and_status(tiny_db):
    meta, reps = read_file(tiny_db.path)
    assert meta["builder_version"] >= 1 and meta["grid"]["n_headings"] == 4
    counts = tiny_db.status_counts()
    assert sum(counts.values()) == len(reps.key)
    assert counts["failed"] == 0


def test_corrupted_file_is_refused(tiny_db, tmp_path):
    data = bytearray(tiny_db.path.read_bytes())
    # flip bytes in the middle (inside some member's data)
    for k in range(len(data) // 2, len(data) // 2 + 8):
        data[k] ^= 0xFF
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="bad.npz"):
        open_database(bad)
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(bytes(data[: len(data) // 3]))
    with pytest.raises(ValueError, match="trunc.npz"):
        open_database(trunc)


def test_edited_array_fails_checksum(tiny_db, tmp_path):
    from hawheel_core.primitives.database import write_npz

    with np.load(tiny_db.path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["rep_cost"] = arrays["rep_cost"] * 0.5
    p = tmp_path / "edited.npz"
    write_npz(p, arrays)
    with pytest.raises(ValueError, match="checksum"):
        open_database(p)


def test_shipped_wheelchair_database_loads_and_verifies(rng):
    from hawheel_core.primitives.database import resolve
    from hawheel_core.primitives.verify import check_batch

    assert resolve("wheelchair").is_file()  # shipped in assets/primitives/
    db = open_database("wheelchair")
    g = db.grid
    assert g.profile == "wheelchair" and len(g.headings) == 16
    assert db.table.n > 0
    r = rng.choice(np.flatnonzero(db.reps.status == 0), size=200, replace=False)
    hs, vs, dx, dy, he, ve = pg.decode(g, db.reps.key[r])
    target = np.stack((dx * g.cell, dy * g.cell, g.headings[he], g.speeds[ve]), axis=1)
    assert check_batch(g.headings[hs], g.speeds[vs], target, db.reps.duration[r],
                       db.reps.a[r], db.reps.w[r], g.a_max, g.w_max, g.v_max, g.t_max).all()
    # start-state slices of the table really start there
    sl = db.by_start(3, 1)
    assert np.all(db.table.start_heading[sl] == 3) and np.all(db.table.start_speed[sl] == 1)
    assert sl.stop - sl.start == 80 * 16 * 3


def _rewritten(tiny_db, tmp_path, name: str, **changes) -> Path:
    """The tiny database written again by ``save_database`` with RepData fields changed."""
    from dataclasses import replace

    from hawheel_core.primitives.database import save_database

    meta, reps = read_file(tiny_db.path)
    out = tmp_path / name
    save_database(out, tiny_db.grid, replace(reps, **changes), n_seg=tiny_db.n_seg)
    return out


def test_format_2_stores_float32_except_where_verification_needs_float64(tiny_db, tmp_path):
    from hawheel_core.primitives.database import FORMAT_VERSION
    from hawheel_core.primitives.verify import check_reps

    meta, reps = read_file(tiny_db.path)
    s = np.flatnonzero(reps.status == 0)
    # a primitive braking to rest exactly: float32 rounding of its accelerations leaves a
    # speed of ~-1e-8 m/s at some node (outside the 1e-9 bound) unless kept float64
    out = _rewritten(tiny_db, tmp_path, "f2.npz")
    with np.load(out) as z:
        assert z["rep_a"].dtype == np.float32 and z["rep_w"].dtype == np.float32
        ex, a_ex = z["rep_exact"], z["rep_a_exact"]
        a32 = z["rep_a"]
    m2, r2 = read_file(out)
    assert m2["format_version"] == FORMAT_VERSION and m2["builder_version"] >= 1
    assert np.array_equal(r2.a[ex], a_ex) and np.array_equal(r2.a[ex], reps.a[ex])
    rest = np.setdiff1d(s, ex)
    assert np.array_equal(r2.a[rest], a32[rest].astype(np.float64))
    assert np.abs(r2.a - reps.a).max() <= 1e-7 * max(1.0, np.abs(reps.a).max())
    # every solved row passes as read; every float32 one would have failed rounded
    assert check_reps(tiny_db.grid, r2.key[s], r2.duration[s], r2.a[s], r2.w[s]).all()
    rounded = reps.a[ex].astype(np.float32), reps.w[ex].astype(np.float32)
    assert not check_reps(tiny_db.grid, reps.key[ex], reps.duration[ex], *rounded).any()
    # durations and costs are kept exactly
    assert np.array_equal(r2.duration, reps.duration, equal_nan=True)
    assert np.array_equal(r2.cost, reps.cost, equal_nan=True)


def test_load_reintegrates_a_sample_and_refuses_a_wrong_primitive(tiny_db, tmp_path):
    meta, reps = read_file(tiny_db.path)
    a = reps.a.copy()
    a[np.flatnonzero(reps.status == 0)[0], 0] += 0.05   # consistent checksum, wrong end
    bad = _rewritten(tiny_db, tmp_path, "wrong.npz", a=a)
    with pytest.raises(ValueError, match="wrong.npz.*re-integration"):
        open_database(bad)


def test_unknown_format_version_is_refused(tiny_db, tmp_path):
    import json

    from hawheel_core.primitives.database import checksum, write_npz

    with np.load(tiny_db.path) as z:
        arrays = {k: z[k] for k in z.files if k != "checksum"}
    meta = json.loads(arrays["meta"].tobytes().decode())
    meta["format_version"] = 99
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    arrays["checksum"] = np.frombuffer(checksum(arrays).encode(), np.uint8)
    p = tmp_path / "future.npz"
    write_npz(p, arrays)
    with pytest.raises(ValueError, match="future.npz: format version 99"):
        open_database(p)


def _interrupt_after_open_to_write(monkeypatch):
    """Ctrl-C between ZipFile.open marking the member open and handing the handle back
    (the race CI hit: the archive can no longer be closed). The handle stays alive until
    the test drops it (as the interrupted frame keeps it until the program unwinds)."""
    import zipfile

    real = zipfile.ZipFile._open_to_write

    def opened_then_interrupted(self, *args, **kwargs):
        kept.append(real(self, *args, **kwargs))
        raise KeyboardInterrupt

    kept: list = []
    monkeypatch.setattr(zipfile.ZipFile, "_open_to_write", opened_then_interrupted)
    return kept


def _interrupt_in_second_array(monkeypatch):
    """Ctrl-C while the second member's bytes stream out."""
    calls = []
    real = np.lib.format.write_array

    def write_then_interrupt(f, a, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            f.write(b"x" * 100)
            raise KeyboardInterrupt
        real(f, a, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", write_then_interrupt)
    return []


@pytest.mark.parametrize("interrupt", [_interrupt_after_open_to_write,
                                       _interrupt_in_second_array])
def test_interrupt_mid_write_propagates_and_leaves_the_target_untouched(
        interrupt, tmp_path, monkeypatch):
    import gc
    import sys

    from hawheel_core.primitives.database import write_npz

    p = tmp_path / "db.npz"
    p.write_bytes(b"the old database")
    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    kept = interrupt(monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        write_npz(p, {"a": np.arange(1000.0), "b": np.ones((50, 3)), "c": np.zeros(7)})
    kept.clear()
    gc.collect()
    assert p.read_bytes() == b"the old database"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["db.npz"]
    assert unraisable == []
    monkeypatch.undo()
    write_npz(p, {"a": np.arange(3.0)})
    with np.load(p) as z:
        np.testing.assert_array_equal(z["a"], np.arange(3.0))
