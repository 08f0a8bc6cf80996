"""Issue 21 finding 4 (replay side): files a scenario points to are regular files of bounded
size, and an error names the field and the file but never shows the file's content."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import datasets
from hawheel_core.fileio import FileError
from hawheel_core.scenario import ScenarioError, load_world

SCENARIO = """version: 1
map:
  bounds: [[-50, -50], [50, 50]]
robot: {{pose: [1, 1, 0]}}
pedestrians:
  - {{id: r, behaviour: replay, replay: {{file: {file}, ped_id: 1}}}}
"""
SECRET = "root:$6$hunter2:0:0:secret-token-42"


def _problems(tmp_path: Path, file: str) -> list[str]:
    sc = tmp_path / "s.yaml"
    sc.write_text(SCENARIO.format(file=file))
    with pytest.raises(ScenarioError) as info:
        load_world(sc)
    return [str(p) for p in info.value.problems]


def test_replay_of_a_text_file_never_echoes_it(tmp_path: Path) -> None:
    (tmp_path / "passwd").write_text(f"header\n{SECRET}\n{SECRET}\n")
    probs = _problems(tmp_path, "./passwd")
    assert len(probs) == 1
    assert probs[0].startswith(f"{tmp_path / 's.yaml'}:6: pedestrians[0].replay.file: ")
    assert str(tmp_path / "passwd") in probs[0] and "(line 2)" in probs[0]
    assert "hunter2" not in probs[0] and "secret-token" not in probs[0]


def test_replay_fifo_and_device_refused_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.csv")
    got: list[list[str]] = []
    t = threading.Thread(target=lambda: got.append(_problems(tmp_path, "./pipe.csv")),
                         daemon=True)
    t.start()
    t.join(10)
    assert got and "not a regular file (a FIFO)" in got[0][0], got
    probs = _problems(tmp_path, "/dev/zero")
    assert "pedestrians[0].replay.file" in probs[0] and "/dev/zero" in probs[0]
    assert "not a regular file (a device)" in probs[0]


def test_replay_size_capped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rows = "".join(f"{0.4 * i:.1f},1,{i},0\n" for i in range(100))
    (tmp_path / "big.csv").write_text("t,ped_id,x,y\n" + rows)
    monkeypatch.setattr(datasets, "MAX_CSV_BYTES", 500)
    probs = _problems(tmp_path, "./big.csv")
    assert "larger than 500 bytes" in probs[0] and str(tmp_path / "big.csv") in probs[0]
    monkeypatch.setattr(datasets, "MAX_CSV_BYTES", 1 << 20)
    sc = tmp_path / "s.yaml"
    w = load_world(sc)  # the same file under the cap reads
    np.testing.assert_allclose(w.pedestrians[0].track.xy[:3], [[0, 0], [1, 0], [2, 0]])


def test_load_scene_errors_name_line_not_content(tmp_path: Path) -> None:
    f = tmp_path / "scene.csv"
    f.write_text(f"t,ped_id,x,y\n0,1,2,3\n0.4,1,2,{SECRET}\n")
    with pytest.raises(ValueError) as info:
        datasets.load_scene(str(f))
    assert str(f) in str(info.value) and "(line 3)" in str(info.value)
    assert "hunter2" not in str(info.value)
    with pytest.raises(FileError, match="directory"):
        datasets.read_tracks_csv(tmp_path)
    (tmp_path / "empty.csv").write_text("t,ped_id,x,y\n")
    with pytest.raises(ValueError, match="no rows"):
        datasets.read_tracks_csv(tmp_path / "empty.csv", what="replay")
    (tmp_path / "nan.csv").write_text("t,ped_id,x,y\n0,1,2,3\n0.4,1,nan,3\n")
    with pytest.raises(ValueError, match=r"line 3"):
        datasets.read_tracks_csv(tmp_path / "nan.csv")


def test_ros_map_yaml_fifo_and_device_refused(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "map.yaml")
    text = ("version: 1\nmap:\n  bounds: [[-50, -50], [50, 50]]\n  ros_map: {{yaml: {y}}}\n"
            "robot: {{pose: [1, 1, 0]}}\n")
    got: list[str] = []
    for y in ("./map.yaml", "/dev/zero"):
        sc = tmp_path / "s.yaml"
        sc.write_text(text.format(y=y))
        t = threading.Thread(target=lambda sc=sc: got.append(_load_error(sc)), daemon=True)
        t.start()
        t.join(10)
    assert len(got) == 2, got
    assert "map.ros_map.yaml" in got[0] and "not a regular file (a FIFO)" in got[0]
    assert "map.ros_map.yaml" in got[1] and "not a regular file (a device)" in got[1]


def _load_error(sc: Path) -> str:
    with pytest.raises(ScenarioError) as info:
        load_world(sc)
    return str(info.value)


def test_save_scenario_never_replaces_a_device_or_a_link(tmp_path: Path) -> None:
    import stat

    from hawheel_core.scenario import parse_scenario, save_scenario

    s = parse_scenario("version: 1\nmap: {bounds: [[0, 0], [5, 5]]}\nrobot: {pose: [1, 1, 0]}\n")
    with pytest.raises(ScenarioError, match="not a regular file"):
        save_scenario(s, "/dev/null")
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    real = tmp_path / "real.yaml"
    real.write_text("old")
    os.chmod(real, 0o640)
    (tmp_path / "link.yaml").symlink_to(real)
    save_scenario(s, tmp_path / "link.yaml")
    assert (tmp_path / "link.yaml").is_symlink() and "version: 1" in real.read_text()
    assert stat.S_IMODE(real.stat().st_mode) == 0o640
