"""`hawheel primitives info / verify` on a tiny database."""

from __future__ import annotations

import json

import numpy as np

from hawheel_core.cli import main
from hawheel_core.primitives.database import read_file, save_database


def test_info_prints_metadata_and_counts(tiny_db, capsys):
    assert main(["primitives", "info", str(tiny_db.path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["grid"]["n_headings"] == 4
    assert out["status"] == tiny_db.status_counts()
    assert out["primitives"] == tiny_db.table.n


def test_verify_passes_good_and_fails_tampered(tiny_db, tmp_path, capsys):
    assert main(["primitives", "verify", str(tiny_db.path)]) == 0
    meta, reps = read_file(tiny_db.path)
    s = np.flatnonzero(reps.status == 0)[0]
    a = reps.a.copy()
    a[s, 0] += 0.05  # a consistent file (valid checksum) whose primitive misses its end
    bad = tmp_path / "tampered.npz"
    from hawheel_core.primitives.database import RepData, grid_from_dict

    save_database(bad, grid_from_dict(meta["grid"]),
                  RepData(reps.key, reps.status, reps.duration, reps.cost, a, reps.w))
    capsys.readouterr()
    assert main(["primitives", "verify", str(bad)]) == 1
    assert main(["primitives", "verify", str(tmp_path / "missing.npz")]) == 1


def test_build_rejects_bad_grid(tmp_path, capsys):
    assert main(["primitives", "build", "--profile", "wheelchair", "--extent", "0",
                 "--out", str(tmp_path / "x.npz"), "--no-progress"]) == 1
    assert "extent" in capsys.readouterr().err
