"""The one scenario every browser tab shares: data, validated model, world, undo.

An edit is a function on a deep copy of the scenario data (a dict). It is
committed only if the result validates (``facade.validate``) and converts
(``facade.to_world``); otherwise :class:`ScenarioError` propagates and nothing
changes. Edits, undo and replacements are serialised by one re-entrant lock, and
listeners run under it, so every tab sees the same order of states.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hawheel_core.world import World
from workbench import facade

Listener = Callable[["Snapshot", str], None]
MAX_UNDO = 100


@dataclass(frozen=True)
class Snapshot:
    """One committed state."""

    scenario: facade.Scenario
    data: dict
    world: World
    path: Path | None
    version: int
    text: str | None = None
    """The YAML text the scenario came from (file, upload, last save): the template
    whose comments and layout a save or download keeps. Edits keep it."""
    base: Path | None = None
    """The folder the scenario's relative file references resolve in (its file's
    folder; for an upload, the workspace)."""


class ScenarioStore:
    def __init__(self, scenario: facade.Scenario, path: Path | None = None,
                 text: str | None = None, base: Path | None = None) -> None:
        self.lock = threading.RLock()
        self._undo: list[tuple[Snapshot, str]] = []
        self._redo: list[tuple[Snapshot, str]] = []
        self._listeners: list[Listener] = []
        data = facade.to_data(scenario)
        if text is None and path is not None:
            text = facade.read_text(path)
        base = path.parent if path is not None else base
        self._snap = Snapshot(scenario, data, self._world(scenario, base), path, 0, text, base)

    @staticmethod
    def _world(scenario: facade.Scenario, base: Path | None) -> World:
        return facade.to_world(scenario, base)

    @property
    def snapshot(self) -> Snapshot:
        return self._snap

    def data(self) -> dict:
        """A deep copy of the current data (safe to mutate)."""
        with self.lock:
            return copy.deepcopy(self._snap.data)

    def subscribe(self, fn: Listener) -> None:
        with self.lock:
            self._listeners.append(fn)

    def _commit(self, scenario: facade.Scenario, world: World, path: Path | None,
                label: str, text: str | None, base: Path | None) -> Snapshot:
        old = self._snap
        self._undo.append((old, label))
        del self._undo[:-MAX_UNDO]
        self._redo.clear()  # a new edit ends the redo history
        self._snap = Snapshot(scenario, facade.to_data(scenario), world, path, old.version + 1,
                              text, base)
        self._notify(label)
        return self._snap

    def _notify(self, label: str) -> None:
        for fn in list(self._listeners):
            fn(self._snap, label)

    def edit(self, label: str, change: Callable[[dict], None]) -> Snapshot:
        """Apply ``change`` to a copy of the data; commit if valid, else raise (no change)."""
        with self.lock:
            data = copy.deepcopy(self._snap.data)
            change(data)
            scenario = facade.validate(data)
            s = self._snap
            world = self._world(scenario, s.base)
            return self._commit(scenario, world, s.path, label, s.text, s.base)

    def replace(self, scenario: facade.Scenario, path: Path | None, label: str,
                text: str | None = None, base: Path | None = None) -> Snapshot:
        """Switch to another scenario (open: ``path`` is its file; upload: ``path``
        None, relative references resolve in ``base``; ``text``: what it was read
        from); undoable like an edit."""
        with self.lock:
            base = path.parent if path is not None else (base or self._snap.base)
            world = self._world(scenario, base)
            return self._commit(scenario, world, path, label, text, base)

    def undo(self) -> str | None:
        """Go back one state; returns the label undone, or None if there is nothing."""
        with self.lock:
            if not self._undo:
                return None
            snap, label = self._undo.pop()
            self._redo.append((self._snap, label))
            self._restore(snap)
            self._notify(f"undo {label}")
            return label

    def redo(self) -> str | None:
        """Apply again the last undone change; returns its label, or None."""
        with self.lock:
            if not self._redo:
                return None
            snap, label = self._redo.pop()
            self._undo.append((self._snap, label))
            self._restore(snap)
            self._notify(f"redo {label}")
            return label

    def _restore(self, snap: Snapshot) -> None:
        self._snap = Snapshot(snap.scenario, snap.data, snap.world, snap.path,
                              self._snap.version + 1, snap.text, snap.base)

    @property
    def redo_depth(self) -> int:
        return len(self._redo)

    @property
    def undo_depth(self) -> int:
        return len(self._undo)

    def set_path(self, path: Path, text: str | None = None) -> None:
        """Record where the scenario now lives (after a save: ``text`` is what was written)."""
        with self.lock:
            s = self._snap
            self._snap = Snapshot(s.scenario, s.data, s.world, path, s.version,
                                  s.text if text is None else text, s.base)
