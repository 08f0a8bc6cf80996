"""Per-episode benchmark metrics and their aggregation (docs/benchmark.md has the sources).

- outcome: ``success``, ``collision`` (footprint against a body disc or a wall; labelled
  at fault, unseen or struck, ``collision.fault_of``), ``timeout`` (CrowdNav, Chen et al. 2019);
  ``time_to_goal_s``, ``collision_speed``, ``path_length_m``;
- surface-to-surface clearance: ``min_dist_m`` and the shares of steps within Hall's
  intimate (0.45 m) and personal (1.2 m) zones and CrowdNav's 0.2 m discomfort distance;
- C's planar acceleration and jerk, peak and RMS (Francis et al. 2023);
- P's speed violations beyond ``v_max`` + ``SPEED_TOL`` (thesis 4.4.2), infeasible MPC
  steps, MPC step time median and p99.

Aggregation: the mean and a 95 % percentile-bootstrap interval (2000 resamples, fixed
generator) over the episodes where the metric is defined. Formulas:
``docs/internals.md`` (Benchmark metrics).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hawheel_core.params import BODY_RADIUS_M, INTIMATE_M, PERSONAL_M
from hawheel_core.trace import Fault

DISCOMFORT_M = 0.2
#: Search-or-MPC planners (opt-in: the receding search's motion, the MPC's when none is
#: clear; ``oracle/receding.py``'s ``SEARCH_PLANNERS``; ``search_guided``: the search's
#: motion guides the MPC, ``oracle/guided.py``'s ``GUIDED_PLANNERS``).
SEARCH_MPC_PLANNERS = ("search_mpc", "search_mpc_strict", "search_mpc_smooth", "search_guided")
#: Planners whose traces carry the MPC's step time and status (search or MPC: both).
TIMED_PLANNERS = ("mpc", *SEARCH_MPC_PLANNERS)
#: Per-episode outcome shares (0 or 1; an errored episode counts 0 in each).
OUTCOME_SHARES = ("success", "collision", "collision_at_fault", "collision_unseen",
                  "collision_at_fault_any", "collision_struck", "timeout")
SPEED_TOL = 1e-3
INFEASIBLE = ("violation", "failed")

#: Metrics of the table, in order: (key, label, unit, scale).
TABLE_METRICS: tuple[tuple[str, str, str, float], ...] = (
    ("success", "success", "%", 100.0),
    ("collision", "collision", "%", 100.0),
    ("collision_at_fault", "collision, chair at fault", "%", 100.0),
    ("collision_unseen", "collision, other just appeared", "%", 100.0),
    ("collision_at_fault_any", "collision, chair moving (any history)", "%", 100.0),
    ("collision_struck", "collision, chair struck", "%", 100.0),
    ("timeout", "timeout", "%", 100.0),
    ("time_to_goal_s", "time to goal", "s", 1.0),
    ("path_length_m", "path length", "m", 1.0),
    ("min_dist_m", "min. distance", "m", 1.0),
    ("intimate_space_frac", "intimate-space time", "%", 100.0),
    ("personal_space_frac", "personal-space time", "%", 100.0),
    ("discomfort_frac", "discomfort freq.", "%", 100.0),
    ("accel_peak", "peak accel.", "m/s²", 1.0),
    ("accel_rms", "RMS accel.", "m/s²", 1.0),
    ("jerk_peak", "peak jerk", "m/s³", 1.0),
    ("jerk_rms", "RMS jerk", "m/s³", 1.0),
    ("solve_ms_p99", "MPC p99 step", "ms", 1.0),
)


def clearances(pose: np.ndarray, ped_pos: np.ndarray, length: float, width: float,
               offset: float = 0.0, body: float = BODY_RADIUS_M) -> np.ndarray:
    """Surface clearance (K, J) [m] between the footprint at poses (K, 3) and bodies (K, J, 2)."""
    pose = np.asarray(pose, dtype=float)
    c = np.cos(pose[:, 2])[:, None]
    s = np.sin(pose[:, 2])[:, None]
    d = np.asarray(ped_pos, dtype=float) - pose[:, None, :2]
    lx = c * d[..., 0] + s * d[..., 1] - offset
    ly = -s * d[..., 0] + c * d[..., 1]
    dx = np.maximum(np.abs(lx) - length / 2.0, 0.0)
    dy = np.maximum(np.abs(ly) - width / 2.0, 0.0)
    return np.hypot(dx, dy) - body


def _nanmin_rows(g: np.ndarray) -> np.ndarray:
    out = np.full(g.shape[0], np.inf)
    if g.shape[1]:
        with np.errstate(invalid="ignore"):
            m = np.where(np.isnan(g), np.inf, g).min(axis=1)
        out = m
    return out


def trace_metrics(t: np.ndarray, pose: np.ndarray, speed: np.ndarray, omega: np.ndarray,
                  ped_pos: np.ndarray, *, outcome: str, end_t: float, length: float,
                  width: float, offset: float = 0.0, start_speed: float = 0.0,
                  v_max: float = 0.7, eps: float = 0.2, solve_ms: np.ndarray | None = None,
                  status: np.ndarray | None = None, status_names: tuple[str, ...] = ()
                  ) -> dict[str, float]:
    """The metrics of one episode from its arrays (module docstring)."""
    t = np.asarray(t, dtype=float)
    pose = np.asarray(pose, dtype=float).reshape(-1, 3)
    speed = np.asarray(speed, dtype=float)
    omega = np.asarray(omega, dtype=float)
    k = len(t)
    m: dict[str, float] = {
        "success": float(outcome == "success"),
        "collision": float(outcome == "collision"),
        "timeout": float(outcome == "timeout"),
        "time_to_goal_s": float(end_t) if outcome == "success" else math.nan,
        "episode_s": float(end_t),
        "collision_speed": float(abs(speed[-1])) if outcome == "collision" and k else math.nan,
    }
    m["path_length_m"] = float(np.sum(np.hypot(*np.diff(pose[:, :2], axis=0).T))) if k else 0.0
    m |= _proxemics(pose, ped_pos, length, width, offset)
    m |= _comfort(t, pose, speed, omega, start_speed, v_max, eps)
    m |= _solver(solve_ms, status, status_names)
    return m


def _proxemics(pose: np.ndarray, ped_pos: np.ndarray, length: float, width: float,
               offset: float) -> dict[str, float]:
    """The least clearance to a pedestrian and the share of steps inside each of Hall's
    zones (``clearances``)."""
    if not (len(pose) and np.asarray(ped_pos).size):
        return {"min_dist_m": math.nan, "intimate_space_frac": 0.0,
                "personal_space_frac": 0.0, "discomfort_frac": 0.0}
    gmin = _nanmin_rows(clearances(pose, ped_pos, length, width, offset))
    finite = np.isfinite(gmin)
    return {"min_dist_m": float(gmin[finite].min()) if finite.any() else math.nan,
            "intimate_space_frac": float(np.mean(gmin < INTIMATE_M)),
            "personal_space_frac": float(np.mean(gmin < PERSONAL_M)),
            "discomfort_frac": float(np.mean(gmin < DISCOMFORT_M))}


def _comfort(t: np.ndarray, pose: np.ndarray, speed: np.ndarray, omega: np.ndarray,
             start_speed: float, v_max: float, eps: float) -> dict[str, float]:
    """Peak and RMS acceleration and jerk of the chair's velocity (from ``start_speed``)
    and the share of steps where P's speed exceeds ``v_max``. A last row less than a
    control step after the one before is the loop's contact state (``sim.py``: the pose
    where a sub-step touched, with the step's command): it holds no new command, so it
    is left out of the acceleration and jerk."""
    k = len(t)
    keys = ("accel_peak", "accel_rms", "jerk_peak", "jerk_rms", "speed_violation_frac")
    if not k:
        return dict.fromkeys(keys, 0.0)
    m: dict[str, float] = {}
    if k > 2 and t[-1] - t[-2] < 0.999 * float(np.median(np.diff(t[:-1]))):
        t, pose, speed, omega, k = t[:-1], pose[:-1], speed[:-1], omega[:-1], k - 1
    vel = speed[:, None] * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
    v_start = start_speed * np.array([math.cos(pose[0, 2]), math.sin(pose[0, 2])])
    dt = np.diff(np.r_[t[0] - (t[1] - t[0] if k > 1 else 0.2), t])
    dt = np.maximum(dt, 1e-9)
    acc = np.diff(np.vstack([v_start, vel]), axis=0) / dt[:, None]
    an = np.hypot(acc[:, 0], acc[:, 1])
    m["accel_peak"] = float(an.max())
    m["accel_rms"] = float(np.sqrt(np.mean(an**2)))
    if k > 1:
        jerk = np.diff(acc, axis=0) / dt[1:, None]
        jn = np.hypot(jerk[:, 0], jerk[:, 1])
        m["jerk_peak"] = float(jn.max())
        m["jerk_rms"] = float(np.sqrt(np.mean(jn**2)))
    else:
        m["jerk_peak"] = m["jerk_rms"] = 0.0
    p_speed = np.sqrt(speed**2 + (eps * omega) ** 2)
    m["speed_violation_frac"] = float(np.mean(p_speed > v_max + SPEED_TOL))
    return m


def _solver(solve_ms: np.ndarray | None, status: np.ndarray | None,
            status_names: tuple[str, ...]) -> dict[str, float]:
    """Median and p99 step time and the count of infeasible steps."""
    ms = np.asarray(solve_ms if solve_ms is not None else [], dtype=float)
    ms = ms[np.isfinite(ms)]
    bad = [i for i, n in enumerate(status_names) if n in INFEASIBLE]
    st = np.asarray(status if status is not None else [], dtype=int)
    return {"solve_ms_median": float(np.median(ms)) if ms.size else math.nan,
            "solve_ms_p99": float(np.percentile(ms, 99)) if ms.size else math.nan,
            "infeasible_steps": float(np.isin(st, bad).sum()) if bad else 0.0}


def episode_metrics(ep: Any) -> dict[str, float]:
    """Metrics of a :class:`~hawheel_core.bench.episode.Episode`."""
    tr, w = ep.trace, ep.scene.world
    vp = w.robot.vehicle
    is_mpc = ep.planner in TIMED_PLANNERS
    m = trace_metrics(
        tr.t, tr.pose, tr.speed, tr.omega, tr.ped_pos, outcome=ep.outcome, end_t=ep.end_t,
        length=vp.length, width=vp.width, offset=vp.footprint_offset,
        start_speed=w.robot.speed, v_max=w.mpc.v_max, eps=w.mpc.eps,
        solve_ms=tr.solve_ms if is_mpc else None, status=tr.status if is_mpc else None,
        status_names=ep.status_names)
    m |= fault_shares(tr.contacts)
    if is_mpc and len(tr.guard) == len(tr.t):  # steps the footprint-sweep guard changed
        m["guard_steps"] = float(np.count_nonzero(tr.guard))
    return m


def fault_shares(contacts: tuple) -> dict[str, float]:
    """An episode's collision by its worst label (at fault, else unseen, else struck:
    the three add up to ``collision``) and ``collision_at_fault_any`` (at fault or
    unseen: the rule before unseen existed, the chair moving towards the other one)."""
    faults = {c.fault for c in contacts}
    fault, unseen = Fault.AT_FAULT in faults, Fault.UNSEEN in faults
    return {"collision_at_fault": float(fault),
            "collision_unseen": float(unseen and not fault),
            "collision_at_fault_any": float(fault or unseen),
            "collision_struck": float(Fault.STRUCK in faults and not (fault or unseen))}


def contact_records(tr: Any) -> list[dict[str, Any]]:
    """The trace's contacts as JSON objects (episodes.jsonl)."""
    return [c.record() for c in tr.contacts]


def bootstrap_ci(x: np.ndarray, n_boot: int = 2000, level: float = 0.95,
                 seed: int = 0) -> tuple[float, float, float, int]:
    """(mean, low, high, n) of the finite values of x; NaNs when there are none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(x.mean())
    if n == 1:
        return mean, mean, mean, 1
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    means = x[idx].mean(axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    return mean, float(lo), float(hi), n
