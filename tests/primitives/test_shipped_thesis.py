"""The shipped thesis database (issue 20) against its full-precision build.

``data/thesis_expected.json`` was computed from the full-precision (float64, format 1)
build ``hawheel primitives build --profile thesis`` that the shipped file was converted
from (``hawheel primitives convert``): its content checksum, status counts, a digest of
the keys, statuses, durations and costs (which the conversion keeps bit for bit), and
the 6.2a exact lattice optimum planned on it, with the scenario file's digest (its
input). The shipped file must reproduce them.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.database import (
    ASSETS,
    BUILDER_VERSION,
    FORMAT_VERSION,
    grid_to_dict,
    read_file,
    resolve,
)
from hawheel_core.primitives.verify import check_reps

ROOT = Path(__file__).resolve().parents[2]
EXPECTED = json.loads((Path(__file__).parent / "data" / "thesis_expected.json").read_text())


def _digest(reps) -> str:
    h = hashlib.sha256()
    for a in (reps.key, reps.status, reps.duration, reps.cost):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_shipped_thesis_database_loads_verifies_and_matches_the_full_build() -> None:
    path = resolve("thesis")
    assert path == ASSETS / "thesis.npz"
    assert path.stat().st_size <= 25 * 10**6
    meta, reps = read_file(path)   # checksum, versions, 256 primitives re-integrated
    assert meta["format_version"] == FORMAT_VERSION
    assert meta["builder_version"] == BUILDER_VERSION
    assert meta["grid"] == grid_to_dict(pg.thesis_grid())
    counts = np.bincount(reps.status, minlength=3).tolist()
    assert counts == EXPECTED["status_counts"]
    assert _digest(reps) == EXPECTED["key_status_duration_cost_sha256"]
    # more of the float32 controls, re-integrated by RK4 to their lattice end states
    solved = np.flatnonzero(reps.status == 0)
    pick = np.random.default_rng(20).choice(solved, size=min(3000, solved.size),
                                            replace=False)
    g = pg.thesis_grid()
    assert check_reps(g, reps.key[pick], reps.duration[pick], reps.a[pick],
                      reps.w[pick]).all()


@pytest.mark.slow
def test_shipped_thesis_database_gives_the_full_builds_6_2a_exact_optimum() -> None:
    import dataclasses

    from hawheel_core import api
    from hawheel_core.scenario import load_world

    exp = EXPECTED["exact_6_2a"]
    scen = ROOT / exp["scenario"]
    assert hashlib.sha256(scen.read_bytes()).hexdigest() == exp["scenario_sha256"], \
        "the 6.2a scenario changed: recompute the expected optimum on the full build"
    w = load_world(scen)
    w = dataclasses.replace(w, global_planner=dataclasses.replace(
        w.global_planner, database="thesis", planner="lattice"))
    p = api.plan(w)
    assert p.found
    assert p.cost == pytest.approx(exp["cost"], rel=1e-6)
    assert p.crowd_cost == pytest.approx(exp["crowd_cost"], rel=1e-6, abs=1e-9)
    assert p.path.shape[0] == exp["states"]
