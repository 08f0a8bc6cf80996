"""One QP solve of the controller, warm or cold (thesis 4.5, SPEC 3).

Warm: the previous solution (or a candidate's own), shifted one step, or another
candidate's solution of this step. Cold: a dual guess from a forward pass through the
acceleration and speed rows, so the dual active-set method starts near its optimum. A
failing backend never raises.
"""

from __future__ import annotations

import numpy as np

from hawheel_core.mpc.solver import QpResult
from hawheel_core.mpc.workspace import ControllerWorkspace


def cold_seed(ws: ControllerWorkspace, coef: np.ndarray, lo: np.ndarray, hi: np.ndarray
               ) -> np.ndarray:
    """Dual guess (m,) for a cold start (OSQP sign convention: < 0 lower, > 0 upper).

    The bounds ``e_j >= 0`` carry the multiplier ``w1 - sum_i lambda_ij ~ w1`` (seeded at
    ``w1``: OSQP would need hundreds of iterations to build it up). The acceleration
    and speed rows that a forward pass finds saturated get a unit multiplier: the
    unconstrained plan ``-P_uu^-1 q_u`` is followed step by step, each ``u(i)`` clipped
    to ``u(i-1) +- dv_max`` per axis and then scaled into the speed rows. The dual
    active-set method only needs the signs; a wrong guess is dropped in its phase 0.
    """
    st, p = ws.struct, ws.params
    lay = st.layout
    N, K = lay.horizon, lay.n_speed
    y = np.zeros(lay.m)
    y[lay.r_e:] = -st.q[lay.i_e:]
    want = -(st.P_uu_inv @ st.q[: 2 * N]).reshape(N, 2)
    prev = ws.u_last.astype(float)
    dv = p.dv_max
    for i in range(N):
        du = want[i] - prev
        ui = prev + np.clip(du, -dv, dv)
        for a in range(2):
            if du[a] > dv:
                y[lay.r_acc + 4 * i + 2 * a] = 1.0
            elif du[a] < -dv:
                y[lay.r_acc + 4 * i + 2 * a + 1] = -1.0
        val = coef[i] @ ui
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.min(np.concatenate([
                np.where(val > hi[i], hi[i] / val, 1.0), np.where(val < lo[i], lo[i] / val, 1.0)]))
        if scale < 1.0:
            k = int(np.argmax(np.maximum(val - hi[i], lo[i] - val)))
            y[lay.r_speed + i * K + k] = 1.0 if val[k] > hi[i, k] else -1.0
            ui = ui * max(scale, 0.0)
        prev = ui
    return y


def solve_qp(ws: ControllerWorkspace, speed: tuple | None,
             warm: tuple[np.ndarray, np.ndarray] | None = None,
             fresh: QpResult | None = None, max_iter: int | None = None) -> QpResult:
    """Update, warm start and solve the QP as it stands in ``ws.struct``; never raises.

    The warm start, first that applies: ``fresh``, a solution of this step's QP with
    other rows or cost (another passing candidate: its active set, unshifted); ``warm``
    (x, y) of the last step (shifted); the previous solution (shifted); the cold seed
    from the speed rows ``speed``. ``max_iter`` caps this solve (a step's budget,
    ``mpc.step_iter_budget``)."""
    st, qp = ws.struct, ws.qp
    lay = st.layout
    try:
        qp.update_gathered(st.q, st.l, st.u, st.values, st.perm)
        if not np.array_equal(st.spos_price, st.spos_price_set):  # a passing slot's price
            qp.update_diagonal(np.arange(lay.i_spos, lay.i_spos + lay.slots),
                               2.0 * st.spos_price)
            st.spos_price_set[:] = st.spos_price
        if not st.P_uu_set:  # the turn-rate cost's Hessian (mpc.turn_cost)
            qp.update_block(st.P_uu)
            st.P_uu_set = True
        if fresh is not None and fresh.usable and len(fresh.y) == lay.m:
            qp.warm_start(fresh.x, fresh.y)
        elif warm is not None and len(warm[0]) == lay.n and len(warm[1]) == lay.m:
            qp.warm_start(warm[0][ws._shift_x], warm[1][ws._shift_y])
        elif ws.x_prev is not None and ws.y_prev is not None:
            qp.warm_start(ws.x_prev[ws._shift_x], ws.y_prev[ws._shift_y])
        else:
            qp.warm_start(np.zeros(lay.n), cold_seed(ws, *speed))
        return qp.solve() if max_iter is None else qp.solve(max_iter)
    except Exception:  # noqa: BLE001 - whatever the backend says, the loop must go on
        return QpResult(np.full(lay.n, np.nan), np.full(lay.m, np.nan), "error", 0, 0.0)
