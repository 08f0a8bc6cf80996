"""Real-browser tests of the views (Playwright + Debian Chromium, software WebGL): the
MPC and a baseline chair compared in one scene, layer toggles per tab, the 2-D
top-down view, the cursor's world coordinates, labels and metric names.

One server on the small test room and one page for the module; the tests run in
file order (the comparison's runs are used by the layer test). Pixels are read from
top-down views whose scale is known: a world point (x, y) at height z is drawn at
``centre + (x - cx, -(y - cy)) * H / (2 (h - z) tan(fov / 2))``.
"""

from __future__ import annotations

import io
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.workbench.test_browser import ARGS, CHROMIUM, VIEW, _wait
from workbench import facade
from workbench.app import Workbench
from workbench.make_mesh import CHAIR_RGB, chair_mask
from workbench.render import BASELINE_RGB

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="/usr/bin/chromium is not installed"),
]
SMALL = Path(__file__).parent / "data" / "small.yaml"
SHOWN_JS = ("() => { const c = document.querySelector('canvas');"
            " return c && parseFloat(getComputedStyle(c).opacity) >= 1; }")


@pytest.fixture(scope="module")
def wb() -> Iterator[Workbench]:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Workbench(server, facade.load(SMALL), SMALL, autorun=False, headless=False)
    try:
        yield app
    finally:
        app.stop()
        server.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # Two pages draw at once: no throttling of the one in the background.
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=[
            *ARGS, "--disable-renderer-backgrounding", "--disable-background-timer-throttling",
            "--disable-backgrounding-occluded-windows"])
        try:
            yield b
        finally:
            b.close()


def _open(wb: Workbench, browser: Any, n: int) -> Any:
    pg = browser.new_page(viewport=VIEW)
    pg.goto(f"http://127.0.0.1:{wb.server.get_port()}")
    pg.wait_for_function(SHOWN_JS, timeout=120_000)
    _wait(lambda: len(wb.views) >= n, 60, f"page {n} to connect")
    return pg


@pytest.fixture(scope="module")
def page(wb: Workbench, browser: Any) -> Any:
    return _open(wb, browser, 1)


def _pixels(pg: Any, half: int | None = None) -> np.ndarray:
    """The page as an (800, 1280, 3) image (toast and GUI panel blanked); ``half``: only
    the 2 half x 2 half pixels around the centre are taken (the rest is white)."""
    from PIL import Image

    w, h = VIEW["width"], VIEW["height"]
    x0, y0 = (0, 0) if half is None else (w // 2 - half, h // 2 - half)
    cw, ch = (w, h) if half is None else (2 * half, 2 * half)
    png = pg.screenshot(clip={"x": x0, "y": y0, "width": cw, "height": ch},
                        animations="disabled", timeout=90_000)
    img = np.full((h, w, 3), 255, np.int32)
    img[y0:y0 + ch, x0:x0 + cw] = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    img[:170, :330] = 255  # the "software WebGL" toast
    img[:, 860:] = 255  # the GUI panel
    return img


def _look_down(client: Any, xy: Any, h: float, fov: float = 0.6) -> float:
    """Camera straight down on ``xy`` from ``h`` m; pixels per metre at the floor."""
    client.camera.fov = fov
    client.camera.position = (float(xy[0]), float(xy[1]) - 1e-4, h)
    client.camera.look_at = (float(xy[0]), float(xy[1]), 0.0)
    client.camera.up = (0.0, 0.0, 1.0)
    return VIEW["height"] / (2 * h * np.tan(fov / 2))


def _shot_until(pgs: list[Any], ok: Any, timeout: float = 20.0,
                half: int | None = None) -> list[np.ndarray]:
    """Screenshots of ``pgs`` until ``ok(images)`` (the browser has drawn the change), or
    the last ones after ``timeout`` s (a deadlock guard; the caller asserts on them)."""
    t_end = time.monotonic() + timeout
    while True:
        imgs = [_pixels(p, half) for p in pgs]
        if ok(imgs) or time.monotonic() > t_end:
            return imgs
        time.sleep(0.2)


def _centre() -> np.ndarray:
    return np.array([VIEW["width"] / 2, VIEW["height"] / 2])


def _mask_xy(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    return np.column_stack([xs, ys]).astype(float)


def test_top_down_2d_view(wb: Workbench, page: Any) -> None:
    """The "Top-down 2-D" button puts this page's camera straight above the map with +y
    up: the inner wall (x 4-4.2 m, y 2-6 m) is drawn as an upright band where the
    near-orthographic projection puts it."""
    view = wb.all_views()[0]
    client = view.client
    _look_down(client, (1.0, 1.0), h=3.0)  # somewhere else first
    page.bring_to_front()
    page.get_by_role("tab", name="Play").click()
    page.get_by_text("View", exact=True).first.click()
    page.get_by_role("button", name="Top-down 2-D").click()
    b = np.asarray(wb.store.snapshot.world.map.bounds, float)
    c = (b[0] + b[1]) / 2

    def above() -> bool:
        pos, la = np.asarray(client.camera.position), np.asarray(client.camera.look_at)
        return bool(np.hypot(*(pos[:2] - c)) < 0.02 and np.hypot(*(la[:2] - c)) < 0.02
                    and pos[2] > 10.0)

    _wait(above, 10, "the camera to look straight down on the map")
    fov, h = float(client.camera.fov), float(client.camera.position[2])
    s = VIEW["height"] / (2 * (h - 0.8) * np.tan(fov / 2))  # the wall tops (0.8 m)

    def px(x: float, y: float) -> tuple[int, int]:
        return int(round(640 + (x - c[0]) * s)), int(round(400 - (y - c[1]) * s))

    x0, y0 = px(4.0, 6.0)
    x1, y1 = px(4.2, 2.0)
    fx, fy = px(4.5, 4.5)  # free floor, between grid lines

    def strips(img: np.ndarray) -> tuple[float, float, float]:
        wall = np.abs(img - img[fy, fx]).sum(-1) > 60
        rows = slice(y0 + 3, y1 - 3)
        return (wall[rows, x0 - 1:x1 + 2].mean(), wall[rows, x0 - 12:x0 - 4].mean(),
                wall[rows, x1 + 5:x1 + 12].mean())

    img = _shot_until([page], lambda im: (lambda b: b[0] > 0.8 and max(b[1:]) < 0.1)(
        strips(im[0])))[0]
    band, left, right = strips(img)
    assert band > 0.8, band  # the wall is there ...
    assert left < 0.1 and right < 0.1, (left, right)  # ... and only there
    page.get_by_role("button", name="Perspective 3-D").click()
    _wait(lambda: float(client.camera.position[2]) < h / 2, 10, "the perspective view")


def test_shift_drag_on_the_floor_shows_the_cursor_coordinates(wb: Workbench,
                                                              page: Any) -> None:
    """viser sends no pointer-move events; a shift-drag on the floor reports the
    pointer live: the panel and a crosshair show the floor point under it."""
    view = wb.all_views()[0]
    scale = _look_down(view.client, (6.0, 4.0), h=8.0)
    _wait(lambda: np.hypot(*(np.asarray(view.client.camera.look_at)[:2] - (6.0, 4.0))) < 0.01,
          10, "the camera")
    time.sleep(0.5)
    page.mouse.move(640, 400)
    page.keyboard.down("Shift")
    page.mouse.down()
    seen = []
    try:
        for dx, dy in ((20, 0), (60, 20), (120, -80)):
            page.mouse.move(640 + dx, 400 + dy, steps=4)
            want = (6.0 + dx / scale, 4.0 - dy / scale)
            _wait(lambda w=want: "under the pointer" in view.editor.cursor.content and
                  _cursor_xy(view) is not None and
                  np.hypot(*(np.array(_cursor_xy(view)) - w)) < 0.1, 10,
                  f"the cursor at {want}", lambda: view.editor.cursor.content)
            seen.append(_cursor_xy(view))
    finally:
        page.mouse.up()
        page.keyboard.up("Shift")
    cross = np.asarray(view.renderer.nodes["/cursor/cross"].points)
    assert np.allclose(cross[:, :, :2].mean(axis=(0, 1)), seen[-1], atol=0.01)
    assert len({tuple(np.round(p, 2)) for p in seen}) == 3


def _cursor_xy(view: Any) -> tuple[float, float] | None:
    m = re.search(r"x = (-?[\d.]+) m, y = (-?[\d.]+) m", view.editor.cursor.content)
    return (float(m.group(1)), float(m.group(2))) if m else None


def test_compare_plays_the_baseline_chair_where_its_trace_puts_it(
        wb: Workbench, page: Any) -> None:
    """Compare: one click runs the MPC and ORCA on the same scenario; the baseline chair
    (its own colour) is drawn where the ORCA trace puts it at the shown time, and the
    metrics show one column per chair."""
    view = wb.all_views()[0]
    pb = view.playback
    page.get_by_role("tab", name="Play").click()
    page.get_by_role("button", name="Run MPC and baseline").click()
    _wait(lambda: pb.baseline is not None or "failed" in pb.job_text.content, 240,
          "the comparison", lambda: pb.job_text.content)
    assert pb.trace is not None and pb.baseline is not None, pb.job_text.content
    assert pb.trace.chair == "mpc" and pb.baseline.chair == "orca"
    assert not np.allclose(pb.trace.pose[-1], pb.baseline.pose[-1])  # two different runs
    # A time at which the two chairs are well apart (the ORCA chair shown alone).
    tb, pose_b = np.asarray(pb.baseline.t), np.asarray(pb.baseline.pose)
    ks = [k for k in range(len(tb)) if np.hypot(*(pose_b[k, :2] - view.renderer.trace.pose[
        view.renderer.step_at(tb[k])[0], :2])) > 1.5]
    assert ks, "the MPC and the ORCA chair never 1.5 m apart"
    k = ks[len(ks) // 2]
    pb.seek(float(tb[k]))
    node = view.renderer.nodes["/compare/chair"]
    assert np.allclose(node.position[:2], pose_b[k, :2], atol=1e-6)
    view.renderer.set_layer("/compare/paths", False)  # the chairs' pixels alone
    scale = _look_down(view.client, pose_b[k, :2], h=5.0)

    def centred(img: np.ndarray) -> bool:
        xy = _mask_xy(chair_mask(img, rgb=BASELINE_RGB))
        return len(xy) > 150 and np.hypot(*(xy.mean(0) - _centre())) / scale < 0.4

    img = _shot_until([page], lambda im: centred(im[0]), half=250)[0]
    base = _mask_xy(chair_mask(img, rgb=BASELINE_RGB))
    assert len(base) > 150, len(base)
    # The baseline chair's pixels lie within its footprint around the view's centre.
    r = np.hypot(*(base - _centre()).T) / scale  # [m] at the floor
    assert np.percentile(r, 95) < 0.9 and np.hypot(*(base.mean(0) - _centre())) / scale < 0.4
    # The MPC chair is elsewhere then (not in the middle of this view).
    mpc = _mask_xy(chair_mask(img, rgb=CHAIR_RGB))
    assert len(mpc) == 0 or np.min(np.hypot(*(mpc - _centre()).T)) / scale > 0.6
    view.renderer.set_layer("/compare/paths", True)
    # Both metric columns, with names and units.
    table = page.locator("table", has=page.get_by_role("columnheader", name="metric",
                                                        exact=True))
    table.first.wait_for(timeout=10_000)
    heads = table.first.locator("th").all_inner_texts()
    assert heads == ["metric", "MPC", "ORCA"], heads
    rows = table.first.locator("tbody tr")
    cells = [rows.nth(i).locator("td").all_inner_texts() for i in range(rows.count())]
    numeric = [c for c in cells if len(c) == 3 and all(re.fullmatch(r"-?[\d.e+-]+|inf|nan", x)
                                                       for x in c[1:])]
    assert len(numeric) >= 5, cells
    assert any(c[1] != c[2] for c in numeric)  # the two runs' own figures
    names = [c[0] for c in cells]
    assert not any("_" in n for n in names), names  # readable names (issue 18 item 9) ...
    assert sum(bool(re.search(r"\[(m|s|m/s|m/s²|m/s³|ms)\]$", n)) for n in names) >= 3, names


def test_layer_toggles_are_per_tab(wb: Workbench, browser: Any, page: Any) -> None:
    """A layer hidden in one page stays drawn in the other (issue 18: view state per
    client; the crowd labels, grid and tree were shared before)."""
    one = wb.all_views()[0]
    pg2 = _open(wb, browser, 2)
    try:
        two = wb.all_views()[1]
        assert two.playback.baseline is not None  # a new page gets the comparison too
        xy = np.asarray(one.renderer.nodes["/compare/chair"].position[:2])
        two.playback.seek(one.playback.t)
        for v in (one, two):
            _look_down(v.client, xy, h=5.0)

        def counts(imgs: list[np.ndarray]) -> list[int]:
            return [int(chair_mask(im, rgb=BASELINE_RGB).sum()) for im in imgs]

        before = counts(_shot_until([page, pg2], lambda im: min(counts(im)) > 150, half=200))
        assert min(before) > 150, before
        page.bring_to_front()
        page.get_by_text("Layers", exact=True).first.click()
        for name in ("baseline chair", "grid and scale"):
            page.get_by_text(name, exact=True).first.click()
        _wait(lambda: {"/compare", "/grid"} <= one.renderer.hidden, 10,
              "page 1's layers to be hidden")
        after = counts(_shot_until([page, pg2], lambda im: counts(im)[0] < before[0] / 10,
                                   half=200))
        assert after[0] < before[0] / 10 and after[1] > 0.8 * before[1], (before, after)
        assert not two.renderer.hidden
        assert two.playback.layer_boxes["baseline chair"].value is True
        assert one.renderer.nodes["/grid/lines"].visible is False
        assert two.renderer.nodes["/grid/lines"].visible is True
        for name in ("baseline chair", "grid and scale"):
            page.get_by_text(name, exact=True).first.click()
        _wait(lambda: not one.renderer.hidden, 10, "page 1's layers to be shown again")
    finally:
        pg2.close()
    _wait(lambda: len(wb.views) == 1, 15, "the second page's view to go")


def test_labels_fit_on_one_line(wb: Workbench, page: Any) -> None:
    """Issue 18 item 9: no GUI label wraps ("Crowd weight w_ p"), on any tab."""
    wrapped, seen = [], 0
    for tab in ("Play", "Edit", "Files", "Bench"):
        page.get_by_role("tab", name=tab).click()
        if tab == "Edit":
            page.get_by_text("Parameters", exact=True).first.click()
        if tab == "Play":  # the folders shown folded
            for folder, inside in (("View", "Top-down 2-D"), ("Layers", "baseline chair")):
                if not page.get_by_text(inside, exact=True).first.is_visible():
                    page.get_by_text(folder, exact=True).first.click()
        time.sleep(0.5)
        wrapped += page.evaluate("""() => [...document.querySelectorAll('p > label')]
            .filter(l => l.offsetParent !== null)
            .map(l => [l.textContent, l.parentElement.getBoundingClientRect().height,
                       parseFloat(getComputedStyle(l.parentElement).lineHeight)])
            .filter(([t, h, lh]) => h > 1.5 * lh)""")
        n = page.evaluate("() => [...document.querySelectorAll('p > label')]"
                          ".filter(l => l.offsetParent !== null).length")
        assert n >= 1, tab  # the check saw the tab's labels
        seen += n
    assert seen >= 20 and not wrapped, (seen, wrapped)
