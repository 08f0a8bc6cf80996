"""Real-browser tests: Playwright driving Debian Chromium (software WebGL).

One workbench server and one page for the whole module, on a free port; the tests
run in file order (render, click a goal, plan, run + play, upload, download).
Skipped only when /usr/bin/chromium is absent.

The waits are deadlock guards, not timings: on a fresh checkout (empty numba cache,
as in CI) the first plan compiles the planner's kernels and the first run the MPC's,
~27 s and ~18 s here with both caches empty at load 3.5 on 2 cores (~4 s and ~6 s
warm), so they allow several times that.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from workbench import editing, facade
from workbench.app import Workbench
from workbench.make_mesh import chair_pixel_count

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-dev-shm-usage", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VIEW = {"width": 1280, "height": 800}

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed"),
]


def _wait(pred: Callable[[], Any], timeout: float, what: str,
          doing: Callable[[], str] | None = None) -> Any:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(0.1)
    now = f" (the job said: {doing()!r})" if doing is not None else ""
    raise AssertionError(f"timed out after {timeout} s waiting for {what}{now}")


@pytest.fixture(scope="module")
def wb() -> Iterator[Workbench]:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    sc = facade.load(facade.DEFAULT_SCENARIO)
    app = Workbench(server, sc, facade.DEFAULT_SCENARIO, iterations=3000, autorun=False,
                    headless=False)  # one view per page, as hawheel-workbench serves
    # Short runs for the tests: 20 s of simulated time.
    app.store.edit("test duration", lambda d: editing.set_section(d, "sim", {"duration": 20.0}))
    try:
        yield app
    finally:
        app.stop()
        server.stop()


@pytest.fixture(scope="module")
def page(wb: Workbench) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        pg = browser.new_page(viewport=VIEW, accept_downloads=True)
        pg.goto(f"http://127.0.0.1:{wb.server.get_port()}")
        pg.wait_for_function(
            "() => { const c = document.querySelector('canvas');"
            " return c && parseFloat(getComputedStyle(c).opacity) >= 1; }", timeout=60_000)
        _wait(lambda: len(wb.views) > 0, 20, "the client to connect")
        try:
            yield pg
        finally:
            browser.close()


def _view(wb: Workbench, i: int = 0) -> Any:
    """The i-th page's own view (GUI, click mode, timeline, moving nodes)."""
    return wb.all_views()[i]


def _pixels(pg: Any) -> np.ndarray:
    import io

    from PIL import Image

    png = pg.locator("canvas").first.screenshot()
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32).copy()
    img[:170, :330] = 255  # the "software WebGL" toast (orange bar) sits there
    return img


def _chair_pixels(img: np.ndarray) -> int:
    return chair_pixel_count(img)


def _zoom_on_chair(wb: Workbench) -> None:
    pose = wb.store.snapshot.world.robot.pose
    for c in wb.server.get_clients().values():
        c.camera.position = (float(pose[0]) + 2.5, float(pose[1]) - 3.0, 3.0)
        c.camera.look_at = (float(pose[0]), float(pose[1]), 0.3)


def test_page_renders_the_default_scenario(wb: Workbench, page: Any) -> None:
    time.sleep(1.0)
    img = _pixels(page)
    quant = (img // 16).reshape(-1, 3)
    distinct = len(np.unique(quant[:, 0] * 256 + quant[:, 1] * 16 + quant[:, 2]))
    assert distinct > 40, f"only {distinct} distinct colours: blank page?"
    _zoom_on_chair(wb)
    time.sleep(1.5)
    with_chair = _chair_pixels(_pixels(page))
    _view(wb).renderer.nodes["/chair"].visible = False
    time.sleep(1.5)
    without = _chair_pixels(_pixels(page))
    _view(wb).renderer.nodes["/chair"].visible = True
    assert with_chair > 200 and without < with_chair / 10, (with_chair, without)


def test_click_on_floor_in_goal_mode_adds_goal(wb: Workbench, page: Any) -> None:
    for c in wb.server.get_clients().values():  # look straight down on (10, 10)
        c.camera.position = (10.0, 9.99, 25.0)
        c.camera.look_at = (10.0, 10.0, 0.0)
    time.sleep(1.0)
    n = len(wb.store.snapshot.world.goals)
    _view(wb).editor.mode.value = "add goal"
    box = page.locator("canvas").first.bounding_box()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    _wait(lambda: len(wb.store.snapshot.world.goals) == n + 1, 15, "the goal to be added")
    g = wb.store.snapshot.world.goals[-1]
    assert np.hypot(g[0] - 10.0, g[1] - 10.0) < 0.5, g
    _view(wb).editor.mode.value = "view"


def test_plan_button_produces_tree_and_path(wb: Workbench, page: Any) -> None:
    assert facade.planner_ready(wb.store.snapshot.world)  # the database is shipped
    page.get_by_role("tab", name="Play").click()
    page.get_by_role("button", name="Plan", exact=True).click()
    # The page follows the job while it runs (compiling, preparing, planning: N %).
    page.get_by_text(re.compile(r"^(compiling|preparing|planning|Planned)")).first.wait_for(
        timeout=60_000)
    pb = _view(wb).playback
    _wait(lambda: pb.plan is not None or "failed" in pb.job_text.content,
          240, "the plan", lambda: pb.job_text.content)
    assert _view(wb).playback.plan is not None, _view(wb).playback.job_text.content
    # The plan is drawn right after it is published (its nodes appear a moment later).
    r = _view(wb).renderer  # the page's own scene draws the plan (its layer toggles)
    _wait(lambda: {"/plan/tree", "/plan/path"} <= set(r.nodes), 30, "the plan to be drawn")
    tree = r.nodes["/plan/tree"]
    path = r.nodes["/plan/path"]
    assert tree.visible and len(tree.points) > 100
    assert path.visible and len(path.points) > 2


def test_play_advances_the_timeline(wb: Workbench, page: Any) -> None:
    _wait(lambda: not _view(wb).playback.busy(), 120, "the previous job to end",
          lambda: _view(wb).playback.job_text.content)
    page.get_by_role("tab", name="Play").click()
    page.get_by_role("button", name="Run closed loop").click()
    pb = _view(wb).playback
    _wait(lambda: pb.trace is not None or "failed" in pb.job_text.content,
          240, "the closed-loop run", lambda: pb.job_text.content)
    assert _view(wb).playback.trace is not None, _view(wb).playback.job_text.content
    assert _view(wb).playback.t == 0.0
    page.get_by_role("button", name="Play", exact=True).click()
    _wait(lambda: _view(wb).playback.t > 1.0, 10, "playback time to advance")
    page.get_by_role("button", name="Pause").click()
    t_paused = _view(wb).playback.t
    time.sleep(0.5)
    assert _view(wb).playback.t == t_paused
    k = _view(wb).renderer.step_at(t_paused)[0]
    chair = _view(wb).renderer.nodes["/chair"].position
    assert np.hypot(*(np.asarray(chair[:2]) - _view(wb).playback.trace.pose[k, :2])) < 0.5


def test_uploaded_broken_yaml_shows_error_and_keeps_scenario(wb: Workbench, page: Any) -> None:
    page.get_by_role("tab", name="Files").click()
    before = wb.store.snapshot
    page.locator("input[type=file]").first.set_input_files(  # the scenario upload
        files=[{"name": "broken.yaml", "mimeType": "application/x-yaml",
                "buffer": b"version: 1\nmap:\n  bounds: [[0, 0], [10\n"}])
    page.get_by_text("Upload rejected").first.wait_for(timeout=15_000)
    assert wb.store.snapshot is before
    # Issue 18 item 9: no green "uploaded successfully" next to the refusal.
    _wait(lambda: page.get_by_text("File uploaded successfully").count() == 0, 1.5,
          "viser's success toast to be hidden")
    time.sleep(1.5)
    assert page.get_by_text("File uploaded successfully").count() == 0
    assert page.get_by_text("Upload rejected").count() > 0


def test_download_returns_yaml_that_loads_equal(wb: Workbench, page: Any, tmp_path: Path) -> None:
    page.get_by_role("tab", name="Files").click()
    with page.expect_download(timeout=15_000) as dl:
        page.get_by_role("button", name="Download YAML").click()
    out = tmp_path / "down.yaml"
    dl.value.save_as(out)
    loaded = facade.load(out)
    assert facade.to_data(loaded) == wb.store.snapshot.data


def _input_of(pg: Any, label: str) -> Any:
    """The input next to a viser label (get_by_label does not work with viser's labels)."""
    return pg.get_by_text(label, exact=True).first.locator(
        "xpath=ancestor::*[.//input][1]").locator("input").first


def test_a_bad_parameter_is_refused_with_field_and_limit(wb: Workbench, page: Any) -> None:
    """Issue 18 item 1: v_max -1 is neither clamped nor applied; the page says which
    field and which limit, and the field shows the value in force again."""
    page.get_by_role("tab", name="Edit").click()
    page.get_by_text("Parameters", exact=True).first.click()
    field = _input_of(page, "Max speed [m/s]")
    field.wait_for(timeout=10_000)
    before = wb.store.snapshot
    in_force = field.input_value()
    field.fill("-1")
    field.press("Enter")
    _wait(lambda: _view(wb).editor.params["mpc.v_max"].value == "-1", 10, "the field's value")
    page.get_by_role("button", name="Apply parameters").click()
    page.get_by_text(re.compile(r"mpc\.v_max: Input should be greater than 0")).first.wait_for(
        timeout=15_000)
    _wait(lambda: field.input_value() == in_force, 10, "the field to show the value in force")
    assert wb.store.snapshot is before


def test_two_pages_have_their_own_mode_draft_and_timeline_and_share_edits(
        wb: Workbench, page: Any) -> None:
    """Issue 18 item 3 and per-tab view state: a click mode and a half-drawn polygon in
    one page do not reach the other; an edit made in one shows in both."""
    one = _view(wb)
    pg2 = page.context.browser.new_page(viewport=VIEW)
    try:
        pg2.goto(page.url)
        _wait(lambda: len(wb.views) > 1, 120, "the second page to connect")
        two = _view(wb, 1)
        page.bring_to_front()
        for c in wb.server.get_clients().values():  # look straight down on (10, 10)
            c.camera.position = (10.0, 9.99, 25.0)
            c.camera.look_at = (10.0, 10.0, 0.0)
        time.sleep(1.0)
        one.editor.mode.value = "draw wall"
        assert two.editor.mode.value == "view"
        box = page.locator("canvas").first.bounding_box()
        page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        _wait(lambda: len(one.editor.draft) == 1, 15, "the draft point in page 1")
        assert two.editor.draft == [] and "/edit/draft" not in str(two.renderer.nodes.keys())
        one.editor.mode.value = "add pedestrian"
        n = len(wb.store.snapshot.data.get("pedestrians", []))
        page.mouse.click(box["x"] + box["width"] / 2 + 40, box["y"] + box["height"] / 2)
        _wait(lambda: len(wb.store.snapshot.data.get("pedestrians", [])) == n + 1, 15,
              "the pedestrian added in page 1")
        pid = wb.store.snapshot.data["pedestrians"][-1]["id"]
        _wait(lambda: one.editor.ped_sel.value == pid, 5,  # item 10: the new one is selected
              "the new pedestrian to be selected in page 1")
        assert pid in two.editor.ped_sel.options and two.editor.ped_sel.value != pid  # listed
        assert two.editor.mode.value == "view"
        one.editor.mode.value = "view"
    finally:
        pg2.close()
    _wait(lambda: len(wb.views) == 1, 15, "the second page's view to go")


def test_open_frames_the_camera_on_the_new_scenario(wb: Workbench, page: Any) -> None:
    """Issue 18 item 4: after Open the page looks at the new building."""
    view = _view(wb)
    client = next(iter(wb.server.get_clients().values()))
    client.camera.position = (100.0, 100.0, 5.0)
    client.camera.look_at = (100.0, 100.0, 0.0)
    time.sleep(0.5)
    assert view.files.open_name("thesis/6_1_3.yaml", client)
    b = np.asarray(wb.store.snapshot.world.map.bounds, float)
    centre = (b[0] + b[1]) / 2

    def framed() -> bool:
        la = np.asarray(client.camera.look_at, float)
        return bool(np.all(la[:2] >= b[0] - 1) and np.all(la[:2] <= b[1] + 1))

    _wait(framed, 15, "the camera to look at the new scenario")
    assert np.hypot(*(np.asarray(client.camera.look_at)[:2] - centre)) < 0.25 * max(b[1] - b[0])
