"""``mpc.passing_keep``: a walker who drops out of the two nearest threats stays one on
their side for that many steps (``mpc.decide``). ``square`` seed 20011's first 4.6 s
(a tuning seed): three walkers near the start trade the second place step by step, and
without the keep the passing rows of one swap in and out with the other's (measured: the
threat set changes in 17 of 22 step pairs, a person is back within two steps of leaving
it 14 times; with a keep of 6 steps 6 and 1). Recorded with the line of sight as a
slow chair's frame for standing people and everyone on their own
(``mpc.passing_frame: sight``, ``passing_group_gap`` 0: the walkers stand at the
start)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.agents.chairs import MpcChair
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
from hawheel_core.bench.scenes import make_scene


class _Recording(MpcChair):
    """The MPC, recording each step's decided people."""

    def __init__(self, world) -> None:
        super().__init__(world.mpc, world.robot.vehicle, sim.waypoints_of(world, None))
        self.sets: list[frozenset] = []

    def step(self, pose, speed, seen):
        out = super().step(pose, speed, seen)
        d = self.ws.decision
        self.sets.append(frozenset() if d is None else frozenset(d.people))
        return out


def _threat_sets(**mpc) -> list[frozenset]:
    w = episode_world(make_scene("square", 20011), "mpc")
    w = replace(w, sim=replace(w.sim, duration=4.6), mpc=replace(  # as recorded:
        w.mpc, time_limit=DETERMINISTIC_QP_TIME_S, passing_frame="sight",
        passing_group_gap=0.0, **mpc))
    chair = _Recording(w)
    sim.simulate(w, np.random.default_rng(w.seed), chair=chair)
    return chair.sets


def _returns(sets: list[frozenset], within: int) -> int:
    """Times a person comes back into the threat set within ``within`` steps of leaving."""
    n = 0
    for k in range(1, len(sets)):
        for person in sets[k] - sets[k - 1]:
            if any(person in s for s in sets[max(0, k - 1 - within):k - 1]):
                n += 1
    return n


@pytest.fixture(scope="module")
def sets() -> dict[int, list[frozenset]]:
    return {k: _threat_sets(passing_keep=k) for k in (0, 6)}


def test_without_the_keep_the_second_threat_flip_flops(sets) -> None:
    s = sets[0]
    changes = sum(a != b for a, b in zip(s, s[1:], strict=False))
    assert changes >= 12  # of 22 step pairs
    assert _returns(s, 2) >= 5


def test_with_the_keep_a_leaving_walker_stays_a_threat(sets) -> None:
    s = sets[6]
    assert _returns(s, 2) <= 1
    changes = sum(a != b for a, b in zip(s, s[1:], strict=False))
    assert changes <= sum(a != b for a, b in zip(sets[0], sets[0][1:], strict=False)) // 2
