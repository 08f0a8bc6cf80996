"""hawheel bench --perception: the episode's chair drives on perceived people."""

from __future__ import annotations

from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.runner import Job, run_job, summarise
from hawheel_core.bench.scenes import make_scene
from hawheel_core.cli import main


def test_episode_world_switches_perception_on():
    scene = make_scene("circle", 3)
    assert not episode_world(scene, "mpc").sim.perception
    assert episode_world(scene, "mpc", perception=True).sim.perception


def test_perception_job_records_tracking_quality():
    rec = run_job(Job("circle", 3, "mpc", time_limit=6.0, perception=True))
    assert rec["outcome"] in ("success", "timeout"), rec.get("message")
    assert rec["gt"] > 0 and rec["mota"] > 0.8 and rec["vel_rmse_mps"] < 0.3
    means, _ = summarise([rec])
    assert means["mpc"]["mota"] == rec["mota"]
    plain = run_job(Job("circle", 3, "straight", time_limit=1.0))
    assert "mota" not in plain and "mota" not in summarise([plain])[0]["straight"]


def test_cli_flag(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bench", "circle", "--perception", "--seeds", "1", "--first-seed", "3",
                 "--planners", "straight", "--time-limit", "1", "--out", str(out),
                 "--no-plots", "--quiet"]) == 0
    assert '"mota"' in (out / "episodes.jsonl").read_text()
