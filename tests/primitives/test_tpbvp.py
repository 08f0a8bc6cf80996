"""The TPBVP solver against analytic optima."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import fsolve

from hawheel_core.primitives.tpbvp import Limits, lower_bound_time, solve_pair
from hawheel_core.primitives.verify import check_primitive

THESIS = Limits(a_max=3.0, w_max=3.0, v_max=4.0, r_a=0.1, r_w=0.1, t_max=4.0)


def test_straight_line_at_top_speed_is_time_optimal():
    # v0 = vf = v_max along the heading: no control can beat T = d / v_max, and
    # a = w = 0 achieves it, so the optimum is cost = T = d / v_max.
    for d in (0.5, 1.5, 2.0):
        st, p = solve_pair(0.0, 4.0, d, 0.0, 0.0, 4.0, THESIS)
        assert st == "solved"
        assert abs(p.cost - d / 4.0) < 1e-6
        assert abs(p.duration - d / 4.0) < 1e-6


def _pontryagin_1d(d: float, v0: float, vf: float, lim: Limits) -> float:
    """Optimal cost of min int (1 + r a^2) dt, x' = v, v' = a, |a| <= a_max, free T.

    Pontryagin: lambda_x = c, lambda_v = l0 - c t, a = sat(-lambda_v / (2 r)), H = 0.
    Shooting on (l0, c, T) with a fine trapezoidal integration of a(t).
    """
    r = lim.r_a

    def traj(z):
        l0, c, T = z
        t = np.linspace(0.0, T, 8001)
        a = np.clip(-(l0 - c * t) / (2 * r), -lim.a_max, lim.a_max)
        v = v0 + np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * np.diff(t))))
        x = np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
        cost = np.sum(0.5 * ((1 + r * a[1:] ** 2) + (1 + r * a[:-1] ** 2)) * np.diff(t))
        return t, a, v, x, cost

    def eqs(z):
        l0, c, T = z
        _, a, v, x, _ = traj(z)
        h0 = 1 + r * a[0] ** 2 + c * v0 + l0 * a[0]
        return [v[-1] - vf, x - d, h0]

    T0 = lower_bound_time(d, v0, vf, lim) * 1.3
    z = fsolve(eqs, [-2 * r * lim.a_max, -4 * r * lim.a_max / T0, T0], xtol=1e-12)
    assert np.max(np.abs(eqs(z))) < 1e-8
    _, _, v, _, cost = traj(z)
    assert v.min() >= -1e-9 and v.max() <= lim.v_max  # the speed bound is inactive
    return float(cost)


def test_pure_speed_change_matches_pontryagin_1d():
    for d, v0, vf in ((1.0, 0.0, 0.0), (1.5, 1.0, 3.0), (2.0, 3.0, 1.0)):
        ref = _pontryagin_1d(d, v0, vf, THESIS)
        st, p = solve_pair(0.0, v0, d, 0.0, 0.0, vf, THESIS)
        assert st == "solved"
        assert np.max(np.abs(p.w)) < 1e-6  # the straight pair needs no turning
        # 16 piecewise-constant controls can only be worse than the optimum, by little
        assert p.cost >= ref - 1e-4
        assert p.cost <= ref * 1.01


def test_solution_reintegrates_and_keeps_bounds():
    lim = Limits(a_max=0.35, w_max=1.0, v_max=0.7, r_a=0.1, r_w=0.1, t_max=20.0)
    for th0, v0, xf, yf, thf, vf in ((0.3, 0.35, -1.0, 1.5, 2.0, 0.7),
                                    (0.0, 0.7, 0.5, -0.5, -math.pi / 2, 0.0)):
        st, p = solve_pair(th0, v0, xf, yf, thf, vf, lim)
        assert st == "solved"
        probs = check_primitive(th0, v0, (xf, yf, thf, vf), p.duration, p.a, p.w, lim.a_max,
                                lim.w_max, lim.v_max, lim.t_max)
        assert probs == []


def test_lower_bound_prunes_only_impossible():
    # 0 -> 4 m/s needs 16 / 6 m of path: at least 4/3 s. With t_max = 1 s: pruned.
    lim = Limits(3.0, 3.0, 4.0, 0.1, 0.1, t_max=1.0)
    assert lower_bound_time(0.5, 0.0, 4.0, lim) >= 4 / 3 - 1e-12
    st, _ = solve_pair(0.0, 0.0, 0.5, 0.0, 0.0, 4.0, lim)
    assert st == "pruned"
    # the bound is never above a real solution's duration
    st, p = solve_pair(0.0, 1.0, 1.5, 0.5, 0.4, 2.0, THESIS)
    assert st == "solved"
    assert lower_bound_time(math.hypot(1.5, 0.5), 1.0, 2.0, THESIS) <= p.duration + 1e-9
