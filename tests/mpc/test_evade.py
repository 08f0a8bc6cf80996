"""``mpc.evade``: the rollouts are the loop's own motion, the clearance is the collision
module's, the ranking keeps clear longest, and in a replayed ETH/UCY scene where the
boxed-in chair drove into a standing person it no longer does (issue 15)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.mpc import evade
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, integrate_unicycle, saturate_command

P, VP = MpcParams(), VehicleParams()


def _loop_rollout(pose0, u_last, target):
    """The same motion stepped with the loop's functions, one sample at a time."""
    pose, u = np.array(pose0, float), np.array(u_last, float)
    poses, us = [pose.copy()], []
    for tk in target:
        u = u + np.clip(tk - u, -P.dv_max, P.dv_max)
        u *= min(1.0, P.v_max / max(math.hypot(*u), 1e-12))
        v, w = fl_matrix_inv(pose[2], P.eps) @ u
        v = max(v, -P.reverse_speed)
        v, w = saturate_command(v, w, VP)
        u = fl_matrix(pose[2], P.eps) @ np.array([v, w])
        us.append(u.copy())
        pose = integrate_unicycle(pose, v, w, P.tau)
        poses.append(pose.copy())
    return np.array(poses), np.array(us)


def test_rollouts_are_the_loops_motion_within_the_limits():
    rng = np.random.default_rng(3)
    pose0, u_last = np.array([1.0, -2.0, 0.7]), np.array([0.3, 0.2])
    tg = evade.targets(P.v_max, 8, P.speed_polygon_sides)
    target = np.concatenate([np.repeat(tg[:, None], P.horizon, axis=1),
                             rng.uniform(-0.8, 0.8, (3, P.horizon, 2))])
    ro = evade.rollout(pose0, u_last, target, P, VP)
    for m in range(len(target)):
        poses, us = _loop_rollout(pose0, u_last, target[m])
        assert np.allclose(ro.u[m], us, atol=1e-12)
        assert np.allclose(ro.pose[m, :, :2], poses[:, :2], atol=1e-9)
        dth = np.angle(np.exp(1j * (ro.pose[m, :, 2] - poses[:, 2])))
        assert np.abs(dth).max() < 1e-9
    # within the chair's limits: |u| <= v_max, |w| <= w_max
    assert np.hypot(ro.u[..., 0], ro.u[..., 1]).max() <= P.v_max + 1e-12
    assert np.abs(np.diff(ro.pose[..., 2], axis=1)).max() <= VP.w_max * P.tau + 1e-12


def test_clearance_is_the_collision_modules():
    rng = np.random.default_rng(1)
    pose = np.concatenate([rng.uniform(-1, 1, (3, 4, 2)), rng.uniform(-3, 3, (3, 4, 1))], axis=2)
    pp, pv = rng.uniform(-2, 2, (5, 2)), rng.uniform(-1, 1, (5, 2))
    segs = np.array([[[-3.0, 1.5], [3.0, 1.5]], [[2.0, -3.0], [2.0, 3.0]]])
    pts = evade.wall_points(segs, np.zeros(2), 10.0)
    growth = 0.1
    people, walls = evade.clearance(pose, VP, pp, pv, P.tau, growth, pts)
    for m in range(3):
        for k in range(4):
            t = k * P.tau
            d = collision.disc_clearance(pose[m, k], VP, pp + t * pv, BODY_RADIUS_M + growth * t)
            dw = collision.point_footprint_distance(pose[m, k], VP, pts).min()
            assert people[m, k] == pytest.approx(d.min(), abs=1e-12)
            assert walls[m, k] == pytest.approx(dw, abs=1e-12)
            # the sampled points stand for the edges to within half their spacing
            true_w = collision.wall_clearance(pose[m, k], VP, segs)
            assert true_w - 1e-9 <= dw <= math.hypot(true_w, evade.WALL_STEP_M / 2) + 1e-9


def test_rank_keeps_clear_longest_and_the_qp_plan_when_it_is_clear():
    K = 5
    clear = np.array([[1.0, 1.0, 0.0, -0.1, -0.2],   # QP plan: contact at step 2
                      [1.0, 1.0, 1.0, 0.0, -0.1],    # contact at step 3
                      [1.0, 1.0, 1.0, 1.0, 1.0],     # clear, far from the reference
                      [1.0, 0.3, 0.3, 0.3, 0.3]])    # clear, nearer the reference
    speed = np.full((4, K - 1), 0.5)
    p_end = np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 0.0], [1.0, 0.0]])
    ref = np.zeros(2)
    assert evade.rank(clear, speed, p_end, ref, 0.05, 0.0, 0, None) == (3, K)
    # the personal-space cost can outweigh progress
    assert evade.rank(clear, speed, p_end, ref, 0.05, 1e3, 0, None)[0] == 2
    # a clear QP plan stands, whatever the samples' cost
    clear0 = clear.copy()
    clear0[0] = 1.0
    assert evade.rank(clear0, speed, p_end, ref, 0.05, 0.0, 0, None) == (0, K)
    # none clear: the latest contact; at the same time the slower chair at contact
    late = clear[:2].copy()
    assert evade.rank(late, speed[:2], p_end[:2], ref, 0.05, 0.0, 0, None) == (1, 3)
    same = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [1.0, -0.5, -0.5, -0.5, -0.5]])
    sp = np.array([[0.6] * 4, [0.1] * 4])
    assert evade.rank(same, sp, p_end[:2], ref, 0.05, 0.0, 0, None) == (1, 1)
    sp[1] = 0.59  # hardly slower: the QP's plan stands
    assert evade.rank(same, sp, p_end[:2], ref, 0.05, 0.0, 0, None) == (0, 1)
    sp[0], sp[1] = 0.1, 0.1  # same speed: the least overlap
    assert evade.rank(same[::-1], sp, p_end[:2], ref, 0.05, 0.0, 1, None) == (1, 1)
    # a sample touching a wall is only taken when every sample does
    free = np.array([True, True, False, True])
    assert evade.rank(clear, speed, p_end, ref, 0.05, 0.0, 0, None, free)[0] == 3
    free[3] = False
    assert evade.rank(clear, speed, p_end, ref, 0.05, 0.0, 0, None, free) == (1, 3)
    assert evade.rank(clear, speed, p_end, ref, 0.05, 0.0, 0, None, free & False) == (3, K)


def test_boxed_in_chair_does_not_drive_into_a_standing_person():
    """ethucy seed 27 (univ_students001): boxed in, no QP candidate is feasible and the
    least-violating plan drove into a standing person at 0.21 m/s (at fault) before the
    evasion; with it the chair is never at fault there."""
    from hawheel_core.bench.episode import run_episode
    from hawheel_core.bench.scenes import make_scene

    scene = make_scene("ethucy", 27)

    def run(mode: str):
        mpc = replace(scene.world.mpc, time_limit=10.0, evade=mode)
        return run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc")

    off = run("off")
    assert any(str(c.fault) == "at_fault" for c in off.trace.contacts)  # the situation
    on = run("violation")
    assert not any(str(c.fault) == "at_fault" for c in on.trace.contacts)
