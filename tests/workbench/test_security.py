"""Issue 21, the browser half: one workspace, names not paths, checked client values,
no foreign Origin, a token off loopback. Raw HTTP and websocket clients play the
hostile browser (a real page cannot forge its Origin)."""

from __future__ import annotations

import os
import shutil
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from workbench import facade
from workbench.app import Workbench
from workbench.guard import RequestGuard, is_loopback, start_server
from workbench.workspace import Workspace, WorkspaceError

PROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture()
def workspace(small_path: Path, tmp_path: Path) -> Workspace:
    root = tmp_path / "ws"
    (root / "sub").mkdir(parents=True)
    shutil.copy(small_path, root / "small.yaml")
    shutil.copy(small_path, root / "sub" / "room.yaml")
    return Workspace(root)


@pytest.fixture()
def served(workspace: Workspace) -> Iterator[tuple[Workbench, Any]]:
    server, guard = start_server("127.0.0.1", 0)
    path = workspace.root / "small.yaml"
    app = Workbench(server, facade.load(path), path, autorun=False, workspace=workspace)
    try:
        yield app, guard
    finally:
        app.stop()
        server.stop()


def _wait(pred: Any, timeout: float, what: str) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _send(ws: Any, uuid: str, value: Any) -> None:
    ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuid,
                                    "updates": {"value": value}}))


def _hello(ws: Any) -> None:
    """What a browser sends first: viser counts a client once its camera is known."""
    ws.send(msgspec.msgpack.encode({
        "type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, 0.0, 5.0],
        "fov": 1.0, "near": 0.01, "far": 1000.0, "image_height": 600, "image_width": 800,
        "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0]}))


# --- workspace names ---------------------------------------------------------------
def test_names_are_checked_and_stay_inside(workspace: Workspace, tmp_path: Path) -> None:
    assert workspace.names() == ["small.yaml", "sub/room.yaml"]
    assert workspace.check_name("my_scene") == "my_scene.yaml"
    assert workspace.entry("sub/room").exists
    for bad in ("/etc/passwd", "../x.yaml", "sub/../../x.yaml", "~/x.yaml", ".hidden.yaml",
                "a\\b.yaml", "", "x\0.yaml", "C:/x.yaml", "../../../etc/passwd"):
        with pytest.raises(WorkspaceError):
            workspace.entry(bad)
    outside = tmp_path / "outside.yaml"
    outside.write_text("version: 1\n")
    os.symlink(outside, workspace.root / "link.yaml")
    os.symlink(tmp_path, workspace.root / "linkdir")
    os.mkfifo(workspace.root / "fifo.yaml")
    assert "link.yaml" not in workspace.names() and "fifo.yaml" not in workspace.names()
    for bad in ("link.yaml", "linkdir/outside.yaml", "fifo.yaml"):
        with pytest.raises(WorkspaceError):
            workspace.entry(bad)


def test_bundled_names_are_the_shipped_scenarios() -> None:
    ws = Workspace(facade.SCENARIO_DIR)
    assert "default.yaml" in ws.bundled and "thesis/6_1_1.yaml" in ws.bundled


# --- saving ---------------------------------------------------------------------------
def test_save_refuses_paths_and_saves_names_inside(served: tuple[Workbench, Any],
                                                   tmp_path: Path) -> None:
    app, _ = served
    files = app.files
    target = tmp_path / "abs.yaml"
    assert not files.save(str(target))
    assert not target.exists() and "absolute" in files.message.content
    assert not files.save("../x.yaml")
    assert not (app.workspace.root.parent / "x.yaml").exists()
    assert files.save("my_scene")
    saved = app.workspace.root / "my_scene.yaml"
    assert facade.to_data(facade.load(saved)) == app.store.snapshot.data
    assert "my_scene.yaml" in files.choice.options
    # a symlink to a file outside: never written through
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    os.symlink(victim, app.workspace.root / "evil.yaml")
    assert not files.save("evil.yaml")
    assert victim.read_text() == "keep me\n"
    assert not files.open_name("evil.yaml")


def test_overwriting_another_file_needs_confirmation(served: tuple[Workbench, Any]) -> None:
    app, _ = served
    files = app.files
    other = app.workspace.root / "sub" / "room.yaml"
    before = other.read_bytes()
    app.store.edit("goal", lambda d: d["goals"].append([3.0, 3.0]))
    assert not files.save("sub/room")  # exists, not this scenario's file: asks first
    assert other.read_bytes() == before and "Confirm" in files.message.content
    assert files.save("sub/room", confirmed=True)
    assert other.read_bytes() != before
    assert files.save("sub/room")  # now it is this scenario's own file


def test_default_target_is_not_a_bundled_file(small_path: Path) -> None:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        app = Workbench(server, facade.load(facade.DEFAULT_SCENARIO), facade.DEFAULT_SCENARIO,
                        autorun=False)
        try:
            assert app.files.save_name.value not in app.workspace.bundled
            assert app.files.needs_confirmation("default.yaml")
            assert app.files.needs_confirmation("thesis/6_1_1.yaml")
            assert app.files.open_name("thesis/6_1_1.yaml")
            assert app.files.save_name.value == "thesis/6_1_1.yaml"  # follows Open ...
            assert not app.files.save(app.files.save_name.value)  # ... but asks first
        finally:
            app.stop()
    finally:
        server.stop()


# --- a hostile websocket client ----------------------------------------------------------
@pytest.fixture()
def served_tabs(workspace: Workspace) -> Iterator[Workbench]:
    """As hawheel-workbench serves: one view per connected tab."""
    server, _guard = start_server("127.0.0.1", 0)
    path = workspace.root / "small.yaml"
    app = Workbench(server, facade.load(path), path, autorun=False, workspace=workspace,
                    headless=False)
    try:
        yield app
    finally:
        app.stop()
        server.stop()


def test_crafted_selector_value_is_refused_and_reset(served_tabs: Workbench) -> None:
    app = served_tabs
    port = app.server.get_port()
    own = app.workspace.root / "small.yaml"
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None,
                 origin=f"http://127.0.0.1:{port}") as ws:
        _hello(ws)
        _wait(lambda: len(app.views) > 0, 10, "the raw client's view")
        view = app.all_views()[0]
        choice = view.files.choice
        _send(ws, choice._impl.uuid, "../../../etc/passwd")
        _send(ws, view.files.open_btn._impl.uuid, True)  # ... and Open clicked at once
        _wait(lambda: choice.value == "small.yaml", 5, "the selector to be reset")
        _wait(lambda: "Opened" in view.files.message.content, 5, "the Open click")
        _send(ws, view.editor.mode._impl.uuid, "rm -rf /")
        time.sleep(0.5)
        assert choice.value == "small.yaml"
        assert view.editor.mode.value == "view"
    assert app.store.snapshot.path == own  # the workspace's file, nothing else
    assert "passwd" not in view.files.message.content
    assert any(t.startswith("Refused") for t, _ in app.recent_notes)


def test_crafted_save_name_is_refused(served: tuple[Workbench, Any], tmp_path: Path) -> None:
    app, _ = served
    port = app.server.get_port()
    target = tmp_path / "pwned.yaml"
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None) as ws:
        _hello(ws)
        _wait(lambda: len(app.server.get_clients()) > 0, 10, "the raw client")
        _send(ws, app.files.save_name._impl.uuid, str(target))
        _wait(lambda: app.files.save_name.value == str(target), 5, "the text update")
        _send(ws, app.files.save_btn._impl.uuid, True)
        _wait(lambda: "absolute" in app.files.message.content, 5, "the refusal")
    assert not target.exists()


# --- origin and token ------------------------------------------------------------------------
def _get(url: str, headers: dict[str, str] | None = None) -> tuple[int, dict[str, str]]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, dict(r.headers)
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers)


def test_foreign_origin_is_refused(served: tuple[Workbench, Any]) -> None:
    app, guard = served
    port = app.server.get_port()
    url = f"http://127.0.0.1:{port}/"
    assert _get(url)[0] == 200
    assert _get(url, {"Origin": f"http://127.0.0.1:{port}"})[0] == 200
    assert _get(url, {"Origin": "http://evil.example"})[0] == 403
    assert _get(url, {"Host": f"evil.example:{port}"})[0] == 403  # DNS rebinding
    n = len(app.server.get_clients())
    with pytest.raises(InvalidStatus) as err:
        connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None,
                origin="http://evil.example", open_timeout=10)
    assert err.value.response.status_code == 403
    time.sleep(0.3)
    assert len(app.server.get_clients()) == n
    assert any("foreign Origin" in why for why, _ in guard.refused)


def test_token_required_off_loopback() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    # The token check itself, on a loopback socket (tests do not serve the LAN).
    server, guard = start_server("127.0.0.1", 0, token="s3cret")
    try:
        port = server.get_port()
        assert _get(f"http://127.0.0.1:{port}/")[0] == 403
        assert _get(f"http://127.0.0.1:{port}/?token=wrong")[0] == 403
        status, headers = _get(f"http://127.0.0.1:{port}/?token=s3cret")
        assert status == 200 and "HttpOnly" in headers.get("Set-Cookie", "")
        cookie = headers["Set-Cookie"].split(";")[0]
        with pytest.raises(InvalidStatus):
            connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None,
                    open_timeout=10)
        with connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None,
                     open_timeout=10, additional_headers={"Cookie": cookie}) as ws:
            _hello(ws)
            _wait(lambda: len(server.get_clients()) > 0, 10, "the client with the cookie")
    finally:
        server.stop()
    assert RequestGuard("0.0.0.0").loopback_only is False


def test_cli_off_loopback_warns_and_prints_a_token_url(monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture) -> None:
    """``--host 0.0.0.0``: a warning and a ``?token=`` URL; the server is created with that
    token (start_server is stubbed so the test binds nothing beyond loopback)."""
    from workbench import app as app_mod

    seen: dict[str, Any] = {}

    def fake_start(host: str, port: int, token: str | None) -> Any:
        seen.update(host=host, token=token)
        server, guard = start_server("127.0.0.1", 0, token)
        seen["server"] = server
        return server, guard

    monkeypatch.setattr(app_mod, "start_server", fake_start)
    def interrupt() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(app_mod, "_serve_forever", interrupt)
    assert app_mod.main(["--host", "0.0.0.0", "--port", "0", "--no-run"]) == 0
    out, err = capsys.readouterr()
    assert "WARNING" in err and seen["host"] == "0.0.0.0" and seen["token"]
    assert f"?token={seen['token']}" in out


def test_each_tab_has_its_own_playback_position_and_mode(served_tabs: Workbench) -> None:
    """Per-tab view state with two raw clients: a seek or a click mode in one tab leaves
    the other's alone; the run they play is the same (shared)."""
    from tests.workbench.fakes import fake_trace

    app = served_tabs
    port = app.server.get_port()
    with connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None) as ws1, \
            connect(f"ws://127.0.0.1:{port}", subprotocols=[PROTOCOL], max_queue=None) as ws2:
        _hello(ws1)
        _hello(ws2)
        _wait(lambda: len(app.views) == 2, 10, "two views")
        one, two = app.all_views()
        app.jobs.publish_trace(fake_trace(K=50), {}, app.store.snapshot.version)
        assert one.playback.trace is two.playback.trace is app.jobs.trace
        one.playback.seek(4.0)
        assert one.playback.t == 4.0 and two.playback.t == 0.0
        p1 = np.asarray(one.renderer.nodes["/chair"].position[:2])
        p2 = np.asarray(two.renderer.nodes["/chair"].position[:2])
        assert np.hypot(*(p1 - p2)) > 0.5  # each tab's chair where its own time puts it
        # A mode picked in tab 1. Which socket owns which view depends on the order the
        # server handled the two connections: the message goes out on both, and only the
        # owner's copy can reach tab 1's handle.
        for ws in (ws1, ws2):
            _send(ws, one.editor.mode._impl.uuid, "add goal")
        _wait(lambda: one.editor.mode.value == "add goal", 30, "tab 1's mode")
        assert two.editor.mode.value == "view"
