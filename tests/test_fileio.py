"""hawheel_core.fileio: regular files only, bounded reads, atomic writes that keep the mode."""

from __future__ import annotations

import os
import stat
import threading

import pytest

from hawheel_core import fileio
from hawheel_core.fileio import FileError, atomic_write, check_writable, read_regular_file


def test_read_regular_file_reads_and_caps(tmp_path):
    f = tmp_path / "a.csv"
    f.write_bytes(b"t,ped_id,x,y\n0,1,2,3\n")
    assert read_regular_file(f, 100) == b"t,ped_id,x,y\n0,1,2,3\n"
    with pytest.raises(FileError, match="larger than 10 bytes") as e:
        read_regular_file(f, 10, what="pedestrians[0].replay.file")
    assert str(e.value).startswith("pedestrians[0].replay.file: ")
    assert "ped_id" not in str(e.value)  # never the content


def test_read_refuses_fifo_without_blocking(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    done = []

    def read() -> None:
        with pytest.raises(FileError, match="FIFO"):
            read_regular_file(fifo, 1000)
        done.append(True)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    t.join(5)
    assert done == [True]


def test_read_refuses_device_directory_missing(tmp_path):
    with pytest.raises(FileError, match="device"):
        read_regular_file("/dev/zero", 1 << 20)
    with pytest.raises(FileError, match="directory"):
        read_regular_file(tmp_path, 1000)
    with pytest.raises(FileError, match="not found"):
        read_regular_file(tmp_path / "nope", 1000)


def test_read_nofollow_refuses_symlink(tmp_path):
    (tmp_path / "real").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    assert read_regular_file(tmp_path / "link", 10) == b"x"
    with pytest.raises(FileError, match="symbolic link"):
        read_regular_file(tmp_path / "link", 10, follow_symlinks=False)


def test_atomic_write_keeps_mode_and_owner(tmp_path):
    f = tmp_path / "out.json"
    f.write_text("old")
    os.chmod(f, 0o644)
    old = os.umask(0o077)  # a fresh temp file would be 0600
    try:
        atomic_write(f, "new")
    finally:
        os.umask(old)
    assert f.read_text() == "new"
    assert stat.S_IMODE(f.stat().st_mode) == 0o644
    g = tmp_path / "fresh.json"
    old = os.umask(0o022)
    try:
        atomic_write(g, b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(g.stat().st_mode) == 0o644


def test_atomic_write_through_symlink_keeps_the_link(tmp_path):
    real = tmp_path / "real.yaml"
    real.write_text("old")
    link = tmp_path / "link.yaml"
    link.symlink_to(real)
    atomic_write(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
    with pytest.raises(FileError, match="symbolic link"):
        atomic_write(link, "newer", follow_symlinks=False)
    assert real.read_text() == "new"


def test_atomic_write_refuses_non_regular_targets(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(FileError, match="FIFO"):
        atomic_write(fifo, "x", what="--out")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    with pytest.raises(FileError, match="directory"):
        atomic_write(tmp_path, "x")
    with pytest.raises(FileError, match="device"):
        atomic_write("/dev/null", "x")
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    with pytest.raises(FileError, match="does not exist"):
        atomic_write(tmp_path / "no" / "f", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_atomic_write_interrupted_leaves_old_file_and_no_temp(tmp_path, monkeypatch):
    f = tmp_path / "s.yaml"
    f.write_text("old")

    def boom(fd: int) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(fileio.os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write(f, "new")
    assert f.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["s.yaml"]


def test_stale_temps_of_dead_writers_are_removed(tmp_path):
    f = tmp_path / "s.yaml"
    dead = tmp_path / f".s.yaml.999999999.0badc0de{fileio.TMP_SUFFIX}"
    live = tmp_path / f".s.yaml.1.0badc0de{fileio.TMP_SUFFIX}"  # pid 1 lives
    other = tmp_path / ".s.yaml.999999999.tmp"  # not our naming: kept
    for p in (dead, live, other):
        p.write_text("partial")
    atomic_write(f, "new")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["s.yaml", live.name, other.name])
    old = 1e9  # a live pid's temp file older than STALE_AGE_S is stale too (pid reuse)
    os.utime(live, (old, old))
    atomic_write(f, "newer")
    assert not live.exists()


def test_check_writable_before_work(tmp_path):
    assert check_writable(tmp_path / "x.json") == tmp_path / "x.json"
    assert list(tmp_path.iterdir()) == []  # the probe is gone
    with pytest.raises(FileError, match="directory"):
        check_writable(tmp_path, what="--out")
    with pytest.raises(FileError, match="cannot write here|does not exist|regular"):
        check_writable("/proc/self/hawheel-out.json", what="--out")
    with pytest.raises(FileError, match="does not exist"):
        check_writable(tmp_path / "missing" / "x.json")


def test_atomic_writer_streams_and_loses_nothing_on_error(tmp_path):
    import numpy as np

    f = tmp_path / "a.npy"
    f.write_bytes(b"old")
    os.chmod(f, 0o640)
    with fileio.atomic_writer(f) as out:
        np.lib.format.write_array(out, np.arange(5), allow_pickle=False)
        assert f.read_bytes() == b"old"  # replaced only when the block ends
    assert np.load(f).tolist() == [0, 1, 2, 3, 4]
    assert stat.S_IMODE(os.stat(f).st_mode) == 0o640
    with pytest.raises(ValueError, match="boom"), fileio.atomic_writer(f, durable=False) as out:
        out.write(b"half")
        raise ValueError("boom")
    assert np.load(f).tolist() == [0, 1, 2, 3, 4]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npy"]  # no temporary left
    with pytest.raises(FileError, match="does not exist"), \
            fileio.atomic_writer(tmp_path / "no" / "b.npy"):
        pass
