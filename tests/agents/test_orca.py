"""ORCA crowd wrapper: goals reached, no collisions between agents, the chair avoided."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.agents.orca import OrcaCrowd, pref_velocity


def _run(crowd: OrcaCrowd, steps: int, robot_xy=(50.0, 50.0), robot_vel=(0.0, 0.0)):
    return np.array([crowd.step(np.asarray(robot_xy, float), np.asarray(robot_vel, float))[0]
                     for _ in range(steps)])


def test_pref_velocity_never_overshoots() -> None:
    pos = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    goal = np.array([[10.0, 0.0], [0.1, 0.0], [0.01, 0.0]])
    v = pref_velocity(pos, goal, np.ones(3), 0.2, 0.05)
    np.testing.assert_allclose(v, [[1.0, 0.0], [0.5, 0.0], [0.0, 0.0]])


def test_agents_reach_goals_without_collisions() -> None:
    # an exactly symmetric circle deadlocks ORCA: perturb it
    rng = np.random.default_rng(3)
    ang = np.linspace(0, 2 * np.pi, 6, endpoint=False) + rng.uniform(-0.2, 0.2, 6)
    pos = 4.0 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    crowd = OrcaCrowd(pos, np.zeros((6, 2)), -pos, 0.2, see_robot=False)
    traj = _run(crowd, 200)
    assert np.all(np.linalg.norm(traj[-1] + pos, axis=1) < 0.1)
    d = np.linalg.norm(traj[:, :, None] - traj[:, None, :], axis=3)
    d[:, np.arange(6), np.arange(6)] = np.inf
    assert d.min() > 2 * 0.3 - 0.02  # ORCA keeps the discs apart


def test_seeing_humans_avoid_a_standing_chair() -> None:
    pos = np.array([[0.0, 0.05]])
    goal = np.array([[8.0, 0.05]])
    d = {}
    for see in (True, False):
        crowd = OrcaCrowd(pos, np.zeros((1, 2)), goal, 0.2, see_robot=see, robot_radius=0.6)
        traj = _run(crowd, 80, robot_xy=(4.0, 0.0))
        d[see] = np.linalg.norm(traj[:, 0] - np.array([4.0, 0.0]), axis=1).min()
        assert np.linalg.norm(traj[-1, 0] - goal[0]) < 0.1
    assert d[False] < 0.2
    assert d[True] > 0.6 + 0.3 - 0.02


def test_walls_are_never_crossed() -> None:
    wall = np.array([[3.0, -2.0], [3.5, -2.0], [3.5, 2.0], [3.0, 2.0]])  # clockwise is fixed up
    crowd = OrcaCrowd(np.array([[0.0, 0.0]]), np.zeros((1, 2)), np.array([[6.0, 0.0]]), 0.2,
                      walls=(wall[::-1],), see_robot=False)
    traj = _run(crowd, 150)
    inside = (traj[:, 0, 0] > 3.0 - 0.3) & (traj[:, 0, 0] < 3.5 + 0.3) & (
        np.abs(traj[:, 0, 1]) < 2.0)
    assert not inside.any()
    assert traj[-1, 0, 0] < 3.0 - 0.3 + 0.02  # ORCA has no global plan: it waits at the wall


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="goals"):
        OrcaCrowd(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((1, 2)), 0.2)
    with pytest.raises(ValueError, match="v_pref"):
        OrcaCrowd(np.zeros((1, 2)), np.zeros((1, 2)), np.ones((1, 2)), 0.2, v_pref=0.0)
