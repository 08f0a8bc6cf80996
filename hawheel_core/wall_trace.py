"""Occupancy grid -> wall polygons, once, at the scenario edge (issue 16; thesis 3.3's walls).

:func:`trace_grid`: 1. contour: marching squares (``contourpy``) on the cell centres at
``LEVEL = 0.49``, filled with holes, so a one-cell wall stays one cell thick and a free
pocket a hole (saddles join, conservatively); 2. simplify: topology-preserving
Douglas-Peucker (``shapely.simplify``) at ``SIMPLIFY_CELLS``; 3. convex pieces: GEOS's
constrained Delaunay triangulation, triangles the loop (MPC rows, lidar, collision,
rendering) takes as ordinary walls. Error bound: every traced point lies within
``TOLERANCE_CELLS`` (0.5) cell of a non-free cell, every non-free centre is inside,
every free one outside. :func:`traced_walls` caches the result by content under
``$HAWHEEL_CACHE/walls``.

Details: ``docs/internals.md`` (Wall tracing).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Marching-squares level between free (0) and non-free (1) cell centres.
LEVEL = 0.49
#: Douglas-Peucker tolerance [cells].
SIMPLIFY_CELLS = 0.1
#: Bound of the traced walls' distance to the grid's non-free cells [cells]:
#: sqrt(2)/4 (corner cut) + (0.5 - LEVEL) + SIMPLIFY_CELLS = 0.464 <= 0.5.
TOLERANCE_CELLS = 0.5
#: Bumped whenever the steps above change (part of the cache key).
VERSION = 1


@dataclass(frozen=True)
class TracedWalls:
    """The non-free cells of a grid as polygons with holes and as convex pieces."""

    rings: tuple[np.ndarray, ...]
    """Every ring (n, 2) [m] of every polygon, not closed (last != first)."""
    ring_polygon: np.ndarray
    """(R,) int: polygon of each ring; a polygon's first ring is its shell, the rest holes."""
    pieces: tuple[np.ndarray, ...]
    """Triangles (3, 2) [m], counter-clockwise; their union is the polygons."""
    tolerance: float
    """Error bound [m] (``TOLERANCE_CELLS`` x resolution)."""

    @property
    def n_polygons(self) -> int:
        return int(self.ring_polygon.max()) + 1 if len(self.ring_polygon) else 0

    @property
    def n_edges(self) -> int:
        """Edges of the polygons' rings."""
        return int(sum(len(r) for r in self.rings))


def _contour_polygons(occ: np.ndarray, origin: np.ndarray, resolution: float) -> list:
    """Shapely polygons (with holes) of the marching-squares contour of ``occ``."""
    import contourpy
    import shapely

    z = np.pad(occ.astype(np.float64), 1)
    ny, nx = z.shape
    x = origin[0] + (np.arange(nx) - 0.5) * resolution
    y = origin[1] + (np.arange(ny) - 0.5) * resolution
    gen = contourpy.contour_generator(x, y, z, fill_type=contourpy.FillType.OuterOffset,
                                      name="serial")
    points, offsets = gen.filled(LEVEL, 2.0)
    polys = []
    for p, off in zip(points, offsets, strict=True):
        rings = [p[off[i]:off[i + 1]] for i in range(len(off) - 1)]
        polys.append(shapely.Polygon(rings[0], rings[1:]))
    return polys


def _rings_of(poly) -> list[np.ndarray]:
    import shapely

    out = [np.asarray(shapely.get_coordinates(poly.exterior))[:-1]]
    out += [np.asarray(shapely.get_coordinates(h))[:-1] for h in poly.interiors]
    return out


def _triangles(polys: list) -> np.ndarray:
    """Counter-clockwise triangles (T, 3, 2) [m] of the polygons (with their holes)."""
    import shapely

    if not polys:
        return np.zeros((0, 3, 2))
    tri = shapely.get_parts(shapely.constrained_delaunay_triangles(np.asarray(polys, object)))
    tri = shapely.get_parts(tri)
    if len(tri) == 0:
        return np.zeros((0, 3, 2))
    c = shapely.get_coordinates(tri).reshape(len(tri), 4, 2)[:, :3]
    area = ((c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1])
            - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0]))
    c = np.where((area < 0)[:, None, None], c[:, ::-1], c)
    return np.ascontiguousarray(c[np.abs(area) > 1e-15])


def trace_grid(occ: np.ndarray, origin: np.ndarray, resolution: float) -> TracedWalls:
    """Walls of the non-free cells ``occ`` (ny, nx) bool [iy, ix] (row 0 at the bottom) of
    a grid with lower-left corner ``origin`` (2,) [m] and cell size ``resolution`` [m]."""
    import shapely

    occ = np.asarray(occ, dtype=bool)
    origin = np.asarray(origin, dtype=float)
    res = float(resolution)
    polys = shapely.simplify(np.asarray(_contour_polygons(occ, origin, res), object),
                             SIMPLIFY_CELLS * res, preserve_topology=True)
    polys = [p for p in polys if not p.is_empty and p.area > 0.0]
    rings: list[np.ndarray] = []
    owner: list[int] = []
    for i, p in enumerate(polys):
        for r in _rings_of(p):
            rings.append(r)
            owner.append(i)
    return TracedWalls(tuple(rings), np.asarray(owner, dtype=np.int64),
                       tuple(_triangles(polys)), TOLERANCE_CELLS * res)


def _cache_dir() -> Path:
    return Path(os.environ.get("HAWHEEL_CACHE", Path.home() / ".cache" / "hawheel")) / "walls"


def _key(occ: np.ndarray, origin: np.ndarray, resolution: float) -> str:
    h = hashlib.sha256()
    h.update(repr((VERSION, LEVEL, SIMPLIFY_CELLS, TOLERANCE_CELLS, occ.shape,
                   tuple(float(o) for o in origin), float(resolution))).encode())
    h.update(np.packbits(occ).tobytes())
    return h.hexdigest()[:32]


def _pack(arrays: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    off = np.cumsum([0] + [len(a) for a in arrays]).astype(np.int64)
    flat = np.concatenate(arrays) if arrays else np.zeros((0, 2))
    return flat, off


def _unpack(flat: np.ndarray, off: np.ndarray) -> tuple[np.ndarray, ...]:
    out = []
    for i in range(len(off) - 1):
        a = flat[off[i]:off[i + 1]]
        a.setflags(write=False)
        out.append(a)
    return tuple(out)


def _load(path: Path) -> TracedWalls | None:
    try:
        with np.load(path) as z:
            return TracedWalls(_unpack(z["rings"], z["ring_off"]), z["ring_polygon"],
                               _unpack(z["pieces"], z["piece_off"]), float(z["tolerance"]))
    except (OSError, KeyError, ValueError):
        return None


def _store(path: Path, tw: TracedWalls) -> None:
    from hawheel_core.fileio import atomic_write

    rings, ring_off = _pack(tw.rings)
    pieces, piece_off = _pack(tw.pieces)
    buf = io.BytesIO()
    np.savez(buf, rings=rings, ring_off=ring_off, ring_polygon=tw.ring_polygon,
             pieces=pieces, piece_off=piece_off, tolerance=tw.tolerance)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, buf.getvalue())
    except OSError:
        return  # an unwritable cache only costs the next import the tracing


def traced_walls(occ: np.ndarray, origin: np.ndarray, resolution: float,
                 cache: bool = True) -> TracedWalls:
    """:func:`trace_grid`, cached by content under ``$HAWHEEL_CACHE/walls``."""
    occ = np.ascontiguousarray(occ, dtype=bool)
    origin = np.asarray(origin, dtype=float)
    path = _cache_dir() / f"{_key(occ, origin, resolution)}.npz"
    if cache and path.is_file():
        tw = _load(path)
        if tw is not None:
            return tw
    tw = trace_grid(occ, origin, resolution)
    if cache:
        _store(path, tw)
    return tw


__all__ = ["LEVEL", "SIMPLIFY_CELLS", "TOLERANCE_CELLS", "TracedWalls", "trace_grid",
           "traced_walls"]
