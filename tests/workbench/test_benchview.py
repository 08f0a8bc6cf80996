"""Bench tab: a real ``hawheel bench`` folder, listed, filtered, sorted and played."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser

from hawheel_core.bench.runner import run_suite
from workbench import facade
from workbench.app import Workbench
from workbench.benchview import bench_folders
from workbench.workspace import Workspace

#: A time cap between the chairs' times to goal (straight 12.2 s, ORCA 13.4 s and
#: 13.8 s at the suite's 30 s cap): straight succeeds, ORCA times out.
TIME_LIMIT = 13.0


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``hawheel bench circle`` seeds 0-1, ORCA and straight chairs, 13 s cap."""
    out = tmp_path_factory.mktemp("ws") / "runs" / "circle"
    run_suite("circle", [0, 1], planners=("orca", "straight"), out=out, progress=False,
              plots=True, time_limit=TIME_LIMIT)
    return out


def test_episodes_listed_filtered_and_sorted_by_clearance(bench_dir: Path) -> None:
    recs = facade.load_episodes(bench_dir)
    assert len(recs) == 4
    assert {(r["planner"], r["seed"]) for r in recs} == {(p, s) for p in ("orca", "straight")
                                                         for s in (0, 1)}
    rows = facade.list_episodes(recs)
    d = [r["min_dist_m"] for r in rows]
    assert d == sorted(d)
    assert {r["outcome"] for r in recs} == {"success", "timeout"}
    for outcome in ("success", "timeout"):
        got = facade.list_episodes(recs, outcome)
        assert got and all(r["outcome"] == outcome for r in got)
        assert len(got) == sum(r["outcome"] == outcome for r in recs)
    assert facade.list_episodes(recs, "no such outcome") == []
    with pytest.raises(ValueError, match="unknown sort"):
        facade.list_episodes(recs, sort="colour")


def test_rebuilt_episode_is_the_runners_episode(bench_dir: Path) -> None:
    recs = facade.load_episodes(bench_dir)
    worst = facade.worst_episode(recs, "straight")
    assert worst is not None and worst["planner"] == "straight"
    world, trace, m = facade.episode_run(worst)
    # the runner's figures of this episode come back from the rebuilt trace
    for key in ("min_dist_m", "success", "timeout", "collision", "path_length_m"):
        if key in worst and worst[key] is not None:
            assert m[key] == pytest.approx(worst[key], rel=1e-9, abs=1e-12), key
    assert float(trace.t[-1]) <= TIME_LIMIT + 1e-9
    assert world.sim.chair == "straight"


def test_broken_episodes_file_names_the_line(tmp_path: Path) -> None:
    (tmp_path / "episodes.jsonl").write_text(json.dumps({"suite": "circle", "seed": 0,
                                                         "planner": "orca"}) + "\n{oops\n")
    with pytest.raises(ValueError, match="line 2"):
        facade.load_episodes(tmp_path)


def test_only_server_listed_folders_open(bench_dir: Path, tmp_path: Path) -> None:
    ws = Workspace(bench_dir.parent.parent)
    assert bench_folders(ws) == {"runs/circle": bench_dir.resolve()}
    other = tmp_path / "elsewhere"
    shutil.copytree(bench_dir, other)
    (ws.root / "link").symlink_to(other, target_is_directory=True)
    assert set(bench_folders(ws)) == {"runs/circle"}  # symlinks are not followed
    assert bench_folders(ws, (other,))["bench:elsewhere"] == other.resolve()


@pytest.fixture()
def app(bench_dir: Path, small_path: Path) -> Iterator[Workbench]:
    root = bench_dir.parent.parent
    shutil.copy(small_path, root / "small.yaml")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    wb = Workbench(server, facade.load(root / "small.yaml"), root / "small.yaml",
                   autorun=False, workspace=Workspace(root))
    wb.notes = []  # type: ignore[attr-defined]
    wb.bench.notify = lambda c, t, b: wb.notes.append((t, b))  # type: ignore[attr-defined]
    try:
        yield wb
    finally:
        wb.stop()
        server.stop()


def test_worst_episode_plays_where_its_trace_puts_the_chair(app: Workbench,
                                                            bench_dir: Path) -> None:
    panel = app.bench
    assert not panel.open("../elsewhere")
    assert panel.open("runs/circle")
    assert len(panel.rows) == 4 and panel.episode.value in panel.episode.options
    assert panel.play_worst("orca", wait=True), app.notes  # type: ignore[attr-defined]
    worst = facade.worst_episode(panel.records, "orca")
    assert worst is not None
    _, trace, _ = facade.episode_run(worst)
    assert app.store.snapshot.path is None
    assert app.store.snapshot.scenario.name.startswith("circle")
    pb = app.playback
    assert pb.trace is not None
    assert np.array_equal(pb.trace.pose, trace.pose)
    for k in (0, len(trace.t) // 2, len(trace.t) - 1):
        pb.seek(float(trace.t[k]))
        pos = pb.renderer.nodes["/chair"].position
        assert np.allclose(pos[:2], trace.pose[k, :2], atol=1e-6), k
    # the filter narrows the list the tab picks from
    outcome = worst["outcome"]
    panel.outcome.value = outcome
    panel.refresh()
    assert all(r["outcome"] == outcome for r in panel.rows)


def test_cli_refuses_a_bench_folder_without_episodes(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    from workbench.app import main

    assert main(["--no-run", "--port", "0", "--bench", str(tmp_path)]) == 2
    assert "no episodes.jsonl" in capsys.readouterr().err


def test_a_named_mpc_variant_is_rebuilt_with_its_parameters(tmp_path: Path) -> None:
    from hawheel_core.bench.variants import parse_variant

    out = tmp_path / "runs" / "circle"
    run_suite("circle", [20000], planners=(), out=out, progress=False, plots=False,
              variants=[parse_variant("slow:v_max=0.5")])
    (rec,) = facade.load_episodes(out)
    assert rec["planner"] == "slow" and rec["variant"] == {"base": "mpc",
                                                           "mpc": {"v_max": 0.5}}
    world, _, m = facade.episode_run(rec)
    assert world.mpc.v_max == 0.5 and world.sim.chair == "mpc"
    assert m["time_to_goal_s"] == rec["time_to_goal_s"]  # the run's episode again
    rec["variant"] = {"base": "mpc", "mpc": {"v_max": -1}}
    with pytest.raises(ValueError, match="v_max"):
        facade.episode_run(rec)
