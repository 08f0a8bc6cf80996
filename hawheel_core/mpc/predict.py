"""People's predicted motion over the horizon, from what the chair has observed (issue 15).

A person's centre moves at constant velocity (thesis 4.3.1). The velocity blends the
detector's current estimate with the person's mean velocity over the last
``mpc.predict_history`` seconds of *observed* positions (``mpc.predict_blend``: 0 the
detector's alone, 1 the history's alone), and the body's radius grows by
``mpc.predict_growth`` per second of look-ahead: the spread of the constant-velocity
error on the recorded ETH/UCY tracks (``docs/benchmark.md``, "prediction error").
Nothing here looks at the future: :class:`History` keeps positions as they were seen.

The output, :class:`Prediction`, is what the evasion's clearances take (``mpc.evade``,
``evade_kernel``): centres (M, N+1, 2) and a radius per horizon step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hawheel_core.params import BODY_RADIUS_M, MpcParams


@dataclass(frozen=True)
class Prediction:
    """People's predicted bodies over the horizon (M people, N steps)."""

    centres: np.ndarray
    """Centres (M, N+1, 2) [m] at ``k tau``, k = 0..N."""
    radius: np.ndarray
    """Body radii (N+1,) [m]: ``BODY_RADIUS_M`` plus the growth."""
    velocity: np.ndarray
    """The velocities (M, 2) [m/s] the centres move at."""
    growth_per_step: float
    """Radius growth [m] per horizon step (``predict_growth tau``)."""


#: Fastest walker [m/s] the history's frame-to-frame association allows (its gate is
#: this times the time between frames, plus ``ASSOC_SLACK_M``).
ASSOC_SPEED = 2.5
ASSOC_SLACK_M = 0.1


def associate(new: np.ndarray, old: np.ndarray, gate: float) -> np.ndarray:
    """For each of the ``new`` positions (m, 2) the row of ``old`` (n, 2) that is the same
    person (-1: none): mutual nearest neighbours within ``gate`` [m] (NaN rows match
    nothing)."""
    out = np.full(len(new), -1, dtype=np.int64)
    if not len(new) or not len(old):
        return out
    d = np.hypot(new[:, None, 0] - old[None, :, 0], new[:, None, 1] - old[None, :, 1])
    d[~np.isfinite(d)] = np.inf
    j = np.argmin(d, axis=1)
    i = np.arange(len(new))
    ok = (np.argmin(d, axis=0)[j] == i) & (d[i, j] <= gate)
    out[ok] = j[ok]
    return out


@dataclass
class History:
    """Observed positions per person, the last ``span`` seconds of them, kept in the
    newest frame's order: each new frame is associated with the previous one
    (:func:`associate`: the detector's arrays hold whoever is seen, so a person's index
    changes as others come and go)."""

    span: float
    """How far back positions are kept [s]."""
    t: list[float] = field(default_factory=list)
    """Observation times [s], oldest first."""
    pos: list[np.ndarray] = field(default_factory=list)
    """Positions (m, 2) [m] seen at each time (NaN: not seen)."""

    def observe(self, t: float, ped_pos: np.ndarray) -> None:
        """Record the positions ``ped_pos`` (m, 2) seen at ``t`` [s]; the kept ones are
        re-ordered to match them (class docstring)."""
        new = np.array(ped_pos, dtype=float).reshape(-1, 2)
        if self.pos:
            last = self.pos[-1]
            same = len(last) == len(new) and bool(np.all(
                np.hypot(*(new - last).T) <= ASSOC_SLACK_M))
            if not same:  # someone came or went: follow each person
                gate = ASSOC_SPEED * max(float(t) - self.t[-1], 0.0) + ASSOC_SLACK_M
                j = associate(new, last, gate)
                ok = j >= 0
                for k, p in enumerate(self.pos):
                    q = np.full_like(new, np.nan)
                    q[ok] = p[j[ok]]
                    self.pos[k] = q
        self.t.append(float(t))
        self.pos.append(new)
        while len(self.t) > 1 and self.t[-1] - self.t[1] >= self.span - 1e-9:
            del self.t[0], self.pos[0]

    def mean_velocity(self, m: int) -> np.ndarray:
        """Each of ``m`` people's mean velocity (m, 2) [m/s] from their oldest kept
        observation to the newest (NaN where either is missing or they coincide)."""
        out = np.full((m, 2), np.nan)
        if len(self.t) < 2:
            return out
        new = self.pos[-1]
        n = min(m, len(new))
        for t0, p0 in zip(self.t[:-1], self.pos[:-1], strict=True):
            dt = self.t[-1] - t0
            k = min(n, len(p0))
            if dt <= 0.0 or k == 0:
                continue
            v = (new[:k] - p0[:k]) / dt
            fill = np.isnan(out[:k, 0]) & np.isfinite(v).all(axis=1)
            out[:k][fill] = v[fill]
        return out


def blend_velocity(detected: np.ndarray, observed: np.ndarray, blend: float) -> np.ndarray:
    """``(1 - blend) detected + blend observed`` (m, 2) [m/s]; the detector's where the
    observed one is missing (NaN)."""
    det = np.nan_to_num(np.asarray(detected, float).reshape(-1, 2))
    obs = np.asarray(observed, float).reshape(-1, 2)
    if blend <= 0.0 or not len(det):
        return det
    ok = np.isfinite(obs).all(axis=1)
    out = det.copy()
    out[ok] = (1.0 - blend) * det[ok] + blend * obs[ok]
    return out


def predict(ped_pos: np.ndarray, velocity: np.ndarray, horizon: int, tau: float,
            growth: float) -> Prediction:
    """Constant-velocity centres from ``ped_pos`` (m, 2) [m] at ``velocity`` (m, 2)
    [m/s] over ``horizon`` steps of ``tau`` [s], radius growing by ``growth`` [m/s]."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(velocity, float).reshape(-1, 2)
    t = tau * np.arange(horizon + 1)
    centres = np.ascontiguousarray(pp[:, None, :] + t[None, :, None] * pv[:, None, :])
    return Prediction(centres, BODY_RADIUS_M + growth * t, pv.copy(), growth * tau)


def predict_people(p: MpcParams, ped_pos: np.ndarray, ped_vel: np.ndarray,
                   history: History | None = None) -> Prediction:
    """The prediction the MPC uses (module docstring): the detector's ``ped_pos``,
    ``ped_vel`` (m, 2), blended with ``history``'s observed velocity when given."""
    vel = np.nan_to_num(np.asarray(ped_vel, float).reshape(-1, 2))
    if history is not None and p.predict_blend > 0.0:
        vel = blend_velocity(vel, history.mean_velocity(len(vel)), p.predict_blend)
    return predict(ped_pos, vel, p.horizon, p.tau, p.predict_growth)


def with_centres(pred: Prediction, centres: np.ndarray) -> Prediction:
    """``pred`` with its centres replaced by ``centres`` (M, N+1, 2) [m] where finite
    (a predictor plug-in's, ``Obstacles.ped_future``)."""
    c = np.asarray(centres, float)
    if c.shape != pred.centres.shape:
        raise ValueError(f"predicted centres have shape {c.shape}; expected {pred.centres.shape}")
    out = np.ascontiguousarray(np.where(np.isfinite(c), c, pred.centres))
    return Prediction(out, pred.radius, pred.velocity, pred.growth_per_step)


__all__ = ["History", "Prediction", "associate", "blend_velocity", "predict",
           "predict_people", "with_centres"]
