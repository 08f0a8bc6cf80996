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
    people, walls, closing = evade.clearance(pose, VP, pp, pv, P.tau, growth, pts)
    assert np.count_nonzero(people < evade.FAR_M) >= 6  # exact cases are checked
    for m in range(3):
        for k in range(4):
            t = k * P.tau
            d = collision.disc_clearance(pose[m, k], VP, pp + t * pv, BODY_RADIUS_M + growth * t)
            dw = collision.point_footprint_distance(pose[m, k], VP, pts).min()
            assert walls[m, k] == pytest.approx(dw, abs=1e-12)
            # the sampled points stand for the edges to within half their spacing
            true_w = collision.wall_clearance(pose[m, k], VP, segs)
            assert true_w - 1e-9 <= dw <= math.hypot(true_w, evade.WALL_STEP_M / 2) + 1e-9
            if d.min() >= evade.FAR_M:  # far: the circumdisc's lower bound
                assert evade.FAR_M - 1e-12 <= people[m, k] <= d.min() + 1e-12
                continue
            assert people[m, k] == pytest.approx(d.min(), abs=1e-12)
            # the chair's own part of the gap's change on that person over the step
            j = int(np.argmin(d))
            before = collision.disc_clearance(pose[m, max(k - 1, 0)], VP, pp[j] + t * pv[j],
                                              BODY_RADIUS_M + growth * t)
            assert closing[m, k] == pytest.approx((before - d[j]) / P.tau, abs=1e-9)


def test_rank_keeps_clear_longest_and_the_qp_plan_when_it_is_clear():
    K = 5
    clear = np.array([[1.0, 1.0, 0.0, -0.1, -0.2],   # QP plan: contact at step 2
                      [1.0, 1.0, 1.0, 0.0, -0.1],    # contact at step 3
                      [1.0, 1.0, 1.0, 1.0, 1.0],     # clear, far from the reference
                      [1.0, 0.3, 0.3, 0.3, 0.3]])    # clear, nearer the reference
    closing = np.zeros((4, K))
    p_end = np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 0.0], [1.0, 0.0]])
    ref = np.zeros(2)
    assert evade.rank(clear, closing, p_end, ref, 0.05, 0.0, 0, None) == (3, K)
    # the personal-space cost can outweigh progress
    assert evade.rank(clear, closing, p_end, ref, 0.05, 1e3, 0, None)[0] == 2
    # a clear QP plan stands, whatever the samples' cost; also one clear for `near` steps
    clear0 = clear.copy()
    clear0[0] = 1.0
    assert evade.rank(clear0, closing, p_end, ref, 0.05, 0.0, 0, None) == (0, K)
    assert evade.rank(clear, closing, p_end, ref, 0.05, 0.0, 0, None, near=1) == (0, 2)
    # none clear: the latest contact
    late = clear[:2].copy()
    assert evade.rank(late, closing[:2], p_end[:2], ref, 0.05, 0.0, 0, None) == (1, 3)
    # at the same time: not driving into the person, then the least overlap
    same = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [1.0, -0.5, -0.5, -0.5, -0.5]])
    cl = np.array([[0.0, 0.6, 0.6, 0.6, 0.6], [0.0, 0.0, 0.0, 0.0, 0.0]])
    assert evade.rank(same, cl, p_end[:2], ref, 0.05, 0.0, 0, None) == (1, 1)
    cl[1] = 0.3  # both at fault: the QP's plan stands
    assert evade.rank(same, cl, p_end[:2], ref, 0.05, 0.0, 0, None) == (0, 1)
    cl[:] = 0.0  # neither: the least overlap
    assert evade.rank(same[::-1], cl, p_end[:2], ref, 0.05, 0.0, None, None) == (1, 1)
    # a sample touching a wall is only taken when every sample does
    free = np.array([True, True, False, True])
    assert evade.rank(clear, closing, p_end, ref, 0.05, 0.0, 0, None, free)[0] == 3
    free[3] = False
    assert evade.rank(clear, closing, p_end, ref, 0.05, 0.0, 0, None, free) == (1, 3)
    assert evade.rank(clear, closing, p_end, ref, 0.05, 0.0, 0, None, free & False) == (3, K)


def test_guard_brakes_before_driving_into_a_person_and_only_then():
    pose, u = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.0])
    plan = np.tile(u, (P.horizon, 1))
    # a person standing 0.3 m beyond the front edge (x = 0.525 + 0.25 + 0.3): the plan
    # at 0.6 m/s closes that within 0.6 s, braking at guard_decel does not reach them
    person = np.array([[1.075, 0.0]])
    still = np.zeros((1, 2))
    u_brake = evade.guard(P, VP, pose, u, plan, person, still)
    assert u_brake is not None
    speed = np.hypot(u_brake[:, 0], u_brake[:, 1])
    assert speed[0] == pytest.approx(0.6 - P.guard_decel * P.tau, abs=1e-9)
    assert np.all(np.diff(speed) <= 1e-12) and speed[-1] == 0.0
    poses = evade.rollout(pose, u, u_brake[None], replace(P, a_max=P.guard_decel), VP).pose[0]
    gaps = [collision.disc_clearance(q, VP, person, BODY_RADIUS_M)[0] for q in poses]
    assert min(gaps) > 0.0
    # nobody ahead (beside the path, or far), or the guard off: the plan stands
    assert evade.guard(P, VP, pose, u, plan, np.array([[1.0, 1.5]]), still) is None
    assert evade.guard(P, VP, pose, u, plan, np.array([[4.0, 0.0]]), still) is None
    assert evade.guard(replace(P, guard_decel=0.0), VP, pose, u, plan, person, still) is None


def test_boxed_in_chair_does_not_drive_into_a_standing_person(monkeypatch):
    """ethucy seed 27 (univ_students001): boxed in, no QP candidate is feasible and the
    least-violating plan drove into a standing person at 0.21 m/s (at fault) before the
    evasion and the guard; with them (the defaults) the chair is never at fault there.
    The situation was recorded with the thesis's regulation to the goal (the benchmark's
    reference then); the benchmark's line reference is checked last."""
    from hawheel_core.bench import episode
    from hawheel_core.bench.episode import run_episode
    from hawheel_core.bench.scenes import make_scene

    scene = make_scene("ethucy", 27)
    bench_reference = episode.BENCH_REFERENCE
    monkeypatch.setattr(episode, "BENCH_REFERENCE", "waypoints")

    def at_fault(mode: str, decel: float, jerk: float = 0.0, sweep: bool = False) -> bool:
        # jerk_weight 0: the cost the situation was recorded with (with the jerk term the
        # chair does not get boxed in here); the sweep guard (``mpc.sweep``) off unless
        # ``sweep`` (it alone also stops the chair short of the person), and the fault
        # guard (``evade.fault_guard``) with it
        mpc = replace(scene.world.mpc, time_limit=10.0, evade=mode, guard_decel=decel,
                      jerk_weight=jerk, sweep_guard=sweep, fault_guard=sweep)
        ep = run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc")
        return any(str(c.fault) == "at_fault" for c in ep.trace.contacts)

    assert at_fault("off", 0.0)  # the situation
    assert not at_fault("violation", P.guard_decel)  # the evasion and the guard
    assert not at_fault("off", 0.0, sweep=True)  # the sweep guard alone
    assert not at_fault("violation", P.guard_decel, P.jerk_weight, True)  # the defaults
    monkeypatch.setattr(episode, "BENCH_REFERENCE", bench_reference)
    assert not at_fault("violation", P.guard_decel, P.jerk_weight, True)


def test_growth_ranks_the_samples_but_the_plan_stands_by_the_bodies_own_size():
    """``predict_growth``: a plan that passes a standing person 0.3 m off, clear of
    their body, stands although the grown body covers it; a plan into the person is
    replaced by a sample that keeps clear of the grown body as long as any does."""
    pose, u_last = np.array([0.0, 0.0, 0.0]), np.array([0.5, 0.0])
    ped, still = np.array([[2.4, 0.9]]), np.zeros((1, 2))
    plan = np.tile([0.5, 0.0], (P.horizon, 1))  # straight on: the footprint 0.3 m off them
    grown = replace(P, predict_growth=0.3)
    for p in (P, grown):
        ev = evade.evade(p, VP, pose, u_last, plan, np.array([6.0, 0.0]), ped, still,
                         np.zeros((0, 2, 2)), None)
        assert ev.choice == 0
    into = np.array([[1.5, 0.0]])  # the plan drives into this one within 2 s
    ev0 = evade.evade(P, VP, pose, u_last, plan, np.array([6.0, 0.0]), into, still,
                      np.zeros((0, 2, 2)), None)
    ev1 = evade.evade(grown, VP, pose, u_last, plan, np.array([6.0, 0.0]), into, still,
                      np.zeros((0, 2, 2)), None)
    assert ev0.choice != 0 and ev1.choice != 0
    # the grown choice keeps clear of the grown body at least as long as the plain one's
    tg = evade.targets(P.v_max, P.evade_directions, P.speed_polygon_sides)
    target = np.concatenate([plan[None], np.repeat(tg[:, None, :], P.horizon, axis=1)])
    ro = evade.rollout(pose, u_last, target, P, VP)
    people, _, _ = evade.clearance(ro.pose, VP, into, still, P.tau, 0.3, np.zeros((0, 2)))
    k_c = [int(np.argmax(np.r_[people[i, 1:] < P.evade_margin, True])) for i in range(len(ro.u))]
    assert k_c[ev1.choice] >= k_c[ev0.choice]


def test_a_contact_no_sample_avoids_soon_is_met_at_rest(monkeypatch):
    """A walker closing on the chair's side at 1.2 m/s while it turns at 0.3 m/s, boxed in
    by two more: every evasion sample touches within one step and the chosen one does not
    move away, so the executed plan brakes to rest along P's velocity within ``dv_max`` a
    step (``evade.must_stop``: a turning chair may swing into the walker, at fault,
    where the prediction said struck). Without the rule the evasion's sample runs on. A
    chair moving away from the contact keeps moving."""
    from hawheel_core.mpc.controller import (
        Obstacles,
        controller_step,
        make_controller,
        notify_applied,
    )

    ev = evade.Evasion(np.zeros((P.horizon, 2)), 0, evade.STOP_STEPS, 0.0)
    assert evade.must_stop(ev)
    assert not evade.must_stop(replace(ev, closing=evade.FLEE_MPS - 0.1))
    assert not evade.must_stop(replace(ev, steps_to_contact=evade.STOP_STEPS + 1))
    obs = Obstacles(ped_pos=np.array([[0.0, -0.75], [0.0, 0.8], [1.1, 0.0]]),
                    ped_vel=np.array([[0.0, 1.2], [0.0, -0.6], [-0.8, 0.0]]))

    def plan() -> tuple[np.ndarray, np.ndarray, object]:
        ws = make_controller(replace(P, time_limit=10.0), VP, np.array([[10.0, 0.0, np.nan]]))
        pose = np.zeros(3)
        notify_applied(ws, 0.3, 0.8, pose)
        u_last = ws.u_last.copy()
        controller_step(ws, pose, 0.3, obs)
        return ws.u_prev, u_last, ws.passing.evade

    U, u_last, ev = plan()
    assert ev is not None and evade.must_stop(ev)
    sp = np.hypot(U[:, 0], U[:, 1])
    want = np.maximum(math.hypot(*u_last) - P.dv_max * np.arange(1, P.horizon + 1), 0.0)
    assert np.allclose(sp, want, atol=1e-9)  # to rest at a_max ...
    assert np.allclose(U[0] / sp[0], u_last / math.hypot(*u_last))  # ... along P's velocity
    monkeypatch.setattr(evade, "STOP_STEPS", -1)
    U, _, _ = plan()
    assert not np.allclose(np.hypot(U[:, 0], U[:, 1]), want, atol=1e-3)
