"""The closed loop: a chair policy on the real unicycle among pedestrians (SPEC 1, 3, 4).

The only closed loop (``hawheel run``, the workbench, every benchmark episode). The
chair policy (``sim.chair``: the MPC or a baseline, ``agents/chairs.py``) and the people
(``agents/people.py``) plug in; contacts are decided by ``collision.py`` alone. One
fixed step order per controller step k (``t_k = k tau``): 1. sense (detector with
noise and finite-difference velocities; or lidar, ``perception.py`` and ``tracker.py``),
2. predict (inside the MPC, constant velocity, thesis 3.2.1), 3. plan (the policy's
``step``), 4. control (``vehicle.saturate_command``), 5. integrate (exact unicycle,
thesis 3.1.1, over ``sim.substeps``; contacts checked at every sub-step, each contact
start a :class:`~hawheel_core.trace.Contact` labelled by ``collision.fault_of``, given
how long the person had been in the world, ``Contact.present_s``), 6. log. It stops at the goal,
at ``sim.duration`` or at the first contact with ``sim.stop_on_collision``. Same world,
plan and generator state give a bitwise equal trace (the wall-clock cap is lifted
unless ``sim.wall_clock_limits``). Details: ``docs/internals.md`` (The closed loop).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hawheel_core import blas, collision, lidar, perception, tracker
from hawheel_core.agents.chairs import BaselineChair, ChairPolicy, MpcChair, Seen
from hawheel_core.agents.people import Crowd
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.trace import Contact, ContactKind, Event, EventKind, Plan, StepStatus, Trace
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from hawheel_core.world import World

#: Scans the tracker sees before t = 0 (the chair at rest at its start pose) [scans].
PREROLL_SCANS = 5
#: QP time limit [s] used when ``sim.wall_clock_limits`` is off (OSQP's own default).
NO_TIME_LIMIT_S = 1e10
#: Chair policies ``sim.chair`` may name.
CHAIRS = ("mpc", "orca", "sf", "straight")
#: Status names indexed by code (``trace.StepStatus``).
STATUS_NAMES: tuple[str, ...] = tuple(s.name.lower() for s in StepStatus)


def status_names(backend: Any | None = None) -> tuple[str, ...]:
    """Status names indexed by code (``StepStatus``)."""
    return STATUS_NAMES


def waypoints_of(world: World, plan: Plan | None) -> np.ndarray:
    """Waypoints (w, 3): ``plan.waypoints`` if a plan is given, else ``world.goals``."""
    if plan is not None:
        wp = np.asarray(plan.waypoints, dtype=float).reshape(-1, 3)
        return wp.copy()
    rows = []
    for g in world.goals:
        g = np.asarray(g, dtype=float).reshape(-1)
        rows.append([g[0], g[1], g[2] if g.size >= 3 else np.nan])
    return np.asarray(rows, dtype=float).reshape(-1, 3)


def make_chair(world: World, waypoints: np.ndarray, controller: Any | None = None,
               plan: Plan | None = None) -> ChairPolicy:
    """The chair policy ``world.sim.chair`` (``controller``: an MPC stand-in backend;
    ``plan``: the MPC tracks its samples with ``mpc.reference: trajectory``)."""
    mp, vp, name = world.mpc, world.robot.vehicle, world.sim.chair
    if not world.sim.wall_clock_limits:
        # A wall-clock cap makes the QP's answer depend on the machine's load: keep only
        # the iteration cap so the same seed gives the same trace.
        mp = dataclasses.replace(mp, time_limit=NO_TIME_LIMIT_S)
    if name == "mpc":
        samples = plan.samples if plan is not None and len(plan.samples) >= 2 else None
        return MpcChair(mp, vp, waypoints, backend=controller, samples=samples)
    if name not in CHAIRS:
        raise ValueError(f"sim.chair: unknown {name!r}; expected one of {', '.join(CHAIRS)}")
    return BaselineChair(name, mp, vp, waypoints, tuple(world.map.walls),
                         np.asarray(world.robot.pose, float), float(world.robot.speed))


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def simulate(world: World, rng: np.random.Generator, plan: Plan | None = None,
             progress: Callable[[float], None] | None = None, *,
             controller: Any | None = None, chair: ChairPolicy | None = None) -> Trace:
    """Run the closed loop (module docstring) and return the frozen trace.

    ``chair``: a policy to drive (default ``make_chair``: ``world.sim.chair``);
    ``controller``: a stand-in MPC backend with ``Obstacles``, ``make_controller``,
    ``controller_step``, ``notify_applied`` (default ``hawheel_core.mpc.controller``).
    BLAS runs single-threaded meanwhile (``blas.single_threaded``: the QP's matrices
    are tiny, and a threaded BLAS waits for busy cores).
    """
    wp = waypoints_of(world, plan)
    if len(wp) == 0:
        raise ValueError("nothing to track: the scenario has no goals and no plan was given")
    with blas.single_threaded():
        policy = chair if chair is not None else make_chair(world, wp, controller, plan)
        return _Loop(world, rng, plan, wp, policy).run(progress)


_LOG_KEYS = ("t", "pose", "speed", "omega", "u", "u_applied", "predicted", "ped_pos",
             "ped_vel", "wp", "status", "solve_ms", "acc_slack", "guard", "lidar_origin",
             "lidar_hits", "tracks")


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


class _Loop:
    """The loop's state across steps (sim-internal)."""

    def __init__(self, world: World, rng: np.random.Generator, plan: Plan | None,
                 wp: np.ndarray, policy: ChairPolicy) -> None:
        self.world, self.rng, self.plan, self.wp, self.policy = world, rng, plan, wp, policy
        self.tau = float(world.mpc.tau)
        self.vp = world.robot.vehicle
        self.geom = collision.Geometry.of(tuple(world.map.walls), world.map.obstacles)
        self.segments = lidar.walls_to_segments(self.geom.walls)
        self.crowd = Crowd.create(world, self.tau, self.geom.segments)
        self.ids = tuple(p.id for p in world.pedestrians)
        # time [s] each person entered the world (NaN: not in it now; -inf: from the start)
        self.since = np.where(np.isfinite(self.crowd.pos[:, 0]), -math.inf, math.nan)
        obs = world.map.obstacles
        self.fixed_rad = np.array([o.radius for o in obs], dtype=float)
        self.fixed_sides = np.array([o.n_sides for o in obs], dtype=int)
        self.events: list[Event] = []
        self.contacts: list[Contact] = []
        self.in_contact: set[tuple[ContactKind, int]] = set()
        self.log: dict[str, list[Any]] = {k: [] for k in _LOG_KEYS}
        self.tracker = tracker.TrackerState()
        if world.sim.perception:
            self.tracker = self.tracker_preroll()

    def tracker_preroll(self) -> tracker.TrackerState:
        """Tracker state after ``PREROLL_SCANS`` scans at t = -n tau .. -tau, the people on
        their start velocity (as the detector's d_{-1}): perception runs before the chair
        moves."""
        st = tracker.TrackerState()
        world, g, crowd = self.world, self.geom, self.crowd
        pose = np.asarray(world.robot.pose, dtype=float)
        vel = np.nan_to_num(crowd.vel)
        radii = np.concatenate([np.full(len(crowd.pos), BODY_RADIUS_M), g.fixed_body])
        for n in range(PREROLL_SCANS, 0, -1):
            discs = np.vstack([crowd.pos - n * self.tau * vel, g.fixed_pos])
            scan = lidar.scan(pose, self.vp, world.lidar, self.segments, discs, radii)
            blobs, _ = perception.extract(scan, g.fixed_pos, self.fixed_rad,
                                          resolution=world.lidar.resolution,
                                          known_walls=self.segments)
            st = tracker.step(st, blobs, self.tau, scan=scan)
        return st

    def detect(self, p: np.ndarray) -> np.ndarray:
        sigma = float(self.world.sim.detector_noise)
        if sigma > 0.0:
            return p + self.rng.normal(0.0, sigma, size=p.shape)
        return p.copy()

    def sense(self, pose: np.ndarray, det: np.ndarray, det_vel: np.ndarray
              ) -> tuple[Seen, Any]:
        """Step 1: what the chair perceives (detector, or lidar perception)."""
        sp, g = self.world.sim, self.geom
        scan = None
        if sp.lidar or sp.perception:
            j = len(self.ids)
            discs_c = np.vstack([self.crowd.pos, g.fixed_pos])
            discs_r = np.concatenate([np.full(j, BODY_RADIUS_M), g.fixed_body])
            scan = lidar.scan(pose, self.vp, self.world.lidar, self.segments, discs_c, discs_r)
        cov = None
        if sp.perception and scan is not None:
            blobs, wall_segs = perception.extract(scan, g.fixed_pos, self.fixed_rad,
                                                  resolution=self.world.lidar.resolution,
                                                  known_walls=self.segments)
            self.tracker = tracker.step(self.tracker, blobs, self.tau, scan=scan)
            tracks = tracker.confirmed_tracks(self.tracker)
            ped_p, ped_v, cov, ids = tracks.pos, tracks.vel, tracks.pos_cov, tracks.ids
            # the map's walls (the scan's hits on them were left out) + what it does not know
            walls = g.walls + tuple(perception.segments_to_polygons(wall_segs, pose[:2]))
            self.log["tracks"].append(tracks)
        else:
            ok = np.all(np.isfinite(det), axis=1)
            ped_p, ped_v, ids = det[ok], det_vel[ok], np.flatnonzero(ok)
            walls = g.walls
        seen = Seen(ped_pos=np.asarray(ped_p, float).reshape(-1, 2),
                    ped_vel=np.asarray(ped_v, float).reshape(-1, 2), fixed_pos=g.fixed_pos,
                    fixed_radius=self.fixed_rad, fixed_sides=self.fixed_sides, walls=walls,
                    ped_pos_cov=cov, ped_ids=np.asarray(ids, dtype=np.int64))
        return seen, scan

    def touch(self, t: float, pose: np.ndarray, v: float, w: float, ped: np.ndarray,
              ped_vel: np.ndarray, near: Any) -> bool:
        """Contacts at a sub-step (``collision.Geometry``); True when one began."""
        hits = self.geom.contacts(pose, self.vp, ped, near)
        now = {(h.kind, h.index) for h in hits}
        began = False
        for h in sorted(hits, key=lambda h: (h.kind.value, h.index)):
            if (h.kind, h.index) in self.in_contact:
                continue
            ov = ped_vel[h.index] if h.kind is ContactKind.PEDESTRIAN else np.zeros(2)
            cs, os_ = collision.approach_speeds(pose, v, w, self.vp, h.point, ov,
                                                inside=h.kind is ContactKind.WALL)
            person = h.kind is ContactKind.PEDESTRIAN
            name = self.ids[h.index] if person else f"{h.kind.value} {h.index}"
            age = t - float(self.since[h.index]) if person else math.inf
            fault = collision.fault_of(cs, age, collision.stopping_time(v, self.world.mpc))
            c = Contact(t=t, kind=h.kind, index=h.index, name=name, fault=fault,
                        chair_speed=cs, other_speed=os_, present_s=age)
            self.contacts.append(c)
            self.events.append(Event(t, EventKind.CONTACT, name, c))
            began = True
        self.in_contact = now
        return began

    def arrivals(self, t: float, pos: np.ndarray) -> None:
        """Note who is in the world at t (positions (J, 2), NaN: not in it): a person
        entering it has been there since t; one leaving it is gone."""
        here = np.isfinite(pos[:, 0])
        self.since[here & np.isnan(self.since)] = t
        self.since[~here] = math.nan

    def record(self, **row: Any) -> None:
        for k, v in row.items():
            self.log[k].append(v)

    def reached_goal(self, pose: np.ndarray) -> bool:
        r = self.world.sim.goal_radius
        return r is not None and float(np.hypot(*(pose[:2] - self.wp[-1, :2]))) <= r

    def run(self, progress: Callable[[float], None] | None) -> Trace:
        world, sp, tau, vp = self.world, self.world.sim, self.tau, self.vp
        n_steps = max(1, int(round(sp.duration / tau)))
        substeps = max(1, int(sp.substeps))
        h = tau / substeps
        crowd = self.crowd
        pose = np.asarray(world.robot.pose, dtype=float).copy()
        speed = float(world.robot.speed)
        prev_det = self.detect(crowd.pos - tau * np.nan_to_num(crowd.vel))
        reached, last_wp = False, 0
        for k in range(n_steps):
            t = k * tau
            # 1. sense
            det = self.detect(crowd.pos)
            if sp.detector_velocity == "true":
                det_vel = np.nan_to_num(crowd.vel)
            else:
                det_vel = (det - prev_det) / tau
            det_vel[~np.isfinite(det_vel)] = 0.0
            prev_det = det
            seen, scan = self.sense(pose, det, det_vel)
            # 2-3. predict + plan
            out = self.policy.step(pose.copy(), speed, seen)
            # 4. control
            v, w = saturate_command(out.v, out.w, vp)
            u_applied = self.policy.applied(v, w, pose.copy())
            if out.status.infeasible:
                self.events.append(Event(t, EventKind.INFEASIBLE, out.status.name.lower()))
            if out.waypoint_index > last_wp:
                for i in range(last_wp, out.waypoint_index):
                    self.events.append(Event(t, EventKind.WAYPOINT, str(i)))
                last_wp = out.waypoint_index
            done = out.done or self.reached_goal(pose)
            row = dict(t=t, pose=pose.copy(), speed=v, omega=w, u=out.u,
                       u_applied=u_applied, predicted=out.predicted, ped_pos=crowd.pos.copy(),
                       ped_vel=crowd.vel.copy(), wp=out.waypoint_index,
                       status=int(out.status), solve_ms=out.solve_ms, acc_slack=out.acc_slack,
                       guard=int(getattr(out, "guard", 0)))
            # 5. integrate
            stop_at = None
            if not done:
                p0 = crowd.pos.copy()
                c_vel = np.array([v * math.cos(pose[2]), v * math.sin(pose[2])])
                crowd.advance(t + tau, tau, pose[:2], c_vel)
                p1 = crowd.pos
                self.arrivals(t + tau, p1)
                near = self.geom.near(pose[:2], abs(v) * tau + vp.circumradius + 0.05, p0, p1)
                for s in range(1, substeps + 1):
                    pose = integrate_unicycle(pose, v, w, h)
                    ped_s = p0 + (s / substeps) * (p1 - p0)
                    if (self.touch(t + s * h, pose, v, w, ped_s, crowd.vel, near)
                            and sp.stop_on_collision):
                        stop_at = (t + s * h, ped_s)
                        break
                speed = v
            # 6. log
            self.record(**row)
            if scan is not None and sp.lidar:
                self.record(lidar_origin=scan.origin,
                            lidar_hits=scan.points.astype(np.float32))
            if progress is not None and k + 1 < n_steps:
                progress((k + 1) / n_steps)
            if done:
                reached = True
                self.events.append(Event(t, EventKind.GOAL))
                break
            if stop_at is not None:  # the contact state, so the record shows it
                self.record(**{**row, "t": stop_at[0], "pose": pose.copy(),
                               "ped_pos": stop_at[1].copy(), "solve_ms": math.nan})
                if scan is not None and sp.lidar:
                    self.record(lidar_origin=scan.origin,
                                lidar_hits=scan.points.astype(np.float32))
                self.events.append(Event(stop_at[0], EventKind.STOPPED))
                break
        if progress is not None:
            progress(1.0)
        return self.build(reached)

    def build(self, reached: bool) -> Trace:
        log, world = self.log, self.world
        tau = self.tau
        j = len(self.ids)
        t = np.asarray(log["t"], dtype=float)
        speed = np.asarray(log["speed"], dtype=float)
        prev = np.concatenate([[float(world.robot.speed)], speed[:-1]])
        dt = np.diff(t, prepend=t[0] - tau) if len(t) else t
        accel = (speed - prev) / np.maximum(dt, 1e-9)
        lidar_origin = (np.asarray(log["lidar_origin"], dtype=float) if log["lidar_origin"]
                        else np.zeros((0, 2, 2)))
        lidar_hits = (np.asarray(log["lidar_hits"], dtype=np.float32) if log["lidar_hits"]
                      else np.zeros((0, 2, 0, 2), dtype=np.float32))
        n1 = world.mpc.horizon + 1
        pred = log["predicted"]
        n = max((len(p) for p in pred), default=n1)
        predicted = np.full((len(pred), n, 2), np.nan)
        for i, p in enumerate(pred):
            predicted[i, : len(p)] = p
        k = len(t)
        arrays = dict(
            t=t, pose=np.asarray(log["pose"], dtype=float).reshape(k, 3), speed=speed,
            omega=np.asarray(log["omega"], dtype=float), accel=accel,
            u=np.asarray(log["u"], dtype=float).reshape(k, 2), predicted=predicted,
            ped_pos=np.asarray(log["ped_pos"], dtype=float).reshape(k, j, 2),
            ped_vel=np.asarray(log["ped_vel"], dtype=float).reshape(k, j, 2),
            waypoint_index=np.asarray(log["wp"], dtype=np.int32),
            status=np.asarray(log["status"], dtype=np.int8),
            solve_ms=np.asarray(log["solve_ms"], dtype=float), waypoints=self.wp,
            lidar_origin=lidar_origin, lidar_hits=lidar_hits,
            u_applied=np.asarray(log["u_applied"], dtype=float).reshape(k, 2),
            acc_slack=np.asarray(log["acc_slack"], dtype=float),
            guard=np.asarray(log["guard"], dtype=np.int8),
            **_track_arrays(log["tracks"]),
        )
        arrays = {name: _freeze(a) for name, a in arrays.items()}
        return Trace(ped_ids=self.ids, plan=self.plan, seed=int(world.seed), reached=reached,
                     events=tuple(self.events), contacts=tuple(self.contacts),
                     chair=self.policy.name, **arrays)


__all__ = ["CHAIRS", "STATUS_NAMES", "make_chair", "simulate", "status_names", "waypoints_of"]
