"""mpc.threat_gap_ramp: a new threat's soft gap grows in over the ramp (``passing.stint_age``),
by hand and in the closed loop."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.scenes import make_scene
from hawheel_core.mpc import passing as mpass
from hawheel_core.params import MpcParams
from hawheel_core.world import PedestrianSpec
from tests.mpc.earlier import EARLIER_GAP

TAU = MpcParams().tau


def test_a_stint_counts_the_steps_as_a_threat_and_survives_a_short_gap():
    st = mpass.PassingState()
    assert mpass.stint_age(st, (3, 5), 10) == [1, 1]
    assert mpass.stint_age(st, (3,), 11) == [2]
    gap = mpass.STINT_GAP_STEPS
    # Back within the gap: the stint goes on (5 since step 10, 3 since its last step 11).
    assert mpass.stint_age(st, (3, 5), 10 + gap) == [gap + 1, gap + 1]
    # Out for longer: a new stint.
    assert mpass.stint_age(st, (5,), 10 + 2 * gap + 1) == [1]
    assert mpass.stint_age(st, (3,), 10 + 2 * gap + 2) == [1]


def _walkers_run(walkers, **mpc):
    """The chair (0, -4) -> (0, 4) (square's start and goal) among ``walkers``, a list of
    (position, velocity) (2,) pairs [m], [m/s]."""
    w = episode_world(make_scene("square", 20052), "mpc")
    peds = tuple(PedestrianSpec(id=f"w{i}", position=np.array(p, float),
                                velocity=np.array(v, float)) for i, (p, v) in enumerate(walkers))
    w = replace(w, pedestrians=peds, sim=replace(w.sim, duration=25.0),
                mpc=replace(w.mpc, **mpc))
    return sim.simulate(w, np.random.default_rng(0))


def _peak_jerk(tr) -> float:
    """C's largest planar jerk [m/s^3] (``bench.metrics``' jerk, its peak)."""
    th = tr.pose[:, 2]
    vel = tr.speed[:, None] * np.stack([np.cos(th), np.sin(th)], axis=1)
    return float(np.hypot(*(np.diff(vel, n=2, axis=0) / TAU**2).T).max())


@pytest.mark.parametrize("walkers", [
    [((-3.0, 3.0), (0.7, -0.7)), ((3.0, 3.5), (-0.7, -0.7))],  # two from the front corners
    [((0.3, 4.5), (0.0, -1.0)), ((-4.0, 1.0), (1.0, 0.0)), ((4.0, 2.5), (-1.0, 0.0))],
])
def test_the_swerve_for_new_threats_is_softer_with_the_ramp(walkers):
    """Walkers becoming threats one after another: with the ramp the chair's sharpest
    jerk is at least 7 % lower (measured 11-16 %), it arrives as soon and as far from
    everyone (the hard rows are the same)."""
    ramp = _walkers_run(walkers, **EARLIER_GAP)
    off = _walkers_run(walkers, threat_gap_ramp=0.0, **EARLIER_GAP)
    assert MpcParams().threat_gap_ramp > 0.0
    for tr in (ramp, off):
        assert tr.reached and not tr.contacts
    assert ramp.t[-1] <= off.t[-1] + 0.2
    assert _peak_jerk(ramp) <= 0.93 * _peak_jerk(off)
    gap = [np.nanmin(np.hypot(*(t.ped_pos - t.pose[: len(t.ped_pos), None, :2]).transpose(2, 0, 1)))
           for t in (ramp, off)]
    assert gap[0] >= gap[1] - 0.1
