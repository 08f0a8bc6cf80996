"""The oracle in the benchmark: replayed through the closed loop, reported per suite, and
never beaten (no planner solves a seed the oracle calls infeasible)."""

from __future__ import annotations

import pytest

from hawheel_core.bench.episode import PLANNERS, run_episode
from hawheel_core.bench.runner import Job, make_jobs, run_job
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle.policy import run_oracle
from hawheel_core.oracle.report import oracle_summary
from hawheel_core.oracle.search import solve
from tests.oracle.handmade import random_sweep, sweep


def test_the_loop_replays_the_oracle_to_the_goal_in_its_time():
    rec = run_job(Job("circle_blind", 10003, "oracle"))
    assert rec["oracle_status"] == "solved" and rec["outcome"] == "success"
    assert rec["time_to_goal_s"] == pytest.approx(rec["oracle_arrival_s"], abs=1e-9)
    assert rec["min_dist_m"] > 0.0 and rec["speed_violation_frac"] == 0.0
    res = run_oracle(sweep(drop=1))  # walls and a gap between two people
    assert res.episode is not None and res.episode.outcome == "success"
    assert not res.episode.trace.contacts


def test_unsolved_seed_record_and_report():
    from hawheel_core.oracle.policy import UNSOLVED

    recs = [{"planner": "oracle", "seed": 1, "outcome": "success", "oracle_status": "solved",
             "oracle_s": 1.0, "time_to_goal_s": 12.0, "oracle_optimal": True},
            {"planner": "oracle", "seed": 2, "outcome": "infeasible",
             "oracle_status": "infeasible", "oracle_s": 3.0, **UNSOLVED},
            {"planner": "mpc", "seed": 1, "outcome": "collision"},
            {"planner": "mpc", "seed": 2, "outcome": "success", "time_to_goal_s": 13.0},
            {"planner": "orca", "seed": 1, "outcome": "success", "time_to_goal_s": 13.5},
            {"planner": "orca", "seed": 2, "outcome": "timeout"}]
    s = oracle_summary(recs)
    assert s["success"] == 0.5 and s["upper_bound"] == 0.5 and s["infeasible"] == [2]
    assert s["planners"]["mpc"]["beaten"] == [2] and s["planners"]["mpc"]["oracle_only"] == [1]
    assert s["planners"]["orca"]["relative"] == 1.0
    assert s["planners"]["orca"]["slower_than_oracle_s"] == pytest.approx(1.5)


def test_oracle_is_refused_where_people_see_the_chair():
    with pytest.raises(ValueError, match="ignore the chair"):
        make_jobs("circle", [0], ["oracle"])
    assert make_jobs("circle", [0], ["oracle"], blind=True)


#: The default suite's planners (social force costs ~8 s CPU per corridor episode: slow).
QUICK = tuple(p for p in PLANNERS if p != "sf")


def _never_beaten(scenes, planners=PLANNERS) -> tuple[int, list[tuple[int, str]]]:
    """(infeasible verdicts, (seed, planner) pairs that solved one of them)."""
    n_inf, beaten = 0, []
    for seed, scene in scenes:
        if solve(scene).status != "infeasible":
            continue
        n_inf += 1
        for planner in planners:
            if run_episode(scene, planner).outcome == "success":
                beaten.append((seed, planner))
    return n_inf, beaten


def test_never_beaten_on_swept_corridors():
    n_inf, beaten = _never_beaten(((s, random_sweep(s)) for s in range(100, 102)), QUICK)
    assert n_inf >= 1 and beaten == []


def test_never_beaten_circle_blind_20_seeds():
    n_inf, beaten = _never_beaten(((s, make_scene("circle_blind", s)) for s in range(20)), QUICK)
    assert beaten == []


@pytest.mark.slow
def test_never_beaten_circle_blind_200_seeds():
    n_inf, beaten = _never_beaten((s, make_scene("circle_blind", s))
                                  for s in range(20, 220))
    assert beaten == []


@pytest.mark.slow
def test_never_beaten_on_40_swept_corridors():
    n_inf, beaten = _never_beaten((s, random_sweep(s)) for s in range(200, 240))
    assert n_inf >= 5 and beaten == []


def test_cli_names_the_option_when_people_see_the_chair(tmp_path, capsys):
    from hawheel_core.cli import main

    out = tmp_path / "res"
    assert main(["bench", "circle", "--planners", "oracle", "--seeds", "1", "--quiet",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "--planners: oracle needs people who ignore the chair" in err
    assert "Traceback" not in err and not out.exists()
