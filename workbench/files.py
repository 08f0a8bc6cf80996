"""Files: open a bundled scenario, upload / download YAML, save to disk atomically.

Uploads are size-capped (``facade.MAX_UPLOAD_BYTES``) and parsed by the scenario
edge (``yaml.safe_load`` semantics, full validation); on any error the message is
shown (notification + markdown) and the current scenario stays as it was.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from workbench import facade
from workbench.store import ScenarioStore


class FilesPanel:
    def __init__(self, server: Any, store: ScenarioStore, notify: Any) -> None:
        self.server, self.store, self.notify = server, store, notify
        gui = server.gui
        names = tuple(facade.list_scenarios()) or ("-",)
        cur = store.snapshot.path
        initial = names[0]
        if cur is not None:
            try:
                rel = str(cur.resolve().relative_to(facade.SCENARIO_DIR.resolve()))
                initial = rel if rel in names else initial
            except ValueError:
                pass
        self.choice = gui.add_dropdown("Scenario", names, initial_value=initial)
        self.open_btn = gui.add_button("Open", icon="folder-open")
        self.open_btn.on_click(self._open)
        self.upload = gui.add_upload_button("Upload YAML", icon="upload",
                                            mime_type=".yaml,.yml")
        self.upload.on_upload(self._on_upload)
        self.download_btn = gui.add_button("Download YAML", icon="download")
        self.download_btn.on_click(self._download)
        self.save_path = gui.add_text("Save to", str(cur) if cur is not None else "scenario.yaml")
        self.save_btn = gui.add_button("Save", icon="device-floppy")
        self.save_btn.on_click(self._save)
        self.message = gui.add_markdown("")

    def _error(self, client: Any, title: str, exc: BaseException) -> None:
        text = facade.describe_error(exc)
        self.message.content = f"**{title}**\n\n```\n{text}\n```"
        self.notify(client, title, text)

    def open_path(self, path: Path, client: Any = None) -> bool:
        try:
            sc = facade.load(path)
            self.store.replace(sc, path, f"open {path.name}", facade.read_text(path))
        except Exception as exc:
            self._error(client, f"Cannot open {path}", exc)
            return False
        self.save_path.value = str(path)
        self.message.content = f"Opened `{path}`."
        return True

    def _open(self, event: Any) -> None:
        if self.choice.value != "-":
            self.open_path(facade.SCENARIO_DIR / self.choice.value, event.client)

    def upload_bytes(self, name: str, content: bytes, client: Any = None) -> bool:
        """Validate an uploaded file; switch to it only if it is a valid scenario."""
        try:
            sc = facade.parse(content, source=name or "<upload>")
            text = content.decode("utf-8-sig") if isinstance(content, bytes) else content
            self.store.replace(sc, None, f"upload {name}", text)
        except Exception as exc:
            self._error(client, f"Upload rejected: {name}", exc)
            return False
        self.message.content = f"Loaded upload `{name}`."
        return True

    def _on_upload(self, event: Any) -> None:
        f = event.target.value
        self.upload_bytes(f.name, f.content, event.client)

    def download_text(self) -> str:
        snap = self.store.snapshot
        return facade.dump(snap.scenario, snap.text)

    def _download(self, event: Any) -> None:
        snap = self.store.snapshot
        name = (snap.path.name if snap.path is not None else "scenario.yaml")
        data = self.download_text().encode("utf-8")
        target = event.client if event.client is not None else self.server
        target.send_file_download(name, data, save_immediately=True)

    def _save(self, event: Any) -> None:
        path = Path(self.save_path.value).expanduser()
        try:
            snap = self.store.snapshot
            text = facade.save(snap.scenario, path, snap.text)
        except Exception as exc:
            self._error(event.client, f"Cannot save {path}", exc)
            return
        self.store.set_path(path, text)
        self.message.content = f"Saved `{path}`."
