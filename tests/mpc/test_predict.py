"""``mpc.predict``: constant-velocity centres and growing radii as the evasion takes them,
the observed mean velocity from the history alone (no look at the future), and the
blend between it and the detector's."""

from __future__ import annotations

import numpy as np

from hawheel_core.mpc import predict as mp
from hawheel_core.params import BODY_RADIUS_M, MpcParams


def test_centres_and_radii_over_the_horizon():
    pos = np.array([[1.0, 2.0], [-3.0, 0.5]])
    vel = np.array([[0.5, 0.0], [0.0, -1.0]])
    pr = mp.predict(pos, vel, 20, 0.2, 0.15)
    assert pr.centres.shape == (2, 21, 2) and pr.radius.shape == (21,)
    np.testing.assert_allclose(pr.centres[0, 10], [2.0, 2.0])
    np.testing.assert_allclose(pr.centres[1, 20], [-3.0, -3.5])
    np.testing.assert_allclose(pr.radius[[0, 20]], [BODY_RADIUS_M, BODY_RADIUS_M + 0.6])
    assert np.isclose(pr.growth_per_step, 0.03)


def _walk(history, xs, tau=0.2):
    for k, x in enumerate(xs):
        history.observe(k * tau, np.array([[x, 0.0], [np.nan, np.nan]]))


def test_decelerating_walker_mean_velocity_is_the_observed_one():
    # x(t) = 1.2 t - 0.5 t^2 until the stop at t = 1.2 s, then standing
    t = 0.2 * np.arange(12)
    x = np.where(t < 1.2, 1.2 * t - 0.5 * t ** 2, 0.72)
    h = mp.History(0.8)
    _walk(h, x[:5])  # up to t = 0.8 s: still walking
    v = h.mean_velocity(2)
    assert np.isclose(v[0, 0], (x[4] - x[0]) / 0.8) and np.isnan(v[1]).all()
    _walk(h := mp.History(0.8), x)  # standing for 1 s: the last 0.8 s show no motion
    np.testing.assert_allclose(h.mean_velocity(2)[0], [0.0, 0.0], atol=1e-12)


def test_curving_walker_and_the_blend():
    # a walker on a circle of radius 2 m at 1 m/s: the mean velocity over the last 0.8 s
    # is the chord's, between the detector's current heading and the past one
    om = 0.5
    h = mp.History(0.8)
    for k in range(10):
        a = om * 0.2 * k
        h.observe(0.2 * k, np.array([[2 * np.cos(a), 2 * np.sin(a)]]))
    a1, a0 = om * 1.8, om * 1.0
    chord = (np.array([np.cos(a1), np.sin(a1)]) - np.array([np.cos(a0), np.sin(a0)])) * 2 / 0.8
    np.testing.assert_allclose(h.mean_velocity(1)[0], chord)
    det = np.array([[-np.sin(a1), np.cos(a1)]])  # the current tangent
    p = MpcParams(predict_blend=0.5)
    pr = mp.predict_people(p, np.zeros((1, 2)), det, h)
    np.testing.assert_allclose(pr.velocity[0], 0.5 * det[0] + 0.5 * chord)
    # blend 0 (the thesis): the detector's alone, whatever the history says
    np.testing.assert_allclose(mp.predict_people(MpcParams(predict_blend=0.0),
                                                 np.zeros((1, 2)), det, h).velocity, det)
    # a person without history keeps the detector's velocity
    np.testing.assert_allclose(mp.blend_velocity(det, np.full((1, 2), np.nan), 0.7), det)


def test_history_follows_each_person_as_others_come_and_go():
    # the detector's arrays hold whoever is seen: A walks +x at 1 m/s, B -y at 0.5 m/s;
    # A leaves after 0.4 s (B moves to row 0), C appears in row 1 at 0.6 s
    h = mp.History(0.8)
    for k in range(5):
        t = 0.2 * k
        a, b, c = [t, 0.0], [3.0, -0.5 * t], [-2.0, 1.0 + 0.3 * (t - 0.6)]
        rows = [a, b] if t < 0.5 else [b, c] if t > 0.5 else [b]
        h.observe(t, np.array(rows))
    v = h.mean_velocity(2)
    np.testing.assert_allclose(v[0], [0.0, -0.5], atol=1e-12)  # B, over its whole history
    np.testing.assert_allclose(v[1], [0.0, 0.3], atol=1e-12)  # C, since it appeared


def test_association_gate_and_nearest_pairs():
    new = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    old = np.array([[1.1, 0.0], [0.1, 0.0], [np.nan, np.nan]])
    np.testing.assert_array_equal(mp.associate(new, old, 0.3), [1, 0, -1])
    np.testing.assert_array_equal(mp.associate(new, old, 0.05), [-1, -1, -1])
