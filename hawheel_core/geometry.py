"""Vectorised polygon and segment utilities (numpy only).

A polygon is an (n, 2) array of vertices [m], an open ring (an explicitly closed ring
is accepted, its duplicate dropped), either orientation (``polygon_area`` is signed,
positive counter-clockwise). Shoelace area; even-odd point in polygon with the boundary
(within ``tol``) inside; segment intersection by orientation tests (touching counts);
point-segment distance by clipped projection. Rasterisation marks a cell when its
centre is inside the polygon or an edge passes through the cell's open interior
(Liang-Barsky), so walls thinner than a cell are never lost and a grid-aligned square
marks exactly its cells.

Details: ``docs/internals.md`` (Geometry).
"""

from __future__ import annotations

import numpy as np

#: Default tolerance [m] for "on the boundary" and collinearity decisions.
TOL = 1e-9


def _as_poly(poly: np.ndarray) -> np.ndarray:
    """Float (n, 2) copy with an explicit closing duplicate vertex removed."""
    p = np.asarray(poly, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"polygon must have shape (n, 2), got {p.shape}")
    if len(p) > 1 and np.array_equal(p[0], p[-1]):
        p = p[:-1]
    return p


def _as_points(points: np.ndarray) -> np.ndarray:
    q = np.asarray(points, dtype=float)
    if q.shape[-1] != 2:
        raise ValueError(f"points must have a last axis of size 2, got {q.shape}")
    return q


def polygon_edges(poly: np.ndarray) -> np.ndarray:
    """Edges (n, 2, 2) [m] of a polygon: edge i goes from vertex i to vertex i+1 (mod n)."""
    p = _as_poly(poly)
    return np.stack([p, np.roll(p, -1, axis=0)], axis=1)


def polygon_area(poly: np.ndarray) -> float:
    """Signed area [m^2] (shoelace): positive for counter-clockwise vertex order."""
    p = _as_poly(poly)
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_is_ccw(poly: np.ndarray) -> bool:
    """True when the vertices run counter-clockwise (positive signed area)."""
    return polygon_area(poly) > 0.0


def _cross(ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray) -> np.ndarray:
    return ax * by - ay * bx


def closest_point_segment(points: np.ndarray, a: np.ndarray,
                          b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (..., 2) [m] on segments [a, b] and their distances (...,) [m].

    ``points``, ``a`` and ``b`` broadcast against each other (last axis 2);
    a zero-length segment is its end point.
    """
    p = _as_points(points)
    a = _as_points(a)
    b = _as_points(b)
    d = b - a
    dd = np.sum(d * d, axis=-1)
    num = np.sum((p - a) * d, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dd > 0.0, num / np.where(dd > 0.0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    c = a + t[..., None] * d
    return c, np.linalg.norm(p - c, axis=-1)


def distance_point_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance (...,) [m] from points to segments [a, b] (broadcasting)."""
    return closest_point_segment(points, a, b)[1]


def closest_point_polygon(points: np.ndarray,
                          poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest boundary points (m, 2) [m] of a polygon to points (m, 2), and distances (m,)."""
    q = _as_points(points).reshape(-1, 2)
    e = polygon_edges(poly)
    c, dist = closest_point_segment(q[:, None, :], e[None, :, 0], e[None, :, 1])  # (m, n)
    k = np.argmin(dist, axis=1)
    idx = np.arange(len(q))
    return c[idx, k], dist[idx, k]


def distance_point_polygon(points: np.ndarray, poly: np.ndarray,
                           signed: bool = False) -> np.ndarray:
    """Distance (m,) [m] from points (m, 2) to the polygon boundary.

    With ``signed=True`` points inside the polygon get a negative distance.
    """
    q = _as_points(points).reshape(-1, 2)
    d = closest_point_polygon(q, poly)[1]
    if signed:
        d = np.where(point_in_polygon(q, poly), -d, d)
    return d


def point_in_polygon(points: np.ndarray, poly: np.ndarray, tol: float = TOL) -> np.ndarray:
    """Inside test (m,) bool of points (m, 2): even-odd rule, boundary (within tol) inside."""
    q = _as_points(points).reshape(-1, 2)
    p = _as_poly(poly)
    out = np.zeros(len(q), dtype=bool)
    if len(q) == 0 or len(p) == 0:
        return out
    # only points in the polygon's bounding box (grown by tol) can be inside
    cand = np.nonzero(np.all((q >= p.min(axis=0) - tol) & (q <= p.max(axis=0) + tol), axis=1))[0]
    if len(cand) == 0:
        return out
    qc = q[cand]
    x0, y0 = p[:, 0][None, :], p[:, 1][None, :]
    x1, y1 = np.roll(p[:, 0], -1)[None, :], np.roll(p[:, 1], -1)[None, :]
    px, py = qc[:, 0][:, None], qc[:, 1][:, None]
    straddle = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / np.where(straddle, y1 - y0, 1.0)
    inside = (np.sum(straddle & (px < x_cross), axis=1) % 2) == 1
    rest = ~inside
    if np.any(rest):
        # boundary points: within tol of an edge (squared distances, no sqrt)
        r = qc[rest][:, None, :]
        a = p[None, :, :]
        d = np.roll(p, -1, axis=0)[None, :, :] - a
        dd = np.sum(d * d, axis=-1)
        t = np.clip(np.sum((r - a) * d, axis=-1) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
        diff = r - (a + t[..., None] * d)
        inside[rest] = np.any(np.sum(diff * diff, axis=-1) <= tol * tol, axis=1)
    out[cand] = inside
    return out


def segments_intersect(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray,
                       tol: float = TOL) -> np.ndarray:
    """Whether closed segments [a0, a1] and [b0, b1] meet (touching counts).

    All four arguments broadcast against each other (last axis 2); the result has
    the broadcast shape without the last axis. Collinear overlapping segments
    intersect; zero-length segments behave as points.
    """
    a0, a1, b0, b1 = (_as_points(v) for v in (a0, a1, b0, b1))
    da = a1 - a0
    db = b1 - b0

    def orient(p: np.ndarray, d: np.ndarray, r: np.ndarray) -> np.ndarray:
        o = _cross(d[..., 0], d[..., 1], r[..., 0] - p[..., 0], r[..., 1] - p[..., 1])
        scale = np.maximum(np.linalg.norm(d, axis=-1), 1.0)
        return np.where(np.abs(o) <= tol * scale, 0.0, np.sign(o))

    o1 = orient(a0, da, b0)
    o2 = orient(a0, da, b1)
    o3 = orient(b0, db, a0)
    o4 = orient(b0, db, a1)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)

    def on_seg(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        # r within the bounding box of [p, q] (collinearity checked by the caller)
        lo = np.minimum(p, q) - tol
        hi = np.maximum(p, q) + tol
        return np.all((r >= lo) & (r <= hi), axis=-1)

    touch = ((o1 == 0) & on_seg(a0, a1, b0)) | ((o2 == 0) & on_seg(a0, a1, b1)) \
        | ((o3 == 0) & on_seg(b0, b1, a0)) | ((o4 == 0) & on_seg(b0, b1, a1))
    # A zero-length segment has orientation 0 with everything: require real proximity.
    pa = np.linalg.norm(da, axis=-1) <= tol
    pb = np.linalg.norm(db, axis=-1) <= tol
    d_pa = distance_point_segment(a0, b0, b1)
    d_pb = distance_point_segment(b0, a0, a1)
    degenerate = pa | pb
    near = np.where(pa, d_pa <= tol, d_pb <= tol)
    return np.where(degenerate, near, proper | touch)


def polygon_self_intersects(poly: np.ndarray, tol: float = TOL) -> bool:
    """True when non-adjacent edges cross or touch, or the ring is degenerate.

    Degenerate: fewer than 3 vertices, a zero-length edge (repeated vertex), or
    two adjacent edges folding back onto each other (a collinear spike).
    """
    p = _as_poly(poly)
    n = len(p)
    if n < 3:
        return True
    e = polygon_edges(p)
    d = e[:, 1] - e[:, 0]
    lengths = np.linalg.norm(d, axis=1)
    if np.any(lengths <= tol):
        return True
    dn = np.roll(d, -1, axis=0)
    cr = _cross(d[:, 0], d[:, 1], dn[:, 0], dn[:, 1])
    dot = np.sum(d * dn, axis=1)
    if np.any((np.abs(cr) <= tol * lengths * np.roll(lengths, -1)) & (dot < 0)):
        return True
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))  # first and last edges are adjacent
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return False
    hit = segments_intersect(e[i, 0], e[i, 1], e[j, 0], e[j, 1], tol)
    return bool(np.any(hit))


def _snap(u: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Snap grid coordinates within tol of an integer onto it (0.3 / 0.1 -> 3, not 2.999...)."""
    r = np.round(u)
    return np.where(np.abs(u - r) <= tol, r, u)


def _segment_cells(g0: np.ndarray, g1: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Cells (k, 2) (ix, iy) whose open interior meets the segment g0-g1 in grid units."""
    ny, nx = shape
    lo = np.floor(np.minimum(g0, g1)).astype(int) - 1
    hi = np.floor(np.maximum(g0, g1)).astype(int) + 1
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [nx - 1, ny - 1])
    if np.any(hi < lo):
        return np.zeros((0, 2), dtype=int)
    ix, iy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    ix, iy = ix.ravel(), iy.ravel()
    d = g1 - g0
    t_lo = np.zeros(len(ix))
    t_hi = np.ones(len(ix))
    ok = np.ones(len(ix), dtype=bool)
    for axis, cell in ((0, ix), (1, iy)):
        if d[axis] == 0.0:
            ok &= (g0[axis] > cell) & (g0[axis] < cell + 1)
        else:
            ta = (cell - g0[axis]) / d[axis]
            tb = (cell + 1 - g0[axis]) / d[axis]
            t_lo = np.maximum(t_lo, np.minimum(ta, tb))
            t_hi = np.minimum(t_hi, np.maximum(ta, tb))
    # open interior: the parameter interval must have positive length, or the
    # segment is a point strictly inside (t_lo == t_hi only for zero-length hits).
    ok &= t_lo < t_hi
    return np.stack([ix[ok], iy[ok]], axis=1)


def rasterise_polygon(poly: np.ndarray, origin: np.ndarray, resolution: float,
                      shape: tuple[int, int]) -> np.ndarray:
    """Cells (ny, nx) bool covered by a polygon, indexed [iy, ix].

    Cell (ix, iy) spans ``origin + resolution * [ix, ix + 1] x [iy, iy + 1]``. It is
    marked when its centre is inside the polygon (boundary inclusive) or when a
    polygon edge passes through its open interior, so thin walls are never lost.
    Parts of the polygon outside the grid are ignored.
    """
    if resolution <= 0.0:
        raise ValueError(f"resolution must be positive, got {resolution}")
    ny, nx = int(shape[0]), int(shape[1])
    out = np.zeros((ny, nx), dtype=bool)
    p = _as_poly(poly)
    if len(p) == 0 or nx == 0 or ny == 0:
        return out
    g = _snap((p - np.asarray(origin, dtype=float)) / resolution)
    lo = np.maximum(np.floor(g.min(axis=0)).astype(int) - 1, 0)
    hi = np.minimum(np.floor(g.max(axis=0)).astype(int) + 1, [nx - 1, ny - 1])
    if np.any(hi < lo):
        return out
    ix, iy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    centres = np.stack([ix.ravel() + 0.5, iy.ravel() + 0.5], axis=1)
    if len(p) >= 3:
        inside = point_in_polygon(centres, g, tol=1e-9)
        out[iy.ravel()[inside], ix.ravel()[inside]] = True
    edges = polygon_edges(g) if len(p) >= 2 else np.stack([g, g], axis=1)
    for e0, e1 in edges:
        cells = _segment_cells(e0, e1, (ny, nx))
        out[cells[:, 1], cells[:, 0]] = True
    return out
