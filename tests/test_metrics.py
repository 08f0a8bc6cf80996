"""Metrics on hand-made traces with hand-computed answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.metrics import compute_metrics
from hawheel_core.params import MpcParams
from hawheel_core.trace import Contact, ContactKind, Fault, Trace
from hawheel_core.world import MapSpec, RobotSpec, World

NAN = np.nan


def _code(prefix: str) -> int:
    names = sim.status_names()
    return next(i for i, n in enumerate(names) if n.lower().startswith(prefix))


def _trace(**kw) -> Trace:
    """Five steps straight along +x with heading 0 (footprint 1.05 x 0.66 about C)."""
    speed = np.array([0.07, 0.14, 0.21, 0.21, 0.0])
    x = np.array([0.0, 0.014, 0.042, 0.084, 0.126])
    pose = np.stack([x, np.zeros(5), np.zeros(5)], axis=1)
    ped = np.full((5, 2, 2), NAN)
    ped[:, 0] = [2.0, 0.0]          # pedestrian a, standing ahead
    ped[3, 1] = [0.5, 0.9]          # pedestrian b, present at step 3 only
    ok = _code("ok")
    base = dict(
        t=np.arange(5) * 0.2, pose=pose, speed=speed, omega=np.zeros(5),
        accel=(speed - np.concatenate([[0.0], speed[:-1]])) / 0.2,
        u=np.array([[0.07, 0], [0.14, 0], [0.21, 0.1], [0.21, 0], [0.0, 0]]),
        predicted=np.zeros((5, 21, 2)), ped_ids=("a", "b"),
        ped_pos=ped, ped_vel=np.zeros((5, 2, 2)), waypoint_index=np.zeros(5, int),
        status=np.array([ok, _code("slack"), _code("violation"), _code("fail"), ok], np.int8),
        solve_ms=np.array([1.0, 2.0, 3.0, 4.0, 100.0]), waypoints=np.array([[0.126, 0, NAN]]),
        u_applied=np.array([[0.07, 0], [0.14, 0], [0.21, 0.1], [0.21, 0], [0.0, 0]]),
        acc_slack=np.array([0, 0, 0.04, 0.01, 0]), reached=True,
    )
    base.update(kw)
    return Trace(**base)


def _world(**kw) -> World:
    wall = np.array([[-5.0, 1.0], [5.0, 1.0], [5.0, 1.2], [-5.0, 1.2]])
    base = dict(name="hand", seed=0,
                map=MapSpec(bounds=np.array([[-5.0, -5.0], [5.0, 5.0]]), walls=(wall,)),
                robot=RobotSpec(pose=np.zeros(3)), mpc=MpcParams(v_max=0.2))
    base.update(kw)
    return World(**base)


def test_hand_computed_metrics():
    m = compute_metrics(_trace(), _world())
    assert m["steps"] == 5 and m["reached"] and m["success"] and m["collisions"] == 0
    # b at step 3: inside the footprint's x range, 0.9 - 0.33 - 0.25 = 0.32 from it
    assert m["min_pedestrian_distance_m"] == pytest.approx(0.32)
    assert m["min_pedestrian_center_distance_m"] == pytest.approx(math.hypot(0.5 - 0.084, 0.9))
    # a: 2 - (x + 0.525) - 0.25 < 1.2 from x > 0.025 on (steps 2, 3, 4); b < 0.45 at step 3
    assert m["personal_space_time_s"] == pytest.approx(0.6)
    assert m["intimate_space_time_s"] == pytest.approx(0.2)
    assert m["min_wall_distance_m"] == pytest.approx(1.0 - 0.33)
    # P = (x + 0.2, 0); b's box (still: a vertex towards P, R = 0.354) at step 3 is nearest:
    # the square's edges are 0.25 from its centre; P at (0.284, 0) sees b at angle
    # atan2(0.9, 0.216): compare with a brute-force sample of the box boundary.
    from hawheel_core.pedestrian import box_phi0, virtual_box

    p = np.array([0.284, 0.0])
    box = virtual_box([0.5, 0.9], 0.5 / math.sqrt(2), 4, box_phi0(np.zeros(2), [0.5, 0.9], p,
                                                                    0.05))
    s = np.linspace(0, 1, 20001)[:, None]
    ring = np.vstack([a + s * (b - a) for a, b in zip(box, np.roll(box, -1, 0), strict=True)])
    brute = np.linalg.norm(ring - p, axis=1).min()
    assert m["min_p_box_distance_m"] == pytest.approx(brute, abs=1e-4)
    assert m["time_to_goal_s"] == pytest.approx(0.8)
    assert m["path_length_m"] == pytest.approx(0.126)
    assert m["max_speed_mps"] == pytest.approx(0.21)
    assert m["max_speed_p_mps"] == pytest.approx(math.hypot(0.21, 0.1))
    # accel 0.35, 0.35, 0.35, 0, -1.05; jerk 0, 0, -1.75, -5.25
    assert m["max_accel_mps2"] == pytest.approx(1.05)
    assert m["rms_accel"] == pytest.approx(math.sqrt((3 * 0.35**2 + 1.05**2) / 5))
    assert m["max_jerk"] == pytest.approx(5.25)
    assert m["rms_jerk"] == pytest.approx(math.sqrt((1.75**2 + 5.25**2) / 4))
    # P per axis: 0.35, 0.5 (slack 0.04: allowed 0.35 + 0.04/0.2 = 0.55), 0.5 (slack 0.01:
    # allowed 0.4 + 0.01 tolerance), 1.05
    assert m["max_accel_p_axis_mps2"] == pytest.approx(1.05)
    assert m["accel_violation_steps"] == 2 and m["accel_slack_steps"] == 2
    assert m["max_accel_cmd_axis_mps2"] == pytest.approx(1.05)
    assert m["speed_violation_steps"] == 2  # 0.2326 and 0.21 > v_max = 0.2
    assert (m["slack_steps"], m["violation_steps"], m["failed_steps"]) == (1, 1, 1)
    assert m["infeasible_steps"] == 2
    assert m["mpc_step_ms_median"] == pytest.approx(3.0)
    assert m["mpc_step_ms_p99"] == pytest.approx(4.0 + 0.96 * 96.0)
    json.dumps(m, allow_nan=False)


def test_accel_violation_judges_the_command_against_the_last_applied():
    """Saturation shrank the applied command at step 2: the MPC's command at step 3 is
    measured from what was applied (0.1), not from what it asked (0.3)."""
    u = np.array([[0.0, 0], [0.07, 0], [0.3, 0], [0.17, 0], [0.17, 0]])
    ua = np.array([[0.0, 0], [0.07, 0], [0.1, 0], [0.17, 0], [0.17, 0]])
    m = compute_metrics(_trace(u=u, u_applied=ua, acc_slack=np.zeros(5)), _world())
    # command accelerations 0.35, 1.15 (step 2: violation), 0.35, 0
    assert m["accel_violation_steps"] == 1
    assert m["max_accel_cmd_axis_mps2"] == pytest.approx(1.15)
    assert m["max_accel_p_axis_mps2"] == pytest.approx(0.35)


def test_collision_event_fails_success():
    c = Contact(t=0.3, kind=ContactKind.PEDESTRIAN, index=0, name="a", fault=Fault.STRUCK,
                chair_speed=0.0, other_speed=1.0)
    m = compute_metrics(_trace(contacts=(c,)), _world())
    assert m["collisions"] == 1 and not m["success"] and m["reached"]
    assert m["collision"] and m["collision_struck"] and not m["collision_at_fault"]
    assert m["contacts"] == [{"t": 0.3, "kind": "pedestrian", "with": "a", "label": "struck",
                              "chair_speed": 0.0, "other_speed": 1.0, "present_s": None}]


def test_unseen_contact_is_counted_apart_and_in_at_fault_any():
    c = [Contact(t=0.3, kind=ContactKind.PEDESTRIAN, index=0, name="a", fault=f,
                 chair_speed=0.5, other_speed=0.2, present_s=0.05)
         for f in (Fault.UNSEEN, Fault.AT_FAULT)]
    m = compute_metrics(_trace(contacts=(c[0],)), _world())
    assert m["collision"] and m["collision_unseen"] and m["collision_at_fault_any"]
    assert not m["collision_at_fault"] and not m["collision_struck"]
    assert (m["collisions_unseen"], m["collisions_at_fault_any"]) == (1, 1)
    assert m["contacts"][0]["label"] == "unseen" and m["contacts"][0]["present_s"] == 0.05
    m = compute_metrics(_trace(contacts=tuple(c)), _world())
    assert (m["collisions_at_fault"], m["collisions_unseen"], m["collisions_at_fault_any"]
            ) == (1, 1, 2)


def test_geometric_collision_without_events():
    ped = np.full((5, 1, 2), NAN)
    ped[2:4, 0] = [0.6, 0.0]  # overlaps the footprint front (x + 0.525 + 0.25 > 0.6)
    tr = _trace(ped_ids=("a",), ped_pos=ped, ped_vel=np.zeros((5, 1, 2)))
    m = compute_metrics(tr, _world())
    assert m["collisions"] == 1 and not m["success"]
    # step 3: front at 0.084 + 0.525 = 0.609 > 0.6, the centre is inside: -r
    assert m["min_pedestrian_distance_m"] == pytest.approx(-0.25)


def test_not_reached_and_no_pedestrians_give_none():
    tr = _trace(reached=False, ped_ids=(), ped_pos=np.zeros((5, 0, 2)),
                ped_vel=np.zeros((5, 0, 2)))
    m = compute_metrics(tr, _world(map=MapSpec(bounds=np.array([[-5.0, -5.0], [5.0, 5.0]]))))
    assert m["time_to_goal_s"] is None and not m["success"]
    assert m["min_pedestrian_distance_m"] is None and m["min_wall_distance_m"] is None
    assert m["intimate_space_time_s"] == 0.0
    json.dumps(m, allow_nan=False)


def test_speed_dips_count_falls_that_recover():
    from hawheel_core.metrics import speed_dips

    v = np.r_[np.linspace(0, 0.7, 8), np.full(20, 0.7), [0.6, 0.5, 0.5, 0.6, 0.7],
              np.full(10, 0.7), [0.6, 0.6, 0.62], np.full(10, 0.7), np.linspace(0.7, 0, 8)]
    # one dip of 0.2 that recovers; a fall of 0.1 is not one; the final stop is not cruising
    assert speed_dips(v, 0.2) == 1
    assert speed_dips(np.r_[v[:30], np.full(10, 0.4)], 0.2) == 0  # never recovers


def test_planar_acceleration_and_jerk_of_c():
    from hawheel_core.metrics import planar_kinematics

    # a quarter circle at constant speed 0.5 m/s and 0.5 rad/s: centripetal 0.25 m/s^2
    k = 40
    th = 0.5 * 0.2 * np.arange(k)
    pose = np.stack([np.sin(th), 1 - np.cos(th), th], axis=1)
    acc, jerk = planar_kinematics(pose, np.full(k, 0.5), 0.2, start_speed=0.5)
    a = np.hypot(*acc[1:].T)
    np.testing.assert_allclose(a, 0.5 * 2 * np.sin(0.05) / 0.2, rtol=1e-9)
    assert a.mean() == pytest.approx(0.25, rel=0.01)
    np.testing.assert_allclose(np.hypot(*jerk[1:].T), 0.125, rtol=0.01)
