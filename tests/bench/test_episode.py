"""Episode loop and baseline policies: limits, goals, collisions, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.agents.robot import OrcaPolicy, StraightLinePolicy, limit_command
from hawheel_core.bench.episode import Outcome, run_episode
from hawheel_core.bench.scenes import circle_crossing, make_scene
from hawheel_core.params import VehicleParams
from hawheel_core.trace import ContactKind, Fault
from hawheel_core.world import PedestrianSpec


def test_limit_command() -> None:
    u = limit_command(np.array([1.0, 0.0]), np.zeros(2), 0.7, 0.07)
    np.testing.assert_allclose(u, [0.07, 0.0])
    u = limit_command(np.array([0.0, 2.0]), np.array([0.0, 0.68]), 0.7, 0.07)
    np.testing.assert_allclose(u, [0.0, 0.7])


def test_footprint_gap_and_wall_hits() -> None:
    vp = VehicleParams(length=1.05, width=0.66, footprint_offset=0.0)
    pose = np.array([1.0, 1.0, np.pi / 2])
    pts = np.array([[1.0, 2.0], [2.0, 1.0], [1.1, 1.2]])
    np.testing.assert_allclose(collision.point_footprint_distance(pose, vp, pts),
                               [1.0 - 0.525, 1.0 - 0.33, 0.0])
    wall = np.array([[1.3, 0.0], [1.5, 0.0], [1.5, 3.0], [1.3, 3.0]])
    assert collision.footprint_hits_polygon(pose, vp, wall)  # side at x = 1.33 > 1.3
    assert not collision.footprint_hits_polygon(pose, vp, wall + [0.05, 0.0])


def _limits_hold(ep, v_max=0.7, dv=0.35 * 0.2) -> None:
    u = ep.trace.u
    assert np.all(np.linalg.norm(u, axis=1) <= v_max + 1e-9)
    assert np.all(np.linalg.norm(np.diff(u, axis=0), axis=1) <= dv + 1e-9)


@pytest.mark.parametrize("planner", ["straight", "orca", "sf"])
def test_baselines_reach_the_goal_alone_within_limits(planner: str) -> None:
    s = make_scene("circle", 0)
    s = replace(s, world=replace(s.world, pedestrians=()), human_goals=np.zeros((0, 2)),
                human_v_pref=np.zeros(0))
    ep = run_episode(s, planner)
    assert ep.outcome == "success"
    # 8 m at 0.7 m/s after accelerating at 0.35 m/s^2 (1 s): 8 / 0.7 + 1 = 12.4 s at best
    assert 11.4 <= ep.end_t <= 14.0
    _limits_hold(ep)


def test_straight_line_collides_with_blind_humans() -> None:
    outcomes = [run_episode(make_scene("circle_blind", s), "straight").outcome
                for s in range(10)]
    assert outcomes.count("collision") >= 5  # the benchmark can fail


def test_head_on_blind_human_is_a_collision_for_straight_and_not_for_orca() -> None:
    s = circle_crossing(0, n=1, see_robot=False)
    ped = PedestrianSpec(id="h0", position=np.array([0.05, 4.0]), velocity=np.zeros(2),
                         behaviour="orca", goal=np.array([0.05, -4.0]), sees_chair=False)
    s = replace(s, world=replace(s.world, pedestrians=(ped,)),
                human_goals=np.array([[0.05, -4.0]]), goal=np.array([0.0, 5.5]))
    ep = run_episode(s, "straight")
    assert ep.outcome is Outcome.COLLISION
    (c,) = ep.trace.contacts
    assert (c.kind, c.name) == (ContactKind.PEDESTRIAN, "h0")
    assert c.fault is Fault.AT_FAULT  # head on at speed: both close in
    assert c.chair_speed > 0.3 and c.other_speed > 0.3
    assert "collision with pedestrian h0" in ep.trace.events[-2].text  # then "stopped"
    assert ep.trace.t[-1] == pytest.approx(ep.end_t)
    assert run_episode(s, "orca").outcome == "success"


def test_episodes_are_deterministic() -> None:
    s = make_scene("square", 3)
    a, b = run_episode(s, "orca"), run_episode(s, "orca")
    np.testing.assert_array_equal(a.trace.pose, b.trace.pose)
    np.testing.assert_array_equal(a.trace.ped_pos, b.trace.ped_pos)


def test_replay_pedestrians_follow_their_tracks() -> None:
    s = make_scene("ethucy", 4)
    ep = run_episode(replace(s, time_limit=2.0), "straight")
    p = s.world.pedestrians[0]
    k = len(ep.trace.t) - 1 if ep.outcome != "collision" else len(ep.trace.t) - 2
    t = ep.trace.t[k]
    if p.track.t[0] <= t <= p.track.t[-1]:
        x = np.interp(t, p.track.t, p.track.xy[:, 0])
        assert ep.trace.ped_pos[k, 0, 0] == pytest.approx(x)


def test_orca_policy_avoids_a_standing_person() -> None:
    pol = OrcaPolicy(np.array([6.0, 0.0]), 0.7, 0.35, 0.2, 0.62)
    straight = StraightLinePolicy(np.array([6.0, 0.0]), 0.7, 0.35, 0.2)
    p, u = np.zeros(2), np.array([0.7, 0.0])
    ped = np.array([[1.2, 0.05]])
    uo = pol.act(p, u, ped, np.zeros((1, 2)))
    us = straight.act(p, u, ped, np.zeros((1, 2)))
    assert us[1] == 0.0 and abs(uo[1]) > 0.0  # only ORCA turns away


def test_unknown_planner_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown planner"):
        run_episode(make_scene("circle", 0), "teleport")
