"""Between walls the walkers' gap is not ramped (``mpc.narrow``; issue 15: corridor seed
20262 with ``personal_gap_ramp: 4``, herded back by a counter-flow), and a walker pressed
against the far side of a door's wall does not hold the chair (``passing.walled_off``;
the stand-off of corridor seed 20009 with the ramp)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world, run_episode
from hawheel_core.bench.scenes import make_scene
from hawheel_core.mpc import narrow
from tests.mpc.earlier import EARLIER_GAP

#: The doorway's wall (x 4.9 .. 5.1, the door |y| < 0.75) as its two boxes' edges.
WALL = np.array([[[4.9, -5.0], [5.1, -5.0]], [[5.1, -5.0], [5.1, -0.75]],
                 [[5.1, -0.75], [4.9, -0.75]], [[4.9, -0.75], [4.9, -5.0]],
                 [[4.9, 0.75], [5.1, 0.75]], [[5.1, 0.75], [5.1, 5.0]],
                 [[5.1, 5.0], [4.9, 5.0]], [[4.9, 5.0], [4.9, 0.75]]])


def test_between_walls_is_a_corridor_or_a_door_not_a_wall_ahead():
    corridor = np.array([[[-1.0, -1.75], [17.0, -1.75]], [[-1.0, 1.75], [17.0, 1.75]]])
    assert narrow.between_walls(np.array([3.0, 0.0]), corridor, 3.0)
    assert narrow.between_walls(np.array([3.0, 1.2]), corridor, 3.0)  # far wall 2.95 m
    assert not narrow.between_walls(np.array([3.0, 1.2]), corridor, 2.5)
    assert not narrow.between_walls(np.array([-3.0, 0.0]), corridor, 3.0)  # beyond its end
    assert narrow.between_walls(np.array([5.0, 0.0]), WALL, 3.0)  # in the door
    assert not narrow.between_walls(np.array([3.0, 0.0]), WALL, 3.0)  # posts 42 deg apart
    assert not narrow.between_walls(np.array([4.3, -2.0]), WALL, 3.0)  # a wall ahead
    assert not narrow.between_walls(np.array([5.0, 0.0]), WALL, 0.0)
    assert not narrow.between_walls(np.array([5.0, 0.0]), WALL[:1], 3.0)


def test_a_counter_flow_does_not_herd_the_chair_back_down_the_corridor():
    """corridor 20262 (a tuning seed) with ``personal_gap_ramp: 4``: four social-force
    walkers come down the 3.5 m corridor at the chair. With the ramp between walls too
    (``narrow_passage: 0``) the chair, 3.8 m along, turns and drives back ahead of them
    (x < 1.5 m after 12 s; it then leaves by the corridor's end and times out); with the
    whole gap between walls it gives way beside them and is past them (x > 7 m). Recorded
    at the thesis's price of the soft gap (``personal_gap_weight`` = ``s_p``; at the
    default price it is not herded back with either: x 8.0 / 6.4 m after 12 s), everyone
    passed on their own (``passing_group_gap`` 0) and a new threat's whole gap at once
    (``threat_gap_ramp`` 0; with the 2 s ramp it is not herded back either: x 8.0 m)."""
    scene = replace(make_scene("corridor", 20262), time_limit=12.0)

    def run(reach: float):
        mpc = replace(scene.world.mpc, time_limit=10.0, personal_gap_ramp=4.0,
                      narrow_passage=reach, personal_gap_weight=scene.world.mpc.s_p,
                      passing_group_gap=0.0, threat_gap_ramp=0.0,
                      ped_growth=EARLIER_GAP["ped_growth"])
        return run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc").trace

    herded = run(0.0)
    assert herded.pose[-1, 0] < 1.5  # the premise: driven back past its start (x 1)
    tr = run(3.0)
    assert tr.pose[-1, 0] > 7.0 and not tr.contacts


def test_a_chair_beside_a_door_is_not_held_by_a_walker_behind_its_wall():
    """corridor 20009 at 26 s with ``personal_gap_ramp: 4`` (the social-force walkers where
    they stood, seeing the chair): h3 pressed against the far side of the door's wall
    below the door (its goal, (1.7, -2.0), is behind the wall), h0 in the door's mouth,
    the chair by the near side of the wall at (4.24, -2.21). A side row about h3 held the
    chair there (x < 4.5 m after 12 s, main 3f7d6d3); h3 walled off, it goes through the
    door (h0 gives way) and is past it within 12 s, without contact."""
    w = episode_world(make_scene("corridor", 20009), "mpc")  # goal (8.5, 0)
    stood = ((5.64, 0.06), (2.63, 0.54), (6.2, 1.02), (6.25, -1.82))
    peds = tuple(replace(p, position=np.array(q, float))
                 for p, q in zip(w.pedestrians, stood, strict=True))
    w = replace(w, pedestrians=peds, mpc=replace(w.mpc, personal_gap_ramp=4.0),
                robot=replace(w.robot, pose=np.array([4.24, -2.21, -1.44])),
                sim=replace(w.sim, duration=12.0))
    tr = sim.simulate(w, np.random.default_rng(0))
    assert tr.pose[-1, 0] > 6.5 and not tr.contacts
