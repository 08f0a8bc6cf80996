"""The thesis's local-planner experiments 6.1.1-6.1.5 (SPEC section 10), asserted on the
metrics of a closed-loop run with the real MPC.

Each property is its own test so that a failing one does not hide the others. The
lidar is switched off (it only records rays; the MPC sees the detector), which does
not change the trajectory. Definitions (``metrics.py``): collisions are footprint
against body disc / wall; ``min_p_box_distance_m`` is the distance of point P (what
the thesis's MPC controls) to the pedestrians' virtual boxes.

Known failures are marked ``xfail`` (not strict) with the reason measured when the
test was written; they are MPC behaviours, reported to its owner, not simulator bugs.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import metrics, sim

THESIS = Path(__file__).resolve().parent.parent / "scenarios" / "thesis"
ALL = ("6_1_1", "6_1_2", "6_1_3", "6_1_4_slack", "6_1_4_noslack", "6_1_5a", "6_1_5b",
       "6_1_5c")
#: Rows run in the default (CI) set: all of them, ~5 s in all on 2 cores (each scenario is
#: simulated once per session, ``_run`` is cached); none is left to ``-m slow``.
FAST = ALL
#: Speed tolerance of issue 3: within v_max + 1 %.
SPEED_TOL = 0.01

#: Known failures (kind, scenario) -> measured reason; none since the MPC keeps the
#: chair's footprint (``mpc.footprint: rectangle``), not only P, out of the boxes.
XFAIL: dict[tuple[str, str], str] = {}


def _param(kind: str, names: tuple[str, ...]) -> list:
    out = []
    for n in names:
        marks = [] if n in FAST else [pytest.mark.slow]
        reason = XFAIL.get((kind, n))
        if reason:
            marks.append(pytest.mark.xfail(reason=reason, strict=False))
        out.append(pytest.param(n, marks=marks, id=n))
    return out


@functools.cache
def _run(name: str):
    from hawheel_core.scenario import load_world

    world = load_world(THESIS / f"{name}.yaml")
    world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, lidar=False))
    trace = sim.simulate(world, np.random.default_rng(world.seed))
    return world, trace, metrics.compute_metrics(trace, world)


@pytest.mark.parametrize("name", _param("reached", ALL))
def test_goals_reached(name):
    world, trace, m = _run(name)
    assert m["reached"], (m["time_to_goal_s"], trace.events[-3:])
    assert trace.waypoint_index[-1] == len(trace.waypoints) - 1


@pytest.mark.parametrize("name", _param("no_collision", ALL))
def test_no_collision(name):
    _, trace, m = _run(name)
    hits = [e for e in trace.events if e[1].startswith("collision")]
    assert m["collisions"] == 0, hits


@pytest.mark.parametrize("name", _param("speed", ALL))
def test_speed_within_v_max(name):
    world, _, m = _run(name)
    assert m["max_speed_p_mps"] <= world.mpc.v_max * (1.0 + SPEED_TOL)
    assert m["max_speed_mps"] <= world.mpc.v_max * (1.0 + SPEED_TOL)


@pytest.mark.parametrize("name", _param("accel", ALL))
def test_acceleration_within_a_max_or_slack(name):
    """Per axis of P: a_max, except where the acceleration slack was used, and then at
    most a_max + dv_sl_max / tau (issue 3). The MPC's command is judged against the last
    applied command (its constraint); the applied P velocity (after saturation) stays
    within a_max + dv_sl_max / tau."""
    world, trace, m = _run(name)
    mp = world.mpc
    assert m["accel_violation_steps"] == 0
    assert m["max_accel_p_axis_mps2"] <= mp.a_max + mp.dv_sl_max / mp.tau + metrics.ACC_TOL
    acc = np.abs(trace.u[1:] - trace.u_applied[:-1]).max(axis=1) / mp.tau
    no_slack = np.nan_to_num(trace.acc_slack[1:], nan=0.0) <= metrics.SLACK_EPS
    if np.any(no_slack):
        assert acc[no_slack].max() <= mp.a_max + metrics.ACC_TOL


@pytest.mark.parametrize("name", _param("pbox", tuple(n for n in ALL if n not in
                                                      ("6_1_1", "6_1_2"))))
def test_p_never_inside_a_virtual_box(name):
    """The MPC's hard constraint: P stays out of every pedestrian's virtual box (soft
    constraints only give back the tightening). Tolerance: over one step P really moves
    on an arc (its velocity T(theta) [v, w] turns with the heading) while the MPC's model
    moves it straight, a gap of up to v_max tau (w_max tau) / 2; plus 5 mm of QP accuracy."""
    world, _, m = _run(name)
    mp, vp = world.mpc, world.robot.vehicle
    tol = mp.v_max * mp.tau * (vp.w_max * mp.tau) / 2.0 + 0.005
    assert m["min_p_box_distance_m"] >= -tol


def test_6_1_1_walls_never_crossed():
    world, trace, m = _run("6_1_1")
    assert len(world.map.walls) >= 2
    assert m["min_wall_distance_m"] > 0.0
    assert not any("wall" in e[1] for e in trace.events)


def test_6_1_3_deviates_and_keeps_the_virtual_box():
    """Deviation from the straight line (2, 2)-(6, 6), P outside the box by about its size
    (thesis: "a safety distance of around 0.5 m, which coincides with the virtual box")."""
    world, trace, m = _run("6_1_3")
    xy = trace.pose[:, :2]
    off_line = np.abs(xy[:, 0] - xy[:, 1]) / np.sqrt(2.0)
    assert off_line.max() > 0.3
    assert m["min_p_box_distance_m"] >= 0.0
    assert 0.25 <= m["min_p_box_distance_m"] <= 0.75
    assert m["reached"] and m["collisions"] == 0


def test_6_1_4_clearance_larger_with_slack():
    _, _, with_slack = _run("6_1_4_slack")
    _, _, without = _run("6_1_4_noslack")
    assert with_slack["min_p_box_distance_m"] > without["min_p_box_distance_m"]
    assert with_slack["min_pedestrian_distance_m"] > without["min_pedestrian_distance_m"]


def test_6_1_5c_follows_then_overtakes_the_slow_pedestrian():
    """p1 walks down at 0.3 m/s on the first leg (1.5, 8.5) -> (1.5, 1.5): the chair is
    first behind it (larger y), later ahead of it (smaller y), before waypoint 0."""
    _, trace, _ = _run("6_1_5c")
    j = trace.ped_ids.index("p1")
    leg = trace.waypoint_index == 0
    ahead = trace.pose[leg, 1] < trace.ped_pos[leg, j, 1]
    assert not ahead[0]
    first = int(np.argmax(ahead))
    assert ahead[first] and first > 0
    # it followed: stayed behind for a while at a pedestrian-like speed gap
    assert trace.t[first] >= 2.0
