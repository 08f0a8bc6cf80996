"""``mpc.lane``: leaving a walker's predicted lane at speed, seconds ahead (issue 15)."""

from __future__ import annotations

import math

import numpy as np

from hawheel_core import collision
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import lane as mlane
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from tests.mpc.earlier import EARLIER_GAP

VP = VehicleParams()


def test_rollout_turns_within_the_speed_bound_and_its_first_step_by_hand():
    p = MpcParams()
    K = 20
    hd = np.array([math.pi / 2, math.pi / 2, 0.0])
    sp = np.array([0.6865, 0.0, 0.6865])
    poses, cmd = mlane.rollout(np.zeros(3), 0.0, 0.0, hd, sp, p, VP, K)
    v, w = cmd[..., 0], cmd[..., 1]
    # never faster than max(W_SPOT, |v| / R_MIN_M): no turn on the spot
    assert np.all(np.abs(w) <= np.maximum(mlane.W_SPOT, np.abs(v) / mlane.R_MIN_M) + 1e-12)
    assert np.all(np.abs(np.diff(w, axis=1)) <= mlane.DW_MAX * p.tau + 1e-12)
    # first step by hand: v = a_max tau, w = the DW_MAX tau step (under W_SPOT)
    v1, w1 = p.a_max * p.tau, min(mlane.DW_MAX * p.tau, mlane.W_SPOT)
    assert math.isclose(v[0, 0], v1) and math.isclose(w[0, 0], w1)
    dth = w1 * p.tau
    chord = v1 * p.tau * math.sin(dth / 2) / (dth / 2)
    assert np.allclose(poses[0, 1], [chord * math.cos(dth / 2), chord * math.sin(dth / 2), dth])
    # at rest (target speed 0) the heading turns by at most W_SPOT a second
    assert abs(poses[1, -1, 2]) <= mlane.W_SPOT * K * p.tau + 1e-12
    assert np.allclose(poses[2, :, 1:], 0.0)  # straight on: no lateral motion
    assert math.isclose(poses[2, -1, 0], float(np.sum(v[2])) * p.tau)


def test_choose_takes_the_clear_manoeuvre_nearest_the_route_and_holds_within_the_margin():
    K = 6
    clear = np.full((3, K), 2.0)
    clear[0, 3:] = 0.0  # the route touches a lane at step 3
    walls = np.full((3, K), np.inf)
    p0, goal = np.zeros(2), np.array([2.0, 0.0])
    p_end = np.array([[2.0, 0.0], [1.5, 0.8], [1.5, -0.9]])
    i, k = mlane.choose(clear, walls, p_end, p0, goal, 2.0, None)
    assert (i, k) == (1, K)  # clear, and the end nearer the route's end than 2's
    i, _ = mlane.choose(clear, walls, p_end, p0, goal, 2.0, 2)
    assert i == 2  # held: cheaper by less than HOLD_COST
    walls[1, 2] = 0.0  # 1 touches a wall at step 2
    assert mlane.choose(clear, walls, p_end, p0, goal, 2.0, None) == (2, K)
    clear[1:, 4] = 0.0  # nothing clear: the latest first touch (2's, at step 4)
    assert mlane.choose(clear, walls, p_end, p0, goal, 2.0, None) == (2, 4)


def _side_walker(lane_leave: float, seconds: float = 7.0, turn_row: bool = True,
                 threat_gap_ramp: float = MpcParams().threat_gap_ramp) -> dict:
    """A chair at 0.6 m/s heading +x to a goal 12 m ahead, a walker ignoring it 3 s out
    from the left on a collision course (from (2, 3) at 1 m/s towards -y: both reach
    (2, 0) at about 3 s): the least clearance [m], the least speed [m/s] in the first 4 s,
    the heading turned below 0.2 m/s [deg], the chair's farthest |y| [m] before the
    walker crosses its line."""
    p = MpcParams(reference="line", lane_leave=lane_leave, turn_row=turn_row,
                  threat_gap_ramp=threat_gap_ramp, **EARLIER_GAP)
    ws = ctl.make_controller(p, VP, np.array([[12.0, 0.0, np.nan]]))
    pose, v = np.zeros(3), 0.6
    ws.u_last, ws.v_last = np.array([v, 0.0]), v
    ped, vel = np.array([[2.0, 3.0]]), np.array([[0.0, -1.0]])
    out = {"clear": math.inf, "v_min": math.inf, "spin_deg": 0.0, "y_max": 0.0}
    for k in range(int(round(seconds / p.tau))):
        pk = ped + k * p.tau * vel
        c = ctl.controller_step(ws, pose, v, ctl.Obstacles(ped_pos=pk, ped_vel=vel))
        v, w = saturate_command(c.v, c.w, VP)
        ctl.notify_applied(ws, v, w, pose)
        out["clear"] = min(out["clear"], float(collision.disc_clearance(
            pose, VP, pk, BODY_RADIUS_M).min()))
        if k * p.tau < 4.0:
            out["v_min"] = min(out["v_min"], abs(v))
        if abs(v) < 0.2:
            out["spin_deg"] += math.degrees(abs(w) * p.tau)
        if pk[0, 1] > 0.0:
            out["y_max"] = max(out["y_max"], abs(pose[1]))
        pose = integrate_unicycle(pose, v, w, p.tau)
    return out


def test_a_walker_from_the_side_3_s_out_is_left_at_speed_without_a_turn_on_the_spot():
    # the premise measured with the loop's saturation of the turn rate (``turn_row`` off;
    # with the row the crawl is 0.121 m/s and the spin 45 deg) and the walker's whole gap
    # at once (``threat_gap_ramp`` 0; with the ramp 0.125 m/s and 54 deg)
    off = _side_walker(0.0, turn_row=False, threat_gap_ramp=0.0)
    on = _side_walker(4.0)
    # without the decision the chair brakes to a crawl and turns on the spot
    assert off["spin_deg"] > 30.0 and off["v_min"] < 0.12
    # with it the chair curves out of the walker's lane at speed, clear of them
    assert on["spin_deg"] < 5.0 and on["v_min"] >= 0.18
    assert on["y_max"] >= 0.4  # out of the lane before the walker crosses the line
    assert on["clear"] >= 0.45  # the hard clearance, and beyond the intimate zone
