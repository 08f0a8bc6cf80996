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


@dataclass
class History:
    """Observed positions per person (index into the detector's arrays), the last
    ``span`` seconds of them."""

    span: float
    """How far back positions are kept [s]."""
    t: list[float] = field(default_factory=list)
    """Observation times [s], oldest first."""
    pos: list[np.ndarray] = field(default_factory=list)
    """Positions (m, 2) [m] seen at each time (NaN: not seen)."""

    def observe(self, t: float, ped_pos: np.ndarray) -> None:
        """Record the positions ``ped_pos`` (m, 2) seen at ``t`` [s]."""
        self.t.append(float(t))
        self.pos.append(np.array(ped_pos, dtype=float).reshape(-1, 2))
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


__all__ = ["History", "Prediction", "blend_velocity", "predict", "predict_people"]
