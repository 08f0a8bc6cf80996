"""Bench tab: open a ``hawheel bench`` output folder, list its episodes, play one.

The folders offered are the ones the server lists: each ``--bench DIR`` and every
folder under the workspace holding a regular ``episodes.jsonl`` (no symlink
followed, names checked like :mod:`workbench.workspace`'s); a browser only picks one
of those options (:func:`workbench.inputs.guard_choice`). Playing an episode
rebuilds it from its record (``facade.episode_run``: suite, seed, planner through
``sim.simulate``), opens its world as the shared scenario (undoable, like Open) and
publishes its trace to every tab's playback. Under each ``worst_<planner>.png`` a
button plays that plot's first episode.
"""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path
from typing import Any

from workbench import facade
from workbench.inputs import choice_value, guard_choice
from workbench.jobs import Jobs
from workbench.store import ScenarioStore
from workbench.workspace import _PART, Workspace

NONE = "-"
ALL = "all"
SORTS = ("clearance", "worst", "seed")
MAX_DEPTH = 3
MAX_LISTED_EPISODES = 500


def _is_regular(p: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(p).st_mode)
    except OSError:
        return False


def bench_folders(workspace: Workspace, extra: list[Path] | tuple[Path, ...] = ()) -> dict[str,
                                                                                          Path]:
    """``{name: folder}`` of the bench output folders a browser may open: ``extra``
    (``--bench DIR``, named ``bench:DIRNAME``) and the workspace's folders (up to
    ``MAX_DEPTH`` deep, relative names) holding a regular ``episodes.jsonl``."""
    out: dict[str, Path] = {}
    for d in extra:
        d = Path(d).resolve()
        if _is_regular(d / "episodes.jsonl"):
            out[f"bench:{d.name}"] = d
    root = workspace.root
    for dirpath, dirnames, _files in os.walk(root, followlinks=False):
        rel = Path(dirpath).relative_to(root)
        depth = len(rel.parts)
        dirnames[:] = sorted(d for d in dirnames if _PART.match(d)) if depth < MAX_DEPTH else []
        if depth and _is_regular(Path(dirpath) / "episodes.jsonl"):
            out[rel.as_posix()] = Path(dirpath)
    return out


def episode_label(rec: dict) -> str:
    md = rec.get("min_dist_m")
    clear = f"{float(md):.2f} m" if isinstance(md, int | float) else "no people"
    return f"{rec['planner']} seed {rec['seed']}: {rec.get('outcome', '?')}, clearance {clear}"


def episodes_markdown(rows: list[dict], limit: int = 15) -> str:
    if not rows:
        return "No episodes."
    lines = ["| planner | seed | outcome | clearance [m] |", "|---|---|---|---|"]
    for r in rows[:limit]:
        md = r.get("min_dist_m")
        clear = f"{float(md):.3f}" if isinstance(md, int | float) else "–"
        lines.append(f"| {r['planner']} | {r['seed']} | {r.get('outcome', '?')} | {clear} |")
    if len(rows) > limit:
        lines.append(f"\n... {len(rows) - limit} more (pick them below)")
    return "\n".join(lines)


class BenchPanel:
    """One tab's Bench panel (its folder, filter, sort and choice are its own)."""

    def __init__(self, gui: Any, store: ScenarioStore, jobs: Jobs, notify: Any,
                 workspace: Workspace, extra: tuple[Path, ...] = ()) -> None:
        self.gui, self.store, self.jobs, self.notify = gui, store, jobs, notify
        self.ws, self.extra = workspace, tuple(extra)
        self.folders = bench_folders(workspace, self.extra)
        self.records: list[dict] = []
        self.rows: list[dict] = []
        self.folder: Path | None = None
        self._worst: list[Any] = []
        self._thread: threading.Thread | None = None
        names = tuple(self.folders) or (NONE,)
        self.choice = guard_choice(gui.add_dropdown("Bench folder", names), notify)
        self.open_btn = gui.add_button("Open bench folder", icon="folder-open")
        self.open_btn.on_click(lambda e: self.open(choice_value(self.choice), e.client))
        self.outcome = guard_choice(gui.add_dropdown("Outcome", (ALL, *facade.OUTCOMES)),
                                    notify)
        self.sort = guard_choice(gui.add_dropdown("Sort by", SORTS), notify)
        self.outcome.on_update(lambda _e: self.refresh())
        self.sort.on_update(lambda _e: self.refresh())
        self.episode = guard_choice(gui.add_dropdown("Episode", (NONE,)), notify)
        self.play_btn = gui.add_button("Play episode", icon="player-play")
        self.play_btn.on_click(lambda e: self.play_choice(e.client))
        self.table = gui.add_markdown("No bench folder open.")
        self.worst_box = gui.add_folder("Worst episodes")

    # --- wiring ------------------------------------------------------------------------
    def open(self, name: str | None, client: Any = None) -> bool:
        folder = self.folders.get(name or "")
        if folder is None:
            self.notify(client, "Bench", f"{name!r} is not one of the bench folders")
            return False
        try:
            self.records = facade.load_episodes(folder)
        except (OSError, ValueError) as exc:
            self.notify(client, "Bench folder refused", str(exc))
            return False
        self.folder = folder
        self.refresh()
        self._show_worst(folder)
        return True

    def refresh(self) -> None:
        outcome = choice_value(self.outcome, ALL)
        self.rows = facade.list_episodes(self.records, None if outcome == ALL else outcome,
                                         sort=choice_value(self.sort, "clearance") or "clearance")
        self.table.content = episodes_markdown(self.rows)
        labels = tuple(episode_label(r) for r in self.rows[:MAX_LISTED_EPISODES]) or (NONE,)
        self.episode.options = labels
        self.episode.value = labels[0]

    def _show_worst(self, folder: Path) -> None:
        import numpy as np
        from PIL import Image

        for h in self._worst:
            h.remove()
        self._worst = []
        planners = sorted({str(r["planner"]) for r in self.records})
        with self.worst_box:
            for planner in planners:
                png = folder / f"worst_{planner}.png"
                if _is_regular(png):
                    try:
                        img = np.asarray(Image.open(png).convert("RGB"))
                        self._worst.append(self.gui.add_image(img, label=png.name))
                    except OSError:
                        pass
                # shown once its callback is in: a click on a button the browser already
                # has but the server has no handler for yet would be lost
                btn = self.gui.add_button(f"Play worst {planner} episode", visible=False)
                btn.on_click(lambda e, p=planner: self.play_worst(p, e.client))
                btn.visible = True
                self._worst.append(btn)

    def play_choice(self, client: Any = None, wait: bool = False) -> bool:
        value = choice_value(self.episode)
        labels = tuple(self.episode.options)
        if value is None or value == NONE or value not in labels:
            self.notify(client, "Bench", "no episode chosen")
            return False
        return self.play(self.rows[labels.index(value)], client, wait)

    def play_worst(self, planner: str, client: Any = None, wait: bool = False) -> bool:
        rec = facade.worst_episode(self.records, planner)
        if rec is None:
            self.notify(client, "Bench", f"no {planner} episode")
            return False
        return self.play(rec, client, wait)

    def play(self, rec: dict, client: Any = None, wait: bool = False) -> bool:
        """Rebuild ``rec`` in a thread, open its world, publish its trace."""
        if self._thread is not None and self._thread.is_alive():
            self.notify(client, "Bench", "an episode is being rebuilt; wait for it")
            return False
        self.table.content = f"Rebuilding {episode_label(rec)} ..."
        self._thread = threading.Thread(target=self._rebuild, args=(rec, client), daemon=True)
        self._thread.start()
        if wait:
            self._thread.join()
        return True

    def _rebuild(self, rec: dict, client: Any) -> None:
        try:
            world, trace, m = facade.episode_run(rec)
            desc = f"hawheel bench {rec['suite']} seed {rec['seed']}, chair {rec['planner']}"
            scenario = facade.world_scenario(world, desc)
            snap = self.store.replace(scenario, None, f"open bench episode {episode_label(rec)}",
                                      base=self.ws.root)
            self.jobs.publish_trace(trace, m, snap.version)
            self.table.content = f"Playing {episode_label(rec)}.\n\n" + episodes_markdown(self.rows)
        except Exception as exc:  # noqa: BLE001 - the tab says why, the app stays up
            self.notify(client, "Bench episode failed", facade.describe_error(exc))
            self.table.content = episodes_markdown(self.rows)
