"""The compiled side rows and proxemic cost of the passing candidates
(``mpc.passing_kernel``) equal the numpy path (``passing.side_rows``,
``passing.hard_moves``, ``passing.write_slot_rows``, ``passing.proxemic_cost`` and
``decide._Candidates.rows_of``'s guide), to the bit.

Checked on random threats (walking and standing, point and rectangle footprints, a
guide beside, behind and inside the box) and in lockstep in the recorded 50-person
``univ`` loop: every candidate's rows, QP entries and score built both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import decide as mdecide
from hawheel_core.mpc import footprint as fp
from hawheel_core.mpc import passing as mpass
from hawheel_core.mpc import passing_kernel as pk
from hawheel_core.mpc import rows as mrows
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from tests.mpc.test_qpsolve import _univ

N, TAU = 20, 0.2


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def _assert_bits(a: np.ndarray, b: np.ndarray, what: str) -> None:
    np.testing.assert_array_equal(a, b, err_msg=what)
    np.testing.assert_array_equal(_bits(a), _bits(b), err_msg=what)  # signed zeros too


def _case(rng: np.random.Generator, K: int, rectangle: bool) -> tuple:
    """Random threats and guide: (Threats, Chair, Guide, sides, python inputs)."""
    vp = VehicleParams()
    corners = fp.corners_about_p(vp, 0.2) if rectangle else np.zeros((1, 2))
    xi0 = rng.normal(size=2)
    u = rng.normal(scale=0.6, size=(N, 2))
    robot = np.vstack([xi0, xi0 + TAU * np.cumsum(u, axis=0)])
    theta0 = float(rng.uniform(-math.pi, math.pi))
    lo, hi = fp.heading_intervals(fp.predicted_headings(theta0, u, 0.2, TAU, vp.w_max),
                                  vp.w_max * TAU)
    start = robot[rng.integers(0, N + 1)] + rng.normal(scale=0.8, size=(K, 2))
    vel = rng.normal(scale=0.8, size=(K, 2))
    vel[rng.random(K) < 0.3] = 0.0  # standing people
    centre = start[:, None, :] + TAU * np.arange(N + 1)[None, :, None] * vel[:, None, :]
    half = 0.3 + 0.1 * rng.random(K)
    offsets = np.stack([np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * b for b in half])
    ang = rng.uniform(0, 2 * math.pi, K)
    frame = np.column_stack([np.cos(ang), np.sin(ang)])
    reach = mrows.escape(N + 1, TAU, 0.6)
    growth = np.where((np.hypot(vel[:, 0], vel[:, 1]) >= mpass.WALKING_MPS)[:, None],
                      0.05 * TAU * np.arange(N + 1)[None, :], 0.0)
    soft = np.stack([mpass.soft_gaps(0.4, rng.choice([0.0, 4.0]), N, TAU) for _ in range(K)])
    sides = rng.choice([mpass.LEFT, mpass.RIGHT], K).astype(np.int64)
    clearance = 0.3 + 0.05 + vp.width / 2.0
    th = pk.Threats(centre, offsets, frame, growth, soft, np.arange(K, dtype=np.int64)[::-1].copy())
    chair = pk.Chair(np.ascontiguousarray(corners), np.ascontiguousarray(reach), xi0,
                     np.array([clearance, TAU, 0.2, vp.w_max, theta0]))
    return th, chair, pk.Guide(robot, lo, hi), sides, (robot, lo, hi, u)


@pytest.mark.parametrize("rectangle", [True, False])
def test_side_rows_equal_the_numpy_rows_to_the_bit(rectangle: bool) -> None:
    rng = np.random.default_rng(7 if rectangle else 8)
    for _ in range(150):
        K = int(rng.integers(1, 4))
        th, chair, gd, sides, (robot, lo, hi, _) = _case(rng, K, rectangle)
        out = pk.SideRows(np.empty((K, N + 1, 2)), np.empty((K, N + 1)), np.empty((K, N)))
        pk.side_rows(th, sides, gd, chair, out)
        for k in range(K):
            h, lim = mpass.side_rows(th.centre[k], th.offsets[k], robot, th.frame[k],
                                     int(sides[k]), float(chair.fpar[0]))
            lim, soft = mpass.hard_moves(h, lim, chair.xi0, lo, hi, chair.corners, chair.reach,
                                         th.growth[k], th.soft[k])
            _assert_bits(out.h[k], h, "h")
            _assert_bits(out.lim[k], lim, "lim")
            _assert_bits(out.soft[k], soft, "soft")
        # the QP entries
        S = K + 1
        nnz = S * N * (N + 1) + 2 * S * N
        o_spos, o_e = S * N * (N + 1), S * N * (N + 1) + S * N
        v_k, u_k = np.full(nnz, 7.0), np.full(S * N, 7.0)
        v_p, u_p = v_k.copy(), u_k.copy()
        pk.write_rows(th.slot, out, chair, v_k, u_k, o_spos, o_e)
        for k in range(K):
            mpass.write_slot_rows(v_p, u_p, o_spos, o_e, int(th.slot[k]), N, TAU, chair.xi0,
                                  out.h[k, 1:], out.lim[k, 1:], out.soft[k])
        _assert_bits(v_k, v_p, "values")
        _assert_bits(u_k, u_p, "ubound")


def test_guide_equals_the_shifted_solution_to_the_bit() -> None:
    rng = np.random.default_rng(3)
    vp = VehicleParams()
    for _ in range(100):
        _, chair, _, _, _ = _case(rng, 1, True)
        x = rng.normal(scale=0.7, size=2 * N + 30)
        gd = pk.Guide(np.empty((N + 1, 2)), np.empty(N + 1), np.empty(N + 1))
        pk.guide(x, chair, gd)
        # decide._Candidates.rows_of's numpy guide
        u_c = x[: 2 * N].reshape(N, 2)[mdecide.shift_index(N)[:N]]
        g = np.empty((N + 1, 2))
        g[0] = chair.xi0
        g[1:] = chair.xi0 + TAU * np.cumsum(u_c, axis=0)
        lo, hi = fp.heading_intervals(fp.predicted_headings(float(chair.fpar[4]), u_c, 0.2, TAU,
                                                            vp.w_max), vp.w_max * TAU)
        _assert_bits(gd.robot, g, "guide")
        _assert_bits(gd.lo, lo, "lo")
        _assert_bits(gd.hi, hi, "hi")


def test_the_step_heading_intervals_equal_numpy_to_the_bit() -> None:
    """``passing_kernel.intervals`` (``decide._Candidates``'s default guide) equals
    ``footprint.predicted_headings`` then ``heading_intervals``, turns saturated or not."""
    rng = np.random.default_rng(4)
    vp = VehicleParams()
    for scale in (0.05, 0.6, 3.0):
        for _ in range(50):
            u = rng.normal(scale=scale, size=(N, 2))
            theta0 = float(rng.uniform(-4.0, 4.0))
            lo, hi = np.empty(N + 1), np.empty(N + 1)
            pk.intervals_entry(theta0, u, 0.2, TAU, float(vp.w_max), lo, hi)
            want = fp.heading_intervals(fp.predicted_headings(theta0, u, 0.2, TAU, vp.w_max),
                                        vp.w_max * TAU)
            _assert_bits(lo, want[0], "lo")
            _assert_bits(hi, want[1], "hi")


def test_proxemic_cost_equals_numpy_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    for m in [0, 1, 2, 5, 6, 7, 12, 16, 17, 30, 60, 96]:  # sums under 8, to 128, split 4 times
        for _ in range(20):
            u = rng.normal(scale=0.8, size=(N, 2))
            xi0 = rng.normal(size=2)
            pred = np.vstack([xi0, xi0 + TAU * np.cumsum(u, axis=0)])
            centres = pred[None] + rng.normal(scale=1.0, size=(m, N + 1, 2))
            want = mpass.proxemic_cost(pred, centres, 0.65)
            got = pk.proxemic_cost(u, xi0, TAU, centres, 0.65, mpass.PERSONAL_M)
            assert np.float64(got).view(np.int64) == np.float64(want).view(np.int64), (m, got,
                                                                                         want)


def test_qp_cost_equals_numpy() -> None:
    """``qp_cost`` against ``decide.score``'s numpy expression on random solutions (the
    sums in another order: equal to 1e-12)."""
    rng = np.random.default_rng(11)
    for S in (0, 1, 5, 16, 24):
        for first in (False, True):
            n2, i_spos = 2 * N, 2 * N
            i_sacc = i_spos + S
            i_sacc0 = i_sacc + 2 if first else -1
            i_e = i_sacc + (4 if first else 2)
            x = rng.normal(size=i_e + S)
            q = rng.normal(size=len(x))
            P = rng.normal(size=(n2, n2))
            P = P @ P.T
            u, sp, sa, e = x[:n2], x[i_spos:i_spos + S], x[i_sacc:i_e], x[i_e:]
            price = rng.choice([3.0, 300.0, 1e4], size=S)  # the slots' slack prices
            want = (0.5 * u @ P @ u + q[:n2] @ u + (price * sp) @ sp + 7.0 * sa @ sa
                    + q[i_e:] @ e + e @ e)
            if first:
                want += q[i_sacc0:i_sacc0 + 2] @ x[i_sacc0:i_sacc0 + 2]
            idx = np.array([n2, i_spos, S, i_sacc, i_e, i_sacc0], dtype=np.int64)
            got, emax = pk.qp_cost(x, 0.5 * u @ P, q, idx, price, 7.0)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
            assert emax == e.max(initial=0.0)


def test_candidates_rows_equal_in_the_50_person_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each candidate's rows and QP entries, by the kernel and by numpy, in lockstep (to
    the bit; the scores to 1e-12)."""
    seen = {"rows": 0, "warm": 0, "apply": 0}
    kernel_rows, apply = mdecide._Candidates._kernel_rows_of, mdecide._Candidates.apply

    def both_rows(self, combo):
        rows = kernel_rows(self, combo)
        self.kernel = False
        del self.rows[combo]
        ref = mdecide._Candidates.rows_of(self, combo)
        self.kernel, self.rows[combo] = True, rows
        seen["rows"] += 1
        seen["warm"] += (self.ids, combo) in self.warm_prev
        for a, b in zip(rows, ref, strict=True):
            for x, y, what in zip(a, b, ("h", "lim", "soft"), strict=True):
                _assert_bits(x, y, what)
        return rows

    def both_apply(self, combo):
        st = self.ws.struct
        if combo is None:
            return apply(self, combo)
        saved = st.values.copy(), st.u.copy()
        apply(self, combo)
        got = st.values.copy(), st.u.copy()
        st.values[:], st.u[:] = saved
        self.kernel = False
        apply(self, combo)
        self.kernel = True
        seen["apply"] += 1
        _assert_bits(got[0], st.values, "values")
        _assert_bits(got[1], st.u, "ubound")

    score = mdecide.score

    def both_scores(ws, *args):
        got = score(ws, *args)
        ws.compiled_rows = False
        want = score(ws, *args)
        ws.compiled_rows = True
        seen["score"] = seen.get("score", 0) + 1
        assert got[1] == want[1]
        assert got[0] == pytest.approx(want[0], rel=1e-12)  # qp_cost sums in its own order
        return got

    monkeypatch.setattr(mdecide, "score", both_scores)
    monkeypatch.setattr(mdecide._Candidates, "_kernel_rows_of", both_rows)
    monkeypatch.setattr(mdecide._Candidates, "apply", both_apply)
    p, vp = MpcParams(time_limit=10.0), VehicleParams()
    c = np.array([7.5, 7.0]) + 3.0 * np.array([[1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    ws = ctl.make_controller(p, vp, np.column_stack([np.tile(c, (3, 1)), np.full(12, np.nan)]))
    assert ws.compiled_rows
    pose = np.array([c[-1, 0], c[-1, 1], 0.0])
    for ped, vel in _univ(60, p.tau):
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        v, w = saturate_command(out.v, out.w, vp)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
    assert seen["rows"] > 60 and seen["warm"] > 10 and seen["apply"] > 60, seen
    assert seen["score"] > 60, seen
