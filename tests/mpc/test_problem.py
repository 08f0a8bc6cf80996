"""Prediction matrices, condensed cost and the fixed-sparsity assembly (mpc.problem)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc.problem import (
    INF,
    QpLayout,
    QpStructure,
    condensed_cost,
    prediction_matrices,
)
from hawheel_core.mpc.solver import OsqpWorkspace
from hawheel_core.params import MpcParams
from tests.mpc.qps import free_structure


def test_terminal_weight_default_is_9_67() -> None:
    p = MpcParams()
    assert p.s == pytest.approx(9.67, abs=5e-3)
    # s solves the scalar Lyapunov equation (4.1) with the auxiliary law u = k xi.
    a_cl = 1.0 + p.tau * p.k_aux
    assert a_cl * p.s * a_cl - p.s == pytest.approx(-(p.q + p.k_aux**2 * p.r))


def test_prediction_matrices_reintegrate() -> None:
    rng = np.random.default_rng(1)
    n, tau = 7, 0.2
    abar, bbar = prediction_matrices(n, tau)
    xi0 = rng.normal(size=2)
    u = rng.normal(size=(n, 2))
    xi = [xi0]
    for i in range(n):
        xi.append(xi[-1] + tau * u[i])
    np.testing.assert_allclose(abar @ xi0 + bbar @ u.reshape(-1), np.concatenate(xi))


def _riccati_first_gain(p: MpcParams) -> float:
    """Finite-horizon LQR (scalar per axis): u(0) = -K0 x(0) with terminal weight s."""
    a, b = 1.0, p.tau
    pk = p.s
    k = 0.0
    for _ in range(p.horizon):
        k = b * pk * a / (p.r + b * pk * b)
        pk = p.q + a * pk * a - a * pk * b * k
    return k


def _unconstrained_structure(p: MpcParams) -> QpStructure:
    st = free_structure(p)
    N, r = p.horizon, st.layout.r_acc
    st.l[r:r + 4 * N] = -INF
    st.u[r:r + 4 * N] = INF
    return st


def test_unconstrained_qp_matches_normal_equations_and_riccati() -> None:
    p = MpcParams(jerk_weight=0.0, accel_weight=0.0)  # the thesis's cost
    st = _unconstrained_structure(p)
    xi0, ref = np.array([0.3, -1.2]), np.array([2.0, 1.5])
    st.set_cost(xi0, ref)
    ws = OsqpWorkspace(eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=True,
                       time_limit=100.0)
    ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
    res = ws.solve()
    assert res.usable
    u_qp = res.x[: 2 * p.horizon]
    p_uu, g = condensed_cost(p)
    u_cf = -np.linalg.solve(p_uu, g @ np.tile(xi0 - ref, p.horizon + 1))
    np.testing.assert_allclose(u_qp, u_cf, atol=1e-6)
    k0 = _riccati_first_gain(p)
    np.testing.assert_allclose(u_cf[:2], -k0 * (xi0 - ref), atol=1e-9)
    # The slacks stay at zero when nothing is active.
    assert np.all(np.abs(res.x[2 * p.horizon:]) < 1e-6)


def test_smoothing_cost_equals_direct_cost_and_its_optimum() -> None:
    """The QP's cost with the acceleration and jerk terms (u(-1), u(-2) the last two
    applied commands) equals the cost summed step by step, and OSQP's unconstrained
    optimum solves its normal equations."""
    p = replace(MpcParams(), horizon=6, accel_weight=0.7, jerk_weight=0.3)
    st = _unconstrained_structure(p)
    rng = np.random.default_rng(5)
    xi0, u1, u2 = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    ref = rng.normal(size=(p.horizon + 1, 2))
    u_ref = rng.normal(size=(p.horizon, 2)) * 0.3
    st.set_last_command(u2)  # u(-2)
    st.set_last_command(u1)  # u(-1)
    r = st.layout.r_acc
    st.l[r:r + 4 * p.horizon], st.u[r:r + 4 * p.horizon] = -INF, INF  # unconstrained again
    st.set_cost(xi0, ref, u_ref)
    tau, n = p.tau, p.horizon

    def direct(u: np.ndarray) -> float:
        xi = np.vstack([xi0, xi0 + tau * np.cumsum(u, axis=0)])
        j = p.q * np.sum((xi[:-1] - ref[:-1]) ** 2) + p.s * np.sum((xi[-1] - ref[-1]) ** 2)
        j += p.r * np.sum((u - u_ref) ** 2)
        hist = np.vstack([u2, u1, u])
        acc = (hist[2:] - hist[1:-1]) / tau
        jerk = (hist[2:] - 2.0 * hist[1:-1] + hist[:-2]) / tau**2
        return j + p.accel_weight * np.sum(acc**2) + p.jerk_weight * np.sum(jerk**2)

    pu = st.P.toarray()
    pu = (np.triu(pu) + np.triu(pu, 1).T)[: 2 * n, : 2 * n]
    qu = st.q[: 2 * n]
    u_a, u_b = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    quad = [0.5 * x.reshape(-1) @ pu @ x.reshape(-1) + qu @ x.reshape(-1) for x in (u_a, u_b)]
    assert direct(u_a) - quad[0] == pytest.approx(direct(u_b) - quad[1], rel=1e-9, abs=1e-9)
    ws = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True,
                       time_limit=100.0)
    ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
    res = ws.solve()
    assert res.usable
    np.testing.assert_allclose(res.x[: 2 * n], np.linalg.solve(pu, -qu), atol=1e-6)


def test_condensed_cost_equals_direct_cost() -> None:
    p = replace(MpcParams(), horizon=6)
    rng = np.random.default_rng(3)
    p_uu, g = condensed_cost(p)
    abar, bbar = prediction_matrices(p.horizon, p.tau)
    xi0, ref = rng.normal(size=2), rng.normal(size=2)
    u = rng.normal(size=2 * p.horizon)
    xi = (abar @ xi0 + bbar @ u).reshape(-1, 2)
    direct = (p.q * np.sum((xi[:-1] - ref) ** 2) + p.r * np.sum(u**2)
              + p.s * np.sum((xi[-1] - ref) ** 2))
    const = direct - (0.5 * u @ p_uu @ u + (g @ np.tile(xi0 - ref, p.horizon + 1)) @ u)
    # The constant must not depend on U: compare with U = 0.
    xi_0 = np.tile(xi0, (p.horizon + 1, 1))
    j0 = p.q * np.sum((xi_0[:-1] - ref) ** 2) + p.s * np.sum((xi_0[-1] - ref) ** 2)
    assert const == pytest.approx(j0)


def test_assembly_rows_match_definitions() -> None:
    """A (from the CSC pattern and the value permutation) times a random Ubar equals
    the row definitions of the module docstring."""
    p = replace(MpcParams(), horizon=5)
    S, N = 3, p.horizon
    st = QpStructure(p, QpLayout(N, S, cons.n_speed_rows(p)))
    rng = np.random.default_rng(7)
    h = rng.normal(size=(S, N, 2))
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    lim = rng.normal(size=(S, N))
    active = np.array([[True] * N, [False] * N, [True] * N])
    xi0 = rng.normal(size=2)
    st.set_position_rows(xi0, h, lim, active, p.dl_sl)
    coef, lo, hi = cons.speed_rows(p, np.zeros((N, 2)), True)
    st.set_speed_rows(coef, lo, hi)
    u_last = rng.normal(size=2) * 0.1
    st.set_last_command(u_last)
    a = st.a_matrix()
    assert a.has_sorted_indices
    for c in range(a.shape[1]):  # sorted row indices per column
        col = a.indices[a.indptr[c]:a.indptr[c + 1]]
        assert np.all(np.diff(col) > 0)
    lay = st.layout
    x = rng.normal(size=lay.n)
    U = x[: 2 * N].reshape(N, 2)
    s_pos, s_acc, e = x[lay.i_spos:lay.i_sacc], x[lay.i_sacc:lay.i_e], x[lay.i_e:]
    ax = a @ x
    xi = xi0 + p.tau * np.cumsum(U, axis=0)  # xi(1..N)
    for j in range(S):
        for i in range(N):
            row = j * N + i
            if active[j, i]:
                assert ax[row] == pytest.approx(h[j, i] @ (xi[i] - xi0) - p.dl_sl * s_pos[j] - e[j])
                assert st.u[row] == pytest.approx(lim[j, i] - p.dl_sl - h[j, i] @ xi0)
            else:
                assert ax[row] == 0.0 and st.u[row] == INF
    K = lay.n_speed
    for i in range(N):
        for k in range(K):
            assert ax[lay.r_speed + i * K + k] == pytest.approx(coef[i, k] @ U[i])
    prev = np.vstack([np.zeros((1, 2)), U[:-1]])
    for i in range(N):
        for a_ in range(2):
            base = lay.r_acc + 4 * i + 2 * a_
            du = U[i, a_] - prev[i, a_]
            assert ax[base] == pytest.approx(du - s_acc[a_])
            assert ax[base + 1] == pytest.approx(du + s_acc[a_])
    # u(-1) sits in the bounds of step 0.
    assert st.u[lay.r_acc] == pytest.approx(p.dv_max + u_last[0])
    assert st.l[lay.r_acc + 3] == pytest.approx(-p.dv_max + u_last[1])
    np.testing.assert_allclose(ax[lay.r_slack:], x[lay.i_spos:])


def test_position_values_keep_the_pattern_when_inactive() -> None:
    """Inactive rows keep explicit zeros: the nnz count never changes."""
    p = MpcParams()
    st = QpStructure(p, QpLayout(p.horizon, 2, cons.n_speed_rows(p)))
    nnz = st.a_matrix().nnz
    N = p.horizon
    st.set_position_rows(np.zeros(2), np.zeros((2, N, 2)), np.zeros((2, N)),
                         np.zeros((2, N), bool), 0.5)
    assert len(st.a_data()) == nnz == st.nnz_A


def _solve_exactly(st: QpStructure):
    """The structure's QP solved by the active-set solver to its exact optimum."""
    from hawheel_core.mpc.activeset import ActiveSetWorkspace

    ws = ActiveSetWorkspace(max_iter=100000, time_limit=100.0)
    ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
    res = ws.solve()
    assert res.usable
    return res


def _accelerating_qp(weight: float, push: float | None = None, v_last: float | None = None
                     ) -> tuple[MpcParams, QpLayout, np.ndarray]:
    """The exact optimum (dual active set) from rest towards a far reference, no speed
    limit; ``push``: one position row makes P gain ``push`` [m/s] beyond ``dv_max`` in
    x in the executed step (``xi_x(1) >= tau (dv_max + push)``); ``v_last``: the
    executed slack priced at that speed of C (``set_first_slack_price``)."""
    p = replace(MpcParams(), horizon=6, first_slack_weight=weight)
    N = p.horizon
    lay = QpLayout(N, 1, cons.n_speed_rows(p), first_slack=weight > 0.0)
    st = QpStructure(p, lay)
    coef, _, _ = cons.speed_rows(p, np.zeros((N, 2)), True)
    st.set_speed_rows(coef, np.full((N, lay.n_speed), -INF), np.full((N, lay.n_speed), INF))
    h, lim, active = np.zeros((1, N, 2)), np.zeros((1, N)), np.zeros((1, N), bool)
    if push is not None:
        h[0, 0], lim[0, 0], active[0, 0] = (-1.0, 0.0), -p.tau * (p.dv_max + push), True
    st.set_position_rows(np.zeros(2), h, lim, active, p.dl_sl)
    st.set_last_command(np.zeros(2))
    if v_last is not None:
        st.set_first_slack_price(v_last)
    st.set_cost(np.zeros(2), np.array([5.0, 2.0]))
    res = _solve_exactly(st)
    return p, lay, res.x


def test_executed_step_keeps_dv_max_with_its_own_priced_slack() -> None:
    """``first_slack_weight``: the rows of u(0) take their own slack at a linear price,
    so the executed command keeps ``dv_max`` while the later steps still use the shared
    slack; the thesis (0) hands the shared slack to u(0) too."""
    for weight in (0.0, 1e4):
        p, lay, x = _accelerating_qp(weight)
        U = x[: 2 * p.horizon].reshape(p.horizon, 2)
        du = np.abs(np.diff(np.vstack([np.zeros(2), U]), axis=0))
        assert du[1:].max() > p.dv_max + 0.01  # the plan accelerates with the slack
        if weight == 0.0:
            assert du[0].max() > p.dv_max + 0.01
        else:
            assert du[0].max() <= p.dv_max + 1e-7
            assert np.all(x[lay.i_sacc0:lay.i_sacc0 + 2] <= 1e-7)


def test_executed_step_slack_still_keeps_a_position_row() -> None:
    """With the priced slack the executed step still exceeds ``dv_max`` where a position
    row needs it (the emergency path): the row holds without the exact penalty."""
    push = 0.03
    p, lay, x = _accelerating_qp(1e4, push)
    assert x[0] >= p.dv_max + push - 1e-6
    assert x[lay.i_sacc0] == pytest.approx(push, abs=1e-6)
    assert np.all(x[lay.i_e:] <= 1e-7)


def test_executed_step_slack_is_free_at_rest_and_full_price_at_speed() -> None:
    """The executed step's slack costs ``first_slack_weight (|v_last| / v_max)^2``: at
    rest the chair starts as the thesis's does, at full speed it keeps ``dv_max``."""
    for v_last, free in ((0.0, True), (0.7, False)):
        p, lay, x = _accelerating_qp(1e4, v_last=v_last)
        du0 = np.abs(x[:2]).max()
        if free:
            assert du0 > p.dv_max + 0.004  # (its own slack: it serves u(0) alone)
        else:
            assert du0 <= p.dv_max + 1e-7


def _turning_qp(turn: bool, u_last: np.ndarray) -> tuple[MpcParams, np.ndarray]:
    """The exact optimum (dual active set) at heading 0 with a reference far to the left,
    speed rows as configured; ``turn``: the executed step's turn row (``mpc.turn_row``)."""
    p = replace(MpcParams(), horizon=6, turn_row=turn)
    N = p.horizon
    lay = QpLayout(N, 1, cons.n_speed_rows(p))
    st = QpStructure(p, lay)
    st.set_speed_rows(*cons.speed_rows(p, np.zeros((N, 2)), False, 0.0, u_last))
    if turn:
        st.set_turn_row(cons.turn_column(p), *cons.turn_row(p, 0.0, u_last, 1.0))
    st.set_position_rows(np.zeros(2), np.zeros((1, N, 2)), np.zeros((1, N)),
                         np.zeros((1, N), bool), p.dl_sl)
    st.set_last_command(u_last)
    st.set_cost(np.zeros(2), np.array([0.5, 6.0]))
    res = _solve_exactly(st)
    return p, res.x[: 2 * N].reshape(N, 2)


def test_turn_row_keeps_the_executed_turn_rate_within_w_max() -> None:
    """Heading 0, so P's sideways velocity is eps w: pulled to the left from w = 0.9
    rad/s, the thesis's rows let u(0) ask for more than w_max = 1 rad/s (the loop then
    scales v down with w); the turn row keeps |u_y(0)| <= eps w_max, the later steps
    are free."""
    u_last = np.array([0.3, 0.18])
    p, U = _turning_qp(False, u_last)
    assert U[0, 1] > p.eps * 1.0 + 0.02
    p, U = _turning_qp(True, u_last)
    assert abs(U[0, 1]) <= p.eps * 1.0 + 1e-7
    assert U[1:, 1].max() > p.eps * 1.0 + 0.02


def test_turn_row_is_relaxed_to_what_the_executed_step_reaches() -> None:
    """From a last command already beyond the limit (``n' u_last`` 0.35 m/s, eps w_max 0.2)
    the bound is what braking within dv_max reaches, 0.35 - dv_max: never infeasible."""
    p = replace(MpcParams(), turn_row=True)
    n, lo, hi = cons.turn_row(p, 0.0, np.array([0.2, 0.35]), 1.0)
    np.testing.assert_allclose(n, [0.0, 1.0], atol=1e-12)
    assert lo == pytest.approx(-p.eps * 1.0)
    assert hi == pytest.approx(0.35 - p.dv_max)
    _, U = _turning_qp(True, np.array([0.2, 0.35]))
    assert U[0, 1] <= 0.35 - p.dv_max + 1e-7
