"""The footprint swept over one step, against walls and people's body discs.

The MPC's rows hold P's positions at sample times and predicted headings; a spin or a
sharp turn sweeps the corners between them. :func:`turn_is_free` checks the final turn
on the spot; :func:`guard_step` every executed command (``mpc.sweep_guard``, beyond the
thesis): swept on its exact arc after saturation (no footprint point moving more than
``SAMPLE_M`` between samples) against wall edges and body discs (people where they are
now), it is unsafe when the footprint comes closer than ``sweep_clearance`` to
something it was not already closer to. Then the nearest safe command replaces it: the
turn rate scaled down, then the speed (down to what the emergency deceleration allows),
then a stop (always safe); if none is, the least-violating one. A chair the guard has
held at rest for ``mpc.unstick_after`` creeps out (:func:`unstick_command`): the QP keeps
asking for the turn the wall blocks, so without it the stop would hold for ever. Cheap:
what C cannot reach and what is farther now than the step's largest move plus the clearance
(clearance is 1-Lipschitz in the motion) are dropped before the sweep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core import collision, geometry, wall_index
from hawheel_core.geometry import distance_point_segment
from hawheel_core.mpc.obstacles import Obstacles
from hawheel_core.mpc.workspace import ControllerWorkspace, wall_segments
from hawheel_core.params import BODY_RADIUS_M, VehicleParams
from hawheel_core.vehicle import saturate_command

#: Largest move [m] of any footprint point between two sampled poses.
SAMPLE_M = 0.02
#: Clearance decrease [m] below which a sample counts as "not closer" (numerical noise).
TOL_M = 1e-4
#: Turn-rate scalings tried first (the speed kept), then speed scalings (each with the
#: turn rate scaled by these too), then a stop.
W_SCALES = (0.75, 0.5, 0.25, 0.0)
V_SCALES = (0.75, 0.5, 0.25, 0.0)

#: Codes of :attr:`Guarded.code`.
GUARD_NONE, GUARD_TURN, GUARD_SLOW, GUARD_STOP, GUARD_LEAST, GUARD_UNSTICK = 0, 1, 2, 3, 4, 5
GUARD_NAMES = ("none", "turn", "slow", "stop", "least", "unstick")
#: Longest creep [steps] in a row out of a hold (``_creep``).
CREEP_STEPS = 5


@dataclass(frozen=True)
class Guarded:
    """The guard's answer for one step."""

    v: float
    """Forward speed [m/s] to execute (the request itself when ``code == 0``)."""
    w: float
    """Turn rate [rad/s] to execute."""
    code: int
    """What changed (:data:`GUARD_NAMES`): 0 nothing, 1 the turn rate was scaled, 2 the
    speed, 3 stop, 4 nothing was safe (the least-violating command), 5 a held chair's
    creep (:func:`unstick_command`)."""


@dataclass(frozen=True)
class Near:
    """The obstacles the step can reach."""

    segs: np.ndarray
    """Wall edges (S, 2, 2) [m]."""
    centres: np.ndarray
    """Disc centres (D, 2) [m] (people, fixed obstacles)."""
    radii: np.ndarray
    """Their body radii (D,) [m]."""

    @property
    def empty(self) -> bool:
        return not len(self.segs) and not len(self.centres)


def _arc_points(pose: np.ndarray, v: np.ndarray, w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Poses (K, 3) after ``t`` (K,) [s] at (v, w) (K,) from ``pose`` (exact arcs)."""
    dth = w * t
    chord = v * t * np.sinc(dth / (2.0 * np.pi))
    mid = pose[2] + 0.5 * dth
    return np.stack([pose[0] + chord * np.cos(mid), pose[1] + chord * np.sin(mid),
                     pose[2] + dth], axis=1)


def arc_poses(pose: np.ndarray, v: float, w: float, tau: float, n: int) -> np.ndarray:
    """Poses (n+1, 3) at ``k tau / n`` on the exact unicycle arc from ``pose`` (3,)."""
    t = np.arange(n + 1) * (tau / n)
    return _arc_points(pose, np.full(n + 1, v), np.full(n + 1, w), t)


def step_move(v: float, w: float, tau: float, vp: VehicleParams) -> float:
    """Upper bound [m] on any footprint point's path length over one step."""
    return (abs(v) + abs(w) * vp.circumradius) * tau


def footprint_clearances(poses: np.ndarray, vp: VehicleParams, near: Near) -> np.ndarray:
    """Clearance (K, S + D) [m] of the footprint at ``poses`` (K, 3) to each wall edge
    (0 when an edge meets the rectangle) and each disc (distance minus radius, negative
    inside), as ``collision`` measures them; computed in the chair's frame, where the
    footprint is the box ``[-L/2, L/2] x [-W/2, W/2]`` about its centre."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    hl, hw, off = vp.length / 2.0, vp.width / 2.0, vp.footprint_offset
    ox, oy = poses[:, None, 0] + off * c, poses[:, None, 1] + off * s  # footprint centre

    def local(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (M, 2) -> 2 x (K, M)
        dx, dy = pts[None, :, 0] - ox, pts[None, :, 1] - oy
        return c * dx + s * dy, -s * dx + c * dy

    def to_box(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.hypot(np.maximum(np.abs(x) - hl, 0.0), np.maximum(np.abs(y) - hw, 0.0))

    parts = []
    if len(near.segs):
        x0, y0 = local(near.segs[:, 0])
        x1, y1 = local(near.segs[:, 1])
        dx, dy = x1 - x0, y1 - y0
        d = np.minimum(to_box(x0, y0), to_box(x1, y1))
        ll = np.maximum(dx * dx + dy * dy, 1e-18)
        for cx, cy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)):
            t = np.clip(((cx - x0) * dx + (cy - y0) * dy) / ll, 0.0, 1.0)
            d = np.minimum(d, np.hypot(x0 + t * dx - cx, y0 + t * dy - cy))
        # Liang-Barsky: does the segment meet the box?
        lo, hi = np.zeros_like(d), np.ones_like(d)
        for p0, dp, h in ((x0, dx, hl), (y0, dy, hw)):
            with np.errstate(divide="ignore", invalid="ignore"):
                ta, tb = (-h - p0) / dp, (h - p0) / dp
            flat = np.abs(dp) < 1e-12
            inside = np.abs(p0) <= h
            lo = np.where(flat, np.where(inside, lo, 2.0), np.maximum(lo, np.minimum(ta, tb)))
            hi = np.where(flat, np.where(inside, hi, -1.0), np.minimum(hi, np.maximum(ta, tb)))
        parts.append(np.where(lo <= hi, 0.0, d))
    if len(near.centres):
        parts.append(to_box(*local(near.centres)) - near.radii[None, :])
    return np.concatenate(parts, axis=1) if parts else np.zeros((len(poses), 0))


def near_obstacles(pose: np.ndarray, vp: VehicleParams, reach: float, segs: np.ndarray,
                   centres: np.ndarray, radii: np.ndarray) -> Near:
    """The wall edges and discs within ``reach`` [m] of C (disc: of its rim)."""
    c = np.asarray(pose[:2], float)
    if len(segs):
        cand = wall_index.near(segs, c, reach)
        if len(cand):
            d = distance_point_segment(c, segs[cand, 0], segs[cand, 1])
            segs = segs[cand[d <= reach]]
        else:
            segs = segs[:0]
    if len(centres):
        keep = np.hypot(centres[:, 0] - c[0], centres[:, 1] - c[1]) - radii <= reach
        centres, radii = centres[keep], radii[keep]
    return Near(segs, centres, radii)


def _subset(near: Near, keep: np.ndarray) -> Near:
    ns = len(near.segs)
    ks, kd = keep[:ns], keep[ns:]
    return Near(near.segs[ks], near.centres[kd], near.radii[kd])


def _violation(clr: np.ndarray, now: np.ndarray, clearance: float) -> float:
    """How far [m] the samples ``clr`` (K, J) come below ``min(clearance, now)`` (J,)."""
    if not clr.size:
        return 0.0
    bound = np.minimum(clearance, now - TOL_M)
    return float(np.max(bound[None, :] - clr, initial=0.0))


def _candidates(v: float, w: float, v_floor: float) -> list[tuple[float, float, int]]:
    """Replacement commands (v, w, code) nearest first (module docstring): the turn rate
    scaled, then the speed (down to ``v_floor`` [m/s]) with the turn rate scaled too, then
    a stop (when ``v_floor`` is 0)."""
    out = [(v, w * f, GUARD_TURN) for f in W_SCALES]
    speeds = [g for g in V_SCALES if abs(v) * g >= v_floor - 1e-12]
    if v_floor > 0.0 and abs(v) > v_floor:
        speeds.append(v_floor / abs(v))
    for g in speeds:
        for f in (1.0, *W_SCALES):
            if g == 0.0 and f == 0.0:
                continue
            out.append((v * g, w * f, GUARD_SLOW))
    if v_floor <= 0.0:
        out.append((0.0, 0.0, GUARD_STOP))
    seen: set[tuple[float, float]] = set()
    return [c for c in out if c[:2] not in seen and not seen.add(c[:2])]


def guard_command(pose: np.ndarray, v: float, w: float, vp: VehicleParams, tau: float,
                  clearance: float, segs: np.ndarray, centres: np.ndarray,
                  radii: np.ndarray, v_floor: float = 0.0) -> Guarded:
    """The command to execute instead of (v, w) [m/s, rad/s] at ``pose`` (3,) (module
    docstring): ``segs`` wall edges (S, 2, 2), ``centres`` (D, 2) and ``radii`` (D,) the
    body discs [m]; ``v_floor`` [m/s] the least |v| reachable this step (emergency
    deceleration from the current speed)."""
    pose = np.asarray(pose, float)
    vs, ws_ = saturate_command(v, w, vp)
    move = step_move(vs, ws_, tau, vp)
    reach = vp.circumradius + move + clearance
    near = near_obstacles(pose, vp, reach, segs, centres, radii)
    if near.empty or move <= 0.0:
        return Guarded(v, w, GUARD_NONE)
    now = footprint_clearances(pose[None], vp, near)[0]
    close = now < clearance + move
    if not close.any():
        return Guarded(v, w, GUARD_NONE)
    near, now = _subset(near, close), now[close]
    n = max(1, math.ceil(move / SAMPLE_M))
    if _violation(footprint_clearances(arc_poses(pose, vs, ws_, tau, n)[1:], vp, near),
                  now, clearance) <= 0.0:
        return Guarded(v, w, GUARD_NONE)
    # All replacements swept at once; the first safe one in order wins.
    cands = [(*saturate_command(a, b, vp), code)
             for a, b, code in _candidates(vs, ws_, max(v_floor, 0.0))]
    bad, moves = _sweep_violations(pose, cands, vp, tau, near, now, clearance)
    ok = np.flatnonzero(bad <= 0.0)
    if len(ok):
        i = int(ok[0])
        return Guarded(cands[i][0], cands[i][1], GUARD_STOP if moves[i] <= 0.0 else cands[i][2])
    i = int(np.argmin(bad))
    return Guarded(cands[i][0], cands[i][1], GUARD_LEAST)


def _sweep_violations(pose: np.ndarray, cands: list, vp: VehicleParams, tau: float,
                      near: Near, now: np.ndarray, clearance: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """For commands ``cands`` [(v, w, ...)] swept at once from ``pose``: how far [m] each
    comes below ``min(clearance, now)`` (0: safe) and the step's largest move [m]."""
    va, wa = np.array([c[0] for c in cands]), np.array([c[1] for c in cands])
    moves = (np.abs(va) + np.abs(wa) * vp.circumradius) * tau
    k = np.where(moves > 0.0, np.maximum(np.ceil(moves / SAMPLE_M), 1), 0).astype(np.int64)
    bad = np.zeros(len(cands))
    if k.sum():
        owner = np.repeat(np.arange(len(cands)), k)
        start = np.repeat(np.cumsum(k) - k, k)
        frac = (np.arange(len(owner)) - start + 1) / k[owner]  # 1/k .. 1 per candidate
        clr = footprint_clearances(_arc_points(pose, va[owner], wa[owner], frac * tau),
                                   vp, near)
        below = np.minimum(clearance, now - TOL_M)[None, :] - clr
        np.maximum.at(bad, owner, below.max(axis=1, initial=0.0))
    return bad, moves


def unstick_command(pose: np.ndarray, w: float, vp: VehicleParams, tau: float,
                    clearance: float, segs: np.ndarray, centres: np.ndarray,
                    radii: np.ndarray, v_fwd: float, v_back: float,
                    keep: int = 0) -> Guarded | None:
    """A chair held at rest by the guard while asking for the turn rate ``w`` [rad/s]:
    of the creeps forward at ``v_fwd`` and back at ``v_back`` [m/s], straight or turning
    the asked way, the safe one (the guard's own sweep) that ends with the footprint
    farthest from what is near (its least clearance after the step, then forward first),
    one going the way ``keep`` (+1 forward, -1 back, 0 either) first; None when none is
    safe or nothing is near."""
    pose = np.asarray(pose, float)
    cands = [(*saturate_command(v, ww, vp), GUARD_UNSTICK)
             for v in (v_fwd, -v_back) for ww in (w, 0.0) if v != 0.0]
    if not cands:
        return None
    reach = vp.circumradius + (max(v_fwd, v_back) + abs(w) * vp.circumradius) * tau + clearance
    near = near_obstacles(pose, vp, reach, segs, centres, radii)
    if near.empty:
        return None
    now = footprint_clearances(pose[None], vp, near)[0]
    bad, _ = _sweep_violations(pose, cands, vp, tau, near, now, clearance)
    ends = np.array([arc_poses(pose, c[0], c[1], tau, 1)[-1] for c in cands])
    least = footprint_clearances(ends, vp, near).min(axis=1)
    ok = [i for i in np.argsort(-least, kind="stable") if bad[i] <= 0.0]
    ok.sort(key=lambda i: keep != 0 and math.copysign(1.0, cands[i][0]) != keep)
    if not ok:
        return None
    v, ww, code = cands[int(ok[0])]
    return Guarded(v, ww, code)


def turn_is_free(ws: ControllerWorkspace, pose: np.ndarray, w: float, obs: Obstacles) -> bool:
    """Whether turning on the spot at ``w`` [rad/s] for one step keeps the footprint at
    least ``turn_clearance`` [m] from walls and pedestrians' body discs (headings
    sampled every <= 0.05 rad over the step). A pose that is already closer is not
    blocked by an obstacle the turn moves away from (clearance not decreasing)."""
    vp, clr = ws.vehicle, ws.params.turn_clearance
    dth = w * ws.params.tau
    n = max(1, int(math.ceil(abs(dth) / 0.05)))
    segs = wall_segments(ws, obs.walls)
    peds = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    peds = peds[np.isfinite(peds).all(axis=1)]
    if len(peds):
        peds = peds[np.hypot(*(peds - pose[:2]).T) <= vp.circumradius + BODY_RADIUS_M + 1.0]
    if len(segs):
        near = np.minimum(
            np.hypot(*(segs[:, 0] - pose[:2]).T), np.hypot(*(segs[:, 1] - pose[:2]).T))
        mid = geometry.distance_point_segment(pose[None, :2], segs[:, 0], segs[:, 1])
        segs = segs[np.minimum(near, mid) <= vp.circumradius + 1.0]
    if not len(segs) and not len(peds):
        return True

    def clearance(q: np.ndarray) -> float:
        c = collision.wall_clearance(q, vp, segs) if len(segs) else math.inf
        if len(peds):
            c = min(c, float(collision.disc_clearance(q, vp, peds, BODY_RADIUS_M).min()))
        return c

    now = clearance(pose)
    for k in range(1, n + 1):
        c = clearance(np.array([pose[0], pose[1], pose[2] + dth * k / n]))
        if c < clr and c < now - 1e-9:
            return False
    return True


def guard_step(ws: ControllerWorkspace, pose: np.ndarray, v: float, w: float,
               obs: Obstacles) -> Guarded:
    """The sweep guard's command for (v, w) at ``pose`` (module docstring): walls, the
    fixed obstacles' and people's body discs; the speed not below what
    ``max(guard_decel, a_max)`` allows from the last applied command."""
    p = ws.params
    peds = np.asarray(obs.ped_pos, float).reshape(-1, 2)
    peds = peds[np.isfinite(peds).all(axis=1)]
    centres, radii = peds, np.full(len(peds), BODY_RADIUS_M)
    if len(obs.fixed_pos):
        sides = np.maximum(np.asarray(obs.fixed_sides, int).reshape(-1), 3)
        centres = np.vstack([peds, np.asarray(obs.fixed_pos, float).reshape(-1, 2)])
        radii = np.concatenate([radii, np.asarray(obs.fixed_radius, float).reshape(-1)
                                * np.cos(np.pi / sides)])
    th = float(pose[2])
    v_now = abs(math.cos(th) * ws.u_last[0] + math.sin(th) * ws.u_last[1])
    v_floor = max(0.0, v_now - max(p.guard_decel, p.a_max) * p.tau)
    g = guard_command(pose, v, w, ws.vehicle, p.tau, p.sweep_clearance,
                      wall_segments(ws, obs.walls), centres, radii, v_floor)
    held = g.code in (GUARD_STOP, GUARD_LEAST) and v_now <= p.unstick_speed
    if g.code == GUARD_NONE:  # the QP's own command passes: free again
        ws.guard_held, ws.creep = 0, 0
        return g
    if held:  # a scaled-down command (codes 1, 2) keeps the count: not free yet
        ws.guard_held += 1
    if not ws.creep and (not held or p.unstick_after <= 0.0
                         or ws.guard_held * p.tau < p.unstick_after - 1e-9):
        return g
    return _creep(ws, pose, w, obs, g, centres, radii)


def _creep(ws: ControllerWorkspace, pose: np.ndarray, w: float, obs: Obstacles, g: Guarded,
           centres: np.ndarray, radii: np.ndarray) -> Guarded:
    """The held chair's creep (:func:`unstick_command`), kept going the same way while the
    guard still changes the QP's command, for at most ``CREEP_STEPS`` in a row (a QP
    that asks to back towards the wall would undo a creep of one step); then the hold's
    count starts again."""
    p = ws.params
    creep = min(p.unstick_speed, p.a_max * p.tau)
    back = min(creep, p.reverse_speed)
    way = int(math.copysign(1, ws.creep)) if ws.creep else 0
    u = unstick_command(pose, w, ws.vehicle, p.tau, p.sweep_clearance,
                        wall_segments(ws, obs.walls), centres, radii, creep, back, way)
    if u is None:
        ws.creep = 0
        return g
    steps = abs(ws.creep) + 1
    ws.creep = 0 if steps >= CREEP_STEPS else int(math.copysign(steps, u.v))
    if not ws.creep:
        ws.guard_held = 0
    return u
