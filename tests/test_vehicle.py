"""Vehicle model: feedback linearisation, exact integration, drive kinematics, saturation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from hawheel_core.params import VehicleParams
from hawheel_core.vehicle import (
    fl_matrix,
    fl_matrix_inv,
    footprint_corners,
    integrate_unicycle,
    point_c,
    point_p,
    saturate_command,
    unicycle_from_wheels,
    wheels_from_unicycle,
    wrap_angle,
)

angles = st.floats(-10.0, 10.0, allow_nan=False)
epsilons = st.one_of(st.floats(0.01, 2.0), st.floats(-2.0, -0.01))
FAST = settings(max_examples=40, deadline=None)


@FAST
@given(theta=angles, eps=epsilons)
def test_fl_matrix_times_inverse_is_identity(theta: float, eps: float) -> None:
    t = fl_matrix(theta, eps)
    np.testing.assert_allclose(t @ fl_matrix_inv(theta, eps), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(fl_matrix_inv(theta, eps) @ t, np.eye(2), atol=1e-12)
    assert np.linalg.det(t) == pytest.approx(eps)


def test_fl_inverse_rejects_zero_eps() -> None:
    with pytest.raises(ValueError, match="eps"):
        fl_matrix_inv(0.3, 0.0)


@FAST
@given(theta=angles, eps=epsilons, v=st.floats(-1, 1), w=st.floats(-2, 2))
def test_fl_matrix_is_the_derivative_of_point_p(theta: float, eps: float, v: float,
                                                w: float) -> None:
    # P' by central differences of P(C(t), theta(t)) along the unicycle flow.
    h = 1e-6
    pose = np.array([0.3, -0.2, theta])
    p1 = point_p(integrate_unicycle(pose, v, w, h), eps)
    p0 = point_p(integrate_unicycle(pose, v, w, -h), eps)
    np.testing.assert_allclose((p1 - p0) / (2 * h), fl_matrix(theta, eps) @ [v, w], atol=1e-6)


@FAST
@given(theta=angles, eps=epsilons, x=st.floats(-50, 50), y=st.floats(-50, 50))
def test_point_p_and_point_c_round_trip(theta: float, eps: float, x: float, y: float) -> None:
    p = point_p(np.array([x, y, theta]), eps)
    assert np.hypot(*(p - [x, y])) == pytest.approx(abs(eps))
    np.testing.assert_allclose(point_c(p, theta, eps), [x, y], atol=1e-9)


def _rk45(pose: np.ndarray, v: float, w: float, h: float) -> np.ndarray:
    def f(_t: float, s: np.ndarray) -> list[float]:
        return [v * np.cos(s[2]), v * np.sin(s[2]), w]

    sol = solve_ivp(f, (0.0, h), pose, method="DOP853", rtol=1e-11, atol=1e-12)
    return sol.y[:, -1]


@FAST
@given(
    v=st.floats(-1.5, 1.5),
    w=st.one_of(st.floats(-3.0, 3.0), st.floats(-1e-7, 1e-7), st.just(0.0)),
    h=st.floats(0.0, 3.0),
    theta=angles,
)
def test_integrate_unicycle_matches_fine_numerical_integration(v: float, w: float, h: float,
                                                                theta: float) -> None:
    pose = np.array([1.0, -2.0, theta])
    exact = integrate_unicycle(pose, v, w, h)
    ref = _rk45(pose, v, w, h)
    np.testing.assert_allclose(exact[:2], ref[:2], atol=1e-8)
    assert abs(wrap_angle(exact[2] - ref[2])) < 1e-8
    assert -np.pi < exact[2] <= np.pi


def test_integrate_unicycle_known_arcs() -> None:
    # Quarter circle of radius 1 counter-clockwise from the origin heading east.
    end = integrate_unicycle(np.array([0.0, 0.0, 0.0]), 1.0, 1.0, np.pi / 2)
    np.testing.assert_allclose(end, [1.0, 1.0, np.pi / 2], atol=1e-12)
    # Straight line.
    np.testing.assert_allclose(integrate_unicycle(np.array([1.0, 1.0, np.pi / 2]), 0.5, 0.0, 2.0),
                               [1.0, 2.0, np.pi / 2], atol=1e-12)
    # Turn on the spot.
    np.testing.assert_allclose(integrate_unicycle(np.array([0.0, 0.0, 3.0]), 0.0, 1.0, 0.5),
                               [0.0, 0.0, wrap_angle(3.5)], atol=1e-12)


@FAST
@given(v=st.floats(-2, 2), w=st.floats(-3, 3))
def test_wheel_unicycle_round_trip(v: float, w: float) -> None:
    vp = VehicleParams()
    w_r, w_l = wheels_from_unicycle(v, w, vp)
    v2, w2 = unicycle_from_wheels(w_r, w_l, vp)
    assert v2 == pytest.approx(v, abs=1e-12)
    assert w2 == pytest.approx(w, abs=1e-12)


def test_wheels_known_values() -> None:
    vp = VehicleParams(wheel_radius=0.16, track=0.56)
    # Pure rotation at 1 rad/s: wheels at +-(d/2)/r.
    w_r, w_l = wheels_from_unicycle(0.0, 1.0, vp)
    assert w_r == pytest.approx(0.28 / 0.16)
    assert w_l == pytest.approx(-0.28 / 0.16)
    assert unicycle_from_wheels(5.0, 5.0, vp) == pytest.approx((0.8, 0.0))


@FAST
@given(v=st.floats(-5, 5), w=st.floats(-10, 10))
def test_saturate_command_keeps_curvature_and_limits(v: float, w: float) -> None:
    vp = VehicleParams()
    vs, ws = saturate_command(v, w, vp)
    assert abs(ws) <= vp.w_max + 1e-12
    w_r, w_l = wheels_from_unicycle(vs, ws, vp)
    assert max(abs(w_r), abs(w_l)) <= vp.wheel_speed_max + 1e-9
    # Same direction of (v, w): a scale factor k in (0, 1].
    k = np.hypot(vs, ws) / max(np.hypot(v, w), 1e-300)
    assert 0.0 <= k <= 1.0 + 1e-12
    np.testing.assert_allclose([vs, ws], [k * v, k * w], atol=1e-12)
    # Within the limits the command is untouched.
    wr0, wl0 = wheels_from_unicycle(v, w, vp)
    if abs(w) <= vp.w_max and max(abs(wr0), abs(wl0)) <= vp.wheel_speed_max:
        assert (vs, ws) == pytest.approx((v, w))
    else:  # otherwise one limit is active
        active = max(abs(ws) / vp.w_max, max(abs(w_r), abs(w_l)) / vp.wheel_speed_max)
        assert active == pytest.approx(1.0)


def test_saturate_command_known_case() -> None:
    vp = VehicleParams(w_max=1.0, wheel_speed_max=6.5)
    # w = 2 is clipped to 1 with v halved; wheels (0.5 +- 0.28) / 0.16 < 6.5.
    assert saturate_command(1.0, 2.0, vp) == pytest.approx((0.5, 1.0))
    # Straight at 2 m/s: wheels 12.5 rad/s -> scaled to 6.5 rad/s = 1.04 m/s.
    assert saturate_command(2.0, 0.0, vp) == pytest.approx((1.04, 0.0))


@FAST
@given(a=st.floats(-100, 100))
def test_wrap_angle_range_and_equivalence(a: float) -> None:
    b = wrap_angle(a)
    assert -np.pi < b <= np.pi
    assert np.cos(a) == pytest.approx(np.cos(b), abs=1e-9)
    assert np.sin(a) == pytest.approx(np.sin(b), abs=1e-9)


def test_wrap_angle_boundaries_and_arrays() -> None:
    assert wrap_angle(np.pi) == pytest.approx(np.pi)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)
    np.testing.assert_allclose(wrap_angle(np.array([0.0, 3 * np.pi / 2])), [0.0, -np.pi / 2])
    # floats just above pi: the rounding of the modulo must not produce -pi
    above = np.nextafter(np.pi, 4.0)
    for a in (above, np.nextafter(above, 4.0), np.nextafter(-np.pi, -4.0), 3 * np.pi):
        b = wrap_angle(a)
        assert -np.pi < b <= np.pi
        assert (np.cos(b), np.sin(b)) == pytest.approx((np.cos(a), np.sin(a)), abs=1e-12)


def test_footprint_corners() -> None:
    vp = VehicleParams(length=1.0, width=0.6, footprint_offset=0.1)
    c = footprint_corners(np.array([1.0, 2.0, np.pi / 2]), vp)
    # Heading north: front is +y, right is +x.
    np.testing.assert_allclose(c, [[1.3, 2.6], [0.7, 2.6], [0.7, 1.6], [1.3, 1.6]], atol=1e-12)
    x, y = c[:, 0], c[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(0.6)  # counter-clockwise
