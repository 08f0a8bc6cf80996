"""The oracle's searches and their verdict (issue 22; docs/benchmark.md *Oracle*).

1. Witness (:data:`CONSERVATIVE`): A* over the chair's own limits (P's speed <=
   ``v_max``, ``a_max tau`` per step, ``|w| <= w_max``) with the loop's integration and
   contact instants and a 1 um margin: a trajectory found replays without contact, the
   seed is solved in the lattice's fastest time; when A* spends its node budget,
   weighted A* (f = g + 3 h) looks for any solution (``Verdict.optimal`` False).
2. Certificate (:mod:`~hawheel_core.oracle.certificate`, every seed): when the
   over-approximating reachable set never meets the goal in time, the seed is
   infeasible (a proof); otherwise it gives a lower bound on any chair's arrival.
3. Neither: unknown. The certificate runs first; a witness arriving before the
   certified bound is a contradiction and :func:`solve` raises.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from hawheel_core.bench.scenes import Scene
from hawheel_core.oracle import kernel
from hawheel_core.oracle.certificate import DEFAULT_GRID, Certificate, ReachGrid, certify
from hawheel_core.oracle.future import Future, people_future
from hawheel_core.params import BODY_RADIUS_M, MpcParams, VehicleParams

#: Contact margin [m] of the conservative search (float rounding of the replay).
SAFE_MARGIN = 1e-6


@dataclass(frozen=True)
class SearchSpec:
    """One search's resolution and limits (scaled by the scene's chair)."""

    name: str
    v_quanta: int
    """Speed quantum = a_max tau / v_quanta."""
    accel: float
    """Acceleration as a multiple of a_max."""
    n_omega: int
    """Turn rates evenly over [-w_max, w_max]."""
    cell: float
    """Pruning cell [m]."""
    n_theta: int
    """Pruning heading bins."""
    margin: float
    """Signed contact margin [m]."""
    check: int
    """Contact instants per step as a multiple of the loop's sub-steps."""
    sweep: bool
    """Contact-free between the instants too (``kernel.step_free``)."""
    reverse: bool
    """Backwards driving allowed."""
    couple: bool
    """P's speed capped at v_max (else only |v| is)."""
    max_nodes: int = 600_000
    h_weight: float = 1.0
    """1: A* (the lattice's fastest); > 1: weighted A* (a solution, sooner)."""


CONSERVATIVE = SearchSpec("conservative", 1, 1.0, 5, 0.1, 36, SAFE_MARGIN, 2, True,
                          False, True)
#: When A* spends its budget: weighted A* on the same lattice for *a* solution.
GREEDY = replace(CONSERVATIVE, name="greedy", h_weight=3.0, max_nodes=600_000)


@dataclass(frozen=True)
class Verdict:
    """The oracle's answer on one scene."""

    status: str
    """``solved`` (a witness), ``infeasible`` (certified) or ``unknown``."""
    commands: np.ndarray
    """(n, 2) (v [m/s], w [rad/s]) per step of the solution ((0, 2) when unsolved)."""
    poses: np.ndarray
    """(n + 1, 3) C's pose at the steps of the solution."""
    arrival_s: float
    """Time [s] the solution reaches the goal (NaN unsolved)."""
    optimal: bool
    """The solution is the lattice's fastest (A* finished; else weighted A* found it)."""
    lower_bound_s: float
    """Largest f A* popped [s]: no lattice trajectory arrives sooner."""
    nodes: tuple[int, ...]
    """States made by each search run."""
    outcomes: tuple[str, ...]
    """``found`` / ``exhausted`` / ``budget`` per search run (A*, then weighted A* when
    A* ran out of budget; none when the certificate proved the seed infeasible)."""
    seconds: float
    """Wall time of the searches [s]."""
    cpu_s: float = math.nan
    """CPU time of this process during the searches [s] (load-independent, unlike
    ``seconds`` on a shared machine)."""
    certificate: Certificate | None = None
    """The reachable-set certificate (``certified_lower_bound_s``: no chair within its
    premise arrives sooner)."""


OUTCOME = {kernel.FOUND: "found", kernel.EXHAUSTED: "exhausted", kernel.BUDGET: "budget"}


def build(scene: Scene, future: Future, spec: SearchSpec
          ) -> tuple[kernel.Bodies, kernel.Chair, kernel.Lattice, tuple[float, float, float, int]]:
    """The kernel's named tuples for ``spec`` on ``scene`` and the start state."""
    w = scene.world
    tau = future.tau
    walls = future.walls
    xy = np.concatenate([np.asarray(p, float) for p in walls]) if walls else np.zeros((0, 2))
    ptr = np.cumsum([0] + [len(p) for p in walls]).astype(np.int64)
    pos = np.ascontiguousarray(future.pos, dtype=float)
    speed = np.nan_to_num(np.hypot(*np.moveaxis(np.diff(pos, axis=0), 2, 0)) / tau)
    bodies = kernel.Bodies(pos, np.ascontiguousarray(xy), ptr, np.ascontiguousarray(speed))
    chair = chair_tuple(w.robot.vehicle, w.mpc, int(w.sim.substeps), spec, scene.goal,
                        scene.goal_radius)
    lat = lattice_tuple(w.mpc, w.robot.vehicle, spec, future.pos.shape[0] - 2)
    pose = np.asarray(w.robot.pose, float)
    i0 = int(round(float(w.robot.speed) / lat.dv))
    return bodies, chair, lat, (float(pose[0]), float(pose[1]), float(pose[2]), i0)


def chair_tuple(vp: VehicleParams, mp: MpcParams, substeps: int, spec: SearchSpec,
                goal: np.ndarray, goal_radius: float, growth: float = 0.0) -> kernel.Chair:
    """The kernel's :class:`~kernel.Chair` for ``spec``: the footprint of ``vp``, the
    loop's ``substeps`` (times ``spec.check``), the goal disc, bodies growing by
    ``growth`` [m/s]."""
    r_goal = goal_radius - 1e-7 if spec.margin > 0 else goal_radius - spec.margin
    reach = math.hypot(vp.length / 2 + abs(vp.footprint_offset), vp.width / 2)
    return kernel.Chair(vp.length / 2, vp.width / 2, vp.footprint_offset, BODY_RADIUS_M,
                        spec.margin, float(mp.tau), max(1, substeps) * spec.check,
                        spec.sweep, reach, float(mp.eps), float(goal[0]), float(goal[1]),
                        float(r_goal), float(growth))


def lattice_tuple(mp: MpcParams, vp: VehicleParams, spec: SearchSpec, max_depth: int,
                  horizon_goal: bool = False) -> kernel.Lattice:
    """The kernel's :class:`~kernel.Lattice` for ``spec`` and the chair's limits, the
    goal reachable up to step ``max_depth`` (``horizon_goal``: any state there ends)."""
    dv = mp.a_max * mp.tau / spec.v_quanta
    extra = 0 if spec.couple else 1
    v_hi = int(math.floor(mp.v_max / dv + 1e-9)) + extra
    steps = int(round(spec.accel * spec.v_quanta))
    return kernel.Lattice(
        dv=dv, v_lo=-v_hi if spec.reverse else 0, v_hi=v_hi,
        dvi=np.arange(-steps, steps + 1, dtype=np.int64),
        omegas=np.linspace(-vp.w_max, vp.w_max, spec.n_omega),
        vp_max=mp.v_max if spec.couple else math.inf,
        v_h=v_hi * dv, a_h=spec.accel * mp.a_max, cell=spec.cell, n_theta=spec.n_theta,
        max_depth=int(max_depth), max_nodes=spec.max_nodes,
        h_weight=float(spec.h_weight), horizon_goal=bool(horizon_goal))


def run_search(scene: Scene, future: Future, spec: SearchSpec, python: bool = False
               ) -> tuple[str, np.ndarray, np.ndarray, int, float]:
    """One search: (outcome, commands (n, 2), poses (n + 1, 3), states made, largest f
    popped [s]).

    ``python`` runs the kernels' pure-Python reference (``py_func``) instead.
    """
    bodies, chair, lat, (x0, y0, th0, i0) = build(scene, future, spec)
    fn = kernel.astar.py_func if python else kernel.astar
    if python:
        _as_python(True)
    try:
        out, node, n, f_top, parent, vidx, widx = fn(x0, y0, th0, i0, bodies, chair, lat)
    finally:
        if python:
            _as_python(False)
    if out != kernel.FOUND:
        return OUTCOME[out], np.zeros((0, 2)), np.zeros((0, 3)), int(n), float(f_top)
    cmd = kernel.commands(node, parent, vidx, widx, lat.dv, lat.omegas)
    return "found", cmd, replay_poses((x0, y0, th0), cmd, chair), int(n), float(f_top)


_KERNELS = ("_wrap", "integrate", "body_gap", "_extent", "hits_wall", "step_free",
            "near_people", "lane_cost", "near_cost", "step_cost", "time_to_go", "_key",
            "_insert", "_push", "_pop")
_SAVED: dict[str, object] = {}


def _as_python(on: bool) -> None:
    """Point the kernel module's helpers at their pure-Python bodies (or back)."""
    for name in _KERNELS:
        if on:
            _SAVED[name] = getattr(kernel, name)
            setattr(kernel, name, getattr(kernel, name).py_func)
        elif name in _SAVED:
            setattr(kernel, name, _SAVED.pop(name))


def replay_poses(start: tuple[float, float, float], cmd: np.ndarray, chair: kernel.Chair
                 ) -> np.ndarray:
    """C's poses at the steps of command sequence ``cmd`` (the loop's sub-stepping)."""
    x, y, th = start
    out = [(x, y, th)]
    h = chair.tau / chair.check
    for v, w in cmd:
        for _ in range(chair.check):
            x, y, th = kernel.integrate(x, y, th, float(v), float(w), h)
        out.append((x, y, th))
    return np.array(out)


def solve(scene: Scene, future: Future | None = None,
          specs: tuple[SearchSpec, SearchSpec] = (CONSERVATIVE, GREEDY),
          max_nodes: int | None = None, grid: ReachGrid = DEFAULT_GRID) -> Verdict:
    """The oracle's verdict on ``scene`` (module docstring).

    The certificate (``grid``) first: when it proves the seed infeasible no search runs.
    Else A* (``specs[0]``); when it spends its budget, weighted A* (``specs[1]``) on the
    same lattice looks for any solution (solved, not proven fastest). RuntimeError when
    the witness arrives before the certified lower bound (one of them is wrong).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    future = future or people_future(scene)
    if max_nodes is not None:
        specs = tuple(replace(s, max_nodes=int(max_nodes)) for s in specs)  # type: ignore
    exact, greedy = specs
    cert = certify(scene, future, grid)
    cmd, poses, f_top = np.zeros((0, 2)), np.zeros((0, 3)), math.inf
    nodes: list[int] = []
    outcomes: list[str] = []
    if not cert.infeasible:  # a proof stands: no witness to look for
        out, cmd, poses, n, f_top = run_search(scene, future, exact)
        nodes, outcomes = [n], [out]
        if out == "budget":
            out2, cmd, poses, n2, _ = run_search(scene, future, greedy)
            nodes.append(n2)
            outcomes.append(out2)
    found = bool(outcomes) and outcomes[-1] == "found"
    optimal = outcomes[:1] == ["found"]
    arrival = len(cmd) * future.tau if found else math.nan
    if found and arrival < cert.lower_bound_s - 1e-9:
        raise RuntimeError(f"{scene.label} seed {scene.seed}: the oracle's witness arrives at "
                           f"{arrival:.2f} s, before the certified lower bound "
                           f"{cert.lower_bound_s:.2f} s")
    status = "solved" if found else "infeasible" if cert.infeasible else "unknown"
    return Verdict(status=status, commands=cmd, poses=poses, arrival_s=arrival,
                   optimal=optimal, lower_bound_s=f_top, nodes=tuple(nodes),
                   outcomes=tuple(outcomes), seconds=time.perf_counter() - t0,
                   cpu_s=time.process_time() - c0, certificate=cert)
