"""u(0)'s anchor to C's own motion (mpc.shaper, ``chair_jerk_weight``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import shaper
from hawheel_core.mpc.problem import INF
from hawheel_core.mpc.solver import OsqpWorkspace
from hawheel_core.params import MpcParams
from tests.mpc.qps import free_structure


def test_anchor_continues_speed_trend_and_lateral_acceleration() -> None:
    """Hand example at heading 0: C sped up 0.4 -> 0.5 m/s, so the anchor's speed is
    0.6 m/s; its turn rate keeps ``v w`` = 0.5 * 0.3 at 0.6 m/s (0.25 rad/s); P's
    velocity is (v, eps w)."""
    hist = np.array([[0.5, 0.0], [0.4, 0.0]])
    u_c = shaper.anchor(0.0, 0.2, hist, 0.5, 0.3, 1.0)
    np.testing.assert_allclose(u_c, [0.6, 0.2 * 0.25], atol=1e-12)
    # rotated: the same in the chair's frame
    th = 0.7
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    u_r = shaper.anchor(th, 0.2, hist @ rot.T, 0.5, 0.3, 1.0)
    np.testing.assert_allclose(u_r, rot @ [0.6, 0.05], atol=1e-12)


def test_anchor_at_low_speed_keeps_the_turn_rate_within_its_limit() -> None:
    """Spinning on the spot (v under ``V_LATERAL_MIN``) the anchor keeps the last turn
    rate, clipped to ``w_max``."""
    hist = np.zeros((2, 2))
    np.testing.assert_allclose(shaper.anchor(0.0, 0.2, hist, 0.0, 0.8, 1.0), [0.0, 0.16])
    np.testing.assert_allclose(shaper.anchor(0.0, 0.2, hist, 0.0, 1.5, 1.0), [0.0, 0.2])
    h = np.zeros((2, 2))
    shaper.push(h, np.array([1.0, 2.0]))
    shaper.push(h, np.array([3.0, 4.0]))
    np.testing.assert_allclose(h, [[3.0, 4.0], [1.0, 2.0]])


def test_anchor_cost_equals_direct_cost_and_pulls_u0() -> None:
    """The QP's cost with ``chair_jerk_weight`` is the cost without it plus ``w_c
    |(u(0) - u_c) / tau^2|^2`` (up to a constant), and a heavy weight puts the
    unconstrained optimum's u(0) on the anchor."""
    p0 = replace(MpcParams(), horizon=6)
    p1 = replace(p0, chair_jerk_weight=0.8)
    rng = np.random.default_rng(7)
    xi0, ref, u1 = rng.normal(size=2), rng.normal(size=(7, 2)), rng.normal(size=2) * 0.3
    u_c = np.array([0.4, -0.1])
    quads = []
    for p in (p0, p1):
        st = free_structure(p)
        st.set_last_command(u1)
        st.set_anchor(u_c)
        st.set_cost(xi0, ref, None)
        pu = st.P.toarray()
        pu = (np.triu(pu) + np.triu(pu, 1).T)[:12, :12]
        quads.append((pu, st.q[:12].copy()))
    xs = rng.normal(size=(2, 12))

    def quad(i: int, x: np.ndarray) -> float:
        pu, q = quads[i]
        return 0.5 * x @ pu @ x + q @ x

    extra = [p1.chair_jerk_weight * np.sum((x[:2] - u_c) ** 2) / p1.tau**4 for x in xs]
    d = [quad(1, x) - quad(0, x) - e for x, e in zip(xs, extra, strict=True)]
    assert d[0] == pytest.approx(d[1], abs=1e-7)
    heavy = replace(p0, chair_jerk_weight=1e3)
    st = free_structure(heavy)
    st.set_last_command(u1)
    st.set_anchor(u_c)
    st.set_cost(xi0, ref, None)
    r = st.layout.r_acc
    st.l[r:r + 4 * heavy.horizon], st.u[r:r + 4 * heavy.horizon] = -INF, INF
    ws = OsqpWorkspace(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=True,
                       time_limit=100.0)
    ws.setup(st.P, st.q, st.a_matrix(), st.l, st.u)
    res = ws.solve()
    assert res.usable
    np.testing.assert_allclose(res.x[:2], u_c, atol=2e-3)

