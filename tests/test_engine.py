"""The one engine: saved benchmark scenes replay to the same trace, non-convex walls,
constant-velocity people at walls, at-fault / struck contact labels."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from hawheel_core import collision, sim
from hawheel_core.agents.people import walk_with_walls
from hawheel_core.bench.episode import Outcome, episode_world, run_episode
from hawheel_core.bench.runner import save_scene
from hawheel_core.bench.scenes import make_scene
from hawheel_core.metrics import compute_metrics
from hawheel_core.params import BODY_RADIUS_M, MpcParams, SimParams, VehicleParams
from hawheel_core.scenario import load_world
from hawheel_core.trace import ContactKind, Fault
from hawheel_core.world import MapSpec, PedestrianSpec, ReplayTrack, RobotSpec, World
from tests.test_sim import STANDIN, _make

_ARRAYS = ("t", "pose", "speed", "omega", "u", "u_applied", "ped_pos", "ped_vel", "status")


def _same_trace(a, b) -> None:
    for name in _ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.contacts == b.contacts and a.reached == b.reached
    assert [e.text for e in a.events] == [e.text for e in b.events]


@pytest.mark.parametrize(("suite", "seed", "planner", "limit"), [
    ("circle_blind", 0, "straight", None),   # a collision (blind ORCA humans)
    ("corridor", 0, "orca", 12.0),           # walls, social-force humans
    ("ethucy", 4, "sf", 6.0),                # replayed tracks, written inline
    ("circle", 2, "mpc", 3.0),               # the MPC
])
def test_saved_bench_scene_runs_to_the_same_trace(tmp_path, suite, seed, planner, limit):
    scene = make_scene(suite, seed)
    if limit is not None:
        scene = replace(scene, time_limit=limit)
    ep = run_episode(scene, planner)
    path = save_scene(scene, planner, tmp_path)
    world = load_world(path)
    assert world.sim.chair == planner and world.sim.stop_on_collision
    tr = sim.simulate(world, np.random.default_rng(world.seed))
    _same_trace(ep.trace, tr)
    if suite == "circle_blind":
        assert ep.outcome is Outcome.COLLISION


def test_hawheel_run_of_a_saved_scene_reports_the_episode(tmp_path, capsys):
    import json

    from hawheel_core.cli import main

    scene = make_scene("circle_blind", 0)
    ep = run_episode(scene, "straight")
    path = save_scene(scene, "straight", tmp_path)
    assert main(["run", path, "-q"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["collision"] and out["collisions"] == len(ep.trace.contacts) == 1
    assert out["steps"] == len(ep.trace.t)
    assert out["contacts"][0]["with"] == ep.trace.contacts[0].name


# --- non-convex walls ---------------------------------------------------------------

#: An L-shaped (non-convex) wall: its notch is the square [1, 3] x [1, 3].
L_WALL = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 1.0], [1.0, 3.0], [0.0, 3.0]])
VP = VehicleParams()


def test_non_convex_wall_is_a_contact_in_every_path():
    geom = collision.Geometry.of((L_WALL,))
    inside_notch = np.array([2.2, 2.2, 0.0])     # in the convex hull, touching nothing
    touching = np.array([1.5, 1.5, np.pi / 4])   # front corner in the L's inner corner
    assert not geom.contacts_at(inside_notch, VP, np.zeros((0, 2)))
    assert [h.kind for h in geom.contacts_at(touching, VP, np.zeros((0, 2)))] == [
        ContactKind.WALL]
    big = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    inside = collision.Geometry.of((big,)).contacts_at(np.zeros(3), VP, np.zeros((0, 2)))
    assert len(inside) == 1  # the footprint wholly inside a wall polygon: no edge crosses
    segs = collision.Geometry.of((L_WALL,)).segments
    assert collision.footprint_wall_clearance(touching, VP, segs, (L_WALL,)) == 0.0
    assert collision.footprint_wall_clearance(inside_notch, VP, segs, (L_WALL,)) > 0.0


def _notch_world(chair: str) -> World:
    # the chair starts in the notch and drives into the L's inner corner
    return World(name="notch", seed=0,
                 map=MapSpec(bounds=np.array([[-1.0, -1.0], [6.0, 6.0]]), walls=(L_WALL,)),
                 robot=RobotSpec(pose=np.array([2.6, 2.6, -3 * np.pi / 4])),
                 goals=(np.array([1.0, 1.0]),),
                 sim=SimParams(duration=10.0, lidar=False, stop_on_collision=True,
                               chair=chair))


def test_non_convex_wall_contact_in_sim_metrics_and_bench():
    w = _notch_world("straight")
    tr = sim.simulate(w, np.random.default_rng(0))
    assert [c.kind for c in tr.contacts] == [ContactKind.WALL]
    assert tr.contacts[0].fault is Fault.AT_FAULT
    m = compute_metrics(tr, w)
    assert m["collisions"] == 1 and m["min_wall_distance_m"] == 0.0
    # the metrics' own geometric check finds it without the loop's contacts
    assert compute_metrics(replace(tr, contacts=()), w)["collisions"] == 1
    scene = replace(make_scene("circle", 0), world=w, goal=np.array([1.0, 1.0]),
                    human_goals=np.zeros((0, 2)), human_v_pref=np.zeros(0), time_limit=10.0)
    assert run_episode(scene, "straight").outcome is Outcome.COLLISION


# --- constant-velocity people and walls --------------------------------------------

def test_constant_velocity_person_stops_and_slides_at_a_wall():
    seg = np.array([[[2.0, -5.0], [2.0, 5.0]]])
    # head on: stops one body radius before the wall
    q = walk_with_walls(np.array([1.0, 0.0]), np.array([3.0, 0.0]), seg)
    assert q[0] == pytest.approx(2.0 - BODY_RADIUS_M, abs=2e-3) and q[1] == 0.0
    # at 45 degrees: meets the wall at y = 0.75 after 3/8 of the step, the rest of the
    # step's motion along the wall (5/8 of 2 m) slides it on to y = 2
    q = walk_with_walls(np.array([1.0, 0.0]), np.array([2.0, 2.0]), seg)
    assert q[0] < 2.0 - BODY_RADIUS_M + 1e-9 and q[1] == pytest.approx(2.0, abs=2e-3)
    # in the closed loop: a person walking at a room's wall never leaves the room
    room = np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]])
    walls = tuple(np.array([room[i], room[(i + 1) % 4]]) for i in range(4))
    w = World(name="room", seed=0, map=MapSpec(bounds=np.array([[-1.0, -1.0], [7.0, 5.0]]),
                                               walls=walls),
              robot=RobotSpec(pose=np.array([1.0, 1.0, 0.0])), goals=(np.array([1.5, 1.0]),),
              pedestrians=(PedestrianSpec(id="p", position=np.array([4.0, 3.0]),
                                          velocity=np.array([1.0, 0.6])),),
              sim=SimParams(duration=8.0, lidar=False))
    backend = SimpleNamespace(**{**vars(STANDIN),
                                 "make_controller": lambda mp, vp, wp: _make(mp, vp, wp, 0.0)})
    tr = sim.simulate(w, np.random.default_rng(0), controller=backend)
    p = tr.ped_pos[:, 0]
    assert np.all(p[:, 0] <= 6.0 - BODY_RADIUS_M + 1e-9)
    assert np.all(p[:, 1] <= 4.0 - BODY_RADIUS_M + 1e-9)
    assert p[-1] == pytest.approx([6.0 - BODY_RADIUS_M, 4.0 - BODY_RADIUS_M], abs=5e-3)


# --- who ran into whom --------------------------------------------------------------

def _meeting(ped_vel: np.ndarray, gain: float) -> tuple:
    ped = PedestrianSpec(id="p", position=np.array([4.0, 1.0]), velocity=ped_vel)
    w = World(name="meet", seed=0, map=MapSpec(bounds=np.array([[0.0, 0.0], [10.0, 10.0]])),
              robot=RobotSpec(pose=np.array([1.0, 1.0, 0.0])), goals=(np.array([8.0, 1.0]),),
              pedestrians=(ped,), sim=SimParams(duration=8.0, lidar=False))
    backend = SimpleNamespace(**{**vars(STANDIN),
                                 "make_controller": lambda mp, vp, wp: _make(mp, vp, wp, gain)})
    return sim.simulate(w, np.random.default_rng(0), controller=backend).contacts


def test_person_walking_into_a_stopped_chair_is_struck():
    (c,) = _meeting(np.array([-0.8, 0.0]), gain=0.0)
    assert c.fault is Fault.STRUCK and c.chair_speed == 0.0 and c.other_speed > 0.7


def test_chair_driving_into_a_standing_person_is_at_fault():
    (c,) = _meeting(np.zeros(2), gain=1.0)
    assert c.fault is Fault.AT_FAULT and c.chair_speed > collision.FAULT_SPEED


def test_episode_world_carries_the_human_model():
    w = episode_world(replace(make_scene("circle", 3), see_robot=False), "orca")
    assert {p.behaviour for p in w.pedestrians} == {"orca"}
    assert not any(p.sees_chair for p in w.pedestrians)
    w = episode_world(make_scene("doorway", 3), "mpc")
    assert {p.behaviour for p in w.pedestrians} == {"social_force"}
    assert w.sim.goal_radius == 0.3 and w.sim.chair == "mpc"


# --- people who appear beside the chair (passive motion safety) ---------------------

#: The step at which the appearing person is first in the loop's world, and its time [s].
_K_APPEAR = 16
_T_APPEAR = _K_APPEAR * 0.2


def _ahead_world(chair: str, pedestrians: tuple = (), speed: float = 0.6) -> World:
    return World(name="appear", seed=0,
                 map=MapSpec(bounds=np.array([[0.0, -5.0], [20.0, 5.0]])),
                 robot=RobotSpec(pose=np.array([1.0, 0.0, 0.0]), speed=speed),
                 goals=(np.array([15.0, 0.0]),), pedestrians=pedestrians,
                 sim=SimParams(duration=_T_APPEAR + 1.0, lidar=False,
                               stop_on_collision=True, chair=chair, goal_radius=0.3))


def _nose_track(pose: np.ndarray, begins: float, vel: np.ndarray | None = None
                ) -> PedestrianSpec:
    """A recorded person standing (or walking at ``vel``) 2 cm ahead of the chair's nose
    at ``_T_APPEAR`` (``pose``: the chair's pose then), their track beginning at ``begins``."""
    vp = VehicleParams()
    head = np.array([np.cos(pose[2]), np.sin(pose[2])])
    q = pose[:2] + head * (vp.length / 2 + vp.footprint_offset + BODY_RADIUS_M + 0.02)
    vel = np.zeros(2) if vel is None else vel
    t = np.array([begins, _T_APPEAR, _T_APPEAR + 2.0])
    xy = q + (t - _T_APPEAR)[:, None] * vel
    return PedestrianSpec(id="w", position=xy[0], velocity=vel, behaviour="replay",
                          track=ReplayTrack(t=t, xy=xy))


def _appearing_contact(chair: str, lead_s: float, backend=None):
    """The contact of ``chair`` with a person whose track begins ``lead_s`` before
    ``_T_APPEAR`` just ahead of where the chair is then (found by a run without them:
    nobody is in the world before, so the chair drives the same)."""
    alone = sim.simulate(_ahead_world(chair), np.random.default_rng(0), controller=backend)
    assert len(alone.t) > _K_APPEAR and not alone.contacts
    pose = alone.pose[_K_APPEAR]
    w = _ahead_world(chair, (_nose_track(pose, _T_APPEAR - lead_s),))
    tr = sim.simulate(w, np.random.default_rng(0), controller=backend)
    np.testing.assert_allclose(tr.pose[: _K_APPEAR + 1], alone.pose[: _K_APPEAR + 1])
    assert len(tr.contacts) == 1
    return tr.contacts[0]


@pytest.mark.parametrize("chair", sim.CHAIRS)
def test_person_appearing_at_the_moving_chairs_nose_is_unseen_for_every_planner(chair):
    # the track begins 0.05 s before the step the loop first has them, 2 cm ahead of the
    # nose: no chair can stop in one step (stopping time 0.2 s + v / 1.5 m/s^2)
    c = _appearing_contact(chair, 0.05)
    assert c.kind is ContactKind.PEDESTRIAN and c.chair_speed > collision.FAULT_SPEED
    assert 0.0 < c.present_s <= 0.2 + 1e-9
    assert c.present_s < collision.stopping_time(c.chair_speed, MpcParams())
    assert c.fault is Fault.UNSEEN


def test_same_person_present_three_seconds_before_is_at_fault():
    # the blind straight-line chair drives into the same standing person, whose track
    # now begins 3 s earlier: time enough to stop
    c = _appearing_contact("straight", 3.0)
    assert c.present_s == pytest.approx(3.0 + 0.05, abs=0.2)
    assert c.fault is Fault.AT_FAULT


def test_person_appearing_and_walking_into_a_chair_at_rest_is_struck():
    w0 = _ahead_world("mpc", speed=0.0)
    pose = np.asarray(w0.robot.pose, float)
    w = replace(w0, pedestrians=(_nose_track(pose, _T_APPEAR - 0.05, np.array([-0.8, 0.0])),))
    backend = SimpleNamespace(**{**vars(STANDIN),
                                 "make_controller": lambda mp, vp, wp: _make(mp, vp, wp, 0.0)})
    (c,) = sim.simulate(w, np.random.default_rng(0), controller=backend).contacts
    assert c.present_s <= 0.2 + 1e-9 and c.chair_speed == 0.0
    assert c.fault is Fault.STRUCK
