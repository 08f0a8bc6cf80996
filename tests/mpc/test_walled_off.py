"""mpc.passing.walled_off: a walker beyond a wall is not passed on a side (issue 14, the
held-out route nw_to_ne of ``benchmarks/comfort.py``, its second speed dip).

On nw_to_ne the chair drove east 1.9 m beside a walker who walked the same way at
0.27 m/s on the other side of a wall. The open-side test closed the chair's own side
(the point 1.06 m towards the chair lies 0.6 m from the wall), so the only candidate was
the walker's far side, beyond the wall: its rows kept the chair behind the walker and the
chair fell from 0.61 to 0.35 m/s, at the walker's pace, until the walker was left behind
at a door. The line of sight ran through that door at the horizon's last steps, so a
person is walled off when a wall edge cuts the line of sight now and its line keeps the
two apart at every step of the horizon.
"""

from __future__ import annotations

import numpy as np

from hawheel_core import metrics, sim
from hawheel_core.mpc import passing as mpass
from hawheel_core.params import SimParams
from hawheel_core.trace import Plan
from hawheel_core.world import MapSpec, PedestrianSpec, RobotSpec, World
from tests.mpc.test_reference import _straight_samples

#: The wall y 12.9 .. 13.1 with a door x 6.2 .. 7.8 (nw_to_ne's wall and door, moved west).
WALL_Y, DOOR = (12.9, 13.1), (6.2, 7.8)


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _segments(poly: np.ndarray) -> np.ndarray:
    return np.stack([poly, np.roll(poly, -1, axis=0)], axis=1)


def _wall_scene() -> tuple[World, Plan]:
    """The chair's C from (0.5, 14.5) east to (10.5, 14.5) on a straight plan at 0.7 m/s,
    1.4 m north of the wall; the walker 0.35 m south of it, walking east at 0.27 m/s,
    is overtaken at the door."""
    s = _straight_samples(length=10.0)
    s = np.stack([s[:, 0], 0.5 + s[:, 1], np.full(len(s), 14.5), np.zeros(len(s)), s[:, 4]],
                 axis=1)
    walls = (_box(-1.0, WALL_Y[0], DOOR[0], WALL_Y[1]),
             _box(DOOR[1], WALL_Y[0], 20.0, WALL_Y[1]))
    ped = PedestrianSpec(id="walker", position=np.array([3.2, 12.55]),
                         velocity=np.array([0.27, 0.0]))
    world = World(name="walker beyond a wall", seed=0,
                  map=MapSpec(bounds=np.array([[-1.0, 10.0], [20.0, 18.0]]), walls=walls),
                  robot=RobotSpec(pose=np.array([0.5, 14.5, 0.0])),
                  goals=(np.array([10.5, 14.5]),), pedestrians=(ped,),
                  sim=SimParams(duration=30.0, lidar=False))
    plan = Plan(found=True, path=s[::20, 1:5], samples=s,
                waypoints=np.array([[0.5 + k, 14.5, np.nan] for k in range(1, 11)], float),
                cost=10.0, crowd_cost=0.0, duration_s=float(s[-1, 0]))
    return world, plan


def test_the_chair_overtakes_a_walker_beyond_a_wall_at_the_plans_speed():
    """Fails without ``walled_off``: the chair falls to ~0.35 m/s behind the walker."""
    world, plan = _wall_scene()
    tr = sim.simulate(world, np.random.default_rng(0), plan=plan)
    assert tr.reached and not tr.contacts
    cruise = (tr.pose[:, 0] > 2.0) & (tr.pose[:, 0] < 8.5)  # start-up and stop excluded
    assert tr.speed[cruise].min() >= 0.6
    assert metrics.speed_dips(tr.speed, world.mpc.tau) == 0
    assert tr.t[-1] - plan.duration_s < 2.0


def test_walled_off_needs_the_wall_between_them_now_and_at_every_step():
    wall = _segments(_box(-5.0, 0.9, 5.0, 1.1))
    t = np.arange(6)[:, None]
    robot = np.hstack([0.5 * t - 2.0, np.full((6, 1), 2.0)])  # north of the wall, east
    beside = np.hstack([0.3 * t - 1.0, np.full((6, 1), 0.0)])  # south of it, east
    assert mpass.walled_off(beside, robot, wall)
    assert mpass.walled_off(robot, beside, wall)  # symmetric
    assert not mpass.walled_off(beside, robot, np.zeros((0, 2, 2)))
    # no wall on the line of sight now (the wall ends at x = -2.5): not walled off, even
    # though the wall's line keeps the two apart later
    short = _segments(_box(-2.5, 0.9, 5.0, 1.1))
    assert mpass.walled_off(beside, robot, short)
    assert not mpass.walled_off(beside + [-2.0, 0.0], robot + [-2.0, 0.0], short)
    # the walker turns north through a door (x 0 .. 1.6) into the chair's room: a threat
    door = np.concatenate([_segments(_box(-5.0, 0.9, 0.0, 1.1)),
                           _segments(_box(1.6, 0.9, 5.0, 1.1))])
    through = np.hstack([np.full((6, 1), 0.8), 0.4 * t - 0.5])
    assert mpass.walled_off(through[:2], robot[:2], door)
    assert not mpass.walled_off(through, robot, door)
    # the line of sight through the door at the last steps (nw_to_ne): still walled off
    late = np.hstack([0.5 * t - 2.5, np.full((6, 1), 2.0)])
    past = np.hstack([0.3 * t - 0.5, np.full((6, 1), 0.3)])
    assert mpass.walled_off(past, late, door)
