"""``benchmarks/predict_split.py --chair search``: the receding search told the recorded
future searches over exactly that future (hand-made futures), falls back to constant
velocity when the people it sees are not the recording's, and with ``cv`` is the bench's
own ``search_mpc_strict`` episode."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from hawheel_core.agents.chairs import Seen
from hawheel_core.bench.episode import episode_world
from hawheel_core.bench.runner import Job, run_job
from hawheel_core.bench.scenes import make_scene
from hawheel_core.oracle import kernel
from hawheel_core.oracle.future import Future, people_future
from hawheel_core.oracle.receding import SearchOrMpcChair, predicted_bodies

ROOT = Path(__file__).resolve().parents[2]
TAU = 0.2


def _mod():
    if "predict_split" in sys.modules:
        return sys.modules["predict_split"]
    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("predict_split",
                                                  ROOT / "benchmarks" / "predict_split.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["predict_split"] = mod
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _future() -> Future:
    """Three people over steps 0..9: 0 walks +x at 1 m/s, 1 stands at (0, 2) and leaves
    after step 4, 2 is absent until step 3, then walks -y at 0.5 m/s and stops at step 6."""
    pos = np.full((10, 3, 2), np.nan)
    k = np.arange(10)
    pos[:, 0] = np.c_[k * TAU, np.zeros(10)]
    pos[:5, 1] = (0.0, 2.0)
    pos[3:, 2] = np.c_[np.full(7, 5.0), -np.minimum(k[3:] - 3, 3) * TAU * 0.5]
    return Future(pos=pos, tau=TAU, walls=())


def _walls() -> kernel.Bodies:
    return kernel.Bodies(np.zeros((1, 0, 2)), np.zeros((0, 2)), np.zeros(1, np.int64),
                         np.zeros((0, 0)))


def test_truth_bodies_are_the_recorded_centres_and_an_ended_track_is_far():
    m = _mod()
    fut = _future()
    ok = np.isfinite(fut.pos[2]).all(axis=1)  # people 0 and 1 are seen at step 2
    b = m.truth_bodies(fut, 2, 4, ok, 4, _walls())
    assert b.ped.shape == (5, 2, 2) and b.speed.shape == (4, 2)
    for j in range(5):
        assert np.allclose(b.ped[j, 0], ((2 + j) * TAU, 0.0))
    assert np.allclose(b.ped[:3, 1], (0.0, 2.0))  # steps 2, 3, 4: still there
    assert np.all(b.ped[3:, 1] == m.FAR_M)  # steps 5, 6: the track has ended
    assert np.allclose(b.speed[:, 0], 1.0)  # 0.2 m a step of 0.2 s
    assert np.allclose(b.speed[:, 1], 0.0)  # standing, then gone (not 1e6 / tau)


def test_truth_for_one_step_then_constant_velocity():
    m = _mod()
    fut = _future()
    ok = np.array([False, False, True])
    b = m.truth_bodies(fut, 4, 3, ok, 1, _walls())
    # recorded at steps 4 and 5 (-0.5 m/s in y), then on at that velocity: at step 7
    # 0.1 m farther than the recording, which stopped at step 6
    want_y = -(np.arange(4, 8) - 3) * TAU * 0.5
    assert np.allclose(b.ped[:, 0, 1], want_y) and np.allclose(b.ped[:, 0, 0], 5.0)
    assert fut.pos[7, 2, 1] == pytest.approx(want_y[3] + 0.1)
    told = m.truth_bodies(fut, 4, 3, ok, 3, _walls())
    assert np.allclose(told.ped[:, 0, 1], fut.pos[4:8, 2, 1])


def _seen(pos: np.ndarray, vel: np.ndarray, ids: np.ndarray) -> Seen:
    z = np.zeros((0, 2))
    return Seen(pos, vel, z, np.zeros(0), np.zeros(0, np.int64), (), ped_ids=ids)


def test_the_told_search_sees_the_replay_and_falls_back_on_a_stranger():
    m = _mod()
    scene = make_scene("ethucy", 3)
    fut = people_future(scene)
    chair = m.search_chair(episode_world(scene, "mpc"), fut, "truth", 0.0)
    assert isinstance(chair, m.FutureSearchChair)
    chair.k = 10
    ok = np.isfinite(fut.pos[10]).all(axis=1)
    vel = (fut.pos[11, ok] - fut.pos[10, ok]) / fut.tau
    b = chair.bodies(_seen(fut.pos[10, ok], vel, np.flatnonzero(ok)))
    steps = chair.steps
    want = fut.pos[10:11 + steps][:, ok]
    known = np.isfinite(want).all(axis=2)
    assert np.allclose(b.ped[known], want[known]) and np.all(b.ped[~known] == m.FAR_M)
    assert chair.mismatch == 0
    # one person more than the recording has: the constant-velocity bodies, counted
    pos = np.vstack([fut.pos[10, ok], [[99.0, 99.0]]])
    vel2 = np.vstack([vel, [[0.0, 0.0]]])
    seen = _seen(pos, vel2, np.arange(len(pos)))
    b2 = chair.bodies(seen)
    cv = predicted_bodies(seen, steps, TAU)
    assert np.array_equal(b2.ped, cv.ped) and chair.mismatch == 1


def test_cv_is_the_bench_planner_and_a_model_predictor_is_refused():
    m = _mod()
    scene = make_scene("ethucy", 1)
    world = episode_world(scene, "mpc")
    chair = m.search_chair(world, None, "cv", 0.2)
    assert type(chair) is SearchOrMpcChair
    with pytest.raises(ValueError, match="'kalman'"):
        m.search_chair(world, None, "kalman", 0.2)
    rec = m.run_one(("ethucy", 1, "cv", {}, "search", 0.2))
    bench = run_job(Job("ethucy", 1, "search_mpc_strict"))
    assert rec["outcome"] == bench["outcome"]
    assert rec["end_t"] == pytest.approx(bench["episode_s"], abs=1e-9)


def test_orca_paths_are_constant_velocity_alone_and_keep_apart_head_on():
    m = _mod()
    # alone on parallel lanes 10 m apart, and one standing: constant velocity, standing still
    pos = np.array([[0.0, 0.0], [0.0, 10.0], [5.0, 5.0]])
    vel = np.array([[1.0, 0.0], [-0.8, 0.0], [0.0, 0.0]])
    paths = m.orca_paths(_seen(pos, vel, np.arange(3)), 10, TAU)
    t = TAU * np.arange(11)[:, None]
    assert np.allclose(paths[:, 0], pos[0] + t * vel[0], atol=1e-3)
    assert np.allclose(paths[:, 1], pos[1] + t * vel[1], atol=1e-3)
    assert np.allclose(paths[:, 2], pos[2], atol=1e-3)
    # head-on, 4 m apart at 1 m/s each: constant velocity overlaps them at 2 s, the ORCA
    # crowd keeps their bodies apart
    pos = np.array([[0.0, 0.0], [4.0, 0.01]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    paths = m.orca_paths(_seen(pos, vel, np.arange(2)), 20, TAU)
    gap = np.hypot(*(paths[:, 0] - paths[:, 1]).T)
    assert gap.min() >= 2 * 0.25 - 0.02
    assert paths[-1, 0, 0] > 2.5  # they pass each other, not stop


def test_ctrv_paths_straight_and_on_a_circle():
    m = _mod()
    pos = np.array([[1.0, 2.0], [2.0, 0.0]])
    vel = np.array([[0.5, -0.5], [0.0, 1.0]])
    straight = m.ctrv_paths(pos, vel, np.zeros(2), 10, TAU)
    t = TAU * np.arange(11)[:, None]
    assert np.allclose(straight, pos[None] + t[..., None] * vel[None])
    # person 1 on the circle of radius 2 about the origin: omega = v / R
    circ = m.ctrv_paths(pos, vel, np.array([0.0, 0.5]), 10, TAU)
    ang = 0.5 * t[:, 0]
    assert np.allclose(circ[:, 1], np.c_[2 * np.cos(ang), 2 * np.sin(ang)])


def test_the_ctrv_search_measures_a_walkers_turn_rate():
    m = _mod()
    scene = make_scene("ethucy", 1)
    chair = m.search_chair(episode_world(scene, "mpc"), None, "ctrv", 0.2)
    assert isinstance(chair, m.CtrvSearchChair)
    w, R = 0.4, 2.5  # a walker at 1 m/s on a circle of radius 2.5 m
    for k in range(m.CTRV_STEPS + 1):
        a = w * TAU * k
        seen = _seen(np.array([[R * np.cos(a), R * np.sin(a)]]),
                     np.array([[-np.sin(a), np.cos(a)]]), np.array([7]))
        b = chair.bodies(seen)
    a0 = w * TAU * m.CTRV_STEPS
    ang = a0 + w * TAU * np.arange(chair.steps + 1)
    assert np.allclose(b.ped[:, 0], np.c_[R * np.cos(ang), R * np.sin(ang)], atol=1e-9)
    # someone new has no history: constant velocity
    seen = _seen(np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([8]))
    b = chair.bodies(seen)
    assert np.allclose(b.ped[:, 0, 1], 0.0)
