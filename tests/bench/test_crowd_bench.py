"""``benchmarks/crowd_bench.py``: issue 15's targets checked on hand-made summaries, and a
saved run re-checked gives the run's own verdicts."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _mod():
    if "crowd_bench" in sys.modules:
        return sys.modules["crowd_bench"]
    spec = importlib.util.spec_from_file_location("crowd_bench",
                                                  ROOT / "benchmarks" / "crowd_bench.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["crowd_bench"] = mod  # its dataclass looks its module up there
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _target(m, suite, metric):
    return next(t for t in m.TARGETS if t.suite == suite and t.metric == metric)


def test_every_suite_of_the_issue_has_its_targets_and_a_jerk_ratio():
    m = _mod()
    assert set(m.SEEDS) == {"circle_blind", "circle", "square", "corridor", "doorway", "ethucy"}
    for suite in m.SEEDS:
        assert any(t.ratio and t.metric == "jerk_rms" for t in m.TARGETS if t.suite == suite)
    assert _target(m, "circle", "time_to_goal_s").bound == 14.0
    assert _target(m, "ethucy", "success").bound == 0.60


def test_a_share_on_its_bound_passes_and_one_episode_more_fails():
    m = _mod()
    t = _target(m, "circle_blind", "success")
    # 450 of 500 arrivals: a mean of 0/1 episodes, exactly on the bound but for float dust
    on = float(np.mean([1.0] * 450 + [0.0] * 50))
    assert m.check(t, {"mpc": {"success": on}})["ok"] is True
    below = float(np.mean([1.0] * 449 + [0.0] * 51))
    assert m.check(t, {"mpc": {"success": below}})["ok"] is False
    c = _target(m, "square", "collision")
    assert m.check(c, {"mpc": {"collision": 0.0}})["ok"] is True
    assert m.check(c, {"mpc": {"collision": 1 / 50}})["ok"] is False


def test_the_jerk_ratio_is_to_orca_of_the_same_run_and_not_passed_without_it():
    m = _mod()
    t = _target(m, "ethucy", "jerk_rms")
    row = m.check(t, {"mpc": {"jerk_rms": 1.2}, "orca": {"jerk_rms": 0.8}})
    assert row["value"] == 1.2 / 0.8 and row["ok"] is True
    assert m.check(t, {"mpc": {"jerk_rms": 1.21}, "orca": {"jerk_rms": 0.8}})["ok"] is False
    assert m.check(t, {"mpc": {"jerk_rms": 1.2}})["ok"] is None  # no ORCA chair: not checked
    assert m.check(t, {"mpc": {"jerk_rms": math.nan}, "orca": {"jerk_rms": 0.8}})["ok"] is None
    assert m.check(_target(m, "circle", "time_to_goal_s"), {"orca": {}})["ok"] is None


def test_a_variant_is_checked_on_its_own_row_and_its_jerk_against_orca():
    m = _mod()
    t = _target(m, "ethucy", "jerk_rms")
    summary = {"mpc": {"jerk_rms": 1.3}, "orca": {"jerk_rms": 0.8}, "calm": {"jerk_rms": 1.1}}
    assert m.check(t, summary)["ok"] is False  # the MPC: 1.625x
    row = m.check(t, summary, "calm")
    assert row["value"] == 1.1 / 0.8 and row["ok"] is True
    assert m.check(t, summary, "absent")["ok"] is None


def test_failures_are_the_mpcs_non_arrivals_with_their_contact():
    m = _mod()
    recs = [
        {"planner": "mpc", "seed": 1, "outcome": "success", "label": "a"},
        {"planner": "mpc", "seed": 2, "outcome": "collision", "label": "eth along+",
         "contacts": [{"t": 4.2, "label": "struck", "with": "eth:246"},
                      {"t": 4.4, "label": "at_fault", "with": "eth:247"}]},
        {"planner": "mpc", "seed": 3, "outcome": "timeout", "label": "b", "contacts": []},
        {"planner": "orca", "seed": 2, "outcome": "collision", "label": "eth along+",
         "contacts": [{"t": 1.0, "label": "at_fault", "with": "eth:1"}]},
    ]
    assert m.failures(recs) == [
        {"seed": 2, "outcome": "collision", "scene": "eth along+", "fault": "struck",
         "other": "eth:246", "t": 4.2},
        {"seed": 3, "outcome": "timeout", "scene": "b"}]


def test_a_saved_run_rechecked_gives_the_runs_verdicts(tmp_path, capsys):
    m = _mod()
    out = tmp_path / "run"
    args = ["--first-seed", "20000", "--scale", "0.02", "--suites", "circle",
            "--planners", "mpc,orca", "--quiet"]
    assert m.main([*args, "--out", str(out)]) == 0
    ran = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (out / "circle" / "episodes.jsonl").is_file() and (out / "targets.png").is_file()
    assert ran["suites"]["circle"]["seeds"] == [20000, 20001, 2]
    assert len(ran["targets"]) == sum(t.suite == "circle" for t in m.TARGETS)
    assert m.main(["--from", str(out), "--suites", "circle,ethucy"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again["targets"] == ran["targets"]  # ethucy was not saved: no targets for it
    assert again["planners"] == ["mpc", "orca"]
    assert again["mpc_failures"] == ran["mpc_failures"]
