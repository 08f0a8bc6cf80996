"""Files: open and save scenarios by name inside the workspace, upload / download YAML.

Every name a browser sends goes through :class:`workbench.workspace.Workspace`
(no absolute path, no ``..``, no symlink, regular files only) and the scenario
selector keeps only one of its own options (:func:`workbench.inputs.guard_choice`).
Saving writes atomically (the scenario edge's ``save_scenario``); it replaces an
existing file without asking only when that file is the one the scenario was
opened from or last saved to and is not bundled with hawheel; anything else asks
for a confirmation first. The save target follows Open and Upload. Uploads are
size-capped and parsed by the scenario edge; a refused upload changes nothing.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

from workbench import facade
from workbench.inputs import choice_value, guard_choice
from workbench.store import ScenarioStore
from workbench.workspace import Workspace, WorkspaceError

NO_FILES = "-"


def error_markdown(title: str, text: str) -> str:
    """A refusal as wrapping markdown (a code block would run off the panel's right)."""
    def esc(line: str) -> str:
        return "".join("\\" + c if c in "\\`*_[]<>#|" else c for c in line)

    return "\n".join([f"**{esc(title)}**", ""] + [f"- {esc(ln)}" for ln in text.splitlines()])


class UploadToasts:
    """viser's upload button shows its own green "File uploaded successfully" toast
    (id ``upload-<transfer uuid>``) whatever the server makes of the file; for a refused
    upload it is hidden again, so only the red refusal stays (issue 18 item 9). The
    transfer ids are read from viser's FileTransferStartUpload messages."""

    def __init__(self, server: Any) -> None:
        from viser import _messages

        self._last: dict[Any, str] = {}
        self._remove = _messages.RemoveNotificationMessage
        server._websock_server.register_handler(_messages.FileTransferStartUpload,
                                                self._started)

    def _started(self, client_id: Any, message: Any) -> None:
        self._last[client_id] = str(message.transfer_uuid)

    def hide_success(self, client: Any) -> None:
        uuid = self._last.get(getattr(client, "client_id", None))
        conn = getattr(client, "_websock_connection", None)
        if uuid is None or conn is None:
            return

        def hide() -> None:
            for _ in range(3):  # the toast turns green after the last part's ack
                conn.queue_message(self._remove(f"upload-{uuid}"))
                time.sleep(0.4)

        threading.Thread(target=hide, daemon=True).start()


class FilesPanel:
    def __init__(self, server: Any, store: ScenarioStore, notify: Any, workspace: Workspace,
                 gui: Any = None, toasts: UploadToasts | None = None) -> None:
        self.server, self.store, self.notify, self.ws = server, store, notify, workspace
        self.toasts = toasts
        gui = gui if gui is not None else server.gui
        self.gui = gui
        names = tuple(workspace.names()) or (NO_FILES,)
        own = workspace.name_of(store.snapshot.path)
        self.choice = gui.add_dropdown("Scenario", names,
                                       initial_value=own if own in names else names[0])
        guard_choice(self.choice, notify)
        self.open_btn = gui.add_button("Open", icon="folder-open")
        self.open_btn.on_click(self._open)
        self.upload = gui.add_upload_button("Upload YAML", icon="upload",
                                            mime_type=".yaml,.yml")
        self.upload.on_upload(self._on_upload)
        self._ros_image: tuple[str, bytes] | None = None
        self.ros_image_btn = gui.add_upload_button("ROS map: 1. image (PGM)", icon="photo",
                                                   mime_type=".pgm,.pnm")
        self.ros_image_btn.on_upload(
            lambda e: self.take_ros_image(e.target.value.name, e.target.value.content))
        self.ros_yaml_btn = gui.add_upload_button("ROS map: 2. YAML, import", icon="map",
                                                  mime_type=".yaml,.yml")
        self.ros_yaml_btn.on_upload(lambda e: self.import_ros_map(
            e.target.value.name, e.target.value.content, e.client))
        self.download_btn = gui.add_button("Download YAML", icon="download")
        self.download_btn.on_click(self._download)
        self.save_name = gui.add_text("Save as", self._default_target())
        self.save_btn = gui.add_button("Save", icon="device-floppy")
        self.save_btn.on_click(lambda e: self.save(self.save_name.value, e.client))
        self.where = gui.add_markdown(f"Workspace: `{workspace.root}`")
        self.message = gui.add_markdown("")

    # --- helpers --------------------------------------------------------------------
    def _default_target(self) -> str:
        """The scenario's own file when it may be replaced, else a free name."""
        snap = self.store.snapshot
        own = self.ws.name_of(snap.path)
        if own is not None and own not in self.ws.bundled:
            return own
        stem = snap.path.stem if snap.path is not None else "my_scene"
        return self.ws.free_name(f"{stem}-copy" if own is not None else stem)

    def _relist(self) -> None:
        names = tuple(self.ws.names()) or (NO_FILES,)
        own = self.ws.name_of(self.store.snapshot.path)
        self.choice.options = names
        if own in names:
            self.choice.value = own

    def _error(self, client: Any, title: str, exc: BaseException) -> None:
        text = facade.describe_error(exc)
        self.message.content = error_markdown(title, text)
        self.notify(client, title, text)

    # --- open / upload / download ------------------------------------------------------
    def open_name(self, name: str, client: Any = None) -> bool:
        """Open the workspace scenario ``name``; False (and a message) if refused."""
        try:
            entry = self.ws.existing(name)
            sc = facade.load(entry.path)
            self.store.replace(sc, entry.path, f"open {entry.name}", facade.read_text(entry.path))
        except (WorkspaceError, facade.ScenarioError, OSError) as exc:
            self._error(client, f"Cannot open {name}", exc)
            return False
        self.save_name.value = entry.name
        self.message.content = f"Opened `{entry.name}`."
        return True

    def open_path(self, path: Path, client: Any = None) -> bool:
        """Open a file by path: only a workspace scenario (tests, command line)."""
        name = self.ws.name_of(path)
        if name is None:
            self._error(client, f"Cannot open {path}",
                        WorkspaceError("not a scenario file inside the workspace"))
            return False
        return self.open_name(name, client)

    def _open(self, event: Any) -> None:
        name = choice_value(self.choice)
        if name is None or name == NO_FILES:
            self.notify(event.client, "Nothing to open", "Pick a scenario of the workspace.")
            return
        self.open_name(name, event.client)

    def upload_bytes(self, name: str, content: bytes, client: Any = None) -> bool:
        """Validate an uploaded file; switch to it only if it is a valid scenario."""
        try:
            sc = facade.parse(content, source=Path(str(name)).name or "<upload>")
            text = content.decode("utf-8-sig") if isinstance(content, bytes) else content
            self.store.replace(sc, None, f"upload {name}", text, base=self.ws.root)
        except Exception as exc:
            if self.toasts is not None:
                self.toasts.hide_success(client)
            self._error(client, f"Upload rejected: {name}", exc)
            return False
        try:  # the save target follows the upload (its own name, made safe)
            target = self.ws.check_name(Path(str(name)).name)
        except WorkspaceError:
            target = self.ws.free_name(Path(str(name)).stem or "upload")
        self.save_name.value = target
        self.message.content = f"Loaded upload `{Path(str(name)).name}` (not saved yet)."
        return True

    def _on_upload(self, event: Any) -> None:
        f = event.target.value
        self.upload_bytes(f.name, f.content, event.client)

    def take_ros_image(self, name: str, content: bytes) -> None:
        """Keep an uploaded ROS map image for the YAML that follows it."""
        self._ros_image = (str(name), bytes(content))
        self.message.content = (f"ROS map image `{Path(str(name)).name}` received: now upload "
                                "its YAML.")

    def import_ros_map(self, name: str, content: bytes, client: Any = None) -> bool:
        """Import a ROS map (the image uploaded before, then its YAML) into the current
        scenario: both are written to ``maps/`` in the workspace, ``map.ros_map`` points at
        them and ``map.bounds`` becomes the map's extent. Refused: nothing changes."""
        if self._ros_image is None:
            self.notify(client, "ROS map import", "Upload the map's image (PGM) first.")
            return False
        snap = self.store.snapshot
        base = Path(snap.base) if snap.base is not None else self.ws.root
        try:
            path, extent = facade.store_ros_map(self.ws.root / "maps", name, content,
                                                self._ros_image[1])
            sc = facade.with_ros_map(snap.scenario, os.path.relpath(path, base), extent)
            self.store.replace(sc, snap.path, f"import ROS map {Path(str(name)).name}",
                               base=base)
        except Exception as exc:
            self._error(client, f"ROS map rejected: {name}", exc)
            return False
        self._ros_image = None
        self.message.content = (f"Imported ROS map `maps/{path.name}`: its walls are in the "
                                "scenario (not saved yet).")
        return True

    def download_text(self) -> str:
        snap = self.store.snapshot
        return facade.dump(snap.scenario, snap.text)

    def _download(self, event: Any) -> None:
        snap = self.store.snapshot
        name = (snap.path.name if snap.path is not None else "scenario.yaml")
        data = self.download_text().encode("utf-8")
        target = event.client if event.client is not None else self.server
        target.send_file_download(name, data, save_immediately=True)

    # --- save --------------------------------------------------------------------------
    def needs_confirmation(self, name: str) -> str | None:
        """Why saving to ``name`` must be confirmed first, or None."""
        entry = self.ws.entry(name)
        if not entry.exists:
            return None
        if entry.bundled:
            return f"`{entry.name}` is a scenario bundled with hawheel."
        if entry.path != self.store.snapshot.path:
            return f"`{entry.name}` exists and is not the file this scenario came from."
        return None

    def save(self, name: str, client: Any = None, confirmed: bool = False) -> bool:
        """Save the scenario as workspace file ``name``; False if refused or pending a
        confirmation (asked in a dialog of the client that clicked)."""
        try:
            entry = self.ws.entry(name)
            why = None if confirmed else self.needs_confirmation(entry.name)
        except WorkspaceError as exc:
            self._error(client, f"Cannot save {name!r}", exc)
            return False
        if why is not None:
            self.message.content = f"{why} Confirm to overwrite it."
            self._confirm(client, entry.name, why)
            return False
        try:
            entry = self.ws.entry(entry.name)  # again, just before writing
            snap = self.store.snapshot
            text = facade.save(snap.scenario, entry.path, snap.text)
        except (WorkspaceError, facade.ScenarioError, OSError) as exc:
            self._error(client, f"Cannot save {entry.name}", exc)
            return False
        self.store.set_path(entry.path, text)
        self.save_name.value = entry.name
        self._relist()
        self.message.content = f"Saved `{entry.name}` in the workspace."
        return True

    def _confirm(self, client: Any, name: str, why: str) -> None:
        if client is None:
            return
        with client.gui.add_modal("Overwrite?") as modal:
            client.gui.add_markdown(f"{why}\n\nReplace it with the current scenario?")
            yes = client.gui.add_button("Overwrite", color="red")
            no = client.gui.add_button("Cancel")

        def overwrite(event: Any) -> None:
            modal.close()
            self.save(name, event.client, confirmed=True)

        yes.on_click(overwrite)
        no.on_click(lambda _e: modal.close())
