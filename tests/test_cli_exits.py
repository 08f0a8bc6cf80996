"""Issue 21 finding 5: the CLI's exits. ``--out`` checked before the work, written with the
target's mode kept and a symlink kept, exit 1 on any bad option, SIGINT/SIGTERM stop the
workers and leave no temp file (exit 130/143, one line)."""

from __future__ import annotations

import contextlib
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from hawheel_core import api
from hawheel_core.cli import main

REPO = Path(__file__).resolve().parents[1]
SCEN = REPO / "scenarios" / "thesis" / "6_1_3.yaml"


def _exit(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:  # argparse exits through SystemExit
        return int(e.code or 0)


@pytest.mark.parametrize("argv", [
    ["run", str(SCEN), "--seed", "abc"],
    ["plan", str(SCEN), "--iterations", "1e3"],
    ["bench", "circle", "--seeds", "x"],
    ["primitives", "build", "--cell", "wide", "--out", "x.npz"],
    ["run"],
    ["nosuchcommand"],
    ["run", str(SCEN), "--no-such-option"],
])
def test_bad_options_exit_1_with_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    assert _exit(argv) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("hawheel") and "--help" in err


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a run or a plan starts."""
    def boom(*a: object, **k: object) -> None:
        raise AssertionError("the work started before --out was checked")

    monkeypatch.setattr(api, "run_closed_loop", boom)
    monkeypatch.setattr(api, "plan", boom)


@pytest.mark.parametrize("command", ["run", "plan"])
def test_out_checked_before_the_work(command: str, tmp_path: Path, no_work: None,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    os.mkfifo(tmp_path / "fifo")
    for out, why in [(tmp_path, "is a directory"), ("/proc/self/hawheel.json", "cannot write"),
                     (tmp_path / "no" / "x.json", "does not exist"),
                     (tmp_path / "fifo", "not a regular file (a FIFO)")]:
        assert _exit([command, str(SCEN), "--out", str(out)]) == 1, out
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        assert f"hawheel {command}: --out: {out}" in err and why in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo"]


def test_out_bench_and_primitives_checked_before_the_work(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert _exit(["bench", "circle", "--seeds", "1", "--out", str(f)]) == 1
    assert "is not a folder" in capsys.readouterr().err
    assert _exit(["primitives", "build", "--extent", "1", "--out", str(tmp_path)]) == 1
    assert "--out" in capsys.readouterr().err


def test_out_keeps_mode_and_symlink(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(api, "run_closed_loop", lambda world, **k: SimpleNamespace(events=[]))
    monkeypatch.setattr(api, "run_metrics", lambda trace, world: {"success": True})
    real = tmp_path / "real.json"
    real.write_text("{}")
    os.chmod(real, 0o644)
    link = tmp_path / "out.json"
    link.symlink_to(real)
    old = os.umask(0o077)  # a fresh temp file would be 0600
    try:
        assert _exit(["run", str(SCEN), "-q", "--out", str(link)]) == 0
    finally:
        os.umask(old)
    assert link.is_symlink() and '"success": true' in real.read_text()
    assert stat.S_IMODE(real.stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json", "real.json"]


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(x) for x in (task / "children").read_text().split()]
    return out


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                    (signal.SIGINT, 130, "interrupted")])
def test_signal_during_database_build_stops_workers(sig: int, code: int, word: str,
                                                    tmp_path: Path) -> None:
    out = tmp_path / "db.npz"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "hawheel_core.cli", "primitives", "build", "--extent", "8",
         "--headings", "8", "--workers", "2", "--chunk-size", "2", "--no-progress",
         "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 2 and proc.poll() is None:
            time.sleep(0.2)
            kids = _children(proc.pid)
        assert len(kids) >= 2, "the build never started its workers"
        time.sleep(1.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, err
    assert err.strip().splitlines()[-1] == f"hawheel primitives: {word}", err
    assert "Traceback" not in err
    time.sleep(0.5)
    assert all(_gone(k) for k in kids), [k for k in kids if not _gone(k)]
    assert not out.exists()
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")
                or p.name.endswith(".hawheel-tmp")]


def test_primitives_commands_refuse_fifos_and_devices(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    import threading

    os.mkfifo(tmp_path / "db.npz")
    codes: list[int] = []
    for argv in (["primitives", "info", str(tmp_path / "db.npz")],
                 ["primitives", "verify", "/dev/zero"],
                 ["primitives", "convert", str(tmp_path / "db.npz"), str(tmp_path / "o.npz")]):
        t = threading.Thread(target=lambda a=argv: codes.append(_exit(a)), daemon=True)
        t.start()
        t.join(10)
    assert codes == [1, 1, 1]
    err = capsys.readouterr().err
    assert err.count("not a regular file") == 3
