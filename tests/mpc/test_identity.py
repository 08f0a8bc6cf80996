"""``mpc.identity``: a person keeps their id whatever row of the detector's arrays they
are in, and the controller's memory of them (passing side, slot) follows the id."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.mpc import identity as mid
from hawheel_core.mpc.controller import (
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command

TAU = 0.2
DETERMINISTIC = MpcParams(time_limit=10.0)
BY_ID = MpcParams(time_limit=10.0, person_memory="id")


def _walkers(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Three walkers at step k (their ids are their rows here): two crossing, one along."""
    vel = np.array([[1.0, 0.0], [-0.8, 0.3], [0.0, 1.2]])
    start = np.array([[0.0, 0.0], [3.0, 0.2], [1.5, -2.0]])
    return start + k * TAU * vel, vel


def test_ids_follow_people_as_rows_come_and_go():
    """Ground truth: the walkers shuffled into new rows every step, someone new coming in
    at row 0 on odd steps and leaving again; each keeps their first id, the newcomer
    gets a new one each time they come back from nowhere."""
    rng = np.random.default_rng(3)
    state = mid.Identities()
    first = None
    seen_new = set()
    for k in range(12):
        pos, vel = _walkers(k)
        order = rng.permutation(3)
        pos, vel = pos[order], vel[order]
        if k % 2:  # a stranger far away, different every time
            pos = np.vstack([[40.0 + 10 * k, 0.0], pos])
            vel = np.vstack([[0.0, 0.0], vel])
            order = np.r_[-1, order]
        ids = mid.person_ids(state, pos, vel, None, TAU)
        assert len(set(ids.tolist())) == len(ids)
        by_walker = {int(w): int(i) for w, i in zip(order, ids, strict=True) if w >= 0}
        if first is None:
            first = by_walker
        assert by_walker == first
        if k % 2:
            stranger = int(ids[0])
            assert stranger not in first.values() and stranger not in seen_new
            seen_new.add(stranger)


def test_given_ids_are_taken_and_bad_ones_named():
    state = mid.Identities()
    pos, vel = _walkers(0)
    ids = mid.person_ids(state, pos, vel, np.array([7, 3, 11]), TAU)
    assert ids.tolist() == [7, 3, 11] and ids.dtype == np.int64
    # associated ids that follow never collide with the given ones
    assert mid.person_ids(state, pos[:2] + 5.0, vel[:2], None, TAU).min() >= 12
    with pytest.raises(ValueError, match=r"ped_ids has shape \(2,\); expected \(3,\)"):
        mid.person_ids(state, pos, vel, np.array([1, 2]), TAU)
    with pytest.raises(ValueError, match="repeats an id"):
        mid.person_ids(state, pos, vel, np.array([1, 2, 1]), TAU)
    with pytest.raises(ValueError, match="must be integers"):
        mid.person_ids(state, pos, vel, np.array([1.0, 2.0, 3.5]), TAU)


def _people(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Two walkers the chair meets (one head-on, one crossing) at step k."""
    vel = np.array([[-0.7, 0.0], [0.0, 0.6]])
    start = np.array([[6.0, 0.15], [4.5, -3.0]])
    return start + k * TAU * vel, vel


def _run(shuffle: bool, give_ids: bool, params: MpcParams = BY_ID, steps: int = 45
         ) -> tuple[np.ndarray, list]:
    """C's poses and the passing decisions (people by id -> side) against ``_people``;
    ``shuffle``: a stranger far away in row 0 on every other step and the two walkers'
    rows swapped on every third; ``give_ids``: ``Obstacles.ped_ids`` (the walkers 0, 1;
    the stranger 99) instead of the controller's own matching."""
    vp = VehicleParams()
    ws = make_controller(params, vp, np.array([[9.0, 0.0, np.nan]]))
    pose, poses, sides = np.zeros(3), [], []
    for k in range(steps):
        pos, vel = _people(k)
        ids = np.array([0, 1])
        if shuffle and k % 3 == 0:
            pos, vel, ids = pos[::-1], vel[::-1], ids[::-1]
        if shuffle and k % 2:
            pos = np.vstack([[-30.0, 25.0], pos])
            vel = np.vstack([[0.3, 0.0], vel])
            ids = np.r_[99, ids]
        obs = Obstacles(ped_pos=pos, ped_vel=vel, ped_ids=ids if give_ids else None)
        out = controller_step(ws, pose, 0.0, obs)
        d = ws.decision
        if d is not None and not (give_ids and params.person_memory == "id"):
            # the controller's ids (or rows): map back to the walkers
            back = {int(i): int(w) for i, w in zip(ws.person_ids, ids, strict=True)}
            d_people = tuple(back[i] for i in d.people)
        else:
            d_people = () if d is None else d.people
        sides.append(None if d is None else dict(zip(d_people, d.sides, strict=True)))
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, TAU)
        poses.append(pose.copy())
    return np.array(poses), sides


@pytest.mark.parametrize("give_ids", [False, True])
def test_the_passing_memory_follows_the_person_not_the_row(give_ids):
    """The same walkers in other rows, a stranger far out of reach coming and going: the
    chair's path and every passing decision are those of the clean run (with the memory
    keyed by row the stranger's arrival hands each walker the other's side)."""
    clean_poses, clean_sides = _run(False, give_ids)
    assert sum(s is not None and len(s) == 2 for s in clean_sides) >= 5  # both were threats
    poses, sides = _run(True, give_ids)
    assert sides == clean_sides
    np.testing.assert_allclose(poses, clean_poses, rtol=0, atol=1e-9)


def test_keyed_by_row_the_stranger_hands_the_walkers_memory_around():
    """``person_memory: row`` (the default): the same shuffle changes the decisions and
    the path (what ``id`` is for; docs/benchmark.md for why it is not the default)."""
    clean_poses, clean_sides = _run(False, False, DETERMINISTIC)
    poses, sides = _run(True, False, DETERMINISTIC)
    assert sides != clean_sides
    assert np.abs(poses - clean_poses).max() > 0.05
