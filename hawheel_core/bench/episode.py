"""One benchmark episode: the chair (MPC or a baseline) among reactive or replayed humans.

The simulator (``sim.py``) steps constant-velocity, social-force and replayed
pedestrians; the benchmark also needs ORCA humans and baseline chairs, so it runs
this small loop with the simulator's fixed step order at the MPC period ``tau``:

1. *sense*: the true positions and velocities of the humans present;
2. *plan/control*: ``mpc`` calls ``mpc.controller.controller_step`` (then
   ``notify_applied`` with the saturated command); a baseline returns P's velocity
   ``u`` and ``(v, w) = T(theta, eps)^-1 u``;
3. saturate (``vehicle.saturate_command``) and log the state of step k;
4. *integrate*: ``substeps`` exact unicycle sub-steps; collisions are checked at each
   sub-step against the humans linearly interpolated over the step;
5. the humans step with the chair's centre and velocity (reactive ones) or are
   re-sampled from their tracks (replay).

The episode ends at the first collision (footprint rectangle against a body disc of
radius ``BODY_RADIUS_M``, or a wall), when C is within ``goal_radius`` of the goal
(success), or at ``time_limit`` (timeout), as in CrowdNav. The record is a
:class:`~hawheel_core.trace.Trace`, so the workbench can replay it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hawheel_core.agents.orca import OrcaCrowd
from hawheel_core.agents.robot import OrcaPolicy, SocialForcePolicy, StraightLinePolicy
from hawheel_core.bench.scenes import Scene
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.trace import Trace
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, integrate_unicycle, saturate_command

PLANNERS = ("mpc", "orca", "sf", "straight")


@dataclass(frozen=True)
class Episode:
    """An episode's outcome and record."""

    scene: Scene
    planner: str
    outcome: str
    """``success``, ``collision`` or ``timeout``."""
    trace: Trace
    end_t: float
    """Time [s] the episode ended (collision instant, goal or limit)."""
    status_names: tuple[str, ...] = ()


def _replay_state(scene: Scene, t: float) -> tuple[np.ndarray, np.ndarray]:
    peds = scene.world.pedestrians
    pos = np.full((len(peds), 2), np.nan)
    vel = np.full((len(peds), 2), np.nan)
    for i, p in enumerate(peds):
        tr = p.track
        if tr is None or len(tr.t) == 0 or t < tr.t[0] - 1e-9 or t > tr.t[-1] + 1e-9:
            continue
        if len(tr.t) == 1:
            pos[i], vel[i] = tr.xy[0], 0.0
            continue
        j = int(np.clip(np.searchsorted(tr.t, t, side="right") - 1, 0, len(tr.t) - 2))
        dt = tr.t[j + 1] - tr.t[j]
        a = (t - tr.t[j]) / dt if dt > 0 else 0.0
        pos[i] = tr.xy[j] + a * (tr.xy[j + 1] - tr.xy[j])
        vel[i] = (tr.xy[j + 1] - tr.xy[j]) / dt if dt > 0 else 0.0
    return pos, vel


def _make_crowd(scene: Scene, tau: float) -> Any:
    w = scene.world
    pos = np.array([p.position for p in w.pedestrians], dtype=float).reshape(-1, 2)
    vel = np.array([p.velocity for p in w.pedestrians], dtype=float).reshape(-1, 2)
    radius = w.robot.vehicle.circumradius
    if scene.humans == "orca":
        return OrcaCrowd(pos, vel, scene.human_goals, tau, walls=tuple(w.map.walls),
                         see_robot=scene.see_robot, robot_radius=radius,
                         v_pref=scene.human_v_pref)
    if scene.humans == "sf":
        from hawheel_core.agents.social_force import SocialForceCrowd

        return SocialForceCrowd(pos, vel, scene.human_goals, tau, walls=tuple(w.map.walls),
                                see_robot=scene.see_robot, robot_radius=radius,
                                v_pref=scene.human_v_pref)
    return None


def footprint_gap(pose: np.ndarray, length: float, width: float, offset: float,
                  pts: np.ndarray) -> np.ndarray:
    """Distance [m] from points to the oriented footprint (0 inside).

    ``pose`` (3,) with ``pts`` (m, 2) -> (m,); or poses (K, 3) with ``pts`` (K, m, 2) -> (K, m).
    """
    pose = np.asarray(pose, dtype=float)
    c = np.cos(pose[..., 2])[..., None]
    s = np.sin(pose[..., 2])[..., None]
    d = np.asarray(pts, dtype=float) - pose[..., None, :2]
    lx = c * d[..., 0] + s * d[..., 1] - offset
    ly = -s * d[..., 0] + c * d[..., 1]
    dx = np.maximum(np.abs(lx) - length / 2.0, 0.0)
    dy = np.maximum(np.abs(ly) - width / 2.0, 0.0)
    return np.hypot(dx, dy)


def _hits_wall(pose: np.ndarray, length: float, width: float, offset: float,
               walls: tuple[np.ndarray, ...]) -> bool:
    """Footprint overlaps a wall polygon (separating axis test, convex pieces assumed)."""
    if not walls:
        return False
    c, s = math.cos(pose[2]), math.sin(pose[2])
    ax = np.array([[c, s], [-s, c]])
    ctr = pose[:2] + offset * np.array([c, s])
    half = np.array([length / 2.0, width / 2.0])
    corners = ctr + (np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * half) @ ax
    for w in walls:
        poly = np.asarray(w, dtype=float)
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
        axes = np.vstack([ax, normals])
        sep = False
        for a in axes:
            n = np.hypot(a[0], a[1])
            if n < 1e-12:
                continue
            p1, p2 = corners @ a, poly @ a
            if p1.max() < p2.min() or p2.max() < p1.min():
                sep = True
                break
        if not sep:
            return True
    return False


def _controller_module() -> Any:
    from hawheel_core.mpc import controller

    return controller


def run_episode(scene: Scene, planner: str) -> Episode:
    """Run ``planner`` (one of ``PLANNERS``) on ``scene`` (module docstring)."""
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r}; expected one of {', '.join(PLANNERS)}")
    w = scene.world
    vp, mp = w.robot.vehicle, w.mpc
    tau, eps = float(mp.tau), float(mp.eps)
    substeps = max(1, int(w.sim.substeps))
    h = tau / substeps
    n_steps = int(math.ceil(scene.time_limit / tau - 1e-9))
    walls = tuple(np.asarray(x, dtype=float) for x in w.map.walls)
    radius = vp.circumradius
    goal = np.asarray(scene.goal, dtype=float)

    ctrl = ws = None
    policy: Any = None
    names: tuple[str, ...] = ()
    if planner == "mpc":
        ctrl = _controller_module()
        names = tuple(getattr(ctrl, "STATUS_NAMES", ()))
        wp = np.array([[goal[0], goal[1], np.nan]])
        ws = ctrl.make_controller(mp, vp, wp)
        obs = w.map.obstacles
        fixed_pos = np.array([o.position for o in obs], dtype=float).reshape(-1, 2)
        fixed_rad = np.array([o.radius for o in obs], dtype=float)
        fixed_sides = np.array([o.n_sides for o in obs], dtype=int)
    elif planner == "straight":
        policy = StraightLinePolicy(goal, mp.v_max, mp.a_max, tau)
    elif planner == "orca":
        policy = OrcaPolicy(goal, mp.v_max, mp.a_max, tau, radius, walls=walls)
    else:
        policy = SocialForcePolicy(goal, mp.v_max, mp.a_max, tau, radius, walls=walls)

    crowd = _make_crowd(scene, tau)
    j = len(w.pedestrians)
    if crowd is not None:
        ped_pos, ped_vel = crowd.positions, crowd.velocities
    else:
        ped_pos, ped_vel = _replay_state(scene, 0.0)
    pose = np.asarray(w.robot.pose, dtype=float).copy()
    speed = float(w.robot.speed)
    u_prev = fl_matrix(pose[2], eps) @ np.array([speed, 0.0])
    log: dict[str, list[Any]] = {k: [] for k in (
        "t", "pose", "speed", "omega", "u", "pred", "ped_pos", "ped_vel", "wp", "status", "ms")}
    outcome, end_t = "timeout", scene.time_limit
    events: list[tuple[float, str]] = []
    for k in range(n_steps):
        t = k * tau
        # 1. sense
        ok = np.all(np.isfinite(ped_pos), axis=1)
        sp, sv = ped_pos[ok], np.nan_to_num(ped_vel[ok])
        # 2. plan / control
        t_start = time.perf_counter()
        pred = np.zeros((1, 2))
        status, widx = 0, 0
        if ctrl is not None:
            o = ctrl.Obstacles(ped_pos=sp, ped_vel=sv, fixed_pos=fixed_pos,
                               fixed_radius=fixed_rad, fixed_sides=fixed_sides, walls=walls)
            out = ctrl.controller_step(ws, pose.copy(), speed, o)
            v_req, w_req = float(out.v), float(out.w)
            u_cmd = np.asarray(out.u, dtype=float).reshape(2)
            pred = np.asarray(out.predicted, dtype=float).reshape(-1, 2)
            status, widx = int(out.status), int(getattr(out, "waypoint_index", 0))
            ms = float(getattr(out, "solve_ms", (time.perf_counter() - t_start) * 1e3))
        else:
            p = pose[:2] + eps * np.array([math.cos(pose[2]), math.sin(pose[2])])
            u_cmd = policy.act(p, u_prev, sp, sv)
            v_req, w_req = fl_matrix_inv(pose[2], eps) @ u_cmd
            ms = (time.perf_counter() - t_start) * 1e3
        v, om = saturate_command(float(v_req), float(w_req), vp)
        if ctrl is not None:
            ctrl.notify_applied(ws, v, om, pose.copy())
        u_prev = fl_matrix(pose[2], eps) @ np.array([v, om])
        # 3. log step k
        for key, val in (("t", t), ("pose", pose.copy()), ("speed", v), ("omega", om),
                         ("u", u_cmd), ("pred", pred), ("ped_pos", ped_pos.copy()),
                         ("ped_vel", ped_vel.copy()), ("wp", widx), ("status", status),
                         ("ms", ms)):
            log[key].append(val)
        if np.hypot(*(pose[:2] - goal)) <= scene.goal_radius:
            outcome, end_t = "success", t
            events.append((t, "goal reached"))
            break
        # 4. integrate; 5. the humans move
        p0 = ped_pos.copy()
        c_vel = np.array([v * math.cos(pose[2]), v * math.sin(pose[2])])
        if crowd is not None:
            ped_pos, ped_vel = crowd.step(pose[:2].copy(), c_vel)
        else:
            ped_pos, ped_vel = _replay_state(scene, t + tau)
        hit = None
        for s in range(1, substeps + 1):
            pose = integrate_unicycle(pose, v, om, h)
            a = s / substeps
            ps = p0 + a * (ped_pos - p0)
            good = np.all(np.isfinite(ps), axis=1)
            gap = footprint_gap(pose, vp.length, vp.width, vp.footprint_offset, ps[good])
            if np.any(gap < BODY_RADIUS_M):
                ids = np.flatnonzero(good)[gap < BODY_RADIUS_M]
                hit = f"collision with {w.pedestrians[int(ids[0])].id}"
            elif _hits_wall(pose, vp.length, vp.width, vp.footprint_offset, walls):
                hit = "collision with a wall"
            if hit:
                end_t = t + s * h
                break
        speed = v
        if hit:
            outcome = "collision"
            events.append((end_t, hit))
            # log the contact state so the record shows it
            for key, val in (("t", end_t), ("pose", pose.copy()), ("speed", v),
                             ("omega", om), ("u", u_cmd), ("pred", pred),
                             ("ped_pos", ps.copy()), ("ped_vel", ped_vel.copy()),
                             ("wp", widx), ("status", status), ("ms", np.nan)):
                log[key].append(val)
            break
    trace = _trace(scene, log, j, outcome == "success", events)
    return Episode(scene=scene, planner=planner, outcome=outcome, trace=trace, end_t=end_t,
                   status_names=names)


def _trace(scene: Scene, log: dict[str, list[Any]], j: int, reached: bool,
           events: list[tuple[float, str]]) -> Trace:
    t = np.asarray(log["t"], dtype=float)
    speed = np.asarray(log["speed"], dtype=float)
    dt = np.diff(t, prepend=t[0] - scene.world.mpc.tau) if len(t) else t
    prev = np.r_[scene.world.robot.speed, speed[:-1]] if len(t) else speed
    accel = (speed - prev) / np.maximum(dt, 1e-9)
    n = max((len(p) for p in log["pred"]), default=1)
    pred = np.full((len(t), n, 2), np.nan)
    for i, p in enumerate(log["pred"]):
        pred[i, : len(p)] = p
    goal = np.asarray(scene.goal, dtype=float)
    return Trace(
        t=t, pose=np.asarray(log["pose"], dtype=float).reshape(-1, 3), speed=speed,
        omega=np.asarray(log["omega"], dtype=float), accel=accel,
        u=np.asarray(log["u"], dtype=float).reshape(-1, 2), predicted=pred,
        ped_ids=tuple(p.id for p in scene.world.pedestrians),
        ped_pos=np.asarray(log["ped_pos"], dtype=float).reshape(len(t), j, 2),
        ped_vel=np.asarray(log["ped_vel"], dtype=float).reshape(len(t), j, 2),
        waypoint_index=np.asarray(log["wp"], dtype=int),
        status=np.asarray(log["status"], dtype=np.int8),
        solve_ms=np.asarray(log["ms"], dtype=float),
        waypoints=np.array([[goal[0], goal[1], np.nan]]),
        seed=scene.seed, reached=reached, events=tuple(events),
    )
