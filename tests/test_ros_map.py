"""Bad ROS maps: a clear error naming the file and the key, bounded memory, no echo."""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from hawheel_core.ros_map import MAX_YAML_BYTES, load_ros_map
from hawheel_core.scenario import ScenarioError, load_world

REPO = Path(__file__).resolve().parents[1]
GOOD = "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n"
SECRET = "s3cr3t-content"


def _pgm(path: Path, w: int = 4, h: int = 3) -> None:
    path.write_bytes(b"P5\n%d %d\n255\n" % (w, h) + bytes([254]) * (w * h))


def _err(yaml_path: Path) -> str:
    with pytest.raises(ValueError) as info:
        load_ros_map(yaml_path)
    return str(info.value)


@pytest.mark.parametrize(("text", "words"), [
    ("resolution: 0.1\norigin: [0, 0, 0]\n", ["missing key 'image'"]),
    ("image: m.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n", ["resolution", "positive"]),
    ("image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", ["gone.pgm", "cannot read"]),
    (f"image: [{SECRET}]\nresolution: 0.1\norigin: [0, 0, 0]\n", ["image"]),
    (f"image: m.pgm\nresolution: {SECRET}\norigin: [0, 0, 0]\n", ["resolution"]),
    (f"image: m.pgm\nresolution: 0.1\norigin: [{SECRET}]\n", ["origin"]),
    (f"image: m.pgm\nresolution: 0.1\nmode: {SECRET}\norigin: [0, 0, 0]\n", ["mode"]),
    (f"image: m.pgm\n{SECRET}: [unclosed\n", ["not valid YAML", "at line"]),
])
def test_bad_yaml_names_file_and_key_without_echo(tmp_path: Path, text: str,
                                                  words: list[str]) -> None:
    _pgm(tmp_path / "m.pgm")
    (tmp_path / "map.yaml").write_text(text)
    msg = _err(tmp_path / "map.yaml")
    assert "map.yaml" in msg or "gone.pgm" in msg
    for w in words:
        assert w in msg
    assert SECRET not in msg


@pytest.mark.parametrize(("extra", "words"), [
    ("notes: " + "[" * 150 + "]" * 150 + "\n", ["not valid YAML", "at line 4"]),
    ("resolution: 5\n", ["resolution", "given twice", "line 4"]),
])
def test_map_yaml_read_with_the_scenarios_bounded_loader(tmp_path: Path, extra: str,
                                                          words: list[str]) -> None:
    """Nesting past the scenarios' depth cap and a key given twice are refused (plain
    yaml.safe_load took both, the later resolution silently winning)."""
    _pgm(tmp_path / "m.pgm")
    (tmp_path / "map.yaml").write_text(GOOD + extra)
    msg = _err(tmp_path / "map.yaml")
    assert "map.yaml" in msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("data", [b"", b"\x89PNG\r\n\x1a\n" + SECRET.encode(),
                                  b"P5\n4 3\n255\n" + bytes(5), b"P5 4 " + SECRET.encode()])
def test_corrupt_image_names_the_image(tmp_path: Path, data: bytes) -> None:
    (tmp_path / "m.pgm").write_bytes(data)
    (tmp_path / "map.yaml").write_text(GOOD)
    msg = _err(tmp_path / "map.yaml")
    assert "m.pgm" in msg and SECRET not in msg


def test_huge_image_is_refused_before_reading(tmp_path: Path) -> None:
    # a 20,000 x 20,000 header on a (sparse) 400 MB file: refused from the header alone
    with open(tmp_path / "m.pgm", "wb") as f:
        f.write(b"P5\n20000 20000\n255\n")
        f.truncate(20000 * 20000 + 18)
    (tmp_path / "map.yaml").write_text(GOOD)
    tracemalloc.start()
    msg = _err(tmp_path / "map.yaml")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert "m.pgm" in msg and "20000 x 20000" in msg and "too large" in msg
    assert peak < 5_000_000


def test_huge_yaml_is_refused(tmp_path: Path) -> None:
    with open(tmp_path / "map.yaml", "wb") as f:
        f.write(GOOD.encode())
        f.truncate(10 * MAX_YAML_BYTES)
    msg = _err(tmp_path / "map.yaml")
    assert "map.yaml" in msg and "larger than" in msg


def test_fifo_and_devices_are_refused_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo.yaml")
    os.mkfifo(tmp_path / "fifo.pgm")
    assert "not a regular file" in _err(tmp_path / "fifo.yaml")
    assert "not a regular file" in _err(Path("/dev/zero"))
    for image in ("fifo.pgm", "/dev/zero"):
        (tmp_path / "map.yaml").write_text(GOOD.replace("m.pgm", image))
        msg = _err(tmp_path / "map.yaml")
        assert "not a regular file" in msg and Path(image).name in msg


def _scenario(tmp_path: Path, origin: str, bounds: str = "[[0, 0], [10, 10]]") -> Path:
    _pgm(tmp_path / "m.pgm", 40, 30)
    (tmp_path / "map.yaml").write_text(GOOD.replace("[0, 0, 0]", origin))
    s = tmp_path / "s.yaml"
    s.write_text(f"version: 1\nmap:\n  bounds: {bounds}\n  ros_map: {{yaml: map.yaml}}\n"
                 "robot:\n  pose: [1, 1, 0]\n")
    return s


def test_origin_leaving_the_bounds_outside_the_map(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_world(_scenario(tmp_path, "[50, 0, 0]"))
    p = info.value.problems[0]
    assert p.path == "map.ros_map.yaml" and p.line == 4
    assert "origin" in p.message and "map.bounds" in p.message and "map.yaml" in p.message
    w = load_world(_scenario(tmp_path, "[-1, -1, 0]"))  # overlapping: imported
    assert w.map.ros_occupancy.shape == (30, 40)


def test_cli_reports_without_traceback(tmp_path: Path) -> None:
    s = _scenario(tmp_path, "[0, 0, 0]")
    (tmp_path / "map.yaml").write_text(GOOD.replace("0.1", "-0.1"))
    out = subprocess.run([sys.executable, "-m", "hawheel_core.cli", "validate", str(s)],
                         capture_output=True, text=True, cwd=REPO, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "Traceback" not in text and "resolution" in text and "map.yaml" in text


def test_free_image_gives_no_walls(tmp_path: Path) -> None:
    w = load_world(_scenario(tmp_path, "[0, 0, 0]"))
    assert w.map.traced_walls == 0 and not np.any(w.map.ros_occupancy)
