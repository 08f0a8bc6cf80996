"""Build job: dask equals local, a killed build resumes, chunks are not redone."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hawheel_core.primitives import build as pbuild
from hawheel_core.primitives.build import build_database, rep_keys

from .conftest import tiny_grid


def _some_keys(n: int = 12) -> np.ndarray:
    k = rep_keys(tiny_grid())
    return k[np.linspace(0, len(k) - 1, n).astype(int)]


def test_local_parallel_equals_serial(tmp_path):
    keys = _some_keys()
    a = build_database(tiny_grid(), tmp_path / "a.npz", workers=1, chunk_size=3, keys=keys)
    b = build_database(tiny_grid(), tmp_path / "b.npz", workers=2, chunk_size=3, keys=keys)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.slow
def test_dask_build_equals_local_build(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    keys = _some_keys()
    local = build_database(tiny_grid(), tmp_path / "local.npz", workers=1, chunk_size=3,
                           keys=keys)
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        out = build_database(tiny_grid(), tmp_path / "dask.npz",
                             scheduler=cluster.scheduler_address, chunk_size=3, keys=keys)
    assert out.read_bytes() == local.read_bytes()


def test_resume_redoes_no_finished_chunk(tmp_path, monkeypatch):
    keys = _some_keys()
    ref = build_database(tiny_grid(), tmp_path / "ref.npz", workers=1, chunk_size=3, keys=keys)
    out = tmp_path / "out.npz"
    calls: list[int] = []
    real = pbuild.solve_chunk

    def flaky(gd, k, n_seg):
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed after two chunks
        calls.append(int(k[0]))
        return real(gd, k, n_seg)

    monkeypatch.setattr(pbuild, "solve_chunk", flaky)
    with pytest.raises(KeyboardInterrupt):
        build_database(tiny_grid(), out, workers=1, chunk_size=3, keys=keys)
    done = sorted(p.name for p in (tmp_path / "out.npz.chunks").glob("chunk_*.npz"))
    assert len(done) == 2
    calls.clear()
    def counting(gd, k, n_seg):
        calls.append(int(k[0]))
        return real(gd, k, n_seg)

    monkeypatch.setattr(pbuild, "solve_chunk", counting)
    build_database(tiny_grid(), out, workers=1, chunk_size=3, keys=keys, resume=True)
    assert calls == [int(keys[6]), int(keys[9])]  # only the two unfinished chunks
    assert out.read_bytes() == ref.read_bytes()
    assert not (tmp_path / "out.npz.chunks").exists()


def test_resume_refuses_other_grid(tmp_path):
    keys = _some_keys()
    out = tmp_path / "x.npz"
    ck = tmp_path / "x.npz.chunks"
    ck.mkdir()
    (ck / "build.json").write_text("{}")
    with pytest.raises(ValueError, match="different build"):
        build_database(tiny_grid(), out, workers=1, chunk_size=3, keys=keys, resume=True)


@pytest.mark.slow
def test_sigkilled_cli_build_resumes_to_same_content(tmp_path):
    out = tmp_path / "k.npz"
    args = [sys.executable, "-m", "hawheel_core.cli", "primitives", "build", "--profile",
            "wheelchair", "--extent", "1", "--headings", "4", "--speeds", "0,0.35",
            "--t-max", "12", "--out", str(out), "--workers", "1", "--chunk-size", "4",
            "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck = tmp_path / "k.npz.chunks"
    deadline = time.time() + 300
    while time.time() < deadline and len(list(ck.glob("chunk_*.npz"))) < 2:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = {p.name: p.read_bytes() for p in ck.glob("chunk_*.npz")}
    assert len(before) >= 2 and not out.exists()
    r = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    ref = build_database(tiny_grid(), tmp_path / "ref.npz", workers=1, chunk_size=4)
    assert out.read_bytes() == ref.read_bytes()
