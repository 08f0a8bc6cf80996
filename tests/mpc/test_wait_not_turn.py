"""``mpc.wait_not_turn``: a slow chair whose chosen passing candidate would turn it on
the spot in front of a walker waits instead (``mpc.decide``, issue 15)."""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import decide
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command

VP = VehicleParams()


def test_turn_on_the_spot_is_the_plans_heading_change_of_a_slow_chair():
    p = MpcParams()
    n = int(round(decide.TURN_S / p.tau))
    ahead = np.tile([0.3, 0.0], (p.horizon, 1))  # P along the heading: no turn
    assert decide.turn_on_spot(ahead, 0.0, 0.0, p.eps, p.tau, VP.w_max, n) == 0.0
    side = np.tile([0.0, 0.3], (p.horizon, 1))  # P sideways: a turn on the spot
    # by hand: w = cos(th) 0.3 / eps, clipped to w_max, th += tau w, 5 steps
    th = 0.0
    for _ in range(n):
        th += p.tau * min(math.cos(th) * 0.3 / p.eps, VP.w_max)
    got = decide.turn_on_spot(side, 0.0, 0.0, p.eps, p.tau, VP.w_max, n)
    assert abs(got - math.degrees(th)) < 1e-9 and got > 30.0
    # a chair at speed is not turning on the spot
    assert decide.turn_on_spot(side, 0.0, decide.TURN_MPS, p.eps, p.tau, VP.w_max, n) == 0.0


def _first_second(wait_not_turn: float) -> tuple[float, list[bool]]:
    """A chair at rest heading +x, its goal 5 m to its left, a walker crossing 2 m ahead
    (at (1, 2), 1 m/s towards -x): its heading [deg] after 1 s and the waits."""
    p = MpcParams(time_limit=10.0, wait_not_turn=wait_not_turn)
    ws = ctl.make_controller(p, VP, np.array([[0.0, 5.0, np.nan]]))
    pose = np.zeros(3)
    ped, vel = np.array([[1.0, 2.0]]), np.array([[-1.0, 0.0]])
    waits = []
    for k in range(int(round(1.0 / p.tau))):
        out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped + k * p.tau * vel,
                                                               ped_vel=vel))
        waits.append(ws.decision is not None and ws.decision.wait)
        v, w = saturate_command(out.v, out.w, VP)
        ctl.notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
    return math.degrees(pose[2]), waits


def test_a_slow_chair_waits_for_a_crossing_walker_instead_of_turning_on_the_spot():
    turned, waits = _first_second(0.0)
    assert turned > 45.0 and not any(waits)  # off: it spins towards its goal
    turned, waits = _first_second(30.0)
    assert abs(turned) < 10.0 and all(waits[:4])
