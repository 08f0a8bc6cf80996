"""The last metres to the goal beside people standing beyond it (issue 15, a time-out
of ``circle_blind`` seed 20150): the passing sides of a standing person the chair will
not pass flipped between candidates step by step near the goal, and the chair wiggled
and circled there instead of arriving (on main before the fix: 8.2 s from 1.2 m, and
past the time limit in the bench episode)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene
from hawheel_core.world import PedestrianSpec


def _world(pose, people, duration=15.0):
    w = episode_world(make_scene("circle_blind", 0), "mpc")  # goal (0, 4), radius 0.3 m
    peds = tuple(PedestrianSpec(id=f"s{i}", position=np.array(p, float), velocity=np.zeros(2))
                 for i, p in enumerate(people))
    return replace(w, pedestrians=peds, robot=replace(w.robot, pose=np.array(pose, float)),
                   sim=replace(w.sim, duration=duration))


def test_people_standing_beyond_the_goal_do_not_hold_the_final_approach():
    w = _world((-0.2, 2.8, 1.2), [(0.97, 3.47), (1.20, 4.23)])
    tr = sim.simulate(w, np.random.default_rng(0))
    assert tr.reached and not tr.contacts
    assert tr.t[-1] <= 5.0  # 1.2 m to go at 0.7 m/s
