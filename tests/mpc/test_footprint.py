"""Footprint tightening of the MPC's position rows (``mpc.footprint``) against known
geometry, and in closed loop against the thesis's point-P formulation."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hawheel_core import collision
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import footprint as fp
from hawheel_core.mpc.controller import Obstacles, controller_step, make_controller, notify_applied
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, point_p, saturate_command

VP = VehicleParams()  # 1.05 x 0.66 m, centred on C
EPS = 0.2
CORNERS = fp.corners_about_p(VP, EPS)  # x in [-0.725, 0.325], y in [-0.33, 0.33]


def _sigma(h, theta_lo, theta_hi=None):
    h = np.asarray(h, float).reshape(1, 1, 2)
    lo = np.array([theta_lo])
    hi = np.array([theta_lo if theta_hi is None else theta_hi])
    return float(fp.support(h, lo, hi, CORNERS)[0, 0])


def test_corners_about_p():
    np.testing.assert_allclose(CORNERS[:, 0].max(), 0.325)
    np.testing.assert_allclose(CORNERS[:, 0].min(), -0.725)
    np.testing.assert_allclose(np.abs(CORNERS[:, 1]), 0.33)


@pytest.mark.parametrize("h,theta,want", [
    ((1.0, 0.0), 0.0, 0.325),  # obstacle straight ahead at heading 0: the front
    ((0.0, 1.0), math.pi / 2, 0.325),  # straight ahead at heading 90 deg
    ((0.0, 1.0), 0.0, 0.33),  # to the left at heading 0: the side
    ((1.0, 0.0), math.pi / 2, 0.33),  # to the right at heading 90 deg
    ((-1.0, 0.0), 0.0, 0.725),  # behind
    ((0.0, -1.0), math.pi / 2, 0.725),  # behind at heading 90 deg
    ((math.sqrt(0.5), math.sqrt(0.5)), 0.0, (0.325 + 0.33) / math.sqrt(2.0)),  # ahead-left
])
def test_support_at_one_heading(h, theta, want):
    assert _sigma(h, theta) == pytest.approx(want, abs=1e-12)


def test_support_matches_brute_force_over_the_sweep():
    rng = np.random.default_rng(3)
    for _ in range(200):
        beta = rng.uniform(-np.pi, np.pi)
        lo = rng.uniform(-4.0, 4.0)
        hi = lo + rng.uniform(0.0, 1.5)
        h = np.array([math.cos(beta), math.sin(beta)])
        phi = np.linspace(lo, hi, 2001)
        c, s = np.cos(phi), np.sin(phi)
        # h' R(phi) f for every corner f and heading phi
        rot = (h[0] * c + h[1] * s)[:, None] * CORNERS[None, :, 0] + \
              (-h[0] * s + h[1] * c)[:, None] * CORNERS[None, :, 1]
        assert _sigma(h, lo, hi) == pytest.approx(rot.max(), abs=1e-5)


def test_turning_on_the_spot_reaches_the_rear_corner():
    """Obstacle ahead-left; the sweep over a half turn contains the heading at which the
    rear corner (0.792 m from P) points at it."""
    rear = math.hypot(0.725, 0.33)
    assert _sigma((1.0, 0.0), 0.0, math.pi) == pytest.approx(rear, abs=1e-12)
    assert _sigma((1.0, 0.0), 0.0, 0.0) == pytest.approx(0.325)


def test_predicted_headings_follow_the_inverse_feedback_linearisation():
    # P moved sideways (left) at eps w: the chair turns at w, clipped to w_max.
    u = np.tile([0.0, 0.1], (3, 1))
    th = fp.predicted_headings(0.0, u, EPS, 0.2, 1.0)
    assert th[1] == pytest.approx(0.2 * 0.1 / EPS)
    u_fast = np.tile([0.0, 1.0], (2, 1))
    th = fp.predicted_headings(0.0, u_fast, EPS, 0.2, 1.0)
    assert th[1] == pytest.approx(0.2)  # w = 5 rad/s clipped to 1
    straight = fp.predicted_headings(0.7, np.tile([math.cos(0.7), math.sin(0.7)], (4, 1)),
                                     EPS, 0.2, 1.0)
    np.testing.assert_allclose(straight, 0.7)


def test_intervals_hold_neighbours_and_the_first_turn():
    th = np.array([0.0, 0.0, 0.1, 0.3, 0.3])
    lo, hi = fp.heading_intervals(th, 0.2)
    np.testing.assert_allclose(lo, [0.0, -0.2, 0.0, 0.1, 0.3])
    np.testing.assert_allclose(hi, [0.0, 0.2, 0.3, 0.3, 0.3])


def _row_at_step1(params: MpcParams, ped: np.ndarray, pose: np.ndarray):
    ws = make_controller(replace(params, soft_position=False), VP,
                         np.array([[10.0, pose[1], np.nan]]))
    out = controller_step(ws, pose, 0.0, Obstacles(ped_pos=ped[None], ped_vel=np.zeros((1, 2))))
    sel = out.halfplane_step == 1
    return out.halfplane_h[sel][0], out.halfplane_l[sel][0]


def test_controller_rows_move_in_by_the_support():
    """A still pedestrian straight ahead: the step-1 row's limit is the point-P one less
    the support over the first step's reachable turn (+-w_max tau about heading 0)."""
    pose = np.array([0.0, 0.0, 0.0])
    ped = np.array([3.0, 0.0])
    h_pt, l_pt = _row_at_step1(replace(MpcParams(), footprint="point"), ped, pose)
    h_fp, l_fp = _row_at_step1(MpcParams(), ped, pose)
    np.testing.assert_allclose(h_fp, h_pt, atol=1e-12)
    want = _sigma(h_pt, -0.2, 0.2)
    assert l_pt - l_fp == pytest.approx(want, abs=1e-9)
    assert want > 0.325  # the front, plus the front corner turned by 0.2 rad


def _pass_run(footprint: str, steps: int = 80) -> float:
    """A still box on the path with P aimed 0.5 m beside it (hard rows only): the
    smallest footprint clearance to the body disc (the QP's rows alone: no guide, no
    evasion, no guard, which would steer or brake the point formulation before its side
    touches)."""
    p = replace(MpcParams(), footprint=footprint, soft_position=False, time_limit=1e3,
                evade="off", guard_decel=0.0, guide="off", fault_guard=False)
    ped = np.array([3.0, 0.5])
    ws = make_controller(p, VP, np.array([[6.0, 0.0, np.nan]]))
    pose = np.array([0.0, 0.0, 0.0])
    worst = np.inf
    obs = Obstacles(ped_pos=ped[None], ped_vel=np.zeros((1, 2)))
    for _ in range(steps):
        out = controller_step(ws, pose, 0.0, obs)
        v, w = saturate_command(out.v, out.w, VP)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
        worst = min(worst, float(collision.disc_clearance(pose, VP, ped[None], 0.25)[0]))
    assert np.hypot(*(point_p(pose, p.eps) - [6.0 + p.eps, 0.0])) < 0.5  # it got past
    return worst


def test_closed_loop_point_touches_and_footprint_does_not():
    """P passes the box's face (0.25 m from its centre) with its side 0.33 m away: the
    point formulation's chair side enters the body disc, the footprint's does not."""
    assert _pass_run("point") < 0.0
    assert _pass_run("rectangle") > 0.0


def _diamond(centre, velocity) -> cons.SlotGeometry:
    """A pedestrian's 0.5 m box moving along x (a vertex ahead, ``phi0`` = velocity)."""
    off = cons.point_offsets(np.array([0.25 * math.sqrt(2.0)]), np.array([4]),
                             np.array([math.atan2(velocity[1], velocity[0])]), 4)
    c = np.asarray(centre, float)[None, None, :]
    return cons.SlotGeometry(c, off, np.asarray(velocity, float)[None, :],
                             np.array([True]), np.array([True]))


def test_chair_cone_keeps_the_face_where_p_cone_calls_the_approach_safe():
    """Robot 0.3 m right of an oncoming box's axis, drifting further right: vR passes just
    outside P's cone, so the thesis replaces the face by the end-point line, nearly a
    front wall (h ~ +x) that comes at the robot at the pedestrian's speed; the cone of
    the box grown by half the chair's length at its vertices holds vR and keeps the
    face, along which P can step aside."""
    g = _diamond((3.0, 0.0), (-0.7, 0.0))
    r, v = np.array([[0.0, -0.3]]), np.array([[0.3, -0.1]])
    thesis = cons.halfplanes(g, r, v)
    chair = cons.halfplanes(g, r, v, VP.length / 2.0, VP.width / 2.0)
    assert not thesis.dangerous[0, 0]
    assert thesis.h[0, 0, 0] > 0.99
    assert chair.dangerous[0, 0]
    np.testing.assert_allclose(chair.h[0, 0], [math.sqrt(0.5), math.sqrt(0.5)], atol=1e-9)


def test_pass_bias_picks_the_right_hand_face_near_a_tie_only():
    """Head-on at the box's vertex the two front faces tie; the bias takes the right-hand
    one (edge 0, pedestrian on the chair's left) within W/2 of the axis at every solve,
    where the thesis's choice flips with the sign of a few centimetres."""
    g = _diamond((3.0, 0.0), (-0.7, 0.0))
    v = np.array([[0.3, 0.0]])
    assert cons.halfplanes(g, np.array([[0.0, 0.05]]), v).edge[0, 0] == 3
    assert cons.halfplanes(g, np.array([[0.0, -0.05]]), v).edge[0, 0] == 0
    for y in (-0.05, 0.0, 0.05, 0.2):
        assert cons.halfplanes(g, np.array([[0.0, y]]), v, 0.525, 0.33).edge[0, 0] == 0
    assert cons.halfplanes(g, np.array([[0.0, 1.5]]), v, 0.525, 0.33).edge[0, 0] == 3


def test_safe_approach_line_holds_the_whole_box_in_footprint_mode():
    """A box moving away sideways (not a dangerous approach): the thesis's end-point line
    passes through the nearest vertex normal to Pm - r; the footprint mode moves it to
    the box's nearest point along that normal, so every vertex is on the far side."""
    g = _diamond((2.0, 1.0), (0.0, 1.0))
    r, v = np.array([[0.0, 0.0]]), np.array([[0.0, 0.0]])
    hp = cons.halfplanes(g, r, v, 0.525, 0.33)
    assert not hp.dangerous[0, 0]
    verts = g.centre[0, 0] + g.offsets[0]
    h, lim = hp.h[0, 0], hp.l[0, 0]
    assert np.all(verts @ h >= lim - 1e-12)
    assert np.min(verts @ h) == pytest.approx(lim)
    assert h @ r[0] <= lim  # the robot's side


def test_nearest_point_wall_rows():
    """A wall rectangle [0, 2] x [0, 0.2]: beside its face the row is the face line; past
    its corner it is the line through the corner normal to corner - r (P can slide round
    the corner), where the thesis's farthest face would block one direction."""
    verts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.2], [0.0, 0.2]])
    c = verts.mean(axis=0)
    g = cons.SlotGeometry(c[None, None, :] + np.zeros((1, 2, 2)), (verts - c)[None],
                          np.zeros((1, 2)), np.array([False]), np.array([True]))
    r = np.array([[1.0, -0.5], [2.4, -0.3]])
    v = np.zeros((2, 2))
    hp = cons.halfplanes(g, r, v, 0.525, 0.33, True)
    np.testing.assert_allclose(hp.h[0, 0], [0.0, 1.0], atol=1e-12)  # y <= 0
    assert hp.l[0, 0] == pytest.approx(0.0)
    np.testing.assert_allclose(hp.h[0, 1], [-0.8, 0.6], atol=1e-12)  # towards (2, 0)
    assert hp.l[0, 1] == pytest.approx(-0.8 * 2.0)
    thesis = cons.halfplanes(g, r, v)
    np.testing.assert_allclose(thesis.h[0, 1], [-1.0, 0.0], atol=1e-12)  # end face x >= 2


def _beside_box(p_xy, n1=4):
    """A walker's box (the thesis's 4-gon, a vertex along its velocity (-0.7, 0), side
    0.5 m) at the origin and P at ``p_xy`` driving +x at 0.6 m/s, heading 0: the
    footprint-mode rows, their supports and ``lane_rows``' answer."""
    a = 0.25 * math.sqrt(2.0)
    vel = np.array([[-0.7, 0.0]])
    off = cons.point_offsets(np.array([a]), np.array([4]), np.array([math.pi]), 4)
    geom = cons.SlotGeometry(np.zeros((1, n1, 2)), off, vel, np.ones(1, bool), np.ones(1, bool))
    robot = np.repeat(np.array(p_xy, float)[None], n1, axis=0)
    rvel = np.repeat(np.array([[0.6, 0.0]]), n1, axis=0)
    hp = cons.halfplanes(geom, robot, rvel, VP.length / 2.0, VP.width / 2.0, True)
    lo = hi = np.zeros(n1)
    sigma = fp.support(hp.h, lo, hi, CORNERS)
    out = fp.lane_rows(hp.h, hp.l, sigma, robot, rvel, geom.centre, off, vel, lo, hi, CORNERS,
                       ~hp.inside)
    return a, hp, sigma, out


def test_lane_line_replaces_the_face_that_cuts_the_rear_beside_a_box():
    """P 0.1 m past the box's south vertex, the chair's side 0.016 m below it: the face
    P's edge choice takes cuts the chair's rear (clearance < 0); the lane line y = -a
    keeps the whole footprint clear, and a brute-force check agrees."""
    a, hp, sigma, (h, lim, sig, swap) = _beside_box((0.1, -0.7))
    p = np.array([0.1, -0.7])
    assert np.all(hp.l[0] - hp.h[0] @ p - sigma[0] < 0.0)  # the thesis's row: crossed
    assert swap.all()
    np.testing.assert_allclose(h[0], np.tile([0.0, 1.0], (4, 1)), atol=1e-12)
    np.testing.assert_allclose(lim[0], -a, atol=1e-12)
    np.testing.assert_allclose(sig[0], 0.33, atol=1e-12)
    clear = lim[0] - h[0] @ p - sig[0]
    np.testing.assert_allclose(clear, 0.7 - a - 0.33, atol=1e-12)
    # brute force: every footprint corner on the chair's side of the line, every box
    # vertex on the other
    feet = p + CORNERS
    box = cons.point_offsets(np.array([a]), np.array([4]), np.array([math.pi]), 4)[0]
    assert np.all(feet @ h[0, 0] <= lim[0, 0] + 1e-12)
    assert np.all(box @ h[0, 0] >= lim[0, 0] - 1e-12)


def test_lane_line_leaves_the_face_of_an_approach():
    """The chair straight ahead of the box, 2 m off: the face stands (the lane line
    would cut through the footprint)."""
    _, hp, _, (h, lim, _, swap) = _beside_box((-2.0, 0.0))
    assert not swap.any()
    np.testing.assert_array_equal(h, hp.h)
    np.testing.assert_array_equal(lim, hp.l)


def test_lane_support_is_the_half_width_beyond_the_executed_steps():
    """Steps 0 and 1 keep the heading interval's support (the executed command); from
    step 2 the chair is taken along the lane: the half width."""
    n1 = 5
    a = 0.25 * math.sqrt(2.0)
    vel = np.array([[-0.7, 0.0]])
    off = cons.point_offsets(np.array([a]), np.array([4]), np.array([math.pi]), 4)
    geom = cons.SlotGeometry(np.zeros((1, n1, 2)), off, vel, np.ones(1, bool), np.ones(1, bool))
    robot = np.repeat(np.array([[0.1, -0.9]]), n1, axis=0)
    rvel = np.repeat(np.array([[0.6, 0.0]]), n1, axis=0)
    hp = cons.halfplanes(geom, robot, rvel, VP.length / 2.0, VP.width / 2.0, True)
    lo, hi = np.full(n1, -0.3), np.full(n1, -0.1)  # a chair nosing down to the right
    sigma = fp.support(hp.h, lo, hi, CORNERS)
    _, _, sig, swap = fp.lane_rows(hp.h, hp.l, sigma, robot, rvel, geom.centre, off, vel,
                                   lo, hi, CORNERS, ~hp.inside)
    assert swap.all()
    want01 = _sigma([0.0, 1.0], -0.3, -0.1)  # the rear corner raised by the tilt
    assert want01 > 0.5
    np.testing.assert_allclose(sig[0, :2], want01, atol=1e-12)
    np.testing.assert_allclose(sig[0, 2:], 0.33, atol=1e-12)
