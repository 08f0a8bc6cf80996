"""A certified bound behind the oracle's "infeasible" (issue 22): a reachable set on a grid
that over-approximates every chair with our footprint and limits.

Premise: the loop judges the goal at the step instants and contacts at the sub-step
instants; the footprint is the L x W rectangle ``offset`` ahead of C, ``|v| <= v_max``,
``|w| <= w_max``. Relaxation (each step only enlarges the set): only the footprint's
inscribed disc must stay clear, moving holonomically at ``v_max + |offset| w_max``;
people as the loop places them at the sub-steps, walls, no static discs; R_k, the cells
the disc centre may occupy at t_k, from sub-step dilations rounded outward intersected
with the free cells rounded inward (and coarser dilations from earlier steps, so the
rounding does not compound); outside the grid nothing is an obstacle. If no R_k with
k <= n - 1 meets the goal cells, no chair within the premise reaches the goal in time:
certified infeasible; else the first such k is a lower bound ``k tau`` on any arrival.

The construction in full: ``docs/internals.md`` (Oracle certificate).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from hawheel_core.bench.scenes import Scene
from hawheel_core.oracle.future import Future, people_future
from hawheel_core.params import BODY_RADIUS_M


@dataclass(frozen=True)
class ReachGrid:
    """Resolution of the reachable-set computation."""

    cell: float = 0.05
    """Grid cell side g [m]."""
    margin: float = 3.0
    """The grid is the bounding box of start and goal widened by this [m]."""
    scales: tuple[int, ...] = (5, 25)
    """Coarse terms D(R_{k-m}, m v tau) [steps]."""


DEFAULT_GRID = ReachGrid()


@dataclass(frozen=True)
class Premise:
    """The chair every certificate speaks about (module docstring)."""

    r_in: float
    """Inscribed disc radius of the footprint [m]."""
    offset: float
    """Its centre F ahead of C [m]."""
    speed: float
    """Bound on F's speed [m/s]."""
    body_r: float
    """Person disc radius [m]."""
    goal: np.ndarray
    """Goal (2,) [m]."""
    goal_r: float
    """F must come within this of the goal [m] (goal radius + |offset|)."""
    tau: float
    """Step [s]."""
    last_step: int
    """Last step index at which the goal counts."""


@dataclass(frozen=True)
class Certificate:
    """The reachable-set verdict on one scene."""

    infeasible: bool
    """True: no chair within the premise reaches the goal in time (a proof)."""
    first_goal_step: int
    """First step whose R meets the goal cells (-1: none)."""
    empty_step: int
    """Step at which R became empty (-1: never)."""
    lower_bound_s: float
    """Certified lower bound [s] on any chair's arrival (inf when infeasible)."""
    cells: int
    """Grid cells."""
    seconds: float
    """CPU time of the computation [s]."""


@dataclass(frozen=True)
class Grid:
    """The grid's geometry: cell (i, j) spans x0 + [i, i + 1) g, y0 + [j, j + 1) g."""

    x0: float
    y0: float
    g: float
    nx: int
    ny: int
    ring: int
    """Width of the never-removed outer ring [cells]."""

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres (nx, ny) x and y [m]."""
        xs = self.x0 + (np.arange(self.nx) + 0.5) * self.g
        ys = self.y0 + (np.arange(self.ny) + 0.5) * self.g
        return np.meshgrid(xs, ys, indexing="ij")

    def index(self, p: np.ndarray) -> tuple[int, int]:
        """The cell holding point p (2,)."""
        return (int(math.floor((p[0] - self.x0) / self.g)),
                int(math.floor((p[1] - self.y0) / self.g)))


def premise(scene: Scene) -> Premise:
    """The premise of ``scene``'s chair and loop."""
    vp, mp = scene.world.robot.vehicle, scene.world.mpc
    tau = float(mp.tau)
    n = max(1, int(round(scene.time_limit / tau)))
    off = float(vp.footprint_offset)
    return Premise(r_in=min(vp.length, vp.width) / 2.0, offset=off,
                   speed=float(mp.v_max) + abs(off) * float(vp.w_max), body_r=BODY_RADIUS_M,
                   goal=np.asarray(scene.goal, float), goal_r=float(scene.goal_radius) + abs(off),
                   tau=tau, last_step=n - 1)


def centre_of(pose: np.ndarray, pr: Premise) -> np.ndarray:
    """F, the inscribed disc's centre, at pose (x, y, theta)."""
    return np.array([pose[0] + pr.offset * math.cos(pose[2]),
                     pose[1] + pr.offset * math.sin(pose[2])])


def make_grid(start: np.ndarray, pr: Premise, spec: ReachGrid) -> Grid:
    """The bounding box of start and goal widened by ``spec.margin``, plus the ring."""
    g = spec.cell
    ring = max(1, int(math.ceil(pr.speed * pr.tau / g)))
    lo = np.minimum(start, pr.goal) - spec.margin - ring * g
    hi = np.maximum(start, pr.goal) + spec.margin + ring * g
    nx, ny = (int(math.ceil(x)) for x in (hi - lo) / g)
    return Grid(float(lo[0]), float(lo[1]), g, nx, ny, ring)


def wall_blocked(grid: Grid, walls: tuple[np.ndarray, ...], r_in: float) -> np.ndarray:
    """(nx, ny) cells lying wholly within ``r_in`` of a wall polygon (centre deeper than
    r_in - g / sqrt 2: every point of the cell is then within r_in)."""
    out = np.zeros((grid.nx, grid.ny), bool)
    if not walls:
        return out
    import shapely

    cx, cy = grid.centres()
    pts = shapely.points(cx.ravel(), cy.ravel())
    lim = r_in - grid.g / math.sqrt(2.0) - 1e-9
    if lim < 0:
        return out
    for w in walls:
        w = np.asarray(w, float).reshape(-1, 2)
        geom = shapely.Polygon(w) if len(w) >= 3 else shapely.LineString(w)
        out |= (shapely.distance(geom, pts) <= lim).reshape(out.shape)
    return out


def people_blocked(grid: Grid, centres: np.ndarray, rho: float) -> np.ndarray:
    """(nx, ny) cells lying wholly inside one disc of radius ``rho`` around a centre of
    ``centres`` (q, 2): all four corners within it (a disc is convex)."""
    out = np.zeros((grid.nx, grid.ny), bool)
    g, half = grid.g, grid.g / 2.0
    lim = (rho - 1e-9) ** 2
    for px, py in centres:
        i0 = max(0, int(math.floor((px - rho - grid.x0) / g)))
        i1 = min(grid.nx, int(math.ceil((px + rho - grid.x0) / g)) + 1)
        j0 = max(0, int(math.floor((py - rho - grid.y0) / g)))
        j1 = min(grid.ny, int(math.ceil((py + rho - grid.y0) / g)) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        dx = np.abs(grid.x0 + (np.arange(i0, i1) + 0.5) * g - px) + half
        dy = np.abs(grid.y0 + (np.arange(j0, j1) + 0.5) * g - py) + half
        out[i0:i1, j0:j1] |= dx[:, None] ** 2 + dy[None, :] ** 2 <= lim
    return out


def goal_cells(grid: Grid, pr: Premise) -> np.ndarray:
    """(nx, ny) cells with some point within ``goal_r`` of the goal."""
    cx, cy = grid.centres()
    ex = np.maximum(np.abs(cx - pr.goal[0]) - grid.g / 2.0, 0.0)
    ey = np.maximum(np.abs(cy - pr.goal[1]) - grid.g / 2.0, 0.0)
    return ex * ex + ey * ey <= pr.goal_r ** 2 + 1e-12


_SQUARE = np.ones((3, 3), bool)


def dilate(a: np.ndarray, r_cells: float) -> np.ndarray:
    """D(a, r) rounded outward: cells with a point within r (in cells) of a point of a
    cell of ``a``: the 3 x 3 dilation (any two touching cells), then every cell whose
    centre is within r of a centre of that (an exact decomposition of the square-to-square
    distance max(|di| - 1, 0), max(|dj| - 1, 0))."""
    if not a.any():
        return a.copy()
    b = ndimage.binary_dilation(a, structure=_SQUARE)
    if r_cells <= 0:
        return b
    if r_cells < 1.0:
        return b  # centre distances are whole cells or more: only b itself is that close
    return ndimage.distance_transform_edt(~b) <= r_cells + 1e-9


def present(pos: np.ndarray, k: int, a: float) -> np.ndarray:
    """Centres (q, 2) of the people the loop can touch at t = (k - 1 + a) tau, k >= 1:
    interpolated between steps k - 1 and k as the loop does (NaN, so absent, unless
    present at both)."""
    ok = np.all(np.isfinite(pos[k - 1]), axis=1) & np.all(np.isfinite(pos[k]), axis=1)
    return pos[k - 1][ok] + a * (pos[k][ok] - pos[k - 1][ok])


def reach_sets(scene: Scene, future: Future | None = None, spec: ReachGrid = DEFAULT_GRID,
               stop_at_goal: bool = True) -> tuple[Grid, Premise, list[np.ndarray]]:
    """(grid, premise, [R_0, R_1, ...]) at the step instants (module docstring), up to
    the first step that meets the goal (``stop_at_goal``), R's emptiness or the last goal
    step. Between step instants R is propagated through the loop's sub-step instants
    (dilation by v h, the people there removed); at each step instant the coarse terms
    are intersected in."""
    future = future or people_future(scene)
    pr = premise(scene)
    f0 = centre_of(np.asarray(scene.world.robot.pose, float), pr)
    grid = make_grid(f0, pr, spec)
    ring = np.zeros((grid.nx, grid.ny), bool)
    ring[:grid.ring], ring[-grid.ring:], ring[:, :grid.ring], ring[:, -grid.ring:] = (
        True, True, True, True)
    walls = wall_blocked(grid, future.walls, pr.r_in) & ~ring
    goal = goal_cells(grid, pr)
    step = pr.speed * pr.tau / grid.g  # [cells per step]
    n_sub = max(1, int(scene.world.sim.substeps))
    r0 = np.zeros((grid.nx, grid.ny), bool)
    r0[grid.index(f0)] = True
    sets = [r0]
    outside = False
    last = min(pr.last_step, future.pos.shape[0] - 1)
    for k in range(1, last + 1):
        if stop_at_goal and (sets[-1] & goal).any():
            break
        r = sets[k - 1]
        for s in range(1, n_sub + 1):
            free = ~(walls | (people_blocked(grid, present(future.pos, k, s / n_sub),
                                             pr.r_in + pr.body_r) & ~ring))
            r = free & dilate(r, step / n_sub)
            if s == n_sub:
                for m in (1, *spec.scales, k):
                    if m <= k:
                        r &= dilate(sets[k - m], m * step)
            if outside or (r & ring).any():
                outside = True
                r |= ring
        sets.append(r)
        if not r.any():
            break
    return grid, pr, sets


def certify(scene: Scene, future: Future | None = None, spec: ReachGrid = DEFAULT_GRID
            ) -> Certificate:
    """The certificate on ``scene`` (module docstring)."""
    c0 = time.process_time()
    grid, pr, sets = reach_sets(scene, future, spec)
    goal = goal_cells(grid, pr)
    hit = next((k for k, r in enumerate(sets) if (r & goal).any()), -1)
    empty = len(sets) - 1 if not sets[-1].any() else -1
    return Certificate(infeasible=hit < 0, first_goal_step=hit, empty_step=empty,
                       lower_bound_s=hit * pr.tau if hit >= 0 else math.inf,
                       cells=grid.nx * grid.ny, seconds=time.process_time() - c0)
