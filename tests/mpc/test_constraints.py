"""Hand-built constraint geometry (mpc.constraints)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import workspace as mws
from hawheel_core.params import MpcParams

A = 0.5  # half side of the test square


def _square_geom(centre=(0.0, 0.0), velocity=(0.0, 0.0), steps: int = 1,
                 activation: bool = True) -> cons.SlotGeometry:
    """Axis-aligned square of half side A (vertices at 45 deg), still or moving."""
    off = cons.point_offsets(np.array([A * np.sqrt(2)]), np.array([4]),
                             np.array([np.pi / 4]), 4)
    c = np.asarray(centre, float)[None, None, :] + np.zeros((1, steps, 2))
    return cons.SlotGeometry(c, off, np.asarray(velocity, float)[None, :],
                             np.array([activation]), np.array([True]))


def _one(geom: cons.SlotGeometry, robot, vel=(0.0, 0.0)) -> tuple[np.ndarray, float, bool]:
    r = np.asarray(robot, float)[None, :]
    hp = cons.halfplanes(geom, r, np.asarray(vel, float)[None, :])
    return hp.h[0, 0], float(hp.l[0, 0]), bool(hp.dangerous[0, 0])


def test_edge_choice_single_separating_edge() -> None:
    g = _square_geom(activation=False)
    h, lim, _ = _one(g, (3.0, 0.2))
    np.testing.assert_allclose(h, [-1.0, 0.0], atol=1e-12)  # -x <= -A: x >= A
    assert lim == pytest.approx(-A)
    h, lim, _ = _one(g, (0.1, -2.0))
    np.testing.assert_allclose(h, [0.0, 1.0], atol=1e-12)  # y <= -A
    assert lim == pytest.approx(-A)


def test_disambiguation_takes_the_farthest_separating_edge() -> None:
    g = _square_geom(activation=False)
    # Both the right (x = A) and the top (y = A) lines separate; the right one is farther.
    h, lim, _ = _one(g, (3.0, 2.0))
    np.testing.assert_allclose(h, [-1.0, 0.0], atol=1e-12)
    h, lim, _ = _one(g, (1.0, 4.0))
    np.testing.assert_allclose(h, [0.0, -1.0], atol=1e-12)
    assert lim == pytest.approx(-A)


def _cone_case(s1: float, s2: float) -> tuple[np.ndarray, float, bool, np.ndarray]:
    """Robot right of the square; vR = s1 v1 + s2 v2 towards the right edge's ends."""
    g = _square_geom(activation=True)
    r = np.array([2.0, 0.3])
    p1, p2 = np.array([A, -A]), np.array([A, A])  # end points of the right edge
    vr = s1 * (p1 - r) + s2 * (p2 - r)
    h, lim, kept = _one(g, r, vr)
    return h, lim, kept, r


@pytest.mark.parametrize("s1,s2,expect_edge", [
    (1.0, 1.0, True), (1.0, -1.0, False), (-1.0, -1.0, False), (-1.0, 1.0, False)])
def test_activation_sign_cases(s1: float, s2: float, expect_edge: bool) -> None:
    h, lim, kept, r = _cone_case(s1, s2)
    assert kept is expect_edge
    if expect_edge:
        np.testing.assert_allclose(h, [-1.0, 0.0], atol=1e-12)
        assert lim == pytest.approx(-A)
    else:
        pm = np.array([A, A])  # the nearer end point to r = (2, 0.3)
        hh = (pm - r) / np.linalg.norm(pm - r)
        np.testing.assert_allclose(h, hh, atol=1e-12)
        assert lim == pytest.approx(hh @ pm)
        assert h @ r <= lim  # oriented to contain the robot


def test_activation_singular_counts_as_dangerous() -> None:
    z = np.zeros(3, complex)
    v1 = np.array([1 + 0j, 0j, 2 + 2j])
    v2 = np.array([2 + 0j, 1 + 1j, -1 - 1j])  # collinear, zero, opposite
    vr = np.array([0 + 1j, 1 + 0j, 1 - 1j])
    assert np.all(cons.dangerous_approach(v1, v2, vr))
    # Non-singular controls: inside the cone vs outside.
    a, b = np.array([1 + 1j]), np.array([1 - 1j])
    assert cons.dangerous_approach(a, b, np.array([1 + 0j]))[0]
    assert not cons.dangerous_approach(a, b, np.array([-1 + 0j]))[0]
    assert not cons.dangerous_approach(a, b, np.array([0j]))[0]
    assert z.shape == (3,)


def test_relative_velocity_uses_the_obstacle_velocity() -> None:
    """A still robot approached by the obstacle is a dangerous approach."""
    g = _square_geom(velocity=(1.0, 0.0), activation=True)
    _, _, kept = _one(g, (2.0, 0.0), (0.0, 0.0))
    assert kept
    g = _square_geom(velocity=(-1.0, 0.0), activation=True)
    _, _, kept = _one(g, (2.0, 0.0), (0.0, 0.0))
    assert not kept


def test_orientation_contains_robot_and_excludes_obstacle_random() -> None:
    rng = np.random.default_rng(11)
    S, N = 6, 9
    radius = rng.uniform(0.2, 0.8, S)
    sides = rng.integers(3, 8, S)
    off = cons.point_offsets(radius, sides, rng.uniform(-np.pi, np.pi, S), 8)
    centre = rng.uniform(-3, 3, (S, 1, 2)) + np.zeros((S, N, 2))
    vel = rng.normal(size=(S, 2))
    geom = cons.SlotGeometry(centre, off, vel, rng.random(S) < 0.5, np.ones(S, bool))
    robot = rng.uniform(-5, 5, (N, 2))
    hp = cons.halfplanes(geom, robot, rng.normal(size=(N, 2)))
    np.testing.assert_allclose(np.linalg.norm(hp.h, axis=-1), 1.0)
    val = np.einsum("snk,nk->sn", hp.h, robot) - hp.l
    assert np.all(val[~hp.inside] <= 1e-12)
    # A kept edge excludes the whole polygon (every vertex on the forbidden side or line).
    verts = centre[:, :, None, :] + off[:, None, :, :]
    vv = np.einsum("snk,snvk->snv", hp.h, verts) - hp.l[..., None]
    edge_rows = hp.dangerous & ~hp.inside
    assert np.all(vv[edge_rows] >= -1e-9)
    assert edge_rows.any() and (~edge_rows).any()


def test_inside_exits_through_nearest_face() -> None:
    g = _square_geom(activation=True)
    r = np.array([0.4, 0.1])  # inside, nearest face x = A
    hp = cons.halfplanes(g, r[None, :], np.zeros((1, 2)))
    assert hp.inside[0, 0]
    np.testing.assert_allclose(hp.h[0, 0], [-1.0, 0.0], atol=1e-12)
    assert hp.h[0, 0] @ r > hp.l[0, 0]  # the robot violates it: leave through x >= A


def _wall_geom(poly: np.ndarray) -> cons.SlotGeometry:
    walls = cons.prepare_walls((poly,))
    off = walls.vertices - walls.centre[:, None, :]
    c = walls.centre[:, None, :]
    return cons.SlotGeometry(c, off, np.zeros((1, 2)), np.array([False]), np.array([True]))


def test_long_thin_wall_gives_the_face_towards_the_robot() -> None:
    wall = np.array([[-5.0, -0.05], [5.0, -0.05], [5.0, 0.05], [-5.0, 0.05]])
    g = _wall_geom(wall[::-1])  # clockwise input is accepted
    h, lim, _ = _one(g, (3.0, 1.0), (0.5, -0.5))
    np.testing.assert_allclose(h, [0.0, -1.0], atol=1e-12)
    assert lim == pytest.approx(-0.05)
    h, lim, _ = _one(g, (-4.0, -0.7), (0.5, 0.0))  # moving parallel: the face is kept
    np.testing.assert_allclose(h, [0.0, 1.0], atol=1e-12)
    assert lim == pytest.approx(-0.05)
    h, lim, _ = _one(g, (7.0, 0.5))  # beyond the end: the end face is farther
    np.testing.assert_allclose(h, [-1.0, 0.0], atol=1e-12)
    assert lim == pytest.approx(-5.0)


def test_wall_segment_and_selection() -> None:
    seg = np.array([[0.0, 0.0], [4.0, 0.0]])
    g = _wall_geom(seg)
    h, lim, _ = _one(g, (2.0, -1.0))
    np.testing.assert_allclose(h, [0.0, 1.0], atol=1e-12)
    assert lim == pytest.approx(0.0)
    walls = cons.prepare_walls((
        np.array([[0.0, 5.0], [1.0, 5.0], [1.0, 6.0], [0.0, 6.0]]),  # 5 m away
        np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 1.2]]),  # 1 m away
        np.array([[3.0, 0.0], [3.0, 2.0]]),  # 3 m away
    ))
    d = cons.wall_distances(walls, np.array([0.0, 0.0]))
    np.testing.assert_allclose(d, [5.0, 1.0, 3.0])
    np.testing.assert_array_equal(cons.select_walls(walls, np.zeros(2), 4.0, 8), [1, 2])
    np.testing.assert_array_equal(cons.select_walls(walls, np.zeros(2), 10.0, 2), [1, 2])
    assert cons.wall_distances(walls, np.array([0.5, 5.5]))[0] == 0.0


def _area(p: np.ndarray) -> float:
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def test_convex_hull_and_non_convex_wall_pieces() -> None:
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    hull = cons.convex_hull(ell)
    assert len(hull) == 5
    assert _area(hull) == pytest.approx(3.5)  # ccw, positive
    walls = cons.prepare_walls((ell[::-1], np.array([[5.0, 0.0], [6.0, 0.0], [6.0, 1.0]])))
    src = walls.source
    assert list(src) == [0] * 4 + [1]  # the L in 4 triangles, the triangle kept
    pieces = [walls.vertices[i][: 3] for i in range(4)]
    assert sum(_area(t) for t in pieces) == pytest.approx(3.0)  # the L's own area
    assert all(_area(t) > 0 for t in pieces)
    # The concave corner (1.5, 1.5) is free: outside every piece.
    assert np.all(cons.wall_distances(walls, np.array([1.5, 1.5]))[:4] > 0.4)


@pytest.mark.parametrize("sides", [16, 8, 7])
def test_speed_polygon_is_inscribed(sides: int) -> None:
    p = replace(MpcParams(), speed_polygon_sides=sides, forward_row=False)
    coef, lo, hi = cons.speed_rows(p, np.zeros((p.horizon, 2)), terminal=True)
    assert coef.shape[1] == cons.n_speed_rows(p)
    vertex_ang = np.pi * (2 * np.arange(sides) + 1) / sides
    ang = np.concatenate([np.linspace(-np.pi, np.pi, 2001), vertex_ang])
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)

    def max_speed(i: int) -> np.ndarray:
        # Largest t with lo <= coef' (t d) <= hi along each direction d.
        proj = ring @ coef[i].T  # (dirs, K)
        with np.errstate(divide="ignore"):
            t_hi = np.where(proj > 1e-12, hi[i] / proj, np.inf)
            t_lo = np.where(proj < -1e-12, lo[i] / proj, np.inf)
        return np.minimum(t_hi.min(axis=1), t_lo.min(axis=1))

    t = max_speed(0)
    assert t.max() == pytest.approx(p.v_max, rel=1e-5)  # vertices on the circle
    assert t.min() == pytest.approx(p.v_max * np.cos(np.pi / sides), rel=1e-5)
    assert np.all(t <= p.v_max * (1 + 1e-9))
    t = max_speed(p.horizon - 1)  # terminal bound dv_max
    assert t.max() == pytest.approx(p.dv_max, rel=1e-5)


@pytest.mark.parametrize("sides", [16, 7])
def test_forward_row_caps_the_speed_along_the_heading_at_v_max(sides: int) -> None:
    """``mpc.forward_row``: along the heading P (and so C, v = e' u) reaches v_max exactly
    whatever the heading, where the inscribed polygon gives its apothem at a face; in any
    direction |u| stays within the circumscribed polygon, v_max / cos(pi/n)."""
    p = replace(MpcParams(), speed_polygon_sides=sides, forward_row=True)
    N = p.horizon
    ang = np.linspace(-np.pi, np.pi, 721)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    for th in (np.pi / 2, 0.0, 0.3, np.pi / sides):
        coef, lo, hi = cons.speed_rows(p, np.zeros((N, 2)), False, th, np.zeros(2))
        e = np.array([[np.cos(th), np.sin(th)]])
        for d, cap in ((e, p.v_max), (ring, p.v_max / np.cos(np.pi / sides))):
            proj = d @ coef[0].T
            with np.errstate(divide="ignore"):
                t = np.minimum(np.where(proj > 1e-12, hi[0] / proj, np.inf).min(axis=1),
                               np.where(proj < -1e-12, lo[0] / proj, np.inf).min(axis=1))
            assert np.all(t <= cap * (1 + 1e-9))
        assert t.min() >= p.reverse_speed - 1e-9  # backwards: the reverse row
        proj = e @ coef[0].T
        t_fwd = np.where(proj > 1e-12, hi[0] / proj, np.inf).min()
        assert t_fwd == pytest.approx(p.v_max, rel=1e-9)
    assert mws.speed_cap(p) == p.v_max
    assert mws.speed_cap(replace(p, forward_row=False)) == pytest.approx(
        p.v_max * np.cos(np.pi / sides))


def test_speed_thesis_mode() -> None:
    p = replace(MpcParams(), speed_mode="thesis", reverse_speed=np.inf,
                turn_row=False)  # the thesis rows only
    N = p.horizon
    u_prev = np.zeros((N, 2))
    u_prev[:5] = [0.3, 0.4]  # fast: linearised about (0.6, 0.8)
    coef, lo, hi = cons.speed_rows(p, u_prev, terminal=False)
    np.testing.assert_allclose(coef[0, 0], [0.6, 0.8])
    assert lo[0, 0] == 0.0 and hi[0, 0] == p.v_max
    assert lo[0, 1] == -np.inf and hi[0, 1] == np.inf
    np.testing.assert_allclose(coef[6], np.eye(2))  # slow: per-axis box
    np.testing.assert_allclose(lo[6], -p.v_max)
    np.testing.assert_allclose(hi[6], p.v_max)
    _, lo, hi = cons.speed_rows(p, u_prev, terminal=True)
    np.testing.assert_allclose(hi[-1], p.dv_max)
    np.testing.assert_allclose(lo[-1], -p.dv_max)


def test_reverse_row_bounds_p_velocity_along_the_heading() -> None:
    """The extra row per step: e(heading)' u(i) >= -reverse_speed, relaxed to what
    braking from u_last reaches (e' u_last + (i+1) dv_max)."""
    p = replace(MpcParams(), reverse_speed=0.1, forward_row=False)
    N, th = p.horizon, 0.7
    e = np.array([np.cos(th), np.sin(th)])
    base = cons.speed_rows(replace(p, reverse_speed=np.inf), np.zeros((N, 2)), False)[0]
    coef, lo, hi = cons.speed_rows(p, np.zeros((N, 2)), False, th, -0.3 * e)
    assert coef.shape[1] == base.shape[1] + 1 == cons.n_speed_rows(p)
    np.testing.assert_allclose(coef[:, -1], np.broadcast_to(e, (N, 2)))
    reach = -0.3 + p.dv_max * np.arange(1, N + 1)
    np.testing.assert_allclose(lo[:, -1], np.minimum(-0.1, reach))
    assert lo[0, -1] == pytest.approx(-0.3 + p.dv_max) and lo[-1, -1] == -0.1
    assert np.all(hi[:, -1] == np.inf)
