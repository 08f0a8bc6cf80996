"""ETH/UCY pedestrian windows for the benchmark (Pellegrini et al. 2009; Lerner et al. 2007).

Data: ``t,ped_id,x,y`` CSVs at 2.5 Hz in each scene's own metric frame (see the data
directory's SOURCE.md; ``eth.csv`` is the original BIWI annotation with its true 0.4 s
step). A window is the *densest minute* of a scene: the 60 s interval whose mean
number of pedestrians present (a track is present between its first and last sample)
on a 0.4 s grid is largest. Its *main flow* is the principal axis of the pedestrians'
finite-difference velocities inside it (the eigenvector of ``sum v v^T`` with the
largest eigenvalue) and its *centre* the median of the positions sampled in it.

Files are read with the simulator's loader ``hawheel_core.datasets.load_scene`` (a
minimal private reader, :func:`read_csv`, stands in when it is missing or fails).
"""

from __future__ import annotations

import csv
import functools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Scenes of the benchmark, in the order seeds cycle through them.
SCENES = ("eth", "hotel", "univ", "univ_students001", "zara1", "zara2")
WINDOW_S = 60.0
GRID_S = 0.4


def data_dir() -> Path:
    """The pedestrian data directory (``HAWHEEL_PEDESTRIANS`` overrides
    ``datasets.data_dir``: the shipped copy or ``HAWHEEL_PEDESTRIAN_DATA``)."""
    from hawheel_core.datasets import data_dir as shipped

    env = os.environ.get("HAWHEEL_PEDESTRIANS")
    return Path(env) if env else shipped()


@dataclass(frozen=True)
class Tracks:
    """All tracks of one scene, rows sorted by (id, t)."""

    t: np.ndarray
    """Sample times (n,) [s]."""
    ids: np.ndarray
    """Pedestrian ids (n,) int."""
    xy: np.ndarray
    """Positions (n, 2) [m]."""


@dataclass(frozen=True)
class Window:
    """The densest minute of a scene."""

    scene: str
    t0: float
    """Start [s] in the file's time."""
    t1: float
    """End [s]."""
    mean_count: float
    """Mean number of pedestrians present on the 0.4 s grid."""
    centre: np.ndarray
    """Median position (2,) [m] in the window."""
    flow: np.ndarray
    """Unit main-flow axis (2,)."""


def read_csv(path: Path) -> Tracks:
    """Read a ``t,ped_id,x,y`` CSV (header required); ValueError naming the line if bad."""
    rows: list[tuple[float, int, float, float]] = []
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or [h.strip() for h in header[:4]] != ["t", "ped_id", "x", "y"]:
            raise ValueError(f"{path}: expected the header t,ped_id,x,y")
        for line, r in enumerate(reader, start=2):
            try:
                rows.append((float(r[0]), int(float(r[1])), float(r[2]), float(r[3])))
            except (ValueError, IndexError) as exc:
                raise ValueError(f"{path}:{line}: bad row {r!r}") from exc
    a = np.array(rows, dtype=float).reshape(-1, 4)
    order = np.lexsort((a[:, 0], a[:, 1]))
    a = a[order]
    return Tracks(t=a[:, 0], ids=a[:, 1].astype(int), xy=a[:, 2:4])


@functools.lru_cache(maxsize=16)
def load_scene(scene: str) -> Tracks:
    """Tracks of a scene (cached per process): the simulator's loader
    (``hawheel_core.datasets.load_scene``) when it is there, else :func:`read_csv`."""
    path = data_dir() / f"{scene}.csv"
    if not path.exists():
        raise FileNotFoundError(f"pedestrian data not found: {path} (set HAWHEEL_PEDESTRIANS)")
    try:
        from hawheel_core import datasets
    except ImportError:
        return read_csv(path)
    try:
        sc = datasets.load_scene(str(path))
        t = np.asarray(sc.t, dtype=float)
        ids = np.asarray(sc.ped_id).astype(int)
        xy = np.stack([np.asarray(sc.x, dtype=float), np.asarray(sc.y, dtype=float)], axis=1)
    except (AttributeError, TypeError, ValueError):
        return read_csv(path)
    order = np.lexsort((t, ids))
    return Tracks(t=t[order], ids=ids[order], xy=xy[order])


def track_bounds(tr: Tracks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pedestrian: ids (p,), first and last sample times (p,) [s]."""
    uid, start = np.unique(tr.ids, return_index=True)
    end = np.r_[start[1:], len(tr.ids)] - 1
    return uid, tr.t[start], tr.t[end]


def densest_window(tr: Tracks, scene: str, length: float = WINDOW_S) -> Window:
    """The ``length`` s window with the most pedestrians present on average."""
    _, first, last = track_bounds(tr)
    grid = np.arange(tr.t.min(), tr.t.max() + 1e-9, GRID_S)
    counts = np.sum((first[None, :] <= grid[:, None] + 1e-9)
                    & (last[None, :] >= grid[:, None] - 1e-9), axis=1).astype(float)
    w = max(1, int(round(length / GRID_S)))
    if len(grid) <= w:
        i0, mean = 0, float(counts.mean())
    else:
        c = np.convolve(counts, np.ones(w) / w, mode="valid")
        i0 = int(np.argmax(c))
        mean = float(c[i0])
    t0 = float(grid[i0])
    t1 = t0 + length
    inside = (tr.t >= t0) & (tr.t <= t1)
    centre = np.median(tr.xy[inside], axis=0)
    same = (tr.ids[1:] == tr.ids[:-1]) & inside[1:] & inside[:-1]
    dt = np.diff(tr.t)[same]
    v = np.diff(tr.xy, axis=0)[same] / np.maximum(dt, 1e-6)[:, None]
    if len(v):
        evals, evecs = np.linalg.eigh(v.T @ v)
        flow = evecs[:, int(np.argmax(evals))]
    else:
        flow = np.array([1.0, 0.0])
    if flow[0] < 0 or (flow[0] == 0 and flow[1] < 0):
        flow = -flow
    return Window(scene=scene, t0=t0, t1=t1, mean_count=mean, centre=centre, flow=flow)


@functools.lru_cache(maxsize=16)
def scene_window(scene: str) -> Window:
    """The densest minute of a scene (cached)."""
    return densest_window(load_scene(scene), scene)


def positions_at(tr: Tracks, t: float) -> np.ndarray:
    """Positions (q, 2) [m] of the pedestrians present at time t (linear interpolation)."""
    uid, first, last = track_bounds(tr)
    out = []
    for pid in uid[(first <= t) & (last >= t)]:
        sel = tr.ids == pid
        out.append([np.interp(t, tr.t[sel], tr.xy[sel, 0]), np.interp(t, tr.t[sel], tr.xy[sel, 1])])
    return np.array(out, dtype=float).reshape(-1, 2)


def tracks_between(tr: Tracks, t0: float, t1: float) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(id, t (n,), xy (n, 2)) of every track overlapping [t0, t1], one sample of margin."""
    out = []
    uid, first, last = track_bounds(tr)
    for pid in uid[(last >= t0) & (first <= t1)]:
        sel = np.flatnonzero(tr.ids == pid)
        ts = tr.t[sel]
        lo = max(0, int(np.searchsorted(ts, t0, side="right")) - 1)
        hi = min(len(ts), int(np.searchsorted(ts, t1, side="left")) + 1)
        if hi - lo >= 1:
            out.append((int(pid), ts[lo:hi].copy(), tr.xy[sel[lo:hi]].copy()))
    return out
