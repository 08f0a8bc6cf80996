"""``hawheel-workbench [SCENARIO] [--port P] [--host H] [--workspace DIR]``: the workbench.

Wires the GUI to the core through :mod:`workbench.facade`. Shared by every browser
tab: one :class:`ScenarioStore` (the scenario, edits serialised, undo / redo), the
static scene (:class:`SceneRenderer` "static": floor, walls, crowds, goals, plan) and
the :class:`Jobs` (plan, closed loop, their results). Each tab's own (a
:class:`View`, built when the tab connects): its GUI with an :class:`Editor` (click
mode, draft, selection), a :class:`Playback` (playback position, plots) and a
:class:`FilesPanel` (save name), its moving scene nodes (chair, people, lidar) and
its camera.
"""

from __future__ import annotations

import argparse
import collections
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench import facade
from workbench.benchview import BenchPanel
from workbench.editing import Editor, floor_point
from workbench.files import FilesPanel, UploadToasts
from workbench.guard import is_loopback, new_token, start_server
from workbench.jobs import Jobs
from workbench.playback import Playback
from workbench.render import SceneRenderer, setup_scene
from workbench.store import ScenarioStore, Snapshot
from workbench.workspace import Workspace, WorkspaceError


def frame_camera(camera: Any, world: Any) -> None:
    """Look at the whole floor from above and in front (``camera``: a client's or the
    server's initial camera)."""
    b = np.asarray(world.map.bounds, float)
    c = (b[0] + b[1]) / 2
    s = float(max(b[1] - b[0]))
    camera.position = (float(c[0]) + 0.1 * s, float(c[1] - 0.75 * s), float(0.9 * s))
    camera.look_at = (float(c[0]) + 0.1 * s, float(c[1]), 0.0)
    camera.up = (0.0, 0.0, 1.0)


class View:
    """One browser tab: its own GUI (tabs Play / Edit / Files), click mode, draft,
    selection, camera and playback position, on the shared scenario and jobs."""

    def __init__(self, app: Workbench, gui: Any, scene: Any, client: Any,
                 atomic: Any) -> None:
        self.app, self.client = app, client
        self.renderer = SceneRenderer(scene, atomic, parts="moving")
        self.renderer.show_world(app.store.snapshot.world)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Play", icon="player-play"):
            self.playback = Playback(gui, app.store, self.renderer, app.notify, app.jobs,
                                     atomic)
        with tabs.add_tab("Edit", icon="pencil"):
            self.editor = Editor(gui, app.store, self.renderer, app.notify)
        with tabs.add_tab("Files", icon="file"):
            self.files = FilesPanel(app.server, app.store, app.notify, app.workspace, gui=gui,
                                    toasts=app.toasts)
        with tabs.add_tab("Bench", icon="chart-bar"):
            self.bench = BenchPanel(gui, app.store, app.jobs, app.notify, app.workspace,
                                    app.bench_dirs)
        app.jobs.add_view(self.playback)

    def on_change(self, snap: Snapshot, label: str) -> None:
        self.renderer.show_world(snap.world)
        self.editor.refresh()
        self.playback.refresh()
        if self.client is not None and label.startswith(("open", "upload")):
            frame_camera(self.client.camera, snap.world)  # a new scene: show all of it

    def stop(self) -> None:
        self.app.jobs.remove_view(self.playback)
        self.playback.stop()


class Workbench:
    """The app on a running ``viser.ViserServer``: the shared scenario, scene and jobs,
    and one :class:`View` per browser tab (``headless=True``: one view on the server's
    own GUI and scene instead, for scripts and tests)."""

    def __init__(self, server: Any, scenario: facade.Scenario, path: Path | None = None, *,
                 iterations: int | None = None, autorun: bool = True,
                 workspace: Workspace | None = None, headless: bool = True,
                 bench: tuple[Path, ...] = ()) -> None:
        self.server = server
        self.bench_dirs = tuple(Path(b) for b in bench)
        self.recent_notes: collections.deque[tuple[str, str]] = collections.deque(maxlen=50)
        self.workspace = workspace if workspace is not None else Workspace(facade.SCENARIO_DIR)
        server.gui.configure_theme(control_width="large", dark_mode=False)
        setup_scene(server.scene)
        self.store = ScenarioStore(scenario, path, base=self.workspace.root)
        self.renderer = SceneRenderer(server.scene, server.atomic, parts="static")
        self.renderer.floor_drag = self._on_floor_drag
        self._render_lock = threading.Lock()
        self._show(self.store.snapshot, frame=True)
        self.jobs = Jobs(self.store, self.notify, iterations)
        self.toasts = UploadToasts(server)
        self.views: dict[Any, View] = {}
        self._views_lock = threading.Lock()
        self.headless: View | None = None
        if headless:
            self.headless = View(self, server.gui, server.scene, None, server.atomic)
        else:
            server.on_client_connect(self._connect)
            server.on_client_disconnect(self._disconnect)
        self.store.subscribe(self._on_change)
        server.scene.on_click()(self._on_click)
        if autorun:
            self.jobs.start("both" if self.store.snapshot.world.global_planner else "run")

    # --- views ----------------------------------------------------------------------
    def _connect(self, client: Any) -> None:
        view = View(self, client.gui, client.scene, client, client.atomic)
        with self._views_lock:
            self.views[client.client_id] = view

    def _disconnect(self, client: Any) -> None:
        with self._views_lock:
            view = self.views.pop(client.client_id, None)
        if view is not None:
            view.stop()

    def view_of(self, client: Any) -> View | None:
        """The tab of ``client`` (the headless view when there is one)."""
        if self.headless is not None:
            return self.headless
        with self._views_lock:
            return self.views.get(getattr(client, "client_id", None))

    def all_views(self) -> list[View]:
        with self._views_lock:
            views = list(self.views.values())
        return ([self.headless] if self.headless is not None else []) + views

    # The headless view's panels (scripts, tests, benchmarks).
    @property
    def editor(self) -> Editor:
        assert self.headless is not None, "per-tab views: use view_of(client)"
        return self.headless.editor

    @property
    def playback(self) -> Playback:
        assert self.headless is not None, "per-tab views: use view_of(client)"
        return self.headless.playback

    @property
    def files(self) -> FilesPanel:
        assert self.headless is not None, "per-tab views: use view_of(client)"
        return self.headless.files

    @property
    def bench(self) -> BenchPanel:
        assert self.headless is not None, "per-tab views: use view_of(client)"
        return self.headless.bench

    # --- scenario changes ---------------------------------------------------------
    def _show(self, snap: Snapshot, frame: bool = False) -> None:
        world = snap.world
        try:
            lm = facade.layered_map(world)
        except Exception as exc:  # a map the core cannot build: show the plain floor
            print(f"hawheel-workbench: layered map failed: {exc}", file=sys.stderr)
            lm = None
        with self._render_lock:
            self.renderer.show_world(world, lm)
        if frame:
            frame_camera(self.server.initial_camera, world)

    def _on_change(self, snap: Snapshot, label: str) -> None:
        self.jobs.clear()
        self._show(snap, frame=label.startswith(("open", "upload", "undo")))
        for view in self.all_views():
            view.on_change(snap, label)

    def _on_click(self, event: Any) -> None:
        xy = floor_point(event.ray_origin, event.ray_direction)
        view = self.view_of(event.client)
        if xy is not None and view is not None:
            view.editor.on_floor_click(event.client, xy)

    def _on_floor_drag(self, event: Any) -> None:
        """Shift + drag on the floor: the floor point under the pointer, live (the drag
        reports the pointer on a camera-facing plane; the ray from the client's camera
        through it meets the floor there)."""
        client = event.client
        view = self.view_of(client)
        if view is None or client is None:
            return
        cam = np.asarray(client.camera.position, float)
        xy = floor_point(cam, np.asarray(event.end_position, float) - cam)
        if xy is not None:
            view.editor.show_cursor(xy, live=True)

    def notify(self, client: Any, title: str, body: str) -> None:
        """A notification for the tab that caused it (stderr when there is none)."""
        self.recent_notes.append((title, body))
        if client is None or not hasattr(client, "add_notification"):
            print(f"hawheel-workbench: {title}: {body}", file=sys.stderr)
            return
        client.add_notification(title, body or " ", auto_close_seconds=10.0, color="red")

    def stop(self) -> None:
        for view in self.all_views():
            view.stop()
        self.jobs.stop()


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hawheel-workbench",
                                 description="Human-aware wheelchair planning workbench (viser).")
    ap.add_argument("scenario", nargs="?", default=None,
                    help="scenario YAML (default: the bundled scenarios/default.yaml)")
    ap.add_argument("--host", default="127.0.0.1",
                    help="bind address (default 127.0.0.1; any other address needs the "
                         "token printed in the URL)")
    ap.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 = any free)")
    ap.add_argument("--iterations", type=int, default=None,
                    help="override the planner's iteration count")
    ap.add_argument("--no-run", action="store_true", help="do not plan and run at start")
    ap.add_argument("--workspace", default=None, metavar="DIR",
                    help="the folder the browser opens and saves scenarios in, by name "
                         "(default: the bundled scenarios folder)")
    ap.add_argument("--bench", action="append", default=[], metavar="DIR",
                    help="a `hawheel bench --out` folder to watch in the Bench tab "
                         "(repeatable; folders inside the workspace are listed anyway)")
    return ap


def _serve_forever() -> None:
    while True:
        time.sleep(3600)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    path = (facade.resolve_scenario(args.scenario) if args.scenario
            else facade.DEFAULT_SCENARIO)
    try:
        scenario = facade.load(path)
    except facade.ScenarioError as exc:
        print(f"hawheel-workbench: {path}:\n{facade.describe_error(exc)}", file=sys.stderr)
        return 2
    try:
        workspace = Workspace(args.workspace if args.workspace else facade.SCENARIO_DIR)
    except WorkspaceError as exc:
        print(f"hawheel-workbench: {exc}", file=sys.stderr)
        return 2
    bench = tuple(Path(b).expanduser() for b in args.bench)
    for b in bench:
        if not (b / "episodes.jsonl").is_file():
            print(f"hawheel-workbench: --bench {b}: no episodes.jsonl there", file=sys.stderr)
            return 2
    token = None
    if not is_loopback(args.host):
        token = new_token()
        print(f"hawheel-workbench: WARNING: --host {args.host} serves this workbench beyond "
              f"this machine; anyone with the URL below (its token) can edit scenarios and "
              f"save them in {workspace.root}", file=sys.stderr, flush=True)
    server, _guard = start_server(args.host, args.port, token)
    app = Workbench(server, scenario, Path(path), iterations=args.iterations,
                    autorun=not args.no_run, workspace=workspace, headless=False,
                    bench=bench)
    host = "127.0.0.1" if args.host in ("0.0.0.0", "::", "") else args.host
    if ":" in host:
        host = f"[{host}]"
    query = f"/?token={token}" if token else ""
    print(f"hawheel-workbench: {scenario.name or path} at "
          f"http://{host}:{server.get_port()}{query} (workspace {workspace.root})", flush=True)
    try:
        _serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
        server.stop()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
