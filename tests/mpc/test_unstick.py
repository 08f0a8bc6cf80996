"""A chair the sweep guard holds at rest creeps out (``mpc.unstick_after``,
``mpc.sweep.unstick_command``): corridor seed 10000's time-out, reduced to the chair beside
one of the corridor's walls, turned away from its goal, and nobody near. Turning on the spot
towards the goal would bring the footprint's corner within ``sweep_clearance`` of the wall,
so the guard stops every step while the QP keeps asking for that turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.mpc import sweep as sg
from hawheel_core.params import MpcParams, SimParams, VehicleParams
from hawheel_core.world import MapSpec, RobotSpec, World

VP = VehicleParams()
#: The corridor's walls (``bench.scenes`` corridor: |y| >= 1.75 m).
WALLS = (np.array([[-2.0, 1.75], [16.0, 1.75], [16.0, 1.95], [-2.0, 1.95]]),
         np.array([[-2.0, -1.95], [16.0, -1.95], [16.0, -1.75], [-2.0, -1.75]]))
#: Where corridor 10000's chair was held from 11.6 s to the time limit (C 0.03 m short of
#: spinning freely: C's y plus the circumradius plus the clearance is 1.75 m).
HELD = (3.05, 1.10)


def _world(heading_deg: float, unstick_after: float) -> World:
    return World(name="held at a wall", seed=0,
                 map=MapSpec(bounds=np.array([[-2.0, -3.0], [16.0, 3.0]]), walls=WALLS),
                 robot=RobotSpec(pose=np.array([*HELD, math.radians(heading_deg)])),
                 goals=(np.array([8.0, 0.0]),), mpc=MpcParams(unstick_after=unstick_after),
                 sim=SimParams(duration=20.0, lidar=False))


@pytest.mark.parametrize("heading", [-127.8, -140.0, -160.0])
def test_a_chair_held_at_a_wall_creeps_out_and_arrives(heading):
    held = sim.simulate(_world(heading, 0.0), np.random.default_rng(0))
    assert not held.reached and not held.contacts
    assert np.mean(held.guard == sg.GUARD_STOP) > 0.9  # held to the time limit
    tr = sim.simulate(_world(heading, MpcParams().unstick_after), np.random.default_rng(0))
    assert tr.reached and not tr.contacts
    creeps = np.flatnonzero(tr.guard == sg.GUARD_UNSTICK)
    assert 1 <= len(creeps) <= 5
    # not before the guard held it for unstick_after since it last let the QP's own
    # command pass (5 held steps, the creep the 5th; scaled-down commands between)
    free = np.flatnonzero(tr.guard[:creeps[0]] == sg.GUARD_NONE)
    since = tr.guard[(free[-1] + 1 if len(free) else 0):creeps[0]]
    p = MpcParams()
    assert np.isin(since, (sg.GUARD_STOP, sg.GUARD_LEAST)).sum() == round(
        p.unstick_after / p.tau) - 1


def _segs() -> np.ndarray:
    return np.concatenate([np.stack([b, np.roll(b, -1, axis=0)], axis=1) for b in WALLS])


@pytest.mark.parametrize(("heading", "forward"), [(-127.8, True), (52.2, False)])
def test_the_creep_leaves_the_wall_and_the_guard_lets_it_pass(heading, forward):
    """Turned away from the wall the creep goes forward, turned towards it back; either
    way the footprint ends farther from the wall, and the guard leaves that command as it
    is."""
    pose = np.array([*HELD, math.radians(heading)])
    segs, tau, clr = _segs(), 0.2, MpcParams().sweep_clearance
    w = -math.copysign(1.0, heading)  # the asked turn: towards heading 0
    g = sg.unstick_command(pose, w, VP, tau, clr, segs, np.zeros((0, 2)), np.zeros(0),
                           0.1, 0.1)
    assert g is not None and g.code == sg.GUARD_UNSTICK
    assert (g.v > 0.0) == forward and abs(g.v) == pytest.approx(0.1)
    assert sg.guard_command(pose, g.v, g.w, VP, tau, clr, segs, np.zeros((0, 2)),
                            np.zeros(0)).code == sg.GUARD_NONE
    near = sg.Near(segs, np.zeros((0, 2)), np.zeros(0))
    end = sg.arc_poses(pose, g.v, g.w, tau, 1)[-1]
    before = sg.footprint_clearances(pose[None], VP, near).min()
    assert sg.footprint_clearances(end[None], VP, near).min() > before


def test_nothing_near_no_creep():
    pose = np.array([5.0, 0.0, 0.0])
    assert sg.unstick_command(pose, 1.0, VP, 0.2, 0.03, _segs(), np.zeros((0, 2)),
                              np.zeros(0), 0.1, 0.1) is None


@pytest.mark.parametrize("pose", [(3.22, -1.20, 155.0), (3.22, -1.20, 160.0),
                                  (3.0, 1.2, -155.0)])
def test_a_creep_keeps_its_way_while_the_qp_would_undo_it(pose):
    """Corridor 40028's hold (a report seed, looked at for diagnosis): the chair 0.55 m
    from a wall, turned away from its goal (14, 0). A creep of one step was undone by the
    QP's next command, backing towards the wall, so it was never free in 40 s; kept
    going its way for up to ``CREEP_STEPS`` it gets out and arrives."""
    w = World(name="held at a wall", seed=0,
              map=MapSpec(bounds=np.array([[-2.0, -3.0], [16.0, 3.0]]), walls=WALLS),
              robot=RobotSpec(pose=np.array([pose[0], pose[1], math.radians(pose[2])])),
              goals=(np.array([14.0, 0.0]),), mpc=MpcParams(),
              sim=SimParams(duration=35.0, lidar=False))
    tr = sim.simulate(w, np.random.default_rng(0))
    assert tr.reached and not tr.contacts
    assert tr.t[np.flatnonzero(tr.speed > 0.3)[0]] <= 14.0
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, tr.guard == sg.GUARD_UNSTICK, 0])))[::2]
    assert runs.max() <= sg.CREEP_STEPS and runs.max() >= 2  # creeps of several steps
