"""A chair held up mid-way by people standing where it must pass (issue 15, the time-out
of ``square`` seed 20052, docs/benchmark.md "the time-out tail"): the people of that
episode where they stood at 20 s, at their goals (ORCA, seeing the chair), and the chair
where it was then (2.9 m from its goal) or at 23 s.

The chair goes for the 2 m gaps between two of them. With the line of sight as a slow
chair's frame for a standing person it turned on the spot there back and forth (the
passing side of one flipping with its plan) and had not arrived after 15 s from either
start. A soft gap of 0.1 m from standing people instead of ``passing.STANDING_GAP_M``
0.2 m got it through in 9.8 / 8.4 s at the thesis's price of the soft gap
(``mpc.personal_gap_weight`` = ``s_p``, the gap all but hard), not at the default price
(300). With the chair's aim as the frame (``passing.relative_frame``) it gets through at
the default. With the gap priced at 100 the chair from 23 s gives the gap back where it
cannot keep it and arrives in 8.2 s (measured with the line-of-sight frame: from 20 s in
13.4 s; at 500 from 20 s in 11.6 s but not from 23 s: which gap it takes first decides)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene

STANDING = ((1.267, 3.261), (-2.831, 1.096), (0.104, 1.631), (-0.235, -2.823), (2.375, 5.004))
START = (2.56, 2.55, 1.6)


def _run(pose=START, duration=12.5, **mpc):
    w = episode_world(make_scene("square", 20052), "mpc")  # goal (0, 4), radius 0.3 m
    peds = tuple(replace(p, position=np.array(q, float))
                 for p, q in zip(w.pedestrians, STANDING, strict=True))
    w = replace(w, pedestrians=peds, robot=replace(w.robot, pose=np.array(pose, float)),
                sim=replace(w.sim, duration=duration), mpc=replace(w.mpc, **mpc))
    return sim.simulate(w, np.random.default_rng(0))


AT_23_S = (2.37, 3.6, 1.07)


@pytest.mark.parametrize("start", [START, AT_23_S])  # at 20 s and at 23 s
def test_a_chair_among_standing_people_gets_through(start):
    """Since the slow chair's frame is its aim (``passing.relative_frame``): 12.4 s from
    20 s (through the 2 m gap between p0 and p2 after a 1.5 s hesitation before it), 7.4
    s from 23 s; with the line of sight as the frame neither arrived in 15 s."""
    tr = _run(start, duration=15.0)
    assert tr.reached and not tr.contacts
    assert tr.t[-1] <= 13.5  # 2.4-2.9 m to go: a hesitation of seconds, not a stall


def test_with_the_soft_gap_priced_low_the_chair_gets_through_from_23_s():
    """``mpc.personal_gap_weight`` 100: the gap is given back where the chair cannot keep
    it in the 2 m gap between p0 and p4, and it arrives."""
    tr = _run(AT_23_S, personal_gap_weight=100.0)
    assert tr.reached and not tr.contacts
    assert tr.t[-1] <= 12.0
