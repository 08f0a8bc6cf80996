"""mpc.passing: the low-passed relative-motion frame and the committed side's room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hawheel_core.mpc import passing as mpass


def test_smooth_frame_blends_and_takes_a_reversal_as_it_is():
    st = mpass.PassingState()
    e0 = np.array([1.0, 0.0])
    np.testing.assert_allclose(mpass.smooth_frame(st, 3, e0), e0)  # first: the raw frame
    e1 = np.array([0.0, 1.0])
    got = mpass.smooth_frame(st, 3, e1)
    want = e0 + mpass.FRAME_BLEND * (e1 - e0)
    np.testing.assert_allclose(got, want / np.linalg.norm(want))
    assert np.linalg.norm(got) == pytest.approx(1.0)
    # A swing back and forth between two raw frames 60 degrees apart (the candidate
    # executed last alternating) leaves the frame swinging by far less.
    a = np.array([math.cos(0.0), math.sin(0.0)])
    b = np.array([math.cos(math.pi / 3), math.sin(math.pi / 3)])
    st = mpass.PassingState()
    ang = [math.atan2(*mpass.smooth_frame(st, 1, a if k % 2 else b)[::-1]) for k in range(40)]
    assert max(ang[20:]) - min(ang[20:]) < 0.3 * math.pi / 3
    # More than 90 degrees: no blend of opposite directions.
    np.testing.assert_allclose(mpass.smooth_frame(st, 1, -a), -a)


def test_a_committed_side_keeps_its_room_within_the_hysteresis():
    # A person at the origin walking along +x (frame +x), a wall along y = 1.0 above them:
    # the left point (0.8 m up) is 0.2 m from the wall, the right one far from it.
    centre = np.zeros((3, 2))
    e_l = np.array([1.0, 0.0])
    segs = np.array([[[-5.0, 1.0], [5.0, 1.0]]])
    room = 0.2 + mpass.OPEN_HYSTERESIS_M / 2
    assert mpass.open_sides(centre, e_l, segs, 0.8, room) == [mpass.RIGHT]
    assert mpass.open_sides(centre, e_l, segs, 0.8, room, keep=mpass.LEFT) == [
        mpass.LEFT, mpass.RIGHT]
    assert mpass.open_sides(centre, e_l, segs, 0.8, room, keep=mpass.RIGHT) == [mpass.RIGHT]
    tight = 0.2 + mpass.OPEN_HYSTERESIS_M + 0.05
    assert mpass.open_sides(centre, e_l, segs, 0.8, tight, keep=mpass.LEFT) == [mpass.RIGHT]


def test_a_slow_chair_frames_a_standing_person_by_where_it_is_asked_to_go():
    """With the chair at rest or turning on the spot (its predicted velocity's mean under
    ``FRAME_MIN_MPS``) the frame is P -> aim, whatever the chair's own small motion; the
    line of sight without an aim; a moving chair's frame is its relative motion."""
    xi0, centre = np.array([0.0, 0.0]), np.array([[1.0, 1.0]])
    aim = np.array([3.0, 0.0])
    still = np.zeros((21, 2))
    turning = 0.2 * np.stack([np.cos(np.linspace(0, 2 * np.pi, 21)),
                              np.sin(np.linspace(0, 2 * np.pi, 21))], axis=1)  # P circling
    for rvel in (still, turning, -0.5 * turning):
        np.testing.assert_allclose(mpass.relative_frame(centre, np.zeros(2), rvel, xi0, aim),
                                   [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(mpass.relative_frame(centre, np.zeros(2), still, xi0),
                               np.array([1.0, 1.0]) / math.sqrt(2.0))  # the line of sight
    np.testing.assert_allclose(  # an aim at P itself gives no direction
        mpass.relative_frame(centre, np.zeros(2), still, xi0, xi0 + 0.05),
        np.array([1.0, 1.0]) / math.sqrt(2.0))
    moving = np.tile([0.0, 0.5], (21, 1))
    np.testing.assert_allclose(mpass.relative_frame(centre, np.zeros(2), moving, xi0, aim),
                               [0.0, 1.0])
