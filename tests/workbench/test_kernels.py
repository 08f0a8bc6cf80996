"""The numba compile watch and what the Play tab says while kernels compile."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser
from numba import njit

from tests.workbench.fakes import fake_plan
from workbench import facade
from workbench.app import Workbench
from workbench.kernels import FIRST_RUN, CompileWatch, area_of


def _fresh_kernels():
    """Two new (uncached) jitted functions, the outer one calling the inner one."""

    @njit
    def inner(x):
        return x * 2.0

    @njit
    def outer(a):
        s = 0.0
        for v in a:
            s += inner(v)
        return s

    return inner, outer


def test_area_of_names_the_core_packages() -> None:
    assert area_of("hawheel_core.rrt.edges") == "planner kernels"
    assert area_of("hawheel_core.mpc.askernel") == "MPC kernels"
    assert area_of("tests.workbench.test_kernels") == "kernels"


def test_watch_counts_outermost_compilations_only() -> None:
    started: list[tuple[str, str]] = []
    watch = CompileWatch(lambda area, name: started.append((area, name))).install()
    try:
        _inner, outer = _fresh_kernels()
        assert outer(np.arange(3.0)) == 6.0  # compiles outer, and inner inside it
        assert watch.count == 1 and watch.seconds > 0.0 and not watch.compiling
        assert started == [("kernels", "test_kernels.outer")]
        outer(np.arange(4.0))  # same types: no compilation
        assert watch.count == 1
        outer(np.arange(4, dtype=np.int64))  # new types: one more
        assert watch.count == 2
    finally:
        watch.uninstall()
    _inner, outer = _fresh_kernels()
    outer(np.arange(3.0))
    assert watch.count == 2  # uninstalled: no longer told


@pytest.fixture()
def app(small_path: Path) -> Iterator[Workbench]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    wb = Workbench(server, facade.load(small_path), small_path, autorun=False)
    try:
        yield wb
    finally:
        wb.stop()
        server.stop()


def test_job_text_says_what_it_waits_for_instead_of_zero_percent(
        app: Workbench, monkeypatch: pytest.MonkeyPatch) -> None:
    pb = app.playback
    seen: dict[str, object] = {}

    def plan(world, planner=None, iterations=None, progress=None, status=None):
        status("preparing the planner")
        seen["preparing"] = (pb.job_text.content, pb.progress.animated)
        progress(0.0, "planning")  # a 0 % report keeps the phase shown
        seen["zero"] = pb.job_text.content
        _inner, outer = _fresh_kernels()
        outer(np.arange(3.0))  # a compile during the job
        seen["compiling"] = (pb.job_text.content, pb.progress.animated, pb.progress.value)
        progress(0.5, "planning")
        seen["half"] = (pb.job_text.content, pb.progress.animated)
        return fake_plan()

    monkeypatch.setattr(facade, "planner_ready", lambda w: True)
    monkeypatch.setattr(facade, "plan", plan)
    assert pb.start_job("plan")
    pb.wait(30)
    text, animated = seen["preparing"]
    assert text.startswith("preparing the planner: ") and text.endswith(" s") and animated
    assert "%" not in text
    assert seen["zero"] == text
    text, animated, value = seen["compiling"]
    assert text.startswith(f"compiling kernels ({FIRST_RUN}): 1 compiled so far, ")
    assert animated
    assert value == 100.0  # a full striped bar, not a frozen 0 %
    assert seen["half"][0].startswith("planning: 50 % (") and seen["half"][1] is False
    assert pb.plan is not None and not pb.progress.animated
    assert pb.job_text.content.startswith("Planned in")
