"""The cost on the change of C's turn rate over the horizon (``mpc.turn_cost``,
``mpc.turn_rate_weight``) and the solvers' per-step Hessian block (``update_block``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from hawheel_core.mpc import turn_cost as tc
from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.controller import (
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.mpc.problem import INF
from hawheel_core.mpc.solver import OsqpWorkspace
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from tests.mpc.qps import free_structure


def test_cost_is_the_turn_rate_changes_of_the_rollout() -> None:
    """Hand example, eps 0.2 m, tau 0.2 s: at heading 0 u(0) = (0.5, 0.02) turns at
    0.1 rad/s; at heading pi/2 u(1) = (-0.04, 0.5) at 0.2 rad/s; at heading pi u(2) =
    (-0.5, 0) at 0. From w(-1) = 0.3 the changes are (-1, 0.5, -1) rad/s^2; at speeds
    0.5, -0.4 and 0.01 (the floor, 0.05) m/s the quadratic form is ``w_t`` times
    0.25 + 0.04 + 0.0025."""
    th = np.array([0.0, math.pi / 2, math.pi])
    u = np.array([[0.5, 0.02], [-0.04, 0.5], [-0.5, 0.0]])
    r = tc.rate_changes(u, th, 0.2, 0.2, 0.3)
    np.testing.assert_allclose(r, [-1.0, 0.5, -1.0], atol=1e-12)
    hess, grad = tc.turn_cost(th, np.array([0.5, -0.4, 0.01]), 0.2, 0.2, 0.7, 0.3)
    x = u.reshape(-1)
    const = 0.7 * (0.5 * 0.3 / 0.2) ** 2  # w_t |s c|^2, c = (-w(-1) / tau, 0, 0)
    assert 0.5 * x @ hess @ x + grad @ x + const == pytest.approx(0.7 * 0.2925, abs=1e-9)
    d = tc.rate_rows(th, 0.2, 0.2)
    np.testing.assert_allclose(d @ x + tc.rate_offset(3, 0.2, 0.3), r, atol=1e-12)


def test_plan_speeds_are_the_shifted_plan_along_its_headings() -> None:
    """Step 0 runs at the executed speed; later steps at the plan's speed along the
    predicted heading (0.3 m/s at pi/2 from u = (0, 0.3); -0.2 backwards at 0)."""
    v = tc.plan_speeds(np.array([0.0, math.pi / 2, 0.0]),
                       np.array([[9.0, 9.0], [0.0, 0.3], [-0.2, 0.5]]), 0.45)
    np.testing.assert_allclose(v, [0.45, 0.3, -0.2], atol=1e-12)


def test_plan_headings_follow_the_shifted_plan() -> None:
    """u(k) runs at the heading the previous plan reaches after k steps: 0.2 rad/s for
    two steps of 0.2 s from 0.1 rad; the last input of the shift is left out."""
    u_sh = np.array([[0.0, 0.04], [0.0, 0.04], [0.3, 0.0]])
    th = tc.plan_headings(0.1, u_sh, 0.2, 0.2, 1.0)
    assert len(th) == 3
    assert th[1] == pytest.approx(0.1 + 0.2 * 0.2 * math.cos(0.1), abs=1e-12)
    assert th[2] > th[1] > th[0] == 0.1


def _turning_structure(weight: float, th: np.ndarray, w_last: float):
    """A free MPC QP (N 8) whose reference lies to the chair's left and behind its
    line, so the plan turns; with the turn-rate cost at headings ``th`` if ``weight``."""
    p = replace(MpcParams(), horizon=8, turn_rate_weight=weight)
    st = free_structure(p)
    st.set_last_command(np.array([0.4, 0.0]))
    if weight > 0.0:
        st.set_heading_cost(*tc.turn_cost(th, np.full(len(th), 0.4), p.eps, p.tau, weight,
                                       w_last))
    st.set_cost(np.zeros(2), np.array([0.3, 1.2]))
    r = st.layout.r_acc  # acceleration rows open: the cost alone shapes the plan
    st.l[r:r + 4 * p.horizon], st.u[r:r + 4 * p.horizon] = -INF, INF
    return p, st


def test_the_cost_gives_smaller_turn_rate_changes() -> None:
    """Hand scene: driving along x at 0.4 m/s with the goal up to the left, the plan's
    turn-rate changes (at the plan's headings) shrink with the cost, the first one
    (against the executed turn rate, 0) included."""
    th = np.zeros(8)
    out = {}
    for w in (0.0, 3.0):
        p, st = _turning_structure(w, th, 0.0)
        ws = ActiveSetWorkspace(max_iter=500, time_limit=10.0)
        ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
        if w > 0.0:
            ws.update_block(st.P_uu)
        res = ws.solve()
        assert res.usable
        out[w] = tc.rate_changes(res.x[:16].reshape(8, 2), th, p.eps, p.tau, 0.0)
    assert np.sum(out[3.0] ** 2) < 0.5 * np.sum(out[0.0] ** 2)
    assert abs(out[3.0][0]) < 0.7 * abs(out[0.0][0])


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_update_block_equals_a_fresh_setup(backend: str) -> None:
    """The solver set up with the constant Hessian and given this step's block solves
    the QP as one set up with that block from the start (both backends)."""
    th = np.array([0.0, 0.1, 0.3, 0.6, 0.8, 0.9, 1.0, 1.0])
    p, st = _turning_structure(0.2, th, 0.15)
    coo = st.P.tocoo()
    inb = (coo.row < 16) & (coo.col < 16)
    data = np.where(inb, st.P_uu[np.minimum(coo.row, 15), np.minimum(coo.col, 15)], coo.data)
    p_new = sp.csc_matrix((data, (coo.row, coo.col)), shape=st.P.shape)
    p_new.sort_indices()
    xs = []
    for fresh in (False, True):
        ws = (ActiveSetWorkspace(max_iter=500, time_limit=10.0) if backend == "activeset"
              else OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000,
                                 polishing=True, time_limit=100.0))
        ws.setup(p_new if fresh else st.P, st.q, st.a_matrix(), st.l, st.u)
        prev = np.full(st.layout.n, -1, dtype=np.int64)  # as the controller's (workspace)
        prev[2:16] = np.arange(14)
        ws.prefix_chains(prev)
        if not fresh:
            ws.update_block(st.P_uu)
        res = ws.solve()
        assert res.usable
        xs.append(res.x)
    np.testing.assert_allclose(xs[0], xs[1], atol=1e-9 if backend == "activeset" else 1e-5)


def test_update_block_rejects_a_block_joined_to_the_rest() -> None:
    """A block whose columns P joins to others (here one short of the inputs' block)."""
    p, st = _turning_structure(0.2, np.zeros(8), 0.0)
    ws = ActiveSetWorkspace(max_iter=50, time_limit=1.0)
    ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
    with pytest.raises(ValueError, match="leading block"):
        ws.update_block(st.P_uu[:15, :15])


def test_velocity_jacobian_matches_finite_differences() -> None:
    """C's velocities of a turning plan and their derivative in U against central
    differences of the rollout (``chair_velocities``; no turn-rate clipping)."""
    rng = np.random.default_rng(1)
    u0 = rng.normal(size=(6, 2)) * 0.3
    v0, g = tc.velocity_jacobian(0.4, u0, 0.2, 0.2, 100.0)
    np.testing.assert_allclose(v0, tc.chair_velocities(0.4, u0, 0.2, 0.2, 100.0).reshape(-1),
                               atol=1e-12)
    num = np.zeros_like(g)
    for j in range(12):
        du = np.zeros(12)
        du[j] = 1e-6
        hi = tc.chair_velocities(0.4, u0 + du.reshape(6, 2), 0.2, 0.2, 100.0)
        lo = tc.chair_velocities(0.4, u0 - du.reshape(6, 2), 0.2, 0.2, 100.0)
        num[:, j] = (hi - lo).reshape(-1) / 2e-6
    np.testing.assert_allclose(g, num, atol=1e-8)


def test_chair_jerk_cost_at_the_plan_is_its_jerk() -> None:
    """Hand example: at heading 0, after C moved at 0.3 then 0.4 m/s along x, a plan of
    P at (0.5, 0) m/s every step has C's jerks (0.5 - 0.8 + 0.3) / tau^2 = 0, then
    (0.5 - 1.0 + 0.4) / tau^2 = -2.5 m/s^3, then 0: the cost at the plan itself (where
    the linearisation is exact) is ``w_j`` 6.25; at U = 0 (linear there too, the
    headings held) it is ``w_j`` times the history's own jerks squared."""
    u0 = np.tile([0.5, 0.0], (5, 1))
    hist = np.array([[0.4, 0.0], [0.3, 0.0]])
    hess, grad = tc.chair_jerk_cost(0.0, u0, hist, 0.2, 0.2, 1.0, 0.8)
    const = 0.8 * (((-2.0 * 0.4 + 0.3) / 0.04) ** 2 + (0.4 / 0.04) ** 2)  # value at U = 0
    x = u0.reshape(-1)
    assert 0.5 * x @ hess @ x + grad @ x + const == pytest.approx(0.8 * 6.25, abs=1e-9)


def test_horizon_jerk_in_the_loop_lowers_c_jerk() -> None:
    """Closed loop (unicycle) on a free route with a turn: with ``horizon_jerk_weight``
    the executed commands' RMS jerk of C is lower than without it."""
    veh = VehicleParams()
    rms = {}
    for w in (0.0, 1.0):
        p = replace(MpcParams(), horizon_jerk_weight=w, time_limit=1e3)
        ws = make_controller(p, veh, np.array([[3.0, 0.0, np.nan], [3.0, 3.0, np.nan]]))
        pose = np.zeros(3)
        vel = []
        for _ in range(60):
            out = controller_step(ws, pose, 0.0, Obstacles())
            v, om = saturate_command(out.v, out.w, veh)
            notify_applied(ws, v, om, pose)
            vel.append(v * np.array([math.cos(pose[2]), math.sin(pose[2])]))
            pose = integrate_unicycle(pose, v, om, p.tau)
        j = np.diff(np.array(vel), 2, axis=0) / p.tau**2
        rms[w] = float(np.sqrt(np.mean(np.sum(j**2, axis=1))))
    assert rms[1.0] < 0.8 * rms[0.0]


def test_contact_times_match_a_sampled_search() -> None:
    """Against brute force: the first of 40,001 samples over 8 s where a person's centre
    is within the radius of the moving point (random crowds, some within already)."""
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 8.0, 40_001)
    for _ in range(20):
        c, v = rng.uniform(-1, 1, 2), rng.uniform(-0.7, 0.7, 2)
        pos, vel = rng.uniform(-4, 4, (8, 2)), rng.uniform(-1.5, 1.5, (8, 2))
        got = tc.contact_times(c, v, pos, vel, 0.87)
        for i in range(8):
            gap = np.hypot(*(pos[i] + t[:, None] * (vel[i] - v) - c).T)
            inside = np.flatnonzero(gap <= 0.87)
            want = t[inside[0]] if len(inside) else np.inf
            if np.isinf(want):
                assert got[i] > 8.0
            else:
                assert got[i] == pytest.approx(want, abs=2e-4)
    # an unseen centre (NaN) never meets the chair; a NaN velocity stands
    got = tc.contact_times(np.zeros(2), np.array([0.5, 0.0]),
                           np.array([[np.nan, np.nan], [2.0, 0.0]]),
                           np.array([[-1.0, 0.0], [np.nan, np.nan]]), 0.87)
    assert got[0] == np.inf and got[1] == pytest.approx((2.0 - 0.87) / 0.5)


def test_jerk_fade_is_the_soonest_contact_over_the_fade() -> None:
    """Hand example: a walker 3 m ahead closing at 0.5 m/s on a chair driving at 0.5 m/s
    meets its 0.87 m disc after (3 - 0.87) / 1 = 2.13 s; one beside it at 1 m lateral
    never does. Share 2.13 / 3 with a 3 s fade, 1 with 2 s, 1 with no fade; among nobody
    1 at ``FADE_MPS`` (0.2 m/s) and 0 just below it or at rest."""
    pos = np.array([[3.0, 0.0], [0.0, 1.0]])
    vel = np.array([[-0.5, 0.0], [0.5, 0.0]])
    c, v = np.zeros(2), np.array([0.5, 0.0])
    p = replace(MpcParams(), horizon_jerk_fade=0.0)
    p3 = replace(p, horizon_jerk_fade=3.0)
    assert tc.FADE_MPS == 0.2
    assert tc.jerk_fade(p3, c, v, 0.5, pos, vel, 0.87) == pytest.approx(2.13 / 3.0)
    assert tc.jerk_fade(replace(p, horizon_jerk_fade=2.0), c, v, 0.5, pos, vel, 0.87) == 1.0
    assert tc.jerk_fade(p, c, v, 0.5, pos, vel, 0.87) == 1.0
    assert tc.jerk_fade(p, c, v, 0.0, pos, vel, 0.87) == 1.0
    assert tc.jerk_fade(p3, c, v * 0.4, 0.2, pos[:0], vel[:0], 0.87) == 1.0
    assert tc.jerk_fade(p3, c, v * 0.38, -0.19, pos[:0], vel[:0], 0.87) == 0.0
    assert tc.jerk_fade(p3, c, v * 0, 0.0, pos[1:], vel[1:], 0.87) == 0.0


def test_the_step_prices_c_jerk_by_the_soonest_contact(monkeypatch: pytest.MonkeyPatch) -> None:
    """The controller's step hands the fade's share to the cost, for a chair driving at
    0.5 m/s along x: 0 with a walker within the chair's disc (circumradius plus a body)
    now, (3 - 0.87) / 3 for one 3 m ahead walking at it at 0.5 m/s, 1 for one walking
    away; 0 for a chair at 0.1 m/s with that one."""
    veh = VehicleParams()
    shares = []
    plan_cost = tc.plan_cost

    def spy(*a: object) -> tuple[np.ndarray, np.ndarray]:
        shares.append(a[-1])
        return plan_cost(*a)

    monkeypatch.setattr(tc, "plan_cost", spy)
    p = replace(MpcParams(), horizon_jerk_weight=0.5, horizon_jerk_fade=3.0, time_limit=1e3)
    radius = veh.circumradius + 0.25
    for speed, at, vel, want in ((0.5, (0.6, 0.3), (0.0, 0.0), 0.0),
                                 (0.5, (3.0, 0.0), (-0.5, 0.0), (3.0 - radius) / 3.0),
                                 (0.5, (3.0, 0.0), (1.0, 0.0), 1.0),
                                 (0.1, (3.0, 0.0), (1.0, 0.0), 0.0)):
        ws = make_controller(p, veh, np.array([[6.0, 3.0, np.nan]]))
        notify_applied(ws, speed, 0.0, np.zeros(3))
        controller_step(ws, np.zeros(3), speed,
                        Obstacles(ped_pos=np.array([at]), ped_vel=np.array([vel])))
        assert shares[-1] == pytest.approx(want)
