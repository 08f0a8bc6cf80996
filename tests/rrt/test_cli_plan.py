"""`hawheel plan` and api.plan with the synthetic database injected into the api's cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hawheel_core import api
from hawheel_core.cli import main
from hawheel_core.params import VehicleParams

SCENARIO = """
version: 1
name: cli plan test
seed: 3
map:
  bounds: [[0, 0], [8, 6]]
  resolution: 0.1
  walls:
    - [[0, 0], [8, 0], [8, 0.1], [0, 0.1]]
    - [[0, 5.9], [8, 5.9], [8, 6], [0, 6]]
    - [[0, 0], [0.1, 0], [0.1, 6], [0, 6]]
    - [[7.9, 0], [8, 0], [8, 6], [7.9, 6]]
    - [[3.9, 0], [4.1, 0], [4.1, 2.2], [3.9, 2.2]]
    - [[3.9, 3.8], [4.1, 3.8], [4.1, 6], [3.9, 6]]
crowds:
  - {polygon: [[1.5, 2.5], [3, 2.5], [3, 5.5], [1.5, 5.5]], probability: 0.6}
robot:
  pose: [1, 1, 0]
global_planner:
  planner: rrt
  database: synthetic-test
  iterations: 4000
  start_speed: 0.5
  goal_region: {center: [6.5, 4.5], size: [1, 1], speed: 0.5}
"""


@pytest.fixture()
def scenario(tmp_path, db, swept, monkeypatch):
    monkeypatch.setitem(api._DATABASES, "synthetic-test", db)
    monkeypatch.setitem(api._SWEPT, (id(db), 0.1, VehicleParams()), swept)
    p = tmp_path / "s.yaml"
    p.write_text(SCENARIO)
    return p


def test_cli_plan_writes_the_result(scenario, tmp_path) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", str(scenario), "--out", str(out), "-q"]) == 0
    r = json.loads(out.read_text())
    assert r["found"] and r["planner"] == "rrt" and r["iterations"] == 4000
    for key in ("cost", "crowd_cost", "duration_s", "path", "tree_nodes", "seconds",
                "iterations_per_s", "anytime"):
        assert key in r
    assert r["path"][0][:2] == [1.0, 1.0]
    assert r["anytime"][-1][2] == pytest.approx(r["cost"])
    assert main(["plan", str(scenario), "--planner", "lattice", "--out", str(out), "-q"]) == 0
    lat = json.loads(out.read_text())
    assert lat["found"] and lat["cost"] <= r["cost"] + 1e-6


def test_cli_plan_database_override(scenario, tmp_path, capsys) -> None:
    assert main(["plan", str(scenario), "--database", str(tmp_path / "missing.npz"),
                 "-q"]) == 1
    assert "missing.npz" in capsys.readouterr().err


def test_cli_plan_rejects_bad_options(scenario, capsys) -> None:
    assert main(["plan", str(scenario), "--iterations", "0"]) == 1
    assert "iterations" in capsys.readouterr().err


def test_api_plan_is_seeded_by_the_world(scenario) -> None:
    w = api.load_world(scenario)
    a, b = api.plan(w), api.plan(w)
    assert a.found and a.cost == b.cost
    np.testing.assert_array_equal(a.path, b.path)
    assert a.waypoints.shape[1] == 3
    np.testing.assert_allclose(a.waypoints[-1, :2], a.path[-1, :2])
