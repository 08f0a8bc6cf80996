"""Condensed MPC problem of thesis ch. 4 in OSQP standard form (SPEC section 3).

Model (thesis eq. 4.4): P as a double integrator, ``Xi = Abar xi(0) + Bbar U``. Cost:
the thesis's ``sum |xi(i) - ref|_Q^2 + |u(i)|_R^2 + |xi(N) - ref|_S^2`` plus the slack
weights (``ref(i)`` and the feed-forward ``|u(i) - u_ref(i)|_R^2`` when tracking a
trajectory), and beyond the thesis P's commanded acceleration and jerk ``w_a |(u(i) -
u(i-1)) / tau|^2 + w_j |(u(i) - 2 u(i-1) + u(i-2)) / tau^2|^2`` (``u(-1)``, ``u(-2)``
the last two applied commands), u(0)'s anchor ``w_c |(u(0) - u_c) / tau^2|^2``
(``mpc.shaper``) and the turn rate's change (``mpc.turn_cost``: ``P_uu`` per step).
Condensed: ``J = 1/2 U' P U + q' U + const``. Decision vector ``[u (2N), s_pos (S),
s_acc (2), (s_acc0 (2),) e (S)]``; rows: position (slot j, step i), speed, acceleration
against the last command, slack boxes (``s_acc0``: the executed step's own acceleration
slack, ``mpc.first_slack_weight``). :class:`QpStructure` keeps the fixed sparsity and maps each
step's values onto the CSC data order. Details: docs/internals.md "Condensed MPC
problem".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from hawheel_core.params import MpcParams

INF = np.inf
#: Curvature [1/m^2] of the exact-penalty slack (cost w1 e + e^2).
L1_CURVATURE = 1.0


def prediction_matrices(horizon: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``Abar`` (2(N+1), 2) and ``Bbar`` (2(N+1), 2N) of thesis eq. 4.4 (A = I, B = tau I)."""
    n = horizon
    abar = np.tile(np.eye(2), (n + 1, 1))
    low = np.tril(np.ones((n + 1, n)), -1)  # block (i, j) nonzero for j < i
    bbar = tau * np.kron(low, np.eye(2))
    return abar, bbar


def weight_matrices(params: MpcParams) -> tuple[np.ndarray, np.ndarray]:
    """``Qbar`` (2(N+1), 2(N+1)) = blockdiag(qI, ..., qI, sI) and ``Rbar`` (2N, 2N) = rI."""
    n = params.horizon
    qdiag = np.full(2 * (n + 1), params.q)
    qdiag[-2:] = params.s
    return np.diag(qdiag), params.r * np.eye(2 * n)


def condensed_cost(params: MpcParams) -> tuple[np.ndarray, np.ndarray]:
    """Hessian ``P_uu`` (2N, 2N) and gradient map ``G`` (2N, 2(N+1)).

    ``q_u = G (Abar xi(0) - Xi_ref)``; the unconstrained minimiser is ``-P_uu^-1 q_u``.
    """
    _, bbar = prediction_matrices(params.horizon, params.tau)
    qbar, rbar = weight_matrices(params)
    p_uu = 2.0 * (bbar.T @ qbar @ bbar + rbar)
    g = 2.0 * bbar.T @ qbar
    return p_uu, g


def varying_hessian(params: MpcParams) -> bool:
    """Does ``P_uu`` change per step (a cost at the previous plan's headings,
    ``mpc.turn_cost``: :meth:`QpStructure.set_heading_cost`)?"""
    return params.turn_rate_weight > 0.0 or params.horizon_jerk_weight > 0.0


def difference_matrices(horizon: int, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``D1`` and ``D2`` (2N, 2N): rows i of ``D1 U`` are ``(u(i) - u(i-1)) / tau``, of
    ``D2 U`` ``(u(i) - 2 u(i-1) + u(i-2)) / tau^2``, with ``u(-1) = u(-2) = 0`` (the
    last applied commands enter through :func:`difference_offsets`)."""
    n = horizon
    e = np.eye(n)
    sh = np.eye(n, k=-1)
    d1 = np.kron(e - sh, np.eye(2)) / tau
    d2 = np.kron(e - 2.0 * sh + sh @ sh, np.eye(2)) / tau**2
    return d1, d2


def difference_offsets(horizon: int, tau: float, u_last: np.ndarray, u_last2: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``c1``, ``c2`` (2N,) so that ``D1 U + c1`` and ``D2 U + c2`` are the commanded
    accelerations [m/s^2] and jerks [m/s^3] with ``u(-1) = u_last``, ``u(-2) = u_last2``
    (2,) [m/s]."""
    c1 = np.zeros(2 * horizon)
    c2 = np.zeros(2 * horizon)
    c1[:2] = -np.asarray(u_last, float) / tau
    c2[:2] = (-2.0 * np.asarray(u_last, float) + np.asarray(u_last2, float)) / tau**2
    if horizon > 1:
        c2[2:4] = np.asarray(u_last, float) / tau**2
    return c1, c2


def smoothing_cost(params: MpcParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hessian part ``2 (w_a D1'D1 + w_j D2'D2)`` (2N, 2N) and the maps ``2 w_a D1'``,
    ``2 w_j D2'`` (2N, 2N) that turn the offsets ``c1``, ``c2`` into gradient terms."""
    d1, d2 = difference_matrices(params.horizon, params.tau)
    wa, wj = float(params.accel_weight), float(params.jerk_weight)
    return (2.0 * (wa * d1.T @ d1 + wj * d2.T @ d2), 2.0 * wa * d1.T, 2.0 * wj * d2.T)


@dataclass(frozen=True)
class QpLayout:
    """Sizes and offsets of the decision vector and the constraint rows."""

    horizon: int
    """N [steps]."""
    slots: int
    """S: obstacle slots (pedestrians, fixed obstacles and walls)."""
    n_speed: int
    """Speed rows per horizon step."""
    first_slack: bool = False
    """The rows of u(0) take their own acceleration slack ``s_acc0`` (2 more variables
    and box rows; ``mpc.first_slack_weight``)."""

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return 2 * self.horizon + 2 * self.slots + 2 + self._f

    @property
    def i_spos(self) -> int:
        return 2 * self.horizon

    @property
    def i_sacc(self) -> int:
        return 2 * self.horizon + self.slots

    @property
    def _f(self) -> int:
        return 2 if self.first_slack else 0

    @property
    def i_sacc0(self) -> int:
        """The executed step's own acceleration slack (2; only with ``first_slack``)."""
        return 2 * self.horizon + self.slots + 2

    @property
    def i_e(self) -> int:
        return 2 * self.horizon + self.slots + 2 + self._f

    @property
    def r_speed(self) -> int:
        """First speed row."""
        return self.slots * self.horizon

    @property
    def r_acc(self) -> int:
        return self.r_speed + self.n_speed * self.horizon

    @property
    def r_slack(self) -> int:
        return self.r_acc + 4 * self.horizon

    @property
    def r_e(self) -> int:
        """First box row of the exact-penalty slack e."""
        return self.r_slack + self.slots + 2 + self._f

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return self.r_slack + 2 * self.slots + 2 + self._f


def _acceleration_pattern(layout: QpLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns and values of the acceleration block: (step i, axis a, sign +/-) ->
    row ``r_acc + 4 i + 2 a + sign``, ``u(i) - u(i-1) -/+ s_acc``; with
    ``layout.first_slack`` the rows of u(0) take ``s_acc0`` instead."""
    acc_rows, acc_cols, acc_vals = [], [], []
    for i in range(layout.horizon):
        for a in range(2):
            for sgn in range(2):
                r = layout.r_acc + 4 * i + 2 * a + sgn
                acc_rows.append(r)
                acc_cols.append(2 * i + a)
                acc_vals.append(1.0)
                if i > 0:
                    acc_rows.append(r)
                    acc_cols.append(2 * (i - 1) + a)
                    acc_vals.append(-1.0)
                own = i == 0 and layout.first_slack
                acc_rows.append(r)
                acc_cols.append((layout.i_sacc0 if own else layout.i_sacc) + a)
                acc_vals.append(-1.0 if sgn == 0 else 1.0)
    return np.array(acc_rows), np.array(acc_cols), np.array(acc_vals)


class QpStructure:
    """Fixed sparsity of ``P`` and ``A`` for a layout, and the per-step assembly.

    ``A`` entries are generated block by block ("my order"); ``perm`` maps them to the
    CSC data order, so ``Ax = values[perm]`` always matches the pattern given at setup.
    """

    def __init__(self, params: MpcParams, layout: QpLayout) -> None:
        self.params = params
        self.layout = layout
        self.tau = params.tau
        pos_r, pos_c = self._position_pattern()
        sp_r, sp_c = self._speed_pattern()
        acc_r, acc_c, acc_v = _acceleration_pattern(layout)
        n_sl = layout.m - layout.r_slack
        r_all = np.concatenate([*pos_r, *sp_r, acc_r, layout.r_slack + np.arange(n_sl)])
        c_all = np.concatenate([*pos_c, *sp_c, acc_c, layout.i_spos + np.arange(n_sl)])
        self._csc_order(r_all, c_all)
        self._block_offsets(len(acc_r))
        self.values = np.zeros(self.nnz_A)
        self.values[self.o_acc:self.o_slack] = acc_v
        self.values[self.o_slack:] = 1.0
        self._static_bounds()
        self._cost()

    def _position_pattern(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Rows and columns of the position block: (slot j, step i, t < i, axis) on u,
        then s_pos, e (row ``j N + i - 1``); sets the maps of the block's entries."""
        lay = self.layout
        N, S = lay.horizon, lay.slots
        i_one = np.concatenate([np.full(2 * i, i) for i in range(1, N + 1)])
        t_one = np.concatenate([np.repeat(np.arange(i), 2) for i in range(1, N + 1)])
        a_one = np.concatenate([np.tile(np.arange(2), i) for i in range(1, N + 1)])
        per = len(i_one)  # N (N + 1) entries per slot
        self.pos_slot = np.repeat(np.arange(S), per)
        self.pos_step = np.tile(i_one - 1, S)  # 0-based step index (i - 1)
        self.pos_axis = np.tile(a_one, S)
        self.n_pos_u = S * per
        self.pos_flat = (self.pos_slot * N + self.pos_step) * 2 + self.pos_axis
        r_pos = np.arange(S * N)
        rows = [self.pos_slot * N + self.pos_step, r_pos, r_pos]
        cols = [np.tile(2 * t_one + a_one, S), lay.i_spos + r_pos // N, lay.i_e + r_pos // N]
        return rows, cols

    def _speed_pattern(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Rows and columns of the speed block: K rows per step on (u_x(i), u_y(i))."""
        lay = self.layout
        r_sp = lay.r_speed + np.arange(lay.horizon * lay.n_speed)
        step_sp = np.arange(lay.horizon * lay.n_speed) // lay.n_speed
        return [r_sp, r_sp], [2 * step_sp, 2 * step_sp + 1]

    def _csc_order(self, r_all: np.ndarray, c_all: np.ndarray) -> None:
        """``perm`` (my order -> CSC data order: by column, then row) and A's pattern."""
        order = np.lexsort((r_all, c_all))
        self.perm = order  # data = my_values[perm]
        indptr = np.zeros(self.layout.n + 1, dtype=np.int64)
        np.add.at(indptr, c_all + 1, 1)
        self.A_indptr = np.cumsum(indptr)
        self.A_indices = r_all[order]
        self.nnz_A = len(r_all)

    def _block_offsets(self, n_acc: int) -> None:
        """Offsets of the blocks in my order (``n_acc`` acceleration entries)."""
        lay = self.layout
        N, S, K = lay.horizon, lay.slots, lay.n_speed
        self.o_pos_u = 0
        self.o_spos = self.n_pos_u
        self.o_e = self.o_spos + S * N
        self.o_speed = self.o_e + S * N
        self.o_acc = self.o_speed + 2 * N * K
        self.o_slack = self.o_acc + n_acc

    def _static_bounds(self) -> None:
        """Bounds that do not change per step (acceleration, slack boxes); the rest is
        written per step."""
        lay, params = self.layout, self.params
        N, S = lay.horizon, lay.slots
        self.l = np.full(lay.m, -INF)
        self.u = np.full(lay.m, INF)
        dv = params.dv_max
        acc = lay.r_acc + np.arange(4 * N)
        self.u[acc[0::2]] = dv
        self.l[acc[1::2]] = -dv
        rs = lay.r_slack
        self.l[rs:lay.m] = 0.0
        self.u[rs:rs + S] = 1.0 if params.soft_position else 0.0
        self.u[rs + S:lay.r_e] = params.dv_sl_max  # s_acc (and s_acc0)
        self.u[lay.r_e:lay.m] = INF
        # Rows of u(0) acceleration: bounds shift with the last command.
        self.acc0_plus = lay.r_acc + np.array([0, 2])
        self.acc0_minus = lay.r_acc + np.array([1, 3])

    def _cost(self) -> None:
        """``P`` (upper triangle, CSC), ``q`` and the maps of the gradient (thesis 4.5
        plus the smoothing terms and the slack weights)."""
        lay, params = self.layout, self.params
        N, S = lay.horizon, lay.slots
        p_uu, self.G = condensed_cost(params)
        p_sm, self._g_acc, self._g_jerk = smoothing_cost(params)
        self.smoothing = bool(params.accel_weight > 0.0 or params.jerk_weight > 0.0)
        p_uu = p_uu + p_sm
        self.w_anchor = 2.0 * float(params.chair_jerk_weight) / params.tau**4
        """Curvature ``2 w_c / tau^4`` of u(0)'s anchor (``mpc.shaper``; 0: none)."""
        self.w_anchor_full = self.w_anchor
        """The curvature at :meth:`set_anchor_scale` 1."""
        self.anchor_scale = 1.0
        """The share of ``chair_jerk_weight`` in the cost (:meth:`set_anchor_scale`)."""
        self._p_uu_inv: dict = {}
        self._uu0 = p_uu[:2, :2].copy()
        p_uu[:2, :2] += self.w_anchor * np.eye(2)
        self.u_anchor = np.zeros(2)
        """u(0)'s anchor u_c (2,) [m/s] (:meth:`set_anchor`)."""
        self.u_last = np.zeros(2)
        """Last applied command u(-1) (2,) [m/s] (:meth:`set_last_command`)."""
        self.u_last2 = np.zeros(2)
        """The one before, u(-2) (2,) [m/s]."""
        self._have_last = False
        self.G_sum = self.G.reshape(2 * N, N + 1, 2).sum(axis=1)
        self.P_uu0 = p_uu
        """The constant part of ``P_uu`` (2N, 2N) (all but the turn-rate cost)."""
        self.P_uu = p_uu
        """This step's ``P_uu`` (2N, 2N): ``P_uu0`` plus :meth:`set_heading_cost`'s part."""
        self.q_heading: np.ndarray | None = None
        """The heading-dependent cost's gradient part (2N,) (``mpc.turn_cost``; None: off)."""
        self.P_uu_set = True
        """The solver holds ``P_uu`` (``qpsolve.solve_qp`` calls ``update_block``)."""
        self.P_uu_inv = np.linalg.inv(p_uu)
        self._p_uu_inv[1.0] = self.P_uu_inv
        n = lay.n
        p_full = np.zeros((n, n))
        p_full[: 2 * N, : 2 * N] = p_uu
        d = np.arange(lay.i_spos, lay.i_spos + S)
        p_full[d, d] = 2.0 * params.s_p
        self.spos_price = np.full(S, float(params.s_p))
        """Each slot's position-slack price (S,) [cost units]: ``s_p``, or a passing
        slot's ``personal_gap_weight`` (``mpc.decide``); ``qpsolve.solve_qp`` puts
        ``2 spos_price`` on ``P``'s diagonal."""
        self.spos_price_set = self.spos_price.copy()
        """The prices the solver has (``qpsolve.solve_qp``)."""
        d = np.arange(lay.i_sacc, lay.i_e)  # s_acc (and s_acc0)
        p_full[d, d] = 2.0 * params.s_a
        d = np.arange(lay.i_e, lay.i_e + S)
        p_full[d, d] = 2.0 * L1_CURVATURE
        if varying_hessian(params):  # u's block changes per step: all its entries kept
            up = np.triu(p_full)
            keep = up != 0.0
            keep[: 2 * N, : 2 * N] = np.triu(np.ones((2 * N, 2 * N), dtype=bool))
            r, c = np.nonzero(keep)
            self.P = sp.csc_matrix((up[r, c], (r, c)), shape=(n, n))
        else:
            self.P = sp.csc_matrix(np.triu(p_full))
        self.P.sort_indices()
        self.q = np.zeros(n)
        self.q[lay.i_sacc + 2:lay.i_e] = params.first_slack_weight  # s_acc0, if any
        self.q[lay.i_e:] = params.l1_weight

    def keep_history(self, old: QpStructure) -> None:
        """Take the applied-command history (``u(-1)``, ``u(-2)``) of ``old`` (a re-setup)."""
        self.u_last, self.u_last2 = old.u_last.copy(), old.u_last2.copy()
        self._have_last = old._have_last

    def a_matrix(self) -> sp.csc_matrix:
        """``A`` (m, n) with the current values, explicit zeros kept, indices sorted."""
        lay = self.layout
        mat = sp.csc_matrix((self.values[self.perm], self.A_indices.copy(),
                             self.A_indptr.copy()), shape=(lay.m, lay.n))
        mat.has_sorted_indices = True
        return mat

    def a_data(self) -> np.ndarray:
        """``A`` data (nnz,) in CSC order."""
        return self.values[self.perm]

    def set_cost(self, xi0: np.ndarray, ref: np.ndarray,
                 u_ref: np.ndarray | None = None) -> None:
        """Gradient for P's position ``xi0`` (2,) and reference ``ref`` (2,) [m], or per
        step ``ref`` (N+1, 2) [m] with the velocity feed-forward ``u_ref`` (N, 2) [m/s]."""
        N = self.layout.horizon
        ref = np.asarray(ref, float)
        if ref.ndim == 1:
            d = np.asarray(xi0, float) - ref
            q = self.G_sum @ d  # = G (1_{N+1} kron d)
        else:
            d = (np.asarray(xi0, float)[None, :] - ref.reshape(N + 1, 2)).reshape(-1)
            q = self.G @ d
            if u_ref is not None:
                q -= 2.0 * self.params.r * np.asarray(u_ref, float).reshape(-1)
        if self.smoothing:
            c1, c2 = difference_offsets(N, self.tau, self.u_last, self.u_last2)
            q = q + self._g_acc @ c1 + self._g_jerk @ c2
        if self.w_anchor > 0.0:
            q[:2] -= self.w_anchor * self.u_anchor
        if self.q_heading is not None:
            q = q + self.q_heading
        self.q[: 2 * N] = q

    def set_heading_cost(self, hess: np.ndarray, grad: np.ndarray) -> None:
        """This step's cost linearised about the previous plan's headings (e.g.
        ``mpc.turn_cost.step_cost``): Hessian part ``hess`` (2N, 2N) on ``P_uu0``,
        gradient part ``grad`` (2N,) (call before :meth:`set_cost`; the solver takes the
        block at the next solve, ``qpsolve.solve_qp``)."""
        self.P_uu = self.P_uu0 + hess
        self.q_heading = np.asarray(grad, float)
        self.P_uu_set = False

    def set_anchor(self, u_c: np.ndarray) -> None:
        """u(0)'s anchor u_c (2,) [m/s] of ``chair_jerk_weight`` (``mpc.shaper.anchor``;
        call before :meth:`set_cost`)."""
        self.u_anchor = np.asarray(u_c, float).reshape(2).copy()

    def set_anchor_scale(self, scale: float) -> None:
        """u(0)'s anchor at ``scale`` (in [0, 1]) times ``chair_jerk_weight`` (its share
        faded in and out, ``oracle.guided``): ``P_uu``'s u(0) block and its inverse (each
        scale's once); the solver takes the block at the next solve (``P_uu_set``)."""
        scale = float(scale)
        if scale == self.anchor_scale:
            return
        self.w_anchor = scale * self.w_anchor_full
        self.anchor_scale = scale
        uu = self.P_uu0.copy()
        uu[:2, :2] = self._uu0 + self.w_anchor * np.eye(2)
        self.P_uu = uu + (self.P_uu - self.P_uu0) if self.q_heading is not None else uu
        self.P_uu0 = uu
        inv = self._p_uu_inv.get(scale)
        if inv is None:
            inv = self._p_uu_inv[scale] = np.linalg.inv(uu)
        self.P_uu_inv = inv
        self.P_uu_set = False

    def set_position_rows(self, xi0: np.ndarray, h: np.ndarray, lim: np.ndarray,
                          active: np.ndarray, dl: float | np.ndarray) -> None:
        """Position rows from unit normals ``h`` (S, N, 2) and limits ``lim`` (S, N) [m].

        Row (j, i) keeps ``h' xi(i+1) <= lim - dl (1 - s_pos_j) + e_j`` where ``active``
        (S, N); inactive rows get zero coefficients and an infinite bound. ``dl`` [m] is
        one tightening for all rows or one per row (S, N).
        """
        dl = np.asarray(dl, float)
        S, N = self.layout.slots, self.layout.horizon
        hz = np.where(active[..., None], h, 0.0)
        np.multiply(self.tau, hz.reshape(-1)[self.pos_flat], out=self.values[: self.n_pos_u])
        act = active.reshape(-1)
        self.values[self.o_spos:self.o_e] = np.where(act, -dl.reshape(-1) if dl.ndim else -dl, 0.0)
        self.values[self.o_e:self.o_speed] = np.where(act, -1.0, 0.0)
        rhs = lim - dl - hz @ np.asarray(xi0, float)
        self.u[: S * N] = np.where(active, rhs, INF).reshape(-1)

    def set_speed_rows(self, coef: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """Speed rows: coefficients ``coef`` (N, K, 2) on u(i), bounds ``lo, hi`` (N, K)."""
        N, K = self.layout.horizon, self.layout.n_speed
        self.values[self.o_speed:self.o_acc] = np.concatenate(
            [coef[..., 0].reshape(-1), coef[..., 1].reshape(-1)])
        r = self.layout.r_speed
        self.l[r:r + N * K] = lo.reshape(-1)
        self.u[r:r + N * K] = hi.reshape(-1)

    def set_reverse_row(self, e: np.ndarray, low: np.ndarray) -> None:
        """The last speed row of every step only (``constraints.reverse_row``):
        coefficients ``e`` (2,), lower bounds ``low`` (N,) [m/s]; the other speed rows
        keep what :meth:`set_speed_rows` wrote."""
        N, K = self.layout.horizon, self.layout.n_speed
        o = self.o_speed + K - 1
        self.values[o:o + N * K:K] = e[0]
        self.values[o + N * K:o + 2 * N * K:K] = e[1]
        r = self.layout.r_speed + K - 1
        self.l[r:r + N * K:K] = low

    def set_turn_row(self, k: int, n: np.ndarray, lo: float, hi: float) -> None:
        """Speed row ``k`` of step 0 only (``constraints.turn_row``): ``lo <= n' u(0) <=
        hi``; the other steps keep what :meth:`set_speed_rows` wrote."""
        N, K = self.layout.horizon, self.layout.n_speed
        self.values[self.o_speed + k] = n[0]
        self.values[self.o_speed + N * K + k] = n[1]
        r = self.layout.r_speed + k
        self.l[r], self.u[r] = lo, hi

    def set_first_slack_price(self, v_last: float) -> None:
        """Price of the executed step's own acceleration slack (``layout.first_slack``):
        ``first_slack_weight min(1, |v_last| / v_max)^2`` at C's last forward speed
        ``v_last`` [m/s] (C's jerk from P's acceleration grows with its speed, so a chair
        at rest starts and brakes freely)."""
        p, i0 = self.params, self.layout.i_sacc0
        self.q[i0:i0 + 2] = p.first_slack_weight * min(1.0, abs(v_last) / p.v_max) ** 2

    def set_last_command(self, u_last: np.ndarray) -> None:
        """Acceleration rows of u(0) against the last applied command ``u_last`` (2,) [m/s];
        it becomes ``u(-1)`` of the smoothing cost, the previous call's ``u(-2)`` (call
        once per step, before :meth:`set_cost`)."""
        u_last = np.asarray(u_last, float).reshape(2)
        self.u_last2 = self.u_last.copy() if self._have_last else u_last.copy()
        self.u_last = u_last.copy()
        self._have_last = True
        dv = self.params.dv_max
        r = self.layout.r_acc  # rows r + 2a (+) and r + 2a + 1 (-), axis a
        self.u[r:r + 3:2] = dv + u_last
        self.l[r + 1:r + 4:2] = -dv + u_last
