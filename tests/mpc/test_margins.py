"""Footprint margins of the MPC's point-P formulation (``footprint: point``): the wall
half-planes' hard tightening (``wall_margin``), the split of the soft tightening dl, and
the on-the-spot turn guard (``mpc.controller``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hawheel_core import collision
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc.controller import (
    KIND_WALL,
    STATUS_TURNING,
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.mpc.sweep import turn_is_free
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, saturate_command

SOUTH = np.array([[0.0, 3.55], [10.0, 3.55], [10.0, 3.75], [0.0, 3.75]])
NORTH = np.array([[0.0, 6.25], [10.0, 6.25], [10.0, 6.45], [0.0, 6.45]])


def test_tighten_moves_the_selected_rows_by_exactly_the_margin():
    rng = np.random.default_rng(1)
    S, n1 = 3, 5
    h = rng.normal(size=(S, n1, 2))
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    xi0 = np.array([0.3, -0.2])
    clear = np.array([2.0, 0.15, 3.0])  # slot 1 is closer than the margin
    lim = np.einsum("snk,k->sn", h, xi0) + clear[:, None]
    hp = cons.HalfPlanes(h, lim, np.zeros((S, n1), int), np.ones((S, n1), bool),
                         np.zeros((S, n1), bool))
    out = cons.tighten(hp, np.array([True, True, False]), 0.4, xi0)
    np.testing.assert_allclose(hp.l[0] - out.l[0], 0.4)  # margin |h| with |h| = 1
    np.testing.assert_allclose(hp.l[1] - out.l[1], 0.15)  # capped at the clearance
    np.testing.assert_array_equal(out.l[2], hp.l[2])  # not a selected slot
    np.testing.assert_array_equal(out.h, hp.h)


def _corridor_step(margin: float):
    p = replace(MpcParams(), wall_margin=margin, footprint="point")
    ws = make_controller(p, VehicleParams(), np.array([[6.5, 5.0, np.nan]]), wall_slots=2)
    out = controller_step(ws, np.array([1.5, 5.0, 0.0]), 0.0, Obstacles(walls=(SOUTH, NORTH)))
    return out


def test_wall_rows_reported_tightened_by_the_margin():
    """Same step with margin 0 and 0.4: the wall rows' lines differ by exactly 0.4 m
    (P is 1.25 m from each wall face, farther than the margin)."""
    a, b = _corridor_step(0.0), _corridor_step(0.4)
    wall_a = a.slot_kind[a.halfplane_slot] == KIND_WALL
    wall_b = b.slot_kind[b.halfplane_slot] == KIND_WALL
    assert wall_a.sum() == wall_b.sum() > 0
    np.testing.assert_allclose(b.halfplane_h[wall_b], a.halfplane_h[wall_a], atol=1e-12)
    np.testing.assert_allclose(a.halfplane_l[wall_a] - b.halfplane_l[wall_b], 0.4, atol=1e-12)


def _corridor_run(margin: float, steps: int = 90, footprint: str = "point",
                  guard: bool = False) -> float:
    """Closed loop towards a goal 0.25 m from the south wall face; min wall clearance.
    Without the soft tightening (which alone keeps P dl from a wall when it is cheap)
    and, unless ``guard``, without the sweep guard (``mpc.sweep``): the rows alone."""
    p = replace(MpcParams(), wall_margin=margin, soft_position=False, footprint=footprint,
                time_limit=1e3,  # no wall-clock cap: the answer must not depend on load
                sweep_guard=guard)
    vp = VehicleParams()
    ws = make_controller(p, vp, np.array([[6.5, 4.0, np.nan]]), wall_slots=2)
    pose = np.array([1.5, 5.0, 0.0])
    walls = (SOUTH, NORTH)
    segs = np.concatenate([np.stack([w, np.roll(w, -1, axis=0)], axis=1) for w in walls])
    worst = np.inf
    for _ in range(steps):
        out = controller_step(ws, pose, 0.0, Obstacles(walls=walls))
        v, w = saturate_command(out.v, out.w, vp)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
        worst = min(worst, collision.wall_clearance(pose, vp, segs))
    return worst


def test_corridor_run_keeps_the_footprint_off_the_wall():
    """Without the margin P may reach the wall face and the chair's side (0.33 m) is
    in the wall; with the default margin the footprint stays clear."""
    assert _corridor_run(0.0) <= 0.0
    assert _corridor_run(MpcParams().wall_margin) > 0.0
    # the sweep guard stops the chair short of the wall whatever the rows allow
    assert _corridor_run(0.0, guard=True) >= MpcParams().sweep_clearance - 0.01


def test_corridor_run_footprint_mode_needs_no_wall_margin():
    """``footprint: rectangle``: the wall rows move in by the chair's support, so even
    with ``wall_margin`` 0 the footprint stays off the wall."""
    assert _corridor_run(0.0, footprint="rectangle") > 0.0


def test_turn_on_the_spot_waits_when_the_swept_footprint_hits_a_wall():
    vp = VehicleParams()
    ws = make_controller(MpcParams(), vp, np.array([[5.0, 4.2, np.pi / 2]]), wall_slots=2)
    obs = Obstacles(walls=(SOUTH, NORTH))
    # Heading along the corridor, C 0.45 m from the south face: turning by 0.2 rad
    # swings the rear corner (0.525 m behind C) into the wall.
    pose = np.array([5.0, 4.2, 0.0])
    assert collision.wall_clearance(pose, vp, np.array([SOUTH[[0, 1]], SOUTH[[2, 3]]])) > 0
    assert not turn_is_free(ws, pose, 1.0, obs)
    # In the middle of the corridor the disc of the circumradius (0.62 m) is free.
    assert turn_is_free(ws, np.array([5.0, 5.0, 0.0]), 1.0, obs)
    # Reaching the goal at the wall: the controller turns with w = 0 (waits).
    ws.phase = 1  # posectl.PHASE_TURNING
    out = controller_step(ws, pose, 0.0, obs)
    assert out.status == STATUS_TURNING and out.w == 0.0
