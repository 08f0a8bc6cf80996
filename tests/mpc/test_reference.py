"""Trajectory reference of the MPC (issue 14 step 2): re-timing, re-synchronisation,
the lead over the previous prediction, and the closed loop on a straight plan."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.metrics import ACC_TOL, compute_metrics, speed_dips
from hawheel_core.mpc import reference as mref
from hawheel_core.params import MpcParams, SimParams
from hawheel_core.trace import Plan
from hawheel_core.world import MapSpec, PedestrianSpec, RobotSpec, World


def _straight_samples(length: float = 8.0, v: float = 0.7, a: float = 0.35,
                      dt: float = 0.05) -> np.ndarray:
    """C along +x from 0 with a trapezoidal speed profile (accelerate, cruise, brake)."""
    t_acc = v / a
    d_acc = 0.5 * a * t_acc**2
    t_end = 2 * t_acc + (length - 2 * d_acc) / v
    t = np.arange(0.0, t_end + dt / 2, dt)
    speed = np.minimum.reduce([a * t, np.full_like(t, v), a * (t_end - t)]).clip(0.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    return np.stack([t, x, np.zeros_like(t), np.zeros_like(t), speed], axis=1)


def test_retiming_keeps_p_within_its_cap():
    s = _straight_samples()
    s[:, 4] *= 1.0  # a plan at v_max
    tr = mref.trajectory_of(s, 0.2, 0.5)
    v = np.hypot(*np.diff(tr.p, axis=0).T) / np.diff(tr.t)
    assert v.max() <= mref.V_SHARE * 0.5 + 1e-9
    assert tr.duration > s[-1, 0]  # slowed where the plan was faster


def test_synchronise_does_not_run_away_from_a_held_chair():
    tr = mref.trajectory_of(_straight_samples(), 0.2, 0.7)
    t = 0.0
    for _ in range(50):  # the chair's P held at x = 1.2 m for 10 s
        t = mref.synchronise(tr, np.array([1.2, 0.0]), t, 0.2)
    x_at = np.interp(t, tr.t, tr.p[:, 0])
    assert x_at == pytest.approx(1.2, abs=1e-6)
    # off the path (avoiding someone), progress is the projection: no corner cutting
    t2 = mref.synchronise(tr, np.array([1.5, 0.6]), t, 0.2)
    assert np.interp(t2, tr.t, tr.p[:, 0]) == pytest.approx(1.5, abs=1e-6)


def test_horizon_leads_a_stalled_prediction_by_lead_steps_only():
    tr = mref.trajectory_of(_straight_samples(), 0.2, 0.7)
    t0 = 5.0
    x0 = np.interp(t0, tr.t, tr.p[:, 0])
    free, _ = mref.horizon(tr, t0, 20, 0.2)
    stalled = np.tile([x0, 0.0], (21, 1))
    held, vel = mref.horizon(tr, t0, 20, 0.2, stalled)
    assert free[-1, 0] - x0 > 2.0  # the plan runs on 4 s at cruise speed
    steps = np.minimum(np.arange(21), mref.LEAD_STEPS)
    lead = np.interp(t0 + steps * 0.2, tr.t, tr.p[:, 0])
    np.testing.assert_allclose(held[:, 0], lead, atol=1e-9)
    np.testing.assert_allclose(vel[mref.LEAD_STEPS:], 0.0, atol=1e-9)
    # the candidate in front of a walker (mpc.decide): its own, longer lead
    front, _ = mref.horizon(tr, t0, 20, 0.2, stalled, mref.FRONT_LEAD_STEPS)
    steps = np.minimum(np.arange(21), mref.FRONT_LEAD_STEPS)
    np.testing.assert_allclose(front[:, 0], np.interp(t0 + steps * 0.2, tr.t, tr.p[:, 0]),
                               atol=1e-9)


def _open_world(**kw) -> World:
    base = dict(name="straight", seed=0,
                map=MapSpec(bounds=np.array([[-2.0, -4.0], [12.0, 4.0]])),
                robot=RobotSpec(pose=np.array([0.0, 0.0, 0.0])),
                goals=(np.array([8.0, 0.0]),), sim=SimParams(duration=25.0, lidar=False))
    base.update(kw)
    return World(**base)


def _plan(samples: np.ndarray) -> Plan:
    return Plan(found=True, path=samples[::20, 1:5], samples=samples,
                waypoints=np.array([[x, 0.0, np.nan] for x in range(1, 9)], float),
                cost=8.0, crowd_cost=0.0, duration_s=float(samples[-1, 0]))


def test_straight_open_plan_is_tracked_at_the_plan_speed():
    s = _straight_samples()
    w = _open_world()
    tr = sim.simulate(w, np.random.default_rng(0), plan=_plan(s))
    assert tr.reached and not tr.contacts
    cruise = (tr.t > 3.0) & (tr.t < s[-1, 0] - 3.0)
    plan_speed = np.interp(tr.t[cruise], s[:, 0], s[:, 4])
    assert np.max(np.abs(tr.speed[cruise] - plan_speed)) <= 0.05
    m = compute_metrics(tr, w)
    assert m["speed_dips"] == 0 and m["jerk_c_rms_mps3"] < 0.6
    # the plotted quantity is the one a_max bounds: within its lines iff no violation
    allowed = w.mpc.a_max + np.nan_to_num(tr.acc_slack) / w.mpc.tau + ACC_TOL
    assert m["accel_violation_steps"] == 0
    assert np.all(np.abs(tr.accel_p_cmd) <= allowed)
    assert np.max(np.abs(tr.accel_p_cmd)) > 0.9 * w.mpc.a_max  # it does accelerate
    # the thesis's waypoint regulation on the same plan stops and goes at the waypoints
    wp = replace(w, mpc=replace(w.mpc, reference="waypoints", jerk_weight=0.0))  # the thesis
    tr_wp = sim.simulate(wp, np.random.default_rng(0), plan=_plan(s))
    assert tr_wp.reached
    assert speed_dips(tr_wp.speed, 0.2) > speed_dips(tr.speed, 0.2)


def test_a_person_standing_on_the_plan_holds_the_chair_up_without_contact():
    s = _straight_samples()
    ped = PedestrianSpec(id="p", position=np.array([4.0, 0.0]), velocity=np.zeros(2))
    w = _open_world(pedestrians=(ped,), sim=SimParams(duration=12.0, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(0), plan=_plan(s))
    assert not tr.contacts
    assert compute_metrics(tr, w)["min_pedestrian_distance_m"] > 0.0


def test_goals_only_scenarios_keep_the_waypoint_regulation():
    w = _open_world(mpc=MpcParams(reference="trajectory"))
    tr = sim.simulate(w, np.random.default_rng(0))  # no plan: goals only
    assert tr.reached and not tr.contacts


@pytest.mark.slow
def test_default_building_has_no_speed_dip_at_waypoints():
    """scenarios/default.yaml planned and tracked: at most one dip while cruising (the
    avoidance of a person), where the waypoint regulation stopped at ~20 waypoints."""
    from pathlib import Path

    from hawheel_core import api
    from hawheel_core.scenario import load_world

    world = load_world(Path(__file__).resolve().parents[2] / "scenarios" / "default.yaml")
    world = replace(world, sim=replace(world.sim, lidar=False))
    plan = api.plan(world, rng=np.random.default_rng(world.seed))
    assert plan.found
    tr = sim.simulate(world, np.random.default_rng(world.seed), plan=plan)
    m = compute_metrics(tr, world)
    assert tr.reached and not tr.contacts
    assert m["speed_dips"] <= 1
    wp = replace(world, mpc=replace(world.mpc, reference="waypoints"))
    tr_wp = sim.simulate(wp, np.random.default_rng(world.seed), plan=plan)
    assert speed_dips(tr_wp.speed, world.mpc.tau) >= 10


@pytest.mark.parametrize(("dist", "speed0"), [(8.0, 0.0), (8.0, 0.5), (1.0, 0.5)])
def test_pursuit_ramps_within_its_acceleration_and_stops_at_the_goal(dist: float, speed0: float):
    v, a, tau, n = 0.67, 0.28, 0.2, 20
    xi0, goal = np.array([1.0, 2.0]), np.array([1.0, 2.0]) + dist * np.array([0.6, 0.8])
    ref, vel = mref.pursuit(xi0, speed0, goal, n, tau, v, a)
    np.testing.assert_allclose(ref[0], xi0)
    np.testing.assert_allclose(np.diff(ref, axis=0), vel * tau, atol=1e-12)  # consistent
    speed = np.hypot(*vel.T)
    along = (ref - xi0) @ np.array([0.6, 0.8])
    assert np.all(np.diff(along) >= -1e-12) and along[-1] <= dist + 1e-9  # never past it
    assert speed.max() <= v + 1e-12
    # within a (10 % more at the last step, which lands on the goal exactly)
    assert np.all(np.abs(np.diff(np.r_[speed0, speed])) <= 1.1 * a * tau)
    if dist > 5.0:
        assert speed[-1] == pytest.approx(v)  # cruising by the horizon's end
    else:
        assert speed[-1] == pytest.approx(0.0, abs=a * tau)  # braked to rest at the goal
        assert along[-1] == pytest.approx(dist, abs=0.02)


@pytest.mark.parametrize("a_brake", [0.35, 0.28])
def test_pursuit_brakes_at_a_brake_and_arrives_when_the_hand_profile_does(a_brake: float):
    """Cruising at 0.7 m/s 1.5 m before the goal, ramp rate 0.28 m/s^2: the reference
    holds the cruise speed until the stopping distance ``v^2 / (2 a_brake)``, slows by
    at most ``a_brake tau`` a step (up to the last, which lands exactly) and reaches the goal at
    the trapezoid's time ``(d - v^2 / 2 a_brake) / v + v / a_brake``: 3.14 s braking at
    a_max = 0.35, 3.39 s at the ramp's 0.28, within a step."""
    v, tau, n, d = 0.7, 0.2, 30, 1.5
    ref, vel = mref.pursuit(np.zeros(2), v, np.array([d, 0.0]), n, tau, v, 0.28, a_brake)
    speed = np.hypot(*vel.T)
    last = np.flatnonzero(speed > 0.0)[-1]
    assert np.all(np.diff(np.r_[v, speed[:last]]) >= -a_brake * tau - 1e-9)
    cruise = np.flatnonzero(speed < v - 1e-9)[0]  # the first braking step
    assert ref[cruise, 0] == pytest.approx(d - v * v / (2 * a_brake), abs=v * tau)
    arrival = tau * np.flatnonzero(ref[:, 0] >= d - 1e-9)[0]
    assert arrival == pytest.approx((d - v * v / (2 * a_brake)) / v + v / a_brake, abs=tau)
    assert np.allclose(ref[ref[:, 0] >= d - 1e-9, 0], d)  # and stays there


def test_line_reference_brakes_for_the_goal_at_a_brake():
    """``line_reference`` hands its ``a_brake`` to ``pursuit``: from cruise 1.5 m before
    the goal its first horizon equals ``pursuit``'s with that deceleration, and braking
    at a_max reaches the goal a step sooner than at the ramp's 0.8 a_max (never behind)."""
    p = MpcParams()
    a, goal = mref.LINE_ACCEL_SHARE * p.a_max, np.array([1.5, 0.0])
    out = {}
    for ab in (p.a_max, mref.LINE_BRAKE_SHARE * p.a_max):
        st = mref.LineState(speed=0.68)
        ref, _ = mref.line_reference(st, np.zeros(2), goal, p.horizon, p.tau, 0.68, a, 0, ab)
        want, _ = mref.pursuit(np.zeros(2), 0.68, goal, p.horizon, p.tau, 0.68, a, ab)
        np.testing.assert_allclose(ref, want)
        out[ab] = ref
    fast, slow = out[p.a_max], out[mref.LINE_BRAKE_SHARE * p.a_max]
    assert np.all(fast[:, 0] >= slow[:, 0] - 1e-12)
    at_goal = [np.flatnonzero(r[:, 0] >= 1.5 - 1e-9)[0] for r in (fast, slow)]
    assert at_goal[0] < at_goal[1] and (fast[:, 0] - slow[:, 0]).max() > 0.03


def test_line_reference_without_a_plan_rides_smoothly():
    """mpc.reference: line (the benchmark's chair, no plan): it does not start on its
    acceleration slack as the thesis's regulation to a goal 8 m away does, and the RMS
    jerk of C is less than half the regulation's."""
    w = _open_world()
    line = replace(w, mpc=replace(w.mpc, reference="line"))
    tr = sim.simulate(line, np.random.default_rng(0))
    reg = sim.simulate(replace(w, mpc=replace(w.mpc, jerk_weight=0.0)), np.random.default_rng(0))
    assert tr.reached and reg.reached and not tr.contacts
    assert np.nanmax(reg.acc_slack[:5]) > 0.03  # the regulation's start (dv_sl_max 0.07)
    assert np.nanmax(tr.acc_slack) < 0.01
    m_line, m_reg = compute_metrics(tr, line), compute_metrics(reg, w)
    assert m_line["jerk_c_rms_mps3"] < 0.5 * m_reg["jerk_c_rms_mps3"]
    assert m_line["accel_violation_steps"] == 0


def test_line_reference_leads_a_stalled_p_towards_the_goal():
    """A P held still far from the goal: the plain line for ``STALL_S``, then every
    step's reference runs ahead at the cruise speed until all sit on the goal (the
    thesis's regulation); once P makes progress the lead shrinks at that speed to the
    plain line again. A P that keeps progressing never gets a lead."""
    tau, n, v, a = 0.2, 20, 0.68, 0.28
    goal = np.array([8.0, 0.0])
    st = mref.LineState()
    xi0 = np.zeros(2)
    plain, _ = mref.pursuit(xi0, 0.0, goal, n, tau, v, a)
    for _ in range(int(round(mref.STALL_S / tau))):  # the first call takes P's distance
        ref, _ = mref.line_reference(st, xi0, goal, n, tau, v, a)
        assert st.lead == 0.0
    leads = []
    for _ in range(80):
        ref, _ = mref.line_reference(st, xi0, goal, n, tau, v, a)
        leads.append(st.lead)
        assert np.all(ref[1:, 0] >= plain[1:, 0] - 1e-12) and np.all(ref[:, 0] <= 8.0)
        assert np.allclose(ref[:, 1], 0.0) and np.array_equal(ref[0], xi0)
    assert np.allclose(np.diff(leads[:10]), v * tau)
    assert np.allclose(ref[1:], goal)  # the whole distance: regulation to the goal
    # progress again: the lead shrinks by v tau per step (towards the plain line)
    x, lead = 0.0, st.lead
    for _ in range(15):
        x += 0.35
        mref.line_reference(st, np.array([x, 0.0]), goal, n, tau, v, a)
        assert st.lead == pytest.approx(max(lead - v * tau, 0.0))
        lead = st.lead
    # a P that keeps progressing never gets a lead
    st = mref.LineState()
    x = 0.0
    while x < 8.0 - mref.STALL_GOAL_M:
        mref.line_reference(st, np.array([x, 0.0]), goal, n, tau, v, a)
        assert st.lead == 0.0
        x += 0.2 * tau


def test_line_reference_gets_past_people_standing_across_the_way(monkeypatch):
    """Two people stand across the chair's way (a 1.6 m gap between their centres, 3 m
    ahead; ``mpc.reference: line``, no plan). At the thesis's price of the soft gap
    (``personal_gap_weight`` = ``s_p``), each passed on their own and in the line of
    sight's frame (``passing_group_gap`` 0, ``passing_frame: sight``), the bare line
    (re-anchored at P, pulling at most a horizon ahead) stalls in front of them until
    the time limit; with the stall's lead the chair squeezes through
    to its goal without contact, and so it does at the default price, lead or not (it
    gives the gap back). With the defaults (the two a group, passed at one end) it
    arrives at either price, lead or not."""
    peds = tuple(PedestrianSpec(id=f"p{i}", position=np.array([3.0, y]), velocity=np.zeros(2))
                 for i, y in enumerate((-0.8, 0.8)))
    w = _open_world(pedestrians=peds, mpc=MpcParams(reference="line"),
                    sim=SimParams(duration=30.0, lidar=False))
    thesis = replace(w, mpc=replace(w.mpc, personal_gap_weight=w.mpc.s_p))
    old = [replace(x, mpc=replace(x.mpc, passing_group_gap=0.0, passing_frame="sight"))
           for x in (w, thesis)]

    def arrives(world) -> bool:
        tr = sim.simulate(world, np.random.default_rng(0))
        assert not tr.contacts
        return tr.reached

    assert all(arrives(x) for x in (w, thesis, *old))
    monkeypatch.setattr(mref, "STALL_S", 1e9)  # no lead: the deadlock
    assert not arrives(old[1])
    assert all(arrives(x) for x in (w, thesis, old[0]))

