"""The receding-horizon search chair: the oracle's kernel with a horizon goal and growing
bodies, and the chair in the closed loop on hand-built scenes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hawheel_core import sim
from hawheel_core.agents.chairs import Seen
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.oracle import kernel
from hawheel_core.oracle.receding import RecedingSearchChair, RecedingSpec, predicted_bodies
from hawheel_core.oracle.search import CONSERVATIVE, chair_tuple, lattice_tuple, replay_poses
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from tests.mpc.earlier import EARLIER_GAP
from tests.oracle.handmade import scene, walker

MP, VP = MpcParams(), VehicleParams()


def _seen(pos, vel, walls=()) -> Seen:
    z = np.zeros((0, 2))
    return Seen(ped_pos=np.asarray(pos, float).reshape(-1, 2),
                ped_vel=np.asarray(vel, float).reshape(-1, 2), fixed_pos=z,
                fixed_radius=np.zeros(0), fixed_sides=np.zeros(0, int), walls=tuple(walls))


def test_the_horizon_ends_the_search_in_open_space():
    """Goal 20 m ahead, 10 steps: A* ends at the horizon with the fastest straight run
    (one speed quantum more each step, no turn); without the horizon goal the same
    lattice is exhausted and its deepest node is 10 steps deep."""
    chair = chair_tuple(VP, MP, 4, CONSERVATIVE, np.array([20.0, 0.0]), 0.3)
    bodies = predicted_bodies(_seen([[50.0, 50.0]], [[0.0, 0.0]]), 10, MP.tau)
    lat = lattice_tuple(MP, VP, CONSERVATIVE, 10, horizon_goal=True)
    out, node, _, _, parent, vidx, widx = kernel.astar(0.0, 0.0, 0.0, 0, bodies, chair, lat)
    assert out == kernel.FOUND
    cmd = kernel.commands(node, parent, vidx, widx, lat.dv, lat.omegas)
    want_v = np.minimum(np.arange(1, 11), lat.v_hi) * lat.dv
    np.testing.assert_allclose(cmd[:, 0], want_v, atol=1e-12)
    np.testing.assert_allclose(cmd[:, 1], 0.0, atol=1e-12)
    lat0 = lat._replace(horizon_goal=False, max_nodes=50_000)
    out, node, *_ , parent, vidx, widx = kernel.astar(0.0, 0.0, 0.0, 0, bodies, chair, lat0)
    assert out in (kernel.EXHAUSTED, kernel.BUDGET)
    assert len(kernel.commands(node, parent, vidx, widx, lat.dv, lat.omegas)) == 10


def test_growth_widens_a_body_with_the_time_ahead():
    """A standing person 0.1 m beyond the body radius from the footprint: clear at step
    0 and at step 10 without growth; with growth 0.1 m/s (+0.2 m by step 10) a contact
    there but not at step 0."""
    p = np.array([VP.length / 2 + VP.footprint_offset + BODY_RADIUS_M + 0.1, 0.0])
    bodies = predicted_bodies(_seen([p], [[0.0, 0.0]]), 12, MP.tau)
    near = np.zeros(1, np.int64)
    for growth, at10 in ((0.0, True), (0.1, False)):
        chair = chair_tuple(VP, MP, 4, CONSERVATIVE, np.array([9.0, 0.0]), 0.3, growth)
        chair = chair._replace(sweep=False, margin=0.0)
        assert kernel.step_free(0.0, 0.0, 0.0, 0.0, 0.0, 0, chair, bodies, near, 1)[0]
        assert kernel.step_free(0.0, 0.0, 0.0, 0.0, 0.0, 10, chair, bodies, near, 1)[0] == at10


def _run(sc, chair=None):
    world = episode_world(sc, "straight")
    tr = sim.simulate(world, np.random.default_rng(0), chair=chair)
    return outcome_of(tr, sc.time_limit)[0].value, tr


def test_the_search_chair_passes_a_head_on_walker():
    """A person walks head-on down the chair's line at 1 m/s: the straight-line chair is
    hit; the search chair, seeing only the person's position and velocity, steps aside
    and reaches the goal without contact."""
    sc = scene([walker("p0", (7.0, 0.0), (-1.0, 0.0), 15.0)], (0.0, 0.0), (8.0, 0.0), 25.0)
    assert _run(sc)[0] == "collision"
    world = episode_world(sc, "straight")
    chair = RecedingSearchChair(world.mpc, world.robot.vehicle, sc.goal, sc.goal_radius,
                                world.sim.substeps, RecedingSpec(horizon_s=4.0))
    out, tr = _run(sc, chair)
    assert out == "success" and not tr.contacts
    assert chair.search_ms and all(o == kernel.FOUND for o in chair.outcomes)
    assert np.abs(tr.pose[:, 1]).max() > 0.5  # it left the walker's lane


def _hybrid(sc):
    from dataclasses import replace

    from hawheel_core.agents.chairs import MpcChair
    from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
    from hawheel_core.oracle.receding import SearchOrMpcChair

    world = episode_world(sc, "straight")
    mp = replace(world.mpc, time_limit=DETERMINISTIC_QP_TIME_S)
    mpc = MpcChair(mp, world.robot.vehicle, sim.waypoints_of(world, None))
    return SearchOrMpcChair(mpc, world.mpc, world.robot.vehicle, sc.goal, sc.goal_radius,
                            world.sim.substeps, RecedingSpec(horizon_s=4.0))


def test_search_or_mpc_is_the_search_while_it_is_clear_and_the_mpc_otherwise():
    """Head-on walker (every search clear): the hybrid drives exactly as the search
    chair. The row sweeping the corridor (no motion clear): the MPC drives at exactly
    the steps whose search found nothing clear, and only there."""
    from tests.oracle.handmade import sweep

    sc = scene([walker("p0", (7.0, 0.0), (-1.0, 0.0), 15.0)], (0.0, 0.0), (8.0, 0.0), 25.0)
    world = episode_world(sc, "straight")
    alone = _run(sc, RecedingSearchChair(world.mpc, world.robot.vehicle, sc.goal,
                                         sc.goal_radius, world.sim.substeps,
                                         RecedingSpec(horizon_s=4.0)))[1]
    chair = _hybrid(sc)
    both = _run(sc, chair)[1]
    assert chair.mpc_steps == 0
    np.testing.assert_array_equal(both.pose, alone.pose)
    chair = _hybrid(sweep())
    _run(sweep(), chair)
    unclear = sum(o % 10 != kernel.FOUND for o in chair.outcomes)
    assert chair.mpc_steps == unclear > 0


def test_strict_hands_the_mpc_the_motions_clear_of_the_bare_prediction_only():
    """circle_blind seed 20003 (tuning seed; people blind to the chair): the hybrid
    executes the search's motions clear of the bare prediction only (no growth, no
    margin) and is struck at the centre; ``strict`` gives those steps to the MPC, which
    drives exactly at the steps no search was clear at, and the chair arrives."""
    from dataclasses import replace

    from hawheel_core.bench.runner import Job, job_scene
    from hawheel_core.oracle.receding import SEARCH_MPC, search_or_mpc_chair

    sc = job_scene(Job("circle_blind", 20003, "search_mpc"))
    world = episode_world(sc, "mpc")
    world = replace(world, mpc=replace(world.mpc, **EARLIER_GAP))  # as recorded
    runs = {}
    for strict in (False, True):
        chair = search_or_mpc_chair(world, replace(SEARCH_MPC, strict=strict))
        tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
        runs[strict] = (outcome_of(tr, sc.time_limit)[0], chair)
    assert runs[False][0] == "collision" and runs[True][0] == "success"
    loose, strict_chair = runs[False][1], runs[True][1]
    assert sum(o == 10 for o in loose.outcomes) > loose.mpc_steps  # bare-only motions ran
    assert strict_chair.mpc_steps == sum(o != kernel.FOUND for o in strict_chair.outcomes)


def _lane_chair(lane_w=2.0, lane_s=2.0, lane_r=0.5):
    return chair_tuple(VP, MP, 4, CONSERVATIVE, np.array([9.0, 0.0]), 0.3)._replace(
        lane_w=lane_w, lane_s=lane_s, lane_r=lane_r)


def test_the_lane_cost_prices_the_segment_a_walker_covers_next():
    """A walker at (3, 0) walking -x at 1 m/s, lane 2 s: its lane is the segment to
    (1, 0). C's footprint centre on it costs ``lane_w tau``; 0.25 m beyond contact beside
    it (half-width + body radius + 0.25 m) half that; beyond ``lane_r`` or behind the
    walker nothing; a standing walker's lane is its body."""
    chair = _lane_chair()
    bodies = predicted_bodies(_seen([[3.0, 0.0]], [[-1.0, 0.0]]), 5, MP.tau)
    tau, off = MP.tau, VP.footprint_offset
    edge = VP.width / 2 + BODY_RADIUS_M
    walker_at_1 = 3.0 - 1.0 * tau  # where the walker is at step 1
    cases = (((walker_at_1 - 1.0, 0.0), 1.0),  # on the lane, 1 m ahead of the walker
             ((walker_at_1 - 1.0, edge + 0.25), 0.5),
             ((walker_at_1 - 1.0, edge + 0.55), 0.0),
             ((walker_at_1 - 2.0 - edge - 0.6, 0.0), 0.0),  # beyond the lane's end
             ((walker_at_1 + edge + 0.6, 0.0), 0.0))  # behind the walker
    for (cx, cy), share in cases:
        got = kernel.lane_cost(cx - off, cy, 0.0, 1, chair, bodies)
        assert math.isclose(got, 2.0 * tau * share, abs_tol=1e-9), (cx, cy, got)
    still = predicted_bodies(_seen([[3.0, 0.0]], [[0.0, 0.0]]), 5, MP.tau)
    assert math.isclose(kernel.lane_cost(3.0 - off, edge + 0.25, 0.0, 1, chair, still),
                        0.5 * 2.0 * tau, abs_tol=1e-9)
    assert kernel.lane_cost(3.0 - off, edge + 0.25, 0.0, 1, chair._replace(lane_w=0.0),
                            still) == 0.0


def test_the_lane_cost_steers_the_search_out_of_a_walkers_lane_sooner():
    """A walker 12 m ahead, 0.8 m to the left, walking towards the chair at 1 m/s (no
    contact within the 2 s horizon, nor on the line): the time-only search drives
    straight on; with the lane cost the chair moves to the right, away from the lane."""
    seen = _seen([[12.0, 0.8]], [[-1.0, 0.0]])
    ends = {}
    for lane_w in (0.0, 2.0):
        spec = RecedingSpec(horizon_s=2.0, growth=0.0, lane_w=lane_w, lane_s=11.0,
                            max_nodes=20_000, h_weight=1.0)
        chair = RecedingSearchChair(MP, VP, np.array([20.0, 0.0]), 0.3, 4, spec)
        cmd = chair.search(np.array([0.0, 0.0, 0.0]), 0.0, seen)
        assert chair.outcomes[-1] == kernel.FOUND and len(cmd) == chair.steps
        ends[lane_w] = replay_poses((0.0, 0.0, 0.0), cmd, chair.chair)[-1]
    assert abs(ends[0.0][1]) < 1e-9
    assert ends[2.0][1] < -0.1


def test_held_steps_reach_a_longer_horizon_clear_step_by_step():
    """A head-on walker 5 m ahead, 0.3 m to the left, bodies growing by 0.1 m/s, 500
    states: one control step a state spends them short of the 6 s horizon; with steps
    held 3 periods beyond 1 s the search reaches it (30 steps), and every command of
    its motion is one control step within the chair's limits (a speed change of at
    most one quantum, P's speed <= v_max), and the motion, checked one step at a time
    with the oracle's contact test, touches no one."""
    seen = _seen([[5.0, 0.3]], [[-1.0, 0.0]])
    spec = RecedingSpec(horizon_s=6.0, growth=0.1, max_nodes=500, relax=False,
                        fine_s=1.0, hold=3)
    chair = RecedingSearchChair(MP, VP, np.array([10.0, 0.0]), 0.3, 4, spec)
    cmd = chair.search(np.array([0.0, 0.0, 0.0]), 0.35, seen)
    assert chair.outcomes[-1] == kernel.FOUND and len(cmd) == chair.steps == 30
    dv = chair.lat.dv
    assert np.all(np.abs(np.diff(np.concatenate([[0.35], cmd[:, 0]]))) <= dv + 1e-9)
    assert np.all(np.hypot(cmd[:, 0], MP.eps * cmd[:, 1]) <= MP.v_max + 1e-9)
    bodies = predicted_bodies(seen, chair.steps, MP.tau)
    near = np.arange(1, dtype=np.int64)
    x, y, th = 0.0, 0.0, 0.0
    for k, (v, w) in enumerate(cmd):
        ok, x, y, th = kernel.step_free(x, y, th, v, w, k, chair.chair, bodies, near, 1)
        assert ok, k
    fine = RecedingSearchChair(MP, VP, np.array([10.0, 0.0]), 0.3, 4,
                               replace(spec, fine_s=math.inf, hold=1))
    fine.search(np.array([0.0, 0.0, 0.0]), 0.35, seen)
    assert fine.outcomes[-1] == kernel.BUDGET


def test_keep_drives_the_last_clear_motion_on_while_it_stays_clear():
    """A search clear of a head-on walker, then searches whose budget (5 states) runs
    out: with ``keep`` the chair drives the first motion's next commands (``KEPT``) while
    they stay clear of the new prediction, and stops keeping them once a person stands
    on them; without ``keep`` the spent search gives no clear motion."""
    from hawheel_core.oracle.receding import KEPT

    seen = _seen([[5.0, 0.3]], [[-1.0, 0.0]])
    pose = np.array([0.0, 0.0, 0.0])
    for keep in (False, True):
        spec = RecedingSpec(horizon_s=4.0, growth=0.1, max_nodes=20_000, relax=False,
                            keep=keep)
        chair = RecedingSearchChair(MP, VP, np.array([10.0, 0.0]), 0.3, 4, spec)
        first = chair.search(pose, 0.35, seen)
        assert chair.outcomes[-1] == kernel.FOUND
        chair.plan = first[1:]  # the first command ran (as ``step`` leaves it)
        chair.lat = chair.lat._replace(max_nodes=5)
        here = replay_poses((0.0, 0.0, 0.0), first[:1], chair.chair)[-1]
        moved = _seen([[5.0 - MP.tau, 0.3]], [[-1.0, 0.0]])
        cmd = chair.search(here, float(first[0, 0]), moved)
        if not keep:
            assert chair.outcomes[-1] == kernel.BUDGET
            continue
        assert chair.outcomes[-1] == KEPT and len(cmd) == chair.steps
        np.testing.assert_array_equal(cmd[:len(first) - 1], first[1:])
        on_path = replay_poses(tuple(here), first[1:4], chair.chair)[-1]
        blocked = _seen([[5.0 - MP.tau, 0.3], on_path[:2]], [[-1.0, 0.0], [0.0, 0.0]])
        chair.plan = first[1:]
        chair.search(here, float(first[0, 0]), blocked)
        assert chair.outcomes[-1] in (kernel.BUDGET, kernel.EXHAUSTED)


def _index_steps(chair: RecedingSearchChair, cmd: np.ndarray, v0: float) -> tuple:
    """Turn-rate indices and speed-change indices of ``cmd`` (n, 2) from speed ``v0``."""
    lat = chair.lat
    wi = np.array([int(np.argmin(np.abs(lat.omegas - w))) for w in cmd[:, 1]])
    dv = np.diff(np.concatenate([[v0], cmd[:, 0]]))
    ai = np.rint(dv / lat.dv).astype(int)
    return wi, ai


def test_smooth_changes_turn_rate_and_acceleration_one_quantum_a_step():
    """A goal behind the chair (it must turn round) and a head-on walker: the lattice's
    fastest motion jumps between turn rates and accelerations; with ``smooth`` every
    step's turn-rate index and speed change differ from the step before by at most one
    quantum, from the command applied last (full left turn, speeding up: the first
    step keeps turning left at least half the rate), and the motion stays clear."""
    seen = _seen([[-4.0, 0.3]], [[1.0, 0.0]])
    pose = np.array([0.0, 0.0, 0.0])
    jumps = {}
    for smooth in (False, True):
        spec = RecedingSpec(horizon_s=4.0, growth=0.1, max_nodes=20_000, relax=False,
                            smooth=smooth)
        chair = RecedingSearchChair(MP, VP, np.array([-8.0, 0.0]), 0.3, 4, spec)
        chair.remember(0.28, 1.0)
        chair.remember(0.35, 1.0)  # applied last: 0.35 m/s at 1 rad/s, 0.07 m/s faster
        cmd = chair.search(pose, 0.35, seen)
        assert chair.outcomes[-1] == kernel.FOUND and len(cmd) == chair.steps
        wi, ai = _index_steps(chair, cmd, 0.35)
        jumps[smooth] = (np.abs(np.diff(wi)).max(), np.abs(np.diff(ai)).max())
        if smooth:
            top = len(chair.lat.omegas) - 1
            assert wi[0] >= top - 1 and ai[0] >= 0  # continues the last command
            bodies = predicted_bodies(seen, chair.steps, MP.tau)
            near = np.arange(1, dtype=np.int64)
            x, y, th = pose
            for k, (v, w) in enumerate(cmd):
                ok, x, y, th = kernel.step_free(x, y, th, v, w, k, chair.chair, bodies,
                                                near, 1)
                assert ok, k
    assert jumps[True] == (1, 1)
    assert max(jumps[False]) > 1


def test_smooth_is_the_plain_lattice_before_any_command():
    """Without a command applied yet the first step is free, as the plain lattice's."""
    spec = RecedingSpec(horizon_s=2.0, growth=0.0, max_nodes=20_000, smooth=True)
    chair = RecedingSearchChair(MP, VP, np.array([10.0, 0.0]), 0.3, 4, spec)
    lat = chair._continuing(chair.lat)
    assert (lat.w0, lat.a0) == (-1, -1) and (lat.w_step, lat.a_step) == (1, 1)
    chair.remember(0.0, 0.2)
    lat = chair._continuing(chair.lat)
    assert lat.w0 == int(np.argmin(np.abs(lat.omegas - 0.2))) and lat.a0 == -1


def test_the_near_cost_prices_a_predicted_body_within_the_intimate_zone():
    """A person standing 0.1 m / 0.3 m / 0.5 m beside the footprint's left side: with
    ``near_w`` 2 s per s the step costs ``2 tau (1 - g / 0.45)`` (a hand value of the
    linear ramp), nothing beyond 0.45 m, nothing with ``near_w`` 0; two people add up."""
    chair = chair_tuple(VP, MP, 4, CONSERVATIVE, np.array([9.0, 0.0]), 0.3)._replace(
        near_w=2.0)
    tau, off = MP.tau, VP.footprint_offset
    side = VP.width / 2 + BODY_RADIUS_M  # body centre's lateral offset at contact
    for g in (0.1, 0.3, 0.5):
        bodies = predicted_bodies(_seen([[off, side + g]], [[0.0, 0.0]]), 3, tau)
        want = 2.0 * tau * max(0.0, 1.0 - g / 0.45)
        got = kernel.near_cost(0.0, 0.0, 0.0, 1, chair, bodies)
        assert math.isclose(got, want, abs_tol=1e-9), (g, got, want)
        assert kernel.near_cost(0.0, 0.0, 0.0, 1, chair._replace(near_w=0.0), bodies) == 0.0
    two = predicted_bodies(_seen([[off, side + 0.1], [off, -side - 0.3]],
                                 [[0.0, 0.0], [0.0, 0.0]]), 3, tau)
    assert math.isclose(kernel.near_cost(0.0, 0.0, 0.0, 1, chair, two),
                        2.0 * tau * ((1 - 0.1 / 0.45) + (1 - 0.3 / 0.45)), abs_tol=1e-9)
    assert kernel.step_cost(0.0, 0.0, 0.0, 1, chair, two) == kernel.near_cost(
        0.0, 0.0, 0.0, 1, chair, two)


def test_the_near_cost_makes_the_search_pass_a_standing_person_wider():
    """A person standing 2 m ahead, 0.75 m left of the line to a goal 3.5 m ahead (clear
    of the footprint by 0.17 m when passing straight), the chair at cruise: the
    time-only search grazes them; with ``near_w`` it passes at least 0.3 m clear and
    arrives at most 0.4 s later."""
    seen = _seen([[2.0, 0.75]], [[0.0, 0.0]])
    runs = {}
    for near_w in (0.0, 3.0):
        spec = RecedingSpec(horizon_s=6.0, growth=0.0, margin=0.0, near_w=near_w,
                            max_nodes=20_000, h_weight=1.0)
        chair = RecedingSearchChair(MP, VP, np.array([3.5, 0.0]), 0.3, 4, spec)
        cmd = chair.search(np.array([0.0, 0.0, 0.0]), MP.v_max, seen)
        assert chair.outcomes[-1] == kernel.FOUND
        poses = replay_poses((0.0, 0.0, 0.0), cmd, chair.chair)
        gap = min(kernel.body_gap(x, y, th, 2.0, 0.75, VP.length / 2, VP.width / 2,
                                  VP.footprint_offset) - BODY_RADIUS_M for x, y, th in poses)
        runs[near_w] = (len(cmd), gap)
    assert runs[0.0][0] < 30  # the goal within the horizon
    assert runs[0.0][1] < 0.25
    assert runs[3.0][1] >= 0.3
    assert runs[3.0][0] - runs[0.0][0] <= 2


def test_compiled_costs_equal_the_python_reference():
    """The search with the lane and the personal-space cost (two walkers crossing the
    chair's way, one standing beside it) returns the same nodes, commands and outcome
    compiled and in the kernels' pure-Python reference."""
    from hawheel_core.oracle.search import _as_python

    seen = _seen([[3.0, 1.5], [2.0, -2.0], [1.5, 0.8]], [[0.0, -0.8], [0.2, 1.0], [0.0, 0.0]])
    spec = RecedingSpec(horizon_s=2.0, growth=0.1, lane_w=1.0, near_w=2.0, max_nodes=600)
    chair = RecedingSearchChair(MP, VP, np.array([6.0, 0.0]), 0.3, 4, spec)
    bodies = chair.bodies(seen)
    args = (0.0, 0.0, 0.0, 5, bodies, chair.chair, chair.lat)
    got = kernel.astar(*args)
    _as_python(True)
    try:
        want = kernel.astar.py_func(*args)
    finally:
        _as_python(False)
    assert got[:3] == want[:3] and got[3] == want[3]
    for a, b in zip(got[4:], want[4:], strict=True):
        np.testing.assert_array_equal(a, b)
