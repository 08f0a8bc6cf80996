"""``mpc.evade.fault_guard``: the executed command does not drive the footprint into a
person who is about to reach it (issue 15, ``collision_at_fault`` = 0); checked against
a brute-force replay of the step with the collision module's own fault label."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.mpc import evade
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle
from tests.mpc.earlier import EARLIER_GAP

P, VP = MpcParams(), VehicleParams()


def _first_contact_speed(pose, v, w, pp, pv, steps=evade.FAULT_STEPS, n=400):
    """The chair's approach speed at its first contact with the person (2,) at constant
    velocity, holding (v, w), by dense stepping and ``collision.approach_speeds``; None
    when they do not touch."""
    h = steps * P.tau / n
    q = np.array(pose, float)
    for i in range(1, n + 1):
        q = integrate_unicycle(q, v, w, h)
        c = pp + i * h * pv
        if collision.disc_clearance(q, VP, c[None], BODY_RADIUS_M)[0] < 0.0:
            return collision.approach_speeds(q, v, w, VP, c, pv)[0]
    return None


def test_spinning_chair_stops_its_rear_swinging_into_a_walker():
    # a walker closing on the rear-left corner while the chair turns clockwise on the
    # spot: the turn swings that corner into them (at fault)
    pose = np.array([0.0, 0.0, 0.0])
    pp, pv = np.array([-0.75, 0.78]), np.array([0.6, -1.3])
    v, w = 0.0, -0.6
    before = _first_contact_speed(pose, v, w, pp, pv)
    assert before is not None and before > collision.FAULT_SPEED
    out = evade.fault_guard(P, VP, pose, v, w, 0.0, pp[None], pv[None])
    assert out is not None
    after = _first_contact_speed(pose, *out, pp, pv)
    assert after is None or after <= collision.FAULT_SPEED
    assert abs(out[1]) < abs(w) and out[0] == 0.0  # by turning less, not by driving off


def test_command_stands_when_no_one_is_reached_or_the_chair_is_struck():
    pose = np.array([0.0, 0.0, 0.0])
    # nobody near
    assert evade.fault_guard(P, VP, pose, 0.6, 0.3, 0.3, np.array([[5.0, 5.0]]),
                             np.array([[0.0, 0.0]])) is None
    # a walker from behind catching a chair that drives away from them: struck, stands
    pp, pv = np.array([-0.85, 0.0]), np.array([1.5, 0.0])
    assert _first_contact_speed(pose, 0.3, 0.0, pp, pv) is not None
    assert evade.fault_guard(P, VP, pose, 0.3, 0.0, 0.0, pp[None], pv[None]) is None
    # missing detections are no one
    assert evade.fault_guard(P, VP, pose, 0.3, 0.0, 0.0, np.full((1, 2), np.nan),
                             np.zeros((1, 2))) is None


def test_brakes_as_far_as_it_can_when_nothing_avoids_the_fault():
    # a person appears just ahead, closing fast; the chair cannot stop within the step
    # (v_floor): the guard picks the command closing slowest, at the speed floor
    pose = np.array([0.0, 0.0, 0.0])
    pp, pv = np.array([1.05, 0.0]), np.array([-1.5, 0.0])
    out = evade.fault_guard(P, VP, pose, 0.6, 0.0, 0.35, pp[None], pv[None])
    assert out is not None and math.isclose(out[0], 0.35)
    cands = [(0.35, 0.0), (0.6, 0.0), (0.45, 0.3)]
    speeds = [_first_contact_speed(pose, a, b, pp, pv) for a, b in cands]
    got = _first_contact_speed(pose, *out, pp, pv)
    assert got <= min(s for s in speeds if s is not None) + 1e-3


def test_replayed_walker_strikes_a_chair_that_no_longer_turns_into_them():
    """ethucy seed 20079 (univ_students001 across+, a tuning seed): in the thick of the
    crowd the chair, turning left at 0.4 m/s, swung its rear-right side into a walker
    (at fault, 0.05 m/s); with the fault guard the walker strikes it (struck). Recorded
    at the thesis's price of the soft gap (``personal_gap_weight`` = ``s_p``), the
    evasion's full-step samples (``evade_jerk`` 0), the hard density count
    (``density_band`` 0), everyone passed on their own (``passing_group_gap`` 0;
    with standing groups the chair is struck without the guard too) and a new threat's
    whole gap at once (``threat_gap_ramp`` 0)."""
    from hawheel_core.bench.episode import run_episode
    from hawheel_core.bench.scenes import make_scene

    scene = make_scene("ethucy", 20079)

    def faults(on: bool) -> list[str]:
        mpc = replace(scene.world.mpc, time_limit=10.0, fault_guard=on, evade_jerk=0.0,
                      density_band=0.0, passing_group_gap=0.0, threat_gap_ramp=0.0,
                      **EARLIER_GAP)
        mpc = replace(mpc, personal_gap_weight=mpc.s_p)
        ep = run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc")
        return [str(c.fault) for c in ep.trace.contacts]

    assert faults(False) == ["at_fault"]
    assert "at_fault" not in faults(True)


def test_squeezed_between_two_the_guard_judges_every_contact_not_the_first():
    """A walker already touching the chair's front walks on into it while the chair
    backs off at 0.3 m/s towards a person standing just behind: the first contact (the
    walker's) closes at less than nothing, the second (backing into the one behind) at
    0.3 m/s. The closing speed judged is the larger (brute force per person, both
    backends), so the guard slows the backing instead of letting it drive into them
    (ethucy 60074: the chair turning at 0.07 m/s swung a corner into a second walker at
    0.11 m/s while the first struck it)."""
    front, rear = VP.footprint_offset + VP.length / 2.0, VP.footprint_offset - VP.length / 2.0
    pp = np.array([[front + BODY_RADIUS_M - 0.02, 0.0], [rear - BODY_RADIUS_M - 0.04, 0.0]])
    pv = np.array([[-0.3, 0.0], [0.0, 0.0]])
    pose, v, w = np.zeros(3), -0.3, 0.0
    r = BODY_RADIUS_M + evade.FAULT_GROW_M
    alone = [_first_contact_speed(pose, v, w, pp[i], pv[i]) for i in range(2)]
    assert alone[0] < 0.0 < evade.FAULT_SPEED < alone[1]
    for python in (True, False):
        closing, first = evade._first_contacts(pose, np.array([v]), np.array([w]), VP, P.tau,
                                               pp, pv, r, python=python)
        assert closing[0] == pytest.approx(max(alone), abs=0.02)
        assert first[0] == 0  # the walker in front touches from the first sample
        cmd = evade.fault_guard(P, VP, pose, v, w, -0.1, pp, pv, python=python)
        assert cmd is not None and cmd[0] > v  # backs off slower (or not at all)
        after = _first_contact_speed(pose, *cmd, pp[1], pv[1])
        assert after is None or after <= evade.FAULT_SPEED
