"""`hawheel run`: JSON on stdout or atomically to --out, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

from hawheel_core.cli import main

REPO = Path(__file__).resolve().parent.parent
SCEN = REPO / "scenarios" / "thesis" / "6_1_3.yaml"

KEYS = ("success", "collisions", "min_pedestrian_distance_m", "intimate_space_time_s",
        "time_to_goal_s", "path_length_m", "max_speed_mps", "max_accel_mps2", "rms_jerk",
        "infeasible_steps", "violation_steps", "mpc_step_ms_median", "mpc_step_ms_p99")


def test_run_to_file_and_stdout(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["run", str(SCEN), "--seed", "4", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    for k in KEYS:
        assert k in data, k
    assert data["seed"] == 4 and data["scenario_file"] == str(SCEN)
    assert not list(tmp_path.glob(".r.json.*"))  # no temporary file left
    err = capsys.readouterr().err
    assert "100%" in err
    assert main(["run", str(SCEN), "-q"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["steps"] > 0 and cap.err == ""


def test_bad_input_exit_codes(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.yaml")]) == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nname: x\nbogus: 3\n")
    assert main(["run", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "bogus" in err and "Traceback" not in err
    if SCEN.is_file():
        assert main(["run", str(SCEN), "--out", str(tmp_path / "no" / "x.json")]) == 1
        assert main(["run", str(SCEN), "--seed", "-1"]) == 1
        assert "--seed" in capsys.readouterr().err


def test_global_planner_branch(tmp_path, monkeypatch, capsys):
    """With a global_planner section the CLI plans first (``api.plan``): no path is a
    failed outcome with exit 0; a found plan's waypoints drive the closed loop."""
    import dataclasses

    import numpy as np

    from hawheel_core import api
    from hawheel_core.params import GlobalPlannerParams, GoalRegion
    from hawheel_core.scenario import load_world
    from hawheel_core.trace import Plan

    base = load_world(SCEN)
    world = dataclasses.replace(base, global_planner=GlobalPlannerParams(
        goal_region=GoalRegion(center=(6.0, 6.0))))
    monkeypatch.setattr("hawheel_core.scenario.load_world", lambda path: world)

    def plan_none(w, rng=None, progress=None, **kw):
        return Plan(found=False, path=np.zeros((0, 4)), samples=np.zeros((0, 5)),
                    waypoints=np.zeros((0, 3)), cost=float("inf"), crowd_cost=0.0,
                    duration_s=0.0, iterations=7)

    monkeypatch.setattr(api, "plan", plan_none)
    assert main(["run", str(SCEN), "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plan_found"] is False and out["success"] is False and out["plan_cost"] is None

    def plan_some(w, rng=None, progress=None, **kw):
        return Plan(found=True, path=np.zeros((0, 4)), samples=np.zeros((0, 5)),
                    waypoints=np.array([[3.0, 2.0, np.nan], [4.0, 2.0, np.nan]]), cost=5.0,
                    crowd_cost=0.0, duration_s=6.0, iterations=7)

    monkeypatch.setattr(api, "plan", plan_some)
    assert main(["run", str(SCEN), "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plan_found"] is True and out["plan_cost"] == 5.0
    assert ["waypoint 0 reached" in e[1] for e in out["events"]].count(True) == 1
