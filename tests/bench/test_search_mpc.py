"""The opt-in bench planner ``search_mpc`` (``oracle/receding.py``'s search-or-MPC
chair): run by ``hawheel bench`` through the runner, metrics and tables as every planner,
its episode the one ``benchmarks/receding_search.py --mpc-fallback`` runs."""

from __future__ import annotations

import importlib.util
import inspect
import json
import math
from pathlib import Path

import pytest

from hawheel_core.bench.runner import Job, run_job, run_suite
from hawheel_core.bench.variants import parse_variant
from hawheel_core.cli import main as cli_main
from hawheel_core.oracle.receding import SEARCH_MPC
from tests.mpc.earlier import EARLIER_GAP

ROOT = Path(__file__).resolve().parents[2]
#: ethucy seed where the search-or-MPC chair arrives in 10.2 s and the MPC does not
#: (a time-out at 25 s; tuning seed), both recorded at the growth and ramp of
#: ``tests/mpc/earlier.py`` (the MPC at today's defaults arrives there too).
SEED = 24
#: The MPC at those settings, as a bench variant.
EARLIER_TEXT = "earlier:" + ",".join(f"{k}={v}" for k, v in EARLIER_GAP.items())
EARLIER = parse_variant(EARLIER_TEXT)


def _receding_search():
    path = ROOT / "benchmarks" / "receding_search.py"
    spec = importlib.util.spec_from_file_location("receding_search", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_search_mpc_episode_equals_receding_search_script():
    """Same seed, same chair: the bench record's outcome and end time are the script's
    (``--mpc-fallback`` with the bench's spec); it is not the MPC's (which does not
    arrive here), and its step time (search and MPC) is reported."""
    rec = run_job(Job("ethucy", SEED, "search_mpc"))
    ref = _receding_search().run_one("ethucy", SEED, SEARCH_MPC, mpc_fallback=True)
    assert rec["outcome"] == ref["outcome"] == "success"
    assert rec["episode_s"] == pytest.approx(ref["end_t"], abs=0.01)
    assert ref["mpc_steps"] > 0 and ref["searches"] > ref["mpc_steps"]
    alone = run_job(Job("ethucy", SEED, EARLIER.name, variant=EARLIER))
    assert alone["outcome"] != "success" and alone["episode_s"] > rec["episode_s"] + 5.0
    assert math.isfinite(rec["solve_ms_p99"]) and rec["solve_ms_p99"] > 0


def test_search_mpc_through_run_suite_and_cli(tmp_path):
    """``hawheel bench ethucy --planners mpc,search_mpc``: both columns in the table,
    the step-time row filled for both (the MPC does not arrive here); not among the
    default planners."""
    rc = cli_main(["bench", "ethucy", "--seeds", "1", "--first-seed", str(SEED),
                   "--planners", "mpc,search_mpc", "--workers", "1", "--out",
                   str(tmp_path), "--no-plots", "--mpc", EARLIER_TEXT])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["search_mpc"]["success"] == 1.0 and summary["earlier"]["success"] == 0.0
    table = (tmp_path / "table.md").read_text()
    assert "| metric | mpc | search_mpc | earlier |" in table
    step = next(line for line in table.splitlines() if "p99 step" in line)
    assert "–" not in step
    assert "search_mpc" not in inspect.signature(run_suite).parameters["planners"].default


def test_search_mpc_strict_is_a_bench_planner_with_the_strict_spec():
    """circle_blind seed 20003 (tuning seed): ``search_mpc`` is struck where it runs the
    search's motions clear of the bare prediction only; ``search_mpc_strict`` (those steps
    the MPC's) arrives without contact, as ``receding_search.py --strict --no-relax``."""
    from dataclasses import replace

    loose = run_job(Job("circle_blind", 20003, "search_mpc", variant=replace(
        EARLIER, name="search_mpc", base="search_mpc")))
    strict = run_job(Job("circle_blind", 20003, "search_mpc_strict", variant=replace(
        EARLIER, name="search_mpc_strict", base="search_mpc_strict")))
    assert loose["outcome"] == "collision" and strict["outcome"] == "success"
    spec = replace(SEARCH_MPC, strict=True, relax=False)
    ref = _receding_search().run_one("circle_blind", 20003, spec, mpc_fallback=True)
    assert ref["outcome"] == "success"
    assert strict["episode_s"] == pytest.approx(ref["end_t"], abs=0.01)


def test_bench_names_every_search_planner_of_receding() -> None:
    from hawheel_core.bench.metrics import SEARCH_MPC_PLANNERS
    from hawheel_core.oracle.guided import GUIDED_PLANNERS
    from hawheel_core.oracle.receding import SEARCH_PLANNERS

    assert set(SEARCH_MPC_PLANNERS) == set(SEARCH_PLANNERS) | set(GUIDED_PLANNERS)


def test_search_mpc_smooth_is_the_strict_search_on_the_smooth_lattice():
    """ethucy seed 1 (hotel along+, a tuning seed): both strict searches arrive; on the
    smooth lattice the chair's RMS jerk is under 0.6 of the plain lattice's (its turn
    rate and acceleration change one quantum a step)."""
    from dataclasses import replace

    from hawheel_core.oracle.receding import SEARCH_PLANNERS

    assert SEARCH_PLANNERS["search_mpc_smooth"] == replace(
        SEARCH_PLANNERS["search_mpc_strict"], smooth=True)
    plain = run_job(Job("ethucy", 1, "search_mpc_strict"))
    smooth = run_job(Job("ethucy", 1, "search_mpc_smooth"))
    assert plain["outcome"] == smooth["outcome"] == "success"
    assert smooth["jerk_rms"] < 0.6 * plain["jerk_rms"]
