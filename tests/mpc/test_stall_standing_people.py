"""A chair held up mid-way by people standing where it must pass (issue 15, the time-out
of ``square`` seed 20052, docs/benchmark.md "the time-out tail"): the people of that
episode where they stood at 20 s, at their goals (ORCA, seeing the chair), and the chair
where it was then (2.9 m from its goal) or at 23 s.

The chair goes for the 2 m gaps between two of them, turns on the spot there back and
forth (the passing side of one flipping with its plan) and has not arrived after 12.5 s
(nor after 15 s) from either start. With a soft gap of 0.1 m from standing people
instead of ``passing.STANDING_GAP_M`` 0.2 m it arrives in 9.8 / 8.4 s (not adopted:
the docs)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene

STANDING = ((1.267, 3.261), (-2.831, 1.096), (0.104, 1.631), (-0.235, -2.823), (2.375, 5.004))
START = (2.56, 2.55, 1.6)


def _run(pose=START, duration=12.5):
    w = episode_world(make_scene("square", 20052), "mpc")  # goal (0, 4), radius 0.3 m
    peds = tuple(replace(p, position=np.array(q, float))
                 for p, q in zip(w.pedestrians, STANDING, strict=True))
    w = replace(w, pedestrians=peds, robot=replace(w.robot, pose=np.array(pose, float)),
                sim=replace(w.sim, duration=duration))
    return sim.simulate(w, np.random.default_rng(0))


@pytest.mark.xfail(strict=True, reason="issue 15: stalls among standing people are open")
@pytest.mark.parametrize("start", [START, (2.37, 3.6, 1.07)])  # at 20 s and at 23 s
def test_a_chair_among_standing_people_gets_through(start):
    tr = _run(start)
    assert tr.reached and not tr.contacts
    assert tr.t[-1] <= 12.0  # 2.4-2.9 m to go: a stall of seconds, not for ever
