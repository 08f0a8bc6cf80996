"""Per-run metrics of a closed-loop trace (SPEC section 9; thesis 6.1's measures and more).

- Distances (``collision.py``): footprint-to-body clearance per pedestrian (negative
  on overlap), centre distance, P's signed distance to the virtual boxes (thesis
  3.2.2, ``min_p_box_distance_m``), time within Hall's intimate (0.45 m) and personal
  (1.2 m) distance.
- Kinematics of the applied commands: speed, acceleration and jerk of C; P's speed and
  per-axis acceleration (what the MPC bounds, thesis 4.4.2-4.4.3) and the speed and
  acceleration violations against ``v_max`` / ``a_max`` plus the reported slack.
- Comfort of C (planar acceleration and jerk, speed dips, cruise speed spread).
- Solver outcomes by status (``trace.StepStatus``), contacts (counted, labelled at
  fault / unseen / struck) and, with ``sim.perception``, the tracking quality (``mot.py``).

Undefined values are None, so the dict is JSON. Definitions: ``docs/internals.md``
(Run metrics).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hawheel_core import collision, lidar
from hawheel_core.geometry import distance_point_polygon
from hawheel_core.params import BODY_RADIUS_M, INTIMATE_M, PERSONAL_M
from hawheel_core.pedestrian import box_phi0, virtual_box
from hawheel_core.trace import Fault, StepStatus, Trace
from hawheel_core.vehicle import point_p
from hawheel_core.world import World

#: Relative tolerance of the speed check.
LIMIT_TOL = 1e-6
#: Absolute tolerance [m/s^2] of the acceleration check (QP accuracy ~1e-3 m/s per step).
ACC_TOL = 0.01
#: Slack [m/s] above which a step counts as having used the acceleration slack.
SLACK_EPS = 1e-4


def _f(x: Any) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


#: A speed dip is a fall of at least this much [m/s] below the recent maximum ...
DIP_FALL = 0.15
#: ... of the last this many seconds [s] ...
DIP_WINDOW_S = 3.0
#: ... that comes back to within this much [m/s] of it.
DIP_RECOVER = 0.05


def cruise_span(speed: np.ndarray) -> tuple[int, int]:
    """[first, last] step indices of cruising: from the first step at 90 % of the top
    speed to the last such step; (0, -1) for a run that never moves."""
    v = np.abs(np.asarray(speed, dtype=float))
    if len(v) == 0 or v.max() <= 0.0:
        return 0, -1
    fast = np.flatnonzero(v >= 0.9 * v.max())
    return int(fast[0]), int(fast[-1])


def speed_dips(speed: np.ndarray, tau: float, fall: float = DIP_FALL,
               window_s: float = DIP_WINDOW_S, recover: float = DIP_RECOVER) -> int:
    """Speed dips while cruising (module docstring)."""
    v = np.abs(np.asarray(speed, dtype=float))
    a, b = cruise_span(v)
    w = max(1, int(round(window_s / tau)))
    dips, ref = 0, None
    for k in range(a, b + 1):
        top = float(v[max(a, k - w):k + 1].max())
        if ref is None and top - v[k] >= fall:
            ref = top
        elif ref is not None and v[k] >= ref - recover:
            dips, ref = dips + 1, None
    return dips


def planar_kinematics(pose: np.ndarray, speed: np.ndarray, tau: float,
                      start_speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """C's planar acceleration (K, 2) [m/s^2] and jerk (K-1, 2) [m/s^3] (module doc)."""
    pose = np.asarray(pose, dtype=float).reshape(-1, 3)
    v = np.asarray(speed, dtype=float)
    if len(v) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    vel = v[:, None] * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=1)
    v0 = start_speed * np.array([np.cos(pose[0, 2]), np.sin(pose[0, 2])])
    acc = np.diff(np.vstack([v0, vel]), axis=0) / tau
    return acc, np.diff(acc, axis=0) / tau


def _count(status: np.ndarray, which: StepStatus) -> int:
    return int(np.sum(np.asarray(status) == int(which)))


def pedestrian_clearance(trace: Trace, world: World) -> tuple[np.ndarray, np.ndarray]:
    """Per step the smallest footprint-to-body-edge clearance and C-to-centre distance
    (K,) [m]; inf where no pedestrian is present."""
    k = len(trace.t)
    clear = np.full(k, np.inf)
    centre = np.full(k, np.inf)
    if trace.ped_pos.size == 0:
        return clear, centre
    vp = world.robot.vehicle
    for i in range(k):
        p = trace.ped_pos[i]
        ok = np.all(np.isfinite(p), axis=1)
        if not np.any(ok):
            continue
        clear[i] = collision.disc_clearance(trace.pose[i], vp, p[ok], BODY_RADIUS_M).min()
        centre[i] = np.linalg.norm(p[ok] - trace.pose[i, :2], axis=1).min()
    return clear, centre


def p_box_distance(trace: Trace, world: World) -> np.ndarray:
    """Per step the smallest signed distance (K,) [m] from P to a pedestrian's virtual
    box (negative inside); inf where no pedestrian is present."""
    mp = world.mpc
    k = len(trace.t)
    out = np.full(k, np.inf)
    if trace.ped_pos.size == 0:
        return out
    for i in range(k):
        p = point_p(trace.pose[i], mp.eps)
        for pos, vel in zip(trace.ped_pos[i], trace.ped_vel[i], strict=True):
            if not np.all(np.isfinite(pos)):
                continue
            v = np.nan_to_num(vel)
            box = virtual_box(pos, mp.ped_radius, mp.ped_sides,
                              box_phi0(v, pos, p, mp.v_still))
            d = float(distance_point_polygon(p[None], box, signed=True)[0])
            out[i] = min(out[i], d)
    return out


def _geometric_contacts(trace: Trace, world: World) -> int:
    """Contact starts found at the logged steps (pedestrians, obstacles, walls)."""
    vp = world.robot.vehicle
    geom = collision.Geometry.of(tuple(world.map.walls), world.map.obstacles)
    prev: set[tuple[str, int]] = set()
    starts = 0
    j = len(trace.ped_ids)
    for i in range(len(trace.t)):
        ped = trace.ped_pos[i] if trace.ped_pos.size else np.zeros((j, 2))
        now = {(h.kind.value, h.index) for h in geom.contacts_at(trace.pose[i], vp, ped)}
        starts += len(now - prev)
        prev = now
    return starts


def _mx(a: np.ndarray) -> float | None:
    return _f(np.max(a)) if len(a) else 0.0


def _rms(a: np.ndarray) -> float | None:
    return _f(np.sqrt(np.mean(a * a))) if len(a) else 0.0


def contact_metrics(trace: Trace, world: World) -> dict[str, Any]:
    """Contact counts (sub-step contacts, else the logged steps' rising edges), their
    at-fault / unseen / struck labels (``collision.fault_of``; ``*_at_fault_any``: at
    fault or unseen, the chair moving towards the other one whatever their history)
    and the contacts themselves."""
    collisions = max(len(trace.contacts), _geometric_contacts(trace, world))
    n = {f: sum(1 for c in trace.contacts if c.fault is f) for f in Fault}
    any_fault = n[Fault.AT_FAULT] + n[Fault.UNSEEN]
    return {
        "collisions": int(collisions),
        "collision": bool(collisions > 0),
        "collisions_at_fault": int(n[Fault.AT_FAULT]),
        "collisions_unseen": int(n[Fault.UNSEEN]),
        "collisions_at_fault_any": int(any_fault),
        "collisions_struck": int(n[Fault.STRUCK]),
        "collision_at_fault": bool(n[Fault.AT_FAULT] > 0),
        "collision_unseen": bool(n[Fault.UNSEEN] > 0),
        "collision_at_fault_any": bool(any_fault > 0),
        "collision_struck": bool(n[Fault.STRUCK] > 0),
        "contacts": [c.record() for c in trace.contacts],
    }


def clearance_metrics(trace: Trace, world: World) -> dict[str, Any]:
    """Least clearances to people (footprint, centre, P to the virtual boxes) and walls,
    and the time within Hall's intimate and personal distances."""
    tau = float(world.mpc.tau)
    clear, centre = pedestrian_clearance(trace, world)
    pbox = p_box_distance(trace, world)
    walls = tuple(np.asarray(w, float) for w in world.map.walls)
    segs = lidar.walls_to_segments(walls)
    wall_cl = min((collision.footprint_wall_clearance(trace.pose[i], world.robot.vehicle,
                                                       segs, walls)
                   for i in range(len(trace.t))), default=float("inf"))
    has_peds = bool(np.any(np.isfinite(clear)))
    return {
        "min_pedestrian_distance_m": _f(clear.min()) if has_peds else None,
        "min_pedestrian_center_distance_m": _f(centre.min()) if has_peds else None,
        "min_p_box_distance_m": _f(pbox.min()) if has_peds else None,
        "min_wall_distance_m": _f(wall_cl),
        "intimate_space_time_s": _f(tau * np.sum(clear < INTIMATE_M)),
        "personal_space_time_s": _f(tau * np.sum(clear < PERSONAL_M)),
    }


def motion_metrics(trace: Trace, world: World) -> dict[str, Any]:
    """Time to goal, path length, speed, acceleration and jerk of C and of P, comfort,
    and the speed / acceleration violations against the MPC's limits."""
    mp = world.mpc
    tau = float(mp.tau)
    k = len(trace.t)
    speed = np.abs(np.asarray(trace.speed, dtype=float))
    accel = np.asarray(trace.accel, dtype=float)
    jerk = np.diff(accel) / tau
    ua = np.asarray(trace.u_applied, dtype=float).reshape(-1, 2)
    p_speed = np.linalg.norm(ua, axis=1) if len(ua) else speed
    if len(ua) >= 2:
        p_acc_axis = np.abs(np.diff(ua, axis=0)).max(axis=1) / tau
        p_acc_norm = np.linalg.norm(np.diff(ua, axis=0), axis=1) / tau
        cmd = np.asarray(trace.u, dtype=float).reshape(-1, 2)
        cmd_acc_axis = np.abs(cmd[1:] - ua[:-1]).max(axis=1) / tau
    else:
        p_acc_axis = p_acc_norm = cmd_acc_axis = np.zeros(0)
    sl = np.zeros(len(p_acc_axis))
    acc_slack = np.asarray(trace.acc_slack, dtype=float)
    if len(acc_slack) == k and k >= 2:
        sl = np.clip(np.nan_to_num(np.abs(acc_slack[1:]), nan=0.0), 0.0, mp.dv_sl_max)
    slack_used = sl > SLACK_EPS
    allowed = mp.a_max + sl / tau + ACC_TOL
    # issue 14 comfort: C's planar acceleration and jerk, speed dips while cruising
    acc_c, jerk_c = planar_kinematics(trace.pose, trace.speed, tau, float(world.robot.speed))
    c0, c1 = cruise_span(speed)
    pos = np.asarray(trace.pose, dtype=float)[:, :2]
    path = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum()) if k >= 2 else 0.0
    return {
        "time_to_goal_s": _f(trace.t[-1]) if trace.reached and k else None,
        "path_length_m": _f(path),
        "max_speed_mps": _mx(speed),
        "max_speed_p_mps": _mx(p_speed),
        "max_accel_mps2": _mx(np.abs(accel)),
        "rms_accel": _rms(accel),
        "max_accel_p_axis_mps2": _mx(p_acc_axis),
        "max_accel_p_mps2": _mx(p_acc_norm),
        "max_accel_cmd_axis_mps2": _mx(cmd_acc_axis),
        "max_jerk": _mx(np.abs(jerk)),
        "rms_jerk": _rms(jerk),
        "planar_accel_peak_mps2": _mx(np.hypot(*acc_c.T)) if len(acc_c) else 0.0,
        "planar_accel_rms_mps2": _rms(np.hypot(*acc_c.T)) if len(acc_c) else 0.0,
        "jerk_c_peak_mps3": _mx(np.hypot(*jerk_c.T)) if len(jerk_c) else 0.0,
        "jerk_c_rms_mps3": _rms(np.hypot(*jerk_c.T)) if len(jerk_c) else 0.0,
        "speed_dips": speed_dips(speed, tau),
        "speed_std_cruise_mps": _f(np.std(speed[c0:c1 + 1])) if c1 >= c0 else None,
        "speed_violation_steps": int(np.sum(p_speed > mp.v_max * (1.0 + LIMIT_TOL))),
        "accel_violation_steps": int(np.sum(cmd_acc_axis > allowed)),
        "accel_slack_steps": int(np.sum(slack_used)),
    }


def solver_metrics(trace: Trace) -> dict[str, Any]:
    """Steps by MPC status (``trace.StepStatus``) and the MPC step times [ms]."""
    status = np.asarray(trace.status)
    ms = np.asarray(trace.solve_ms, dtype=float)
    violation = _count(status, StepStatus.VIOLATION)
    failed = _count(status, StepStatus.FAILED)
    return {
        "slack_steps": _count(status, StepStatus.SLACK),
        "violation_steps": violation,
        "failed_steps": failed,
        "infeasible_steps": violation + failed,
        "mpc_step_ms_median": _f(np.median(ms)) if len(ms) else None,
        "mpc_step_ms_p99": _f(np.percentile(ms, 99)) if len(ms) else None,
        "mpc_step_ms_max": _f(np.max(ms)) if len(ms) else None,
    }


def compute_metrics(trace: Trace, world: World) -> dict[str, Any]:
    """The metrics dict of one run (module docstring for the definitions): the run, then
    :func:`contact_metrics`, :func:`clearance_metrics`, :func:`motion_metrics`,
    :func:`solver_metrics` and, with ``sim.perception``, the tracking quality."""
    k = len(trace.t)
    contacts = contact_metrics(trace, world)
    out = {
        "scenario": world.name,
        "seed": int(trace.seed),
        "steps": k,
        "duration_s": _f(k * float(world.mpc.tau)),
        "success": bool(trace.reached and contacts["collisions"] == 0),
        "reached": bool(trace.reached),
        **contacts,
        **clearance_metrics(trace, world),
        **motion_metrics(trace, world),
        **solver_metrics(trace),
    }
    if world.sim.perception:  # tracking quality against the ground truth (mot.py)
        from hawheel_core import mot
        out["perception"] = mot.perception_metrics(trace, world)
    return out


__all__ = ["ACC_TOL", "DIP_FALL", "LIMIT_TOL", "SLACK_EPS", "compute_metrics", "cruise_span",
           "planar_kinematics", "speed_dips", "p_box_distance",
           "pedestrian_clearance"]
