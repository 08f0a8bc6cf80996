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


class ScenarioStore:
    def __init__(self, scenario: facade.Scenario, path: Path | None = None,
                 text: str | None = None) -> None:
        self.lock = threading.RLock()
        self._undo: list[tuple[Snapshot, str]] = []
        self._listeners: list[Listener] = []
        data = facade.to_data(scenario)
        if text is None and path is not None:
            text = facade.read_text(path)
        self._snap = Snapshot(scenario, data, self._world(scenario, path), path, 0, text)

    @staticmethod
    def _world(scenario: facade.Scenario, path: Path | None) -> World:
        return facade.to_world(scenario, path.parent if path is not None else None)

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
                label: str, text: str | None) -> Snapshot:
        old = self._snap
        self._undo.append((old, label))
        del self._undo[:-MAX_UNDO]
        self._snap = Snapshot(scenario, facade.to_data(scenario), world, path, old.version + 1,
                              text)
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
            world = self._world(scenario, self._snap.path)
            return self._commit(scenario, world, self._snap.path, label, self._snap.text)

    def replace(self, scenario: facade.Scenario, path: Path | None, label: str,
                text: str | None = None) -> Snapshot:
        """Switch to another scenario (open, upload; ``text``: what it was read from);
        undoable like an edit."""
        with self.lock:
            world = self._world(scenario, path if path is not None else self._snap.path)
            return self._commit(scenario, world, path if path is not None else self._snap.path,
                                label, text)

    def undo(self) -> str | None:
        """Go back one state; returns the label undone, or None if there is nothing."""
        with self.lock:
            if not self._undo:
                return None
            snap, label = self._undo.pop()
            self._snap = Snapshot(snap.scenario, snap.data, snap.world, snap.path,
                                  self._snap.version + 1, snap.text)
            self._notify(f"undo {label}")
            return label

    @property
    def undo_depth(self) -> int:
        return len(self._undo)

    def set_path(self, path: Path, text: str | None = None) -> None:
        """Record where the scenario now lives (after a save: ``text`` is what was written)."""
        with self.lock:
            s = self._snap
            self._snap = Snapshot(s.scenario, s.data, s.world, path, s.version,
                                  s.text if text is None else text)
