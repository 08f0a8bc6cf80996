"""Who gives way to the chair: each walker's observed reciprocal-avoidance share (issue 15).

Constant velocity (thesis 4.3.1) assumes nobody reacts to the chair; ORCA walkers take
half of every conflict they see (van den Berg et al. 2011). From what the chair observes
(never the simulator): for a walker in conflict with the chair one step before (the
chair's velocity obstacle, ``mpc.react_radius`` and ``react_horizon``, gives ORCA's
need ``u``, ``|u| >= MIN_NEED_MPS``) and calm (no conflict with another walker for
``CALM_S``), the evidence is their velocity change along ``u`` (at most ``|u|``)
against ``|u|``. Both are summed over an exponential memory (``react_window``), pooled
with the crowd's (``react_pool``); the share is their ratio in [0, 1] (ORCA ~0.5, one
who ignores the chair ~0) times the confidence ``min(1, time in conflict /
react_evidence)``; with ``react_prior`` everyone counts until that evidence is
confident they do not. ``mpc.decide`` and ``mpc.density`` ease the soft gap, box growth and
density count of those at least ``react_share``; the hard clearance stays against the
constant-velocity body. Details: docs/internals.md, "Who gives way".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hawheel_core.mpc.predict import ASSOC_SLACK_M, ASSOC_SPEED, associate
from hawheel_core.params import MpcParams

#: A conflict needs at least this relative-velocity change [m/s] to leave the chair's
#: velocity obstacle (smaller ones are no evidence either way), 0 .. 0.5.
MIN_NEED_MPS = 0.05
#: Combined radius [m] of two walkers in the velocity obstacle that tells a walker busy
#: avoiding someone else (two bodies and a margin), 0.3 .. 1.5.
WALKERS_RADIUS_M = 0.6
#: A walker's change counts only once they have been out of conflict with other walkers
#: for this long [s] (ORCA settles over a few steps after a swerve), 0 .. 3.
CALM_S = 0.6


def orca_need(rel_pos: np.ndarray, rel_vel: np.ndarray, radius: float, horizon: float
              ) -> np.ndarray:
    """ORCA's ``u`` (m, 2) [m/s] for walkers at ``rel_pos`` (m, 2) [m] from the chair
    moving at ``rel_vel`` (m, 2) [m/s] relative to it: the smallest change of the
    relative velocity that leaves the truncated velocity obstacle (combined ``radius``
    [m], ``horizon`` [s]); zero where the relative velocity is outside it (RVO2's
    agent-agent case without the collision branch: already touching gives zero)."""
    r = -np.asarray(rel_pos, float).reshape(-1, 2)  # walker -> chair, RVO2's relPos
    v = np.asarray(rel_vel, float).reshape(-1, 2)
    out = np.zeros_like(v)
    r2 = np.einsum("ij,ij->i", r, r)
    for i in np.flatnonzero(inside(r, v, radius, horizon) & (r2 > radius * radius)):
        out[i] = _leave(r[i], v[i], radius, 1.0 / horizon, float(r2[i]))
    return out


def inside(r: np.ndarray, v: np.ndarray, radius: float, horizon: float) -> np.ndarray:
    """Does relative velocity ``v`` (..., 2) [m/s] bring a walker within ``radius`` [m]
    of what lies at ``r`` (..., 2) [m] from them before ``horizon`` [s]? (...,)"""
    r = np.asarray(r, float)
    v = np.asarray(v, float)
    vv = np.einsum("...j,...j->...", v, v)
    rv = np.einsum("...j,...j->...", r, v)
    ok = vv > 1e-12
    t = np.divide(rv, vv, out=np.zeros_like(vv), where=ok)  # closest approach
    d2 = np.einsum("...j,...j->...", r, r) - t * rv
    gap = np.maximum(radius * radius - d2, 0.0)
    enter = t - np.sqrt(np.divide(gap, vv, out=np.zeros_like(vv), where=ok))
    return ok & (t > 0.0) & (d2 < radius * radius) & (enter <= horizon)


def _leave(r: np.ndarray, v: np.ndarray, radius: float, inv_t: float, r2: float
           ) -> np.ndarray:
    """RVO2's ``u`` for ``v`` inside the velocity obstacle of ``r`` (:func:`orca_need`)."""
    w = v - inv_t * r
    w2 = float(w @ w)
    dot1 = float(w @ r)
    if dot1 < 0.0 and dot1 * dot1 > radius * radius * w2:  # the cut-off circle
        wl = np.sqrt(w2)
        return (radius * inv_t - wl) * (w / wl)
    leg = np.sqrt(max(r2 - radius * radius, 0.0))
    if r[0] * w[1] - r[1] * w[0] > 0.0:  # left leg
        d = np.array([r[0] * leg - r[1] * radius, r[0] * radius + r[1] * leg]) / r2
    else:  # right leg
        d = -np.array([r[0] * leg + r[1] * radius, -r[0] * radius + r[1] * leg]) / r2
    return float(v @ d) * d - v


def _busy(pos: np.ndarray, vel: np.ndarray, rows: np.ndarray, horizon: float) -> np.ndarray:
    """Are the walkers ``rows`` (k,) of ``pos``, ``vel`` (m, 2) in conflict with another
    walker (ORCA's velocity obstacle of radius ``WALKERS_RADIUS_M``, or touching)? A
    change of their velocity then, or as the conflict ends, may be for that walker: no
    evidence."""
    if len(pos) < 2 or not len(rows):
        return np.zeros(len(rows), dtype=bool)
    r = pos[None, :, :] - pos[rows, None, :]  # walker -> other
    v = vel[rows, None, :] - vel[None, :, :]
    with np.errstate(invalid="ignore"):
        hit = inside(r, v, WALKERS_RADIUS_M, horizon) | (
            np.einsum("...j,...j->...", r, r) <= WALKERS_RADIUS_M ** 2)
    hit[np.arange(len(rows)), rows] = False
    return hit.any(axis=1)


@dataclass
class Reactions:
    """Each seen walker's evidence of giving way, in the newest frame's order."""

    window: float
    """Memory [s] of the evidence (``mpc.react_window``)."""
    _horizon: float = 5.0
    """Horizon [s] of the velocity obstacles (``mpc.react_horizon``, set by ``observe``)."""
    pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """People's positions (m, 2) [m] at the last observation."""
    vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """Their velocities (m, 2) [m/s] then."""
    chair: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))
    """C's position (2,) [m] then."""
    t: float = -np.inf
    """Time [s] of the last observation."""
    gain: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Remembered evidence (m,) [m/s]: velocity changes along ``u``."""
    need: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Remembered need (m,) [m/s]: ``|u|``."""
    seen: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Remembered time in conflict (m,) [s]."""
    calm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Time (m,) [s] since each walker was last in conflict with another walker."""

    def observe(self, p: MpcParams, t: float, ped_pos: np.ndarray, ped_vel: np.ndarray,
                chair: np.ndarray, chair_vel: np.ndarray) -> None:
        """Take the people seen at ``t`` [s] (``ped_pos``, ``ped_vel`` (m, 2)); ``chair``
        (2,) [m] is C now and ``chair_vel`` (2,) [m/s] C's velocity applied since the last
        observation (what the walkers saw)."""
        self._horizon = p.react_horizon
        pos = np.nan_to_num(np.asarray(ped_pos, float).reshape(-1, 2), nan=np.inf)
        vel = np.nan_to_num(np.asarray(ped_vel, float).reshape(-1, 2))
        m = len(pos)
        gain, need, seen = np.zeros(m), np.zeros(m), np.zeros(m)
        calm = np.zeros(m)
        dt = float(t) - self.t
        if len(self.pos) and m and 0.0 < dt <= 1.0:
            j = associate(pos, self.pos, ASSOC_SPEED * dt + ASSOC_SLACK_M)
            ok = j >= 0
            keep = np.exp(-dt / self.window)
            gain[ok], need[ok], seen[ok] = (keep * self.gain[j[ok]], keep * self.need[j[ok]],
                                            keep * self.seen[j[ok]])
            calm[ok] = np.where(_busy(self.pos, self.vel, j[ok], self._horizon)
                                | _busy(pos, vel, np.flatnonzero(ok), self._horizon),
                                0.0, self.calm[j[ok]] + dt)
            u = orca_need(self.pos[j[ok]] - self.chair, self.vel[j[ok]] - chair_vel,
                          p.react_radius, p.react_horizon)
            n = np.hypot(u[:, 0], u[:, 1])
            hit = n >= MIN_NEED_MPS
            idx = np.flatnonzero(ok)[hit]
            free = calm[idx] >= CALM_S
            idx, u, n = idx[free], u[hit][free], n[hit][free]
            dv = vel[idx] - self.vel[j[idx]]
            gain[idx] += np.clip(np.einsum("ij,ij->i", dv, u) / n, -n, n)
            need[idx] += n
            seen[idx] += dt
        self.pos, self.vel, self.chair, self.t = pos, vel, np.asarray(chair, float).copy(), t
        self.gain, self.need, self.seen, self.calm = gain, need, seen, calm

    def share(self, p: MpcParams) -> np.ndarray:
        """Each walker's share (m,) in [0, 1] of giving way (module docstring), scaled by
        the confidence of the evidence; with ``react_pool`` k each walker's evidence is
        theirs plus k times the whole crowd's (people who meet the chair alike)."""
        s, conf = self.evidence(p)
        return s * conf

    def evidence(self, p: MpcParams) -> tuple[np.ndarray, np.ndarray]:
        """Each walker's share (m,) in [0, 1] and its confidence (m,) ``min(1, time in
        conflict / react_evidence)``, both pooled (:meth:`share`)."""
        k = p.react_pool
        gain = self.gain + k * self.gain.sum()
        need = self.need + k * self.need.sum()
        seen = self.seen + k * self.seen.sum()
        s = np.zeros(len(gain))
        ok = need > 0.0
        s[ok] = np.clip(gain[ok] / need[ok], 0.0, 1.0)
        return s, np.minimum(1.0, seen / p.react_evidence)


def reacts(p: MpcParams, share: np.ndarray | None, m: int,
           conf: np.ndarray | None = None) -> np.ndarray:
    """Which of ``m`` people (m,) count as giving way: share at least ``react_share``
    (all False without an estimate); with ``react_prior`` and the (unscaled) ``share``'s
    confidence ``conf`` (m,), all but those confidently below it."""
    if share is None or p.react_share <= 0.0 or len(share) != m:
        return np.zeros(m, dtype=bool)
    if p.react_prior and conf is not None:
        return ~((np.asarray(conf) >= 1.0) & (np.asarray(share) < p.react_share))
    return np.asarray(share) >= p.react_share


__all__ = ["MIN_NEED_MPS", "Reactions", "inside", "orca_need", "reacts"]
