"""Pedestrian model: virtual box, orientation rule, prediction, velocity estimate."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hawheel_core.pedestrian import (
    box_phi0,
    finite_difference_velocity,
    predict_constant_velocity,
    virtual_box,
    virtual_boxes,
)

FAST = settings(max_examples=40, deadline=None)
coords = st.floats(-20, 20)
speeds = st.floats(-2, 2)


@FAST
@given(cx=coords, cy=coords, vx=speeds, vy=speeds, n=st.integers(3, 12),
       radius=st.floats(0.05, 2.0))
def test_box_vertices_on_circle_with_one_along_velocity(cx: float, cy: float, vx: float,
                                                        vy: float, n: int, radius: float) -> None:
    v = np.array([vx, vy])
    if np.hypot(vx, vy) < 0.05:
        v = np.array([0.3, -0.1])
    c = np.array([cx, cy])
    phi0 = box_phi0(v, c, np.array([0.0, 0.0]), v_still=0.05)
    box = virtual_box(c, radius, n, phi0)
    assert box.shape == (n, 2)
    np.testing.assert_allclose(np.linalg.norm(box - c, axis=1), radius, rtol=1e-9)
    # One vertex direction is parallel (same sense) to the velocity.
    u = (box - c) / radius
    vhat = v / np.linalg.norm(v)
    assert np.max(u @ vhat) == pytest.approx(1.0, abs=1e-9)
    # Regular polygon: equal sides 2 R sin(pi / n), counter-clockwise.
    sides = np.linalg.norm(np.roll(box, -1, axis=0) - box, axis=1)
    np.testing.assert_allclose(sides, 2 * radius * np.sin(np.pi / n), rtol=1e-9)
    x, y = box[:, 0], box[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_phi0_thesis_cases() -> None:
    robot = np.zeros(2)
    p = np.array([3.0, 1.0])
    assert box_phi0(np.array([0.0, 1.0]), p, robot, 0.05) == pytest.approx(np.pi / 2)
    assert box_phi0(np.array([2.0, 1.0]), p, robot, 0.05) == pytest.approx(np.arctan(0.5))
    assert box_phi0(np.array([-2.0, 1.0]), p, robot, 0.05) == pytest.approx(np.arctan(-0.5) + np.pi)


@FAST
@given(px=coords, py=coords, rx=coords, ry=coords, vx=st.floats(-0.03, 0.03),
       vy=st.floats(-0.03, 0.03))
def test_still_pedestrian_box_faces_the_robot(px: float, py: float, rx: float, ry: float,
                                              vx: float, vy: float) -> None:
    p, r = np.array([px, py]), np.array([rx, ry])
    if np.hypot(*(p - r)) < 1e-6:
        return
    phi0 = box_phi0(np.array([vx, vy]), p, r, v_still=0.05)
    box = virtual_box(p, 0.35, 4, phi0)
    d = (p - r) / np.linalg.norm(p - r)
    u = (box - p) / 0.35
    # A vertex on the robot-pedestrian line (on the far side; with 4 sides also the near side).
    assert np.max(u @ d) == pytest.approx(1.0, abs=1e-9)
    assert np.min(u @ d) == pytest.approx(-1.0, abs=1e-9)


def test_still_pedestrian_at_robot_position_is_defined() -> None:
    assert box_phi0(np.zeros(2), np.ones(2), np.ones(2), 0.05) == 0.0


def test_virtual_boxes_matches_single() -> None:
    c = np.array([[0.0, 0.0], [1.0, 2.0], [-3.0, 0.5]])
    phi = np.array([0.1, -2.0, 3.0])
    boxes = virtual_boxes(c, 0.4, 5, phi)
    for i in range(3):
        np.testing.assert_allclose(boxes[i], virtual_box(c[i], 0.4, 5, phi[i]))


def test_virtual_box_rejects_bad_shape() -> None:
    with pytest.raises(ValueError, match="n_sides"):
        virtual_box(np.zeros(2), 0.3, 2, 0.0)
    with pytest.raises(ValueError, match="radius"):
        virtual_boxes(np.zeros((1, 2)), 0.0, 4, np.zeros(1))


@FAST
@given(px=coords, py=coords, vx=speeds, vy=speeds, tau=st.floats(0.05, 1.0),
       steps=st.integers(0, 30))
def test_constant_velocity_prediction(px: float, py: float, vx: float, vy: float, tau: float,
                                      steps: int) -> None:
    pred = predict_constant_velocity(np.array([px, py]), np.array([vx, vy]), tau, steps)
    assert pred.shape == (steps + 1, 2)
    np.testing.assert_allclose(pred[0], [px, py])
    if steps:
        np.testing.assert_allclose(np.diff(pred, axis=0), np.tile([vx * tau, vy * tau],
                                                                  (steps, 1)), atol=1e-9)


@FAST
@given(px=coords, py=coords, vx=speeds, vy=speeds, tau=st.floats(0.01, 1.0))
def test_finite_difference_recovers_constant_velocity(px: float, py: float, vx: float,
                                                      vy: float, tau: float) -> None:
    p0 = np.array([px, py])
    p1 = p0 + tau * np.array([vx, vy])
    np.testing.assert_allclose(finite_difference_velocity(p1, p0, tau), [vx, vy], atol=1e-7)


def test_finite_difference_vectorised_and_rejects_bad_tau() -> None:
    now = np.array([[1.0, 1.0], [0.0, 0.2]])
    prev = np.array([[0.8, 1.0], [0.0, 0.0]])
    np.testing.assert_allclose(finite_difference_velocity(now, prev, 0.2), [[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="tau_s"):
        finite_difference_velocity(now, prev, 0.0)
