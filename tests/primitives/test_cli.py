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


def test_convert_rewrites_a_format_1_file_in_the_current_format(tiny_db, tmp_path, capsys):
    import json as _json

    from hawheel_core.primitives.database import FORMAT_VERSION, checksum, write_npz

    meta, reps = read_file(tiny_db.path)
    # a format-1 file as older hawheels wrote it: float64 controls, no format_version
    m1 = {k: v for k, v in meta.items() if k != "format_version"}
    arrays = {"meta": np.frombuffer(_json.dumps(m1, sort_keys=True).encode(), np.uint8),
              "rep_key": reps.key, "rep_status": reps.status, "rep_duration": reps.duration,
              "rep_cost": reps.cost, "rep_a": reps.a, "rep_w": reps.w}
    arrays["checksum"] = np.frombuffer(checksum(arrays).encode(), np.uint8)
    old, new = tmp_path / "v1.npz", tmp_path / "v2.npz"
    write_npz(old, arrays)
    assert main(["primitives", "convert", str(old), str(new)]) == 0
    m2, r2 = read_file(new)
    assert m2["format_version"] == FORMAT_VERSION and m2["grid"] == meta["grid"]
    assert np.array_equal(r2.cost, reps.cost, equal_nan=True)
    assert np.abs(r2.a - reps.a).max() < 1e-7
    capsys.readouterr()
    assert main(["primitives", "verify", str(new)]) == 0
    assert main(["primitives", "convert", str(new), str(new)]) == 1
