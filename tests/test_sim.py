"""Closed-loop simulator: determinism, step order, saturation, collisions.

These tests run the loop with a small stand-in controller (a saturated
proportional law on P, no obstacle handling) so they exercise the simulator
alone; the thesis scenarios with the real MPC are in ``test_thesis_local.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.params import MpcParams, SimParams, VehicleParams
from hawheel_core.trace import ContactKind, EventKind, Fault, Plan
from hawheel_core.vehicle import fl_matrix, fl_matrix_inv, integrate_unicycle, point_p
from hawheel_core.world import (
    FixedObstacle,
    MapSpec,
    PedestrianSpec,
    ReplayTrack,
    RobotSpec,
    World,
)


@dataclass(frozen=True)
class Obstacles:
    ped_pos: np.ndarray
    ped_vel: np.ndarray
    fixed_pos: np.ndarray
    fixed_radius: np.ndarray
    fixed_sides: np.ndarray
    walls: tuple


@dataclass
class Ws:
    mp: MpcParams
    vp: VehicleParams
    waypoints: np.ndarray
    gain: float = 1.0
    index: int = 0
    calls: list = field(default_factory=list)


_DONE = sim.status_names().index("done")


def _make(mp, vp, waypoints, gain=1.0):
    return Ws(mp, vp, np.asarray(waypoints, float), gain)


def _step(ws, pose, speed, obstacles):
    ws.calls.append(("step", pose.copy(), speed, obstacles))
    p = point_p(pose, ws.mp.eps)
    goal = ws.waypoints[ws.index, :2]
    last = ws.index == len(ws.waypoints) - 1
    dist = np.hypot(*(p - goal))  # the stand-in regulates P, not C
    if not last and dist < ws.mp.switch_radius:
        ws.index += 1
        goal = ws.waypoints[ws.index, :2]
        last = ws.index == len(ws.waypoints) - 1
    done = last and dist < 0.05
    u = np.zeros(2) if done else ws.gain * (goal - p)
    n = np.hypot(*u)
    if n > ws.mp.v_max:
        u *= ws.mp.v_max / n
    v, w = fl_matrix_inv(pose[2], ws.mp.eps) @ u
    n1 = ws.mp.horizon + 1
    return SimpleNamespace(v=v, w=w, u=u, predicted=np.tile(p, (n1, 1)),
                           status=_DONE if done else 0, solve_ms=0.01,
                           waypoint_index=ws.index, done=done, s_acc=np.zeros(2))


def _notify(ws, v, w, pose):
    ws.calls.append(("notify", v, w, pose.copy()))


STANDIN = SimpleNamespace(Obstacles=Obstacles, make_controller=_make, controller_step=_step,
                          notify_applied=_notify, STATUS_NAMES=sim.status_names())


def _world(**kw) -> World:
    base = dict(
        name="t", seed=0,
        map=MapSpec(bounds=np.array([[0.0, 0.0], [10.0, 10.0]])),
        robot=RobotSpec(pose=np.array([1.0, 1.0, 0.0])),
        goals=(np.array([6.0, 1.0]),),
        sim=SimParams(duration=20.0, lidar=False),
    )
    base.update(kw)
    return World(**base)


def test_goal_reached_and_trace_frozen():
    tr = sim.simulate(_world(), np.random.default_rng(0), controller=STANDIN)
    assert tr.reached
    assert np.hypot(*(point_p(tr.pose[-1], 0.2) - [6.0, 1.0])) < 0.05
    assert tr.events[-1][1] == "goal reached"
    for name in ("t", "pose", "speed", "omega", "u", "predicted", "status"):
        arr = getattr(tr, name)
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        tr.reached = False  # type: ignore[misc]


def test_integration_matches_exact_unicycle():
    """Each logged pose is the exact unicycle image of the previous one under the logged
    command (sub-steps of an exact integrator compose exactly)."""
    w = _world(robot=RobotSpec(pose=np.array([1.0, 1.0, 1.2])), goals=(np.array([6.0, 4.0]),))
    tr = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    for k in range(len(tr.t) - 1):
        nxt = integrate_unicycle(tr.pose[k], tr.speed[k], tr.omega[k], w.mpc.tau)
        np.testing.assert_allclose(tr.pose[k + 1, :2], nxt[:2], atol=1e-9)
        assert abs(math.remainder(tr.pose[k + 1, 2] - nxt[2], 2 * math.pi)) < 1e-9


def test_step_order_sense_plan_notify():
    """Per step: controller_step sees the pose logged for that step and then the applied
    (saturated) command is notified at that same pose, before integrating."""
    calls = []

    def step(ws, pose, speed, obstacles):
        out = _step(ws, pose, speed, obstacles)
        calls.append(("step", pose.copy(), speed))
        return out

    def notify(ws, v, w, pose):
        calls.append(("notify", v, w, pose.copy()))

    backend = SimpleNamespace(**{**vars(STANDIN), "controller_step": step,
                                 "notify_applied": notify})
    tr = sim.simulate(_world(), np.random.default_rng(0), controller=backend)
    assert len(calls) == 2 * len(tr.t)
    for k in range(len(tr.t)):
        s, n = calls[2 * k], calls[2 * k + 1]
        assert s[0] == "step" and n[0] == "notify"
        np.testing.assert_array_equal(s[1], tr.pose[k])
        np.testing.assert_array_equal(n[3], tr.pose[k])
        assert n[1] == tr.speed[k] and n[2] == tr.omega[k]
        prev_speed = tr.speed[k - 1] if k else 0.0
        assert s[2] == prev_speed


def test_saturation_respected():
    """A greedy controller asks for far too much: the applied command stays within w_max
    and the wheel-speed limit, and keeps the requested curvature."""
    vp = VehicleParams(w_max=0.5, wheel_speed_max=2.0)
    requests = []

    def make(mp, v, waypoints):
        return _make(mp, v, waypoints, gain=50.0)

    def step(ws, pose, speed, obstacles):
        p = point_p(pose, ws.mp.eps)
        u = 5.0 * (ws.waypoints[0, :2] - p)
        v, w = fl_matrix_inv(pose[2], ws.mp.eps) @ u
        requests.append((v, w))
        return SimpleNamespace(v=v, w=w, u=u, predicted=np.zeros((21, 2)), status=0,
                               solve_ms=0.0, waypoint_index=0, done=False)

    backend = SimpleNamespace(**{**vars(STANDIN), "make_controller": make,
                                 "controller_step": step})
    w = _world(robot=RobotSpec(pose=np.array([1.0, 1.0, 2.5]), vehicle=vp),
               sim=SimParams(duration=4.0, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(0), controller=backend)
    assert np.all(np.abs(tr.omega) <= vp.w_max + 1e-12)
    wr = (tr.speed + tr.omega * vp.track / 2) / vp.wheel_radius
    wl = (tr.speed - tr.omega * vp.track / 2) / vp.wheel_radius
    assert np.max(np.maximum(np.abs(wr), np.abs(wl))) <= vp.wheel_speed_max + 1e-9
    saturated = 0
    for (v, om), va, wa in zip(requests, tr.speed, tr.omega, strict=True):
        # the applied command is k (v, w) with k in (0, 1]: same arc, only slower
        k = va / v if abs(v) > 1e-9 else wa / om
        assert 0.0 < k <= 1.0 + 1e-12
        assert wa == pytest.approx(k * om, rel=1e-9, abs=1e-12)
        if k < 1.0 - 1e-9:
            saturated += 1
            assert (abs(wa) >= vp.w_max - 1e-9
                    or max(abs(va + wa * vp.track / 2), abs(va - wa * vp.track / 2))
                    / vp.wheel_radius >= vp.wheel_speed_max - 1e-9)
    assert saturated > 0
    # u_applied is T(theta) [v, w] of what was applied
    for k in range(len(tr.t)):
        np.testing.assert_allclose(tr.u_applied[k],
                                   fl_matrix(tr.pose[k, 2], 0.2) @ [tr.speed[k], tr.omega[k]])


def _noisy_world(noise: float) -> World:
    peds = (PedestrianSpec(id="a", position=np.array([8.0, 2.0]), velocity=np.array([-0.3, 0.0])),
            PedestrianSpec(id="b", position=np.array([3.0, 5.0]), velocity=np.array([0.0, -0.2])))
    return _world(pedestrians=peds, sim=SimParams(duration=6.0, lidar=True,
                                                  detector_noise=noise),
                  map=MapSpec(bounds=np.array([[0.0, 0.0], [10.0, 10.0]]),
                              walls=(np.array([[0, 0], [10, 0], [10, 0.2], [0, 0.2]], float),)))


def _trace_arrays(tr):
    return {k: v for k, v in vars(tr).items() if isinstance(v, np.ndarray)}


def test_same_seed_identical_trace():
    """dm_control style: two runs from the same seed agree bitwise, array by array."""
    w = _noisy_world(0.05)
    a = sim.simulate(w, np.random.default_rng(7), controller=_recording_backend([]))
    b = sim.simulate(w, np.random.default_rng(7), controller=_recording_backend([]))
    aa, bb = _trace_arrays(a), _trace_arrays(b)
    assert aa.keys() == bb.keys()
    for k in aa:
        assert aa[k].dtype == bb[k].dtype and aa[k].shape == bb[k].shape, k
        assert aa[k].tobytes() == bb[k].tobytes(), k
    assert a.events == b.events
    assert a.lidar_hits.shape[1:] == (2, 819, 2) and a.lidar_hits.dtype == np.float32


def _recording_backend(seen):
    def step(ws, pose, speed, obstacles):
        seen.append(obstacles)
        return _step(ws, pose, speed, obstacles)

    return SimpleNamespace(**{**vars(STANDIN), "controller_step": step})


def test_different_seeds_differ_with_noise_and_detector_uses_finite_differences():
    w = _noisy_world(0.05)
    seen_a, seen_b = [], []
    sim.simulate(w, np.random.default_rng(1), controller=_recording_backend(seen_a))
    sim.simulate(w, np.random.default_rng(2), controller=_recording_backend(seen_b))
    pa = np.array([o.ped_pos for o in seen_a[:5]])
    pb = np.array([o.ped_pos for o in seen_b[:5]])
    assert not np.array_equal(pa, pb)
    # finite difference of the detections, not the true velocity
    tau = w.mpc.tau
    for k in range(1, 5):
        fd = (seen_a[k].ped_pos - seen_a[k - 1].ped_pos) / tau
        np.testing.assert_allclose(seen_a[k].ped_vel, fd, atol=1e-12)
        assert not np.allclose(seen_a[k].ped_vel, [[-0.3, 0.0], [0.0, -0.2]])


def test_noise_free_detector_sees_true_state():
    w = _noisy_world(0.0)
    seen = []
    tr = sim.simulate(w, np.random.default_rng(1), controller=_recording_backend(seen))
    for k in range(len(seen)):
        np.testing.assert_allclose(seen[k].ped_pos, tr.ped_pos[k], atol=1e-12)
        np.testing.assert_allclose(seen[k].ped_vel, [[-0.3, 0.0], [0.0, -0.2]], atol=1e-9)
    assert len(seen[0].walls) == 1


def test_collision_with_pedestrian_detected():
    """A standing pedestrian on the straight path: the stand-in drives through it. The
    footprint (front 0.525 m ahead of C) meets the 0.25 m disc at (4, 1) when C reaches
    x = 4 - 0.25 - 0.525 = 3.225 m."""
    peds = (PedestrianSpec(id="p", position=np.array([4.0, 1.0]), velocity=np.zeros(2)),)
    w = _world(pedestrians=peds)
    tr = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    hits = [c for c in tr.contacts if (c.kind, c.name) == (ContactKind.PEDESTRIAN, "p")]
    assert len(hits) == 1 and len(tr.contacts) == 1
    assert hits[0].fault is Fault.AT_FAULT  # driving into a standing person
    assert [e.contact for e in tr.events if e.kind is EventKind.CONTACT] == hits
    t_hit = hits[0].t
    k = int(np.searchsorted(tr.t, t_hit)) - 1
    assert tr.pose[k, 0] < 3.225
    x_after = integrate_unicycle(tr.pose[k], tr.speed[k], tr.omega[k], t_hit - tr.t[k])[0]
    assert x_after >= 3.225 - 1e-9
    # one sub-step earlier it was clear
    h = w.mpc.tau / w.sim.substeps
    x_before = integrate_unicycle(tr.pose[k], tr.speed[k], tr.omega[k], t_hit - tr.t[k] - h)[0]
    assert x_before < 3.225


def test_collision_with_wall_and_stop_on_collision():
    wall = np.array([[5.0, 0.0], [5.2, 0.0], [5.2, 3.0], [5.0, 3.0]])
    w = _world(map=MapSpec(bounds=np.array([[0.0, 0.0], [10.0, 10.0]]), walls=(wall,)),
               sim=SimParams(duration=20.0, lidar=False, stop_on_collision=True))
    tr = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    assert [(c.kind, c.index) for c in tr.contacts] == [(ContactKind.WALL, 0)]
    assert tr.events[-1].kind is EventKind.STOPPED
    assert not tr.reached
    assert tr.pose[-1, 0] + 0.525 < 5.0 + 0.2  # stopped at the contact, not through


def test_fixed_obstacle_collision_uses_inscribed_disc():
    obs = (FixedObstacle(position=np.array([4.0, 1.9]), radius=0.5, n_sides=4),)
    # inscribed radius 0.354: the footprint edge at y = 1.33 is 0.57 m away -> no contact
    w = _world(map=MapSpec(bounds=np.array([[0.0, 0.0], [10.0, 10.0]]), obstacles=obs))
    tr = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    assert not tr.contacts
    obs2 = (FixedObstacle(position=np.array([4.0, 1.6]), radius=0.5, n_sides=4),)
    tr2 = sim.simulate(replace(w, map=replace(w.map, obstacles=obs2)),
                       np.random.default_rng(0), controller=STANDIN)
    assert [(c.kind, c.name) for c in tr2.contacts] == [(ContactKind.OBSTACLE, "obstacle 0")]


def test_replay_pedestrian_interpolated_and_nan_outside():
    track = ReplayTrack(t=np.array([1.0, 2.0, 3.0]), xy=np.array([[5.0, 5.0], [6.0, 5.0],
                                                                   [6.0, 7.0]]))
    peds = (PedestrianSpec(id="r", position=np.zeros(2), velocity=np.zeros(2),
                           behaviour="replay", track=track),)
    tr = sim.simulate(_world(pedestrians=peds, sim=SimParams(duration=4.0, lidar=False)),
                      np.random.default_rng(0), controller=STANDIN)
    for k, t in enumerate(tr.t):
        if t < 1.0 - 1e-9 or t > 3.0 + 1e-9:
            assert np.all(np.isnan(tr.ped_pos[k, 0]))
        elif t <= 2.0:
            np.testing.assert_allclose(tr.ped_pos[k, 0], [5.0 + (t - 1.0), 5.0], atol=1e-9)
        else:
            np.testing.assert_allclose(tr.ped_pos[k, 0], [6.0, 5.0 + 2 * (t - 2.0)], atol=1e-9)


def test_plan_waypoints_override_goals():
    plan = Plan(found=True, path=np.zeros((0, 4)), samples=np.zeros((0, 5)),
                waypoints=np.array([[3.0, 3.0, np.nan], [5.0, 3.0, np.nan]]), cost=1.0,
                crowd_cost=0.0, duration_s=1.0)
    tr = sim.simulate(_world(), np.random.default_rng(0), plan=plan, controller=STANDIN)
    assert tr.reached and tr.plan is plan
    np.testing.assert_array_equal(tr.waypoints, plan.waypoints)
    assert np.hypot(*(point_p(tr.pose[-1], 0.2) - [5.0, 3.0])) < 0.05
    assert any(e[1] == "waypoint 0 reached" for e in tr.events)


def test_duration_cap_and_progress():
    got = []
    w = _world(goals=(np.array([60.0, 1.0]),), sim=SimParams(duration=3.0, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(0), progress=got.append, controller=STANDIN)
    assert len(tr.t) == 15 and not tr.reached
    assert got[-1] == 1.0 and all(a <= b for a, b in zip(got, got[1:], strict=False))


def test_no_goals_is_a_clear_error():
    with pytest.raises(ValueError, match="no goals"):
        sim.simulate(_world(goals=()), np.random.default_rng(0), controller=STANDIN)


# --- with the real MPC ------------------------------------------------------


def _real_world(noise: float, **sim_kw) -> World:
    peds = (PedestrianSpec(id="p1", position=np.array([5.5, 5.5]),
                           velocity=np.array([-0.5, -0.5])),)
    return World(name="real", seed=0, map=MapSpec(bounds=np.array([[0.0, 0.0], [8.0, 8.0]])),
                 robot=RobotSpec(pose=np.array([2.0, 2.0, 0.785])), pedestrians=peds,
                 goals=(np.array([6.0, 6.0]),),
                 sim=SimParams(duration=4.0, detector_noise=noise, **sim_kw))


def test_real_mpc_same_seed_identical_and_seeds_differ():
    """Every array of the trace bitwise equal for the same seed (the step time ``solve_ms``
    is a measurement, not state); different seeds differ when the detector is noisy."""
    w = _real_world(0.05, lidar=True)
    a = sim.simulate(w, np.random.default_rng(11))
    b = sim.simulate(w, np.random.default_rng(11))
    c = sim.simulate(w, np.random.default_rng(12))
    aa, bb, cc = _trace_arrays(a), _trace_arrays(b), _trace_arrays(c)
    for k in aa:
        if k == "solve_ms":
            continue
        assert aa[k].shape == bb[k].shape and aa[k].tobytes() == bb[k].tobytes(), k
    assert a.events == b.events
    assert not np.array_equal(aa["pose"], cc["pose"][: len(aa["pose"])])


def test_real_mpc_perception_mode_runs():
    """``sim.perception``: the MPC sees lidar tracks and wall segments; the loop runs and
    avoids the pedestrian at least as a point (P outside its body disc)."""
    w = _real_world(0.0, perception=True)
    tr = sim.simulate(w, np.random.default_rng(0))
    assert len(tr.t) == 20 and tr.lidar_hits.shape[0] == 20
    p = tr.pose[:, :2] + 0.2 * np.stack([np.cos(tr.pose[:, 2]), np.sin(tr.pose[:, 2])], 1)
    assert np.min(np.linalg.norm(p - tr.ped_pos[:, 0], axis=1)) > 0.25


@pytest.mark.slow
def test_social_force_pedestrians_move_and_react():
    """``behaviour: social_force`` goes through engineer H's SocialForceCrowd (first call
    compiles numba: slow)."""
    pytest.importorskip("pysocialforce")
    peds = (PedestrianSpec(id="s", position=np.array([6.0, 1.0]), velocity=np.array([-0.8, 0]),
                           behaviour="social_force", goal=np.array([0.5, 1.0])),)
    w = _world(pedestrians=peds, sim=SimParams(duration=3.0, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    assert not any("unavailable" in e[1] for e in tr.events)
    assert tr.ped_pos[-1, 0, 0] < 6.0 - 0.5  # walked towards its goal
    a = sim.simulate(w, np.random.default_rng(0), controller=STANDIN)
    assert a.ped_pos.tobytes() == tr.ped_pos.tobytes()


def test_infeasible_statuses_are_events_and_counted():
    """A controller that reports violation / failed on some steps: the loop goes on, each
    such step is an event, and the metrics count them."""
    from hawheel_core.metrics import compute_metrics

    names = sim.status_names()
    bad = {3: names.index("violation"), 4: names.index("failed"), 7: names.index("failed")}
    count = {"k": 0}

    def step(ws, pose, speed, obstacles):
        out = _step(ws, pose, speed, obstacles)
        k = count["k"]
        count["k"] += 1
        if k in bad:
            out.status = bad[k]
        return out

    backend = SimpleNamespace(**{**vars(STANDIN), "controller_step": step})
    w = _world()
    tr = sim.simulate(w, np.random.default_rng(0), controller=backend)
    assert tr.reached
    ev = [(round(t, 6), e) for t, e in tr.events if e.startswith("infeasible")]
    assert ev == [(0.6, "infeasible step: violation"), (0.8, "infeasible step: failed"),
                  (1.4, "infeasible step: failed")]
    m = compute_metrics(tr, w)
    assert (m["violation_steps"], m["failed_steps"], m["infeasible_steps"]) == (1, 2, 3)


def test_api_closed_loop_uses_the_world_seed():
    from hawheel_core import api

    w = replace(_real_world(0.05, lidar=False), seed=5)
    a = api.run_closed_loop(w)
    b = sim.simulate(w, np.random.default_rng(5))
    assert a.pose.tobytes() == b.pose.tobytes() and a.seed == 5
    m = api.run_metrics(a, w)
    assert m["seed"] == 5 and m["steps"] == len(a.t)
