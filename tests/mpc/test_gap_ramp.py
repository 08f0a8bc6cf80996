"""``mpc.personal_gap_ramp``: the passing-side rows' soft gap ramps in along the horizon
(known answers), and in a replayed ETH/UCY scene where demanding the whole gap at once
made the chair swerve off its line and time out, it now reaches the goal (issue 15)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import passing
from hawheel_core.params import MpcParams
from tests.mpc.earlier import EARLIER_GAP

P = MpcParams()
#: The ramp measured in docs/benchmark.md (opt-in).
RAMP_S = 4.0


def test_soft_gaps_ramp_in_linearly_and_hold():
    g = passing.soft_gaps(0.45, 2.0, 20, 0.2)
    assert g.shape == (20,)
    assert g[0] == pytest.approx(0.45 * 0.2 / 2.0)
    assert g[4] == pytest.approx(0.45 * 1.0 / 2.0)  # t = 1 s: half
    assert np.all(g[9:] == pytest.approx(0.45))  # from t = 2 s: the whole gap
    assert np.all(np.diff(g) >= 0.0)
    assert np.all(passing.soft_gaps(0.45, 0.0, 20, 0.2) == 0.45)  # no ramp


def test_hard_moves_take_the_ramped_gap_per_row():
    N = P.horizon
    h = np.tile([1.0, 0.0], (N + 1, 1))
    lim = np.full(N + 1, 2.0)
    z = np.zeros(N + 1)
    corners = np.zeros((1, 2))
    gaps = passing.soft_gaps(P.personal_gap, RAMP_S, N, P.tau)
    _, soft = passing.hard_moves(h, lim, np.zeros(2), z, z, corners, z, z, gaps)
    assert np.array_equal(soft, gaps)
    _, flat = passing.hard_moves(h, lim, np.zeros(2), z, z, corners, z, z, 0.3)
    assert np.array_equal(flat, np.full(N, 0.3))


def test_walkers_overtaking_on_the_line_no_longer_push_the_chair_off_it():
    """ethucy seed 4 (zara1, along the flow): walkers overtake the chair at 1.2-1.8 m/s.
    With the whole gap demanded from the next step (``personal_gap_ramp: 0``, the
    default) at the thesis's price (``personal_gap_weight`` = ``s_p``) the chair swerves
    2.7 m off its line at full speed and times out; with the 4 s ramp it reaches the
    goal, and so it does with the gap priced at 100. Everyone passed on their own
    (``passing_group_gap`` 0: as a group the overtaking walkers no longer push it off)."""
    from hawheel_core.bench.episode import run_episode
    from hawheel_core.bench.scenes import make_scene

    scene = make_scene("ethucy", 4)

    def outcome(ramp: float, weight: float = P.s_p) -> str:
        mpc = replace(scene.world.mpc, time_limit=10.0, personal_gap_ramp=ramp,
                      personal_gap_weight=weight, passing_group_gap=0.0,
                      ped_growth=EARLIER_GAP["ped_growth"])
        return run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc").outcome.value

    assert outcome(0.0) == "timeout"  # the situation
    assert outcome(RAMP_S) == "success"
    assert outcome(0.0, 100.0) == "success"
