"""Social-force crowd wrapper: goals reached, the chair avoided, no logging side effects."""

from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from hawheel_core.agents.social_force import SocialForceCrowd, import_pysocialforce


def _run(crowd: SocialForceCrowd, steps: int, robot_xy=(50.0, 50.0), robot_vel=(0.0, 0.0)):
    traj = []
    for _ in range(steps):
        p, _ = crowd.step(np.asarray(robot_xy, float), np.asarray(robot_vel, float))
        traj.append(p)
    return np.array(traj)


def test_import_leaves_logging_and_cwd_alone(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    level = logging.getLogger().level
    handlers = list(logging.getLogger().handlers)
    import_pysocialforce()
    assert logging.getLogger().level == level
    assert logging.getLogger().handlers == handlers
    assert not os.path.exists(tmp_path / "file.log")


def test_agents_reach_goals_without_chair() -> None:
    pos = np.array([[0.0, 0.0], [6.0, 0.3], [3.0, -3.0], [3.0, 3.0]])
    goals = np.array([[6.0, 0.0], [0.0, 0.0], [3.0, 3.0], [3.0, -3.0]])
    crowd = SocialForceCrowd(pos, np.zeros((4, 2)), goals, 0.2, see_robot=False)
    traj = _run(crowd, 150)
    # pysocialforce stops an agent within 0.5 m of its goal
    assert np.all(np.linalg.norm(traj[-1] - goals, axis=1) < 0.55)
    speeds = np.linalg.norm(np.diff(traj, axis=0), axis=2) / 0.2
    assert speeds.max() <= 1.3 + 1e-6  # 1.3 x the 1 m/s default desired speed


def test_speed_follows_v_pref() -> None:
    crowd = SocialForceCrowd(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[20.0, 0.0]]), 0.1,
                             see_robot=False, v_pref=0.8)
    traj = _run(crowd, 60)
    v = np.linalg.norm(traj[-1] - traj[-2]) / 0.1
    assert v == pytest.approx(0.8, abs=0.02)


def test_seeing_humans_keep_off_a_standing_chair() -> None:
    pos = np.array([[0.0, 0.05]])
    goals = np.array([[8.0, 0.05]])
    chair = (4.0, 0.0)
    d = {}
    for see in (True, False):
        crowd = SocialForceCrowd(pos, np.array([[1.0, 0.0]]), goals, 0.2, see_robot=see,
                                 robot_radius=0.6)
        traj = _run(crowd, 80, robot_xy=chair)
        d[see] = np.linalg.norm(traj[:, 0] - np.array(chair), axis=1).min()
    assert d[False] < 0.2  # walks straight through
    assert d[True] > 0.6  # keeps off the chair's body


def test_walls_are_respected() -> None:
    wall = np.array([[-1.0, 0.5], [9.0, 0.5], [9.0, 0.8], [-1.0, 0.8]])
    crowd = SocialForceCrowd(np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]),
                             np.array([[8.0, 1.5]]), 0.2, walls=(wall,), see_robot=False)
    traj = _run(crowd, 60)
    assert traj[:, 0, 1].max() < 0.5


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="velocities"):
        SocialForceCrowd(np.zeros((2, 2)), np.zeros((3, 2)), np.zeros((2, 2)), 0.2)
    with pytest.raises(ValueError, match="dt"):
        SocialForceCrowd(np.zeros((1, 2)), np.zeros((1, 2)), np.ones((1, 2)), 0.0)
