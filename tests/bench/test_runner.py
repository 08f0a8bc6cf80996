"""Runner: a short smoke run of every suite, outputs, determinism, the CLI."""

from __future__ import annotations

import json
import math

import pytest

from hawheel_core.bench.runner import Job, _json_safe, make_jobs, run_job, run_suite
from hawheel_core.bench.scenes import SUITES
from hawheel_core.cli import main


@pytest.mark.parametrize("suite", list(SUITES))
def test_ten_episode_smoke_run_of_each_suite(suite: str, tmp_path) -> None:
    planners = ["straight", "orca"] if suite != "corridor" else ["straight", "sf"]
    res = run_suite(suite, 5, planners, out=tmp_path, progress=False, plots=False,
                    time_limit=3.0)
    recs = res["records"]
    assert len(recs) == 10
    assert all(r["outcome"] in ("success", "collision", "timeout") for r in recs), recs
    for p in planners:
        s = res["summary"][p]
        assert s["success"] + s["collision"] + s["timeout"] == pytest.approx(1.0)
        for key in ("success", "collision", "timeout", "time_to_goal_s", "intimate_space_frac"):
            assert key in s
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 10 and json.loads(lines[0])["suite"] == suite
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert set(on_disk) == set(planners)
    assert "| success (%) |" in (tmp_path / "table.md").read_text()


def test_mpc_smoke_run_with_plots(tmp_path) -> None:
    res = run_suite("circle", 2, ["mpc", "straight"], out=tmp_path, progress=False,
                    time_limit=2.0)
    assert [r["outcome"] for r in res["records"]].count("error") == 0, res["records"]
    assert math.isfinite(res["summary"]["mpc"]["solve_ms_p99"])
    for name in ("metrics.png", "worst_mpc.png", "worst_straight.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    again = run_suite("circle", 2, ["mpc"], progress=False, plots=False, time_limit=2.0)
    mpc = [r for r in res["records"] if r["planner"] == "mpc"]
    assert [r["_traj"]["pose"] for r in again["records"]] == [r["_traj"]["pose"] for r in mpc]


def test_results_do_not_depend_on_workers(tmp_path) -> None:
    a = run_suite("circle_blind", 3, ["orca"], workers=1, progress=False, time_limit=4.0)
    b = run_suite("circle_blind", 3, ["orca"], workers=2, progress=False, time_limit=4.0)
    assert len(a["records"]) == 3
    # NaN-safe comparison of everything written per episode
    assert [json.dumps(_json_safe(r)) for r in a["records"]] == [
        json.dumps(_json_safe(r)) for r in b["records"]]


@pytest.mark.slow
def test_dask_scheduler(tmp_path) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster:
        res = run_suite("circle", 2, ["straight"], scheduler=cluster.scheduler_address,
                        progress=False, time_limit=2.0)
    assert len(res["records"]) == 2


def test_bad_jobs_are_rejected() -> None:
    with pytest.raises(ValueError, match="unknown suite"):
        make_jobs("nope", [0], ["orca"])
    with pytest.raises(ValueError, match="planner"):
        make_jobs("circle", [0], ["orca", "fly"])


def test_cli(tmp_path, capsys) -> None:
    rc = main(["bench", "circle_blind", "--seeds", "2", "--planners", "straight", "--out",
               str(tmp_path), "--quiet", "--no-plots", "--time-limit", "3"])
    assert rc == 0
    assert "| success (%) |" in capsys.readouterr().out
    assert (tmp_path / "summary.json").exists()
    assert main(["bench", "nope", "--planners", "x"]) == 1
    err = capsys.readouterr().err
    assert "suite: unknown 'nope'" in err and "--planners: unknown x" in err


def test_blind_override_and_errors_become_records() -> None:
    assert run_job(Job("circle", 0, "straight", time_limit=1.0))["see_robot"] is True
    rec = run_job(Job("circle", 0, "straight", time_limit=1.0, blind=True))
    assert rec["see_robot"] is False and rec["outcome"] in ("success", "timeout", "collision")
    bad = run_job(Job("circle", 0, "teleport"))
    assert bad["outcome"] == "error" and "unknown planner" in bad["message"]
