"""mpc.passing: standing people passed as one group (``passing.standing_groups``,
``mpc.passing_group_gap``), by hand and in the closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene
from hawheel_core.mpc import passing as mpass
from hawheel_core.world import PedestrianSpec

R = 0.3  # box circumradius [m]: boxes 1.5 m apart (centres) are 0.9 m apart
GAP = 1.1


def _groups(centres, speeds, threats, eligible=None, gap=GAP):
    c = np.asarray(centres, float)
    ok = np.ones(len(c), bool) if eligible is None else np.asarray(eligible, bool)
    return mpass.standing_groups(c, np.asarray(speeds, float), np.asarray(threats), R, gap, ok)


def test_a_row_of_standing_people_is_one_group_from_its_middle():
    row = [(-1.5, 0.0), (0.0, 0.0), (1.5, 0.0), (5.0, 0.0)]  # the fourth 3.5 m off
    assert _groups(row, [0, 0, 0, 0], [1]) == [[1, 0, 2]]  # a tie: in row order
    # Links 2.0 m apart (1.4 m between boxes, past the gap): everyone on their own.
    wide = [(-2.0, 0.0), (0.0, 0.0), (2.0, 0.0)]
    assert _groups(wide, [0, 0, 0], [1]) == [[1]]
    assert _groups(row, [0, 0, 0, 0], [1], gap=0.0) == [[1]]  # 0: off


def test_walkers_and_ineligible_people_stay_out_and_a_walking_threat_is_alone():
    row = [(-1.5, 0.0), (0.0, 0.0), (1.5, 0.0)]
    assert _groups(row, [0, 0, 1.0], [1]) == [[1, 0]]  # the walker at 1.5 m is no member
    assert _groups(row, [0, 0, 0], [1], eligible=[True, True, False]) == [[1, 0]]
    assert _groups(row, [0, 1.0, 0], [1]) == [[1]]  # a walking threat has no group


def test_a_standing_threat_in_a_nearer_threats_group_is_passed_with_it():
    row = [(-1.5, 0.0), (0.0, 0.0), (1.5, 0.0), (6.0, 0.0)]
    assert _groups(row, [0, 0, 0, 1.0], [0, 2, 3]) == [[0, 1, 2], [3]]


def test_a_group_takes_at_most_group_max_more():
    line = [(1.2 * k, 0.0) for k in range(mpass.GROUP_MAX + 3)]
    (g,) = _groups(line, [0] * len(line), [0])
    assert g == list(range(mpass.GROUP_MAX + 1))


def test_unit_combinations_give_every_member_its_units_side():
    L, Rt = mpass.LEFT, mpass.RIGHT
    got = mpass.unit_combinations([[0, 2], [1]], 3)
    assert got == [(L, L, L), (L, Rt, L), (Rt, L, Rt), (Rt, Rt, Rt)]
    assert mpass.unit_combinations([[0], [1]], 2) == mpass.combinations(2)


def _row_run(spacing: float, **mpc):
    """The chair (0, -4) -> (0, 4) (square's start and goal) and three people standing
    still across the way at y = 0, ``spacing`` [m] apart."""
    w = episode_world(make_scene("square", 20052), "mpc")
    peds = tuple(PedestrianSpec(id=f"s{i}", position=np.array([spacing * (i - 1), 0.0]),
                                velocity=np.zeros(2)) for i in range(3))
    w = replace(w, pedestrians=peds, sim=replace(w.sim, duration=30.0),
                mpc=replace(w.mpc, **mpc))
    return sim.simulate(w, np.random.default_rng(0))


def _x_at_row(tr) -> float:
    return float(tr.pose[np.flatnonzero(tr.pose[:, 1] >= 0.0)[0], 0])


@pytest.mark.parametrize("spacing", [1.5, 1.6])
def test_a_chair_goes_round_a_row_of_people_standing_close(spacing):
    """0.9-1.0 m between the boxes: the row is passed at one end, not squeezed through
    (0.12-0.17 m each side of the chair); each on their own, the sides flip among the
    three and the chair is still short of its goal at 30 s."""
    tr = _row_run(spacing)
    assert tr.reached and not tr.contacts
    assert abs(_x_at_row(tr)) > spacing + R  # beyond the row's end
    alone = _row_run(spacing, passing_group_gap=0.0)
    assert not alone.reached and not alone.contacts


def test_a_wide_enough_gap_in_the_row_is_taken():
    tr = _row_run(2.0)  # 1.4 m between the boxes
    assert tr.reached and not tr.contacts
    assert 0.3 < abs(_x_at_row(tr)) < 2.0 - 0.3  # between two of them
