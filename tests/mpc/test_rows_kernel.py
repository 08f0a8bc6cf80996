"""The compiled position rows (``mpc.rows_kernel``) equal the numpy path, to the bit.

The numpy functions (``constraints.halfplanes``, ``rows.footprint_rows``,
``QpStructure.set_position_rows``) are the reference; the controller's default for
``footprint: rectangle`` is the kernel. Checked on random geometry (pedestrians, a
fixed 6-gon, walls, an unused slot; P outside, inside, on vertex diagonals) and in
lockstep on real loops: two controllers, one per path, fed the same poses and
obstacles; their QP inputs (A values, l, u, q) must be equal at every step (then the
solver's answers and hence the loops are too). Equality is to the bit where numpy's
complex product is fused (this machine kind); elsewhere to 1e-12 with the same
discrete choices (the module docstring of ``rows_kernel``).
"""

from __future__ import annotations

import dataclasses
import types
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from hawheel_core import sim
from hawheel_core.bench.crossing import advance_pedestrians, crossing_loop
from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import rows as mrows
from hawheel_core.mpc import rows_kernel as rk
from hawheel_core.params import MpcParams, VehicleParams
from tests.mpc.make_reference_data import N, _geometry, _probes, _robot

THESIS = Path(__file__).resolve().parents[2] / "scenarios" / "thesis"


def _numpy_fuses() -> bool:
    """Whether numpy's complex product rounds Re(a b) once (FMA), as the kernel does."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=64) + 1j * rng.normal(size=64)
    b = rng.normal(size=64) + 1j * rng.normal(size=64)
    fused = [float(Fraction(x.real) * Fraction(y.real) - Fraction(float(x.imag * y.imag)))
             for x, y in zip(a.tolist(), b.tolist(), strict=True)]
    return bool(np.array_equal((a * b).real, fused))


EXACT = _numpy_fuses()


def _assert_equal(a: np.ndarray, b: np.ndarray, what: str) -> None:
    if EXACT:
        np.testing.assert_array_equal(a, b, err_msg=what)
        # to the bit, signed zeros included
        np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64), err_msg=what)
    else:
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-12, err_msg=what)


def _workspace(S_pt: int, S_wall: int) -> ctl.ControllerWorkspace:
    return ctl.make_controller(MpcParams(), VehicleParams(), np.array([[5.0, 5.0, np.nan]]),
                               max_obstacles=S_pt, wall_slots=S_wall)


def _compare(ws: ctl.ControllerWorkspace, geom, skind, robot, vel, theta0,
             lanes: bool = False) -> None:
    st = ws.struct
    u_sh = np.ascontiguousarray(vel[1:])
    xi0 = robot[0].copy()
    act = np.repeat(geom.active[:, None], N, axis=1)
    values, ub = st.values.copy(), st.u.copy()
    h, lim, inside, n_inside = mrows.compiled_rows(ws, geom, skind, robot, vel, xi0, theta0,
                                                  u_sh, values, ub, lanes=lanes)
    hp = mrows.numpy_rows(ws, geom, skind, robot, vel, xi0, theta0, u_sh, act, lanes=lanes)
    _assert_equal(values, st.values, "A values")
    _assert_equal(ub, st.u, "u")
    a = geom.active
    _assert_equal(h[a], hp.h[a], "h")
    _assert_equal(lim[a], hp.l[a], "l")
    np.testing.assert_array_equal(inside[a], hp.inside[a])
    assert n_inside == int((hp.inside[:, 0] & a).sum())


def test_robot_prediction_equals_numpy() -> None:
    rng = np.random.default_rng(5)
    shift = np.minimum(np.arange(N + 1) + 1, N - 1)
    for _ in range(50):
        u_prev, xi0 = rng.uniform(-0.7, 0.7, (N, 2)), rng.uniform(-50.0, 50.0, 2)
        robot, rvel, u_sh = np.empty((N + 1, 2)), np.empty((N + 1, 2)), np.empty((N, 2))
        rk.robot_prediction(u_prev, xi0, 0.2, robot, rvel, u_sh)
        ref = np.empty((N + 1, 2))  # controller_step's numpy prediction
        ref[0] = xi0
        np.cumsum(u_prev[shift[:N]], axis=0, out=ref[1:])
        ref[1:] *= 0.2
        ref[1:] += xi0
        _assert_equal(robot, ref, "robot")
        _assert_equal(rvel, u_prev[shift], "rvel")
        _assert_equal(u_sh, u_prev[shift[:N]], "u_sh")


SKIND = np.array([ctl.KIND_PED] * 3 + [ctl.KIND_FIXED] + [ctl.KIND_WALL] * 2 + [ctl.KIND_UNUSED])


@pytest.mark.parametrize("lanes", [False, True])
def test_kernel_rows_equal_numpy_on_random_geometry(lanes: bool) -> None:
    ws = _workspace(4, 3)
    rng = np.random.default_rng(17)
    for _ in range(80):
        robot0 = rng.uniform(-5.0, 5.0, 2)
        geom = _geometry(rng, robot0)[0]
        robot, vel = _robot(rng, robot0)
        _compare(ws, geom, SKIND, robot, vel, rng.uniform(-4.0, 4.0), lanes)


@pytest.mark.parametrize("lanes", [False, True])
def test_kernel_rows_equal_numpy_inside_and_on_diagonals(lanes: bool) -> None:
    ws = _workspace(4, 3)
    geom = _geometry(np.random.default_rng(3), np.zeros(2))[0]
    for robot, vel in zip(*_probes(geom), strict=True):
        for theta0 in (0.0, 2.5):
            _compare(ws, geom, SKIND, robot, vel, theta0, lanes)


def test_lane_rows_are_exercised_by_the_random_geometry() -> None:
    """The lanes comparison above is not vacuous: many rows become lane lines."""
    ws = _workspace(4, 3)
    rng = np.random.default_rng(17)
    swapped = 0
    for _ in range(80):
        robot0 = rng.uniform(-5.0, 5.0, 2)
        geom = _geometry(rng, robot0)[0]
        robot, vel = _robot(rng, robot0)
        th = rng.uniform(-4.0, 4.0)
        args = (ws, geom, SKIND, robot, vel, robot[0].copy(), th, np.ascontiguousarray(vel[1:]),
                np.repeat(geom.active[:, None], N, axis=1))
        swapped += int(np.sum(np.any(mrows.numpy_rows(*args, lanes=True).h
                                     != mrows.numpy_rows(*args).h, axis=-1)))
    assert swapped > 100


def test_solution_parts_and_positions_equal_numpy() -> None:
    assert (rk._KIND_PED, rk._KIND_WALL) == (ctl.KIND_PED, ctl.KIND_WALL)
    rng = np.random.default_rng(9)
    S, n = 5, 2 * N + 12
    for _ in range(30):
        x = rng.uniform(-0.5, 1.5, n)
        x[rng.integers(0, n, 3)] = 0.0
        active = rng.random(S) < 0.7
        i_spos, i_sacc, i_e = 2 * N, 2 * N + S, 2 * N + S + 2
        s_pos, s_acc, l1 = np.empty(S), np.empty(2), np.empty(S)
        l1_max, sp_max, sa_max = rk.solution_parts(x, active, i_spos, i_sacc, i_e,
                                                   s_pos, s_acc, l1)
        ref_sp = np.minimum(np.maximum(x[i_spos:i_sacc], 0.0), 1.0)
        ref_l1 = np.maximum(x[i_e:], 0.0)
        np.testing.assert_array_equal(s_pos, ref_sp)
        np.testing.assert_array_equal(s_acc, np.maximum(x[i_sacc:i_e], 0.0))
        np.testing.assert_array_equal(l1, ref_l1)
        assert l1_max == float((ref_l1 * active).max())
        assert sp_max == float((ref_sp * active).max())
        assert sa_max == float(np.maximum(x[i_sacc:i_e], 0.0).max())
        U, xi0 = rng.uniform(-0.7, 0.7, (N, 2)), rng.uniform(-20.0, 20.0, 2)
        pred, ref = np.empty((N + 1, 2)), np.empty((N + 1, 2))
        rk.positions(U, xi0, 0.2, pred)
        ref[0] = xi0
        np.cumsum(U, axis=0, out=ref[1:])
        ref[1:] *= 0.2
        ref[1:] += xi0
        _assert_equal(pred, ref, "positions")


def test_fill_slots_equals_numpy() -> None:
    rng = np.random.default_rng(21)
    steps = 0.2 * np.arange(N + 1)
    for n_pt, nw, nv, S in ((3, 2, 6, 9), (0, 3, 4, 5), (4, 0, 4, 4), (0, 0, 2, 2)):
        sl = rng.permutation(S - nw)[:n_pt].astype(np.int64)
        kp, kv = rng.uniform(-5, 5, (n_pt, 2)), rng.uniform(-1, 1, (n_pt, 2))
        offs = rng.uniform(-1, 1, (n_pt, nv, 2))
        kind_k = rng.integers(0, 2, n_pt).astype(np.int64)
        index_k = rng.integers(0, 9, n_pt).astype(np.int64)
        wsl = (S - nw + rng.permutation(nw)).astype(np.int64)
        wv, wc = rng.uniform(-5, 5, (nw, min(nv, 3), 2)), rng.uniform(-5, 5, (nw, 2))
        wsrc = rng.integers(0, 4, nw).astype(np.int64)
        xi0 = rng.uniform(-5, 5, 2)
        pts = rk.Points(sl, kp, kv, offs, kind_k, index_k)
        walls = rk.Walls(wsl, wv, wc, wsrc)
        ref, ref_index = mrows.fill_slots_numpy(((S, nv, 2), (S, N + 1, 2), (S, 2)), xi0, steps,
                                                pts, walls)
        out, index = mrows.empty_slots(S, nv, N + 1), np.empty(S, np.int64)
        rk.fill_slots(xi0, steps, pts, walls, mrows.unused_offsets(nv), out, index)
        for a, b in zip((*out, index), (*ref, ref_index), strict=True):
            if a.dtype == float:
                _assert_equal(a, b, "slots")
            else:
                np.testing.assert_array_equal(a, b)


def test_wall_selection_equals_numpy() -> None:
    """Segments, thin rectangles, triangles of a split non-convex wall (shared vertices:
    near-ties), the scenario walls; points on vertices, on edges, inside, far away."""
    rng = np.random.default_rng(13)
    walls = [np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 1.1],
                                                         [1.0, 1.1]]),
             np.array([[0.0, 2.0], [3.0, 2.0], [3.0, 5.0], [2.0, 5.0], [2.0, 3.0], [0.0, 3.0]])]
    walls += [rng.uniform(-5.0, 5.0, (int(rng.integers(2, 4)), 2)) for _ in range(6)]
    for name in ("6_1_1", "6_1_2", "6_1_5b"):
        from hawheel_core.scenario import load_world
        walls += [np.asarray(w, float) for w in load_world(THESIS / f"{name}.yaml").map.walls]
    pw = cons.prepare_walls(tuple(walls))
    pts = [rng.uniform(-6.0, 8.0, 2) for _ in range(300)]
    pts += [v.copy() for v in pw.vertices.reshape(-1, 2)]  # on vertices
    pts += [0.5 * (a + b) for a, b in zip(pw.vertices[:, 0], pw.vertices[:, 1], strict=True)]
    pts += list(pw.centre)  # inside
    for pt in pts:
        for rng_m, k in ((4.0, 8), (1.0, 3), (50.0, 100), (0.0, 8)):
            got = rk.select_walls(pw.vertices, pt, rng_m, k)
            np.testing.assert_array_equal(got, cons.select_walls(pw, pt, rng_m, k))


class _Pair:
    """Two controllers in lockstep: ``ref`` on the numpy rows, ``new`` on the kernel."""

    def __init__(self, ref: ctl.ControllerWorkspace, new: ctl.ControllerWorkspace) -> None:
        self.ref, self.new, self.steps = ref, new, 0

    def __getattr__(self, name: str):
        return getattr(self.ref, name)


def _make(*args, **kwargs) -> _Pair:
    ref = ctl.make_controller(*args, **kwargs)
    ref.compiled_rows = False
    return _Pair(ref, ctl.make_controller(*args, **kwargs))


def _step(pair: _Pair, pose, speed, obstacles) -> ctl.ControlOutput:
    out = ctl.controller_step(pair.ref, np.array(pose, float), speed, obstacles)
    new = ctl.controller_step(pair.new, np.array(pose, float), speed, obstacles)
    a, b = pair.ref.struct, pair.new.struct
    for name in ("values", "l", "u", "q"):
        _assert_equal(getattr(b, name), getattr(a, name), f"step {pair.steps}: {name}")
    np.testing.assert_array_equal(new.u, out.u)
    np.testing.assert_array_equal(new.halfplane_l, out.halfplane_l)
    pair.steps += 1
    return out


def _notify(pair: _Pair, v, w, pose) -> None:
    ctl.notify_applied(pair.ref, v, w, pose)
    ctl.notify_applied(pair.new, v, w, pose)


LOCKSTEP = types.SimpleNamespace(Obstacles=ctl.Obstacles, make_controller=_make,
                                 controller_step=_step, notify_applied=_notify)


@pytest.mark.parametrize("n_peds", [4, 10])
def test_lockstep_crossing_pedestrians(n_peds: int) -> None:
    """benchmarks/mpc_step.py's loop (chair round a square, crossing pedestrians)."""
    from hawheel_core.vehicle import integrate_unicycle, saturate_command

    # no wall-clock cap (as in sim.simulate): a solve preempted under load must not stop
    # one of the two controllers early
    params, vp = dataclasses.replace(MpcParams(), time_limit=60.0), VehicleParams()
    rng = np.random.default_rng(0)
    loop = crossing_loop(n_peds, rng, laps=3)
    pair = _make(params, vp, loop.waypoints)
    pose, ped, vel = loop.pose, loop.ped_pos, loop.ped_vel
    for _ in range(250):
        out = _step(pair, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
        v, w = saturate_command(out.v, out.w, vp)
        _notify(pair, v, w, pose)
        pose = integrate_unicycle(pose, v, w, params.tau)
        ped = advance_pedestrians(ped, vel, params.tau)
    assert pair.steps == 250


@pytest.mark.parametrize("name", ["6_1_1", "6_1_5b", "6_1_5c"])
def test_lockstep_thesis_scenarios(name: str) -> None:
    """Walls (6.1.1), the fragile corridor (6.1.5b, with its lane-line retries), a long
    overtaking run (6.1.5c)."""
    from hawheel_core.scenario import load_world

    world = load_world(THESIS / f"{name}.yaml")
    world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, lidar=False))
    trace = sim.simulate(world, np.random.default_rng(world.seed), controller=LOCKSTEP)
    assert len(trace.t) > 40
