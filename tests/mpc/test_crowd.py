"""Issue 15 behaviours of the MPC among people, in the closed loop (``sim.simulate``):
a walker overtaking from behind, the thesis's head-on corridor 6.1.5b, the passing side
held against a person straight ahead (``mpc.passing``)."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import metrics, sim
from hawheel_core.mpc.controller import Obstacles, controller_step, make_controller, notify_applied
from hawheel_core.params import INTIMATE_M, MpcParams, SimParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command
from hawheel_core.world import MapSpec, PedestrianSpec, RobotSpec, World

THESIS = Path(__file__).resolve().parents[2] / "scenarios" / "thesis"
#: No QP wall-time cap (a solve cut short under load would change the decisions).
DETERMINISTIC = MpcParams(time_limit=10.0)


def _open_world(peds: tuple[PedestrianSpec, ...], start: tuple, goal: tuple,
                mpc: MpcParams, duration: float = 25.0) -> World:
    return World(name="issue 15", seed=0,
                 map=MapSpec(bounds=np.array([[-10.0, -10.0], [20.0, 10.0]]), walls=()),
                 robot=RobotSpec(pose=np.array(start, float), speed=0.0),
                 pedestrians=peds, goals=(np.array(goal, float),), mpc=mpc,
                 sim=SimParams(duration=duration, lidar=False))


def _overtaking(mpc: MpcParams):
    # The chair drives along x at up to 0.7 m/s; a walker 3 m behind it on the same line
    # walks at 1 m/s (constant velocity: it ignores the chair) and would run into its back.
    walker = PedestrianSpec(id="w", position=np.array([-3.0, 0.0]),
                            velocity=np.array([1.0, 0.0]))
    world = _open_world((walker,), (0.0, 0.0, 0.0), (12.0, 0.0), mpc)
    trace = sim.simulate(world, np.random.default_rng(0))
    return trace, metrics.compute_metrics(trace, world)


def test_walker_overtaking_from_behind_is_let_past_without_contact():
    trace, m = _overtaking(MpcParams())
    assert m["collisions"] == 0, [e for e in trace.events if "collision" in str(e[1])]
    assert m["reached"]
    # It really came close: the walker passed the chair (ahead of it at the end).
    ped_x = trace.ped_pos[:, 0, 0]
    assert np.any(ped_x > trace.pose[:, 0] + 1.0)


def test_overtaking_walker_hits_a_chair_that_only_keeps_p_clear():
    """The overtaking scene is a real collision course: the straight-line chair and the
    thesis's MPC (only P out of the box: ``footprint: point``, no passing sides, evasion
    or guards) are hit from behind."""
    thesis = replace(DETERMINISTIC, footprint="point", passing_people=0, people_filter="range",
                     density_speed=0.0, evade="off", guard_decel=0.0, jerk_weight=0.0,
                     speed_ramp=0.0, turn_jerk=0.0, sweep_guard=False, fault_guard=False)
    _, m = _overtaking(thesis)
    assert m["collisions"] >= 1
    walker = PedestrianSpec(id="w", position=np.array([-3.0, 0.0]),
                            velocity=np.array([1.0, 0.0]))
    world = _open_world((walker,), (0.0, 0.0, 0.0), (12.0, 0.0), DETERMINISTIC)
    world = replace(world, sim=replace(world.sim, chair="straight"))
    trace = sim.simulate(world, np.random.default_rng(0))
    assert metrics.compute_metrics(trace, world)["collisions"] >= 1


def _head_on(mpc: MpcParams):
    # A walker 8 m ahead, 0.1 m off the chair's line, walks at it at 1 m/s (constant
    # velocity: it ignores the chair); the chair rides the line reference to its goal.
    walker = PedestrianSpec(id="w", position=np.array([8.0, 0.1]),
                            velocity=np.array([-1.0, 0.0]))
    world = _open_world((walker,), (0.0, 0.0, 0.0), (8.0, 0.0), mpc)
    trace = sim.simulate(world, np.random.default_rng(0))
    return trace, metrics.compute_metrics(trace, world)


def test_head_on_walker_is_passed_outside_intimate_space_with_a_bounded_detour():
    """The passing-side rows keep the footprint out of the walker's intimate space
    (gap >= 0.45 m; measured 0.81 m) with a lateral detour below 1.6 m (measured 1.36 m;
    ``ped_growth: 0`` swings out 1.70 m, 0.57 m from the body). The thesis's rows
    (``passing_people: 0``) pass 0.88 m off the line but 0.33 m from the body."""
    det = replace(DETERMINISTIC, reference="line")
    for mpc, social in ((det, True), (replace(det, passing_people=0), False)):
        trace, m = _head_on(mpc)
        assert m["reached"] and m["collisions"] == 0
        detour = float(np.abs(trace.pose[:, 1]).max())
        assert detour > 0.6  # it did step aside
        if social:
            assert m["min_pedestrian_distance_m"] >= INTIMATE_M and detour < 1.6
        else:
            assert m["min_pedestrian_distance_m"] < INTIMATE_M


def test_6_1_5b_head_on_in_the_corridor_no_contact_no_violation():
    from hawheel_core.scenario import load_world

    world = load_world(THESIS / "6_1_5b.yaml")
    world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, lidar=False))
    trace = sim.simulate(world, np.random.default_rng(world.seed))
    m = metrics.compute_metrics(trace, world)
    assert m["reached"]
    assert m["collisions"] == 0
    assert m["violation_steps"] == 0
    # The chair really met the walker in the corridor: it passed beside them.
    ped_x = trace.ped_pos[:, 0, 0]
    assert np.any(ped_x < trace.pose[:, 0])


def test_6_1_5b_needs_the_lane_lines():
    """Without the lane-line retry (``mpc.side_rows: false``, the thesis's rows) the same
    run needs the exact penalty: the rows past the passing instant cut the chair's rear."""
    from hawheel_core.scenario import load_world

    world = load_world(THESIS / "6_1_5b.yaml")
    world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, lidar=False),
                                mpc=dataclasses.replace(world.mpc, side_rows=False))
    trace = sim.simulate(world, np.random.default_rng(world.seed))
    m = metrics.compute_metrics(trace, world)
    assert m["collisions"] == 0
    assert m["violation_steps"] >= 10


def _side_log(params: MpcParams, steps: int, noise: float, seed: int = 0) -> list:
    """Passing sides decided against a person standing straight ahead of the chair
    (detector noise ``noise`` [m] std on the person's position): one entry per step,
    the side or None when the person is no threat."""
    rng = np.random.default_rng(seed)
    vp = VehicleParams()
    ws = make_controller(params, vp, np.array([[8.0, 0.0, np.nan]]))
    pose = np.array([0.0, 0.0, 0.0])
    person = np.array([4.0, 0.0])
    sides = []
    for _ in range(steps):
        seen = person + rng.normal(0.0, noise, 2)
        obs = Obstacles(ped_pos=seen[None], ped_vel=np.zeros((1, 2)))
        out = controller_step(ws, pose, 0.0, obs)
        d = ws.decision
        sides.append(d.sides[d.people.index(0)] if d is not None and 0 in d.people else None)
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
    return sides


@pytest.mark.parametrize("noise", [0.0, 0.03])
def test_passing_side_holds_against_a_person_ahead(noise):
    sides = [s for s in _side_log(DETERMINISTIC, 60, noise) if s is not None]
    assert len(sides) >= 10  # the person was a threat for at least 10 steps
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, sides, 0]) != 0))
    assert runs[0] >= 10  # the first decision holds at least 10 steps ...
    assert len(runs) == 1  # ... and is never revisited while they are a threat


def test_no_hysteresis_flips_more_often():
    """The hysteresis is what holds the side: with none and noisy detections the
    decision flips (the test above would fail)."""
    p = replace(DETERMINISTIC, passing_hysteresis=0.0, passing_hysteresis_abs=0.0)
    flips = []
    for seed in range(3):
        sides = [s for s in _side_log(p, 60, 0.03, seed) if s is not None]
        flips.append(int(np.count_nonzero(np.diff(sides))))
    assert max(flips) >= 1


def _escorted_speeds(n_escorts: int, steps: int = 45) -> np.ndarray:
    """|u| [m/s] of the chair driving along x with ``n_escorts`` people walking beside and
    behind it at its own velocity, all within 2 m of C (``mpc.density_speed``)."""
    vp = VehicleParams()
    ws = make_controller(DETERMINISTIC, vp, np.array([[40.0, 0.0, np.nan]]))
    offsets = np.array([[0.0, 1.6], [0.0, -1.6], [-1.7, 0.0], [-1.2, 1.2], [-1.2, -1.2]])
    pose, vel, speeds = np.zeros(3), np.zeros(2), []
    for _ in range(steps):
        obs = Obstacles(ped_pos=pose[:2] + offsets[:n_escorts],
                        ped_vel=np.repeat(vel[None], n_escorts, axis=0))
        out = controller_step(ws, pose, 0.0, obs)
        speeds.append(float(np.hypot(*out.u)))
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, DETERMINISTIC.tau)
        vel = np.array([v * np.cos(pose[2]), v * np.sin(pose[2])])
    return np.array(speeds)


def test_speed_limit_drops_with_the_local_density():
    p = DETERMINISTIC
    alone = _escorted_speeds(0)
    crowd = _escorted_speeds(5)  # 5 people within 2 m: v_max - 4 x density_speed
    cap = max(p.density_v_min, p.v_max - 4 * p.density_speed)
    assert alone[-10:].max() >= p.v_max - 0.02  # cruises at v_max alone
    assert crowd[-10:].max() <= cap + 1e-6
    assert crowd[-10:].min() >= cap - 0.05  # and still drives at the capped speed
