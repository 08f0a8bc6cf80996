"""ETH/UCY pedestrian trajectories as replay tracks (thesis 3.2's pedestrians, recorded).

The CSVs (``t,ped_id,x,y``; t [s] from the file's first frame, x, y [m] in the scene's
own frame; origin and research-use terms in ``SOURCE.md`` beside them) ship in
``<repo>/assets/pedestrians``; ``HAWHEEL_PEDESTRIAN_DATA`` names another directory.
Scenes: ``eth``, ``hotel``, ``univ``, ``univ_students001``, ``zara1``, ``zara2``. Times
are used exactly as given (``eth.csv`` has rows off the 0.4 s grid); tracks are
linearly interpolated in t.

``tracks_in_window`` keeps the samples in ``[t_start, t_start + duration]`` (adding the
interpolated positions at the window ends), shifts time to start at 0 and maps
positions by ``p' = R(rotation) p + offset``; tracks with fewer than two samples in the
window are left out.
"""

from __future__ import annotations

import io
import math
import os
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hawheel_core.fileio import read_regular_file
from hawheel_core.world import ReplayTrack

#: Scene names (CSV file stems).
SCENES = ("eth", "hotel", "univ", "univ_students001", "zara1", "zara2")
ENV_VAR = "HAWHEEL_PEDESTRIAN_DATA"


class Scene(NamedTuple):
    """One scene's rows, sorted by (ped_id, t)."""

    t: np.ndarray
    """Times (n,) [s]."""
    ped_id: np.ndarray
    """Pedestrian ids (n,) int."""
    x: np.ndarray
    """x (n,) [m]."""
    y: np.ndarray
    """y (n,) [m]."""


def data_dir() -> Path:
    """Directory of the CSVs (environment variable, else the copy shipped in ``assets``)."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env)
    return Path(__file__).resolve().parent.parent / "assets" / "pedestrians"


_CACHE: dict[str, Scene] = {}

#: Largest track CSV read [bytes] (the largest shipped scene, univ_students001, is 0.55 MB).
MAX_CSV_BYTES = 16 * 1024 * 1024


def read_tracks_csv(path: str | os.PathLike, what: str = "") -> np.ndarray:
    """Rows (m, 4) t, ped_id, x, y of a CSV with one header line; finite numbers.

    The file must be a regular file of at most MAX_CSV_BYTES. Errors are ValueError
    (``fileio.FileError`` for the file itself) naming the file, ``what`` (e.g. the
    scenario field) and the first bad line, never the file's content.
    """
    raw = read_regular_file(path, MAX_CSV_BYTES, what)
    head = f"{what}: {path}" if what else str(path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ValueError(f"{head}: not UTF-8 text (line {line})") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data"
            rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2,
                              dtype=float)
    except ValueError:
        rows = None
    if rows is not None and rows.size == 0:
        raise ValueError(f"{head}: no rows after the header line")
    if rows is None or rows.shape[1] != 4 or not np.all(np.isfinite(rows)):
        line = _first_bad_line(text)
        where = f" (line {line})" if line else ""
        raise ValueError(f"{head}: not a CSV of finite numbers t,ped_id,x,y after one "
                         f"header line{where}") from None
    return rows


def _first_bad_line(text: str) -> int | None:
    """1-based line of the first data row that is not 4 finite numbers."""
    for i, line in enumerate(text.splitlines()[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        try:
            ok = len(parts) == 4 and all(math.isfinite(float(p)) for p in parts)
        except ValueError:
            ok = False
        if not ok:
            return i
    return None


def load_scene(name: str) -> Scene:
    """Rows of a scene by name (or a path to a CSV with the same columns)."""
    path = Path(name)
    if path.suffix != ".csv":
        path = data_dir() / f"{name}.csv"
    key = str(path.resolve()) if path.exists() else str(path)
    if key in _CACHE:
        return _CACHE[key]
    if not path.exists():
        raise FileNotFoundError(
            f"pedestrian data {name!r} not found at {path} (scenes: {', '.join(SCENES)}; "
            f"set {ENV_VAR} to the folder of the CSVs)")
    raw = read_tracks_csv(path)
    order = np.lexsort((raw[:, 0], raw[:, 1]))
    raw = raw[order]
    scene = Scene(t=raw[:, 0].copy(), ped_id=raw[:, 1].astype(np.int64), x=raw[:, 2].copy(),
                  y=raw[:, 3].copy())
    for a in scene:
        a.setflags(write=False)
    _CACHE[key] = scene
    return scene


def _as_scene(scene: Scene | str) -> Scene:
    return load_scene(scene) if isinstance(scene, str) else scene


def track_ids_in_window(scene: Scene | str, t_start: float, duration: float) -> list[int]:
    """Ids of the pedestrians that :func:`tracks_in_window` returns, in the same order."""
    return [pid for pid, _ in _window(_as_scene(scene), t_start, duration)]


def _window(sc: Scene, t_start: float, duration: float) -> list[tuple[int, np.ndarray]]:
    t_end = t_start + duration
    out = []
    ids, starts = np.unique(sc.ped_id, return_index=True)
    ends = np.append(starts[1:], len(sc.ped_id))
    for pid, a, b in zip(ids, starts, ends, strict=True):
        t = sc.t[a:b]
        if t[-1] < t_start or t[0] > t_end:
            continue
        xy = np.stack([sc.x[a:b], sc.y[a:b]], axis=1)
        inside = (t >= t_start) & (t <= t_end)
        rows = [np.column_stack([t[inside], xy[inside]])]
        for te in (t_start, t_end):
            if t[0] < te < t[-1] and not np.any(np.isclose(t, te, rtol=0.0, atol=1e-9)):
                p = [np.interp(te, t, xy[:, 0]), np.interp(te, t, xy[:, 1])]
                rows.append(np.array([[te, p[0], p[1]]]))
        r = np.vstack(rows)
        r = r[np.argsort(r[:, 0], kind="stable")]
        if len(r) >= 2:
            out.append((int(pid), r))
    return out


def tracks_in_window(scene: Scene | str, t_start: float, duration: float,
                     offset: tuple[float, float] | np.ndarray = (0.0, 0.0),
                     rotation: float = 0.0) -> list[ReplayTrack]:
    """Replay tracks of the pedestrians seen in [t_start, t_start + duration] (module doc)."""
    if duration <= 0:
        raise ValueError(f"duration must be positive, got {duration}")
    c, s = np.cos(rotation), np.sin(rotation)
    rot = np.array([[c, -s], [s, c]])
    off = np.asarray(offset, dtype=float).reshape(2)
    tracks = []
    for _, r in _window(_as_scene(scene), t_start, duration):
        xy = r[:, 1:] @ rot.T + off
        t = r[:, 0] - t_start
        t.setflags(write=False)
        xy.setflags(write=False)
        tracks.append(ReplayTrack(t=t, xy=xy))
    return tracks


def presence(scene: Scene | str, step: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """Times (m,) on a ``step`` grid and the number of pedestrians present (m,) at each
    (a pedestrian is present between its first and last sample)."""
    sc = _as_scene(scene)
    grid = np.arange(sc.t.min(), sc.t.max() + step / 2, step)
    ids, starts = np.unique(sc.ped_id, return_index=True)
    ends = np.append(starts[1:], len(sc.ped_id)) - 1
    first, last = sc.t[starts], sc.t[ends]
    count = (np.searchsorted(np.sort(first), grid, side="right")
             - np.searchsorted(np.sort(last), grid, side="left"))
    return grid, count


def densest_window(scene: Scene | str, duration: float, step: float = 0.4) -> float:
    """Start time t_start [s] of the window of length ``duration`` with the largest mean
    number of pedestrians present (first such window on ties)."""
    grid, count = presence(scene, step)
    n = max(1, int(round(duration / step)) + 1)
    if n >= len(grid):
        return float(grid[0])
    c = np.concatenate([[0], np.cumsum(count)])
    sums = c[n:] - c[:-n]
    return float(grid[int(np.argmax(sums))])


__all__ = [
    "ENV_VAR",
    "SCENES",
    "Scene",
    "data_dir",
    "densest_window",
    "load_scene",
    "read_tracks_csv",
    "presence",
    "track_ids_in_window",
    "tracks_in_window",
]
