"""ETH/UCY loader on the real files (small windows) and on tiny synthetic CSVs."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from hawheel_core import datasets

REAL = datasets.data_dir()


def _rows(name: str) -> list[tuple[float, int, float, float]]:
    with open(REAL / f"{name}.csv", newline="") as f:
        r = csv.reader(f)
        next(r)
        return [(float(a), int(b), float(c), float(d)) for a, b, c, d in r]


def test_eth_times_exact_not_snapped():
    sc = datasets.load_scene("eth")
    rows = _rows("eth")
    assert len(sc.t) == len(rows)
    off = np.abs(sc.t / 0.4 - np.round(sc.t / 0.4)) > 1e-6
    assert off.sum() > 1000  # SOURCE.md: 7,461 rows off the 0.4 s grid
    assert set(np.round(sc.t[off], 3)) <= {round(r[0], 3) for r in rows}


def test_window_interpolates_at_the_ends_and_transforms():
    rows = _rows("eth")
    # a pedestrian with an off-grid sample: window starting between two of its samples
    by_id: dict[int, list[tuple[float, float, float]]] = {}
    for t, pid, x, y in rows:
        by_id.setdefault(pid, []).append((t, x, y))
    def off_grid(s):
        return any(abs(t / 0.4 - round(t / 0.4)) > 1e-6 for t, _, _ in s)

    pid, samples = next((p, s) for p, s in by_id.items() if len(s) > 6 and off_grid(s))
    samples.sort()
    t_a, t_b = samples[2][0], samples[3][0]
    t0 = 0.5 * (t_a + t_b)
    dur = samples[5][0] - t0 + 1e-3
    ids = datasets.track_ids_in_window("eth", t0, dur)
    tracks = datasets.tracks_in_window("eth", t0, dur)
    assert len(ids) == len(tracks) and pid in ids
    tr = tracks[ids.index(pid)]
    a = (t0 - t_a) / (t_b - t_a)
    x0 = samples[2][1] + a * (samples[3][1] - samples[2][1])
    y0 = samples[2][2] + a * (samples[3][2] - samples[2][2])
    assert tr.t[0] == 0.0
    np.testing.assert_allclose(tr.xy[0], [x0, y0], atol=1e-12)
    np.testing.assert_allclose(tr.t[1:4], [s[0] - t0 for s in samples[3:6]], atol=1e-12)
    assert np.all(np.diff(tr.t) > 0) and tr.t[-1] <= dur + 1e-9
    # rotation by 90 deg then offset
    rot = datasets.tracks_in_window("eth", t0, dur, offset=(10.0, -2.0), rotation=math.pi / 2)
    r = rot[ids.index(pid)]
    np.testing.assert_allclose(r.xy[0], [10.0 - y0, -2.0 + x0], atol=1e-9)
    np.testing.assert_array_equal(r.t, tr.t)


def test_densest_window_is_the_brute_force_maximum():
    grid, count = datasets.presence("zara1")
    rows = _rows("zara1")
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    for t, pid, _, _ in rows:
        first[pid] = min(first.get(pid, t), t)
        last[pid] = max(last.get(pid, t), t)
    for g in grid[::50]:
        assert count[list(grid).index(g)] == sum(
            1 for p in first if first[p] <= g + 1e-9 and last[p] >= g - 1e-9)
    t0 = datasets.densest_window("zara1", 20.0)
    n = int(round(20.0 / 0.4)) + 1
    sums = [count[i:i + n].sum() for i in range(len(grid) - n + 1)]
    assert count[list(grid).index(t0):][:n].sum() == max(sums)


def test_synthetic_csv_env_var_and_errors(tmp_path, monkeypatch):
    (tmp_path / "toy.csv").write_text("t,ped_id,x,y\n0.0,1,0,0\n0.4,1,1,0\n1.0,1,1,3\n"
                                      "0.8,2,5,5\n")
    monkeypatch.setenv(datasets.ENV_VAR, str(tmp_path))
    assert datasets.data_dir() == tmp_path
    sc = datasets.load_scene("toy")
    np.testing.assert_array_equal(sc.ped_id, [1, 1, 1, 2])
    tracks = datasets.tracks_in_window("toy", 0.2, 0.6)
    assert len(tracks) == 1  # pedestrian 2 has a single sample
    np.testing.assert_allclose(tracks[0].t, [0.0, 0.2, 0.6])
    np.testing.assert_allclose(tracks[0].xy, [[0.5, 0.0], [1.0, 0.0], [1.0, 2.0]])
    assert datasets.densest_window("toy", 0.4) == pytest.approx(0.4)
    with pytest.raises(FileNotFoundError, match="not found"):
        datasets.load_scene("nope")
    with pytest.raises(ValueError, match="duration"):
        datasets.tracks_in_window("toy", 0.0, 0.0)


def test_replayed_window_drives_the_simulator():
    """A densest window of zara1 dropped into a scenario: the simulator replays each track
    at its recorded positions (exact at the samples) and NaN outside it."""
    from hawheel_core import sim
    from hawheel_core.params import SimParams
    from hawheel_core.world import MapSpec, PedestrianSpec, RobotSpec, World
    from tests.test_sim import STANDIN

    t0 = datasets.densest_window("zara1", 6.0)
    tracks = datasets.tracks_in_window("zara1", t0, 6.0, offset=(-5.0, 0.0))
    assert len(tracks) >= 3
    peds = tuple(PedestrianSpec(id=f"z{i}", position=tr.xy[0], velocity=np.zeros(2),
                                behaviour="replay", track=tr) for i, tr in enumerate(tracks))
    w = World(name="zara", seed=0, map=MapSpec(bounds=np.array([[-10.0, -5.0], [15.0, 15.0]])),
              robot=RobotSpec(pose=np.array([-8.0, -4.0, 0.0])), pedestrians=peds,
              goals=(np.array([-2.0, -4.0]),), sim=SimParams(duration=6.0, lidar=False))
    trace = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    for j, tr in enumerate(tracks):
        for k, t in enumerate(trace.t):
            hit = np.flatnonzero(np.isclose(tr.t, t, atol=1e-9))
            if len(hit):
                np.testing.assert_allclose(trace.ped_pos[k, j], tr.xy[hit[0]], atol=1e-9)
            elif t < tr.t[0] - 1e-9 or t > tr.t[-1] + 1e-9:
                assert np.all(np.isnan(trace.ped_pos[k, j]))
