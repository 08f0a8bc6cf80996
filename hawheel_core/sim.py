"""Closed-loop simulator: the MPC on the real unicycle among pedestrians (SPEC 1, 3, 4).

One fixed step order per controller step k (time ``t_k = k tau``):

1. **sense**: the detector sees the true pedestrian positions plus Gaussian noise
   (std ``sim.detector_noise``) and estimates velocities by finite difference over the
   last step, ``(d_k - d_{k-1}) / tau`` (never the true velocity). Before t = 0 the
   detector is assumed to have seen the pedestrian one step earlier on its start
   velocity, so d_{-1} = p_0 - tau v_0 (+ noise); a pedestrian that has just appeared
   gets velocity 0. With ``sim.lidar`` (or ``sim.perception``) both TiM561 units scan
   (``lidar.py``); with ``sim.perception`` the MPC sees the confirmed tracks
   (``perception.py`` detections, ``tracker.py``: Kalman velocities, position covariance)
   instead of the detector, and the map's walls plus the wall segments of what the map
   does not know. The tracker first sees ``PREROLL_SCANS`` scans before t = 0.
2. **predict**: constant-velocity prediction of the pedestrians happens inside the MPC.
3. **plan**: ``controller_step`` -> the requested (v, w).
4. **control**: ``vehicle.saturate_command`` (w_max, then both wheels scaled to the
   wheel-speed limit); the applied command goes back to the MPC (``notify_applied``).
5. **integrate**: exact unicycle over ``sim.substeps`` sub-steps; pedestrians advance
   (``constant``: straight line; ``social_force``: engineer H's ``SocialForceCrowd`` at
   dt = tau, seeing the chair; ``replay``: linear interpolation of the recorded track,
   NaN outside it). Collisions (footprint against body discs, fixed-obstacle discs and
   wall edges, see ``collision.py``) are checked at every sub-step, pedestrians linearly
   interpolated between steps; each contact start is one event.
6. **log**: the state at t_k and the command applied over [t_k, t_k + tau].

The run stops when the controller reports ``done`` (the step is logged, not
integrated), at ``sim.duration`` (steps k < round(duration / tau)), or at the first
collision with ``sim.stop_on_collision``. Lidar hit points are recorded at every
controller step (5 Hz for tau = 0.2 s, not the units' 15 Hz). Same world, plan and
generator state -> bitwise identical trace: for that the MPC's wall-clock ``time_limit``
is lifted (only its iteration cap stays) unless ``sim.wall_clock_limits`` is set.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from hawheel_core import blas, collision, lidar, perception, tracker
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.trace import Plan, Trace
from hawheel_core.vehicle import fl_matrix, integrate_unicycle, saturate_command
from hawheel_core.world import World

_EMPTY_IDX = np.zeros(0, dtype=int)
#: QP time limit [s] used when ``sim.wall_clock_limits`` is off (OSQP's own default).
NO_TIME_LIMIT_S = 1e10
#: Default status names (the MPC's ``STATUS_NAMES`` wins when it defines them).
DEFAULT_STATUS_NAMES = ("ok", "slack", "violation", "failed", "turning", "done")


def _load_controller() -> ModuleType:
    try:
        return importlib.import_module("hawheel_core.mpc.controller")
    except ImportError as exc:  # pragma: no cover - only before the MPC exists
        raise RuntimeError(f"the MPC (hawheel_core.mpc.controller) is not available: {exc}") \
            from exc


def status_names(backend: Any | None = None) -> tuple[str, ...]:
    """Status names indexed by code (from the controller module when it has them)."""
    if backend is None:
        try:
            backend = _load_controller()
        except RuntimeError:
            return DEFAULT_STATUS_NAMES
    names = getattr(backend, "STATUS_NAMES", None)
    if names is None:
        return DEFAULT_STATUS_NAMES
    if isinstance(names, dict):
        n = max(int(k) for k in names) + 1
        out = [f"status{i}" for i in range(n)]
        for k, v in names.items():
            out[int(k)] = str(v)
        return tuple(out)
    return tuple(str(x) for x in names)


def __getattr__(name: str) -> Any:
    if name == "STATUS_NAMES":
        return status_names()
    raise AttributeError(name)


def waypoints_of(world: World, plan: Plan | None) -> np.ndarray:
    """MPC waypoints (w, 3): ``plan.waypoints`` if a plan is given, else ``world.goals``."""
    if plan is not None:
        wp = np.asarray(plan.waypoints, dtype=float).reshape(-1, 3)
        return wp.copy()
    rows = []
    for g in world.goals:
        g = np.asarray(g, dtype=float).reshape(-1)
        rows.append([g[0], g[1], g[2] if g.size >= 3 else np.nan])
    return np.asarray(rows, dtype=float).reshape(-1, 3)


# --- pedestrians ------------------------------------------------------------


def _replay_at(track: Any, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity (2,) of a replayed track at t; NaN outside the track."""
    tt = np.asarray(track.t, dtype=float)
    xy = np.asarray(track.xy, dtype=float)
    nan = np.full(2, np.nan)
    if len(tt) == 0 or t < tt[0] - 1e-9 or t > tt[-1] + 1e-9:
        return nan, nan.copy()
    if len(tt) == 1:
        return xy[0].copy(), np.zeros(2)
    i = int(np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 2))
    dt = tt[i + 1] - tt[i]
    a = (t - tt[i]) / dt if dt > 0 else 0.0
    pos = xy[i] + a * (xy[i + 1] - xy[i])
    vel = (xy[i + 1] - xy[i]) / dt if dt > 0 else np.zeros(2)
    return pos, vel


@dataclass
class _Crowd:
    """The pedestrians' true state and how each one moves (mutable, sim-internal)."""

    world: World
    pos: np.ndarray
    vel: np.ndarray
    kinds: list[str]
    sf: Any = None
    sf_idx: np.ndarray | None = None

    @classmethod
    def create(cls, world: World, tau: float, events: list[tuple[float, str]]) -> _Crowd:
        peds = world.pedestrians
        j = len(peds)
        pos = np.full((j, 2), np.nan)
        vel = np.full((j, 2), np.nan)
        kinds = []
        for i, p in enumerate(peds):
            kind = p.behaviour
            if kind == "replay":
                if p.track is None:
                    raise ValueError(f"pedestrian {p.id}: behaviour replay needs a track")
                pos[i], vel[i] = _replay_at(p.track, 0.0)
            else:
                pos[i] = np.asarray(p.position, dtype=float)
                vel[i] = np.asarray(p.velocity, dtype=float)
            kinds.append(kind)
        crowd = cls(world=world, pos=pos, vel=vel, kinds=kinds)
        sf_idx = np.array([i for i, k in enumerate(kinds) if k == "social_force"], dtype=int)
        if len(sf_idx):
            try:
                from hawheel_core.agents.social_force import SocialForceCrowd
            except ImportError as exc:
                events.append((0.0, f"social_force unavailable ({exc}); "
                                    "those pedestrians walk at constant velocity"))
                for i in sf_idx:
                    crowd.kinds[i] = "constant"
            else:
                goals = []
                for i in sf_idx:
                    g = peds[i].goal
                    if g is None:  # keep walking along the start velocity
                        g = pos[i] + 100.0 * vel[i]
                    goals.append(np.asarray(g, dtype=float))
                crowd.sf = SocialForceCrowd(pos[sf_idx], vel[sf_idx], np.asarray(goals), tau,
                                            walls=tuple(world.map.walls), see_robot=True,
                                            robot_radius=world.robot.vehicle.circumradius)
                crowd.sf_idx = sf_idx
        return crowd

    def advance(self, t1: float, dt: float, robot_xy: np.ndarray,
                robot_vel: np.ndarray) -> None:
        """Move every pedestrian from t1 - dt to t1."""
        for i, kind in enumerate(self.kinds):
            if kind == "constant":
                self.pos[i] = self.pos[i] + dt * self.vel[i]
            elif kind == "replay":
                self.pos[i], self.vel[i] = _replay_at(self.world.pedestrians[i].track, t1)
        if self.sf is not None and self.sf_idx is not None:
            p, v = self.sf.step(np.asarray(robot_xy, float), np.asarray(robot_vel, float))
            self.pos[self.sf_idx] = p
            self.vel[self.sf_idx] = v


# --- the loop ---------------------------------------------------------------


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def simulate(world: World, rng: np.random.Generator, plan: Plan | None = None,
             progress: Callable[[float], None] | None = None, *,
             controller: Any | None = None) -> Trace:
    """Run the closed loop (module docstring) and return the frozen trace.

    ``controller``: a namespace with ``Obstacles``, ``make_controller``,
    ``controller_step``, ``notify_applied`` (default: ``hawheel_core.mpc.controller``).
    BLAS runs single-threaded meanwhile (``blas.single_threaded``: the QP's matrices
    are tiny, and a threaded BLAS waits for busy cores).
    """
    backend = controller if controller is not None else _load_controller()
    with blas.single_threaded():
        return _simulate(world, rng, plan, progress, backend)


def _simulate(world: World, rng: np.random.Generator, plan: Plan | None,
              progress: Callable[[float], None] | None, backend: Any) -> Trace:
    mp, sp, vp = world.mpc, world.sim, world.robot.vehicle
    tau = float(mp.tau)
    n_steps = max(1, int(round(sp.duration / tau)))
    substeps = max(1, int(sp.substeps))
    h = tau / substeps
    wp = waypoints_of(world, plan)
    if len(wp) == 0:
        raise ValueError("nothing to track: the scenario has no goals and no plan was given")
    names = status_names(backend)
    violation_codes = {i for i, n in enumerate(names) if n in ("violation", "failed")}

    events: list[tuple[float, str]] = []
    crowd = _Crowd.create(world, tau, events)
    ids = tuple(p.id for p in world.pedestrians)
    j = len(ids)

    walls = tuple(np.asarray(w, dtype=float) for w in world.map.walls)
    segments = lidar.walls_to_segments(walls)
    obs = world.map.obstacles
    fixed_pos = np.array([o.position for o in obs], dtype=float).reshape(-1, 2)
    fixed_rad = np.array([o.radius for o in obs], dtype=float)
    fixed_sides = np.array([o.n_sides for o in obs], dtype=int)
    fixed_body = fixed_rad * np.cos(np.pi / np.maximum(fixed_sides, 3))
    use_lidar = bool(sp.lidar or sp.perception)
    tracker_state = tracker.TrackerState()
    if sp.perception:
        tracker_state = _tracker_preroll(world, segments, fixed_pos, fixed_rad, fixed_body,
                                         crowd, tau)

    if not sp.wall_clock_limits:
        # A wall-clock cap makes the QP's answer depend on the machine's load: keep only
        # the iteration cap so the same seed gives the same trace.
        mp = dataclasses.replace(mp, time_limit=NO_TIME_LIMIT_S)
    ws = backend.make_controller(mp, vp, wp)
    pose = np.asarray(world.robot.pose, dtype=float).copy()
    speed = float(world.robot.speed)
    sigma = float(sp.detector_noise)

    def detect(p: np.ndarray) -> np.ndarray:
        if sigma > 0.0:
            return p + rng.normal(0.0, sigma, size=p.shape)
        return p.copy()

    prev_det = detect(crowd.pos - tau * np.nan_to_num(crowd.vel))

    log: dict[str, list[Any]] = {k: [] for k in (
        "t", "pose", "speed", "omega", "u", "u_applied", "predicted", "ped_pos", "ped_vel",
        "wp", "status", "solve_ms", "acc_slack", "lidar_origin", "lidar_hits", "tracks")}
    in_contact: set[str] = set()
    reached = False
    last_wp = 0

    for k in range(n_steps):
        t = k * tau
        # 1. sense
        det = detect(crowd.pos)
        det_vel = (det - prev_det) / tau
        det_vel[~np.isfinite(det_vel)] = 0.0
        prev_det = det
        scan = None
        if use_lidar:
            discs_c = np.vstack([crowd.pos, fixed_pos])
            discs_r = np.concatenate([np.full(j, BODY_RADIUS_M), fixed_body])
            scan = lidar.scan(pose, vp, world.lidar, segments, discs_c, discs_r)
        if sp.perception and scan is not None:
            blobs, wall_segs = perception.extract(scan, fixed_pos, fixed_rad,
                                                  resolution=world.lidar.resolution,
                                                  known_walls=segments)
            tracker_state = tracker.step(tracker_state, blobs, tau, scan=scan)
            tracks = tracker.confirmed_tracks(tracker_state)
            ped_p, ped_v = tracks.pos, tracks.vel
            # the map's walls (the scan's hits on them were left out) + what it does not know
            mpc_walls = walls + perception.segments_to_polygons(wall_segs, pose[:2])
            extra = {"ped_pos_cov": tracks.pos_cov}
            log["tracks"].append(tracks)
        else:
            ok = np.all(np.isfinite(det), axis=1)
            ped_p, ped_v = det[ok], det_vel[ok]
            mpc_walls = walls
            extra = {}
        obstacles = backend.Obstacles(
            ped_pos=np.asarray(ped_p, float).reshape(-1, 2),
            ped_vel=np.asarray(ped_v, float).reshape(-1, 2),
            fixed_pos=fixed_pos, fixed_radius=fixed_rad, fixed_sides=fixed_sides,
            walls=tuple(mpc_walls), **extra)
        # 2-3. predict + plan
        out = backend.controller_step(ws, pose.copy(), speed, obstacles)
        # 4. control
        v, w = saturate_command(float(out.v), float(out.w), vp)
        backend.notify_applied(ws, v, w, pose.copy())
        # P's velocity under the applied command as the MPC counts it (its ``u_last``, e.g.
        # at the mid-step heading), else T(theta_k) [v, w]
        u_last = getattr(ws, "u_last", None)
        u_applied = (np.array(u_last, dtype=float).reshape(2) if u_last is not None
                     else fl_matrix(pose[2], mp.eps) @ np.array([v, w]))
        status = int(out.status)
        if status in violation_codes:
            events.append((t, f"infeasible step: {names[status]}"))
        widx = int(getattr(out, "waypoint_index", 0))
        if widx > last_wp:
            for i in range(last_wp, widx):
                events.append((t, f"waypoint {i} reached"))
            last_wp = widx
        done = bool(out.done)
        pose_k = pose.copy()
        ped_pos_k, ped_vel_k = crowd.pos.copy(), crowd.vel.copy()
        # 5. integrate
        if not done:
            p0 = crowd.pos.copy()
            c_vel = np.array([v * math.cos(pose[2]), v * math.sin(pose[2])])
            crowd.advance(t + tau, tau, pose[:2], c_vel)
            p1 = crowd.pos
            near = _near(pose[:2], abs(v) * tau + vp.circumradius + 0.05, p0, p1, fixed_pos,
                         fixed_body, segments)
            for s in range(1, substeps + 1):
                pose = integrate_unicycle(pose, v, w, h)
                a = s / substeps
                ped_s = p0 + a * (p1 - p0)
                hit = _contacts(pose, vp, ids, ped_s, fixed_pos, fixed_body, segments, walls,
                                near) if near is not None else set()
                for key in sorted(hit - in_contact):
                    events.append((t + s * h, f"collision with {key}"))
                in_contact = hit
            speed = v
        # 6. log
        log["t"].append(t)
        log["pose"].append(pose_k)
        log["speed"].append(v)
        log["omega"].append(w)
        log["u"].append(np.asarray(out.u, dtype=float).reshape(2))
        log["u_applied"].append(u_applied)
        log["predicted"].append(np.asarray(out.predicted, dtype=float).reshape(-1, 2))
        log["ped_pos"].append(ped_pos_k)
        log["ped_vel"].append(ped_vel_k)
        log["wp"].append(widx)
        log["status"].append(status)
        log["solve_ms"].append(float(out.solve_ms))
        sacc = getattr(out, "s_acc", None)
        log["acc_slack"].append(float(np.max(np.abs(sacc))) if sacc is not None else np.nan)
        if scan is not None and sp.lidar:
            log["lidar_origin"].append(scan.origin)
            log["lidar_hits"].append(scan.points.astype(np.float32))
        if progress is not None and k + 1 < n_steps:
            progress((k + 1) / n_steps)
        if done:
            reached = True
            events.append((t, "goal reached"))
            break
        if sp.stop_on_collision and in_contact:
            events.append((t + tau, "stopped on collision"))
            break

    if progress is not None:
        progress(1.0)
    return _build_trace(world, plan, wp, ids, log, reached, events, vp)


#: Scans the tracker sees before t = 0 (the chair at rest at its start pose) [scans].
PREROLL_SCANS = 5


def _tracker_preroll(world: World, segments: np.ndarray, fixed_pos: np.ndarray,
                     fixed_rad: np.ndarray, fixed_body: np.ndarray, crowd: _Crowd,
                     tau: float) -> tracker.TrackerState:
    """Tracker state after ``PREROLL_SCANS`` scans at t = -n tau .. -tau, the people on
    their start velocity (as the detector's d_{-1}): perception runs before the chair moves."""
    st = tracker.TrackerState()
    pose = np.asarray(world.robot.pose, dtype=float)
    vel = np.nan_to_num(crowd.vel)
    radii = np.concatenate([np.full(len(crowd.pos), BODY_RADIUS_M), fixed_body])
    for n in range(PREROLL_SCANS, 0, -1):
        discs = np.vstack([crowd.pos - n * tau * vel, fixed_pos])
        scan = lidar.scan(pose, world.robot.vehicle, world.lidar, segments, discs, radii)
        blobs, _ = perception.extract(scan, fixed_pos, fixed_rad,
                                      resolution=world.lidar.resolution, known_walls=segments)
        st = tracker.step(st, blobs, tau, scan=scan)
    return st


def _near(c: np.ndarray, reach: float, p0: np.ndarray, p1: np.ndarray, fixed_pos: np.ndarray,
          fixed_body: np.ndarray, segments: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """What the footprint can touch during a step: pedestrian, obstacle and wall-edge
    indices within ``reach`` [m] of C (+ their radius); None when nothing is."""
    cx, cy = float(c[0]), float(c[1])
    pi = _EMPTY_IDX
    if len(p0):
        d = np.fmin(np.hypot(p0[:, 0] - cx, p0[:, 1] - cy), np.hypot(p1[:, 0] - cx, p1[:, 1] - cy))
        pi = np.flatnonzero(d < reach + BODY_RADIUS_M)  # NaN compares False
    oi = _EMPTY_IDX
    if len(fixed_pos):
        d = np.hypot(fixed_pos[:, 0] - cx, fixed_pos[:, 1] - cy)
        oi = np.flatnonzero(d < reach + fixed_body)
    si = _EMPTY_IDX
    if len(segments):
        ax, ay = segments[:, 0, 0], segments[:, 0, 1]
        ex, ey = segments[:, 1, 0] - ax, segments[:, 1, 1] - ay
        ee = np.maximum(ex * ex + ey * ey, 1e-18)
        t = np.clip(((cx - ax) * ex + (cy - ay) * ey) / ee, 0.0, 1.0)
        si = np.flatnonzero(np.hypot(ax + t * ex - cx, ay + t * ey - cy) < reach)
    if len(pi) == 0 and len(oi) == 0 and len(si) == 0:
        return None
    return pi, oi, si


def _contacts(pose: np.ndarray, vp: Any, ids: tuple[str, ...], ped: np.ndarray,
              fixed_pos: np.ndarray, fixed_body: np.ndarray, segments: np.ndarray,
              walls: tuple[np.ndarray, ...],
              near: tuple[np.ndarray, np.ndarray, np.ndarray]) -> set[str]:
    """Names of everything the footprint touches at a pose (among the ``near`` ones)."""
    hit: set[str] = set()
    pi, oi, si = near
    if len(pi):
        cl = collision.disc_clearance(pose, vp, ped[pi], BODY_RADIUS_M)
        for i in pi[np.nan_to_num(cl, nan=1.0) < 0.0]:
            hit.add(f"pedestrian {ids[i]}")
    if len(oi):
        cl = collision.disc_clearance(pose, vp, fixed_pos[oi], fixed_body[oi])
        for i in oi[cl < 0.0]:
            hit.add(f"obstacle {i}")
    if len(si) and collision.wall_clearance(pose, vp, segments[si]) <= 0.0:
        for i, wpoly in enumerate(walls):
            if collision.footprint_hits_polygon(pose, vp, wpoly):
                hit.add(f"wall {i}")
    return hit


def _track_arrays(tracks: list[tracker.Tracks]) -> dict[str, np.ndarray]:
    """Per-step confirmed tracks padded to the most at any step (id -1, NaN elsewhere)."""
    k = len(tracks)
    m = max((len(t.ids) for t in tracks), default=0)
    ids = np.full((k, m), -1, dtype=np.int64)
    pos = np.full((k, m, 2), np.nan)
    vel = np.full((k, m, 2), np.nan)
    cov = np.full((k, m, 2, 2), np.nan)
    for i, t in enumerate(tracks):
        n = len(t.ids)
        ids[i, :n], pos[i, :n], vel[i, :n], cov[i, :n] = t.ids, t.pos, t.vel, t.pos_cov
    return dict(track_ids=ids, track_pos=pos, track_vel=vel, track_pos_cov=cov)


def _build_trace(world: World, plan: Plan | None, wp: np.ndarray, ids: tuple[str, ...],
                 log: dict[str, list[Any]], reached: bool,
                 events: list[tuple[float, str]], vp: Any) -> Trace:
    tau = world.mpc.tau
    j = len(ids)
    speed = np.asarray(log["speed"], dtype=float)
    prev = np.concatenate([[float(world.robot.speed)], speed[:-1]])
    accel = (speed - prev) / tau
    lidar_origin = (np.asarray(log["lidar_origin"], dtype=float) if log["lidar_origin"]
                    else np.zeros((0, 2, 2)))
    lidar_hits = (np.asarray(log["lidar_hits"], dtype=np.float32) if log["lidar_hits"]
                  else np.zeros((0, 2, 0, 2), dtype=np.float32))
    n1 = world.mpc.horizon + 1
    pred = log["predicted"]
    predicted = np.asarray(pred, dtype=float) if pred else np.zeros((0, n1, 2))
    k = len(log["t"])
    arrays = dict(
        t=np.asarray(log["t"], dtype=float),
        pose=np.asarray(log["pose"], dtype=float).reshape(k, 3),
        speed=speed,
        omega=np.asarray(log["omega"], dtype=float),
        accel=accel,
        u=np.asarray(log["u"], dtype=float).reshape(k, 2),
        predicted=predicted,
        ped_pos=np.asarray(log["ped_pos"], dtype=float).reshape(k, j, 2),
        ped_vel=np.asarray(log["ped_vel"], dtype=float).reshape(k, j, 2),
        waypoint_index=np.asarray(log["wp"], dtype=np.int32),
        status=np.asarray(log["status"], dtype=np.int8),
        solve_ms=np.asarray(log["solve_ms"], dtype=float),
        waypoints=wp,
        lidar_origin=lidar_origin,
        lidar_hits=lidar_hits,
        u_applied=np.asarray(log["u_applied"], dtype=float).reshape(k, 2),
        acc_slack=np.asarray(log["acc_slack"], dtype=float),
        **_track_arrays(log["tracks"]),
    )
    arrays = {name: _freeze(a) for name, a in arrays.items()}
    return Trace(ped_ids=ids, plan=plan, seed=int(world.seed), reached=reached,
                 events=tuple(events), **arrays)


__all__ = ["DEFAULT_STATUS_NAMES", "simulate", "status_names", "waypoints_of"]
