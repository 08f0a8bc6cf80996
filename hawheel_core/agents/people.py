"""The people of the closed loop as plug-ins: each behaviour is a group behind one API.

A :class:`PeopleModel` moves its members one controller step: ``advance(t1, dt,
chair_xy, chair_vel) -> (pos, vel)``. :class:`Crowd` holds every pedestrian's true
state and one group per (behaviour, sees the chair): ``constant`` (thesis 3.2.1's
constant velocity; at a wall the centre stops one body radius before it and slides
along it), ``social_force`` (pysocialforce), ``orca`` (RVO2), ``replay`` (the recorded
track interpolated, NaN outside it). Reactive people see the chair (one more agent in
their model) unless ``sees_chair`` is false; one without a goal keeps walking along its
start velocity; ``v_pref`` None takes the model's default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.world import PedestrianSpec, ReplayTrack, World

#: Gap [m] kept between a stopped constant-velocity person's body and the wall.
WALL_GAP_M = 1e-3


def replay_at(track: ReplayTrack | None, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity (2,) of a replayed track at t; NaN outside the track."""
    nan = np.full(2, np.nan)
    if track is None:
        return nan, nan.copy()
    tt = np.asarray(track.t, dtype=float)
    xy = np.asarray(track.xy, dtype=float)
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


class PeopleModel(Protocol):
    """A group of pedestrians moved by one model."""

    idx: np.ndarray
    """Indices (m,) of the members in ``world.pedestrians``."""

    def advance(self, t1: float, dt: float, chair_xy: np.ndarray,
                chair_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Members' positions and velocities (m, 2) at ``t1`` after a step of ``dt``."""
        ...


def _first_crossing(p: np.ndarray, d: np.ndarray, segs: np.ndarray) -> tuple[float, int]:
    """Smallest s in [0, 1] at which p + s d crosses a segment (S, 2, 2); (inf, -1)."""
    if len(segs) == 0:
        return math.inf, -1
    a, e = segs[:, 0], segs[:, 1] - segs[:, 0]
    den = d[0] * e[:, 1] - d[1] * e[:, 0]
    ap = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (ap[:, 0] * e[:, 1] - ap[:, 1] * e[:, 0]) / den
        u = (ap[:, 0] * d[1] - ap[:, 1] * d[0]) / den
    ok = (np.abs(den) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (u >= 0.0) & (u <= 1.0)
    if not np.any(ok):
        return math.inf, -1
    k = int(np.flatnonzero(ok)[np.argmin(s[ok])])
    return float(s[k]), k


def _offset_segments(p: np.ndarray, segs: np.ndarray, r: float) -> np.ndarray:
    """Each wall edge moved by ``r`` towards ``p``'s side (the line the centre must not
    cross to keep its body off the wall); an edge already closer than ``r`` stays."""
    a, b = segs[:, 0], segs[:, 1]
    e = b - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    side = np.sign(np.einsum("ij,ij->i", p - a, n))
    dist = np.abs(np.einsum("ij,ij->i", p - a, n))
    shift = np.where(dist > r, r, 0.0)[:, None] * side[:, None] * n
    return segs + shift[:, None, :]


def walk_with_walls(p: np.ndarray, d: np.ndarray, segs: np.ndarray,
                    r: float = BODY_RADIUS_M) -> np.ndarray:
    """Where a centre at ``p`` moving by ``d`` (2,) ends up among wall edges (S, 2, 2):
    stopped before the first wall its body would touch, the rest of the step slid
    along that wall (and stopped again if the slide meets another)."""
    if len(segs) == 0 or not np.any(d):
        return p + d
    lines = np.concatenate([_offset_segments(p, segs, r), segs])
    s, k = _first_crossing(p, d, lines)
    if k < 0:
        return p + d
    back = WALL_GAP_M / max(float(np.hypot(d[0], d[1])), 1e-12)
    q = p + max(s - back, 0.0) * d
    e = lines[k, 1] - lines[k, 0]
    e = e / max(float(np.hypot(e[0], e[1])), 1e-12)
    rest = (1.0 - s) * d
    slide = float(rest @ e) * e
    s2, k2 = _first_crossing(q, slide, lines)
    if k2 < 0:
        return q + slide
    back2 = WALL_GAP_M / max(float(np.hypot(slide[0], slide[1])), 1e-12)
    return q + max(s2 - back2, 0.0) * slide


@dataclass
class ConstantVelocity:
    """Straight lines at the start velocity, stopped and slid by walls (module doc)."""

    idx: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    """Desired velocities (m, 2) [m/s]."""
    segments: np.ndarray

    def advance(self, t1: float, dt: float, chair_xy: np.ndarray,
                chair_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        new = np.array([walk_with_walls(self.pos[i], dt * self.vel[i], self.segments)
                        for i in range(len(self.idx))]).reshape(-1, 2)
        out_vel = (new - self.pos) / dt
        self.pos = new
        self.vel = out_vel  # walks on along the wall it slid on
        return new.copy(), out_vel.copy()


@dataclass
class Replay:
    """Recorded tracks, linearly interpolated (NaN outside them)."""

    idx: np.ndarray
    tracks: tuple[ReplayTrack | None, ...]

    def advance(self, t1: float, dt: float, chair_xy: np.ndarray,
                chair_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        st = [replay_at(tr, t1) for tr in self.tracks]
        pos = np.array([s[0] for s in st]).reshape(-1, 2)
        vel = np.array([s[1] for s in st]).reshape(-1, 2)
        return pos, vel


@dataclass
class Reactive:
    """A social-force or ORCA crowd (``agents.social_force`` / ``agents.orca``)."""

    idx: np.ndarray
    model: object
    """A crowd with ``step(robot_xy, robot_vel) -> (pos, vel)``."""

    def advance(self, t1: float, dt: float, chair_xy: np.ndarray,
                chair_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.model.step(np.asarray(chair_xy, float), np.asarray(chair_vel, float))


def _goals(peds: list[PedestrianSpec]) -> np.ndarray:
    return np.array([np.asarray(p.goal, float) if p.goal is not None
                     else np.asarray(p.position, float) + 100.0 * np.asarray(p.velocity, float)
                     for p in peds]).reshape(-1, 2)


def _v_pref(peds: list[PedestrianSpec], default: float | None) -> np.ndarray | None:
    """Desired speeds (m,); None when nobody gives one and ``default`` is None."""
    if all(p.v_pref is None for p in peds) and default is None:
        return None
    out = []
    for p in peds:
        if p.v_pref is not None:
            out.append(float(p.v_pref))
            continue
        s = float(np.hypot(*np.asarray(p.velocity, float)))
        out.append(s if s > 1e-6 else float(default or 1.0))
    return np.array(out)


def _reactive(kind: str, peds: list[PedestrianSpec], sees: bool, tau: float,
              world: World) -> object:
    pos = np.array([p.position for p in peds], dtype=float).reshape(-1, 2)
    vel = np.array([p.velocity for p in peds], dtype=float).reshape(-1, 2)
    radius = world.robot.vehicle.circumradius
    walls = tuple(world.map.walls)
    if kind == "orca":
        from hawheel_core.agents.orca import OrcaCrowd

        return OrcaCrowd(pos, vel, _goals(peds), tau, walls=walls, see_robot=sees,
                         robot_radius=radius, v_pref=_v_pref(peds, 1.0))
    from hawheel_core.agents.social_force import SocialForceCrowd

    return SocialForceCrowd(pos, vel, _goals(peds), tau, walls=walls, see_robot=sees,
                            robot_radius=radius, v_pref=_v_pref(peds, None))


@dataclass
class Crowd:
    """Every pedestrian's true state (J, 2) and the groups that move them."""

    pos: np.ndarray
    vel: np.ndarray
    groups: tuple[PeopleModel, ...]

    @classmethod
    def create(cls, world: World, tau: float, segments: np.ndarray) -> Crowd:
        """One group per behaviour (and, for reactive ones, per seeing the chair)."""
        peds = world.pedestrians
        j = len(peds)
        pos = np.full((j, 2), np.nan)
        vel = np.full((j, 2), np.nan)
        buckets: dict[tuple[str, bool], list[int]] = {}
        for i, p in enumerate(peds):
            if p.behaviour == "replay":
                if p.track is None:
                    raise ValueError(f"pedestrian {p.id}: behaviour replay needs a track")
                pos[i], vel[i] = replay_at(p.track, 0.0)
            else:
                pos[i] = np.asarray(p.position, dtype=float)
                vel[i] = np.asarray(p.velocity, dtype=float)
            sees = bool(p.sees_chair) and p.behaviour in ("social_force", "orca")
            buckets.setdefault((p.behaviour, sees), []).append(i)
        groups: list[PeopleModel] = []
        for (kind, sees), members in buckets.items():
            idx = np.array(members, dtype=int)
            mp = [peds[i] for i in members]
            if kind == "constant":
                groups.append(ConstantVelocity(idx, pos[idx].copy(), vel[idx].copy(), segments))
            elif kind == "replay":
                groups.append(Replay(idx, tuple(p.track for p in mp)))
            else:
                groups.append(Reactive(idx, _reactive(kind, mp, sees, tau, world)))
        return cls(pos=pos, vel=vel, groups=tuple(groups))

    def advance(self, t1: float, dt: float, chair_xy: np.ndarray,
                chair_vel: np.ndarray) -> None:
        """Move every group from t1 - dt to t1 (reactive ones see the chair at the step's
        start, moving at ``chair_vel``)."""
        for g in self.groups:
            p, v = g.advance(t1, dt, chair_xy, chair_vel)
            self.pos[g.idx] = p
            self.vel[g.idx] = v


__all__ = ["ConstantVelocity", "Crowd", "PeopleModel", "Reactive", "Replay", "replay_at",
           "walk_with_walls"]
