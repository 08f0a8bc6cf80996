"""The oracle in the benchmark: replayed through the closed loop, reported per suite, and
never beaten (no planner solves a seed the oracle calls infeasible)."""

from __future__ import annotations

import pytest

from hawheel_core.bench.episode import PLANNERS, run_episode
from hawheel_core.bench.runner import Job, make_jobs, run_job
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle.policy import run_oracle
from hawheel_core.oracle.report import oracle_markdown, oracle_summary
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
             "oracle_s": 1.0, "time_to_goal_s": 12.0, "oracle_optimal": True,
             "oracle_certified_lower_bound_s": 11.0},
            {"planner": "oracle", "seed": 2, "outcome": "infeasible",
             "oracle_status": "infeasible", "oracle_s": 3.0, **UNSOLVED},
            {"planner": "oracle", "seed": 3, "outcome": "unknown", "oracle_status": "unknown",
             "oracle_s": 2.0, "oracle_certified_lower_bound_s": 14.0, **UNSOLVED},
            {"planner": "mpc", "seed": 1, "outcome": "collision"},
            {"planner": "mpc", "seed": 2, "outcome": "success", "time_to_goal_s": 13.0},
            {"planner": "mpc", "seed": 3, "outcome": "success", "time_to_goal_s": 13.0},
            {"planner": "orca", "seed": 1, "outcome": "success", "time_to_goal_s": 13.5},
            {"planner": "orca", "seed": 2, "outcome": "timeout"},
            {"planner": "orca", "seed": 3, "outcome": "success", "time_to_goal_s": 15.0}]
    s = oracle_summary(recs)
    assert s["success"] == pytest.approx(1 / 3) and s["upper_bound"] == pytest.approx(2 / 3)
    assert s["infeasible"] == [2] and s["unknown"] == [3]
    assert s["arrival_over_certified_s_mean"] == pytest.approx(1.0)
    mpc, orca = s["planners"]["mpc"], s["planners"]["orca"]
    assert mpc["beaten"] == [2] and mpc["oracle_only"] == [1]
    assert mpc["beyond_solved"] == [3] and mpc["faster_than_bound"] == [3]  # 13 s < 14 s
    assert orca["relative"] == 2.0 and orca["beyond_solved"] == [3]
    assert orca["faster_than_bound"] == [] and orca["beaten"] == []
    assert orca["slower_than_oracle_s"] == pytest.approx(1.5)
    table = oracle_markdown(s, "hand")
    assert "Certificate violated" in table and "unknown (no witness, no proof): 3" in table


def test_oracle_is_refused_where_people_see_the_chair():
    with pytest.raises(ValueError, match="ignore the chair"):
        make_jobs("circle", [0], ["oracle"])
    assert make_jobs("circle", [0], ["oracle"], blind=True)


#: The default suite's planners (social force costs ~8 s CPU per corridor episode: slow).
QUICK = tuple(p for p in PLANNERS if p != "sf")


def _never_beaten(scenes, planners=PLANNERS, all_seeds: bool = False
                  ) -> tuple[int, list[tuple[int, str]]]:
    """(certified infeasible seeds, (seed, planner) pairs contradicting the certificate:
    a success on a certified infeasible seed, or an arrival before its certified lower
    bound). ``solve`` itself raises when its witness contradicts the certificate. The
    planners run on the certified seeds only, or on every seed with ``all_seeds``."""
    n_inf, beaten = 0, []
    for seed, scene in scenes:
        v = solve(scene)
        n_inf += v.status == "infeasible"
        if v.status != "infeasible" and not all_seeds:
            continue
        for planner in planners:
            ep = run_episode(scene, planner)
            if ep.outcome.value == "success" and (
                    v.status == "infeasible" or ep.end_t < v.certificate.lower_bound_s - 1e-9):
                beaten.append((seed, planner))
    return n_inf, beaten


def test_never_beaten_on_swept_corridors():
    n_inf, beaten = _never_beaten(((s, random_sweep(s)) for s in range(100, 102)), QUICK)
    assert n_inf >= 1 and beaten == []


def test_never_beaten_circle_blind_4_seeds():
    n_inf, beaten = _never_beaten(((s, make_scene("circle_blind", s)) for s in range(4)),
                                  ("orca", "straight"), all_seeds=True)
    assert beaten == []


@pytest.mark.slow
def test_never_beaten_circle_blind_200_seeds():
    n_inf, beaten = _never_beaten(((s, make_scene("circle_blind", s))
                                   for s in range(20, 220)), QUICK, all_seeds=True)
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
