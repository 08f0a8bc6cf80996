"""``hawheel-workbench [SCENARIO] [--port P] [--host H]``: the browser workbench.

Wires the GUI to the core through :mod:`workbench.facade`: one shared
:class:`ScenarioStore` (every tab edits the same scenario), a
:class:`SceneRenderer` (scene nodes), an :class:`Editor`, a :class:`Playback`
and a :class:`FilesPanel`. The scene is drawn at once; plan + closed loop run in
the background with a progress bar.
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
from workbench.editing import Editor, floor_point
from workbench.files import FilesPanel
from workbench.guard import is_loopback, new_token, start_server
from workbench.playback import Playback
from workbench.render import SceneRenderer, setup_scene
from workbench.store import ScenarioStore, Snapshot
from workbench.workspace import Workspace, WorkspaceError


class Workbench:
    """The app on a running ``viser.ViserServer``."""

    def __init__(self, server: Any, scenario: facade.Scenario, path: Path | None = None, *,
                 iterations: int | None = None, autorun: bool = True,
                 workspace: Workspace | None = None) -> None:
        self.server = server
        self.recent_notes: collections.deque[tuple[str, str]] = collections.deque(maxlen=50)
        self.workspace = workspace if workspace is not None else Workspace(facade.SCENARIO_DIR)
        server.gui.configure_theme(control_width="large", dark_mode=False)
        setup_scene(server.scene)
        self.store = ScenarioStore(scenario, path, base=self.workspace.root)
        self.renderer = SceneRenderer(server.scene, server.atomic)
        self._render_lock = threading.Lock()
        self._show(self.store.snapshot, frame_camera=True)
        tabs = server.gui.add_tab_group()
        with tabs.add_tab("Play", icon="player-play"):
            self.playback = Playback(server, self.store, self.renderer, self.notify,
                                     iterations=iterations)
        with tabs.add_tab("Edit", icon="pencil"):
            self.editor = Editor(server, self.store, self.renderer, self.notify)
        with tabs.add_tab("Files", icon="file"):
            self.files = FilesPanel(server, self.store, self.notify, self.workspace)
        self.store.subscribe(self._on_change)
        server.scene.on_click()(self._on_click)
        if autorun:
            self.playback.start_job("both" if self.store.snapshot.world.global_planner
                                    else "run")

    # --- scenario changes ---------------------------------------------------------
    def _show(self, snap: Snapshot, frame_camera: bool = False) -> None:
        world = snap.world
        try:
            lm = facade.layered_map(world)
        except Exception as exc:  # a map the core cannot build: show the plain floor
            print(f"hawheel-workbench: layered map failed: {exc}", file=sys.stderr)
            lm = None
        with self._render_lock:
            self.renderer.show_world(world, lm)
        if frame_camera:
            b = np.asarray(world.map.bounds, float)
            c = (b[0] + b[1]) / 2
            s = float(max(b[1] - b[0]))
            cam = self.server.initial_camera
            cam.position = (float(c[0]) + 0.1 * s, float(c[1] - 0.75 * s), float(0.9 * s))
            cam.look_at = (float(c[0]) + 0.1 * s, float(c[1]), 0.0)
            cam.up = (0.0, 0.0, 1.0)

    def _on_change(self, snap: Snapshot, label: str) -> None:
        self.playback.clear()
        self._show(snap, frame_camera=label.startswith(("open", "upload", "undo")))
        self.editor.refresh()
        self.playback.refresh()

    def _on_click(self, event: Any) -> None:
        xy = floor_point(event.ray_origin, event.ray_direction)
        if xy is not None:
            self.editor.on_floor_click(event.client, xy)

    def notify(self, client: Any, title: str, body: str) -> None:
        """A notification for the tab that caused it (stderr when there is none)."""
        self.recent_notes.append((title, body))
        if client is None:
            print(f"hawheel-workbench: {title}: {body}", file=sys.stderr)
            return
        client.add_notification(title, body or " ", auto_close_seconds=10.0, color="red")

    def stop(self) -> None:
        self.playback.stop()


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
    token = None
    if not is_loopback(args.host):
        token = new_token()
        print(f"hawheel-workbench: WARNING: --host {args.host} serves this workbench beyond "
              f"this machine; anyone with the URL below (its token) can edit scenarios and "
              f"save them in {workspace.root}", file=sys.stderr, flush=True)
    server, _guard = start_server(args.host, args.port, token)
    app = Workbench(server, scenario, Path(path), iterations=args.iterations,
                    autorun=not args.no_run, workspace=workspace)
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
