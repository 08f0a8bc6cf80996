"""A walker crossing just beyond a door the chair drives through (issue 14, the
``benchmarks/comfort.py`` route ``sw_to_ne``, reduced to one person and a straight plan).

The chair tracks a straight plan north through a 1.6 m door in a wall; one walker
crosses westwards 1.5-2.5 m beyond the door, along the wall. A good ride passes in front
or waits at the door and goes on: it never turns round (more than 90 degrees from the
plan's heading) on the way and reaches the goal.

Two mechanisms found on sw_to_ne's two dips (docs/benchmark.md, "Comfort"), both fixed:
- turning round: the rows of the side in front face the previous, held-up plan (the
  reference led a held-up P by ``reference.LEAD_STEPS`` only) and keep the full personal
  gap along the walker's path too, so the slowed plan sustained itself; the chair crept
  westwards ahead of the walker, the relative frame turned, the side flipped, and it
  turned round on the spot. The candidate in front now tracks a reference led
  ``reference.FRONT_LEAD_STEPS`` ahead (``mpc.decide.in_front``);
- stopping short of the goal: a chair arriving across the plan's final heading settled
  between the plan's P and the final pose's P, 0.1 m from the goal.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.mpc import decide as mdecide
from hawheel_core.params import MpcParams, SimParams
from hawheel_core.trace import Plan
from hawheel_core.world import MapSpec, PedestrianSpec, RobotSpec, World
from tests.mpc.earlier import EARLIER_GAP
from tests.mpc.test_reference import _straight_samples

#: Where the walker is when the chair, on its plan, is 0.2 m short of the door [m].
MEET = np.array([7.4, 9.7])
#: Crossings (``t_meet`` [s], walker velocity [m/s]) that turned the chair round with the
#: candidate in front led ``LEAD_STEPS`` only (measured: by 178, 92, 96 and 178 degrees).
TURNING = [(7.9, (-0.45, -0.1)), (7.0, (-0.45, -0.1)), (6.5, (-0.4, -0.2)),
           (9.5, (-0.6, 0.0))]


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _door_scene(t_meet: float, vel: tuple[float, float]) -> tuple[World, Plan]:
    """The chair's C from (5, 2) north to (5, 12) through the door x 4.2..5.8 in the wall
    y 6.9..7.1; the walker at ``MEET`` at ``t_meet`` [s] with velocity ``vel`` [m/s]."""
    s = _straight_samples(length=10.0)
    s = np.stack([s[:, 0], np.full(len(s), 5.0), 2.0 + s[:, 1], np.full(len(s), math.pi / 2),
                  s[:, 4]], axis=1)
    walls = (_box(0.0, 0.2, 0.2, 19.8), _box(0.2, 6.9, 4.2, 7.1), _box(5.8, 6.9, 14.2, 7.1))
    v = np.array(vel, float)
    ped = PedestrianSpec(id="walker", position=MEET - v * t_meet, velocity=v)
    world = World(name="door crossing", seed=0,
                  map=MapSpec(bounds=np.array([[0.0, 0.0], [20.0, 20.0]]), walls=walls),
                  robot=RobotSpec(pose=np.array([5.0, 2.0, math.pi / 2])),
                  goals=(np.array([5.0, 12.0]),), pedestrians=(ped,),
                  sim=SimParams(duration=40.0, lidar=False))
    plan = Plan(found=True, path=s[::20, 1:5], samples=s,
                waypoints=np.array([[5.0, 2.0 + k, np.nan] for k in range(1, 11)], float),
                cost=10.0, crowd_cost=0.0, duration_s=float(s[-1, 0]))
    return world, plan


def _ride(t_meet: float, vel: tuple[float, float], **mpc) -> tuple[bool, float, float]:
    """(reached without contact, largest turn away from the plan's heading farther than
    0.5 m from the goal [deg], time beyond the plan's duration [s])."""
    world, plan = _door_scene(t_meet, vel)
    world = replace(world, mpc=replace(world.mpc, **mpc))
    tr = sim.simulate(world, np.random.default_rng(0), plan=plan)
    turn = np.degrees(np.abs(np.angle(np.exp(1j * (tr.pose[:, 2] - math.pi / 2)))))
    far = np.hypot(*(tr.pose[:, :2] - world.goals[-1]).T) > 0.5
    return (tr.reached and not tr.contacts, float(turn[far].max()),
            float(tr.t[-1] - plan.duration_s))


def test_a_walker_crossing_early_is_passed_in_front_at_speed():
    ok, turn, late = _ride(9.0, (-0.4, -0.2))
    assert ok
    assert turn < 30.0
    assert late < 2.0


def test_a_chair_arriving_across_the_plans_final_heading_reaches_the_goal():
    """After passing a walker crossing straight west the chair comes to the plan's end
    heading ~17 degrees where the plan ends heading 90: the horizon's first steps
    tracked the plan's P (C + eps along the plan's heading), the steps past its end the
    final pose's P (goal + eps along the chair's), 0.34 m apart, and the QP settled
    between them with C 0.095 m from the goal (``goal_tolerance`` 0.05 m)."""
    ok, turn, _ = _ride(9.0, (-0.5, 0.0))
    assert ok
    assert turn < 90.0


@pytest.mark.parametrize(("t_meet", "vel"), TURNING)
def test_a_walker_crossing_along_the_wall_does_not_turn_the_chair_round(t_meet, vel):
    # Measured at the thesis's price of the soft gap: at the default (300) the case
    # (7.0, (-0.45, -0.1)) turns 90.6 degrees (77.8 at s_p; docs/benchmark.md), the
    # others within 1 degree of these. With the growth and ramp of tests/mpc/earlier.py:
    # at the defaults (0.15 m/s, 4 s) that case turns the chair round (177 degrees at the
    # default price, arriving; at s_p it is struck), the others turn 34-37 degrees
    # (docs/benchmark.md, "the ramp with a faster-growing box").
    ok, turn, _ = _ride(t_meet, vel, personal_gap_weight=MpcParams().s_p, **EARLIER_GAP)
    assert ok
    assert turn < 90.0


def test_in_front_is_the_side_towards_which_the_walker_heads():
    """A walker heading west crossing the path of a chair heading north: in the relative
    frame (chair minus walker, north-east) the left side lies west (in front of them)."""
    e_l = np.array([0.45, 0.8]) / math.hypot(0.45, 0.8)
    west, east, stand = np.array([[-0.45, 0.0]]), np.array([[0.45, 0.0]]), np.zeros((1, 2))
    assert mdecide.in_front((1,), [e_l], west)
    assert not mdecide.in_front((-1,), [e_l], west)
    assert mdecide.in_front((-1,), [e_l], east)
    assert not mdecide.in_front((1,), [e_l], stand)  # standing: no front
    # walking along the relative motion (met head-on): beside, not in front
    assert not mdecide.in_front((1,), [e_l], -0.5 * e_l[None, :])
    # in front of one walker and behind another: not in front
    assert not mdecide.in_front((1, 1), [e_l, e_l], np.vstack([west, east]))
    assert mdecide.in_front((1, 1), [e_l, e_l], np.vstack([west, stand]))
