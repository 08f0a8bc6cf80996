"""Multi-person tracker: constant-velocity Kalman filters, global assignment, M-of-N.

Per track ``x = [px, py, vx, vy]`` and covariance P: predict with the discrete
constant-velocity model (white acceleration, q = ``accel_std``); gate each detection by
the squared Mahalanobis distance (``gate_chi2``, ``gate_max``); assign globally
(``scipy.optimize.linear_sum_assignment`` on ``d2 + ln det S``); update in Joseph form.
Management: an unmatched detection starts a tentative track at rest; confirmation after
``confirm_m`` hits in the last ``confirm_n`` scans; a confirmed track coasts up to
``coast_s`` without a hit (``hidden_coast_s`` while someone nearer hides it) and is
dropped after ``visible_misses`` scans that saw through its predicted centre. The MPC
grows each box by the position uncertainty (thesis 3.2.2's box, SPEC section 4).

Equations: ``docs/internals.md`` (Tracker).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from hawheel_core.lidar import Scan


@dataclass(frozen=True)
class TrackerParams:
    """Tracker noise, gates and track management (module docstring)."""

    accel_std: float = 1.0
    """q: white-acceleration std [m/s^2] (0.1 .. 5)."""
    meas_std: float = 0.05
    """r: detection position std [m] (0.005 .. 0.5)."""
    birth_vel_std: float = 1.0
    """Velocity std [m/s] of a new track (0.1 .. 3)."""
    gate_chi2: float = 13.8
    """Mahalanobis gate d2 (chi-square, 2 dof; 13.8 = 99.9 %)."""
    gate_max: float = 1.2
    """Largest innovation [m] ever assigned (0.2 .. 3)."""
    confirm_m: int = 2
    """Hits needed among the last ``confirm_n`` scans to confirm (1 .. confirm_n)."""
    confirm_n: int = 3
    """Window [scans] of the M-of-N confirmation (1 .. 16)."""
    coast_s: float = 1.6
    """Longest time [s] a confirmed track coasts without a hit (0 .. 5)."""
    see_through_m: float = 0.4
    """A beam reaching this far [m] past a coasting centre saw it absent (0.1 .. 2)."""
    visible_misses: int = 2
    """Scans seen through after which a coasting track is dropped (1 .. 10)."""
    hidden_coast_s: float = 4.0
    """Longest coast [s] of a confirmed track while something nearer hides its predicted
    centre from the units (0 .. 10; never shorter than ``coast_s``)."""
    max_speed: float = 2.5
    """Track speeds are clipped to this [m/s] (0.5 .. 5)."""


@dataclass(frozen=True)
class TrackerState:
    """Every track, tentative or confirmed (n tracks)."""

    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Track ids (n,) int."""
    x: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    """States (n, 4): px, py [m], vx, vy [m/s]."""
    cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    """Covariances (n, 4, 4) [m^2, m^2/s, m^2/s^2]."""
    hits: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Hit history bits (n,): bit 0 the latest scan."""
    confirmed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Confirmed once (n,)."""
    since_hit: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Time since the last hit (n,) [s]."""
    seen_absent: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Consecutive scans that saw through the track (n,)."""
    age: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Scans since the track started (n,), 1 at its first."""
    next_id: int = 0


@dataclass(frozen=True)
class Tracks:
    """Perceived pedestrians: the confirmed tracks (m of them)."""

    ids: np.ndarray
    """Track ids (m,) int."""
    pos: np.ndarray
    """Centres (m, 2) [m]."""
    vel: np.ndarray
    """Velocities (m, 2) [m/s]."""
    pos_cov: np.ndarray
    """Position covariances (m, 2, 2) [m^2]."""
    vel_cov: np.ndarray
    """Velocity covariances (m, 2, 2) [m^2/s^2]."""

    @property
    def pos_std(self) -> np.ndarray:
        """Largest position std (m,) [m]: sqrt of the covariance's larger eigenvalue."""
        if len(self.ids) == 0:
            return np.zeros(0)
        return np.sqrt(np.linalg.eigvalsh(self.pos_cov)[:, -1])


def _bits(n: int) -> int:
    return (1 << n) - 1


def predict(st: TrackerState, dt: float, tp: TrackerParams) -> TrackerState:
    """Constant-velocity prediction of every track over dt [s]."""
    if len(st.ids) == 0:
        return st
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    q2 = tp.accel_std ** 2
    q = np.zeros((4, 4))
    q[[0, 1], [0, 1]] = q2 * dt ** 4 / 4.0
    q[[0, 1, 2, 3], [2, 3, 0, 1]] = q2 * dt ** 3 / 2.0
    q[[2, 3], [2, 3]] = q2 * dt ** 2
    x = st.x @ f.T
    cov = f @ st.cov @ f.T + q
    return TrackerState(st.ids, x, cov, st.hits, st.confirmed, st.since_hit + dt,
                        st.seen_absent, st.age, st.next_id)


def gate_costs(st: TrackerState, z: np.ndarray, tp: TrackerParams
               ) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances (n, m) and assignment costs (n, m), inf outside the gate."""
    n, m = len(st.ids), len(z)
    if n == 0 or m == 0:
        e = np.zeros((n, m))
        return e, e
    s = st.cov[:, :2, :2] + tp.meas_std ** 2 * np.eye(2)
    sinv = np.linalg.inv(s)
    y = z[None, :, :] - st.x[:, None, :2]
    d2 = np.einsum("nmi,nij,nmj->nm", y, sinv, y)
    cost = d2 + np.log(np.linalg.det(s))[:, None]
    out = (d2 > tp.gate_chi2) | (np.hypot(y[..., 0], y[..., 1]) > tp.gate_max)
    cost = np.where(out, np.inf, cost)
    return d2, cost


def assign(cost: np.ndarray) -> list[tuple[int, int]]:
    """Least-cost one-to-one (track, detection) pairs among the finite costs."""
    if cost.size == 0 or not np.isfinite(cost).any():
        return []
    big = np.nanmax(np.where(np.isfinite(cost), cost, np.nan))
    c = np.where(np.isfinite(cost), cost, abs(big) * 10.0 + 1e6)
    rows, cols = linear_sum_assignment(c)
    return [(int(i), int(k)) for i, k in zip(rows, cols, strict=True)
            if np.isfinite(cost[i, k])]


def _update(x: np.ndarray, p: np.ndarray, z: np.ndarray, r2: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Kalman updates of states (k, 4), covariances (k, 4, 4) with positions z (k, 2)."""
    s = p[:, :2, :2] + r2 * np.eye(2)
    k = p[:, :, :2] @ np.linalg.inv(s)                     # (k, 4, 2)
    x = x + np.einsum("kij,kj->ki", k, z - x[:, :2])
    a = np.broadcast_to(np.eye(4), p.shape).copy()
    a[:, :, :2] -= k
    p = a @ p @ a.transpose(0, 2, 1) + r2 * (k @ k.transpose(0, 2, 1))
    return x, 0.5 * (p + p.transpose(0, 2, 1))


def seen_through(pos: np.ndarray, scan: Scan, margin: float) -> np.ndarray:
    """Per centre (n, 2): some unit's beam towards it reaches ``margin`` beyond it."""
    return _beam_test(pos, scan, margin)[0]


def _beam_test(pos: np.ndarray, scan: Scan, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Per centre (n, 2): (some unit's beam towards it reaches ``margin`` beyond it, some
    unit's beam towards it stops ``margin`` short of it: hidden by something nearer)."""
    out = np.zeros(len(pos), dtype=bool)
    short = np.zeros(len(pos), dtype=bool)
    if len(pos) == 0:
        return out, short
    for u in range(scan.origin.shape[0]):
        ang = scan.angles[u]
        d = pos - scan.origin[u]
        dist = np.hypot(d[:, 0], d[:, 1])
        rel = np.remainder(np.arctan2(d[:, 1], d[:, 0]) - ang[0], 2.0 * np.pi)
        step = (ang[-1] - ang[0]) / max(len(ang) - 1, 1)
        i = np.rint(rel / step).astype(int)
        ok = (i >= 0) & (i < len(ang))
        r = np.where(ok, scan.ranges[u][np.clip(i, 0, len(ang) - 1)], 0.0)
        r = np.where(np.isnan(r), 0.0, r)
        out |= ok & (r > dist + margin)
        short |= ok & (r < dist - margin)
    return out, short


def step(st: TrackerState, detections: np.ndarray, dt: float,
         tp: TrackerParams | None = None, scan: Scan | None = None) -> TrackerState:
    """One scan: predict, gate, assign, update, manage (module docstring)."""
    tp = tp or TrackerParams()
    z = np.asarray(detections, dtype=float).reshape(-1, 2)
    z = z[np.all(np.isfinite(z), axis=1)]
    st = predict(st, dt, tp)
    _, cost = gate_costs(st, z, tp)
    pairs = assign(cost)
    n = len(st.ids)
    x, cov = st.x.copy(), st.cov.copy()
    hit = np.zeros(n, dtype=bool)
    used = np.zeros(len(z), dtype=bool)
    r2 = tp.meas_std ** 2
    if pairs:
        ti, di = np.array(pairs).T
        x[ti], cov[ti] = _update(x[ti], cov[ti], z[di], r2)
        hit[ti] = used[di] = True
    sp = np.hypot(x[:, 2], x[:, 3])
    fast = sp > tp.max_speed
    x[fast, 2:] *= (tp.max_speed / sp[fast])[:, None]
    window = _bits(tp.confirm_n)
    hits = ((st.hits << 1) | hit.astype(np.int64)) & window
    nhits = np.bitwise_count(hits).astype(int)
    confirmed = st.confirmed | (nhits >= tp.confirm_m)
    since = np.where(hit, 0.0, st.since_hit)
    absent = np.zeros(n, dtype=np.int64)
    hidden = np.zeros(n, dtype=bool)
    if scan is not None and n:
        through, short = _beam_test(x[:, :2], scan, tp.see_through_m)
        through &= ~hit
        hidden = ~hit & short & ~through
        absent = np.where(through, st.seen_absent + 1, 0)
    age = st.age + 1
    # a tentative track must confirm within its first confirm_n scans
    can_confirm = nhits + np.maximum(tp.confirm_n - age, 0) >= tp.confirm_m
    coast = np.where(hidden, max(tp.hidden_coast_s, tp.coast_s), tp.coast_s)
    keep = np.where(confirmed, (since <= coast + 1e-9) & (absent < tp.visible_misses),
                    hit | can_confirm)
    new = z[~used]
    nb = len(new)
    p0 = np.zeros((nb, 4, 4))
    p0[:, [0, 1], [0, 1]] = r2
    p0[:, [2, 3], [2, 3]] = tp.birth_vel_std ** 2
    return TrackerState(
        ids=np.concatenate([st.ids[keep], st.next_id + np.arange(nb)]).astype(np.int64),
        x=np.vstack([x[keep], np.hstack([new, np.zeros((nb, 2))])]),
        cov=np.concatenate([cov[keep], p0]),
        hits=np.concatenate([hits[keep], np.ones(nb, dtype=np.int64)]),
        confirmed=np.concatenate([confirmed[keep], np.full(nb, tp.confirm_m <= 1)]),
        since_hit=np.concatenate([since[keep], np.zeros(nb)]),
        seen_absent=np.concatenate([absent[keep], np.zeros(nb, dtype=np.int64)]),
        age=np.concatenate([age[keep], np.ones(nb, dtype=np.int64)]),
        next_id=st.next_id + nb,
    )


def confirmed_tracks(st: TrackerState) -> Tracks:
    """The confirmed tracks as perceived pedestrians."""
    c = st.confirmed
    return Tracks(ids=st.ids[c].copy(), pos=st.x[c, :2].copy(), vel=st.x[c, 2:].copy(),
                  pos_cov=st.cov[c][:, :2, :2].copy(), vel_cov=st.cov[c][:, 2:, 2:].copy())


__all__ = [
    "TrackerParams",
    "TrackerState",
    "Tracks",
    "assign",
    "confirmed_tracks",
    "gate_costs",
    "predict",
    "seen_through",
    "step",
]
