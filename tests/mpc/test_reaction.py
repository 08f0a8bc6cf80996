"""Who gives way to the chair (``mpc.reaction``) and where the controller uses it."""

import numpy as np
import pytest

from hawheel_core.mpc import density as mdensity
from hawheel_core.mpc import reaction as mreact
from hawheel_core.mpc.controller import Obstacles, controller_step, make_controller
from hawheel_core.params import MpcParams, VehicleParams

P = MpcParams(react_share=0.2, react_pool=0.0)
TAU = 0.2


def _walk(p: MpcParams, pos: np.ndarray, vel: np.ndarray, respond, steps: int = 10,
          others: np.ndarray | None = None) -> mreact.Reactions:
    """A walker from ``pos`` at ``vel`` and a chair from the origin at 0.5 m/s east;
    each step the walker's velocity becomes ``respond(vel, u)`` (u: ORCA's need against
    the chair then). ``others``: people standing still."""
    r = mreact.Reactions(p.react_window)
    chair, chair_vel = np.zeros(2), np.array([0.5, 0.0])
    still = np.zeros((0, 2)) if others is None else others
    for k in range(steps):
        r.observe(p, k * TAU, np.vstack([pos, still]), np.vstack([vel, 0 * still]), chair,
                  chair_vel)
        u = mreact.orca_need((pos - chair)[None], (vel - chair_vel)[None], p.react_radius,
                             p.react_horizon)[0]
        vel = respond(vel, u)
        pos = pos + TAU * vel
        chair = chair + TAU * chair_vel
    return r


def test_orca_need_is_the_shortest_way_out_of_the_velocity_obstacle():
    """Brute force: ``v + u`` is on the truncated cone's boundary (just outside, while a
    bit less of u is inside), and no direction leaves it with a shorter change."""
    rng = np.random.default_rng(3)
    R, T = 0.9, 5.0
    checked = 0
    for _ in range(200):
        rel = rng.uniform(-5.0, 5.0, 2)
        v = -rel / np.hypot(*rel) * rng.uniform(0.2, 1.5) + rng.normal(0.0, 0.2, 2)
        if np.hypot(*rel) <= R:
            continue
        u = mreact.orca_need(rel[None], v[None], R, T)[0]
        inside = mreact.inside(-rel, v, R, T)
        if not inside:
            assert np.all(u == 0.0)
            continue
        checked += 1
        n = np.hypot(*u)
        assert not mreact.inside(-rel, v + 1.001 * u, R, T)
        assert mreact.inside(-rel, v + 0.99 * u, R, T)
        a = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
        dirs = np.stack([np.cos(a), np.sin(a)], 1)
        assert mreact.inside(-rel, v[None] + 0.98 * n * dirs, R, T).all()
    assert checked > 20


def test_a_walker_who_deflects_away_gets_a_high_share_a_straight_one_none():
    """Head-on at 4 m: a walker taking half of ORCA's need each step (ORCA's reciprocal
    share) gets ~0.5 and counts as reacting; a straight walker 0; one who turns into
    the chair's way 0 (clipped)."""
    pos, vel = np.array([4.0, 0.1]), np.array([-1.0, 0.0])
    half = _walk(P, pos, vel, lambda v, u: v + 0.5 * u)
    straight = _walk(P, pos, vel, lambda v, u: v)
    towards = _walk(P, pos, vel, lambda v, u: v - 0.3 * u)
    assert half.gain[0] / half.need[0] == pytest.approx(0.5, abs=0.02)
    conf = min(1.0, half.seen[0] / P.react_evidence)
    assert half.share(P)[0] == pytest.approx(0.5 * conf, abs=0.02)
    assert mreact.reacts(P, half.share(P), 1)[0]
    assert straight.share(P)[0] == 0.0
    assert not mreact.reacts(P, straight.share(P), 1)[0]
    assert towards.share(P)[0] == 0.0


def test_the_prior_counts_everyone_until_a_walker_is_seen_keeping_course():
    """``react_prior``: before any evidence every walker counts as giving way; a straight
    walker, once the conflict has lasted ``react_evidence``, is revoked; the ORCA-share
    walker stays. Without the prior nobody counts before the evidence shows it."""
    prior = MpcParams(react_share=0.2, react_pool=0.0, react_prior=True)
    pos, vel = np.array([4.0, 0.1]), np.array([-1.0, 0.0])
    fresh = mreact.Reactions(prior.react_window)
    fresh.observe(prior, 0.0, pos[None], vel[None], np.zeros(2), np.array([0.5, 0.0]))
    share, conf = fresh.evidence(prior)
    assert conf[0] == 0.0
    assert mreact.reacts(prior, share, 1, conf)[0]
    assert not mreact.reacts(P, fresh.share(P), 1)[0]
    straight = _walk(prior, pos, vel, lambda v, u: v)
    share, conf = straight.evidence(prior)
    assert conf[0] == 1.0 and share[0] == 0.0
    assert not mreact.reacts(prior, share, 1, conf)[0]
    half = _walk(prior, pos, vel, lambda v, u: v + 0.5 * u)
    assert mreact.reacts(prior, *half.evidence(prior)[:1], 1, half.evidence(prior)[1])[0]


def test_a_walker_busy_with_someone_else_gives_no_evidence():
    """The same deflecting walker with a person standing on their line 1.5 m ahead: the
    change may be for that person, so there is no evidence (share 0)."""
    pos, vel = np.array([4.0, 0.1]), np.array([-1.0, 0.0])
    r = _walk(P, pos, vel, lambda v, u: v + 0.5 * u, steps=4, others=np.array([[2.5, 0.1]]))
    assert r.seen[0] == 0.0
    assert r.share(P)[0] == 0.0


def test_the_share_needs_evidence_and_forgets_it(monkeypatch):
    """One step of conflict is a fraction of the confidence (``react_evidence``); the
    evidence fades over ``react_window`` once there is no conflict (a walker seen for
    the first time counts at once here: ``CALM_S`` 0)."""
    monkeypatch.setattr(mreact, "CALM_S", 0.0)
    p = MpcParams(react_share=0.2, react_evidence=1.0, react_window=1.0, react_pool=0.0)
    r = mreact.Reactions(p.react_window)
    chair_v = np.array([0.5, 0.0])
    pos, vel = np.array([4.0, 0.1]), np.array([-1.0, 0.0])
    r.observe(p, 0.0, pos[None], vel[None], np.zeros(2), chair_v)
    u = mreact.orca_need(pos[None], (vel - chair_v)[None], p.react_radius, p.react_horizon)[0]
    vel = vel + 0.5 * u
    pos = pos + TAU * vel
    r.observe(p, TAU, pos[None], vel[None], TAU * chair_v, chair_v)
    assert r.seen[0] == pytest.approx(TAU)
    assert r.share(p)[0] == pytest.approx(0.5 * TAU / p.react_evidence, rel=1e-6)
    before = r.seen[0]
    r.observe(p, 2 * TAU, (pos + np.array([0.0, 5.0]))[None], vel[None], 2 * TAU * chair_v,
              np.zeros(2))  # far off: no association, a new person
    assert r.seen[0] == 0.0 and before > 0.0


def test_weighted_soft_count_by_hand():
    d = np.array([0.5, 1.5, 2.25, 3.0])
    w = np.array([1.0, 0.0, 0.5, 1.0])
    assert mdensity.soft_count(d, 2.0, 1.0, w) == pytest.approx(1.0 + 0.0 + 0.5 * 0.25)
    assert mdensity.soft_count(d, 2.0, 0.0, w) == pytest.approx(1.0)
    assert mdensity.soft_count(d, 2.0, 1.0) == pytest.approx(1 + 1 + 0.25)


def _run(p: MpcParams, steps: int) -> list:
    """The chair at rest at the origin heading east to (16, 0), a walker 9 m ahead
    walking at it; the walker gives way by half of ORCA's need each step."""
    vp = VehicleParams()
    ws = make_controller(p, vp, np.array([[16.0, 0.0, np.nan]]))
    pose = np.zeros(3)
    pos, vel = np.array([9.0, 0.05]), np.array([-1.0, 0.0])
    out = []
    for _ in range(steps):
        o = controller_step(ws, pose, 0.0, Obstacles(ped_pos=pos[None], ped_vel=vel[None]))
        cv = np.array([o.v * np.cos(pose[2]), o.v * np.sin(pose[2])])
        ws.chair_vel[0] = cv
        u = mreact.orca_need((pos - pose[:2])[None], (vel - cv)[None], p.react_radius,
                             p.react_horizon)[0]
        vel = vel + 0.5 * u
        pos = pos + TAU * vel
        pose = pose + TAU * np.array([cv[0], cv[1], o.w])
        out.append(None if ws.react is None else bool(ws.react[0]))
    return out


def test_the_controller_estimates_only_when_asked():
    """``react_share`` 0 (default): no estimate (``ws.react`` None); on: the walker who
    gives way is told as reacting within a few steps."""
    assert _run(MpcParams(time_limit=10.0), 5) == [None] * 5
    seen = _run(MpcParams(time_limit=10.0, react_share=0.2), 25)
    assert seen[0] is False and any(seen)


def _told_chair(world):
    """An MPC chair that records, each step, which people it tells as giving way."""
    from hawheel_core import sim
    from hawheel_core.agents.chairs import MpcChair

    class Told(MpcChair):
        def step(self, pose, speed, seen):
            out = super().step(pose, speed, seen)
            self.told.append(np.zeros(0, bool) if self.ws.react is None
                             else self.ws.react.copy())
            return out

    chair = Told(world.mpc, world.robot.vehicle, sim.waypoints_of(world, None))
    chair.told = []
    return chair


def _episode(suite: str, seed: int, **over):
    import dataclasses

    from hawheel_core import sim
    from hawheel_core.bench.episode import Episode, episode_world, outcome_of
    from hawheel_core.bench.metrics import episode_metrics
    from hawheel_core.bench.runner import DETERMINISTIC_QP_TIME_S
    from hawheel_core.bench.scenes import make_scene

    scene = make_scene(suite, seed)
    mpc = dataclasses.replace(scene.world.mpc, time_limit=DETERMINISTIC_QP_TIME_S, **over)
    scene = dataclasses.replace(scene, world=dataclasses.replace(scene.world, mpc=mpc))
    world = episode_world(scene, "mpc")
    told = _told_chair(world)
    trace = sim.simulate(world, np.random.default_rng(world.seed), chair=told)
    outcome, end_t = outcome_of(trace, scene.time_limit)
    ep = Episode(scene=scene, planner="mpc", outcome=outcome, trace=trace, end_t=end_t)
    return trace, outcome, episode_metrics(ep), told.told


REACT = dict(react_share=0.2, passing_group_gap=0.0)  # as recorded: each on their own


def test_circle_walkers_who_see_the_chair_are_told_and_blind_ones_are_not():
    """``circle`` 20006 (tuning seed; walkers meet the chair head-on): the ORCA
    walkers who see the chair are told as giving way and the chair still reaches the
    goal without contact; in ``circle_blind`` 20003 (the same kind
    of walkers, ignoring the chair) nobody is told at any step."""
    trace, outcome, _, told = _episode("circle", 20006, **REACT)
    assert outcome.value == "success" and not trace.contacts
    assert any(t.any() for t in told)
    _, _, _, told_blind = _episode("circle_blind", 20003, **REACT)
    assert not any(t.any() for t in told_blind)
