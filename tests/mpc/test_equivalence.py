"""The vectorised constraint building equals the code it replaced, to the bit.

The thesis scenarios are fragile (6.1.5b passes only with the exact row construction),
so speed work on ``constraints.halfplanes``, ``constraints.point_offsets`` and
``footprint.support``/``predicted_headings`` must not change a single row. The
references below are those functions as of commit fbc87ab (before the speed-ups); they
are compared on random and hand-built geometry: pedestrians (moving 4-gons), fixed
6-gons, thin walls, an unused slot, the robot outside, on a vertex diagonal and
inside. Rows of unused slots are unspecified (the QP zeroes them) and not compared.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import footprint as fp
from hawheel_core.params import MpcParams, VehicleParams


def _ref_point_offsets(radius, sides, phi0, n_vert):
    k = np.minimum(np.arange(n_vert)[None, :], sides[:, None] - 1)
    ang = 2.0 * np.pi * k / sides[:, None] + phi0[:, None]
    return radius[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def _ref_support(h, lo, hi, corners):
    f = corners[:, 0] + 1j * corners[:, 1]
    rho = np.abs(f)
    hc = (h[..., 0] - 1j * h[..., 1])[..., None]
    z_lo = hc * (np.exp(1j * lo)[None, :, None] * f)
    z_hi = hc * (np.exp(1j * hi)[None, :, None] * f)
    peak = (z_lo.imag <= 0.0) & (z_hi.imag >= 0.0) & ((z_lo.real > 0.0) | (z_hi.real > 0.0))
    peak |= (hi - lo >= np.pi)[None, :, None]
    val = np.where(peak, rho, np.maximum(z_lo.real, z_hi.real))
    return np.maximum(val.max(axis=-1), 0.0)


def _ref_predicted_headings(theta0, u, eps, tau, w_max):
    n = len(u)
    out = np.empty(n + 1)
    th = float(theta0)
    out[0] = th
    ux, uy = u[:, 0].tolist(), u[:, 1].tolist()
    for k in range(n):
        w = (-math.sin(th) * ux[k] + math.cos(th) * uy[k]) / eps
        th += tau * min(max(w, -w_max), w_max)
        out[k + 1] = th
    return out


def _ref_dangerous_approach(v1: np.ndarray, v2: np.ndarray, vr: np.ndarray,
                       n1: np.ndarray | None = None, n2: np.ndarray | None = None
                       ) -> np.ndarray:
    """Collision-cone test on complex plane vectors (any equal shapes) -> bool.

    ``vr = a1 v1 + a2 v2``: True where ``a1 > 0 and a2 > 0`` or the system is singular
    (``|v1 x v2| <= 1e-9 |v1| |v2|``, which includes a zero v1 or v2); ``n1, n2`` are
    ``|v1|, |v2|`` if known.
    """
    det = (v1.conj() * v2).imag
    n1 = np.abs(v1) if n1 is None else n1
    n2 = np.abs(v2) if n2 is None else n2
    singular = np.abs(det) <= cons._SINGULAR * n1 * n2
    a1 = (vr.conj() * v2).imag * det  # a1 det^2
    a2 = (v1.conj() * vr).imag * det  # a2 det^2
    return singular | ((a1 > 0.0) & (a2 > 0.0))


def _ref_halfplanes(geom: cons.SlotGeometry, robot: np.ndarray, robot_vel: np.ndarray,
               cone_inflation: float = 0.0, pass_bias: float = 0.0,
               nearest_walls: bool = False) -> cons.HalfPlanes:
    """``constraints.halfplanes`` as of commit fbc87ab."""
    S, V = geom.offsets.shape[:2]
    o = cons._cview(geom.offsets)  # (S, V)
    o2 = np.concatenate([o[:, 1:], o[:, :1]], axis=1)
    n = -1j * (o2 - o)  # outward normal of a ccw edge: (dy, -dx)
    nrm = np.abs(n)
    valid = nrm > 1e-12
    n = n / np.where(valid, nrm, 1.0)
    k = np.where(valid, (n * o.conj()).real, np.inf)  # n' o_e, (S, V)
    c = cons._cview(geom.centre)  # (S, N+1)
    r = cons._cview(robot)  # (N+1,)
    d = r[None, :] - c  # r - c
    # Signed distance of the robot to every edge line; the farthest separating edge.
    if pass_bias > 0.0:
        los = -d / np.maximum(np.abs(d), 1e-12)  # line of sight robot -> centre
        dc = d + np.where(geom.activation[:, None], pass_bias * (-1j) * los, 0.0)
    else:
        dc = d
    sd = (n[:, None, :] * dc.conj()[..., None]).real - k[:, None, :]  # (S, N+1, V)
    e = np.argmax(sd, axis=2)
    row0, cell0 = cons._grid(S, sd.shape[1], V)
    flat = e + row0  # index into (S, V) arrays
    inside = sd.reshape(-1)[cell0 + e] <= 0.0  # max_e d_e <= 0
    ne = n.ravel()[flat]
    # Edge half-plane on the robot's side: -n' x <= -n' (c + o_e).
    h = -ne
    lim = -((ne * c.conj()).real + k.ravel()[flat])
    # Collision-cone activation: vR = a1 v1 + a2 v2 (Cramer).
    v1 = o.ravel()[flat] - d
    v2 = o2.ravel()[flat] - d
    vr = cons._cview(robot_vel)[None, :] - cons._cview(geom.velocity)[:, None]
    n1, n2 = np.abs(v1), np.abs(v2)
    if cone_inflation > 0.0:
        e1, e2 = o.ravel()[flat], o2.ravel()[flat]
        w1 = v1 + cone_inflation * e1 / np.maximum(np.abs(e1), 1e-12)
        w2 = v2 + cone_inflation * e2 / np.maximum(np.abs(e2), 1e-12)
        danger = _ref_dangerous_approach(w1, w2, vr)
    else:
        danger = _ref_dangerous_approach(v1, v2, vr, n1, n2)
    keep = danger | ~geom.activation[:, None] | inside
    # Safe approach: line through the nearest end point Pm, normal to Pm - r.
    near1 = n1 <= n2
    pm = np.where(near1, v1, v2)
    pn = np.where(near1, n1, n2)
    alt = ~keep & (pn > 1e-12)
    hu = pm / np.where(alt, pn, 1.0)
    h = np.where(alt, hu, h)
    if cone_inflation > 0.0 and np.any(alt):
        # Footprint mode: the line moved to the polygon's nearest point along hu (it
        # touches the polygon, so the half-plane holds all of it, not only Pm).
        sup = (hu[..., None] * o.conj()[:, None, :]).real.min(axis=-1)
        lim = np.where(alt, (hu * c.conj()).real + sup, lim)
    else:
        lim = np.where(alt, (hu * (pm + r[None, :]).conj()).real, lim)
    if nearest_walls and np.any(~geom.activation):
        # Slots without activation (walls): the line through the polygon's point nearest
        # to r, normal to it (the face line when that point is inside a face; at a
        # corner it turns with r, so P can slide round the corner).
        a = o[:, None, :] - d[..., None]  # vertices - r, (S, N+1, V)
        b = o2[:, None, :] - d[..., None]
        ab = b - a
        den = np.maximum((ab * ab.conj()).real, 1e-18)
        t = np.clip(-(a * ab.conj()).real / den, 0.0, 1.0)
        q = a + t * ab  # nearest point of each edge, relative to r
        qd = np.abs(q)
        j = np.argmin(np.where((ab * ab.conj()).real > 1e-18, qd, np.inf), axis=-1)
        qn = np.take_along_axis(q, j[..., None], axis=-1)[..., 0]
        qa = np.abs(qn)
        use = ~geom.activation[:, None] & ~inside & (qa > 1e-9)
        hq = qn / np.where(use, qa, 1.0)
        h = np.where(use, hq, h)
        lim = np.where(use, (hq * (qn + r[None, :]).conj()).real, lim)
    # Orientation: the robot position of that step satisfies the row.
    sgn = np.where(((h * r[None, :].conj()).real > lim) & ~inside, -1.0, 1.0)
    h = sgn * h
    return cons.HalfPlanes(np.stack([h.real, h.imag], axis=-1), sgn * lim, e, ~alt, inside)


N = 20


def probe_cases(geom: cons.SlotGeometry):
    """(robot (N+1, 2), velocity (N+1, 2)) with P held at each of the first 6 slots'
    centre (inside), on a vertex diagonal and far out, still or heading at the vertex."""
    for s in range(6):
        c = geom.centre[s, 0]
        v = geom.offsets[s, 0]
        for start in (c, c + 2.0 * v, c + 0.5 * v, c + np.array([0.0, 3.0])):
            robot = np.repeat(start[None, :], N + 1, axis=0)
            for vel in (np.zeros((N + 1, 2)), np.repeat(-(v / np.linalg.norm(v))[None], N + 1, 0)):
                yield robot, vel


def _geometry(rng: np.random.Generator, robot0: np.ndarray) -> cons.SlotGeometry:
    """3 pedestrians, 1 fixed 6-gon, 2 walls, 1 unused slot (8 vertices, padded)."""
    nv, t = 8, 0.2 * np.arange(N + 1)
    pos = robot0 + rng.uniform(-3.0, 3.0, (4, 2))
    vel = np.vstack([rng.uniform(-1.0, 1.0, (3, 2)), np.zeros((1, 2))])
    vel[0] *= rng.integers(0, 2)  # sometimes a still pedestrian (robot-facing box)
    phi0 = cons.phi0_rule(pos, vel, robot0, 0.1)
    off = cons.point_offsets(np.array([0.4, 0.4, 0.4, 0.6]), np.array([4, 4, 4, 6]), phi0, nv)
    np.testing.assert_array_equal(
        off, _ref_point_offsets(np.array([0.4, 0.4, 0.4, 0.6]), np.array([4, 4, 4, 6]), phi0, nv))
    a = robot0 + rng.uniform(-2.0, 2.0, 2)
    walls = cons.prepare_walls((np.array([a, a + rng.uniform(-4.0, 4.0, 2)]),
                                np.array([[-5.0, 1.0], [5.0, 1.0], [5.0, 1.1], [-5.0, 1.1]])
                                + robot0))
    wv = walls.vertices[:, np.minimum(np.arange(nv), walls.vertices.shape[1] - 1)]
    centre = np.empty((7, N + 1, 2))
    centre[:4] = pos[:, None, :] + t[None, :, None] * vel[:, None, :]
    centre[4:6] = walls.centre[:, None, :]
    centre[6] = robot0 + 1e4
    offsets = np.concatenate([off, wv - walls.centre[:, None, :], np.zeros((1, nv, 2))])
    offsets[6] = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])[
        np.minimum(np.arange(nv), 3)]
    velocity = np.vstack([vel, np.zeros((3, 2))])
    activation = np.array([True] * 4 + [False] * 3)
    active = np.array([True] * 6 + [False])
    return cons.SlotGeometry(centre, offsets, velocity, activation, active)


def _robot(rng: np.random.Generator, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u = rng.uniform(-0.7, 0.7, (N + 1, 2))
    path = start + 0.2 * np.concatenate([np.zeros((1, 2)), np.cumsum(u[:-1], axis=0)])
    return path, u


def _assert_same(geom, robot, vel, *args) -> None:
    new = cons.halfplanes(geom, robot, vel, *args)
    ref = _ref_halfplanes(geom, robot, vel, *args)
    a = geom.active
    for name in ("h", "l", "edge", "dangerous", "inside"):
        np.testing.assert_array_equal(getattr(new, name)[a], getattr(ref, name)[a], err_msg=name)


MODES = [(), (0.525, 0.33, True), (0.525, 0.0, False), (0.0, 0.33, True)]


@pytest.mark.parametrize("mode", MODES, ids=["thesis", "footprint", "cone", "bias-walls"])
def test_halfplanes_equal_the_reference_on_random_geometry(mode) -> None:
    rng = np.random.default_rng(7)
    for _ in range(60):
        robot0 = rng.uniform(-5.0, 5.0, 2)
        geom = _geometry(rng, robot0)
        robot, vel = _robot(rng, robot0)
        _assert_same(geom, robot, vel, *mode)


@pytest.mark.parametrize("mode", MODES, ids=["thesis", "footprint", "cone", "bias-walls"])
def test_halfplanes_equal_the_reference_inside_and_on_diagonals(mode) -> None:
    geom = _geometry(np.random.default_rng(3), np.zeros(2))
    for robot, vel in probe_cases(geom):
        _assert_same(geom, robot, vel, *mode)


def test_support_and_headings_equal_the_reference() -> None:
    rng = np.random.default_rng(11)
    corners = fp.corners_about_p(VehicleParams(), MpcParams().eps)
    for _ in range(50):
        ang = rng.uniform(-np.pi, np.pi, (5, N + 1))
        h = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        h[0, :3] = [[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]]  # axis normals (signed zeros)
        u = rng.uniform(-0.7, 0.7, (N, 2))
        theta = fp.predicted_headings(rng.uniform(-4, 4), u, 0.3, 0.2, 1.0)
        np.testing.assert_array_equal(
            theta, _ref_predicted_headings(theta[0], u, 0.3, 0.2, 1.0))
        lo, hi = fp.heading_intervals(theta, 0.2)
        np.testing.assert_array_equal(fp.support(h, lo, hi, corners),
                                      _ref_support(h, lo, hi, corners))
