"""examples/: each script runs as a user would run it (a fresh process, tiny sizes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "examples"


def _run(script: str, *args: str, cwd: Path, ok: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    res = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=300)
    assert (res.returncode == 0) == ok, res.stderr[-2000:]
    return res


def test_there_are_the_three_examples() -> None:
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == [
        "closed_loop_metrics.py", "plan_and_plot.py", "sweep_bench.py"]


def test_plan_and_plot_writes_the_figure(tmp_path) -> None:
    res = _run("plan_and_plot.py", "--iterations", "200", "--out", "p.png", cwd=tmp_path)
    out = json.loads(res.stdout.splitlines()[-1])
    assert out["iterations"] == 200 and out["tree_nodes"] > 10
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_closed_loop_metrics_reaches_the_thesis_goal(tmp_path) -> None:
    res = _run("closed_loop_metrics.py", str(REPO / "scenarios" / "thesis" / "6_1_3.yaml"),
               cwd=tmp_path)
    m = json.loads(res.stdout[:res.stdout.rindex("}") + 1])
    assert m["success"] is True and m["collisions"] == 0 and m["steps"] > 10
    assert "goal reached" in res.stdout


def test_sweep_bench_rows_and_a_value_out_of_bounds(tmp_path) -> None:
    res = _run("sweep_bench.py", "--seeds", "1", "--values", "0.5,0.9", "--time-limit", "3",
               cwd=tmp_path)
    rows = json.loads(res.stdout.splitlines()[-1])
    assert [r["v_max"] for r in rows] == [0.5, 0.9]
    for r in rows:
        assert r["episodes"] == 1 == r["success"] + r["collision"] + r["timeout"]
    bad = _run("sweep_bench.py", "--seeds", "1", "--values", "5", cwd=tmp_path, ok=False)
    assert "v_max" in bad.stderr and "Traceback" not in bad.stderr
