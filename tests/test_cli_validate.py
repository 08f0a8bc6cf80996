"""`hawheel validate` and `hawheel schema` as a user runs them (subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hawheel_core.cli import main as cli_main
from hawheel_core.scenario import scenario_json_schema

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "hawheel_core.cli", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_validate_all_shipped_scenarios_exit_0() -> None:
    files = sorted(str(p.relative_to(REPO)) for p in (REPO / "scenarios").rglob("*.yaml"))
    r = _cli("validate", *files)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    for f in files:
        assert f"{f}: ok" in r.stdout
    assert f"{len(files)} of {len(files)} valid" in r.stdout


def test_schema_prints_the_json_schema() -> None:
    r = _cli("schema")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == json.loads(json.dumps(scenario_json_schema()))


def test_validate_quiet_and_mixed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = REPO / "scenarios" / "thesis" / "6_1_3.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nmap: {bounds: [[0, 0], [1, 1]]}\nrobot: {pose: [2, 2, 0]}\n")
    assert cli_main(["validate", "-q", str(good)]) == 0
    assert capsys.readouterr().out == ""
    assert cli_main(["validate", str(good), str(bad)]) == 1
    out = capsys.readouterr()
    assert f"{good}: ok" in out.out
    assert out.err.splitlines() == [
        f"{bad}:3: robot.pose: start (2, 2) is outside the map bounds", "1 of 2 valid"]


def test_validate_refuses_devices_and_fifos(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    assert cli_main(["validate", str(fifo), "/dev/zero"]) == 1
    err = capsys.readouterr().err
    assert f"{fifo}: not a regular file" in err and "/dev/zero: not a regular file" in err


def test_validate_unexpected_errors_are_one_line(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    import hawheel_core.scenario as sc

    def broken(path: object) -> None:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(sc, "load_world", broken)
    assert cli_main(["validate", "x.yaml"]) == 1
    assert capsys.readouterr().err == "x.yaml: cannot validate: RuntimeError: disk on fire\n"
