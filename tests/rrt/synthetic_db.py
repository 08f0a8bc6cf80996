"""A small analytic primitive database with the contract of ``primitives/`` (tests only).

Headings: the four axis directions. Speeds: ``(0.5,)`` or ``(0.0, 0.5)``. From every
start heading: straight 1 and 2 cells at constant speed, quarter arcs of radius 1 and
2 cells left and right (cruise at 0.5 m/s), and with two speeds straight 1 and 2
cells accelerating 0 -> 0.5 and braking 0.5 -> 0. Each is a closed-form unicycle
motion, so its end state is exact, its cost is
``integral (1 + r_a a^2 + r_w w^2) dt`` in closed form, and its swept cells are the
map cells under the footprint sampled densely along it (dwell = time under it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core.params import VehicleParams
from hawheel_core.primitives.types import GridSpec, PrimitiveTable

CELL = 0.5
V = 0.5
R_A = 0.1
R_W = 0.1


@dataclass(frozen=True)
class Motion:
    h0: int
    length: float
    """Path length [m]."""
    radius: float
    """Signed turn radius [m] (0 = straight)."""
    v0: float
    v1: float


@dataclass(frozen=True)
class Swept:
    indptr: np.ndarray
    cells: np.ndarray
    dwell: np.ndarray


class SyntheticDB:
    """``.grid``, ``.table``, ``.states(i)`` like ``primitives.database.PrimitiveDatabase``."""

    def __init__(self, two_speeds: bool = False, dt: float = 0.05) -> None:
        speeds = np.array([0.0, V]) if two_speeds else np.array([V])
        self.grid = GridSpec(cell=CELL, extent=2, headings=np.arange(4) * math.pi / 2,
                             speeds=speeds, a_max=1.0, w_max=1.0, v_max=V, r_a=R_A, r_w=R_W)
        self.dt = dt
        vi = {float(v): i for i, v in enumerate(speeds)}
        motions: list[Motion] = []
        for h in range(4):
            for cells in (1, 2):
                motions.append(Motion(h, cells * CELL, 0.0, V, V))
                motions.append(Motion(h, cells * CELL * math.pi / 2, cells * CELL, V, V))
                motions.append(Motion(h, cells * CELL * math.pi / 2, -cells * CELL, V, V))
                if two_speeds:
                    motions.append(Motion(h, cells * CELL, 0.0, 0.0, V))
                    motions.append(Motion(h, cells * CELL, 0.0, V, 0.0))
        self.motions = motions
        rows = []
        for m in motions:
            st = self._integrate(m, dt)
            x, y, th = st[-1, 1], st[-1, 2], st[-1, 3]
            dx, dy = int(round(x / CELL)), int(round(y / CELL))
            assert abs(x - dx * CELL) < 1e-9 and abs(y - dy * CELL) < 1e-9
            he = int(round(th / (math.pi / 2))) % 4
            T = st[-1, 0]
            a = (m.v1 - m.v0) / T
            w = 0.0 if m.radius == 0 else (m.v0 / m.radius)
            cost = T * (1.0 + R_A * a * a + R_W * w * w)
            rows.append((m.h0, vi[m.v0], dx, dy, he, vi[m.v1], cost, T))
        r = np.array(rows)
        ints = r[:, :6].astype(np.int64)
        n = len(rows)
        self.table = PrimitiveTable(
            start_heading=ints[:, 0], start_speed=ints[:, 1], dx=ints[:, 2], dy=ints[:, 3],
            end_heading=ints[:, 4], end_speed=ints[:, 5], cost=r[:, 6].copy(),
            duration=r[:, 7].copy(), rep=np.arange(n), sym=np.zeros(n, dtype=np.int64))

    @staticmethod
    def _integrate(m: Motion, dt: float) -> np.ndarray:
        T = m.length / m.v0 if m.v0 == m.v1 else 2 * m.length / (m.v0 + m.v1)
        k = max(int(math.ceil(T / dt)), 1)
        t = np.linspace(0.0, T, k + 1)
        a = (m.v1 - m.v0) / T
        s = m.v0 * t + 0.5 * a * t * t
        th0 = m.h0 * math.pi / 2
        if m.radius == 0:
            th = np.full_like(t, th0)
            x = s * math.cos(th0)
            y = s * math.sin(th0)
        else:
            th = th0 + s / m.radius
            x = m.radius * (np.sin(th) - math.sin(th0))
            y = -m.radius * (np.cos(th) - math.cos(th0))
        v = m.v0 + a * t
        return np.stack([t, x, y, th, v], axis=1)

    def states(self, i: int) -> np.ndarray:
        """(m, 5) t, x, y, theta, v of primitive i from (0, 0)."""
        return self._integrate(self.motions[i], self.dt)

    def swept(self, resolution: float, vehicle: VehicleParams) -> Swept:
        """Cells under the footprint (sampled every ~res/4 of motion), dwell = time."""
        ptr = [0]
        cells_all = []
        dwell_all = []
        for i, m in enumerate(self.motions):
            T = self.table.duration[i]
            k = max(int(math.ceil(m.length / (resolution / 4))), 4)
            st = self._integrate(m, T / k)
            wq = np.full(st.shape[0], T / k)
            wq[[0, -1]] = T / k / 2
            cells, dwell = footprint_dwell(st, wq, vehicle, resolution)
            cells_all.append(cells)
            dwell_all.append(dwell)
            keys = cells
            ptr.append(ptr[-1] + len(keys))
        return Swept(np.array(ptr), np.concatenate(cells_all), np.concatenate(dwell_all))


def footprint_dwell(st: np.ndarray, wq: np.ndarray, vehicle: VehicleParams,
                    res: float) -> tuple[np.ndarray, np.ndarray]:
    """Distinct cells (k, 2) under the grown footprint over samples ``st`` (t, x, y, th, ...)
    and the summed sample weights ``wq`` [s] of the samples covering each."""
    grow = res * 0.75
    hl = vehicle.length / 2 + grow
    hw = vehicle.width / 2 + grow
    u = np.arange(-hl, hl + 1e-9, res / 4) + 1e-6
    w = np.arange(-hw, hw + 1e-9, res / 4) + 1e-6
    U, W = np.meshgrid(u, w, indexing="ij")
    U = U.ravel() + vehicle.footprint_offset
    W = W.ravel()
    c, s = np.cos(st[:, 3])[:, None], np.sin(st[:, 3])[:, None]
    px = st[:, 1:2] + c * U - s * W
    py = st[:, 2:3] + s * U + c * W
    ix = np.floor(px / res).astype(np.int64)
    iy = np.floor(py / res).astype(np.int64)
    nq = st.shape[0]
    off, span = 1 << 12, 1 << 13
    cell_key = (ix + off) * span + (iy + off)
    key = np.unique((cell_key * nq + np.arange(nq)[:, None]).ravel())
    cells_k, inv = np.unique(key // nq, return_inverse=True)
    dwell = np.bincount(inv, weights=wq[key % nq], minlength=cells_k.size)
    cells = np.stack([cells_k // span - off, cells_k % span - off], axis=1)
    return cells, dwell


def footprint_cells(x: float, y: float, th: float, vehicle: VehicleParams,
                    res: float) -> list[tuple[int, int]]:
    """Cells (ix, iy) = floor(p / res) of points on a res/4 grid over the footprint
    grown by half a cell diagonal (conservative)."""
    grow = res * 0.75
    hl = vehicle.length / 2 + grow
    hw = vehicle.width / 2 + grow
    # points off the cell boundaries (1e-6 m), so pieces of a motion see the same cells
    u = np.arange(-hl, hl + 1e-9, res / 4) + 1e-6
    w = np.arange(-hw, hw + 1e-9, res / 4) + 1e-6
    U, W = np.meshgrid(u, w, indexing="ij")
    U = U.ravel() + vehicle.footprint_offset
    W = W.ravel()
    c, s = math.cos(th), math.sin(th)
    px = x + c * U - s * W
    py = y + s * U + c * W
    ij = np.unique(np.stack([np.floor(px / res), np.floor(py / res)], axis=1).astype(int), axis=0)
    return [tuple(r) for r in ij.tolist()]


@dataclass(frozen=True)
class Layers:
    """A stand-in of ``maps.LayeredMap`` (origin, resolution, occupancy, probability)."""

    origin: np.ndarray
    resolution: float
    occupancy: np.ndarray
    probability: np.ndarray


def box_layers(size: tuple[float, float], res: float = 0.1, wall: float = 0.1) -> Layers:
    """An empty rectangular room [0, W] x [0, H] with walls of thickness ``wall`` inside."""
    nx, ny = int(round(size[0] / res)), int(round(size[1] / res))
    occ = np.zeros((ny, nx), dtype=bool)
    k = max(int(round(wall / res)), 1)
    occ[:k, :] = occ[-k:, :] = True
    occ[:, :k] = occ[:, -k:] = True
    return Layers(np.zeros(2), res, occ, np.zeros((ny, nx)))


def fill_rect(arr: np.ndarray, res: float, x0: float, y0: float, x1: float, y1: float,
              value) -> None:
    """Set cells whose centres lie in [x0, x1] x [y0, y1] to ``value``."""
    ny, nx = arr.shape
    xs = (np.arange(nx) + 0.5) * res
    ys = (np.arange(ny) + 0.5) * res
    mx = (xs >= x0) & (xs <= x1)
    my = (ys >= y0) & (ys <= y1)
    arr[np.ix_(my, mx)] = value


def rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """A rectangle polygon (4, 2) [m], counter-clockwise."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def room_world(size: tuple[float, float], walls: list[np.ndarray], crowds=(),
               start=(1.0, 1.0, 0.0), goal=(5.0, 3.0), res: float = 0.1, **gp):
    """A World with outer walls (0.1 m thick, inside the bounds), extra ``walls``,
    ``crowds`` as (polygon, probability) and a global planner on a 1 x 1 m goal."""
    from hawheel_core.params import GlobalPlannerParams, GoalRegion
    from hawheel_core.world import CrowdCluster, MapSpec, RobotSpec, World

    W, H = size
    outer = [rect(0, 0, W, 0.1), rect(0, H - 0.1, W, H), rect(0, 0, 0.1, H),
             rect(W - 0.1, 0, W, H)]
    gp.setdefault("goal_region", GoalRegion(center=goal, size=(1.0, 1.0), speed=V))
    gp.setdefault("start_speed", V)
    return World(
        name="test", seed=0,
        map=MapSpec(bounds=np.array([[0.0, 0.0], [W, H]]), resolution=res,
                    walls=tuple(outer + list(walls))),
        robot=RobotSpec(pose=np.array(start, dtype=float)),
        crowds=tuple(CrowdCluster(polygon=np.asarray(p, float), probability=pr)
                     for p, pr in crowds),
        global_planner=GlobalPlannerParams(**gp))


def footprint_collides(samples: np.ndarray, walls, bounds: np.ndarray,
                       vehicle: VehicleParams) -> np.ndarray:
    """(q,) bool: the footprint at each dense sample (t, x, y, theta, v) meets a wall
    polygon or leaves the bounds (exact polygon geometry, no grid)."""
    from hawheel_core.geometry import point_in_polygon, segments_intersect
    from hawheel_core.vehicle import footprint_corners

    q = samples.shape[0]
    corners = np.stack([footprint_corners(samples[i, 1:4], vehicle) for i in range(q)])
    lo, hi = bounds[0], bounds[1]
    out = np.any((corners < lo) | (corners > hi), axis=(1, 2))
    fe0 = corners
    fe1 = np.roll(corners, -1, axis=1)
    for wall in walls:
        w = np.asarray(wall, float)
        inside = point_in_polygon(corners.reshape(-1, 2), w).reshape(q, 4).any(axis=1)
        we0, we1 = w, np.roll(w, -1, axis=0)
        cross = segments_intersect(fe0[:, :, None, :], fe1[:, :, None, :],
                                   we0[None, None], we1[None, None]).any(axis=(1, 2))
        c, s_ = np.cos(samples[:, 3])[:, None], np.sin(samples[:, 3])[:, None]
        rx = w[None, :, 0] - samples[:, 1:2]
        ry = w[None, :, 1] - samples[:, 2:3]
        lx = c * rx + s_ * ry - vehicle.footprint_offset
        ly = -s_ * rx + c * ry
        held = ((np.abs(lx) <= vehicle.length / 2) & (np.abs(ly) <= vehicle.width / 2)).any(axis=1)
        out |= inside | cross | held
    return out


def all_edges(pb) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(src, dst, cost) of every lattice edge between free states of problem ``pb``,
    evaluated directly (collision inf, crowd cost included): the brute-force reference."""
    lat, t = pb.lat, pb.table
    src, dst, ks = [], [], []
    fs = pb.free_states
    for g in range(lat.hs):
        h, v = divmod(g, lat.n_speed)
        k = np.flatnonzero((t.start_heading == h) & (t.start_speed == v))
        s = fs[fs % lat.hs == g]
        i, j, _, _ = lat.decode(s)
        S, K = np.meshgrid(np.arange(s.size), k, indexing="ij")
        ends = lat.state_index(i[S] + t.dx[K], j[S] + t.dy[K], t.end_heading[K], t.end_speed[K])
        src.append(s[S].ravel())
        dst.append(ends.ravel())
        ks.append(K.ravel())
    src, dst, ks = (np.concatenate(a) for a in (src, dst, ks))
    keep = pb.free[dst]
    src, dst, ks = src[keep], dst[keep], ks[keep]
    return src, dst, t.cost[ks] + pb.edges.w_p * pb.edges.evaluate(src // lat.hs, ks)


@dataclass
class RepSwept:
    """Swept cells stored per representative (the ``SweptCells`` contract)."""

    rep_indptr: np.ndarray
    rep_cells: np.ndarray
    rep_dwell: np.ndarray
    table_rep: np.ndarray
    table_sym: np.ndarray


def all_symmetries(db, swept) -> tuple[PrimitiveTable, RepSwept, Swept]:
    """The table repeated under all 8 symmetry elements: (table, swept cells as
    (representative, sym), the same cells transformed explicitly as a full CSR)."""
    from dataclasses import replace

    from hawheel_core.primitives.footprint import transform_cells

    R = db.table.n
    trep = np.tile(np.arange(R), 8)
    tsym = np.repeat(np.arange(8), R)
    cells, dwell, ptr = [], [], [0]
    for r, sy in zip(trep, tsym, strict=True):
        a, b = swept.indptr[r], swept.indptr[r + 1]
        cells.append(transform_cells(swept.cells[a:b], int(sy)))
        dwell.append(swept.dwell[a:b])
        ptr.append(ptr[-1] + b - a)
    t = db.table
    table = replace(t, **{f: np.tile(getattr(t, f), 8) for f in (
        "start_heading", "start_speed", "dx", "dy", "end_heading", "end_speed", "cost",
        "duration", "rep", "sym")})
    return (table, RepSwept(swept.indptr, swept.cells, swept.dwell, trep, tsym),
            Swept(np.array(ptr), np.concatenate(cells), np.concatenate(dwell)))
