"""Occupancy grid -> wall polygons, once, at the scenario edge (issue 16; thesis 3.3's walls).

:func:`trace_grid`: 1. contour: marching squares (``contourpy``) on the cell centres at
``LEVEL = 0.49``, filled with holes, so a one-cell wall stays one cell thick and a free
pocket a hole (saddles join, conservatively); 2. simplify: topology-preserving
Douglas-Peucker (``shapely.simplify``) at ``SIMPLIFY_CELLS``; 3. convex pieces: a convex
polygon as it is, others by GEOS's constrained Delaunay triangulation merged back
(Hertel-Mehlhorn, at most ``MAX_CORNERS``): the walls the loop (MPC rows, lidar,
collision, rendering) takes as ordinary walls. Error bound: every traced point lies within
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
#: Most corners of a convex piece (the MPC pads every piece to the largest count).
MAX_CORNERS = 8
#: Bumped whenever the steps above change (part of the cache key).
VERSION = 2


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


def _contour_polygons(occ: np.ndarray, origin: np.ndarray, resolution: float) -> np.ndarray:
    """Shapely polygons (with holes) of the marching-squares contour of ``occ``."""
    import contourpy
    import shapely

    z = np.pad(occ.astype(np.float64), 1)
    ny, nx = z.shape
    x = origin[0] + (np.arange(nx) - 0.5) * resolution
    y = origin[1] + (np.arange(ny) - 0.5) * resolution
    gen = contourpy.contour_generator(
        x, y, z, fill_type=contourpy.FillType.ChunkCombinedOffsetOffset, name="serial")
    points, offsets, outer = (c[0] for c in gen.filled(LEVEL, 2.0))
    if points is None:
        return np.zeros(0, object)
    return shapely.from_ragged_array(shapely.GeometryType.POLYGON, points,
                                     (offsets.astype(np.int64), outer.astype(np.int64)))


def _rings(polys: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Every ring (n, 2) of the polygons, not closed, and the polygon of each ring."""
    import shapely

    if len(polys) == 0:
        return [], np.zeros(0, np.int64)
    _, coords, (ring_off, poly_off) = shapely.to_ragged_array(polys)
    owner = np.repeat(np.arange(len(polys)), np.diff(poly_off))
    rings = [coords[ring_off[i]:ring_off[i + 1] - 1] for i in range(len(ring_off) - 1)]
    return rings, owner.astype(np.int64)


def _triangles(polys: np.ndarray) -> np.ndarray:
    """Counter-clockwise triangles (T, 3, 2) [m] of the polygons (with their holes)."""
    import shapely

    if len(polys) == 0:
        return np.zeros((0, 3, 2))
    tri = shapely.get_parts(shapely.constrained_delaunay_triangles(polys))
    tri = shapely.get_parts(tri)
    if len(tri) == 0:
        return np.zeros((0, 3, 2))
    c = shapely.get_coordinates(tri).reshape(len(tri), 4, 2)[:, :3]
    area = ((c[:, 1, 0] - c[:, 0, 0]) * (c[:, 2, 1] - c[:, 0, 1])
            - (c[:, 1, 1] - c[:, 0, 1]) * (c[:, 2, 0] - c[:, 0, 0]))
    c = np.where((area < 0)[:, None, None], c[:, ::-1], c)
    return np.ascontiguousarray(c[np.abs(area) > 1e-15])


def _turn(xs: list, ys: list, a: int, b: int, c: int) -> int:
    """+1 left turn at b (a convex corner), 0 straight on, -1 right turn (reflex)."""
    ax, ay = xs[b] - xs[a], ys[b] - ys[a]
    bx, by = xs[c] - xs[b], ys[c] - ys[b]
    crs = ax * by - ay * bx
    tol = 1e-9 * (abs(ax) + abs(ay)) * (abs(bx) + abs(by))
    return 1 if crs > tol else (-1 if crs < -tol else 0)


def _merge_convex(tris: np.ndarray) -> list[np.ndarray]:
    """Hertel-Mehlhorn: drop the triangulation's diagonals (longest first) while both
    pieces' union stays convex with at most ``MAX_CORNERS`` corners. Returns convex
    counter-clockwise pieces (k, 2) [m] without straight-on vertices; same union."""
    if len(tris) == 0:
        return []
    pts, tv = np.unique(tris.reshape(-1, 2), axis=0, return_inverse=True)
    xs, ys = pts[:, 0].tolist(), pts[:, 1].tolist()
    tv = tv.reshape(-1, 3).tolist()
    pieces: list[list[int] | None] = [list(t) for t in tv]
    corners = [3] * len(tv)
    owner = {}
    for i, (a, b, c) in enumerate(tv):
        owner[a, b] = owner[b, c] = owner[c, a] = i
    diag = [(a, b) for (a, b) in owner if a < b and (b, a) in owner]
    d = pts[[a for a, _ in diag]] - pts[[b for _, b in diag]]
    for k in np.argsort(-np.hypot(d[:, 0], d[:, 1]), kind="stable").tolist():
        a, b = diag[k]
        ia, ib = owner.get((a, b)), owner.get((b, a))
        if ia is None or ib is None or ia == ib:
            continue
        pa, pb = pieces[ia], pieces[ib]
        assert pa is not None and pb is not None
        ja, jb = pa.index(b), pb.index(a)
        ra = pa[ja:] + pa[:ja]  # b ... a (A's edge a -> b closes it)
        rb = pb[jb:] + pb[:jb]  # a ... b
        ta, tb = _turn(xs, ys, ra[-2], a, rb[1]), _turn(xs, ys, rb[-2], b, ra[1])
        if ta < 0 or tb < 0:
            continue
        old = ((_turn(xs, ys, ra[-2], a, b) > 0) + (_turn(xs, ys, a, b, ra[1]) > 0)
               + (_turn(xs, ys, b, a, rb[1]) > 0) + (_turn(xs, ys, rb[-2], b, a) > 0))
        n = corners[ia] + corners[ib] - old + (ta > 0) + (tb > 0)
        if n > MAX_CORNERS:
            continue
        pieces[ia], pieces[ib], corners[ia] = ra + rb[1:-1], None, n
        del owner[a, b], owner[b, a]
        for u, v in zip(rb[:-1], rb[1:], strict=True):
            owner[u, v] = ia
    out = []
    for p in pieces:
        if p is None:
            continue
        m = len(p)
        keep = [p[i] for i in range(m) if _turn(xs, ys, p[i - 1], p[i], p[(i + 1) % m]) > 0]
        out.append(pts[keep])
    return out


def _convex_as_they_are(polys: np.ndarray) -> list[np.ndarray]:
    """Counter-clockwise corners (k, 2) [m] of convex polygons without holes."""
    import shapely

    out: list[np.ndarray] = []
    rings = shapely.get_exterior_ring(polys)
    n = shapely.get_num_coordinates(rings) - 1
    for m in np.unique(n).tolist():
        q = shapely.get_coordinates(rings[n == m]).reshape(-1, m + 1, 2)[:, :-1]
        area2 = np.sum(q[..., 0] * np.roll(q[..., 1], -1, axis=1)
                       - np.roll(q[..., 0], -1, axis=1) * q[..., 1], axis=1)
        q = np.where((area2 > 0)[:, None, None], q, q[:, ::-1])
        e = np.roll(q, -1, axis=1) - q  # e[i]: vertex i -> i + 1; crs[i]: the turn at i + 1
        en = np.roll(e, -1, axis=1)
        crs = e[..., 0] * en[..., 1] - e[..., 1] * en[..., 0]
        size = np.abs(e).sum(axis=2)
        corner = np.roll(crs > 1e-9 * size * np.roll(size, -1, axis=1), 1, axis=1)
        out += [np.ascontiguousarray(qi[ci]) for qi, ci in zip(q, corner, strict=True)]
    return out


def _convex_pieces(polys: np.ndarray) -> list[np.ndarray]:
    """Convex pieces of the polygons: a convex one without holes and with at most
    ``MAX_CORNERS`` vertices as it is, the others triangulated and merged back."""
    import shapely

    if len(polys) == 0:
        return []
    arr = polys
    n_pts = shapely.get_num_coordinates(shapely.get_exterior_ring(arr)) - 1
    convex = ((shapely.get_num_interior_rings(arr) == 0) & (n_pts <= MAX_CORNERS)
              & (shapely.area(shapely.convex_hull(arr)) <= shapely.area(arr) * (1 + 1e-9)))
    return _convex_as_they_are(arr[convex]) + _merge_convex(_triangles(arr[~convex]))


def trace_grid(occ: np.ndarray, origin: np.ndarray, resolution: float) -> TracedWalls:
    """Walls of the non-free cells ``occ`` (ny, nx) bool [iy, ix] (row 0 at the bottom) of
    a grid with lower-left corner ``origin`` (2,) [m] and cell size ``resolution`` [m]."""
    import shapely

    occ = np.asarray(occ, dtype=bool)
    origin = np.asarray(origin, dtype=float)
    res = float(resolution)
    polys = shapely.simplify(_contour_polygons(occ, origin, res), SIMPLIFY_CELLS * res,
                             preserve_topology=True)
    polys = polys[~shapely.is_empty(polys) & (shapely.area(polys) > 0.0)]
    rings, owner = _rings(polys)
    return TracedWalls(tuple(rings), owner, tuple(_convex_pieces(polys)),
                       TOLERANCE_CELLS * res)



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
