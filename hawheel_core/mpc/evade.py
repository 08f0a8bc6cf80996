"""Evasion when no QP candidate keeps clear: sampled motions checked with the whole
footprint against the people's predicted bodies (issue 15, beyond the thesis).

The QP's rows (thesis 4.4) are a convex inner approximation about the previous plan;
in a dense crowd they can leave no feasible plan although a way out exists. Then the
executed plan is chosen among sampled P-velocity targets (``n_dir`` directions at two
speeds, standing still, the QP's own plan), each reached within ``dv_max`` per axis and
step and executed as the loop does (``T(theta)^-1``, ``vehicle.saturate_command``,
exact arcs). Check: the clearance of the footprint to each person's body disc at
constant velocity and to the walls' sampled points; a sample's time to contact is its
first step below ``margin``; wall-touching samples only when all touch. Choice
(:func:`rank`): the QP's plan while it keeps clear for ``mpc.evade_near``; else the
longest time to contact, then reference and personal-space cost, or one the chair does
not drive into; :func:`guard` brakes at ``mpc.guard_decel`` when the plan would drive
into a person within 0.6 s. Rules in full: ``docs/internals.md`` (Evasion).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hawheel_core import collision
from hawheel_core.mpc import evade_kernel as ek
from hawheel_core.mpc import predict as mpredict
from hawheel_core.params import (
    BODY_RADIUS_M,
    INTIMATE_M,
    PERSONAL_M,
    MpcParams,
    VehicleParams,
)

#: Spacing [m] of the points that stand for a wall edge in the check.
WALL_STEP_M = 0.1
#: A safe sample replaces the previous choice only when its cost is lower by this [m^2].
HOLD = 0.05
#: Clearance [m] beyond which the footprint's circumdisc bound stands for the rectangle.
FAR_M = 0.6
#: Clearance [m] beyond which :func:`rank` treats all samples alike (its costs use
#: clearances under ``INTIMATE_M`` and the margin); wall points that cannot come this
#: close to any rollout's footprint are left out of the check.
RANKED_M = PERSONAL_M
#: The guard looks this many steps ahead [-] and brakes for a clearance under
#: ``GUARD_GAP_M`` [m].
GUARD_STEPS = 3
GUARD_GAP_M = 0.05
#: When every sample touches a predicted body within this many steps [-] (0 .. 5) and
#: the chosen one does not move away from it faster than ``FLEE_MPS`` [m/s] (-1 .. 0)
#: at the contact, the chair brakes to rest at ``mpc.a_max`` instead
#: (:func:`must_stop`): the contact's closing speed is the prediction's, and a turning or
#: creeping chair may still drive into the person when they come; a chair at rest does
#: not. A chair moving away keeps moving away (braking lets them catch it).
STOP_STEPS = 2
FLEE_MPS = -0.1
#: The jerk-limited samples (``mpc.evade_jerk``) are taken when the chosen one keeps clear
#: for more than this share of the horizon (0 .. 1), else the full-step samples are
#: ranked too, and the jerk-limited choice stands when it keeps clear as long.
SHAPED_CLEAR = 0.5
#: Closing speed [m/s] of the chair on a person above which a contact is its fault
#: (``collision.FAULT_SPEED``).
FAULT_SPEED = collision.FAULT_SPEED


@dataclass(frozen=True)
class Rollouts:
    """Sampled motions over the horizon (M samples, N steps)."""

    u: np.ndarray
    """P's applied velocities (M, N, 2) [m/s] (after saturation)."""
    pose: np.ndarray
    """Poses of C (M, N+1, 3): x, y [m], heading [rad] (unwrapped)."""
    speed: np.ndarray
    """Forward speeds v (M, N) [m/s]."""


def targets(v_max: float, n_dir: int, polygon_sides: int) -> np.ndarray:
    """Constant target velocities (2 n_dir + 1, 2) [m/s]: ``n_dir`` directions at the
    speed polygon's inscribed radius and half of it, then zero."""
    ang = 2.0 * math.pi * np.arange(n_dir) / n_dir
    e = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    top = v_max * math.cos(math.pi / polygon_sides)
    return np.vstack([top * e, 0.5 * top * e, np.zeros((1, 2))])


@functools.lru_cache(maxsize=8)
def _target_steps(v_max: float, n_dir: int, polygon_sides: int, horizon: int) -> np.ndarray:
    """:func:`targets` held over the horizon (2 n_dir + 1, N, 2), read-only."""
    tg = targets(v_max, n_dir, polygon_sides)
    out = np.repeat(tg[:, None, :], horizon, axis=1)
    out.setflags(write=False)
    return out


def _samples(p: MpcParams, u_plan: np.ndarray) -> np.ndarray:
    """Per-step targets (M, N, 2) [m/s]: the QP's plan ``u_plan`` (N, 2), then
    :func:`targets` held."""
    held = _target_steps(float(p.v_max), int(p.evade_directions), int(p.speed_polygon_sides),
                         int(p.horizon))
    out = np.empty((held.shape[0] + 1, held.shape[1], 2))
    out[0] = u_plan
    out[1:] = held
    return out


def shaped_targets(target: np.ndarray, u_last: np.ndarray, a_last: np.ndarray, dv: float,
                   da: float, python: bool = True) -> np.ndarray:
    """Per-step targets (M, N, 2) [m/s] that reach ``target`` (M, N, 2) from P's last
    velocity ``u_last`` (2,) with its change per step (per axis) starting at ``a_last``
    (2,) [m/s] (the last applied one), changing by at most ``da`` [m/s] a step and at
    most ``dv``: the time-optimal approach of a jerk-limited axis (near the target the
    change is the largest from which steps shrinking by da stop within the rest e,
    about ``sqrt(2 da e)``). :func:`rollout` follows them (its
    ``dv`` clip does not bind), so the evasion ramps in instead of stepping its
    acceleration. ``python``: this numpy reference, else ``evade_kernel.shaped_targets``."""
    M, N = target.shape[0], target.shape[1]
    if not python:
        out = np.empty((M, N, 2))
        ek.shaped_targets_entry(np.ascontiguousarray(target, dtype=float),
                                np.ascontiguousarray(u_last, dtype=float),
                                np.ascontiguousarray(a_last, dtype=float), float(dv),
                                float(da), out)
        return out
    u = np.broadcast_to(np.asarray(u_last, float), (M, 2)).copy()
    a = np.broadcast_to(np.clip(np.asarray(a_last, float), -dv, dv), (M, 2)).copy()
    out = np.empty((M, N, 2))
    for k in range(N):
        e = target[:, k] - u
        # the largest change from which steps shrinking by da stop within e
        want = np.clip(np.sign(e) * 0.5 * (np.sqrt(da * da + 8.0 * da * np.abs(e)) - da),
                       -dv, dv)
        want = np.where(np.abs(e) <= np.abs(want), e, want)  # no overshoot at the end
        a = a + np.clip(want - a, -da, da)
        u = u + a
        out[:, k] = u
    return out


def rollout(pose0: np.ndarray, u_last: np.ndarray, target: np.ndarray, p: MpcParams,
            vp: VehicleParams, dv: float | None = None, python: bool = True) -> Rollouts:
    """Roll the chair out from ``pose0`` (3,) with P's last velocity ``u_last`` (2,) [m/s]
    towards the per-step targets ``target`` (M, N, 2) [m/s] (module docstring), P's
    velocity changing by at most ``dv`` [m/s] per axis and step (default ``dv_max``);
    ``python``: this numpy reference, else ``evade_kernel.rollout``."""
    M, N = target.shape[0], target.shape[1]
    tau, eps, dv = p.tau, p.eps, p.dv_max if dv is None else dv
    if not python:
        out = ek.RolloutBuf(np.empty((M, N, 2)), np.empty((M, N + 1, 3)), np.empty((M, N)))
        ek.rollout_entry(np.ascontiguousarray(pose0, dtype=float),
                         np.ascontiguousarray(u_last, dtype=float),
                         np.ascontiguousarray(target, dtype=float), _motion(p, vp, dv), out)
        return Rollouts(out.u, out.pose, out.speed)
    x = np.full(M, float(pose0[0]))
    y = np.full(M, float(pose0[1]))
    th = np.full(M, float(pose0[2]))
    u = np.broadcast_to(np.asarray(u_last, float), (M, 2)).copy()
    U, V = np.empty((M, N, 2)), np.empty((M, N))
    pose = np.empty((M, N + 1, 3))
    pose[:, 0] = pose0
    half_track = vp.track / 2.0
    for k in range(N):
        u = u + np.clip(target[:, k] - u, -dv, dv)
        sp = np.hypot(u[:, 0], u[:, 1])
        u *= np.minimum(1.0, p.v_max / np.maximum(sp, 1e-12))[:, None]
        c, s = np.cos(th), np.sin(th)
        v = np.maximum(c * u[:, 0] + s * u[:, 1], -p.reverse_speed)
        w = (-s * u[:, 0] + c * u[:, 1]) / eps
        # one factor for |w| <= w_max and both wheels (vehicle.saturate_command)
        k_sat = np.minimum(1.0, vp.w_max / np.maximum(np.abs(w), 1e-12))
        wheel = (np.abs(v) + np.abs(w) * half_track) / vp.wheel_radius
        k_sat = np.minimum(k_sat, vp.wheel_speed_max / np.maximum(wheel, 1e-12))
        v, w = v * k_sat, w * k_sat
        u = np.empty((M, 2))
        u[:, 0], u[:, 1] = c * v - eps * s * w, s * v + eps * c * w
        U[:, k], V[:, k] = u, v
        dth = w * tau
        chord = v * tau * np.sinc(dth / (2.0 * math.pi))
        mid = th + 0.5 * dth
        x, y, th = x + chord * np.cos(mid), y + chord * np.sin(mid), th + dth
        pose[:, k + 1, 0], pose[:, k + 1, 1], pose[:, k + 1, 2] = x, y, th
    return Rollouts(U, pose, V)


def wall_points(segs: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Points (W, 2) [m] every ``WALL_STEP_M`` along the wall edges ``segs`` (S, 2, 2)
    that pass within ``radius`` [m] of ``centre`` (2,)."""
    if not len(segs):
        return np.zeros((0, 2))
    out = []
    for a, b in segs:
        ab = b - a
        L = math.hypot(ab[0], ab[1])
        t = np.clip(((centre - a) @ ab) / max(L * L, 1e-12), 0.0, 1.0)
        if math.hypot(*(a + t * ab - centre)) > radius:
            continue
        n = max(1, int(math.ceil(L / WALL_STEP_M)))
        out.append(a[None] + np.linspace(0.0, 1.0, n + 1)[:, None] * ab[None])
    return np.concatenate(out) if out else np.zeros((0, 2))


def _motion(p: MpcParams, vp: VehicleParams, dv: float) -> ek.Motion:
    return ek.Motion(float(p.tau), float(p.eps), float(dv), float(p.v_max),
                     float(p.reverse_speed), float(vp.w_max), vp.track / 2.0,
                     float(vp.wheel_radius), float(vp.wheel_speed_max))


def predicted_centres(ped_pos: np.ndarray, ped_vel: np.ndarray, tau: float, steps: int
                      ) -> np.ndarray:
    """People's centres (P, steps, 2) [m] at ``tau k``, k = 0..steps-1, at constant
    velocity (thesis 3.2.1) from ``ped_pos``, ``ped_vel`` (P, 2)."""
    t = tau * np.arange(steps)
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    return np.ascontiguousarray(pp[:, None, :] + t[None, :, None] * pv[:, None, :])


def clearance(pose: np.ndarray, vp: VehicleParams, ped_pos: np.ndarray, ped_vel: np.ndarray,
              tau: float, growth: float, wall_pts: np.ndarray, python: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Footprint clearances (M, N+1) [m] at the poses ``pose`` (M, N+1, 3): to the
    nearest predicted body (people at constant velocity, radius ``BODY_RADIUS_M +
    growth t``) and to the nearest wall point (inf when there are none); and the chair's
    own closing speed (M, N+1) [m/s] on that person over the step before (the gap from
    the pose of step k-1 minus the gap from step k's, both to the person at step k, over
    tau; 0 at step 0): positive when the chair moves towards them.
    (:func:`clearance_of` with the constant-velocity centres.)"""
    K = pose.shape[1]
    body = BODY_RADIUS_M + growth * (tau * np.arange(K))
    return clearance_of(pose, vp, predicted_centres(ped_pos, ped_vel, tau, K), body, tau,
                        wall_pts, python)


def clearance_of(pose: np.ndarray, vp: VehicleParams, centres: np.ndarray, body: np.ndarray,
                 tau: float, wall_pts: np.ndarray, python: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`clearance` against people's predicted centres ``centres`` (P, N+1, 2) [m]
    with body radii ``body`` (N+1,) [m]; ``python``: this numpy reference, else
    ``evade_kernel.clearance``."""
    M, K = pose.shape[0], pose.shape[1]
    centres = np.asarray(centres, float).reshape(-1, K, 2)
    hl, hw = vp.length / 2.0, vp.width / 2.0
    if not python:
        out = ek.ClearBuf(np.empty((M, K)), np.empty((M, K)), np.empty((M, K)))
        ek.clearance_entry(np.ascontiguousarray(pose, dtype=float), float(tau), _footprint(vp),
                           ek.Bodies(np.ascontiguousarray(centres),
                                     np.ascontiguousarray(body, dtype=float),
                                     np.ascontiguousarray(
                                         np.asarray(wall_pts, float).reshape(-1, 2))),
                           out)
        return out.people, out.walls, out.closing

    def rect_dist(q: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Distance (M, K, Q) from points (..., Q) to the footprint at poses q (M, K, 3)."""
        c, s = np.cos(q[..., 2])[..., None], np.sin(q[..., 2])[..., None]
        dx, dy = px - q[..., 0, None], py - q[..., 1, None]
        lx = c * dx + s * dy - vp.footprint_offset
        ly = -s * dx + c * dy
        return np.hypot(np.maximum(np.abs(lx) - hl, 0.0), np.maximum(np.abs(ly) - hw, 0.0))

    people = np.full((M, K), np.inf)
    walls = np.full((M, K), np.inf)
    closing = np.zeros((M, K))
    if len(centres):
        px, py = centres[:, :, 0].T, centres[:, :, 1].T  # (K, P)
        # the footprint's circumdisc gives a lower bound; the rectangle only where it
        # is under FAR_M (beyond, the bound stands: nothing in the ranking changes)
        d = np.hypot(px[None] - pose[..., 0, None], py[None] - pose[..., 1, None])
        d -= (vp.circumradius + body)[None, :, None]
        m, k, q = np.nonzero(d < FAR_M)
        if len(m):
            d[m, k, q] = rect_dist(pose[m, k][None], px[k, q][None, :, None],
                                   py[k, q][None, :, None])[0, :, 0] - body[k]
        j = np.argmin(d, axis=2)  # (M, K) nearest person
        people = np.take_along_axis(d, j[..., None], axis=2)[..., 0]
        kk = np.broadcast_to(np.arange(K), (M, K))
        prev = np.concatenate([pose[:, :1], pose[:, :-1]], axis=1)
        dp = rect_dist(prev, px[kk, j][..., None], py[kk, j][..., None])[..., 0] - body
        closing = (dp - people) / tau
    wall_pts = np.asarray(wall_pts, float).reshape(-1, 2)
    if len(wall_pts):
        walls = rect_dist(pose, wall_pts[None, None, :, 0], wall_pts[None, None, :, 1]).min(axis=2)
    return people, walls, closing


def rank(clear: np.ndarray, closing: np.ndarray, p_end: np.ndarray, ref: np.ndarray,
         margin: float, proxemic_weight: float, prefer: int | None, hold: int | None,
         wall_free: np.ndarray | None = None, near: int | None = None) -> tuple[int, int]:
    """Index of the sample to execute and its time to contact (steps, N + 1 if none):
    clearances ``clear`` (M, N+1), the chair's closing speeds ``closing`` (M, N+1) [m/s]
    (:func:`clearance`), end points of P
    ``p_end`` (M, 2) and P's reference there ``ref`` (2,) (module docstring); ``prefer``
    (the QP's plan) stands when it keeps clear for more than ``near`` steps (default: the
    horizon), ``hold`` (the previous choice) wins
    within ``HOLD``; only samples with ``wall_free`` (M,) True are taken if any is.
    Clearances above ``RANKED_M`` (and ``margin``) all rank alike."""
    M, K = clear.shape
    near = K - 1 if near is None else near
    bad = clear[:, 1:] < margin
    k_c = np.where(bad.any(axis=1), np.argmax(bad, axis=1) + 1, K)
    if prefer is not None and k_c[prefer] > near:
        return prefer, int(k_c[prefer])  # no contact soon: the QP re-plans, it stands
    ok = np.ones(M, dtype=bool) if wall_free is None or not wall_free.any() else wall_free
    top = int(k_c[ok].max())
    cand = np.flatnonzero(ok & (k_c == top))
    if top == K:  # clear over the horizon: progress and personal space
        cost = np.sum((p_end[cand] - ref) ** 2, axis=1) + proxemic_weight * np.sum(
            np.maximum(INTIMATE_M - clear[cand, 1:], 0.0) ** 2, axis=1)
        i = int(cand[np.argmin(cost)])
        if hold is not None and hold in cand.tolist():
            j = cand.tolist().index(hold)
            if cost[j] <= cost.min() + HOLD:
                i = hold
        return i, top
    # every sample touches by step `top`: one the chair does not drive into (closing
    # speed at contact at most FAULT_SPEED: struck, not at fault), then the least overlap
    # over the horizon; the QP's plan stands unless it would be at fault and one is not
    fault = (closing[cand, top] > FAULT_SPEED).astype(int)
    over = np.sum(np.maximum(margin - clear[cand, 1:], 0.0), axis=1)
    key = np.lexsort((over, fault))
    i = int(cand[key[0]])
    if prefer is not None and prefer in cand.tolist():
        j = cand.tolist().index(prefer)
        if fault[j] <= fault[key[0]]:
            i = prefer
    return i, top


@dataclass(frozen=True)
class Evasion:
    """The plan executed instead of an infeasible QP's."""

    u: np.ndarray
    """P's velocities (N, 2) [m/s] of the chosen sample."""
    choice: int
    """Its index: 0 the QP's plan, then :func:`targets`' order."""
    steps_to_contact: int
    """Its time to contact [steps] (N + 1: clear over the horizon)."""
    closing: float = -math.inf
    """The chair's closing speed [m/s] on the person at that contact (-inf: none)."""


def evade(p: MpcParams, vp: VehicleParams, pose: np.ndarray, u_last: np.ndarray,
          u_plan: np.ndarray, ref_end: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray,
          segs: np.ndarray, hold: int | None, python: bool = False,
          history: mpredict.History | None = None,
          future: np.ndarray | None = None, a_last: np.ndarray | None = None) -> Evasion:
    """Choose among the QP's plan ``u_plan`` (N, 2) [m/s] and the sampled targets (module
    docstring) from ``pose`` (3,) with P's last velocity ``u_last`` (2,); people
    ``ped_pos``, ``ped_vel`` (m, 2) (their bodies predicted by ``mpc.predict`` from them
    and the observed ``history``), wall edges ``segs`` (S, 2, 2), P's reference at the
    horizon's end ``ref_end`` (2,) [m], ``hold`` the previous step's choice (or None);
    ``python``: the numpy references instead of ``evade_kernel``; ``future`` (m, N+1, 2):
    a predictor's centres instead (``Obstacles.ped_future``); ``a_last`` (2,) [m/s]: the
    last applied change of P's velocity, for ``mpc.evade_jerk``'s shaped samples."""
    N = p.horizon
    target = _samples(p, u_plan)
    shape = p.evade_jerk > 0.0 and a_last is not None
    if shape:  # the held targets jerk-limited (the QP's plan, sample 0, as it is)
        da = p.evade_jerk * p.tau * p.tau
        target[1:] = shaped_targets(target[1:], u_last, a_last, p.dv_max, da, python)
    ro = rollout(pose, u_last, target, p, vp, python=python)
    reach = vp.circumradius + p.v_max * N * p.tau + WALL_STEP_M
    pts = wall_points(np.asarray(segs, float).reshape(-1, 2, 2), np.asarray(pose[:2], float),
                      reach)
    d0 = np.hypot(pts[:, 0] - pose[0], pts[:, 1] - pose[1])
    near = np.flatnonzero(d0 <= reach + max(RANKED_M, p.evade_margin))
    pts = pts[near[np.argsort(d0[near], kind="stable")]]  # nearest first (the kernel stops early)
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    pred = mpredict.predict_people(p, pp, pv, history)
    if future is not None:
        pred = mpredict.with_centres(pred, future)
    # who can come within reach of the chair over the horizon
    d = np.hypot(*(pp - pose[:2]).T) - np.hypot(*pred.velocity.T) * N * p.tau
    grow = max(p.ped_growth, p.predict_growth) * N * p.tau
    keep = np.flatnonzero(ok & (d <= reach + BODY_RADIUS_M + grow)) if len(pp) else []
    people, walls, closing = clearance_of(ro.pose, vp, pred.centres[keep], pred.radius,
                                          p.tau, pts, python)
    near_steps = int(math.ceil(p.evade_near / p.tau))
    if p.predict_growth > 0.0:  # the QP's plan stands by the bodies' own size
        own, _, _ = clearance_of(ro.pose[:1], vp, pred.centres[keep],
                                 np.full(N + 1, BODY_RADIUS_M), p.tau, pts[:0], python)
        bad = np.minimum(own[0, 1:], walls[0, 1:]) < p.evade_margin
        if not bad[:near_steps].any():
            return Evasion(ro.u[0], 0, int(np.argmax(bad)) + 1 if bad.any() else N + 1)

    def choice(ro: Rollouts, people: np.ndarray, walls: np.ndarray, closing: np.ndarray
               ) -> Evasion:
        clear = np.minimum(people, walls)
        wall_free = (walls[:, 1:] >= p.evade_margin).all(axis=1)
        cth, sth = np.cos(ro.pose[:, -1, 2]), np.sin(ro.pose[:, -1, 2])
        p_end = ro.pose[:, -1, :2] + p.eps * np.stack([cth, sth], axis=1)
        i, k_c = rank(clear, closing, p_end, np.asarray(ref_end, float), p.evade_margin,
                      p.proxemic_weight, 0, hold, wall_free,
                      near_steps)
        return Evasion(ro.u[i], i, k_c, float(closing[i, k_c]) if k_c <= N else -math.inf)

    ev = choice(ro, people, walls, closing)
    if not shape or ev.steps_to_contact > SHAPED_CLEAR * N:
        return ev
    # no jerk-limited motion keeps clear: the samples at full dv_max steps
    ro = rollout(pose, u_last, _samples(p, u_plan), p, vp, python=python)
    full = choice(ro, *clearance_of(ro.pose, vp, pred.centres[keep], pred.radius, p.tau,
                                    pts, python))
    return ev if ev.steps_to_contact >= full.steps_to_contact else full


def must_stop(ev: Evasion) -> bool:
    """Does the evasion ``ev`` leave a contact within ``STOP_STEPS`` steps (every sample
    touches by then: :func:`rank` takes the longest time to contact) without moving away
    from the person faster than ``FLEE_MPS``?"""
    return ev.steps_to_contact <= STOP_STEPS and ev.closing > FLEE_MPS


def guard(p: MpcParams, vp: VehicleParams, pose: np.ndarray, u_last: np.ndarray,
          u_plan: np.ndarray, ped_pos: np.ndarray, ped_vel: np.ndarray, python: bool = False
          ) -> np.ndarray | None:
    """Emergency braking (``mpc.guard_decel``): P's inputs (N, 2) [m/s] that brake along
    the plan's direction at ``guard_decel`` when the plan ``u_plan`` (N, 2) would drive
    the footprint into a person's body (constant velocity) within ``GUARD_STEPS`` steps
    (clearance under ``GUARD_GAP_M`` while the chair closes on them faster than
    ``FAULT_SPEED``) and braking closes on them less; else None (the plan stands);
    ``python``: the numpy references instead of ``evade_kernel``."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    n = GUARD_STEPS
    reach = vp.circumradius + BODY_RADIUS_M + GUARD_GAP_M + p.v_max * n * p.tau
    dv = max(p.a_max, p.guard_decel) * p.tau
    if not python:  # in one kernel call, the same arithmetic
        if not len(pp) or p.guard_decel <= 0.0:
            return None
        out = np.empty((len(u_plan), 2))
        lim = ek.GuardLimits(float(n), reach, float(p.guard_decel), BODY_RADIUS_M, GUARD_GAP_M,
                             FAULT_SPEED)
        hit = ek.guard_brake_entry(
            np.ascontiguousarray(pose, dtype=float), np.ascontiguousarray(u_last, dtype=float),
            np.ascontiguousarray(u_plan, dtype=float), _motion(p, vp, dv), _footprint(vp),
            np.ascontiguousarray(pp), np.ascontiguousarray(pv), lim, out)
        return out if hit else None
    ok = np.isfinite(pp).all(axis=1) & np.isfinite(pv).all(axis=1)
    pp, pv = pp[ok], pv[ok]
    if not len(pp) or p.guard_decel <= 0.0:
        return None
    near = np.hypot(*(pp - pose[:2]).T) - np.hypot(*pv.T) * n * p.tau <= reach
    if not near.any():
        return None
    pp, pv = pp[near], pv[near]
    sp = float(np.hypot(*u_last))
    mag = np.maximum(sp - p.guard_decel * p.tau * np.arange(1, p.horizon + 1), 0.0)
    brake = (mag / max(sp, 1e-12))[:, None] * np.asarray(u_last, float)[None, :]
    ro = rollout(pose, u_last, np.stack([u_plan[:n], brake[:n]]), p, vp, dv, python)
    people, _, closing = clearance(ro.pose, vp, pp, pv, p.tau, 0.0, np.zeros((0, 2)), python)
    hit = (people[0, 1:] < GUARD_GAP_M) & (closing[0, 1:] > FAULT_SPEED)
    if not hit.any():
        return None
    k = int(np.argmax(hit)) + 1
    if closing[1, 1:k + 1].max() >= closing[0, 1:k + 1].max():
        return None
    return np.concatenate([ro.u[1], brake[n:]])


#: The fault guard looks this many steps ahead [-], sampled this many times a step [-].
FAULT_STEPS = 2
FAULT_SAMPLES = 8
#: Margin [m] below FAULT_SPEED that a command's closing speed must keep to count as
#: not driving into a person (the prediction's error over the look-ahead).
FAULT_MARGIN = 0.02
#: Body growth [m] for the look-ahead's prediction error (constant velocity over 0.4 s).
FAULT_GROW_M = 0.02
#: Speed and turn-rate scalings of the fault guard's replacement commands.
FAULT_V_SCALES = (1.0, 0.75, 0.5, 0.25, 0.0)
FAULT_W_SCALES = (1.0, 0.5, 0.0)
#: Turn rates [w_max] the fault guard also tries (turning the footprint away).
FAULT_TURNS = (-1.0, -0.5, 0.5, 1.0)
_FAULT_SCALES = ek.FaultScales(np.array(FAULT_V_SCALES), np.array(FAULT_W_SCALES),
                               np.array(FAULT_TURNS))


@functools.lru_cache(maxsize=8)
def _footprint(vp: VehicleParams) -> ek.Footprint:
    """The kernels' footprint of ``vp`` (one per vehicle)."""
    return ek.Footprint(vp.length / 2.0, vp.width / 2.0, float(vp.footprint_offset),
                        vp.circumradius, FAR_M)


def _first_contacts(pose: np.ndarray, v: np.ndarray, w: np.ndarray, vp: VehicleParams,
                    tau: float, pp: np.ndarray, pv: np.ndarray, radius: float,
                    python: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per command (C,): the largest of the chair's closing speeds [m/s] on each person
    it touches (constant velocity, body ``radius``) over ``FAULT_STEPS`` steps of
    holding (v, w), each at that person's first contact, as ``collision.approach_speeds``
    measures it (-inf: no contact; squeezed between two people, backing off one may drive
    into the other), and the first contact's sample index (``FAULT_STEPS FAULT_SAMPLES +
    1`` when none); ``python``: this numpy reference, else ``evade_kernel.first_contacts``."""
    n = FAULT_STEPS * FAULT_SAMPLES
    if not python:
        closing, first = np.empty(len(v)), np.empty(len(v), dtype=np.int64)
        ek.first_contacts_entry(np.ascontiguousarray(pose, dtype=float),
                                np.ascontiguousarray(v, dtype=float),
                                np.ascontiguousarray(w, dtype=float), _footprint(vp),
                                float(tau), np.ascontiguousarray(pp, dtype=float),
                                np.ascontiguousarray(pv, dtype=float), float(radius),
                                FAULT_STEPS, FAULT_SAMPLES, closing, first)
        return closing, first
    t = tau * np.arange(1, n + 1) / FAULT_SAMPLES  # (T,)
    dth = w[:, None] * t[None]
    chord = v[:, None] * t[None] * np.sinc(dth / (2.0 * math.pi))
    mid = pose[2] + 0.5 * dth
    x = pose[0] + chord * np.cos(mid)
    y = pose[1] + chord * np.sin(mid)
    th = pose[2] + dth  # (C, T)
    px = pp[None, None, :, 0] + t[None, :, None] * pv[None, None, :, 0]  # (1, T, P)
    py = pp[None, None, :, 1] + t[None, :, None] * pv[None, None, :, 1]
    c, s = np.cos(th)[..., None], np.sin(th)[..., None]
    dx, dy = px - x[..., None], py - y[..., None]
    lx = c * dx + s * dy - vp.footprint_offset
    ly = -s * dx + c * dy
    qx = np.clip(lx, -vp.length / 2.0, vp.length / 2.0)
    qy = np.clip(ly, -vp.width / 2.0, vp.width / 2.0)
    gap = np.hypot(lx - qx, ly - qy) - radius  # (C, T, P)
    touch = gap < 0.0  # (C, T, P)
    hit = touch.any(axis=1)  # (C, P): touched over the look-ahead
    k = np.argmax(touch, axis=1)  # (C, P): that person's first touching sample
    ci, j = np.arange(len(v))[:, None], np.arange(len(pp))[None, :]
    ex, ey = lx[ci, k, j] - qx[ci, k, j], ly[ci, k, j] - qy[ci, k, j]
    norm = np.hypot(ex, ey)
    inside = norm < 1e-9  # the centre inside the footprint: the line from C
    ex = np.where(inside, lx[ci, k, j] + vp.footprint_offset, ex)
    ey = np.where(inside, ly[ci, k, j], ey)
    norm = np.maximum(np.hypot(ex, ey), 1e-12)
    rx, ry = qx[ci, k, j] + vp.footprint_offset, qy[ci, k, j]  # lever arm, chair frame
    vv, ww = v[:, None], w[:, None]
    closing = (vv * ex + ww * (-ry * ex + rx * ey)) / norm  # (v, 0) + w x r, along e
    closing = np.where(hit, closing, -np.inf).max(axis=1, initial=-np.inf)
    first = np.where(hit, k, n + 1).min(axis=1, initial=n + 1)
    return closing, first


def fault_guard(p: MpcParams, vp: VehicleParams, pose: np.ndarray, v: float, w: float,
                v_floor: float, ped_pos: np.ndarray, ped_vel: np.ndarray,
                python: bool = False) -> tuple[float, float] | None:
    """The command (v, w) to execute instead of (v, w) [m/s, rad/s] when holding it would
    drive the footprint into a person (closing faster than ``FAULT_SPEED`` less
    ``FAULT_MARGIN`` at the first contact, people at constant velocity, within
    ``FAULT_STEPS`` steps): the nearest command with the speed scaled towards
    ``v_floor`` [m/s] (the least reachable this step) and the turn rate towards 0 that
    does not, else one turning the footprint away (``FAULT_TURNS``), else the one
    closing slowest; None when (v, w) stands. ``python``: this numpy reference, else
    ``evade_kernel.fault_command`` (the same arithmetic in one call)."""
    pp = np.asarray(ped_pos, float).reshape(-1, 2)
    pv = np.asarray(ped_vel, float).reshape(-1, 2)
    if not python:
        if not len(pp):
            return None
        horizon = FAULT_STEPS * p.tau
        reach = (vp.circumradius + BODY_RADIUS_M + FAULT_GROW_M
                 + (abs(v) + abs(w) * vp.circumradius) * horizon)
        lo = min(max(v_floor, 0.0), abs(v)) * (1.0 if v >= 0 else -1.0)
        lim = ek.FaultLimits(reach, horizon, BODY_RADIUS_M + FAULT_GROW_M,
                             FAULT_SPEED - FAULT_MARGIN, float(lo), float(p.eps),
                             float(vp.w_max))
        out = np.empty(2)
        if not ek.fault_command_entry(np.ascontiguousarray(pose, dtype=float),
                                      np.array([v, w], dtype=float), _footprint(vp),
                                      float(p.tau), np.ascontiguousarray(pp),
                                      np.ascontiguousarray(pv), lim, _FAULT_SCALES,
                                      FAULT_STEPS, FAULT_SAMPLES, out):
            return None
        return float(out[0]), float(out[1])
    ok = np.isfinite(pp).all(axis=1)
    pp, pv = pp[ok], np.nan_to_num(pv[ok])
    if not len(pp):
        return None
    horizon = FAULT_STEPS * p.tau
    reach = (vp.circumradius + BODY_RADIUS_M + FAULT_GROW_M
             + (abs(v) + abs(w) * vp.circumradius) * horizon)
    d = np.hypot(*(pp - pose[:2]).T) - np.hypot(*pv.T) * horizon
    near = d <= reach
    if not near.any():
        return None
    pp, pv = pp[near], pv[near]
    r = BODY_RADIUS_M + FAULT_GROW_M
    limit = FAULT_SPEED - FAULT_MARGIN
    closing, _ = _first_contacts(np.asarray(pose, float), np.array([v]), np.array([w]), vp,
                                 p.tau, pp, pv, r)
    if closing[0] <= limit:
        return None
    lo = min(max(v_floor, 0.0), abs(v)) * (1.0 if v >= 0 else -1.0)
    vs = np.array([lo + g * (v - lo) for g in FAULT_V_SCALES])
    # less motion first (speed and turn rate scaled down), then turning away
    less = [(a, w * f) for a in vs for f in FAULT_W_SCALES]
    away = [(a, vp.w_max * f) for a in vs for f in FAULT_TURNS]
    cand = np.array(less + away)
    closing, _ = _first_contacts(np.asarray(pose, float), cand[:, 0], cand[:, 1], vp, p.tau,
                                 pp, pv, r)
    for group in (np.arange(len(less)), len(less) + np.arange(len(away))):
        good = group[closing[group] <= limit]
        if len(good):  # nearest to the request: speed first, then turn rate
            cost = np.abs(cand[good, 0] - v) + p.eps * np.abs(cand[good, 1] - w)
            i = int(good[np.argmin(cost)])
            return float(cand[i, 0]), float(cand[i, 1])
    i = int(np.argmin(closing))
    return float(cand[i, 0]), float(cand[i, 1])
