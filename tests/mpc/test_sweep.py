"""The one-step footprint-sweep guard (``mpc.sweep``): its clearances against
``collision`` (brute force), a scripted spin beside a box corner and beside a person
(contact without the guard, none with it), and no change where nothing is near (the
controller's trace on a bench circle seed is the same with and without it)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hawheel_core import collision, sim
from hawheel_core.agents.chairs import MpcChair
from hawheel_core.bench import episode, scenes
from hawheel_core.mpc import sweep as sg
from hawheel_core.params import BODY_RADIUS_M, VehicleParams
from hawheel_core.vehicle import integrate_unicycle

VP = VehicleParams()
TAU = 0.2
NO_DISCS = (np.zeros((0, 2)), np.zeros(0))
#: A box whose corner (-0.4, 0.45) lies inside the footprint's circumcircle about C but
#: outside the footprint at heading 0: the rear-left corner sweeps over it turning right.
BOX = np.array([[-1.4, 0.45], [-0.4, 0.45], [-0.4, 1.4], [-1.4, 1.4]])


@pytest.mark.parametrize("offset", [0.0, 0.15])
def test_clearances_equal_collision_brute_force(offset):
    vp = VehicleParams(footprint_offset=offset)
    rng = np.random.default_rng(1)
    for _ in range(300):
        segs = rng.uniform(-1.5, 1.5, (3, 2, 2))
        poses = np.c_[rng.uniform(-0.5, 0.5, (4, 2)), rng.uniform(-4.0, 4.0, 4)]
        centres = rng.uniform(-1.5, 1.5, (2, 2))
        got = sg.footprint_clearances(poses, vp, sg.Near(segs, centres, np.full(2, 0.25)))
        for k, q in enumerate(poses):
            want = [collision.wall_clearance(q, vp, segs[j:j + 1]) for j in range(3)]
            want += list(collision.disc_clearance(q, vp, centres, 0.25))
            np.testing.assert_allclose(got[k], want, atol=1e-12)


def _spin(guard: bool, segs: np.ndarray, discs: tuple, w: float = -1.0, steps: int = 20):
    """Command (0, w) for ``steps`` steps (the guard's answer instead with ``guard``), the
    chair integrated over 10 sub-steps each as the loop does; the contacts' count (every
    sub-step, ``collision.Geometry``), the guard codes and the final pose."""
    geom = collision.Geometry.of(tuple(np.vstack([s[0], s[1]]) for s in segs))
    pose, touched, codes = np.zeros(3), 0, []
    for _ in range(steps):
        v, ww = 0.0, w
        if guard:
            g = sg.guard_command(pose, v, ww, VP, TAU, 0.03, segs, *discs)
            v, ww = g.v, g.w
            codes.append(g.code)
        for _ in range(10):
            pose = integrate_unicycle(pose, v, ww, TAU / 10)
            touched += bool(geom.contacts_at(pose, VP, discs[0]))
    return touched, codes, pose


def test_spin_beside_a_box_corner_touches_without_the_guard_not_with_it():
    segs = collision.Geometry.of((BOX,)).segments
    touched, _, _ = _spin(False, segs, NO_DISCS)
    assert touched > 0
    touched, codes, pose = _spin(True, segs, NO_DISCS)
    assert touched == 0
    assert codes[0] == sg.GUARD_TURN and sg.GUARD_STOP in codes  # slowed, then held
    assert collision.wall_clearance(pose, VP, segs) >= 0.03 - 1e-9
    # turning the other way swings the corner away: never changed
    touched, codes, _ = _spin(True, segs, NO_DISCS, w=1.0, steps=5)
    assert touched == 0 and codes == [sg.GUARD_NONE] * 5


def test_spin_beside_a_person_touches_without_the_guard_not_with_it():
    person = np.array([[-0.45, 0.65]])  # inside the sweep of the rear-left corner
    discs = (person, np.array([BODY_RADIUS_M]))
    assert collision.disc_clearance(np.zeros(3), VP, person, BODY_RADIUS_M)[0] > 0.03
    geom = collision.Geometry.of(())
    pose = np.zeros(3)
    hits = 0
    for _ in range(10):
        pose = integrate_unicycle(pose, 0.0, -1.0, 0.02)
        hits += bool(geom.contacts_at(pose, VP, person))
    assert hits > 0  # one step of the spin reaches them
    touched, codes, _ = _spin(True, np.zeros((0, 2, 2)), discs)
    assert touched == 0 and codes[0] != sg.GUARD_NONE


def test_a_stop_is_always_safe_and_far_obstacles_never_change_a_command():
    rng = np.random.default_rng(2)
    segs = collision.Geometry.of((BOX,)).segments
    for _ in range(200):
        v, w = rng.uniform(-0.1, 0.7), rng.uniform(-1.0, 1.0)
        far = np.r_[rng.uniform(3.0, 5.0, 2) * rng.choice([-1, 1], 2), rng.uniform(-3, 3)]
        g = sg.guard_command(far, v, w, VP, TAU, 0.03, segs, np.array([[9.0, 9.0]]),
                             np.array([0.25]))
        assert (g.v, g.w, g.code) == (v, w, sg.GUARD_NONE)
        near = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-3, 3)]
        if collision.wall_clearance(near, VP, segs) <= 0.0:
            continue
        g = sg.guard_command(near, v, w, VP, TAU, 0.03, segs, *NO_DISCS)
        if g.code != sg.GUARD_LEAST:  # the answer keeps what it promises
            clr = sg.footprint_clearances(sg.arc_poses(near, g.v, g.w, TAU, 20),
                                          VP, sg.Near(segs, *NO_DISCS))
            now = clr[0]
            tol = sg.SAMPLE_M / 2  # between the guard's samples (clearance is 1-Lipschitz)
            assert np.all((clr >= 0.03 - tol) | (clr >= now - sg.TOL_M - tol))


def _circle_run(seed: int, guard: bool):
    sc = scenes.make_scene("circle", seed)
    w = episode.episode_world(sc, "mpc")
    mp = dataclasses.replace(w.mpc, sweep_guard=guard, time_limit=sim.NO_TIME_LIMIT_S)
    w = dataclasses.replace(w, mpc=mp)
    wp = sim.waypoints_of(w, None)
    chair = MpcChair(mp, w.robot.vehicle, wp)
    return sim.simulate(w, np.random.default_rng(w.seed), chair=chair), chair.ws


def test_guard_never_changes_a_command_with_nothing_near():
    """Bench circle seed 10000: people pass, nothing comes within the guard's reach of a
    command that would close on it, so the trace is the same to the bit."""
    off, _ = _circle_run(10000, False)
    on, ws = _circle_run(10000, True)
    assert ws.guard_steps == 0 and ws.steps > 50
    np.testing.assert_array_equal(on.pose, off.pose)
    np.testing.assert_array_equal(on.u, off.u)


def test_closed_loop_spin_beside_a_box_touches_without_the_guard_not_with_it():
    """The MPC itself: the goal lies behind the chair (P reverses at most 0.1 m/s, so it
    spins round) with a box at its rear-left corner. Without the guard the rear sweeps
    into the box; with it there is no contact (the chair then waits: it does not turn
    the other way round), and the guarded steps are in the trace (``Trace.guard``)."""
    from hawheel_core.params import MpcParams, SimParams
    from hawheel_core.world import MapSpec, RobotSpec, World

    world = World(name="spin", seed=0,
                  map=MapSpec(bounds=np.array([[-5.0, -5.0], [5.0, 5.0]]),
                              walls=(BOX + np.array([0.05, 0.05]),)),
                  robot=RobotSpec(pose=np.zeros(3), speed=0.0), pedestrians=(),
                  goals=(np.array([-2.5, -1.0]),), mpc=MpcParams(time_limit=10.0),
                  sim=SimParams(duration=8.0, lidar=False))
    on = sim.simulate(world, np.random.default_rng(0))
    off = sim.simulate(dataclasses.replace(world, mpc=dataclasses.replace(
        world.mpc, sweep_guard=False)), np.random.default_rng(0))
    assert off.contacts and not np.count_nonzero(off.guard)
    assert not on.contacts
    assert len(on.guard) == len(on.t) and np.count_nonzero(on.guard) > 0
