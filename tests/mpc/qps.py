"""Random strictly convex QPs and a KKT check for tests/mpc/test_activeset*.py; an MPC
QP with every row open for test_problem.py and test_shaper.py."""

from __future__ import annotations

import numpy as np

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc.problem import INF, QpLayout, QpStructure
from hawheel_core.params import MpcParams


def free_structure(p: MpcParams) -> QpStructure:
    """The MPC's QP with open speed rows and one inactive position slot."""
    st = QpStructure(p, QpLayout(p.horizon, 1, cons.n_speed_rows(p)))
    coef, _, _ = cons.speed_rows(p, np.zeros((p.horizon, 2)), True)
    N, K = p.horizon, st.layout.n_speed
    st.set_speed_rows(coef, np.full((N, K), -INF), np.full((N, K), INF))
    st.set_position_rows(np.zeros(2), np.zeros((1, N, 2)), np.zeros((1, N)),
                         np.zeros((1, N), bool), p.dl_sl)
    return st


def random_qp(rng: np.random.Generator, n: int, m: int, n_eq: int = 0, dup: int = 0,
              zero: int = 0):
    """Strictly convex QP, feasible (interior point x0): one-sided, equality, duplicated
    (identical normals) and all-zero rows."""
    M = rng.normal(size=(n, n))
    Pd = M @ M.T + 0.3 * np.eye(n)
    q = rng.normal(size=n) * 4.0
    A = rng.normal(size=(m, n))
    if dup:
        A[-dup:] = A[:dup]
    if zero:
        A[dup:dup + zero] = 0.0
    x0 = rng.normal(size=n) * 0.1
    ax0 = A @ x0
    l = ax0 - rng.uniform(0.02, 0.3, m)
    u = ax0 + rng.uniform(0.02, 0.3, m)
    if dup:
        l[-dup:], u[-dup:] = l[:dup], u[:dup]
    l[1::4] = -np.inf
    u[2::5] = np.inf
    if n_eq:
        rows = rng.choice(np.arange(dup + zero, m - dup), n_eq, replace=False)
        l[rows] = u[rows] = ax0[rows]
    return Pd, q, A, l, u


def check_kkt(Pd, q, A, l, u, x, y, tol: float = 1e-7) -> None:
    """Assert (x, y) is a KKT pair of min 1/2 x'Pd x + q'x s.t. l <= Ax <= u (OSQP's sign
    convention: y > 0 at an upper bound, y < 0 at a lower one)."""
    np.testing.assert_allclose(Pd @ x + q + A.T @ y, 0.0, atol=tol)
    ax = A @ x
    assert np.all(ax >= l - tol) and np.all(ax <= u + tol)
    hi, lo = y > 0, y < 0
    assert np.all(np.abs(y[hi] * (u - ax)[hi]) < tol)
    assert np.all(np.abs(y[lo] * (ax - l)[lo]) < tol)
