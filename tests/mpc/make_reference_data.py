"""Regenerate the stored inputs and expected outputs of the mpc equality tests.

``python tests/mpc/make_reference_data.py`` writes, from the current code:

* ``tests/mpc/data/equivalence.npz``: slot geometry (pedestrians, a fixed 6-gon, walls,
  an unused slot), robot paths and probes, and the rows ``constraints.halfplanes`` builds
  in each footprint mode; ``constraints.point_offsets``; ``footprint.predicted_headings``
  and ``footprint.support`` (``test_equivalence.py``);
* ``tests/mpc/data/activeset_qps.npz``: random QPs with warm starts and the QPs of a real
  closed loop (``benchmarks/mpc_step.py``'s crossing pedestrians), with the active-set
  solver's statuses, iterations and x (``test_activeset_reference.py``).

The stored outputs were checked equal to the numpy implementations they replaced
(the vectorisation's predecessors to the bit, the numpy active set to 1e-8; commits
named in the commit message that added this script) when it was first run. Rerun it
only for a deliberate change of those results, and say why in the commit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from hawheel_core import blas  # noqa: E402
from hawheel_core.bench.crossing import advance_pedestrians, crossing_loop  # noqa: E402
from hawheel_core.mpc import constraints as cons  # noqa: E402
from hawheel_core.mpc import controller as ctl  # noqa: E402
from hawheel_core.mpc import footprint as fp  # noqa: E402
from hawheel_core.mpc import workspace as mws  # noqa: E402
from hawheel_core.mpc.activeset import ActiveSetWorkspace  # noqa: E402
from hawheel_core.mpc.qp import QpResult, QpWorkspace  # noqa: E402
from hawheel_core.params import MpcParams, VehicleParams  # noqa: E402
from hawheel_core.vehicle import integrate_unicycle, saturate_command  # noqa: E402
from tests.mpc.qps import random_qp  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"
N = 20  # horizon of the geometry cases
#: Footprint modes of ``constraints.halfplanes`` (cone inflation, pass bias, nearest walls).
MODES = [(), (0.525, 0.33, True), (0.525, 0.0, False), (0.0, 0.33, True)]
RADIUS, SIDES = np.array([0.4, 0.4, 0.4, 0.6]), np.array([4, 4, 4, 6])
ROWS = ("h", "l", "edge", "dangerous", "inside")


# --- geometry ------------------------------------------------------------------------


def _geometry(rng: np.random.Generator, robot0: np.ndarray
              ) -> tuple[cons.SlotGeometry, np.ndarray]:
    """3 pedestrians, 1 fixed 6-gon, 2 walls, 1 unused slot (8 vertices, padded), and
    the pedestrians' box angles phi0 (4,)."""
    nv, t = 8, 0.2 * np.arange(N + 1)
    pos = robot0 + rng.uniform(-3.0, 3.0, (4, 2))
    vel = np.vstack([rng.uniform(-1.0, 1.0, (3, 2)), np.zeros((1, 2))])
    vel[0] *= rng.integers(0, 2)  # sometimes a still pedestrian (robot-facing box)
    phi0 = cons.phi0_rule(pos, vel, robot0, 0.1)
    off = cons.point_offsets(RADIUS, SIDES, phi0, nv)
    a = robot0 + rng.uniform(-2.0, 2.0, 2)
    walls = cons.prepare_walls((np.array([a, a + rng.uniform(-4.0, 4.0, 2)]),
                                np.array([[-5.0, 1.0], [5.0, 1.0], [5.0, 1.1], [-5.0, 1.1]])
                                + robot0))
    wv = walls.vertices[:, np.minimum(np.arange(nv), walls.vertices.shape[1] - 1)]
    centre = np.empty((7, N + 1, 2))
    centre[:4] = pos[:, None, :] + t[None, :, None] * vel[:, None, :]
    centre[4:6] = walls.centre[:, None, :]
    centre[6] = robot0 + 1e4
    offsets = np.concatenate([off, wv - walls.centre[:, None, :], np.zeros((1, nv, 2))])
    offsets[6] = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])[
        np.minimum(np.arange(nv), 3)]
    velocity = np.vstack([vel, np.zeros((3, 2))])
    activation = np.array([True] * 4 + [False] * 3)
    active = np.array([True] * 6 + [False])
    return cons.SlotGeometry(centre, offsets, velocity, activation, active), phi0


def _robot(rng: np.random.Generator, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    u = rng.uniform(-0.7, 0.7, (N + 1, 2))
    path = start + 0.2 * np.concatenate([np.zeros((1, 2)), np.cumsum(u[:-1], axis=0)])
    return path, u


def _probes(geom: cons.SlotGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Robot paths (K, N+1, 2) and velocities with P held at each of the first 6 slots'
    centre (inside), on a vertex diagonal and far out, still or heading at the vertex."""
    robots, vels = [], []
    for s in range(6):
        c, v = geom.centre[s, 0], geom.offsets[s, 0]
        for start in (c, c + 2.0 * v, c + 0.5 * v, c + np.array([0.0, 3.0])):
            for vel in (np.zeros((N + 1, 2)), np.repeat(-(v / np.linalg.norm(v))[None], N + 1, 0)):
                robots.append(np.repeat(start[None, :], N + 1, axis=0))
                vels.append(vel)
    return np.stack(robots), np.stack(vels)


GEOM = ("centre", "offsets", "velocity", "activation", "active")


def equivalence_data() -> dict[str, np.ndarray]:
    out: dict[str, list] = {}

    def add(key: str, value: np.ndarray) -> None:
        out.setdefault(key, []).append(np.asarray(value))

    rng = np.random.default_rng(7)
    for _ in range(60):  # random geometry and robot paths
        robot0 = rng.uniform(-5.0, 5.0, 2)
        geom, phi0 = _geometry(rng, robot0)
        robot, vel = _robot(rng, robot0)
        for g in GEOM:
            add(f"random_{g}", getattr(geom, g))
        add("random_phi0", phi0)
        add("random_point_offsets", geom.offsets[:4])
        add("random_robot", robot)
        add("random_vel", vel)
        for m, mode in enumerate(MODES):
            hp = cons.halfplanes(geom, robot, vel, *mode)
            for r in ROWS:
                add(f"random_mode{m}_{r}", getattr(hp, r))
    geom, _ = _geometry(np.random.default_rng(3), np.zeros(2))  # inside, on diagonals
    robots, vels = _probes(geom)
    data = {k: np.stack(v) for k, v in out.items()}
    for g in GEOM:
        data[f"probe_{g}"] = getattr(geom, g)
    data["probe_robot"], data["probe_vel"] = robots, vels
    for m, mode in enumerate(MODES):
        rows = [cons.halfplanes(geom, r, v, *mode) for r, v in zip(robots, vels, strict=True)]
        for r in ROWS:
            data[f"probe_mode{m}_{r}"] = np.stack([getattr(hp, r) for hp in rows])
    rng = np.random.default_rng(11)  # footprint support over heading intervals
    corners = fp.corners_about_p(VehicleParams(), MpcParams().eps)
    hs, us, th0, thetas, sup = [], [], [], [], []
    for _ in range(50):
        ang = rng.uniform(-np.pi, np.pi, (5, N + 1))
        h = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        h[0, :3] = [[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]]  # axis normals (signed zeros)
        u = rng.uniform(-0.7, 0.7, (N, 2))
        t0 = rng.uniform(-4, 4)
        theta = fp.predicted_headings(t0, u, 0.3, 0.2, 1.0)
        lo, hi = fp.heading_intervals(theta, 0.2)
        hs.append(h), us.append(u), th0.append(t0), thetas.append(theta)
        sup.append(fp.support(h, lo, hi, corners))
    data.update(support_h=np.stack(hs), support_u=np.stack(us), support_theta0=np.array(th0),
                support_theta=np.stack(thetas), support_corners=corners,
                support_value=np.stack(sup))
    return data


# --- QPs -----------------------------------------------------------------------------


def _solve_all(Pd, q, A, l, u, ys) -> list[QpResult]:
    ws = ActiveSetWorkspace(max_iter=500, time_limit=100.0)
    ws.setup(sp.csc_matrix(np.triu(Pd)), q, sp.csc_matrix(A), l, u)
    out = [ws.solve()]
    for y in ys:
        ws.warm_start(None, y)
        out.append(ws.solve())
    return out


def random_qp_case(seed: int) -> tuple:
    """QP ``100 + seed`` of the random test and its 5 random warm starts (dual vectors)."""
    rng = np.random.default_rng(100 + seed)
    n, m = int(rng.integers(3, 21)), int(rng.integers(5, 61))
    n_eq = int(rng.integers(0, min(3, n - 1) + 1))
    Pd, q, A, l, u = random_qp(rng, n, m, n_eq=n_eq, dup=int(rng.integers(0, 3)),
                                zero=int(rng.integers(0, 2)))
    q *= rng.choice([1.0, 10.0])  # far unconstrained optimum: many active rows
    ys = []
    for _ in range(5):
        y = np.zeros(m)
        pick = rng.choice(m, int(rng.integers(1, m + 1)), replace=False)
        y[pick] = rng.choice([-1.0, 1.0], len(pick)) * rng.uniform(0.1, 10.0, len(pick))
        ys.append(y)
    return Pd, q, A, l, u, np.stack(ys)


class _Recorder(QpWorkspace):
    """Delegates to the controller's workspace and records what it is given."""

    def __init__(self, inner: QpWorkspace, log: list) -> None:
        self.inner, self.log, self.cur = inner, log, {}

    @property
    def n_setups(self) -> int:  # type: ignore[override]
        return self.inner.n_setups

    def setup(self, P, q, A, l, u) -> None:
        self.log.append(("setup", (P.copy(), q.copy(), A.copy(), l.copy(), u.copy())))
        self.inner.setup(P, q, A, l, u)

    def update(self, q=None, l=None, u=None, Ax=None) -> None:
        self.cur = {"q": np.array(q), "l": np.array(l), "u": np.array(u), "Ax": np.array(Ax)}
        self.inner.update(q=q, l=l, u=u, Ax=Ax)

    def warm_start(self, x, y) -> None:
        self.cur["y"] = np.array(y)
        self.inner.warm_start(x, y)

    def solve(self) -> QpResult:
        res = self.inner.solve()
        self.log.append(("solve", self.cur))
        return res


def closed_loop_qps(n_peds: int, steps: int) -> dict[str, np.ndarray]:
    """The QPs of benchmarks/mpc_step.py's loop (crossing pedestrians, chair circling an
    8 m square): the one setup (P, A in CSC, q, l, u) and every solve's q, l, u, Ax and
    warm-start y, stacked."""
    log: list = []
    make = mws.make_workspace
    mws.make_workspace = lambda *a, **k: _Recorder(make(*a, **k), log)
    try:
        rng = np.random.default_rng(0)
        # The wall-clock cap lifted (a loaded machine must not change the QPs); no
        # passing-side candidates (their extra solves change the sequence; same structure),
        # no evasion (mpc.evade, added after the data: it steers the loop out of hard QPs),
        # the thesis's cost (mpc.jerk_weight, added after the data: its QPs are easier).
        params = MpcParams(time_limit=100.0, passing_people=0, evade="off", jerk_weight=0.0)
        vp = VehicleParams()
        loop = crossing_loop(n_peds, rng)
        ws = ctl.make_controller(params, vp, loop.waypoints)
        pose, ped, vel = loop.pose, loop.ped_pos, loop.ped_vel
        for _ in range(steps):
            out = ctl.controller_step(ws, pose, 0.0, ctl.Obstacles(ped_pos=ped, ped_vel=vel))
            v, w = saturate_command(out.v, out.w, vp)
            ctl.notify_applied(ws, v, w, pose)
            pose = integrate_unicycle(pose, v, w, params.tau)
            ped = advance_pedestrians(ped, vel, params.tau)
    finally:
        mws.make_workspace = make
    setups = [e[1] for e in log if e[0] == "setup"]
    assert len(setups) == 1, "the loop grew its slots: one setup expected"
    P, q, A, l, u = setups[0]
    solves = [e[1] for e in log if e[0] == "solve"]
    d = {"P_data": P.data, "P_indices": P.indices, "P_indptr": P.indptr,
         "A_data": A.data, "A_indices": A.indices, "A_indptr": A.indptr,
         "shape": np.array([A.shape[0], A.shape[1]]), "q0": q, "l0": l, "u0": u}
    for k in ("q", "l", "u", "Ax", "y"):
        d[k] = np.stack([s[k] for s in solves])
    return d


def replay(d: dict, prefix: str, cls=ActiveSetWorkspace) -> list[QpResult]:
    """Solve the recorded QPs ``prefix`` of ``d`` in order, in one fresh workspace."""
    m, n = (int(v) for v in d[f"{prefix}shape"])
    P = sp.csc_matrix((d[f"{prefix}P_data"], d[f"{prefix}P_indices"], d[f"{prefix}P_indptr"]),
                      shape=(n, n))
    A = sp.csc_matrix((d[f"{prefix}A_data"], d[f"{prefix}A_indices"], d[f"{prefix}A_indptr"]),
                      shape=(m, n))
    ws = cls(max_iter=1000, time_limit=100.0)
    ws.setup(P, d[f"{prefix}q0"], A, d[f"{prefix}l0"], d[f"{prefix}u0"])
    out = []
    for i in range(len(d[f"{prefix}q"])):
        ws.update(q=d[f"{prefix}q"][i], l=d[f"{prefix}l"][i], u=d[f"{prefix}u"][i],
                  Ax=d[f"{prefix}Ax"][i])
        ws.warm_start(None, d[f"{prefix}y"][i])
        out.append(ws.solve())
    return out


#: Closed loops recorded: (pedestrians, steps).
LOOPS = ((4, 230), (10, 150))
#: Random QPs (seeds).
RANDOM_QPS = 24


def activeset_data() -> dict[str, np.ndarray]:
    data: dict[str, np.ndarray] = {}
    for seed in range(RANDOM_QPS):
        Pd, q, A, l, u, ys = random_qp_case(seed)
        res = _solve_all(Pd, q, A, l, u, ys)
        data.update({f"qp{seed}_{k}": v for k, v in
                     (("Pd", Pd), ("q", q), ("A", A), ("l", l), ("u", u), ("ys", ys))})
        data[f"qp{seed}_status"] = np.array([r.status for r in res])
        data[f"qp{seed}_x"] = np.stack([r.x for r in res])
    for n_peds, steps in LOOPS:
        pre = f"loop{n_peds}_"
        d = {pre + k: v for k, v in closed_loop_qps(n_peds, steps).items()}
        res = replay(d, pre)
        d[pre + "status"] = np.array([r.status for r in res])
        d[pre + "iters"] = np.array([r.iters for r in res])
        d[pre + "x"] = np.stack([r.x for r in res])
        data.update(d)
    return data


def main() -> None:
    from hawheel_core.primitives.database import write_npz

    DATA.mkdir(exist_ok=True)
    with blas.single_threaded():
        write_npz(DATA / "equivalence.npz", equivalence_data())
        write_npz(DATA / "activeset_qps.npz", activeset_data())
    for f in ("equivalence.npz", "activeset_qps.npz"):
        print(f"{DATA / f}: {(DATA / f).stat().st_size:,} bytes")


if __name__ == "__main__":
    main()
