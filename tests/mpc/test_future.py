"""A predictor plug-in's people future (``Obstacles.ped_future``): the QP's boxes, the
reach filter and the evasion follow it instead of constant velocity."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hawheel_core.mpc import predict as mpredict
from hawheel_core.mpc.controller import Obstacles, controller_step, make_controller
from hawheel_core.mpc.reach import path_reach_times, reach_times
from hawheel_core.params import MpcParams, VehicleParams

P, VP = replace(MpcParams(), time_limit=1e3), VehicleParams()
N, TAU = P.horizon, P.tau


def test_path_reach_times_brackets_the_exact_reach_of_constant_velocity_paths() -> None:
    """Sampled constant-velocity paths: never a reach the exact one denies, and for
    people slower than the reach's growth (once in, they stay in) the first sample at
    or after the exact time."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(-6, 6, (400, 2))
    vel = rng.uniform(-0.7, 0.7, (400, 2))
    c0, a, b, T = np.array([0.3, -0.2]), 0.9, 0.8, N * TAU
    exact = reach_times(pos, vel, c0, T, a, b)
    paths = pos[:, None, :] + TAU * np.arange(N + 1)[None, :, None] * vel[:, None, :]
    got = path_reach_times(paths, c0, TAU, a, b)
    assert np.all(np.isinf(got[np.isinf(exact)]))
    slow = np.isfinite(exact) & (np.hypot(*vel.T) < b)
    assert slow.sum() > 20
    assert np.all(got[slow] >= exact[slow] - 1e-9)
    assert np.all(got[slow] <= exact[slow] + TAU + 1e-9)


def test_with_centres_keeps_the_constant_velocity_where_the_future_is_missing() -> None:
    pred = mpredict.predict(np.array([[1.0, 2.0]]), np.array([[0.5, 0.0]]), 4, 0.5, 0.0)
    fut = np.full((1, 5, 2), np.nan)
    fut[0, :3] = [[1.0, 2.0], [1.0, 2.5], [1.0, 3.0]]
    got = mpredict.with_centres(pred, fut)
    np.testing.assert_allclose(got.centres[0, :3], fut[0, :3])
    np.testing.assert_allclose(got.centres[0, 3:], [[1.75, 2.0], [2.0, 2.0]])


def _plan(walker: np.ndarray, future: bool) -> np.ndarray:
    """P's plan (N+1, 2) of one step from rest at the origin towards (6, 0), the person
    reported standing at ``walker[0]``, told their future ``walker`` (N+1, 2) or not."""
    ws = make_controller(P, VP, np.array([[6.0, 0.0, np.nan]]))
    extra = {"ped_future": walker[None]} if future else {}
    obs = Obstacles(ped_pos=walker[:1], ped_vel=np.zeros((1, 2)), **extra)
    return controller_step(ws, np.zeros(3), 0.0, obs).predicted


def test_the_plan_keeps_clear_of_the_recorded_future_not_the_standing_person() -> None:
    """A person reported standing 1.6 m beside the chair's line walks onto it (0.8 m/s)
    and stays: told that future, P's plan keeps its distance from them at every step;
    on constant velocity it runs through where they will stand."""
    t = TAU * np.arange(N + 1)
    walker = np.stack([np.full_like(t, 1.5), np.maximum(1.6 - 0.8 * t, 0.0)], axis=1)
    told = np.hypot(*(_plan(walker, True) - walker).T)
    blind = np.hypot(*(_plan(walker, False) - walker).T)
    assert told.min() >= P.ped_radius + P.ped_margin + VP.width / 2.0
    assert blind.min() < P.ped_radius  # through their box (0.13 m from its centre)


def test_a_future_of_people_out_of_range_enters_no_row() -> None:
    """Nobody within range (the reach filter gets no candidates): the step runs, as
    without the future."""
    assert path_reach_times(np.zeros((0, N + 1, 2)), np.zeros(2), TAU, 1.0, 1.0).shape == (0,)
    far = np.tile([[40.0, 0.0]], (N + 1, 1))
    assert np.isfinite(_plan(far, True)).all()
    np.testing.assert_allclose(_plan(far, True), _plan(far, False))
