"""``mpc.evade_kernel``: the compiled rollouts and clearances are the numpy references'
(``evade.rollout``, ``evade.clearance_of``) bit for bit, and the evasion and the guard
choose the same with either (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.mpc import evade
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams

P, VP = MpcParams(), VehicleParams()


def _targets(rng: np.random.Generator, n: int) -> np.ndarray:
    tg = evade.targets(P.v_max, P.evade_directions, P.speed_polygon_sides)
    return np.concatenate([rng.uniform(-1.2, 1.2, (n, P.horizon, 2)),
                           np.repeat(tg[:, None], P.horizon, axis=1)])


@pytest.mark.parametrize("seed", range(4))
def test_compiled_rollout_is_the_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose0 = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-4, 4)])
    u_last = rng.uniform(-0.8, 0.8, 2)
    target = _targets(rng, 5)
    dv = None if seed % 2 else 0.37
    ref = evade.rollout(pose0, u_last, target, P, VP, dv)
    fast = evade.rollout(pose0, u_last, target, P, VP, dv, python=False)
    for a, b in ((ref.u, fast.u), (ref.pose, fast.pose), (ref.speed, fast.speed)):
        assert a.shape == b.shape
        assert np.array_equal(a, b)
    # the limits bind somewhere, so the saturation branches are exercised
    turn = np.abs(np.diff(ref.pose[..., 2], axis=1)).max()
    assert turn == pytest.approx(VP.w_max * P.tau) or np.hypot(
        ref.u[..., 0], ref.u[..., 1]).max() == pytest.approx(P.v_max)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_clearance_is_the_reference_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    ro = evade.rollout(np.array([0.0, 0.0, rng.uniform(-3, 3)]), rng.uniform(-0.5, 0.5, 2),
                       _targets(rng, 3), P, VP)
    K = P.horizon + 1
    # people close (rectangle distances) and far (circumdisc bound), walking curved
    # paths (any prediction, not only constant velocity), with a growing body
    n = 7 + seed
    start = rng.uniform(-3, 3, (n, 2))
    turn = rng.uniform(-1, 1, (n, 1))
    t = P.tau * np.arange(K)
    centres = np.stack([start[:, :1] + np.cos(turn * t), start[:, 1:] + np.sin(turn * t)],
                       axis=2)
    body = BODY_RADIUS_M + 0.1 * seed * t
    walls = rng.uniform(-2, 2, (seed * 5, 2))
    ref = evade.clearance_of(ro.pose, VP, centres, body, P.tau, walls)
    fast = evade.clearance_of(ro.pose, VP, centres, body, P.tau, walls, python=False)
    for a, b in zip(ref, fast, strict=True):
        assert np.array_equal(a, b)
    assert (ref[0] < evade.FAR_M).any()
    # one person far off: the circumdisc bound stands
    far = centres[:1] + 6.0
    ref = evade.clearance_of(ro.pose, VP, far, body, P.tau, walls)
    fast = evade.clearance_of(ro.pose, VP, far, body, P.tau, walls, python=False)
    for a, b in zip(ref, fast, strict=True):
        assert np.array_equal(a, b)
    assert (ref[0] > evade.FAR_M).all()
    # nobody, no walls
    empty = evade.clearance_of(ro.pose, VP, np.zeros((0, K, 2)), body, P.tau, np.zeros((0, 2)),
                               python=False)
    assert np.isinf(empty[0]).all() and np.isinf(empty[1]).all() and not empty[2].any()


@pytest.mark.parametrize("seed", range(3))
def test_compiled_clearance_in_a_dense_crowd_is_the_reference_bit_for_bit(seed: int) -> None:
    """50 people around the rollouts (the kernel skips the bodies its bound rules out),
    some overlapping the footprint, some at the same place (ties: the first)."""
    rng = np.random.default_rng(20 + seed)
    ro = evade.rollout(np.array([0.0, 0.0, rng.uniform(-3, 3)]), rng.uniform(-0.5, 0.5, 2),
                       _targets(rng, 3), P, VP)
    K = P.horizon + 1
    start = rng.uniform(-3, 3, (50, 2))
    start[10:15] = start[:5]  # same place, later index
    start[15:18] = 0.0  # on the chair
    vel = rng.uniform(-1, 1, (50, 2))
    centres = start[:, None, :] + P.tau * np.arange(K)[None, :, None] * vel[:, None, :]
    body = BODY_RADIUS_M + 0.05 * seed * P.tau * np.arange(K)
    ref = evade.clearance_of(ro.pose, VP, centres, body, P.tau, np.zeros((0, 2)))
    fast = evade.clearance_of(ro.pose, VP, centres, body, P.tau, np.zeros((0, 2)),
                              python=False)
    for a, b in zip(ref, fast, strict=True):
        assert np.array_equal(a.view(np.int64), b.view(np.int64))
    assert (ref[0] < 0.0).any() and (ref[0] < evade.FAR_M).any()


def test_constant_velocity_centres_are_the_references_prediction() -> None:
    rng = np.random.default_rng(5)
    pp, pv = rng.uniform(-2, 2, (6, 2)), rng.uniform(-1, 1, (6, 2))
    c = evade.predicted_centres(pp, pv, P.tau, P.horizon + 1)
    assert c.shape == (6, P.horizon + 1, 2)
    assert np.allclose(c[:, 7], pp + 7 * P.tau * pv, atol=1e-15)


def test_evasion_and_guard_choose_the_same_compiled_or_not() -> None:
    rng = np.random.default_rng(2)
    segs = np.array([[[-3.0, 1.2], [3.0, 1.2]]])
    chosen = set()
    for _ in range(25):
        pose = np.array([0.0, 0.0, rng.uniform(-1, 1)])
        u_last = rng.uniform(-0.6, 0.6, 2)
        u_plan = np.repeat(rng.uniform(-0.8, 0.8, (1, 2)), P.horizon, axis=0)
        pp, pv = rng.uniform(-2, 2, (8, 2)), rng.uniform(-1, 1, (8, 2))
        a = evade.evade(P, VP, pose, u_last, u_plan, np.array([3.0, 0.0]), pp, pv, segs, None,
                        python=True)
        b = evade.evade(P, VP, pose, u_last, u_plan, np.array([3.0, 0.0]), pp, pv, segs, None)
        assert (a.choice, a.steps_to_contact) == (b.choice, b.steps_to_contact)
        assert np.array_equal(a.u, b.u)
        chosen.add(a.choice)
        ga = evade.guard(P, VP, pose, u_last, u_plan, pp, pv, python=True)
        gb = evade.guard(P, VP, pose, u_last, u_plan, pp, pv)
        assert (ga is None) == (gb is None)
        assert ga is None or np.array_equal(ga, gb)
    assert len(chosen) > 2  # the cases differ: the QP's plan and several samples


def test_far_wall_points_left_out_change_no_choice(monkeypatch) -> None:
    """A long corridor: the wall points beyond ``RANKED_M`` of every rollout are left out,
    and the evasion chooses exactly as with all of them."""
    rng = np.random.default_rng(7)
    segs = np.array([[[-20.0, 1.1], [20.0, 1.1]], [[-20.0, -1.1], [20.0, -1.1]],
                     [[3.0, -1.1], [3.0, -0.4]]])
    for _ in range(12):
        pose = np.array([rng.uniform(-1, 1), rng.uniform(-0.4, 0.4), rng.uniform(-3, 3)])
        u_last = rng.uniform(-0.5, 0.5, 2)
        u_plan = np.repeat(rng.uniform(-0.8, 0.8, (1, 2)), P.horizon, axis=0)
        pp, pv = rng.uniform(-2, 2, (4, 2)), rng.uniform(-1, 1, (4, 2))
        got = evade.evade(P, VP, pose, u_last, u_plan, np.array([5.0, 0.0]), pp, pv, segs, 3)
        with monkeypatch.context() as m:
            m.setattr(evade, "RANKED_M", np.inf)
            want = evade.evade(P, VP, pose, u_last, u_plan, np.array([5.0, 0.0]), pp, pv, segs,
                               3)
        assert (got.choice, got.steps_to_contact) == (want.choice, want.steps_to_contact)
        assert np.array_equal(got.u, want.u)
    pts = evade.wall_points(segs, np.zeros(2), 4.0)
    reach = VP.circumradius + P.v_max * P.horizon * P.tau + evade.WALL_STEP_M
    assert (np.hypot(*pts.T) > reach + evade.RANKED_M).sum() > 100  # most are left out


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_first_contacts_equal_numpy_to_the_bit(seed: int) -> None:
    """The fault guard's contacts (``evade_kernel.first_contacts``) against the numpy
    reference: people near and far, straight and turning commands (w = 0: sinc's guard),
    a centre inside the footprint, several people touching at once (first by sample,
    then by person)."""
    rng = np.random.default_rng(70 + seed)
    pose = np.array([*rng.uniform(-2, 2, 2), rng.uniform(-4, 4)])
    n = 1 + 3 * seed
    ang, dist = rng.uniform(-np.pi, np.pi, n), rng.uniform(1.2, 2.5, n)
    pp = pose[:2] + dist[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pv = rng.uniform(-1.2, 1.2, (n, 2))
    if seed % 2:
        pp[0] = pose[:2] + 0.05 * rng.standard_normal(2)  # inside the footprint
    else:  # standing straight ahead (the 0.6 m/s straight command reaches them)
        gap = VP.length / 2.0 + BODY_RADIUS_M + evade.FAULT_GROW_M + 0.15
        pp[0] = pose[:2] + gap * np.array([np.cos(pose[2]), np.sin(pose[2])])
        pv[0] = 0.0
    v = np.concatenate([rng.uniform(-0.3, 0.9, 30), [0.0, 0.6, 0.6]])
    w = np.concatenate([rng.uniform(-1.5, 1.5, 30), [0.0, 0.0, -0.7]])
    r = BODY_RADIUS_M + evade.FAULT_GROW_M
    ref = evade._first_contacts(pose, v, w, VP, P.tau, pp, pv, r)
    fast = evade._first_contacts(pose, v, w, VP, P.tau, pp, pv, r, python=False)
    for a, b in zip(ref, fast, strict=True):
        assert a.shape == b.shape
        assert np.array_equal(a, b)
    hit = np.isfinite(ref[0])
    assert hit.any()
    assert seed % 2 or not hit.all()  # a centre inside touches whatever the command
    assert ref[1].dtype == fast[1].dtype


def test_the_fault_guard_is_the_same_compiled_or_not() -> None:
    """``evade.fault_guard`` in one kernel (``evade_kernel.fault_command``) returns the
    numpy reference's command to the bit, on commands driving into walkers from every
    side (undetected people and NaN / infinite velocities among them): kept, scaled
    down, turned away."""
    rng = np.random.default_rng(5)
    kept = less = away = 0
    for i in range(300):
        pose = np.array([0.0, 0.0, rng.uniform(-3, 3)])
        n = 1 + i % 6
        pp = rng.uniform(-1.2, 1.2, (n, 2))
        pv = rng.uniform(-1.0, 1.0, (n, 2))
        if i % 7 == 0:
            pp[0] = np.nan
        if i % 5 == 0:
            pv[-1] = [np.nan, np.inf][i % 2]
        v, w = rng.uniform(-0.2, 0.7), rng.uniform(-1.0, 1.0)
        v_floor = rng.uniform(0.0, 0.4)
        with np.errstate(over="ignore"):  # an infinite velocity's hypot
            ref = evade.fault_guard(P, VP, pose, v, w, v_floor, pp, pv, python=True)
        fast = evade.fault_guard(P, VP, pose, v, w, v_floor, pp, pv)
        assert ref == fast
        if ref is None:
            kept += 1
        elif any(ref[1] == w * f for f in evade.FAULT_W_SCALES):
            less += 1
        else:
            away += 1
    assert kept >= 20 and less >= 20 and away >= 5


def test_the_compiled_guard_brakes_as_numpy_to_the_bit() -> None:
    """``evade.guard`` with its check in one kernel (``evade_kernel.guard_brake``) returns
    the numpy reference's inputs to the bit: plans driving at walkers close ahead, some
    braking, some standing (the brake closes no less, or no contact)."""
    rng = np.random.default_rng(11)
    braked = stood = 0
    for _ in range(120):
        th = rng.uniform(-np.pi, np.pi)
        e = np.array([np.cos(th), np.sin(th)])
        pose = np.array([*rng.uniform(-1, 1, 2), th])
        speed = rng.uniform(0.2, 0.7)
        u_last = speed * e
        u_plan = np.repeat((speed + rng.uniform(-0.1, 0.2)) * e[None], P.horizon, axis=0)
        ahead = pose[:2] + rng.uniform(0.75, 1.2) * e + rng.uniform(-0.3, 0.3, 2)
        pp = np.vstack([ahead, pose[:2] + rng.uniform(-3, 3, (3, 2))])
        pv = np.vstack([rng.uniform(-0.8, 0.8, (1, 2)), rng.uniform(-1, 1, (3, 2))])
        ref = evade.guard(P, VP, pose, u_last, u_plan, pp, pv, python=True)
        fast = evade.guard(P, VP, pose, u_last, u_plan, pp, pv)
        assert (ref is None) == (fast is None)
        if ref is not None:
            assert np.array_equal(ref, fast)
            braked += 1
        else:
            stood += 1
    assert braked >= 10 and stood >= 10
