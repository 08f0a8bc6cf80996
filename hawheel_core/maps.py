"""The layered map: binary occupancy + crowd probability on one grid (SPEC 2, thesis 3.4).

Cell (ix, iy) spans ``origin + resolution * [ix, ix+1] x [iy, iy+1]`` [m], arrays are
indexed ``[iy, ix]`` with row 0 at the bottom; points map to half-open cells (within
1e-9 cells of a grid line they snap onto it); outside the grid counts as occupied.
:func:`build_layered_map`: occupancy from the walls (``geometry.rasterise_polygon``:
centre inside or boundary through the cell), the fixed obstacles' virtual boxes and an
imported ROS layer OR-ed in conservatively; probability from the crowd clusters,
overlaps combined as ``1 - prod_i (1 - p_i)``. Inflation by r marks every cell whose
centre lies within r of an occupied cell's area (an exact binary dilation).

Details: ``docs/internals.md`` (Layered map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hawheel_core.crowd import combine_probabilities
from hawheel_core.geometry import point_in_polygon, rasterise_polygon
from hawheel_core.pedestrian import virtual_box
from hawheel_core.world import World

_SNAP = 1e-9


def _snap_floor(u: np.ndarray) -> np.ndarray:
    r = np.round(u)
    return np.floor(np.where(np.abs(u - r) <= _SNAP, r, u)).astype(np.int64)


@dataclass(frozen=True)
class LayeredMap:
    """Binary occupancy and crowd probability on one grid (arrays read-only)."""

    origin: np.ndarray
    """World position (2,) [m] of cell (0, 0)'s lower-left corner."""
    resolution: float
    """Cell size [m]."""
    occupancy: np.ndarray
    """(ny, nx) bool, indexed [iy, ix]: walls, fixed obstacles, imported ROS layer."""
    probability: np.ndarray
    """(ny, nx) float64 in [0, 1], indexed [iy, ix]: crowd occupancy probability."""

    def __post_init__(self) -> None:
        origin = np.array(self.origin, dtype=float).reshape(-1)
        if origin.shape != (2,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin must be a finite (2,) array, got {self.origin!r}")
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0.0:
            raise ValueError(f"resolution must be positive, got {self.resolution}")
        occ = np.array(self.occupancy, dtype=bool)
        prob = np.array(self.probability, dtype=np.float64)
        if occ.ndim != 2:
            raise ValueError(f"occupancy must be 2-D (ny, nx), got shape {occ.shape}")
        if prob.shape != occ.shape:
            raise ValueError(f"probability shape {prob.shape} != occupancy shape {occ.shape}")
        if prob.size and (not np.all(np.isfinite(prob)) or prob.min() < 0 or prob.max() > 1):
            raise ValueError("probability must lie in [0, 1]")
        for a in (origin, occ, prob):
            a.setflags(write=False)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "occupancy", occ)
        object.__setattr__(self, "probability", prob)

    # --- geometry of the grid ---------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx) cells."""
        return self.occupancy.shape  # type: ignore[return-value]

    @property
    def nx(self) -> int:
        return int(self.occupancy.shape[1])

    @property
    def ny(self) -> int:
        return int(self.occupancy.shape[0])

    @property
    def extent(self) -> np.ndarray:
        """[[xmin, ymin], [xmax, ymax]] (2, 2) [m] covered by the grid."""
        size = self.resolution * np.array([self.nx, self.ny], dtype=float)
        return np.stack([self.origin, self.origin + size])

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Cells (..., 2) int (ix, iy) containing world points (..., 2) [m] (may be outside)."""
        return _snap_floor((np.asarray(xy, dtype=float) - self.origin) / self.resolution)

    def cell_to_world(self, ixy: np.ndarray) -> np.ndarray:
        """Centres (..., 2) [m] of cells (..., 2) (ix, iy)."""
        return self.origin + (np.asarray(ixy, dtype=float) + 0.5) * self.resolution

    def cell_centres(self) -> np.ndarray:
        """Centres (ny, nx, 2) [m] of every cell."""
        iy, ix = np.mgrid[0:self.ny, 0:self.nx]
        return self.cell_to_world(np.stack([ix, iy], axis=-1))

    def cell_in_bounds(self, ixy: np.ndarray) -> np.ndarray:
        """(...,) bool: cells (..., 2) (ix, iy) inside the grid."""
        c = np.asarray(ixy)
        return (c[..., 0] >= 0) & (c[..., 0] < self.nx) & (c[..., 1] >= 0) & (c[..., 1] < self.ny)

    def in_bounds(self, xy: np.ndarray) -> np.ndarray:
        """(...,) bool: world points (..., 2) [m] inside the grid."""
        return self.cell_in_bounds(self.world_to_cell(xy))

    # --- lookups ----------------------------------------------------------------
    def occupied_cell(self, ixy: np.ndarray) -> np.ndarray:
        """(...,) bool occupancy of cells (..., 2) (ix, iy); outside the grid is occupied."""
        c = np.asarray(ixy, dtype=np.int64)
        ok = self.cell_in_bounds(c)
        out = np.ones(c.shape[:-1], dtype=bool)
        out[ok] = self.occupancy[c[..., 1][ok], c[..., 0][ok]]
        return out

    def occupied(self, xy: np.ndarray) -> np.ndarray:
        """(...,) bool occupancy at world points (..., 2) [m]; outside the grid is occupied."""
        return self.occupied_cell(self.world_to_cell(xy))

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """(...,) bool: world points (..., 2) [m] inside the grid and not occupied."""
        return ~self.occupied(xy)

    def probability_at(self, xy: np.ndarray) -> np.ndarray:
        """(...,) crowd probability at world points (..., 2) [m]; 0 outside the grid."""
        c = self.world_to_cell(xy)
        ok = self.cell_in_bounds(c)
        out = np.zeros(c.shape[:-1], dtype=float)
        out[ok] = self.probability[c[..., 1][ok], c[..., 0][ok]]
        return out

    # --- derived maps -------------------------------------------------------------
    def inflate(self, radius: float, boundary: bool = True) -> LayeredMap:
        """Map whose occupancy marks every cell with its centre within ``radius`` [m]
        of an occupied cell's area (exact disc dilation); probability unchanged.

        ``boundary=True`` treats the outside of the grid as occupied too, so cells
        within ``radius`` of the grid's edge are marked.
        """
        if not math.isfinite(radius) or radius < 0.0:
            raise ValueError(f"inflation radius must be >= 0, got {radius}")
        occ = self.occupancy
        if radius > 0.0 and occ.size:
            r = radius / self.resolution
            k = int(math.ceil(r + 0.5))
            d = np.arange(-k, k + 1, dtype=float)
            gx = np.maximum(np.abs(d)[None, :] - 0.5, 0.0)
            gy = np.maximum(np.abs(d)[:, None] - 0.5, 0.0)
            structure = np.hypot(gx, gy) <= r * (1.0 + 1e-12)
            from scipy import ndimage  # here: planning never inflates (scipy ~15 MB RSS)

            occ = ndimage.binary_dilation(occ, structure=structure,
                                          border_value=1 if boundary else 0)
        return LayeredMap(self.origin, self.resolution, occ, self.probability)

    def distance_field(self, boundary: bool = True) -> np.ndarray:
        """(ny, nx) distance [m] from each cell centre to the nearest occupied cell centre
        (0 on occupied cells); ``boundary=True`` counts the ring outside the grid as occupied.
        """
        free = ~self.occupancy
        if boundary:
            free = np.pad(free, 1, constant_values=False)
        if not np.any(~free):
            return np.full(self.shape, np.inf)
        from scipy import ndimage

        dist = ndimage.distance_transform_edt(free, sampling=self.resolution)
        return dist[1:-1, 1:-1] if boundary else dist


def grid_for_bounds(bounds: np.ndarray, resolution: float) -> tuple[np.ndarray, tuple[int, int]]:
    """Origin (2,) [m] and shape (ny, nx) of the grid covering bounds [[xmin, ymin], [xmax, ymax]].

    The grid starts at (xmin, ymin) and has ``ceil(size / resolution)`` cells per axis
    (a partial last cell is kept, so the bounds are always covered).
    """
    b = np.asarray(bounds, dtype=float)
    if b.shape != (2, 2) or not np.all(np.isfinite(b)) or np.any(b[1] <= b[0]):
        raise ValueError(f"bounds must be [[xmin, ymin], [xmax, ymax]] with max > min, got {b}")
    if not math.isfinite(resolution) or resolution <= 0.0:
        raise ValueError(f"resolution must be positive, got {resolution}")
    n = np.ceil((b[1] - b[0]) / resolution - 1e-9).astype(int)
    n = np.maximum(n, 1)
    return b[0].copy(), (int(n[1]), int(n[0]))


def resample_occupancy(src: np.ndarray, src_origin: np.ndarray, src_resolution: float,
                       origin: np.ndarray, resolution: float,
                       shape: tuple[int, int]) -> np.ndarray:
    """(ny, nx) bool: map cells overlapped (open interiors) by an occupied source cell.

    ``src`` is (my, mx) bool indexed [iy, ix] with its own origin and resolution.
    """
    src = np.asarray(src, dtype=bool)
    if src.ndim != 2:
        raise ValueError(f"source occupancy must be 2-D, got shape {src.shape}")
    if not math.isfinite(src_resolution) or src_resolution <= 0.0:
        raise ValueError(f"source resolution must be positive, got {src_resolution}")
    ny, nx = shape
    out = np.zeros((ny, nx), dtype=bool)
    sy, sx = np.nonzero(src)
    if len(sx) == 0:
        return out
    corner = np.asarray(src_origin, float) + src_resolution * np.stack([sx, sy], axis=1)
    lo = (corner - np.asarray(origin, float)) / resolution
    hi = lo + src_resolution / resolution
    r_lo, r_hi = np.round(lo), np.round(hi)
    lo = np.where(np.abs(lo - r_lo) <= _SNAP, r_lo, lo)
    hi = np.where(np.abs(hi - r_hi) <= _SNAP, r_hi, hi)
    first = np.floor(lo).astype(np.int64)
    last = np.ceil(hi).astype(np.int64) - 1  # last cell whose open interior meets (lo, hi)
    span = int(np.max(last - first)) + 1
    for dy in range(span):
        for dx in range(span):
            c = first + [dx, dy]
            ok = np.all(c <= last, axis=1) & (c[:, 0] >= 0) & (c[:, 0] < nx) \
                & (c[:, 1] >= 0) & (c[:, 1] < ny)
            out[c[ok, 1], c[ok, 0]] = True
    return out


def build_layered_map(world: World) -> LayeredMap:
    """Rasterise a World's walls, fixed obstacles, ROS layer and crowds (module docstring)."""
    spec = world.map
    res = float(spec.resolution)
    origin, shape = grid_for_bounds(spec.bounds, res)
    occ = np.zeros(shape, dtype=bool)
    drawn = spec.walls[:len(spec.walls) - spec.traced_walls]  # traced ones: the ROS layer
    for wall in drawn:
        occ |= rasterise_polygon(np.asarray(wall, float), origin, res, shape)
    for ob in spec.obstacles:
        box = virtual_box(np.asarray(ob.position, float), float(ob.radius), int(ob.n_sides), 0.0)
        occ |= rasterise_polygon(box, origin, res, shape)
    if spec.ros_occupancy is not None:
        if spec.ros_origin is None or spec.ros_resolution is None:
            raise ValueError("ros_occupancy needs ros_origin and ros_resolution")
        occ |= resample_occupancy(spec.ros_occupancy, spec.ros_origin, float(spec.ros_resolution),
                                  origin, res, shape)
    prob = np.zeros(shape)
    if world.crowds:
        centres = LayeredMap(origin, res, occ, prob).cell_centres().reshape(-1, 2)
        layers = np.zeros((len(world.crowds), shape[0] * shape[1]))
        for i, cl in enumerate(world.crowds):
            inside = point_in_polygon(centres, np.asarray(cl.polygon, float))
            layers[i, inside] = float(cl.probability)
        prob = np.asarray(combine_probabilities(layers, axis=0)).reshape(shape)
    return LayeredMap(origin, res, occ, prob)


def load_ros_map(yaml_path: str | Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Import a ROS map_server map: (occupancy (ny, nx) bool [iy, ix], origin (2,) [m],
    resolution [m]). File reading lives in :mod:`hawheel_core.ros_map` (the file edge).
    """
    from hawheel_core.ros_map import load_ros_map as _load

    return _load(yaml_path)
