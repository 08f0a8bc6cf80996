"""The planner's state lattice: positions x speeds x headings as one flat int index.

Positions are the multiples of ``grid.cell`` inside the map bounds (``X_i = x0 + i
cell``, ``Y_j = y0 + j cell``), padded by ``pad`` (the database extent) so that a
primitive shifted from any in-bounds position still has a valid index (padded positions
are never free). Flat indices: ``pos = (j + pad) px + (i + pad)``, ``state = pos (H S)
+ h S + v``, so a primitive from (hs, vs) by (dx, dy) to (he, ve) moves a state index by
the constant ``(dy px + dx) H S + (he S + ve) - (hs S + vs)`` (thesis 5.4.1's lattice).
A state is free when the oriented footprint at rest at its pose touches no occupied
cell (conservatively: centres within the footprint grown by half a cell diagonal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hawheel_core.params import GoalRegion, VehicleParams
from hawheel_core.primitives.types import GridSpec
from hawheel_core.vehicle import wrap_angle


@dataclass(frozen=True)
class Lattice:
    """Index arithmetic of a padded state lattice over one map."""

    cell: float
    """Lattice cell [m]."""
    x0: float
    """World x [m] of lattice column i = 0."""
    y0: float
    """World y [m] of lattice row j = 0."""
    nx: int
    """In-bounds lattice columns."""
    ny: int
    """In-bounds lattice rows."""
    pad: int
    """Padding [lattice cells] on every side."""
    headings: np.ndarray
    """Heading values (H,) [rad]."""
    speeds: np.ndarray
    """Speed values (S,) [m/s]."""

    @property
    def n_heading(self) -> int:
        return int(self.headings.shape[0])

    @property
    def n_speed(self) -> int:
        return int(self.speeds.shape[0])

    @property
    def hs(self) -> int:
        """States per position, H * S."""
        return self.n_heading * self.n_speed

    @property
    def px(self) -> int:
        """Padded columns."""
        return self.nx + 2 * self.pad

    @property
    def py(self) -> int:
        """Padded rows."""
        return self.ny + 2 * self.pad

    @property
    def n_pos(self) -> int:
        """Padded positions."""
        return self.px * self.py

    @property
    def n_states(self) -> int:
        """Padded states."""
        return self.n_pos * self.hs

    def pos_index(self, i: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        """Flat padded position index of lattice column i, row j (in-bounds coordinates)."""
        return (np.asarray(j) + self.pad) * self.px + (np.asarray(i) + self.pad)

    def state_index(self, i, j, h, v) -> np.ndarray:
        """Flat state index of (column, row, heading index, speed index)."""
        hh = np.asarray(h)
        return (self.pos_index(i, j) * self.n_heading + hh) * self.n_speed + np.asarray(v)

    def decode(self, state: np.ndarray | int) -> tuple[np.ndarray, ...]:
        """(i, j, h, v) of flat state indices (in-bounds coordinates, may be negative)."""
        s = np.asarray(state, dtype=np.int64)
        v = s % self.n_speed
        h = (s // self.n_speed) % self.n_heading
        pos = s // self.hs
        i = pos % self.px - self.pad
        j = pos // self.px - self.pad
        return i, j, h, v

    def state_values(self, state: np.ndarray | int) -> np.ndarray:
        """(m, 4) x [m], y [m], heading [rad], speed [m/s] of flat state indices."""
        i, j, h, v = self.decode(np.atleast_1d(state))
        return np.stack(
            [self.x0 + i * self.cell, self.y0 + j * self.cell,
             self.headings[h], self.speeds[v]], axis=1)

    def pos_xy(self, pos: np.ndarray | int) -> np.ndarray:
        """(m, 2) world position [m] of flat padded position indices."""
        p = np.atleast_1d(np.asarray(pos, dtype=np.int64))
        i = p % self.px - self.pad
        j = p // self.px - self.pad
        return np.stack([self.x0 + i * self.cell, self.y0 + j * self.cell], axis=1)

    def in_bounds_positions(self) -> np.ndarray:
        """Flat padded indices (nx ny,) of the in-bounds positions, row-major."""
        jj, ii = np.meshgrid(np.arange(self.ny), np.arange(self.nx), indexing="ij")
        return self.pos_index(ii.ravel(), jj.ravel()).astype(np.int64)

    def nearest_state(self, x: float, y: float, heading: float, speed: float) -> int:
        """The lattice state nearest to a pose and speed; ValueError outside the bounds."""
        i = int(round((x - self.x0) / self.cell))
        j = int(round((y - self.y0) / self.cell))
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            raise ValueError(f"pose ({x:.3f}, {y:.3f}) is outside the planning lattice")
        step = 2.0 * math.pi / self.n_heading
        h = int(round(float(np.mod(heading, 2.0 * math.pi)) / step)) % self.n_heading
        v = int(np.argmin(np.abs(self.speeds - speed)))
        return int(self.state_index(i, j, h, v))


def build_lattice(bounds: np.ndarray, grid: GridSpec) -> Lattice:
    """The lattice of multiples of ``grid.cell`` inside ``bounds`` [[xmin, ymin], [xmax, ymax]]."""
    b = np.asarray(bounds, dtype=float)
    c = float(grid.cell)
    i0 = math.ceil(b[0, 0] / c - 1e-9)
    i1 = math.floor(b[1, 0] / c + 1e-9)
    j0 = math.ceil(b[0, 1] / c - 1e-9)
    j1 = math.floor(b[1, 1] / c + 1e-9)
    if i1 < i0 or j1 < j0:
        raise ValueError("map bounds hold no lattice point")
    return Lattice(cell=c, x0=i0 * c, y0=j0 * c, nx=i1 - i0 + 1, ny=j1 - j0 + 1,
                   pad=int(grid.extent), headings=np.asarray(grid.headings, dtype=float),
                   speeds=np.asarray(grid.speeds, dtype=float))


def map_ratio(lat: Lattice, origin: np.ndarray, resolution: float) -> tuple[int, int, int]:
    """(ratio, mx0, my0): map cells per lattice cell and the map cell of lattice (0, 0).

    The map cell must divide the lattice cell and the lattice points must be map
    cell corners (then swept-cell offsets are exact); ValueError otherwise.
    """
    ratio = lat.cell / resolution
    r = int(round(ratio))
    fx = (lat.x0 - float(origin[0])) / resolution
    fy = (lat.y0 - float(origin[1])) / resolution
    if abs(ratio - r) > 1e-6 or abs(fx - round(fx)) > 1e-6 or abs(fy - round(fy)) > 1e-6:
        raise ValueError(
            f"map resolution {resolution} m must divide the lattice cell {lat.cell} m and "
            "the map origin must lie on the map grid through the lattice points")
    return r, int(round(fx)), int(round(fy))


def footprint_offsets(heading: float, vehicle: VehicleParams, resolution: float) -> np.ndarray:
    """(k, 2) int map-cell offsets (ix, iy), relative to the cell whose lower-left corner is
    the pose's position, of every cell the footprint at rest may touch (conservative)."""
    reach = vehicle.circumradius + resolution
    n = int(math.ceil(reach / resolution)) + 1
    ix, iy = np.meshgrid(np.arange(-n, n), np.arange(-n, n), indexing="ij")
    cx = (ix.ravel() + 0.5) * resolution
    cy = (iy.ravel() + 0.5) * resolution
    c, s = math.cos(heading), math.sin(heading)
    lx = c * cx + s * cy - vehicle.footprint_offset
    ly = -s * cx + c * cy
    grow = resolution * math.sqrt(0.5)
    inside = (np.abs(lx) <= vehicle.length / 2 + grow) & (np.abs(ly) <= vehicle.width / 2 + grow)
    return np.stack([ix.ravel()[inside], iy.ravel()[inside]], axis=1).astype(np.int64)


def free_state_mask(lat: Lattice, occupancy: np.ndarray, origin: np.ndarray,
                    resolution: float, vehicle: VehicleParams, beat=None) -> np.ndarray:
    """(n_states,) bool: in-bounds states whose footprint at rest is free (off-map =
    occupied); ``beat()`` after every fourth heading."""
    ratio, mx0, my0 = map_ratio(lat, origin, resolution)
    occ = np.asarray(occupancy, dtype=bool)
    ny, nx = occ.shape
    jj, ii = np.meshgrid(np.arange(lat.ny), np.arange(lat.nx), indexing="ij")
    mx = mx0 + ii.ravel() * ratio
    my = my0 + jj.ravel() * ratio
    pos = lat.in_bounds_positions()
    free = np.zeros((lat.n_pos, lat.n_heading), dtype=bool)
    for h, th in enumerate(lat.headings):
        off = footprint_offsets(float(th), vehicle, resolution)
        cx = mx[:, None] + off[None, :, 0]
        cy = my[:, None] + off[None, :, 1]
        inside = (cx >= 0) & (cx < nx) & (cy >= 0) & (cy < ny)
        hit = np.where(inside, occ[np.clip(cy, 0, ny - 1), np.clip(cx, 0, nx - 1)], True)
        free[pos, h] = ~hit.any(axis=1)
        if beat is not None and h % 4 == 3:
            beat()
    return np.repeat(free[:, :, None], lat.n_speed, axis=2).ravel()


def goal_state_mask(lat: Lattice, goal: GoalRegion, free: np.ndarray) -> np.ndarray:
    """(n_states,) bool: free states with the position in the goal rectangle, the heading
    within tolerance when one is given, and the speed index nearest ``goal.speed``."""
    cx, cy = goal.center
    w, h = goal.size
    i = np.arange(lat.nx)
    j = np.arange(lat.ny)
    xs = lat.x0 + i * lat.cell
    ys = lat.y0 + j * lat.cell
    tol = 1e-9
    ii = i[np.abs(xs - cx) <= w / 2 + tol]
    jj = j[np.abs(ys - cy) <= h / 2 + tol]
    mask = np.zeros(lat.n_states, dtype=bool)
    if ii.size == 0 or jj.size == 0:
        return mask
    if goal.heading is None:
        hh = np.arange(lat.n_heading)
    else:
        err = np.abs(wrap_angle(lat.headings - goal.heading))
        hh = np.flatnonzero(err <= goal.heading_tolerance + 1e-9)
    v = int(np.argmin(np.abs(lat.speeds - goal.speed)))
    J, I, H = np.meshgrid(jj, ii, hh, indexing="ij")
    idx = lat.state_index(I.ravel(), J.ravel(), H.ravel(), v)
    mask[idx] = True
    return mask & free
