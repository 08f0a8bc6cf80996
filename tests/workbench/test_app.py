"""The app on a real ViserServer (no browser): clicks, jobs, timeline, files."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import viser

from tests.workbench.fakes import fake_trace
from workbench import facade
from workbench.app import Workbench
from workbench.playback import FPS, metrics_markdown
from workbench.workspace import Workspace


@pytest.fixture()
def workspace(small_path: Path, tmp_path: Path) -> Workspace:
    """A workspace holding the test room and a copy of the bundled default."""
    root = tmp_path / "ws"
    root.mkdir()
    shutil.copy(small_path, root / "small.yaml")
    shutil.copy(facade.DEFAULT_SCENARIO, root / "default.yaml")
    return Workspace(root)


@pytest.fixture()
def app(workspace: Workspace) -> Iterator[Workbench]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    path = workspace.root / "small.yaml"
    wb = Workbench(server, facade.load(path), path, autorun=False, workspace=workspace)
    wb.notes = []  # type: ignore[attr-defined]
    wb.notify = lambda c, t, b: wb.notes.append((t, b))  # type: ignore[method-assign]
    wb.editor.notify = wb.notify
    wb.files.notify = wb.notify
    try:
        yield wb
    finally:
        wb.stop()
        server.stop()


class _Client:
    def __init__(self) -> None:
        self.notes: list[str] = []


def _click(wb: Workbench, x: float, y: float) -> None:
    # a ray from above the point, as the browser sends it
    wb._on_click(SimpleNamespace(client=_Client(), ray_origin=(x - 1.0, y, 10.0),
                                 ray_direction=(0.1, 0.0, -1.0)))


def test_goal_mode_click_adds_goal_and_renders_it(app: Workbench) -> None:
    n = len(app.store.snapshot.world.goals)
    app.editor.mode.value = "add goal"
    _click(app, 3.0, 4.0)
    goals = app.store.snapshot.world.goals
    assert len(goals) == n + 1 and np.allclose(goals[-1], [3.0, 4.0])
    assert len(app.renderer.goal_nodes) == n + 1
    assert np.allclose(app.renderer.goal_nodes[-1].position[:2], [3.0, 4.0])
    app.editor.mode.value = "add goal"
    _click(app, 30.0, 4.0)  # outside the map: refused, notified, nothing lost
    assert len(app.store.snapshot.world.goals) == n + 1
    assert app.notes and "refused" in app.notes[-1][0]
    app.editor._undo(SimpleNamespace(client=None))
    assert len(app.store.snapshot.world.goals) == n


def test_clicks_from_several_tabs_at_once_are_all_kept(app: Workbench) -> None:
    import threading

    n = len(app.store.snapshot.world.goals)
    app.editor.mode.value = "add goal"

    def tab(i: int) -> None:
        for j in range(5):
            _click(app, 1.0 + 0.5 * i, 1.0 + 0.5 * j)

    ts = [threading.Thread(target=tab, args=(i,)) for i in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    goals = app.store.snapshot.world.goals
    assert len(goals) == n + 20
    assert len({(float(g[0]), float(g[1])) for g in goals[n:]}) == 20
    assert len(app.renderer.goal_nodes) == n + 20  # the scene shows the final state


def test_drawing_a_wall_polygon_and_a_crowd(app: Workbench) -> None:
    walls0 = len(app.store.snapshot.world.map.walls)
    app.editor.mode.value = "draw wall"
    for x, y in [(1, 5), (2, 5), (2, 5.3), (1, 5.3)]:
        _click(app, x, y)
    assert len(app.editor.draft) == 4
    app.editor._close_polygon(SimpleNamespace(client=None))
    assert len(app.store.snapshot.world.map.walls) == walls0 + 1 and app.editor.draft == []
    app.editor.mode.value = "draw crowd"
    for x, y in [(6, 2), (8, 2), (8, 4)]:
        _click(app, x, y)
    app.editor.crowd_p.value = 0.35
    app.editor._close_polygon(SimpleNamespace(client=None))
    assert app.store.snapshot.world.crowds[-1].probability == pytest.approx(0.35)


def test_move_pedestrian_by_two_clicks(app: Workbench) -> None:
    app.editor.mode.value = "move pedestrian"
    _click(app, 6.6, 5.4)  # near p1 at (6.5, 5.5): picks it
    assert app.editor.ped_sel.value == "p1"
    assert np.allclose(app.store.snapshot.world.pedestrians[0].position, [6.5, 5.5])
    _click(app, 3.0, 8.0)  # puts it down
    assert np.allclose(app.store.snapshot.world.pedestrians[0].position, [3.0, 8.0])
    assert np.allclose(app.store.snapshot.world.pedestrians[1].position, [2.0, 7.0])


def test_timeline_ticks_and_tells_own_slider_updates_from_users(app: Workbench) -> None:
    pb = app.playback
    pb._publish_trace(fake_trace(K=50), {"success": True}, app.store.snapshot.version)
    assert pb.slider.max == pytest.approx(0.2 * 49)
    assert len(pb._plots) == 3
    pb.speed.value = "2x"
    pb.playing = True
    pb._stop.set()  # drive ticks by hand
    pb._thread.join(1.0)
    for _ in range(15):
        pb.tick()
    assert pb.t == pytest.approx(15 * 2.0 / FPS)
    assert pb.slider.value == pytest.approx(round(pb.t, 2))
    assert pb.playing  # our own slider updates did not pause playback
    pb.slider.value = 3.0  # programmatic: event.client is None -> ignored
    assert pb.playing and pb.t == pytest.approx(1.0)
    pb._on_slider(SimpleNamespace(client=_Client()))  # a user's scrub
    assert not pb.playing and pb.t == pytest.approx(3.0)
    assert "Success" in pb.metrics_md.content


def test_real_closed_loop_job_publishes_a_trace(app: Workbench) -> None:
    pb = app.playback
    assert pb.start_job("run")
    pb.wait(120)
    assert pb.trace is not None and len(pb.trace.t) > 10
    assert app.playback.renderer.nodes["/chair"].position is not None
    assert "| " in pb.metrics_md.content
    app.editor.mode.value = "add goal"
    _click(app, 3.0, 3.0)  # an edit makes the trace stale
    assert pb.trace is None


def test_upload_download_and_save(app: Workbench) -> None:
    before = app.store.snapshot
    assert not app.files.upload_bytes("bad.yaml", b"version: 1\nmap: {bounds: 3}\n")
    assert app.store.snapshot is before
    assert "Upload rejected" in app.files.message.content
    text = app.files.download_text()
    assert facade.to_data(facade.parse(text)) == before.data
    other = facade.SCENARIO_DIR / "thesis" / "6_1_3.yaml"
    assert app.files.upload_bytes("x.yaml", other.read_bytes())
    assert app.store.snapshot.scenario.name == facade.load(other).name
    assert app.files.save_name.value == "x.yaml"  # the target follows the upload
    assert app.files.save("saved", None)
    saved = app.workspace.root / "saved.yaml"
    assert facade.to_data(facade.load(saved)) == app.store.snapshot.data
    app.files.choice.value = "default.yaml"
    app.files._open(SimpleNamespace(client=None))
    assert app.store.snapshot.path == app.workspace.root / "default.yaml"
    assert app.files.save_name.value == "default.yaml"  # ... and the opened file


def test_metrics_markdown_rounds_numbers() -> None:
    md = metrics_markdown({"min_distance": 0.123456, "success": True, "n": 3})
    assert "| Min. distance | 0.1235 |" in md and "| Success (reached, no contact) | True |" in md
    assert "| Min. pedestrian distance [m] |" in metrics_markdown({"min_pedestrian_distance_m": 1})
    assert metrics_markdown(None) == "No run yet."


def test_cli_rejects_a_broken_scenario(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from workbench.app import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nrobot: {pose: [1, 2]}\n")
    assert main([str(bad), "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "map" in err


def test_cli_serves_the_default_scenario_on_localhost() -> None:
    import subprocess
    import sys
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "workbench.app", "--port", "0", "--no-run"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=str(facade.REPO_DIR))
    try:
        line = ""
        while not line.startswith("hawheel-workbench:"):  # viser prints a banner first
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read()
        url = line[line.index("http://"):].split()[0]
        assert url.startswith("http://127.0.0.1:") and not url.endswith(":0")
        assert "default" in line
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
    finally:
        proc.terminate()
        proc.wait(10)


def test_edit_then_save_keeps_the_files_comments(app: Workbench) -> None:
    text = facade.DEFAULT_SCENARIO.read_text()
    path = app.workspace.root / "default.yaml"
    assert app.files.open_path(path)
    app.editor.mode.value = "add goal"
    _click(app, 3.0, 3.0)
    assert app.files.save(app.files.save_name.value, None)
    saved = path.read_text()
    comments = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("#")]
    assert comments and all(c in saved for c in comments)
    assert facade.to_data(facade.load(path)) == app.store.snapshot.data
    assert app.files.download_text() == saved
    # only the added goal changed: every other line is still there, in order
    kept = [ln for ln in saved.splitlines() if ln in set(text.splitlines())]
    assert kept == [ln for ln in text.splitlines() if ln in set(saved.splitlines())]
    assert len(saved.splitlines()) - len(text.splitlines()) in (1, 2)


# --- issue 18 -------------------------------------------------------------------------
def test_bad_parameters_are_refused_naming_field_and_limit(app: Workbench) -> None:
    """Item 1: no clamping, no blanking; the scenario edge names field and limit and the
    fields show the values still in force."""
    ed, before = app.editor, app.store.snapshot
    cases = [("mpc.v_max", "-1", "mpc.v_max: Input should be greater than 0"),
             ("mpc.horizon", "abc", "mpc.horizon: Input should be a valid integer"),
             ("global_planner.iterations", "12x34", "global_planner.iterations: Input should"),
             ("mpc.a_max", "1000", "mpc.a_max: Input should be less than or equal to 3"),
             ("sim.duration", "", "sim.duration: Input should be a valid number")]
    for key, text, message in cases:
        shown = {k: f.value for k, f in ed.params.items()}
        ed.params[key].value = text
        ed._apply_params(SimpleNamespace(client=None))
        assert app.store.snapshot is before, key
        title, body = app.notes[-1]
        assert "refused" in title and message in body, (key, body)
        assert {k: f.value for k, f in ed.params.items()} == shown  # the values in force
    assert ed.params["mpc.v_max"].value == "0.7"
    ed.params["mpc.v_max"].value = "0.5"
    ed.params["mpc.horizon"].value = "15"
    ed._apply_params(SimpleNamespace(client=None))
    w = app.store.snapshot.world
    assert w.mpc.v_max == 0.5 and w.mpc.horizon == 15


def test_a_scenario_change_or_new_plan_drops_the_old_run(app: Workbench) -> None:
    """Item 2: timeline, plots and metrics never show a run of another scenario/plan."""
    from tests.workbench.fakes import fake_plan

    pb = app.playback
    pb._publish_trace(fake_trace(K=50), {"success": True}, app.store.snapshot.version)
    pb.seek(4.0)
    assert pb.slider.max == pytest.approx(9.8) and len(pb._plots) == 3
    app.store.edit("goal", lambda d: d["goals"].append([3.0, 3.0]))
    assert pb.trace is None and pb._plots == [] and pb.slider.max == 1.0
    assert pb.slider.value == 0.0 and "No run yet" in pb.metrics_md.content
    start = app.store.snapshot.world.robot.pose
    assert np.allclose(app.playback.renderer.nodes["/chair"].position[:2], start[:2])
    pb._publish_trace(fake_trace(K=50), {"success": True}, app.store.snapshot.version)
    pb._publish_plan(fake_plan(), app.store.snapshot.version)  # a new plan, same scenario
    assert pb.trace is None and pb._plots == [] and pb.slider.max == 1.0
    assert "plan cost" in pb.metrics_md.content and "Success" not in pb.metrics_md.content


def test_new_pedestrian_is_selected_and_keeps_its_own_fields(app: Workbench) -> None:
    """Item 10."""
    ed = app.editor
    ed.select_pedestrian("p1")
    assert tuple(ed.ped_vel.value) == (-0.5, -0.3)
    ed.new_vel.value = (0.2, 0.1)
    ed.mode.value = "add pedestrian"
    _click(app, 3.0, 3.0)
    new = app.store.snapshot.data["pedestrians"][-1]
    assert new["velocity"] == [0.2, 0.1] and ed.ped_sel.value == new["id"]
    assert tuple(ed.ped_vel.value) == (0.2, 0.1)  # the selection's fields show the new one
    ed.ped_vel.value = (0.0, -0.4)  # editing the selection leaves the new-pedestrian fields
    assert tuple(ed.new_vel.value) == (0.2, 0.1)


def test_plan_progress_never_goes_quiet(app: Workbench, monkeypatch: pytest.MonkeyPatch) -> None:
    """Item 8: a plan whose set-up reports nothing for 1.5 s still shows a moving status
    (gaps <= 0.5 s), not a frozen 'planning: 0 %'."""
    import threading
    import time

    from tests.workbench.fakes import fake_plan

    def slow_plan(world: object, **kw: object) -> object:
        time.sleep(1.5)  # set-up: no report
        for k in range(1, 5):
            kw["progress"](k / 4, "planning")  # type: ignore[operator]
            time.sleep(0.3)
        return fake_plan()

    monkeypatch.setattr(facade, "plan", slow_plan)
    monkeypatch.setattr(facade, "planner_ready", lambda _w: True)
    pb = app.playback
    seen: list[tuple[float, str]] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            text = pb.job_text.content
            if not seen or seen[-1][1] != text:
                seen.append((time.perf_counter(), text))
            time.sleep(0.02)

    w = threading.Thread(target=watch)
    w.start()
    assert pb.start_job("plan")
    pb.wait(20)
    done.set()
    w.join()
    seen.append((time.perf_counter(), pb.job_text.content))
    texts = [t for _, t in seen]
    assert any(t.startswith("planning: setting up") for t in texts), texts
    assert not any(t.startswith("planning: 0 %") for t in texts), texts
    gaps = np.diff([t for t, _ in seen[:-1]])
    assert gaps.max() <= 0.5, (gaps.max(), texts)
    assert texts[-1].startswith("Planned")


def test_drawing_a_plan_shows_a_status_the_refresher_keeps_moving(
        app: Workbench, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 18 progress gap: drawing a large tree takes seconds after the search's
    100 %; while the views draw it the job shows a status (refreshed with its seconds),
    cleared once drawn."""
    from tests.workbench.fakes import fake_plan

    monkeypatch.setattr(facade, "plan", lambda world, **kw: fake_plan())
    monkeypatch.setattr(facade, "planner_ready", lambda _w: True)
    pb = app.playback
    during: list[str | None] = []
    show = type(pb).show_plan
    monkeypatch.setattr(type(pb), "show_plan",
                        lambda self, plan: (during.append(app.jobs._status), show(self, plan)))
    assert pb.start_job("plan")
    pb.wait(20)
    assert during and during[0] == "planning", during
    assert app.jobs._status is None and pb.job_text.content.startswith("Planned")


def test_dragging_a_wall_vertex_moves_it_and_a_bad_drag_is_refused(app: Workbench) -> None:
    ed = app.editor
    assert "wall 2" in ed.drag_sel.options and "crowd 0" in ed.drag_sel.options
    ed.drag_sel.value = "wall 2"  # [[4, 2], [4.2, 2], [4.2, 6], [4, 6]]
    assert len(ed._vertex_handles) == 4
    h = ed._vertex_handles[2]
    assert np.allclose(h.position[:2], [4.2, 6.0])
    h.position = (4.5, 6.5, 0.05)
    ed._vertex_moved(SimpleNamespace(phase="end", target=h, client=None), "wall 2", 2)
    assert np.allclose(app.store.snapshot.world.map.walls[2][2], [4.5, 6.5])
    assert np.allclose(ed._vertex_handles[2].position[:2], [4.5, 6.5])  # rebuilt there
    before = app.store.snapshot
    h = ed._vertex_handles[2]
    h.position = (40.0, 6.5, 0.05)  # outside the map: refused, handle put back
    ed._vertex_moved(SimpleNamespace(phase="end", target=h, client=None), "wall 2", 2)
    assert app.store.snapshot is before and "refused" in app.notes[-1][0]
    assert np.allclose(ed._vertex_handles[2].position[:2], [4.5, 6.5])
