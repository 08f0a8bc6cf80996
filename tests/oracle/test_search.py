"""The oracle on hand-built scenes: a crossing (dense check, brute force) and a corridor
swept by a row of people (infeasible; feasible without one of them)."""

from __future__ import annotations

import numpy as np

from hawheel_core import collision
from hawheel_core.oracle.search import CONSERVATIVE, solve
from hawheel_core.params import BODY_RADIUS_M
from hawheel_core.vehicle import integrate_unicycle
from tests.oracle.handmade import crossing, sweep

DENSE = 40
"""Instants per control step of the independent checks (the loop checks 4)."""


def person_at(scene, t: np.ndarray) -> np.ndarray:
    tr = scene.world.pedestrians[0].track
    return np.stack([np.interp(t, tr.t, tr.xy[:, 0]), np.interp(t, tr.t, tr.xy[:, 1])], -1)


def dense_clearance(scene, commands: np.ndarray) -> float:
    """Least clearance [m] (collision.py's distance minus the body radius) of the chair
    replaying ``commands`` at DENSE instants per step against the crossing person."""
    vp, tau = scene.world.robot.vehicle, scene.world.mpc.tau
    pose = np.asarray(scene.world.robot.pose, float).copy()
    worst = np.inf
    for k, (v, w) in enumerate(commands):
        for s in range(1, DENSE + 1):
            pose = integrate_unicycle(pose, v, w, tau / DENSE)
            p = person_at(scene, np.array([k * tau + s * tau / DENSE]))
            worst = min(worst, collision.point_footprint_distance(pose, vp, p)[0] - BODY_RADIUS_M)
    return worst


def straight_brute_force(scene, clearance: float) -> float:
    """Earliest arrival [s] over *every* straight-line motion (w = 0) whose speed changes by
    -1, 0 or +1 quantum a_max tau per step, each kept ``clearance`` from the person at
    DENSE instants per step: an exhaustive search of the exact lattice (arc length in
    multiples of a_max tau^2, speed in quanta)."""
    mp, vp = scene.world.mpc, scene.world.robot.vehicle
    tau, q = mp.tau, mp.a_max * mp.tau
    n_top = int(round(mp.v_max / q))
    goal_s = float(scene.goal[0]) - scene.goal_radius
    states = np.array([[0, 0]])  # (arc length / (q tau), speed / q)
    frac = np.arange(1, DENSE + 1) / DENSE
    for k in range(int(round(scene.time_limit / tau)) - 1):
        nxt = states[:, None, :] + np.array([[0, -1], [0, 0], [0, 1]])[None]
        nxt = nxt.reshape(-1, 2)
        nxt = nxt[(nxt[:, 1] >= 0) & (nxt[:, 1] <= n_top)]
        s0 = nxt[:, 0] * q * tau
        x = s0[:, None] + nxt[:, 1, None] * q * tau * frac[None]  # (m, DENSE)
        p = person_at(scene, k * tau + frac * tau)  # (DENSE, 2)
        lx = np.maximum(np.abs(p[None, :, 0] - x) - vp.length / 2, 0.0)
        ly = np.maximum(np.abs(p[None, :, 1]) - vp.width / 2, 0.0)
        ok = np.all(np.hypot(lx, ly) - BODY_RADIUS_M >= clearance, axis=1)
        nxt = nxt[ok]
        nxt[:, 0] += nxt[:, 1]
        if np.any(nxt[:, 0] * q * tau >= goal_s):
            return (k + 1) * tau
        states = np.unique(nxt, axis=0)
    return np.inf


def test_crossing_collision_free_and_not_slower_than_brute_force():
    scene = crossing()
    verdict = solve(scene)
    assert verdict.status == "solved"
    assert dense_clearance(scene, verdict.commands) >= 0.0
    end = verdict.poses[-1]
    assert np.hypot(*(end[:2] - scene.goal)) <= scene.goal_radius
    # the oracle's sweep margin at an instant is at most (v_max + 1 m/s) h / 2 on a straight
    # line, h = tau / 8: a brute-force motion that clear at all DENSE instants passes it
    mp = scene.world.mpc
    h = mp.tau / (scene.world.sim.substeps * CONSERVATIVE.check)
    brute = straight_brute_force(scene, 1e-5 + (mp.v_max + 1.0) * h / 2)
    free = straight_brute_force(scene, -np.inf)  # nobody there: the unobstructed time
    assert free < brute < np.inf  # the person does delay the straight line
    assert verdict.arrival_s <= brute + 1e-9


def test_row_sweeping_the_corridor_is_infeasible_and_a_gap_makes_it_feasible():
    blocked = solve(sweep())
    assert blocked.status == "infeasible" and blocked.certificate.infeasible
    # the witness search, run anyway, exhausts the lattice (the proof made it pointless)
    from hawheel_core.oracle.future import people_future
    from hawheel_core.oracle.search import run_search

    assert run_search(sweep(), people_future(sweep()), CONSERVATIVE)[0] == "exhausted"
    gap = solve(sweep(drop=1))
    assert gap.status == "solved" and not gap.certificate.infeasible
    assert gap.certificate.lower_bound_s <= gap.arrival_s
