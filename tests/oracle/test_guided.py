"""The search-guided chair (``oracle.guided``): the receding search's clear motion is the
MPC's guide (P's reference, the passing sides, u(0)'s anchor); the MPC drives."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from hawheel_core import sim
from hawheel_core.bench.episode import episode_world, outcome_of
from hawheel_core.bench.runner import Job, job_scene, run_job
from hawheel_core.cli import main as cli_main
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import guide as mg
from hawheel_core.mpc.obstacles import Obstacles
from hawheel_core.oracle import guided, kernel
from hawheel_core.oracle.receding import CLEAR, KEPT
from hawheel_core.params import MpcParams, VehicleParams
from tests.mpc.earlier import EARLIER_GAP

MP, VP = MpcParams(), VehicleParams()
#: circle tuning seed (people see the chair) where the lattice's steps are jerky.
SEED = 20003


def _turning_guide(p: MpcParams, pose: np.ndarray) -> mg.Guide:
    cmd = np.tile([0.5, 0.4], (p.horizon, 1))
    return mg._guide(p, pose, cmd, mg.lattice(p, VP)[0], True, 0, 0)


def test_an_external_guide_is_this_steps_reference_and_sides():
    """``PassingState.external``: steer returns its reference (or, with ``reference``
    False, the controller's own) and keeps it as the step's guide, for one step only."""
    ws = ctl.make_controller(MP, VP, np.array([[8.0, 0.0, np.nan]]))
    pose = np.zeros(3)
    g = _turning_guide(MP, pose)
    own = np.array([8.0, 0.0])
    ws.passing.external = g
    ref, u_ref = mg.steer(ws, pose, Obstacles(), own, None)
    assert ref is g.p_ref and u_ref is g.u_ref
    assert ws.passing.guide is g and ws.passing.external is None
    ws.passing.external = replace(g, reference=False)
    ref, u_ref = mg.steer(ws, pose, Obstacles(), own, None)
    assert ref is own and u_ref is None and ws.passing.guide.reference is False
    ref, _ = mg.steer(ws, pose, Obstacles(), own, None)  # guide off, nothing given
    assert ref is own and ws.passing.guide is None


def test_an_external_anchor_replaces_the_shapers_for_one_step():
    """With ``chair_jerk_weight`` the QP's u(0) anchor is ``PassingState.u_anchor`` when
    given (then cleared), and the executed command moves towards it (a left turn the
    straight run to the goal would not make)."""
    p = replace(MP, chair_jerk_weight=3.0)
    pose = np.zeros(3)
    runs = {}
    for given in (False, True):
        ws = ctl.make_controller(p, VP, np.array([[8.0, 0.0, np.nan]]))
        ctl.notify_applied(ws, 0.5, 0.0, pose)
        u_c = np.array([0.5, 0.2 * 0.6])
        if given:
            ws.passing.u_anchor = u_c
        out = ctl.controller_step(ws, pose, 0.5, Obstacles())
        runs[given] = out.w
        if given:
            np.testing.assert_array_equal(ws.struct.u_anchor, u_c)
            assert ws.passing.u_anchor is None
    assert runs[True] > runs[False] + 0.1


def test_alone_the_mpc_is_anchored_to_its_own_plan_not_held_back():
    """doorway seed 20008 (tuning seed): where no search motion is clear the guided MPC's
    u(0) is anchored to its own last plan (``plan_anchor``) and it arrives about when
    the MPC does; anchored to C's own motion (the shaper) it is held back for seconds."""
    times = {}
    for plan_anchor in (True, False):
        gp = guided.GuidedParams(plan_anchor=plan_anchor)  # the anchored MPC alone
        sc = job_scene(Job("doorway", 20008, "search_guided"))
        world = episode_world(sc, "mpc")
        chair = guided.search_guided_chair(world, guided.SEARCH_GUIDED, gp)
        tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
        out, times[plan_anchor] = outcome_of(tr, sc.time_limit)
        assert out == "success"
    mpc = run_job(Job("doorway", 20008, "mpc"))
    assert times[True] <= 1.1 * mpc["episode_s"]
    assert times[False] >= times[True] + 3.0


def test_the_guided_chair_keeps_the_searchs_lane_and_the_mpcs_smoothness():
    """circle seed 20003: the guided chair arrives without contact, guided at every step
    whose search found a clear motion and the MPC alone at the others only, and through
    the bench its RMS jerk is under 0.6 of ``search_mpc_strict``'s (the lattice's steps
    executed; same search) on the same scene (1.17 against 2.02 m/s^3 with the density
    band, ``mpc.density_band``)."""
    sc = job_scene(Job("circle", SEED, "search_guided"))
    world = episode_world(sc, "mpc")
    chair = guided.search_guided_chair(world)
    tr = sim.simulate(world, np.random.default_rng(world.seed), chair=chair)
    assert outcome_of(tr, sc.time_limit)[0] == "success" and not tr.contacts
    unclear = sum(o not in CLEAR for o in chair.outcomes)
    assert unclear <= chair.mpc_steps <= unclear + 1  # + 1: an empty motion at the goal
    assert 0 < chair.mpc_steps < 0.5 * len(chair.outcomes)
    rec = run_job(Job("circle", SEED, "search_guided"))
    strict = run_job(Job("circle", SEED, "search_mpc_strict"))
    assert rec["outcome"] == strict["outcome"] == "success"
    assert rec["jerk_rms"] < 0.6 * strict["jerk_rms"]


def test_search_guided_through_the_bench_cli(tmp_path):
    """``hawheel bench circle --planners mpc,search_guided``: both columns, the step-time
    row filled (search and MPC)."""
    rc = cli_main(["bench", "circle", "--seeds", "1", "--first-seed", str(SEED),
                   "--planners", "mpc,search_guided", "--workers", "1", "--out",
                   str(tmp_path), "--no-plots"])
    assert rc == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["search_guided"]["success"] == 1.0
    table = (tmp_path / "table.md").read_text()
    assert "| metric | mpc | search_guided |" in table
    step = next(line for line in table.splitlines() if "p99 step" in line)
    assert "–" not in step


def _chair(**gp: object) -> guided.SearchGuidedChair:
    world = episode_world(job_scene(Job("circle", SEED, "search_guided")), "mpc")
    return guided.search_guided_chair(world, guided.SEARCH_GUIDED,
                                      guided.GuidedParams(**gp))


def test_the_anchors_speed_is_jerk_limited_and_braking_free_if_asked():
    """``anchor_jerk``: from a steady 0.5 m/s (acceleration 0) an anchor 0.07 m/s faster
    (the lattice's quantum, 0.35 m/s^2 over tau 0.2 s) is cut to 0.5 + 1.5 * 0.2 * 0.2
    = 0.56 m/s; a slower one is cut as much unless ``brake_free``; the heading's
    cross component and an unbounded chair's anchor are kept as they are."""
    th = 0.3
    e, n = np.array([np.cos(th), np.sin(th)]), np.array([-np.sin(th), np.cos(th)])
    for brake_free in (False, True):
        ch = _chair(anchor_jerk=1.5, brake_free=brake_free)
        ch.v_hist = [0.5, 0.5]
        up = ch._jerk_limited(0.57 * e + 0.02 * n, th)
        np.testing.assert_allclose(up, 0.56 * e + 0.02 * n, atol=1e-12)
        down = ch._jerk_limited(0.43 * e, th)
        np.testing.assert_allclose(down, (0.43 if brake_free else 0.44) * e, atol=1e-12)
    free = _chair()
    free.v_hist = [0.5, 0.5]
    np.testing.assert_array_equal(free._jerk_limited(0.57 * e, th), 0.57 * e)


def test_the_anchors_turn_is_limited_in_centripetal_acceleration():
    """``turn_jerk``: at 0.5 m/s without turning an anchor turning at 0.8 rad/s (v w =
    0.4 m/s^2) is cut to v w = 1.0 * 0.2 = 0.2 m/s^2, w 0.4 rad/s; its speed is kept."""
    ch = _chair(turn_jerk=1.0)
    ch.v_hist, ch.w_last = [0.5, 0.5], 0.0
    eps = float(ch.mp.eps)
    out = ch._jerk_limited(np.array([0.5, eps * 0.8]), 0.0)
    np.testing.assert_allclose(out, [0.5, eps * 0.4], atol=1e-12)


def test_between_searches_the_last_clear_motion_is_kept_while_clear():
    """``search_every`` 2 on circle seed 20003: the step after a search that found a clear
    motion mostly keeps it, one step on (``KEPT``), and never two steps running (the
    search runs every other step there); the episode still arrives without contact;
    with 1 every step searches. Recorded with the loop's saturation of the turn rate
    (``turn_row`` off; with it 25 of 40 found motions are kept) and a new threat's whole
    gap at once (``threat_gap_ramp`` 0), the growth and ramp of ``tests/mpc/earlier.py``."""
    for every in (1, 2):
        world = episode_world(job_scene(Job("circle", SEED, "search_guided")), "mpc")
        world = replace(world, mpc=replace(world.mpc, turn_row=False, threat_gap_ramp=0.0,
                                           **EARLIER_GAP))
        ch = guided.search_guided_chair(world, guided.SEARCH_GUIDED,
                                        guided.GuidedParams(search_every=every))
        tr = sim.simulate(world, np.random.default_rng(world.seed), chair=ch)
        o = ch.outcomes
        kept = [i for i in range(1, len(o)) if o[i] == KEPT]
        found = sum(x == kernel.FOUND for x in o)
        assert not tr.contacts and found >= 10
        if every == 1:
            assert not kept
        else:
            assert all(o[i - 1] == kernel.FOUND for i in kept)
            assert len(kept) >= 0.8 * found


def test_alone_the_plain_mpc_drives_and_is_not_struck_where_the_anchored_one_is():
    """circle_blind seed 20181 (tuning seed; the MPC arrives): after 3 s without a clear
    search motion the anchored MPC (u(0) held to its own last plan) is struck from the
    side at 10.9 s; with ``plain_alone`` those steps are the bench MPC's own and the
    chair arrives without contact. Recorded with the loop's saturation of the turn rate
    (``turn_row`` off; with it the anchored MPC arrives too), everyone passed on their
    own (``passing_group_gap`` 0) and a new threat's whole gap at once
    (``threat_gap_ramp`` 0)."""
    sc = job_scene(Job("circle_blind", 20181, "search_guided"))
    for plain in (False, True):
        world = episode_world(sc, "mpc")
        world = replace(world, mpc=replace(world.mpc, turn_row=False, passing_group_gap=0.0,
                                           threat_gap_ramp=0.0))
        ch = guided.search_guided_chair(world, guided.SEARCH_GUIDED,
                                        guided.GuidedParams(plain_alone=plain))
        tr = sim.simulate(world, np.random.default_rng(world.seed), chair=ch)
        assert (ch.plain is not None) == plain
        assert outcome_of(tr, sc.time_limit)[0] == ("success" if plain else "collision")
        assert bool(tr.contacts) != plain


def test_an_anchor_scale_is_the_qp_of_the_scaled_weight():
    """``PassingState.anchor_scale`` s (the fade's share): the step's command equals that
    of a controller built with ``chair_jerk_weight`` s w (same anchor), for s 0.35, 0
    and 1 (the u(0) block, its inverse and the solver's factor follow it)."""
    w = 3.0
    pose = np.zeros(3)
    u_c = np.array([0.5, 0.2 * 0.6])
    obs = Obstacles()  # no passing side to decide: one QP, no near-tie between sides

    def command(weight: float, scale: float | None) -> tuple[float, float]:
        ws = ctl.make_controller(replace(MP, chair_jerk_weight=weight), VP,
                                 np.array([[8.0, 0.0, np.nan]]))
        ctl.notify_applied(ws, 0.5, 0.0, pose)
        if scale is not None:
            ws.passing.anchor_scale = scale
        ws.passing.u_anchor = u_c
        out = ctl.controller_step(ws, pose, 0.5, obs)
        if scale is not None:
            assert ws.struct.anchor_scale == scale
            # the inverse of the constant part (the seed's), C's jerk cost aside
            np.testing.assert_allclose(ws.struct.P_uu_inv @ ws.struct.P_uu0,
                                       np.eye(2 * MP.horizon), atol=1e-9)
        return out.v, out.w

    cmds = {s: command(w, s) for s in (0.35, 0.0, 1.0)}
    for s, vw in cmds.items():
        np.testing.assert_allclose(vw, command(s * w, None), atol=1e-6)
    assert abs(cmds[1.0][1] - cmds[0.0][1]) > 0.05  # the anchor moves the command


def test_the_fade_ramps_the_anchor_and_blends_the_reference():
    """``fade_s`` 1 s, ``fade_out_s`` 0.4 s (tau 0.2 s): the share rises by 0.2 a step
    while the search's motion is clear and falls by 0.5 while not, is the MPC's
    ``anchor_scale``, and the guide's reference is blended by it (``Guide.blend``); no
    second MPC."""
    ch = _chair(fade_s=1.0, plain_alone=True)
    assert ch.plain is None
    g = _turning_guide(MP, np.zeros(3))
    shares = []
    for clear in (1, 1, 1, 0, 1, 1, 1, 1, 1, 0, 0, 0):
        out = ch._faded(g if clear else None)
        shares.append(ch.mpc.ws.passing.anchor_scale)
        assert (out is None) == (not clear)
        if out is not None:
            assert out.blend == shares[-1]
    np.testing.assert_allclose(shares, [0.2, 0.4, 0.6, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0, 0.5,
                                        0.0, 0.0], atol=1e-12)
    own = np.array([8.0, 0.0])
    ref, u_ref = mg.blended(replace(g, blend=0.25), own, None)
    np.testing.assert_allclose(ref, 0.25 * g.p_ref + 0.75 * own, atol=1e-12)
    np.testing.assert_allclose(u_ref, 0.25 * g.u_ref, atol=1e-12)
