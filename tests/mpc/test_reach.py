"""The people filter (``mpc.reach``) against brute force on recorded dense frames of the
``univ`` scene: nobody whose predicted body can meet the chair's footprint within the
horizon is dropped."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core import collision, datasets
from hawheel_core.mpc.reach import reach_times, reach_times_fast, select_people
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle

P, VP = MpcParams(), VehicleParams()
HORIZON_S = P.horizon * P.tau


def univ_frames(n: int, spacing: float = 4.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """People present (positions (m, 2) [m], velocities (m, 2) [m/s] over the next 0.4 s)
    at ``n`` instants of the densest 60 s of ``univ``."""
    sc = datasets.load_scene("univ")
    t0 = datasets.densest_window(sc, 60.0)
    out = []
    for k in range(n):
        pos, vel = [], []
        for tr in datasets.tracks_in_window(sc, t0 + spacing * k, 2.0):
            if tr.t[0] <= 0.4 + 1e-6 and tr.t[-1] >= 0.8 - 1e-6:
                p0 = np.array([np.interp(0.4, tr.t, tr.xy[:, i]) for i in range(2)])
                p1 = np.array([np.interp(0.8, tr.t, tr.xy[:, i]) for i in range(2)])
                pos.append(p0)
                vel.append((p1 - p0) / 0.4)
        out.append((np.array(pos), np.array(vel)))
    return out


def _rollouts(pose: np.ndarray, dt: float = 0.1) -> np.ndarray:
    """Poses (R, T, 3) of chair motions within the speed limits over the horizon:
    constant (v, w) arcs, and turn-then-straight ones."""
    steps = int(round(HORIZON_S / dt))
    runs = []
    for v in (-0.1, 0.0, 0.25, 0.5, P.v_max):
        for w in (-1.0, -0.5, 0.0, 0.5, 1.0):
            for turn_steps in (steps, steps // 3):
                q, traj = pose.copy(), [pose.copy()]
                for k in range(steps):
                    q = integrate_unicycle(q, v, w if k < turn_steps else 0.0, dt)
                    traj.append(q.copy())
                runs.append(traj)
    return np.array(runs)


def _brute_force(pos, vel, pose, radius, growth, dt=0.1) -> set[int]:
    """People whose disc (radius + growth t) meets the footprint on some rollout."""
    runs = _rollouts(pose, dt)
    hit = set()
    for k in range(runs.shape[1]):
        t = k * dt
        centres = pos + vel * t
        for q in runs[:, k]:
            c = collision.disc_clearance(q, VP, centres, radius + growth * t)
            hit.update(np.flatnonzero(c <= 0.0).tolist())
    return hit


def test_reach_times_match_dense_sampling():
    rng = np.random.default_rng(3)
    pos, vel = rng.uniform(-8, 8, (4000, 2)), rng.uniform(-1.6, 1.6, (4000, 2))
    a, b = 1.0, 0.8
    t = reach_times(pos, vel, np.zeros(2), HORIZON_S, a, b)
    ts = np.linspace(0.0, HORIZON_S, 8001)
    q = pos[:, None, :] + vel[:, None, :] * ts[None, :, None]
    ok = np.hypot(q[..., 0], q[..., 1]) <= a + b * ts
    first = np.where(ok.any(axis=1), ts[np.argmax(ok, axis=1)], np.inf)
    assert np.array_equal(np.isfinite(t), ok.any(axis=1))
    fin = np.isfinite(t)
    assert np.all(np.abs(t[fin] - first[fin]) <= HORIZON_S / 8000 + 1e-9)


@pytest.mark.parametrize("frame", range(3))
def test_filter_keeps_everyone_who_can_reach_the_footprint(frame):
    pos, vel = univ_frames(3)[frame]
    assert len(pos) >= 20  # a dense frame
    radius = P.ped_radius + P.ped_margin
    centre = np.median(pos, axis=0)
    dropped_some = False
    for dx, dy, th in ((0.0, 0.0, 0.0), (1.5, -1.0, 2.0), (-2.0, 1.0, -1.2)):
        pose = np.array([centre[0] + dx, centre[1] + dy, th])
        must = _brute_force(pos, vel, pose, radius, P.ped_growth)
        kept = select_people(pos, vel, pose[:2], HORIZON_S, VP.circumradius + radius,
                             P.v_max + P.ped_growth, 10**6)
        assert must <= set(kept.tolist())
        dropped_some |= len(kept) < len(pos)
        # With the QP's bound on people: either nobody is left out, or those left out
        # reach no earlier than every one kept.
        capped = select_people(pos, vel, pose[:2], HORIZON_S, VP.circumradius + radius,
                               P.v_max + P.ped_growth, P.max_people)
        t = reach_times(pos, vel, pose[:2], HORIZON_S, VP.circumradius + radius,
                        P.v_max + P.ped_growth)
        out = np.setdiff1d(kept, capped)
        if len(out):
            assert t[out].min() >= t[capped].max()
    assert dropped_some  # the filter is not the identity on these frames


def test_the_compiled_reach_times_equal_numpy_to_the_bit():
    """``reach_times_fast`` (the QP's filter with compiled rows) gives ``reach_times``'s
    times to the bit: inside at once, reaching, never, standing, a speed equal to the
    growth bound (the linear case), and on recorded ``univ`` frames."""
    rng = np.random.default_rng(11)
    b = P.v_max + P.ped_growth
    cases = []
    for _ in range(40):
        m = int(rng.integers(0, 60))
        pos = rng.normal(scale=4.0, size=(m, 2))
        vel = rng.normal(scale=1.0, size=(m, 2))
        vel[rng.random(m) < 0.2] = 0.0
        lin = rng.random(m) < 0.2  # |v| = b: the linear case
        ang = rng.uniform(0.0, 2 * np.pi, m)
        vel[lin] = b * np.column_stack([np.cos(ang), np.sin(ang)])[lin]
        cases.append((pos, vel, rng.normal(size=2)))
    cases += [(pos, vel, np.array([7.5, 7.0])) for pos, vel in univ_frames(5)]
    hits = 0
    for pos, vel, c0 in cases:
        for a in (0.3, VP.circumradius + P.ped_radius + P.ped_margin, 2.0):
            want = reach_times(pos, vel, c0, HORIZON_S, a, b)
            got = reach_times_fast(pos, vel, c0, HORIZON_S, a, b)
            assert np.array_equal(got.view(np.int64), want.view(np.int64))
            hits += int(np.count_nonzero((want > 0.0) & np.isfinite(want)))
    assert hits > 100  # reaching later, not only at once or never
