"""Final pose control and waypoints (mpc.pose) and the turning phase of the controller."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import pose as pc
from hawheel_core.mpc.controller import (
    STATUS_DONE,
    STATUS_TURNING,
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, point_p, saturate_command, wrap_angle


def test_p_reference_far_and_near() -> None:
    eps = 0.2
    goal = np.array([3.0, 4.0])
    pose = np.array([0.0, 0.0, 1.0])
    ref = pc.p_reference(goal, pose, eps)
    np.testing.assert_allclose(ref - goal, eps * goal / 5.0)  # along the approach
    # Between eps and 2 eps the direction blends continuously (no jump at eps).
    inner = pc.p_reference(goal, np.array([3.0 - eps * (1 + 1e-9), 4.0, 0.4]), eps)
    outer = pc.p_reference(goal, np.array([3.0 - eps * (1 - 1e-9), 4.0, 0.4]), eps)
    np.testing.assert_allclose(inner, outer, atol=1e-6)
    half = pc.p_reference(goal, np.array([3.0 - 1.5 * eps, 4.0, 0.4]), eps)
    np.testing.assert_allclose(half - goal, eps * np.array([np.cos(0.2), np.sin(0.2)]))
    pose = np.array([2.95, 3.9, -0.4])  # within eps: the heading decides
    ref = pc.p_reference(goal, pose, eps)
    np.testing.assert_allclose(point_p(pose, eps) - ref, pose[:2] - goal, atol=1e-12)


def test_heading_rate_wraps_and_saturates() -> None:
    assert pc.heading_rate(np.pi - 0.1, -np.pi + 0.1, 1.5, 1.0) == pytest.approx(-0.3)
    assert pc.heading_rate(2.0, 0.0, 1.5, 1.0) == 1.0
    assert pc.heading_rate(-2.0, 0.0, 1.5, 1.0) == -1.0
    assert pc.heading_rate(0.5, 0.5, 1.5, 1.0) == 0.0


def test_advance_switching_and_final_tolerance() -> None:
    wp = pc.check_waypoints(np.array([[1.0, 0.0], [1.2, 0.0], [5.0, 0.0]]))
    assert np.isnan(wp[:, 2]).all()
    idx, reached = pc.advance(wp, 0, np.array([1.05, 0.0]), 0.5, 0.3, 0.05, 0.07)
    assert idx == 2 and not reached  # both near waypoints are within 0.3 m
    idx, reached = pc.advance(wp, 0, np.array([0.6, 0.0]), 0.5, 0.3, 0.05, 0.07)
    assert idx == 0
    idx, reached = pc.advance(wp, 2, np.array([4.97, 0.0]), 0.5, 0.3, 0.05, 0.07)
    assert idx == 2 and not reached  # too fast to stop
    idx, reached = pc.advance(wp, 2, np.array([4.97, 0.0]), 0.05, 0.3, 0.05, 0.07)
    assert reached


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((2, 4)), np.array([[np.nan, 1, 0]])])
def test_bad_waypoints(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        pc.check_waypoints(bad)


def test_closed_loop_reaches_goal_then_turns_on_the_spot() -> None:
    p, vp = replace(MpcParams(), time_limit=1e3), VehicleParams()
    goal = np.array([2.0, 1.0, np.pi / 2 + 0.8])
    ws = make_controller(p, vp, goal[None, :])
    pose = np.array([0.0, 0.0, 0.3])
    statuses = []
    turn_start = None
    for _ in range(400):
        out = controller_step(ws, pose, 0.0, Obstacles())
        statuses.append(out.status)
        v, w = saturate_command(out.v, out.w, vp)
        if out.status == STATUS_TURNING:
            turn_start = pose[:2].copy() if turn_start is None else turn_start
            assert out.v == 0.0 and abs(out.w) <= vp.w_max
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
        if out.done:
            break
    assert out.done and statuses[-1] == STATUS_DONE
    assert STATUS_TURNING in statuses
    assert np.linalg.norm(pose[:2] - goal[:2]) <= p.goal_tolerance + 1e-9
    assert abs(wrap_angle(goal[2] - pose[2])) <= p.heading_tolerance
    assert turn_start is not None
    np.testing.assert_allclose(pose[:2], turn_start, atol=1e-9)  # turned on the spot
