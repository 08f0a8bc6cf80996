"""Optimal motion primitive between two lattice states (SPEC 5, thesis 5.4.1).

Free final time T: ``min integral_0^T (1 + r_a a^2 + r_w w^2) dt`` for the unicycle with
speed as a state (``x' = v cos th, y' = v sin th, th' = w, v' = a``), ``|a| <= a_max``,
``|w| <= w_max``, ``0 <= v <= v_max``, ``T <= t_max``, between the start and end states.
Direct shooting with N piecewise-constant controls: with speed and heading increments
as variables only the two position end conditions are nonlinear, and the displacement
of a segment is exact (Gauss-Legendre on ``E_n(phi) = integral_0^1 s^n e^{i phi s}
ds``), so a converged solution is a feasible trajectory. SLSQP (scipy's kernel, driven
directly) solves it from several initial guesses; the other heading windings are tried
only while their Jensen lower bound can beat the best cost, and a pair whose minimum
time (``lower_bound_time``) exceeds ``t_max`` is pruned without a solve.

Derivation: ``docs/internals.md`` (Optimal motion primitives).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from hawheel_core.blas import pin_single_thread


@functools.cache
def _slsqp():
    """scipy's SLSQP kernel, driven without the minimize() wrapper (much faster), or None
    (another scipy layout). Imported on first use: planning reads this module (``verify``
    samples primitives with ``seg_integrals``) but never solves, and scipy.optimize costs
    ~12 MB of RSS."""
    try:
        from scipy.optimize._slsqplib import slsqp
    except ImportError:  # pragma: no cover - older / newer scipy layout
        return None
    return slsqp

_GL_X, _GL_W = np.polynomial.legendre.leggauss(10)
_GL_S = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
#: Powers s^n (3, 10) of the quadrature nodes on [0, 1].
_GL_P = np.stack([np.ones_like(_GL_S), _GL_S, _GL_S**2])

#: Tolerance on the end position [m] accepted from the solver (stored check: 1e-3).
POS_TOL = 1e-5
#: Tolerance on bounds [m/s, rad/s, s] (float rounding of the linear constraints).
BOUND_TOL = 1e-9


@dataclass(frozen=True)
class Limits:
    """Bounds and weights of the TPBVP."""

    a_max: float
    """Acceleration bound [m/s^2]."""
    w_max: float
    """Angular speed bound [rad/s]."""
    v_max: float
    """Speed bound [m/s]."""
    r_a: float
    """Weight of a^2 [s^3/m^2]."""
    r_w: float
    """Weight of w^2 [s]."""
    t_max: float
    """Longest primitive [s]; longer trajectories are not primitives."""


@dataclass(frozen=True)
class Primitive:
    """A solved primitive: piecewise-constant controls on a uniform mesh."""

    duration: float
    """T [s]."""
    a: np.ndarray
    """Accelerations (N,) [m/s^2]."""
    w: np.ndarray
    """Angular speeds (N,) [rad/s]."""
    cost: float
    """Integral of 1 + r_a a^2 + r_w w^2 [s]."""


def seg_integrals(phi: np.ndarray) -> np.ndarray:
    """E_n(phi) (3, N) complex for n = 0, 1, 2 (quadrature, exact to rounding)."""
    e = np.exp(1j * np.outer(phi, _GL_S))  # (N, q)
    return _GL_P @ (e * _GL_W).T


def end_position(z: np.ndarray, th0: float, v0: float, n: int) -> complex:
    """End position x + i y [m] of the decision vector z from (0, 0, th0, v0)."""
    dv, phi, T = z[:n], z[n : 2 * n], z[2 * n]
    h = T / n
    th = th0 + np.concatenate(([0.0], np.cumsum(phi[:-1])))
    v = v0 + np.concatenate(([0.0], np.cumsum(dv[:-1])))
    E = seg_integrals(phi)
    return complex(np.sum(h * np.exp(1j * th) * (v * E[0] + dv * E[1])))


def _pos_and_jac(z: np.ndarray, th0: float, v0: float, n: int) -> tuple[complex, np.ndarray]:
    """End position and its Jacobian d(x + i y)/dz (2n+1,) complex."""
    dv, phi, T = z[:n], z[n : 2 * n], z[2 * n]
    h = T / n
    th = th0 + np.concatenate(([0.0], np.cumsum(phi[:-1])))
    v = v0 + np.concatenate(([0.0], np.cumsum(dv[:-1])))
    E = seg_integrals(phi)
    rot = h * np.exp(1j * th)
    seg = rot * (v * E[0] + dv * E[1])
    pos = np.sum(seg)
    jac = np.empty(2 * n + 1, dtype=complex)
    # v_k (k > j) depends on dv_j; phi_j moves th_k (k > j): suffix sums.
    suf0 = np.concatenate((np.cumsum((rot * E[0])[::-1])[::-1][1:], [0.0]))
    jac[:n] = rot * E[1] + suf0
    sufseg = np.concatenate((np.cumsum(seg[::-1])[::-1][1:], [0.0]))
    jac[n : 2 * n] = 1j * (rot * (v * E[1] + dv * E[2]) + sufseg)
    jac[2 * n] = pos / T
    return complex(pos), jac


def lower_bound_time(dist: float, v0: float, vf: float, lim: Limits) -> float:
    """Smallest 1D time [s] to cover a path length >= dist from speed v0 to vf.

    Rigorous lower bound on T of any feasible trajectory (the path length is at least
    the chord). Returns inf when no path length allows the speed change within v_max.
    """
    a, vm = lim.a_max, lim.v_max
    if v0 > vm + 1e-12 or vf > vm + 1e-12:
        return math.inf
    # Minimum path length needed by the speed change alone.
    l_min = abs(vf * vf - v0 * v0) / (2 * a)
    L = max(dist, l_min)
    # Time-optimal 1D: accelerate to the peak speed vp, cruise, decelerate.
    vp2 = a * L + 0.5 * (v0 * v0 + vf * vf)
    vp = math.sqrt(max(vp2, 0.0))
    if vp <= vm:
        return (2 * vp - v0 - vf) / a
    d_acc = (vm * vm - v0 * v0) / (2 * a)
    d_dec = (vm * vm - vf * vf) / (2 * a)
    return (vm - v0) / a + (vm - vf) / a + (L - d_acc - d_dec) / vm


def _windings(dth: float) -> list[float]:
    """Heading changes [rad] to try: the short way first, then the long ways."""
    d = math.remainder(dth, 2 * math.pi)
    if abs(d) < 1e-12:
        return [0.0, 2 * math.pi, -2 * math.pi]
    s = 1.0 if d > 0 else -1.0
    return [d, d - s * 2 * math.pi, d + s * 2 * math.pi]


def _cost_lb(T_lb: float, dth: float, dvv: float, lim: Limits) -> float:
    """Lower bound of the cost: min over T >= T_lb of T + (r_w dth^2 + r_a dv^2) / T."""
    q = lim.r_w * dth * dth + lim.r_a * dvv * dvv
    T = max(T_lb, math.sqrt(q))
    return T + q / T


@functools.lru_cache(maxsize=16)
def _linear_rows(n: int, a_max: float, w_max: float,
                 v_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant linear rows: eq (2, nz), ineq (m, nz) as ``A z >= b`` and b for v0 = 0."""
    nz = 2 * n + 1
    eq = np.zeros((2, nz))
    eq[0, :n] = 1.0
    eq[1, n : 2 * n] = 1.0
    low = np.tril(np.ones((n - 1, n)))  # cumsum(dv)_k for k = 1..n-1
    G = np.zeros((n - 1, nz))
    G[:, :n] = low
    rows = [G, -G]
    rhs = [np.zeros(n - 1), np.full(n - 1, -v_max)]
    for off, bound in ((0, a_max), (n, w_max)):
        for sgn in (1.0, -1.0):
            R = np.zeros((n, nz))
            R[:, off : off + n] = -sgn * np.eye(n)
            R[:, 2 * n] = bound / n
            rows.append(R)  # bound T / n - sgn x >= 0
            rhs.append(np.zeros(n))
    out = (eq, np.vstack(rows), np.concatenate(rhs))
    for a in out:
        a.setflags(write=False)
    return out


class _Problem:
    """NLP data of one (pair, winding) in the start frame (th0 = 0)."""

    def __init__(self, X: float, Y: float, dth: float, v0: float, vf: float, lim: Limits,
                 n: int, T_lb: float) -> None:
        self.X, self.Y, self.dth, self.v0, self.vf = X, Y, dth, v0, vf
        self.lim, self.n = lim, n
        self.eq_lin, self.ineq, ineq_rhs0 = _linear_rows(n, lim.a_max, lim.w_max, lim.v_max)
        self.eq_rhs = np.array([vf - v0, dth])
        self.ineq_rhs = ineq_rhs0.copy()
        self.ineq_rhs[: n - 1] = -v0  # v_k >= 0  ->  cumsum >= -v0
        self.ineq_rhs[n - 1 : 2 * n - 2] = v0 - lim.v_max  # v_k <= v_max
        self.m = 4 + self.ineq.shape[0]
        self.meq = 4
        t_hi = lim.t_max
        big_v = lim.a_max * t_hi / n
        big_w = lim.w_max * t_hi / n
        self.xl = np.concatenate((np.full(n, -big_v), np.full(n, -big_w), [max(T_lb, 1e-3)]))
        self.xu = np.concatenate((np.full(n, big_v), np.full(n, big_w), [t_hi]))

    def cost(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        n, lim = self.n, self.lim
        dv, phi, T = z[:n], z[n : 2 * n], z[2 * n]
        q = lim.r_a * dv @ dv + lim.r_w * phi @ phi
        g = np.empty_like(z)
        g[:n] = 2 * n * lim.r_a * dv / T
        g[n : 2 * n] = 2 * n * lim.r_w * phi / T
        g[2 * n] = 1.0 - n * q / (T * T)
        return float(T + n * q / T), g

    def constraints(self, z: np.ndarray, C: np.ndarray, d: np.ndarray) -> None:
        pos, jac = _pos_and_jac(z, 0.0, self.v0, self.n)
        d[0] = pos.real - self.X
        d[1] = pos.imag - self.Y
        d[2:4] = self.eq_lin @ z - self.eq_rhs
        d[4:] = self.ineq @ z - self.ineq_rhs
        C[0] = jac.real
        C[1] = jac.imag
        C[2:4] = self.eq_lin
        C[4:] = self.ineq


def _run_slsqp(prob: _Problem, z0: np.ndarray, maxiter: int = 100,
               acc: float = 1e-9) -> np.ndarray | None:
    """Drive scipy's SLSQP kernel; return z at exit mode 0, else None."""
    kernel = _slsqp()
    n = z0.shape[0]
    m, meq = prob.m, prob.meq
    x = np.clip(z0.astype(float), prob.xl, prob.xu)
    state = {
        "acc": acc, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0,
        "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * acc, "exact": 0, "inconsistent": 0,
        "reset": 0, "iter": 0, "itermax": maxiter, "line": 0, "m": m, "meq": meq,
        "mode": 0, "n": n,
    }
    mieq = m - meq
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    size = (n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n
            + 35 * n + meq * meq + 28)
    if mieq == 0:
        size += 2 * n * (n + 1)
    buf = np.zeros(max(size, 1))
    mult = np.zeros(max(1, m + 2 * n + 2))
    C = np.zeros((m, n), order="F")
    d = np.zeros(m)
    fx, g = prob.cost(x)
    prob.constraints(x, C, d)
    # Only T carries simple bounds: dv and phi are bounded by the linear rows already,
    # and redundant box bounds make the LSQ subproblem of the kernel very slow.
    xl = np.full(n, np.nan)
    xu = np.full(n, np.nan)
    xl[-1], xu[-1] = prob.xl[-1], prob.xu[-1]
    for _ in range(20 * maxiter):
        kernel(state, fx, g, C, d, x, mult, xl, xu, buf, indices)
        mode = state["mode"]
        if mode == 1 or mode == -1:
            xc = x.copy()
            xc[-1] = min(max(xc[-1], prob.xl[-1]), prob.xu[-1])
            if mode == 1:
                fx, _ = prob.cost(xc)
                prob.constraints(xc, C, d)
            else:
                fx, g = prob.cost(xc)
                prob.constraints(xc, C, d)
            continue
        break
    if state["mode"] != 0 or not np.all(np.isfinite(x)):
        return None
    x[-1] = min(max(x[-1], prob.xl[-1]), prob.xu[-1])
    return x


def _run_scipy(prob: _Problem, z0: np.ndarray, maxiter: int = 100) -> np.ndarray | None:
    """Fallback through scipy.optimize.minimize (same NLP)."""
    from scipy.optimize import minimize

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        return prob.cost(z)

    def cons(z: np.ndarray) -> np.ndarray:
        C = np.zeros((prob.m, z.shape[0]))
        d = np.zeros(prob.m)
        prob.constraints(z, C, d)
        return d

    def cjac(z: np.ndarray) -> np.ndarray:
        C = np.zeros((prob.m, z.shape[0]))
        d = np.zeros(prob.m)
        prob.constraints(z, C, d)
        return C

    eq = {"type": "eq", "fun": lambda z: cons(z)[:4], "jac": lambda z: cjac(z)[:4]}
    iq = {"type": "ineq", "fun": lambda z: cons(z)[4:], "jac": lambda z: cjac(z)[4:]}
    bnds = list(zip(prob.xl, prob.xu, strict=True))
    res = minimize(fun, z0, jac=True, method="SLSQP", bounds=bnds,
                   constraints=[eq, iq], options={"maxiter": maxiter, "ftol": 1e-9})
    return res.x if res.success else None


def _guesses(prob: _Problem, T_lb: float) -> Iterator[np.ndarray]:
    """Initial decision vectors: heading profiles x speed profiles x durations."""
    n, lim = prob.n, prob.lim
    X, Y, dth, v0, vf = prob.X, prob.Y, prob.dth, prob.v0, prob.vf
    dist = math.hypot(X, Y)
    bearing = math.atan2(Y, X) if dist > 1e-9 else 0.5 * dth
    # Bearing wound to lie "between" 0 and dth (fewest total turning).
    cands = [bearing + 2 * math.pi * k for k in (-1, 0, 1)]
    beta = min(cands, key=lambda b: abs(b) + abs(dth - b))
    tau = np.linspace(0.0, 1.0, n + 1)
    profiles = []
    # Turn towards the goal, drive, turn to the final heading.
    prof = np.interp(tau, [0.0, 0.3, 0.7, 1.0], [0.0, beta, beta, dth])
    profiles.append(prof)
    profiles.append(dth * tau)  # uniform turning (arc-like)
    # Hermite-like: heading of a cubic from (0,0,0) to (X,Y,dth).
    profiles.append(np.interp(tau, [0.0, 0.5, 1.0], [0.0, beta, dth]))
    v_c = min(lim.v_max, max(v0, vf, math.sqrt(lim.a_max * max(dist, 1e-3)), 0.3 * lim.v_max))
    for prof in profiles:
        phi = np.diff(prof)
        turn = np.sum(np.abs(phi))
        for f_v in (1.0, 0.5):
            vc = max(v_c * f_v, 1e-3)
            vprof = np.interp(tau, [0.0, 0.3, 0.7, 1.0], [v0, vc, vc, vf])
            mean_v = max(np.mean(vprof), 1e-3)
            T = max(1.2 * T_lb, dist / mean_v * 1.1, turn / lim.w_max * 1.2,
                    abs(vf - v0) / lim.a_max * 1.2, 1e-2)
            T = min(T, 0.95 * lim.t_max)
            vfit = _fit_speeds(phi, vprof, T, X, Y, lim)
            dv = np.diff(vfit)
            yield np.concatenate((dv, phi, [T]))


def _fit_speeds(phi: np.ndarray, vnom: np.ndarray, T: float, X: float, Y: float,
                lim: Limits) -> np.ndarray:
    """Speed nodes (n+1,) closest to vnom that hit (X, Y) for the heading profile."""
    n = phi.shape[0]
    h = T / n
    th = np.concatenate(([0.0], np.cumsum(phi[:-1])))
    E = seg_integrals(phi)
    rot = h * np.exp(1j * th)
    # p = sum rot (v_k E0 + (v_{k+1} - v_k) E1) = sum rot (v_k (E0 - E1) + v_{k+1} E1)
    A = np.zeros(n + 1, dtype=complex)
    A[:-1] += rot * (E[0] - E[1])
    A[1:] += rot * E[1]
    M = np.vstack((A.real, A.imag))[:, 1:-1]  # end speeds fixed
    r = np.array([X, Y]) - np.vstack((A.real, A.imag)) @ vnom
    try:
        delta = M.T @ np.linalg.solve(M @ M.T + 1e-9 * np.eye(2), r)
    except np.linalg.LinAlgError:
        return vnom
    v = vnom.copy()
    v[1:-1] = np.clip(vnom[1:-1] + delta, 0.0, lim.v_max)
    return v


def _extract(prob: _Problem, z: np.ndarray) -> Primitive | None:
    """Controls of z if every constraint holds (bounds exactly after clipping)."""
    n, lim = prob.n, prob.lim
    T = float(z[2 * n])
    h = T / n
    a = np.clip(z[:n] / h, -lim.a_max, lim.a_max)
    w = np.clip(z[n : 2 * n] / h, -lim.w_max, lim.w_max)
    zz = np.concatenate((a * h, w * h, [T]))
    if abs(np.sum(zz[:n]) - (prob.vf - prob.v0)) > 1e-7:
        return None
    if abs(np.sum(zz[n : 2 * n]) - prob.dth) > 1e-7:
        return None
    v = prob.v0 + np.cumsum(zz[:n])
    if np.any(v < -BOUND_TOL) or np.any(v > lim.v_max + BOUND_TOL) or lim.t_max + BOUND_TOL < T:
        return None
    pos = end_position(zz, 0.0, prob.v0, n)
    if abs(pos - complex(prob.X, prob.Y)) > POS_TOL:
        return None
    cost = T + h * float(np.sum(lim.r_a * a * a + lim.r_w * w * w))
    return Primitive(duration=T, a=a, w=w, cost=cost)


def solve_pair(th0: float, v0: float, xf: float, yf: float, thf: float, vf: float,
               lim: Limits, n_seg: int = 16,
               warm: list[Primitive] | None = None) -> tuple[str, Primitive | None]:
    """Solve one pair; returns (status, primitive) with status solved/pruned/failed.

    ``warm``: solutions of neighbouring pairs used as first initial guesses
    (continuation); their heading profile and speeds are rescaled to this pair.
    """
    pin_single_thread()
    c, s = math.cos(th0), math.sin(th0)
    X, Y = c * xf + s * yf, -s * xf + c * yf  # end position in the start frame
    dist = math.hypot(X, Y)
    T1d = lower_bound_time(dist, v0, vf, lim)
    best: Primitive | None = None
    any_feasible = False
    for dth in _windings(thf - th0):
        T_lb = max(T1d, abs(dth) / lim.w_max)
        if T_lb > lim.t_max:
            continue
        any_feasible = True
        if best is not None and _cost_lb(T_lb, dth, vf - v0, lim) >= best.cost - 1e-9:
            continue
        prob = _Problem(X, Y, dth, v0, vf, lim, n_seg, T_lb)
        inits: list[np.ndarray] = []
        for p in warm or []:
            if p.a.shape[0] == n_seg and abs(np.sum(p.w) * p.duration / n_seg - dth) < math.pi:
                inits.append(_warm_vector(p, prob))
        for z0 in itertools.chain(inits, _guesses(prob, T_lb)):
            z = _run_slsqp(prob, z0) if _slsqp() is not None else _run_scipy(prob, z0)
            if z is None:
                continue
            sol = _extract(prob, z)
            if sol is not None:
                if best is None or sol.cost < best.cost:
                    best = sol
                break
    if not any_feasible:
        return "pruned", None
    if best is None:
        return "failed", None
    return "solved", best


def _warm_vector(p: Primitive, prob: _Problem) -> np.ndarray:
    """A neighbour's solution adapted to this pair's end conditions."""
    n = prob.n
    h = p.duration / n
    phi = p.w * h
    phi = phi + (prob.dth - phi.sum()) / n
    dv = p.a * h
    dv = dv + ((prob.vf - prob.v0) - dv.sum()) / n
    return np.concatenate((dv, phi, [p.duration]))
