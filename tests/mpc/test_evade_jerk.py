"""``mpc.evade_jerk``: the evasion's samples ramp their acceleration in (jerk-limited
targets), where a jerk-limited motion keeps clear long enough."""

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc import evade
from hawheel_core.params import MpcParams, VehicleParams

P, VP = MpcParams(evade_jerk=0.0), VehicleParams()


def test_shaped_targets_ramp_in_and_stop_at_the_target():
    """From rest towards 0.5 m/s along x (dv 0.07, da 0.02 m/s a step): the change per
    step grows 0.02, 0.04, 0.06, 0.07, never changes by more than da, and the targets
    reach 0.5, passing it by under 5 mm/s; y stays put."""
    tg = np.tile([0.5, 0.0], (1, 30, 1))
    out = evade.shaped_targets(tg, np.zeros(2), np.zeros(2), 0.07, 0.02)
    dx = np.diff(np.r_[0.0, out[0, :, 0]])
    assert dx[:4] == pytest.approx([0.02, 0.04, 0.06, 0.07])
    assert np.abs(np.diff(np.r_[0.0, dx])).max() <= 0.02 + 1e-12
    assert out[0, :, 0].max() <= 0.5 + 0.005 and out[0, -1, 0] == pytest.approx(0.5)
    assert np.all(out[0, :, 1] == 0.0)


def test_shaped_targets_start_from_the_last_change():
    """Braking at 0.07 m/s a step and asked to speed up: the change turns by da a step
    (-0.05, -0.03, ...), not at once."""
    tg = np.tile([0.6, 0.0], (1, 5, 1))
    out = evade.shaped_targets(tg, np.array([0.3, 0.0]), np.array([-0.07, 0.0]), 0.07, 0.02)
    dx = np.diff(np.r_[0.3, out[0, :, 0]])
    assert dx == pytest.approx([-0.05, -0.03, -0.01, 0.01, 0.03])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_shaped_targets_equal_numpy_to_the_bit(seed):
    """``evade_kernel.shaped_targets`` against the numpy reference on random targets, last
    velocities and changes (some beyond dv, some targets met exactly)."""
    rng = np.random.default_rng(seed)
    tg = rng.uniform(-0.8, 0.8, (34, 20, 2))
    u_last = rng.uniform(-0.5, 0.5, 2)
    tg[:3] = u_last  # already at the target: e = 0
    a_last = rng.uniform(-0.12, 0.12, 2)
    for dv, da in ((0.07, 0.02), (0.05, 0.005), (0.1, 0.1)):
        ref = evade.shaped_targets(tg, u_last, a_last, dv, da)
        out = evade.shaped_targets(tg, u_last, a_last, dv, da, python=False)
        assert np.array_equal(out, ref)


def test_evasion_with_time_ramps_in_and_without_it_does_not():
    """A standing person 1.6 m ahead of a chair at 0.5 m/s whose plan runs into them:
    with ``evade_jerk`` the chosen sample's first change of P's velocity is within the
    jerk bound of the last (zero) change, and it keeps clear as long as the full-step
    choice does; without, the full dv_max step."""
    pose, u_last = np.zeros(3), np.array([0.5, 0.0])
    plan = np.tile([0.5, 0.0], (P.horizon, 1))
    ped, still = np.array([[1.6, 0.0]]), np.zeros((1, 2))
    args = (VP, pose, u_last, plan, np.array([6.0, 0.0]), ped, still, np.zeros((0, 2, 2)),
            None)
    full = evade.evade(P, *args, a_last=np.zeros(2))
    pj = replace(P, evade_jerk=1.0)
    da = pj.evade_jerk * pj.tau ** 2
    shaped = evade.evade(pj, *args, a_last=np.zeros(2))
    assert full.choice != 0 and shaped.choice != 0
    assert np.abs(full.u[0] - u_last).max() == pytest.approx(P.dv_max)
    assert np.abs(shaped.u[0] - u_last).max() <= da + 1e-9
    assert shaped.steps_to_contact >= full.steps_to_contact
    assert evade.evade(pj, *args).u[0] == pytest.approx(full.u[0])  # no history: as before
