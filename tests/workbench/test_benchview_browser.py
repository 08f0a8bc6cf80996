"""Real browser (Playwright + Debian Chromium): the Bench tab opens a bench folder and
one click on "Play worst ... episode" plays it on that page (its chair node where the
episode's trace puts it)."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hawheel_core.bench.runner import run_suite
from tests.workbench.test_browser import ARGS, CHROMIUM, VIEW, _wait
from workbench import facade
from workbench.app import Workbench
from workbench.workspace import Workspace

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed"),
]


@pytest.fixture(scope="module")
def wb(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Workbench]:
    import viser

    root = tmp_path_factory.mktemp("ws")
    run_suite("circle", [0], planners=("straight",), out=root / "run1", progress=False,
              plots=True, time_limit=13.0)
    shutil.copy(Path(__file__).parent / "data" / "small.yaml", root / "small.yaml")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Workbench(server, facade.load(root / "small.yaml"), root / "small.yaml",
                    autorun=False, workspace=Workspace(root), headless=False)
    try:
        yield app
    finally:
        app.stop()
        server.stop()


def test_one_click_from_worst_plot_to_playing_the_episode(wb: Workbench) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            pg = browser.new_page(viewport=VIEW)
            pg.goto(f"http://127.0.0.1:{wb.server.get_port()}")
            _wait(lambda: len(wb.views) > 0, 120, "the client to connect")
            view = wb.all_views()[0]
            pg.get_by_role("tab", name="Bench").click()
            pg.get_by_role("button", name="Open bench folder").click()
            _wait(lambda: view.bench.records, 30, "the bench folder to open")
            pg.get_by_role("button", name="Play worst straight episode").click()
            _wait(lambda: view.playback.trace is not None
                  and wb.store.snapshot.path is None, 120, "the episode to play",
                  lambda: view.bench.table.content)
            rec = facade.worst_episode(view.bench.records, "straight")
            assert rec is not None
            _, trace, _ = facade.episode_run(rec)
            assert np.array_equal(view.playback.trace.pose, trace.pose)
            k = len(trace.t) // 2
            view.playback.seek(float(trace.t[k]))
            time.sleep(0.2)
            pos = view.renderer.nodes["/chair"].position
            assert np.allclose(pos[:2], trace.pose[k, :2], atol=1e-6)
        finally:
            browser.close()
