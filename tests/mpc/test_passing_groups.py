"""mpc.passing: people standing or walking together passed as one group
(``passing.people_groups``, ``mpc.passing_group_gap``), by hand and in the closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene
from hawheel_core.mpc import passing as mpass
from hawheel_core.world import PedestrianSpec
from tests.mpc.earlier import EARLIER_GAP

R = 0.3  # box circumradius [m]: boxes 1.5 m apart (centres) are 0.9 m apart
GAP = 1.1


def _groups(centres, speeds, threats, passable=None, gap=GAP, velocity=None):
    """``people_groups`` of people at ``centres`` walking along +x at ``speeds`` (or at
    ``velocity`` (M, 2))."""
    c = np.asarray(centres, float)
    v = (np.stack([np.asarray(speeds, float), np.zeros(len(c))], axis=1)
         if velocity is None else np.asarray(velocity, float))
    ok = (lambda j: True) if passable is None else (lambda j: bool(passable[j]))
    return mpass.people_groups(c, v, np.asarray(threats), R, gap, ok)


def test_a_row_of_standing_people_is_one_group_from_its_middle():
    row = [(-1.5, 0.0), (0.0, 0.0), (1.5, 0.0), (5.0, 0.0)]  # the fourth 3.5 m off
    assert _groups(row, [0, 0, 0, 0], [1]) == [[1, 0, 2]]  # a tie: in row order
    # Links 2.0 m apart (1.4 m between boxes, past the gap): everyone on their own.
    wide = [(-2.0, 0.0), (0.0, 0.0), (2.0, 0.0)]
    assert _groups(wide, [0, 0, 0], [1]) == [[1]]
    assert _groups(row, [0, 0, 0, 0], [1], gap=0.0) == [[1]]  # 0: off


def test_walkers_and_people_not_passable_stay_out_of_a_standing_group():
    row = [(-1.5, 0.0), (0.0, 0.0), (1.5, 0.0)]
    assert _groups(row, [0, 0, 1.0], [1]) == [[1, 0]]  # the walker at 1.5 m is no member
    assert _groups(row, [0, 0, 0], [1], passable=[True, True, False]) == [[1, 0]]
    assert _groups(row, [0, 1.0, 0], [1]) == [[1]]  # a walking threat takes no standing one


def test_walkers_keeping_the_same_velocity_are_a_group():
    pair = [(0.0, 0.0), (0.0, 1.2), (0.0, -1.2)]  # side by side, 0.6 m between boxes
    assert _groups(pair, [1.0, 1.0, 1.0], [0]) == [[0, 1, 2]]
    assert _groups(pair, [1.0, 1.25, 0.6], [0]) == [[0, 1]]  # 0.25 m/s apart: together
    # Crossing paths at the same speed: 1.41 m/s apart, not together.
    v = [(1.0, 0.0), (0.0, 1.0), (1.0, 0.0)]
    assert _groups(pair, None, [0], velocity=v) == [[0, 2]]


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


def _shortfall(centres, robot, e_l, side: int) -> float:
    """Brute force: how far [m] the plan ``robot`` (N+1, 2) must move sideways (along
    ``side`` times e_l's left normal) so that, at each member's closest approach, it is
    on that side of every member of ``centres`` (K, N+1, 2)."""
    n = side * np.array([-e_l[1], e_l[0]])
    need = [-(robot[i] - c[i]) @ n for c in centres
            for i in [int(np.argmin(np.hypot(*(robot - c).T)))]]
    return max(0.0, max(need))


@pytest.mark.parametrize("xs", [(-0.5, 1.1), (-1.1, 0.5), (-0.3, 0.2, 1.4), (0.4, 2.0),
                                (-2.0, -0.6), (-0.8, 0.7)])
def test_a_new_groups_natural_side_is_the_shorter_way_round(xs):
    """A plan straight north along x = 0 and people standing across it at ``xs``: the
    natural side (a new threat's committed side) is the one with the smaller lateral
    shortfall (brute force), whichever member is the group's threat; one person alone
    is passed on the side the plan is on (left beyond 0.05 m)."""
    robot = np.stack([np.zeros(21), np.linspace(-3.0, 3.0, 21)], axis=1)
    e_l = np.array([0.0, 1.0])
    centres = np.array([np.tile([x, 0.5], (21, 1)) for x in xs])
    side = mpass.natural_group_side(centres, robot, e_l)
    short = {s: _shortfall(centres, robot, e_l, s) for s in (mpass.LEFT, mpass.RIGHT)}
    assert short[side] <= short[-side]
    alone = [mpass.natural_group_side(c[None], robot, e_l) for c in centres]
    # the plan along x = 0 is left of a person (e_l north) when they stand at x > 0.05
    assert alone == [mpass.LEFT if x > 0.05 else mpass.RIGHT for x in xs]
    if xs == (-0.5, 1.1):  # the nearer member alone would send the chair the long way
        assert alone[0] == -side


def _couple_run(**mpc):
    """Two people walking side by side (1.6 m apart, 1 m/s, ignoring the chair) straight
    at the chair's line from 8.5 m ahead, 0.3 m to its right of centre."""
    w = episode_world(make_scene("square", 20052), "mpc")
    peds = tuple(PedestrianSpec(id=f"c{i}", position=np.array([0.3 + dx, 4.5]),
                                velocity=np.array([0.0, -1.0])) for i, dx in enumerate((-0.8, 0.8)))
    w = replace(w, pedestrians=peds, sim=replace(w.sim, duration=25.0),
                mpc=replace(w.mpc, **mpc))
    return sim.simulate(w, np.random.default_rng(0))


def test_a_couple_walking_together_is_passed_on_one_side_without_hesitation():
    """The pair is passed outside (the chair beyond the nearer one's body when their line
    passes it) and, as one group, sooner than each on their own (measured 15.4 s against
    16.8 s). Each on their own recorded with their whole gap at once (``threat_gap_ramp``
    0; with the ramp the chair goes between them and is short of the goal at 25 s)."""
    tr = _couple_run(**EARLIER_GAP)
    alone = _couple_run(passing_group_gap=0.0, threat_gap_ramp=0.0, **EARLIER_GAP)
    for t in (tr, alone):
        assert t.reached and not t.contacts
        k = np.flatnonzero(t.pose[: len(t.ped_pos), 1] >= t.ped_pos[:, 0, 1])[0]
        assert not -0.5 - R < t.pose[k, 0] < 1.1 + R  # outside the pair
    assert tr.t[-1] <= alone.t[-1] - 0.5
