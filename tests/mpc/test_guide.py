"""``mpc.guide``: the compiled search equals its pure-Python reference, its motion keeps
the footprint clear of every grown predicted body (checked independently with the
collision module), it steps aside for a fast walker where the straight line would be
run over, its homotopy holds while the scene does not change, and in a replayed ETH/UCY
scene it turns a contact into an arrival (issue 15)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from hawheel_core import collision
from hawheel_core.mpc import guide as mg
from hawheel_core.mpc import passing as mpass
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams
from tests.mpc.earlier import EARLIER_GAP

P, VP = MpcParams(guide_nodes=600), VehicleParams()
NO_WALLS = np.zeros((0, 2, 2))


def _clearances(g: mg.Guide, pp: np.ndarray, pv: np.ndarray, p: MpcParams) -> np.ndarray:
    """Footprint gap (n,) [m] at each guide step k >= 1 to the nearest body grown to its
    radius at t_k (``collision.disc_clearance``, not the kernel's own test)."""
    out = []
    for k in range(1, len(g.poses)):
        t = k * p.tau
        r = BODY_RADIUS_M + p.guide_margin + p.guide_growth * t
        out.append(float(collision.disc_clearance(g.poses[k], VP, pp + t * pv, r).min()))
    return np.array(out)


def _scene(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    pp = rng.uniform(-4.0, 4.0, (n, 2))
    pp = pp[np.hypot(*pp.T) > 1.2]
    ang = rng.uniform(-math.pi, math.pi, len(pp))
    sp = rng.uniform(0.0, 1.5, len(pp))
    return pp, sp[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def test_compiled_search_equals_its_python_reference():
    rng = np.random.default_rng(5)
    chair, lat = mg.lattice(P, VP)
    walls = np.array([[[-3.0, 1.6], [3.0, 1.6]], [[-3.0, -1.8], [3.0, -1.8]]])
    for trial in range(4):
        pp, pv = _scene(rng, 8)
        prev = None
        if trial % 2:
            prev = mg.plan(P, VP, np.zeros(3), np.array([0.3, 0.0]), pp, pv, NO_WALLS,
                           np.array([5.0, 0.5]), 0.3, None)
        cr = mg.crowd(P, VP, np.zeros(3), pp, pv, walls if trial >= 2 else NO_WALLS,
                      np.array([5.0, 0.5]), 0.3, prev)
        a = mg.run_search(0.0, 0.0, 0.0, 4, 4, chair, lat, cr)
        b = mg.run_search(0.0, 0.0, 0.0, 4, 4, chair, lat, cr, python=True)
        assert a[0] == b[0] and a[1] == b[1] and a[2] == b[2]
        for x, y in zip(a[3:], b[3:], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)


def test_guide_keeps_clear_of_every_grown_body():
    rng = np.random.default_rng(11)
    reached = 0
    for _ in range(6):
        pp, pv = _scene(rng, 10)
        g = mg.plan(P, VP, np.array([0.0, 0.0, 0.3]), np.array([0.4, 0.1]), pp, pv,
                    NO_WALLS, np.array([6.0, 1.0]), 0.3, None)
        assert g is not None
        assert (_clearances(g, pp, pv, P) > -1e-6).all()
        # within the chair's limits: speed, acceleration, P's speed
        d = np.diff(g.poses[:, :2], axis=0)
        assert (np.hypot(*d.T) <= P.v_max * P.tau + 1e-9).all()
        assert (np.hypot(*g.u_ref.T) <= P.v_max + 1e-6).all()
        reached += g.reached
    assert reached >= 1  # the check above is not vacuous: some guides span the horizon


def test_fast_walker_head_on_is_met_by_stepping_aside():
    """A walker at 1.5 m/s straight at the chair driving at 0.6 m/s: the straight line
    meets them within 3 s; the guide steps aside and stays clear over the horizon."""
    p = replace(P, guide_nodes=4000)
    pp, pv = np.array([[6.0, 0.05]]), np.array([[-1.5, 0.0]])
    pose, u = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.0])
    straight = mg.Guide(np.array([[0.6 * k * p.tau, 0.0, 0.0] for k in range(p.horizon + 1)]),
                        np.zeros((p.horizon + 1, 2)), np.zeros((p.horizon, 2)), True, 0)
    assert (_clearances(straight, pp, pv, replace(p, guide_growth=0.0,
                                                  guide_margin=0.0)) < 0).any()
    g = mg.plan(p, VP, pose, u, pp, pv, NO_WALLS, np.array([8.0, 0.0]), 0.3, None)
    assert g is not None and g.reached
    assert (_clearances(g, pp, pv, p) > -1e-6).all()
    assert abs(g.poses[:, 1]).max() > 0.5  # it moved out of the walker's line


def test_walls_are_respected():
    """A wall across the straight way: the guide goes round its end, never through."""
    walls = np.array([[[2.0, -3.0], [2.0, 0.8]]])
    pp, pv = np.array([[-3.0, 3.0]]), np.array([[0.3, 0.0]])
    g = mg.plan(replace(P, guide_nodes=3000), VP, np.array([0.0, 0.0, 0.0]),
                np.array([0.5, 0.0]), pp, pv, walls, np.array([4.0, 0.0]), 0.3, None)
    assert g is not None
    gap = [float(collision.wall_clearance(q, VP, walls)) for q in g.poses]
    assert min(gap) > 0.0


def test_passing_side_holds_with_a_person_straight_ahead():
    """A standing person straight ahead (both sides equally good): the guide's side holds
    for 10 steps as the chair drives the guide (hysteresis)."""
    p = replace(P, guide_nodes=4000)
    pp, pv = np.array([[3.0, 0.0]]), np.zeros((1, 2))
    pose, u = np.array([0.0, 0.0, 0.0]), np.array([0.5, 0.0])
    prev, sides = None, []
    e_l = np.array([1.0, 0.0])
    for _ in range(12):
        g = mg.plan(p, VP, pose, u, pp, pv, NO_WALLS, np.array([7.0, 0.0]), 0.3, prev)
        assert g is not None
        centre = np.repeat(pp, p.horizon + 1, axis=0)
        sides.append(mg.side(g, centre, e_l))
        pose = g.poses[1].copy()
        u = g.u_ref[0]
        prev = g
    assert sides[0] in (mpass.LEFT, mpass.RIGHT)
    assert len(set(sides[:10])) == 1


def test_replayed_walkers_are_met_with_the_guide_and_not_without(monkeypatch):
    """ethucy seed 37 (univ_students001, crossing the flow): the controller alone, without
    the fault guard, drives into a walker (at fault); with the fault guard that contact is
    struck, not at fault; with the guide it reaches the goal without any contact, either way.
    Recorded with the thesis's regulation to the goal (the benchmark's reference then;
    with the line reference the controller alone gets through and the guide is struck)
    and the thesis's price of the soft gap (``personal_gap_weight`` = ``s_p``), the
    evasion's full-step samples (``evade_jerk`` 0) and the loop's saturation of the turn
    rate (``turn_row`` off: with the turn row the controller alone collides, but not at
    fault), everyone passed on their own (``passing_group_gap`` 0) and a new threat's
    whole gap at once (``threat_gap_ramp`` 0)."""
    from hawheel_core.bench import episode
    from hawheel_core.bench.episode import Outcome, run_episode
    from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
    from hawheel_core.bench.scenes import make_scene

    monkeypatch.setattr(episode, "BENCH_REFERENCE", "waypoints")
    scene = make_scene("ethucy", 37)

    def run(guide: str, fault_guard: bool):
        mpc = replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S, guide=guide,
                      fault_guard=fault_guard, evade_jerk=0.0, turn_row=False,
                      passing_group_gap=0.0, threat_gap_ramp=0.0, **EARLIER_GAP)
        mpc = replace(mpc, personal_gap_weight=mpc.s_p)
        return run_episode(replace(scene, world=replace(scene.world, mpc=mpc)), "mpc")

    off = run("off", fault_guard=False)
    assert off.outcome == Outcome.COLLISION
    assert any(str(c.fault) == "at_fault" for c in off.trace.contacts)
    guarded = run("off", fault_guard=True)
    assert guarded.trace.contacts
    assert all(str(c.fault) == "struck" for c in guarded.trace.contacts)
    on = run("near", fault_guard=True)
    assert on.outcome == Outcome.SUCCESS and not on.trace.contacts


def test_search_mode_is_the_oracle_search_to_the_horizon():
    """``guide: search``: a walker at 1.5 m/s head-on; the guide is the oracle kernel's
    A* over the same constant-velocity bodies ending at the horizon (its commands, found
    directly with ``oracle.receding``'s tables), clear of every grown body over the whole
    horizon (the collision module's check) and out of the walker's line."""
    from hawheel_core.oracle import kernel as okernel
    from hawheel_core.oracle.receding import cv_bodies

    p = replace(P, guide="search", guide_nodes=4000)
    pp, pv = np.array([[6.0, 0.05]]), np.array([[-1.5, 0.0]])
    pose, u = np.array([0.0, 0.0, 0.0]), np.array([0.63, 0.0])
    g = mg.plan(p, VP, pose, u, pp, pv, NO_WALLS, np.array([8.0, 0.0]), 0.3, None)
    assert g is not None and g.reached and len(g.cmd) == p.horizon
    chair, lat = mg.oracle_tables(p, VP)
    bodies = cv_bodies(pp, pv, np.zeros((0, 2)), np.zeros(1, np.int64), p.horizon, p.tau)
    out, node, _, _, parent, vidx, widx = okernel.astar(
        0.0, 0.0, 0.0, 9, bodies, chair._replace(goal_x=8.0, goal_y=0.0), lat)
    assert out == okernel.FOUND
    np.testing.assert_allclose(g.cmd, okernel.commands(node, parent, vidx, widx, lat.dv,
                                                       lat.omegas), atol=1e-12)
    assert (_clearances(g, pp, pv, p) > -1e-6).all()
    assert abs(g.poses[:, 1]).max() > 0.4
