"""The controller in closed loop (mpc.controller)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hawheel_core.mpc.activeset import ActiveSetWorkspace
from hawheel_core.mpc.controller import (
    STATUS_FAILED,
    STATUS_NAMES,
    STATUS_VIOLATION,
    TURN_JERK_V_MIN,
    ControllerWorkspace,
    Obstacles,
    controller_step,
    make_controller,
    notify_applied,
)
from hawheel_core.mpc.solver import INFEASIBLE, SOLVED, OsqpWorkspace
from hawheel_core.params import MpcParams, VehicleParams
from hawheel_core.vehicle import integrate_unicycle, point_p, saturate_command

# No wall-clock cap in tests (as in the simulator): the answer must not depend on load.
P, VP = replace(MpcParams(), time_limit=1e3), VehicleParams()


def _loop(ws: ControllerWorkspace, pose: np.ndarray, steps: int, model: str,
          obstacles=None) -> tuple[list, list]:
    """Closed loop; returns the poses (after each step) and the outputs (each with the
    applied command the step started from, as ``out.u_last``)."""
    poses, outs = [pose.copy()], []
    for k in range(steps):
        obs = obstacles(k) if obstacles else Obstacles()
        u_last = ws.u_last.copy()
        out = controller_step(ws, pose, 0.0, obs)
        object.__setattr__(out, "u_last", u_last)
        outs.append(out)
        if model == "particle":
            pp = point_p(pose, P.eps) + P.tau * out.u
            pose = np.array([pp[0] - P.eps, pp[1], 0.0])
            notify_applied(ws, out.u[0], out.u[1] / P.eps, np.zeros(3))
        else:
            v, w = saturate_command(out.v, out.w, VP)
            notify_applied(ws, v, w, pose)
            pose = integrate_unicycle(pose, v, w, P.tau)
        poses.append(pose.copy())
        if out.done:
            break
    return poses, outs


@pytest.mark.parametrize("model,theta0,backend", [
    ("particle", 0.0, "activeset"), ("unicycle", 0.6, "activeset"),
    ("particle", 0.0, "osqp"), ("unicycle", 0.6, "osqp"), ("unicycle", -0.4, "thesis")])
def test_converges_monotonically_with_defaults(model: str, theta0: float, backend: str) -> None:
    p = replace(P, speed_mode="thesis") if backend == "thesis" else replace(P, backend=backend)
    _converges_monotonically(p, model, theta0, backend)


@pytest.mark.parametrize("model,theta0", [("particle", 0.0), ("unicycle", 0.6)])
@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_converges_monotonically_with_the_chair_jerk_cost(model: str, theta0: float,
                                                          backend: str) -> None:
    """With C's jerk priced over the horizon (``horizon_jerk_weight``, opt-in) the chair
    still stops at the goal without overshooting it, on both backends (OSQP at its
    default tolerance overshot and crept: it polishes when the Hessian varies)."""
    p = replace(P, backend=backend, horizon_jerk_weight=0.5)
    _converges_monotonically(p, model, theta0, backend)


def _converges_monotonically(p: MpcParams, model: str, theta0: float, backend: str) -> None:
    goal = np.array([4.0, 3.0])
    # The particle is P itself (heading fixed at 0): u maps to (v, w) by T(0)^-1 exactly.
    # Its heading never follows the motion, so the reverse bound (about the unicycle's
    # zero dynamics) does not apply to it.
    if model == "particle":
        p = replace(p, reverse_speed=np.inf)
    ws = make_controller(p, VP, np.array([[goal[0], goal[1], np.nan]]),
                         midpoint=model != "particle" and backend == "activeset")
    poses, outs = _loop(ws, np.array([0.0, 0.0, theta0]), 300, model)
    dist = np.array([np.linalg.norm(q[:2] - goal) for q in poses])
    assert outs[-1].done
    assert dist[-1] <= P.goal_tolerance
    assert np.all(np.diff(dist) <= 1e-9), "distance to the goal must never grow"
    # Limits: |u| within v_max (+1%), per-axis speed change within dv_max plus the
    # acceleration slack of that step (thesis 4.5.3), which never exceeds dv_sl_max.
    u = np.array([o.u for o in outs])
    # thesis mode bounds |u| only along the previous velocity (per-axis when slow).
    vmax = P.v_max * (np.sqrt(2.0) if backend == "thesis" else 1.01)
    assert np.all(np.linalg.norm(u, axis=1) <= vmax)
    du = np.abs(u - np.array([o.u_last for o in outs]))
    s_acc = np.array([o.s_acc for o in outs])
    tol = 1e-3 if backend == "osqp" else 1e-6  # OSQP: eps_abs/eps_rel 1e-4
    assert np.all(du <= P.dv_max + s_acc + tol)
    assert np.all(s_acc <= P.dv_sl_max + 1e-6)
    assert all(o.status in (0, 1) for o in outs[:-1])


def _snapshot_qp(ws: ControllerWorkspace, hard: bool) -> np.ndarray | None:
    """Re-solve the QP of the last step, with the exact-penalty slack pinned to 0 if hard."""
    st = ws.struct
    u = st.u.copy()
    if hard:
        u[st.layout.r_e:st.layout.m] = 0.0
    # Exact reference: the dual active-set method (finite, with an infeasibility
    # certificate); OSQP must agree with it when the problem is feasible.
    exact = ActiveSetWorkspace(max_iter=100000, time_limit=100.0)
    exact.setup(st.P, st.q, st.a_matrix(), st.l, u)
    res = exact.solve()
    if res.status == SOLVED:
        # OSQP at eps 1e-7 (8-18k iterations); it stalls on some passing-side QPs (no
        # convergence in 200k at 1e-7 or 1e-6): then at 1e-5 (~6k), value within 0.5 %.
        for eps, cap in ((1e-7, 40000), (1e-5, 100000)):
            admm = OsqpWorkspace(eps_abs=eps, eps_rel=eps, max_iter=cap, time_limit=100.0,
                                 polishing=True)
            admm.setup(st.P, st.q, st.a_matrix(), st.l, u)
            other = admm.solve()
            if other.usable:
                break
        assert other.usable
        rel = 1e-3 if eps < 1e-6 else 5e-3
        # Compare optimal values (OSQP's x is only accurate to its tolerances, and the
        # e >= 0 bounds carry multipliers ~w1, so 1e-7 of slack is worth 1e-2 of cost).
        p_full = st.P.toarray()
        p_full = p_full + np.triu(p_full, 1).T

        def cost(x: np.ndarray) -> float:
            return float(0.5 * x @ p_full @ x + st.q @ x)

        assert cost(other.x) == pytest.approx(cost(res.x), rel=rel, abs=1e-3)
        return res.x
    assert res.status == INFEASIBLE
    return None


def _two_peds(k: int) -> Obstacles:
    t = 0.2 * k
    pos = np.array([[3.0 - 0.5 * t, 2.2], [5.0, 0.5 + 0.3 * t]])
    vel = np.array([[-0.5, 0.0], [0.0, 0.3]])
    return Obstacles(ped_pos=pos, ped_vel=vel)


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_exact_penalty_zero_when_thesis_problem_feasible(backend: str) -> None:
    # the goal regulation's QPs (the guide's reference, ``mpc.guide``, is not what is
    # checked here, and OSQP stalls at 1e-7 on some of its QPs)
    ws = make_controller(replace(P, backend=backend, guide="off"), VP,
                         np.array([[6.0, 2.0, np.nan]]))
    pose = np.array([0.0, 1.0, 0.0])
    checked = 0
    for k in range(40):
        out = controller_step(ws, pose, 0.0, _two_peds(k))
        v, w = saturate_command(out.v, out.w, VP)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, P.tau)
        if k % 8 == 0:
            x_hard = _snapshot_qp(ws, hard=True)
            x_l1 = _snapshot_qp(ws, hard=False)
            assert x_l1 is not None
            if x_hard is not None:  # the thesis problem is feasible
                lay = ws.struct.layout
                assert np.all(x_l1[lay.i_e:] <= 1e-5)
                np.testing.assert_allclose(x_l1[: 2 * lay.horizon], x_hard[: 2 * lay.horizon],
                                           atol=1e-6)
                checked += 1
            assert out.status != STATUS_VIOLATION
    assert checked >= 3


def _squeeze(k: int) -> Obstacles:
    """Two still pedestrians side by side just ahead of the chair, which is moving at
    v_max towards the gap between them: their facing half-planes form a wedge whose
    apex is nearer than the chair's stopping distance (even with the acceleration
    slack), so the thesis problem is infeasible."""
    pos = np.array([[0.55, 0.2], [0.55, -0.2]])
    return Obstacles(ped_pos=pos, ped_vel=np.zeros((2, 2)))


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_adversarial_squeeze_uses_l1_slack_and_goes_on(backend: str) -> None:
    # The thesis's price of the soft gap: with the passing slots' slack columns scaled
    # (personal_gap_weight < s_p) the reference OSQP solve of the snapshot does not
    # reach 1e-5 in 100k iterations (the active-set answer is the same kind).
    p = replace(P, backend=backend, personal_gap_weight=P.s_p)
    ws = make_controller(p, VP, np.array([[5.0, 0.0, np.nan]]))
    pose = np.zeros(3)
    notify_applied(ws, P.v_max, 0.0, pose)  # already moving at v_max
    out = controller_step(ws, pose, P.v_max, _squeeze(0))
    assert out.status == STATUS_VIOLATION and not out.inside_now
    assert np.any(out.l1 > 1e-3)
    assert _snapshot_qp(ws, hard=True) is None  # the thesis problem is infeasible here
    assert _snapshot_qp(ws, hard=False) is not None
    # The loop goes on: finite commands, events counted, no exception.
    outs = [out]
    for k in range(1, 30):
        v, w = saturate_command(out.v, out.w, VP)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, P.tau)
        out = controller_step(ws, pose, v, _squeeze(k))
        outs.append(out)
    assert all(np.all(np.isfinite(o.u)) and np.isfinite(o.v) for o in outs)
    assert ws.violation_steps == sum(o.status == STATUS_VIOLATION for o in outs) >= 1


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_failed_solve_brakes_within_a_max(backend: str) -> None:
    p = replace(P, max_iter=1, backend=backend)
    tight = {"eps_abs": 1e-12, "eps_rel": 1e-12} if backend == "osqp" else {}
    ws = make_controller(p, VP, np.array([[5.0, 0.0, np.nan]]), solver_settings=tight)
    notify_applied(ws, 0.5, 0.0, np.zeros(3))
    pose = np.zeros(3)
    prev = np.array([0.5, 0.0])
    for _ in range(10):
        out = controller_step(ws, pose, 0.5, Obstacles())
        assert out.status == STATUS_FAILED and STATUS_NAMES[out.status] == "failed"
        assert np.all(np.abs(out.u - prev) <= p.dv_max + 1e-12)
        assert np.linalg.norm(out.u) <= max(np.linalg.norm(prev) - p.dv_max, 0.0) + 1e-12
        v, w = saturate_command(out.v, out.w, VP)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, p.tau)
        prev = out.u
    assert ws.failed_steps == 10
    assert np.linalg.norm(prev) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("backend", ["activeset", "osqp"])
def test_same_inputs_identical_outputs_and_single_setup(backend: str) -> None:
    runs = []
    for _ in range(2):
        ws = make_controller(replace(P, backend=backend), VP, np.array([[6.0, 2.0, np.nan]]))
        _, outs = _loop(ws, np.array([0.0, 1.0, 0.0]), 30, "unicycle", _two_peds)
        runs.append(outs)
        assert ws.setups == 1 and ws.qp.n_setups == 1
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.predicted, b.predicted)
        assert a.status == b.status and a.v == b.v and a.w == b.w


def test_slots_grow_with_a_new_setup_only_when_needed() -> None:
    rng = np.random.default_rng(5)
    pos = rng.uniform(2, 6, (6, 2))
    obs = Obstacles(ped_pos=pos, ped_vel=np.zeros((6, 2)))
    # people_filter range: all six in range enter (reach would leave out the farthest).
    ws = make_controller(replace(P, people_filter="range"), VP, np.array([[8.0, 8.0, np.nan]]),
                         max_obstacles=4)
    for _ in range(3):
        out = controller_step(ws, np.zeros(3), 0.0, obs)
    assert ws.setups == 2 and ws.max_obstacles >= 6
    assert out.predicted.shape == (P.horizon + 1, 2)
    assert len(out.halfplane_l) == 6 * P.horizon
    assert set(out.slot_kind[:6]) == {0}


def test_corridor_walls_are_respected() -> None:
    walls = (np.array([[-1.0, 1.0], [12.0, 1.0], [12.0, 1.2], [-1.0, 1.2]]),
             np.array([[-1.0, -1.0], [12.0, -1.0], [12.0, -1.2], [-1.0, -1.2]]))
    goal = np.array([8.0, 0.0])
    ws = make_controller(P, VP, np.array([[goal[0], goal[1], np.nan]]))
    ped = np.array([[6.0, 0.1]])

    def obs(k: int) -> Obstacles:
        return Obstacles(ped_pos=ped + [-0.5 * 0.2 * k, 0.0], ped_vel=np.array([[-0.5, 0.0]]),
                         walls=walls)

    poses, outs = _loop(ws, np.array([0.0, -0.3, 0.2]), 250, "unicycle", obs)
    pp = np.array([point_p(q, P.eps) for q in poses])
    assert np.all(np.abs(pp[:, 1]) < 1.0)
    assert np.all(np.abs(np.array(poses)[:, 1]) < 1.0)
    assert outs[-1].done
    assert 2 in set(outs[0].slot_kind)


def test_nan_detection_is_ignored_and_bad_input_is_a_clear_error() -> None:
    ws = make_controller(P, VP, np.array([[4.0, 0.0, np.nan]]))
    obs = Obstacles(ped_pos=np.array([[np.nan, np.nan], [2.0, 1.0]]),
                    ped_vel=np.array([[np.nan, 0.0], [0.0, 0.0]]))
    out = controller_step(ws, np.zeros(3), 0.0, obs)
    assert np.all(np.isfinite(out.u)) and out.status in (0, 1)
    assert list(out.slot_index[out.slot_kind == 0]) == [1]
    with pytest.raises(ValueError, match="disagree"):
        controller_step(ws, np.zeros(3), 0.0,
                        Obstacles(ped_pos=np.zeros((2, 2)), ped_vel=np.zeros((1, 2))))


def test_acceleration_rows_use_the_applied_command() -> None:
    """After notify_applied, u(0) stays within dv_max (+ slack) of the applied P velocity
    (the QP's command: the executed command's ramps off)."""
    ws = make_controller(replace(P, speed_ramp=0.0, turn_jerk=0.0), VP,
                         np.array([[-3.0, 2.0, np.nan]]))
    pose = np.array([0.0, 0.0, 0.5])
    notify_applied(ws, 0.4, 0.3, pose)
    th = 0.5  # P's velocity at the start of the step (midpoint=False, the default)
    applied = np.array([[np.cos(th), -P.eps * np.sin(th)],
                        [np.sin(th), P.eps * np.cos(th)]]) @ np.array([0.4, 0.3])
    np.testing.assert_allclose(ws.u_last, applied)
    out = controller_step(ws, pose, 0.4, Obstacles())
    assert np.all(np.abs(out.u - applied) <= P.dv_max + out.s_acc + 1e-9)
    assert np.any(np.abs(out.u - applied) >= P.dv_max - 1e-6)  # it brakes hard towards the goal


def test_midpoint_inverse_matches_p_displacement() -> None:
    """Re-integrating the exact unicycle step: with T^-1 at the mid-step heading P moves
    by tau u to second order, with T(theta)^-1 only to first order."""
    from hawheel_core.mpc.controller import command_from_u

    rng = np.random.default_rng(4)
    err_mid, err_thesis = [], []
    for _ in range(50):
        pose = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
        u = rng.uniform(-0.5, 0.5, 2)
        for mid, errs in ((True, err_mid), (False, err_thesis)):
            v, w = command_from_u(u, pose[2], P.eps, P.tau, 1e9, mid)
            end = integrate_unicycle(pose, v, w, P.tau)
            errs.append(np.linalg.norm(point_p(end, P.eps) - point_p(pose, P.eps) - P.tau * u))
    assert max(err_mid) < 0.2 * max(err_thesis)
    assert max(err_mid) < 2e-3 < max(err_thesis)


def _ramped_run(speed_ramp: float, turn_jerk: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """A chair at rest facing +x sent to a goal 3 m to its left (it spins, then drives):
    the applied forward speed's rises per step [m/s], the lateral acceleration changes
    ``max(|v|, TURN_JERK_V_MIN) |w - w_last|`` per step [m/s^2] by the turn rate, and
    whether it got there."""
    p = replace(P, speed_ramp=speed_ramp, turn_jerk=turn_jerk)
    ws = make_controller(p, VP, np.array([[0.0, 3.0, np.nan]]))
    pose, applied = np.zeros(3), [(0.0, 0.0)]
    for _ in range(150):
        out = controller_step(ws, pose, 0.0, Obstacles())
        v, w = saturate_command(out.v, out.w, VP)
        notify_applied(ws, v, w, pose)
        pose = integrate_unicycle(pose, v, w, P.tau)
        applied.append((v, w))
        if out.done:
            break
    vw = np.array(applied)
    reached = bool(np.hypot(pose[0], pose[1] - 3.0) < 0.1)
    lateral = np.maximum(np.abs(vw[1:, 0]), TURN_JERK_V_MIN) * np.abs(np.diff(vw[:, 1]))
    return np.diff(np.abs(vw[:, 0])), lateral, reached


def test_speed_and_turn_ramps_bound_the_executed_command() -> None:
    """P's acceleration rows bound P, not C: turning out of a spin C's forward speed
    jumps by more than a_max tau in a step and its turn rate swings while it drives;
    ``speed_ramp`` bounds every rise of the speed (braking free), ``turn_jerk`` every
    change of the turn rate times the speed, and the chair still reaches the goal."""
    rises, lateral, reached = _ramped_run(0.0, 0.0)
    assert reached and rises.max() > 0.35 * P.tau + 0.02 and lateral.max() > 0.3 * P.tau
    rises, lateral, reached = _ramped_run(0.35, 0.0)
    assert reached and rises.max() <= 0.35 * P.tau + 1e-9 and lateral.max() > 0.3 * P.tau
    rises, lateral, reached = _ramped_run(0.35, 0.3)
    assert reached and rises.max() <= 0.35 * P.tau + 1e-9
    assert lateral.max() <= 0.3 * P.tau + 1e-9
