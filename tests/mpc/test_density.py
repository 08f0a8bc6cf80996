"""The density speed limit's band and look-ahead (``mpc.density``)."""

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import density as mdensity
from hawheel_core.mpc.controller import Obstacles, controller_step, make_controller, notify_applied
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command

DETERMINISTIC = MpcParams(time_limit=10.0)  # no wall-clock cap in effect


def test_soft_count_by_hand():
    d = np.array([0.5, 1.5, 2.0, 2.25, 2.5, 3.0])
    assert mdensity.soft_count(d, 2.0, 1.0) == pytest.approx(1 + 1 + 0.5 + 0.25)
    assert mdensity.soft_count(d, 2.0, 0.0) == 3.0  # the hard count d <= R


def test_limit_of_by_hand():
    p = MpcParams(v_max=0.7, density_speed=0.05, density_v_min=0.4)
    lim = mdensity.limit_of(p, np.array([0.0, 1.0, 2.5, 4.0, 20.0]))
    assert lim == pytest.approx([0.7, 0.7, 0.625, 0.55, 0.4])


def test_recede_weight_by_hand():
    """``mpc.density_recede`` 0.25 m/s, C at rest at the origin: a walker 1 m ahead walking
    at it counts 1, one walking away at 0.1 m/s 0.6, at 0.5 m/s 0; a walker beside C
    walking across (range rate 0) counts 1, but 0 once C drives away from them at 0.3 m/s."""
    pose = np.array([0.0, 0.0, 0.0])
    pp = np.array([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    pv = np.array([[-0.5, 0.0], [0.1, 0.0], [-0.5, 0.0], [0.7, 0.0]])
    w = mdensity.recede_weight(0.25, pose, np.zeros(2), pp, pv)
    assert w == pytest.approx([1.0, 0.6, 0.0, 1.0])
    w = mdensity.recede_weight(0.25, pose, np.array([0.0, -0.3]), pp[3:], pv[3:])
    assert w == pytest.approx([0.0])


def test_caps_do_not_count_people_walking_away():
    """Three walkers 1 m about C walking away at 0.5 m/s: the limit stays at v_max with
    ``density_recede``, and drops by two people's ``density_speed`` without it."""
    p = MpcParams(density_band=0.5, density_radius=2.0, density_speed=0.05, v_max=0.7)
    pose = np.array([0.0, 0.0, 0.0])
    u_sh = np.tile([0.5, 0.0], (p.horizon, 1))
    ang = np.array([1.0, 2.0, 3.0])
    ped = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    vel = 0.5 * ped + u_sh[0]
    assert mdensity.speed_caps(p, pose, u_sh, ped, vel) == pytest.approx(np.full(p.horizon, 0.6))
    on = replace(p, density_recede=0.2)
    assert mdensity.speed_caps(on, pose, u_sh, ped, vel) == pytest.approx(np.full(p.horizon, 0.7))


def test_caps_without_look_ahead_are_u0s_at_every_step_by_hand():
    """No look-ahead: every step's limit counts the walkers where they are now (1.2 m and
    2.25 m from C, band 1 m about 2 m: 1 + 0.25 people), whatever C's shifted plan."""
    p = MpcParams(density_band=1.0, density_lookahead=0.0, density_radius=2.0,
                  density_speed=0.2, v_max=0.7, density_v_min=0.1)
    pose = np.array([1.0, 2.0, 0.3])
    u_sh = np.tile([0.6, 0.1], (p.horizon, 1))
    ped = pose[:2] + np.array([[1.2, 0.0], [0.0, -2.25]])
    vel = np.array([[-1.0, 0.0], [0.0, 1.0]])
    caps = mdensity.speed_caps(p, pose, u_sh, ped, vel)
    assert caps.shape == (p.horizon,)
    assert caps == pytest.approx(np.full(p.horizon, 0.7 - 0.2 * 0.25))


def test_caps_look_ahead_at_the_predicted_crowd():
    """Two walkers 3 m ahead coming at 1 m/s, the chair at 0.5 m/s: u(i)'s limit counts
    them where they and C are at min(i tau, lookahead) (closing 1.5 m/s)."""
    p = MpcParams(density_band=1.0, density_lookahead=1.0, density_radius=2.0,
                  density_speed=0.05, v_max=0.7)
    pose = np.array([0.0, 0.0, 0.0])
    u_sh = np.tile([0.5, 0.0], (p.horizon, 1))
    ped = np.array([[3.0, 0.3], [3.0, -0.3]])
    vel = np.tile([-1.0, 0.0], (2, 1))
    caps = mdensity.speed_caps(p, pose, u_sh, ped, vel)
    gap = np.hypot(3.0 - 1.5 * p.tau * np.minimum(np.arange(p.horizon), 5), 0.3)
    want = 0.7 - 0.05 * np.maximum(2 * np.clip(2.5 - gap, 0, 1) - 1, 0)
    assert caps == pytest.approx(want)
    assert caps[0] == pytest.approx(0.7) and caps[-1] == pytest.approx(  # far now, near in 1 s
        0.7 - 0.05 * (2 * (2.5 - np.hypot(1.5, 0.3)) - 1))
    now = mdensity.speed_caps(replace(p, density_lookahead=0.0), pose, u_sh, ped, vel)
    assert now == pytest.approx(np.full(p.horizon, 0.7))


def _speeds_past_standing_people(p: MpcParams, steps: int = 60) -> np.ndarray:
    """C's commanded forward speeds driving along x past four people standing 1.7 m to
    either side of its path around x = 6 m (out of its way, within the density radius)."""
    vp = VehicleParams()
    ws = make_controller(p, vp, np.array([[30.0, 0.0, np.nan]]))
    ped = np.array([[5.5, 1.7], [6.0, -1.7], [6.5, 1.7], [7.0, -1.7]])
    pose, v0, out_v = np.array([0.0, 0.0, 0.0]), 0.0, []
    for _ in range(steps):
        obs = Obstacles(ped_pos=ped, ped_vel=np.zeros_like(ped))
        out = controller_step(ws, pose, v0, obs)
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
        v0 = v
        out_v.append(v)
    return np.array(out_v)


def test_band_spreads_the_limit_change_over_steps():
    """Without the band the limit drops by ``density_speed`` the step a person crosses
    the radius, and so does the command; with it the command's step changes at cruise
    stay a fraction of that."""
    hard = _speeds_past_standing_people(replace(DETERMINISTIC, passing_people=0,
                                                density_band=0.0))
    soft = _speeds_past_standing_people(replace(DETERMINISTIC, passing_people=0,
                                                density_band=1.0))
    cruise = slice(20, 60)  # past the start's ramp
    assert np.abs(np.diff(hard[cruise])).max() >= 0.04
    assert np.abs(np.diff(soft[cruise])).max() <= 0.025
    assert soft[cruise].min() < DETERMINISTIC.v_max - 0.05  # it still slows among them
