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


class ScenarioStore:
    def __init__(self, scenario: facade.Scenario, path: Path | None = None) -> None:
        self.lock = threading.RLock()
        self._undo: list[tuple[Snapshot, str]] = []
        self._listeners: list[Listener] = []
        data = facade.to_data(scenario)
        self._snap = Snapshot(scenario, data, self._world(scenario, path), path, 0)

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
                label: str) -> Snapshot:
        old = self._snap
        self._undo.append((old, label))
        del self._undo[:-MAX_UNDO]
        self._snap = Snapshot(scenario, facade.to_data(scenario), world, path, old.version + 1)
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
            return self._commit(scenario, world, self._snap.path, label)

    def replace(self, scenario: facade.Scenario, path: Path | None, label: str) -> Snapshot:
        """Switch to another scenario (open, upload); undoable like an edit."""
        with self.lock:
            world = self._world(scenario, path if path is not None else self._snap.path)
            return self._commit(scenario, world, path if path is not None else self._snap.path,
                                label)

    def undo(self) -> str | None:
        """Go back one state; returns the label undone, or None if there is nothing."""
        with self.lock:
            if not self._undo:
                return None
            snap, label = self._undo.pop()
            self._snap = Snapshot(snap.scenario, snap.data, snap.world, snap.path,
                                  self._snap.version + 1)
            self._notify(f"undo {label}")
            return label

    @property
    def undo_depth(self) -> int:
        return len(self._undo)

    def set_path(self, path: Path) -> None:
        with self.lock:
            s = self._snap
            self._snap = Snapshot(s.scenario, s.data, s.world, path, s.version)
