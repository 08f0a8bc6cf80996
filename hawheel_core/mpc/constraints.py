"""Half-plane position constraints and speed rows of the MPC (thesis 4.4, SPEC 3).

Obstacles (pedestrians, fixed obstacles, walls; non-convex walls split into
triangles) are convex polygons in S slots, vectorised over (slot, step, vertex).
Edge choice (4.4.1, maximum constraint violation with the disambiguation of fig. 4.6):
for P's position ``r(i)`` predicted from the shifted previous solution, the farthest
separating edge, or the nearest face (``inside``) when r is in the polygon.
Activation (eq. 4.7): the relative velocity inside the collision cone of the edge's end
points keeps the edge, else the line through the nearest end point. Footprint mode
(``mpc.footprint: rectangle``) inflates the cone, biases ties to the right-hand face
and gives walls the line through their point nearest to r; rows then move in by the
footprint support (``mpc.footprint``). Rows ``h' x <= l`` are unit-normalised and hold
r. Speed rows (4.4.2): the inscribed regular polygon of ``|u| <= v_max`` or the thesis's
linearised / per-axis bounds. Details: ``docs/internals.md`` (Position and speed rows).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from hawheel_core.params import MpcParams

INF = np.inf
_SINGULAR = 1e-9


@dataclass(frozen=True)
class SlotGeometry:
    """Obstacle slots of one step."""

    centre: np.ndarray
    """Centres (S, N+1, 2) [m] at steps 0..N."""
    offsets: np.ndarray
    """Vertex offsets (S, V, 2) [m] from the centre, counter-clockwise, padded."""
    velocity: np.ndarray
    """Obstacle velocities (S, 2) [m/s] (zero for fixed obstacles and walls)."""
    activation: np.ndarray
    """(S,) bool: apply the collision-cone test (False: always keep the edge)."""
    active: np.ndarray
    """(S,) bool: slot in use (the rows of unused slots are left unspecified: the QP
    zeroes them)."""


@dataclass(frozen=True)
class HalfPlanes:
    """One half-plane ``h' xi(i) <= l`` per slot and step i = 0..N."""

    h: np.ndarray
    """Unit normals (S, N+1, 2)."""
    l: np.ndarray
    """Limits (S, N+1) [m]."""
    edge: np.ndarray
    """(S, N+1) int: chosen edge of the polygon."""
    dangerous: np.ndarray
    """(S, N+1) bool: edge kept (dangerous approach, singular cone, or no activation)."""
    inside: np.ndarray
    """(S, N+1) bool: robot inside the polygon (no separating edge)."""


def point_offsets(radius: np.ndarray, sides: np.ndarray, phi0: np.ndarray,
                  n_vert: int) -> np.ndarray:
    """Regular-polygon vertex offsets (p, n_vert, 2) [m], padded by repeating the last."""
    ang = _polygon_angles(tuple(np.asarray(sides).tolist()), n_vert) + phi0[:, None]
    out = np.empty((len(ang), n_vert, 2))
    r = np.asarray(radius)[:, None]
    np.multiply(r, np.cos(ang), out=out[..., 0])
    np.multiply(r, np.sin(ang), out=out[..., 1])
    return out


@functools.lru_cache(maxsize=64)
def _polygon_angles(sides: tuple[int, ...], n_vert: int) -> np.ndarray:
    """Vertex angles (p, n_vert) [rad] of regular polygons before the rotation phi0
    (read-only, cached: the same slots come back every step)."""
    s = np.array(sides)
    k = np.minimum(np.arange(n_vert)[None, :], s[:, None] - 1)
    ang = 2.0 * np.pi * k / s[:, None]
    ang.setflags(write=False)
    return ang


def phi0_rule(pos: np.ndarray, vel: np.ndarray, robot: np.ndarray, v_still: float) -> np.ndarray:
    """Vectorised ``pedestrian.box_phi0``: (p,) orientations [rad]."""
    fast = np.hypot(vel[:, 0], vel[:, 1]) >= v_still
    d = pos - robot[None, :]
    return np.where(fast, np.arctan2(vel[:, 1], vel[:, 0]), np.arctan2(d[:, 1], d[:, 0]))


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (h, 2) of (n, 2) points (monotone chain)."""
    p = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(p) <= 2:
        return p
    pts = [tuple(x) for x in p]

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list[tuple] = []
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


@dataclass(frozen=True)
class PreparedWalls:
    """Convex wall pieces padded to a common vertex count."""

    vertices: np.ndarray
    """(W, V, 2) [m], counter-clockwise, padded by repeating the last vertex."""
    centre: np.ndarray
    """(W, 2) [m] vertex mean of each piece."""
    source: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    """(W,) index of the wall polygon each piece comes from."""


def _signed_area(p: np.ndarray) -> float:
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def ear_clip(poly: np.ndarray) -> list[np.ndarray]:
    """Triangles (each (3, 2), ccw) of a simple polygon (n, 2) by ear clipping."""
    p = np.asarray(poly, float)
    if _signed_area(p) < 0:
        p = p[::-1]
    idx = list(range(len(p)))
    tris: list[np.ndarray] = []

    def cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    guard = 0
    while len(idx) > 3 and guard < 10 * len(p) ** 2:
        guard += 1
        for j in range(len(idx)):
            i0, i1, i2 = idx[j - 1], idx[j], idx[(j + 1) % len(idx)]
            a, b, c = p[i0], p[i1], p[i2]
            if cross(a, b, c) <= 1e-12:
                continue  # reflex or degenerate corner
            if any(cross(a, b, p[k]) >= 0 and cross(b, c, p[k]) >= 0 and cross(c, a, p[k]) >= 0
                   for k in idx if k not in (i0, i1, i2)):
                continue  # another vertex inside: not an ear
            tris.append(np.array([a, b, c]))
            del idx[j]
            break
        else:
            break  # no ear (self-intersecting input): keep the rest as it is
    if len(idx) >= 3:
        tris.append(p[idx])
    return tris


def prepare_walls(walls: tuple[np.ndarray, ...]) -> PreparedWalls:
    """Convex pieces of the wall polygons (once per wall set).

    A convex polygon (or a segment) is kept as it is (as its hull, ccw); a
    non-convex one is split into triangles by ear clipping, since its hull would
    cover the free space in its concave corners.
    """
    pieces: list[np.ndarray] = []
    source: list[int] = []
    for i, w in enumerate(walls):
        p = np.asarray(w, float).reshape(-1, 2)
        if len(p) > 1 and np.array_equal(p[0], p[-1]):
            p = p[:-1]
        hull = convex_hull(p)
        if len(hull) < 2:
            continue
        convex = len(p) <= 3 or abs(_signed_area(hull)) <= abs(_signed_area(p)) * (1 + 1e-9) + 1e-12
        parts = [hull] if convex else [convex_hull(t) for t in ear_clip(p)]
        for part in parts:
            if len(part) >= 2:
                pieces.append(part)
                source.append(i)
    if not pieces:
        return PreparedWalls(np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros(0, dtype=int))
    nv = max(len(h) for h in pieces)
    verts = np.stack([np.vstack([h, np.repeat(h[-1:], nv - len(h), axis=0)]) for h in pieces])
    centre = np.stack([h.mean(axis=0) for h in pieces])
    return PreparedWalls(verts, centre, np.array(source, dtype=int))


def wall_distances(walls: PreparedWalls, point: np.ndarray) -> np.ndarray:
    """Distance (W,) [m] from ``point`` (2,) to each wall hull (0 inside)."""
    if len(walls.vertices) == 0:
        return np.zeros(0)
    a = walls.vertices
    b = np.roll(a, -1, axis=1)
    ab = b - a
    ap = point[None, None, :] - a
    den = np.maximum(np.einsum("wvk,wvk->wv", ab, ab), 1e-18)
    t = np.clip(np.einsum("wvk,wvk->wv", ap, ab) / den, 0.0, 1.0)
    diff = ap - t[..., None] * ab
    dist = np.sqrt(np.einsum("wvk,wvk->wv", diff, diff)).min(axis=1)
    # Inside a (convex, ccw) hull: on the left of every non-degenerate edge.
    crs = ab[..., 0] * ap[..., 1] - ab[..., 1] * ap[..., 0]
    inside = np.all((crs >= 0.0) | (den <= 1e-17), axis=1) & (a.shape[1] >= 3)
    return np.where(inside, 0.0, dist)


def select_walls(walls: PreparedWalls, point: np.ndarray, wall_range: float,
                 max_walls: int) -> np.ndarray:
    """Indices of at most ``max_walls`` walls within ``wall_range`` of ``point``, nearest first."""
    if len(walls.vertices) == 0:
        return np.zeros(0, dtype=np.intp)
    d = wall_distances(walls, point)
    idx = np.flatnonzero(d <= wall_range)
    idx = idx[np.argsort(d[idx], kind="stable")]
    return idx[:max_walls]


@functools.lru_cache(maxsize=32)
def _grid(S: int, n1: int, V: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat-index bases: (S, 1) rows of (S, V) arrays, (S, n1) cells of (S, n1, V) ones."""
    return V * np.arange(S)[:, None], V * (np.arange(S)[:, None] * n1 + np.arange(n1)[None, :])


def _cview(a: np.ndarray) -> np.ndarray:
    """(..., 2) float array as complex (...,) (a view when contiguous)."""
    a = np.ascontiguousarray(a, dtype=float)
    return a.view(complex)[..., 0]


def dangerous_approach(v1: np.ndarray, v2: np.ndarray, vr: np.ndarray,
                       n1: np.ndarray | None = None, n2: np.ndarray | None = None
                       ) -> np.ndarray:
    """Collision-cone test on complex plane vectors (any equal shapes) -> bool.

    ``vr = a1 v1 + a2 v2``: True where ``a1 > 0 and a2 > 0`` or the system is singular
    (``|v1 x v2| <= 1e-9 |v1| |v2|``, which includes a zero v1 or v2); ``n1, n2`` are
    ``|v1|, |v2|`` if known.
    """
    det = (v1.conj() * v2).imag
    n1 = np.abs(v1) if n1 is None else n1
    n2 = np.abs(v2) if n2 is None else n2
    singular = np.abs(det) <= _SINGULAR * n1 * n2
    a1 = (vr.conj() * v2).imag * det  # a1 det^2
    a2 = (v1.conj() * vr).imag * det  # a2 det^2
    return singular | ((a1 > 0.0) & (a2 > 0.0))


def _edge_normals(geom: SlotGeometry) -> tuple[np.ndarray, ...]:
    """Vertices o, next vertices o2 (S, V) as complex numbers, unit outward normals n
    of the ccw edges and ``k = n' o_e`` (INF for the zero-length padding edges)."""
    o = _cview(geom.offsets)  # (S, V)
    o2 = np.concatenate([o[:, 1:], o[:, :1]], axis=1)
    n = -1j * (o2 - o)  # outward normal of a ccw edge: (dy, -dx)
    nrm = np.abs(n)
    valid = nrm > 1e-12
    n = n / np.where(valid, nrm, 1.0)
    k = np.where(valid, (n * o.conj()).real, INF)  # n' o_e, (S, V)
    return o, o2, n, k


def _farthest_edge(geom: SlotGeometry, n: np.ndarray, k: np.ndarray, d: np.ndarray,
                   pass_bias: float) -> tuple[np.ndarray, ...]:
    """Maximum violated constraint (thesis 4.4.1): per slot and step the edge e whose
    line is farthest from the robot (``d = r - c``, moved by the pass bias for activated
    slots), its flat index into (S, V), ``inside`` (no edge separates), and the flat cell
    offsets of (S, N+1) into (S, N+1, V)."""
    S, V = n.shape
    if pass_bias > 0.0:
        los = -d / np.maximum(np.abs(d), 1e-12)  # line of sight robot -> centre
        dc = d + np.where(geom.activation[:, None], pass_bias * (-1j) * los, 0.0)
    else:
        dc = d
    sd = (n[:, None, :] * dc.conj()[..., None]).real - k[:, None, :]  # (S, N+1, V)
    e = np.argmax(sd, axis=2)
    row0, cell0 = _grid(S, sd.shape[1], V)
    inside = sd.reshape(-1)[cell0 + e] <= 0.0  # max_e d_e <= 0
    return e, e + row0, inside, cell0


def _nearest_wall_rows(o: np.ndarray, o2: np.ndarray, d: np.ndarray, r: np.ndarray,
                       cell0: np.ndarray, use_slot: np.ndarray, inside: np.ndarray,
                       h: np.ndarray, lim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slots without activation (walls): the line through the polygon's point nearest
    to r, normal to it (the face line when that point is inside a face; at a corner it
    turns with r, so P can slide round the corner)."""
    a = o[:, None, :] - d[..., None]  # vertices - r, (S, N+1, V)
    b = o2[:, None, :] - d[..., None]
    ab = b - a
    den = np.maximum((ab * ab.conj()).real, 1e-18)
    t = np.clip(-(a * ab.conj()).real / den, 0.0, 1.0)
    q = a + t * ab  # nearest point of each edge, relative to r
    qd = np.abs(q)
    j = np.argmin(np.where((ab * ab.conj()).real > 1e-18, qd, INF), axis=-1)
    qn = q.reshape(-1)[cell0 + j]  # q[s, i, j[s, i]]
    qa = np.abs(qn)
    use = use_slot[:, None] & ~inside & (qa > 1e-9)
    hq = qn / np.where(use, qa, 1.0)
    return np.where(use, hq, h), np.where(use, (hq * (qn + r[None, :]).conj()).real, lim)


def halfplanes(geom: SlotGeometry, robot: np.ndarray, robot_vel: np.ndarray,
               cone_inflation: float = 0.0, pass_bias: float = 0.0,
               nearest_walls: bool = False) -> HalfPlanes:
    """Edge choice, activation and orientation for all slots and steps 0..N.

    ``robot`` (N+1, 2) [m]: P at each step; ``robot_vel`` (N+1, 2) [m/s].
    ``cone_inflation`` [m]: the collision-cone test uses the edge's end points moved
    this far out from the polygon's centre, radially (the cone of the polygon grown at
    its vertices by the robot's extent; 0: the thesis's cone of P). ``pass_bias`` [m]:
    the edge choice of activated slots sees P moved this far to the right of its line
    of sight to the obstacle (0: the thesis). ``nearest_walls``: slots without
    activation (walls) get the line through their point nearest to P.
    Plane vectors are complex numbers here (``a.b = Re(a conj b)``,
    ``a x b = Im(conj(a) b)``), which halves the number of numpy calls.
    """
    o, o2, n, k = _edge_normals(geom)
    c = _cview(geom.centre)  # (S, N+1)
    r = _cview(robot)  # (N+1,)
    d = r[None, :] - c  # r - c
    e, flat, inside, cell0 = _farthest_edge(geom, n, k, d, pass_bias)
    ne = n.ravel()[flat]
    # Edge half-plane on the robot's side: -n' x <= -n' (c + o_e).
    h = -ne
    lim = -((ne * c.conj()).real + k.ravel()[flat])
    # Collision-cone activation (thesis eq. 4.7): vR = a1 v1 + a2 v2 (Cramer).
    v1 = o.ravel()[flat] - d
    v2 = o2.ravel()[flat] - d
    vr = _cview(robot_vel)[None, :] - _cview(geom.velocity)[:, None]
    n1, n2 = np.abs(v1), np.abs(v2)
    if cone_inflation > 0.0:
        e1, e2 = o.ravel()[flat], o2.ravel()[flat]
        w1 = v1 + cone_inflation * e1 / np.maximum(np.abs(e1), 1e-12)
        w2 = v2 + cone_inflation * e2 / np.maximum(np.abs(e2), 1e-12)
        danger = dangerous_approach(w1, w2, vr)
    else:
        danger = dangerous_approach(v1, v2, vr, n1, n2)
    keep = danger | ~geom.activation[:, None] | inside
    # Safe approach: line through the nearest end point Pm, normal to Pm - r.
    near1 = n1 <= n2
    pm = np.where(near1, v1, v2)
    pn = np.where(near1, n1, n2)
    alt = ~keep & (pn > 1e-12)
    hu = pm / np.where(alt, pn, 1.0)
    h = np.where(alt, hu, h)
    if cone_inflation > 0.0 and alt.any():
        # Footprint mode: the line moved to the polygon's nearest point along hu (it
        # touches the polygon, so the half-plane holds all of it, not only Pm).
        sup = (hu[..., None] * o.conj()[:, None, :]).real.min(axis=-1)
        lim = np.where(alt, (hu * c.conj()).real + sup, lim)
    else:
        lim = np.where(alt, (hu * (pm + r[None, :]).conj()).real, lim)
    walls = geom.active & ~geom.activation
    if nearest_walls and walls.any():
        h, lim = _nearest_wall_rows(o, o2, d, r, cell0, walls, inside, h, lim)
    # Orientation: the robot position of that step satisfies the row.
    sgn = np.where(((h * r[None, :].conj()).real > lim) & ~inside, -1.0, 1.0)
    h = sgn * h
    h = np.ascontiguousarray(h)  # (S, N+1) complex viewed as (S, N+1, 2) floats
    return HalfPlanes(h.view(float).reshape(*h.shape, 2), sgn * lim, e, ~alt, inside)


def tighten(hp: HalfPlanes, slots: np.ndarray, margin: float | np.ndarray,
            xi0: np.ndarray) -> HalfPlanes:
    """Half-planes of the ``slots`` (S,) bool moved in by ``margin`` [m] (``l - margin |h|``,
    rows unit-normalised): P keeps ``margin`` from those obstacles. ``margin`` is one
    value or one per row (S, N+1) (the footprint's support, ``mpc.footprint``). The
    margin of a slot is capped at P's current clearance to its step-0 line
    (``l0 - h0' xi0``, at least 0), so a P already closer than ``margin`` is asked not to
    come closer, not to jump out (which the acceleration limits may not allow)."""
    if not np.asarray(slots).any():
        return hp
    clear0 = hp.l[:, 0] - hp.h[:, 0] @ np.asarray(xi0, float)
    cap = np.maximum(clear0, 0.0)[:, None]
    m = np.where(slots[:, None], np.minimum(np.maximum(margin, 0.0), cap), 0.0)
    return HalfPlanes(hp.h, hp.l - m, hp.edge, hp.dangerous, hp.inside)


def speed_rows(params: MpcParams, u_prev: np.ndarray, terminal: bool,
               heading: float = 0.0, u_last: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed rows ``lo <= coef' u(i) <= hi``: coef (N, K, 2), lo, hi (N, K).

    ``u_prev`` (N, 2) [m/s]: the previous solution shifted (used in ``thesis`` mode).
    With a finite ``params.reverse_speed`` one more row per step bounds P's velocity
    along the current ``heading`` [rad]: ``e' u(i) >= -reverse_speed`` (P driven
    backwards with a sideways part makes the chair spin round, the unstable zero
    dynamics of the offset point in reverse). The bound is relaxed to what braking
    from ``u_last`` (2,) [m/s] reaches, ``e' u_last + (i+1) dv_max``, so it is never
    infeasible against the acceleration rows.
    """
    if params.turn_row:
        coef, lo, hi = _speed_rows_reverse(params, u_prev, terminal, heading, u_last)
        k = turn_column(params)  # a free row before the reverse one; set per step
        return (np.insert(coef, k, 0.0, axis=1), np.insert(lo, k, -INF, axis=1),
                np.insert(hi, k, INF, axis=1))
    return _speed_rows_reverse(params, u_prev, terminal, heading, u_last)


def _speed_rows_reverse(params: MpcParams, u_prev: np.ndarray, terminal: bool,
                        heading: float, u_last: np.ndarray | None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`speed_rows` without the turn row."""
    if not np.isfinite(params.reverse_speed):
        return _speed_rows(params, u_prev, terminal)
    N = params.horizon
    e, low = reverse_row(params, heading, u_last)
    if params.speed_mode == "polygon":  # only the reverse column changes from step to step
        base = _polygon_rows(N, float(params.v_max), float(params.dv_max),
                             int(params.speed_polygon_sides), bool(terminal), True,
                             bool(params.forward_row))
        coef, lo, hi = base[0].copy(), base[1].copy(), base[2]
        coef[:, -1] = e
        lo[:, -1] = low
        return coef, lo, hi
    coef, lo, hi = _speed_rows(params, u_prev, terminal)
    coef = np.concatenate([coef, np.broadcast_to(e, (N, 1, 2))], axis=1)
    lo = np.concatenate([lo, np.broadcast_to(low, (N,))[:, None]], axis=1)
    hi = np.concatenate([hi, np.full((N, 1), INF)], axis=1)
    return coef, lo, hi


def reverse_row(params: MpcParams, heading: float, u_last: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray]:
    """The reverse-speed row of :func:`speed_rows`: coefficients ``e`` (2,) (the heading's
    unit vector) and lower bounds (N,) [m/s] ``min(-reverse_speed, e' u_last + (i+1)
    dv_max)``."""
    e = np.array([np.cos(heading), np.sin(heading)])
    if u_last is None:
        return e, np.minimum(-params.reverse_speed, np.full(params.horizon, -INF))
    return e, np.minimum(-params.reverse_speed,
                         float(e @ u_last) + _ramp(params.horizon, float(params.dv_max)))


@functools.lru_cache(maxsize=16)
def _ramp(N: int, dv: float) -> np.ndarray:
    """``dv (1, 2, ..., N)`` (N,) [m/s] (read-only, cached)."""
    r = dv * np.arange(1, N + 1)
    r.setflags(write=False)
    return r


@functools.lru_cache(maxsize=16)
def _polygon_rows(N: int, v: float, dv: float, n: int, terminal: bool, reverse: bool,
                  forward: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``polygon`` mode rows (read-only, cached): coef (N, K, 2), lo, hi (N, K); with
    ``reverse`` one more column (coefficients 0, bounds -inf..v, v with ``forward``, else
    inf) for the reverse row; ``forward`` (``mpc.forward_row``): the faces at ``v``, not
    at the inscribed apothem ``v cos(pi/n)``."""
    kk = n // 2 if n % 2 == 0 else n
    ang = 2.0 * np.pi * np.arange(kk) / n
    coef = np.array(np.broadcast_to(np.stack([np.cos(ang), np.sin(ang)], axis=-1), (N, kk, 2)))
    bound = np.full((N, kk), v * (1.0 if forward else np.cos(np.pi / n)))
    if terminal:
        bound[-1] = dv * np.cos(np.pi / n)
    lo = -bound if n % 2 == 0 else np.full((N, kk), -INF)
    if reverse:
        coef = np.concatenate([coef, np.zeros((N, 1, 2))], axis=1)
        lo = np.concatenate([lo, np.full((N, 1), -INF)], axis=1)
        bound = np.concatenate([bound, np.full((N, 1), v if forward else INF)], axis=1)
    for a in (coef, lo, bound):
        a.setflags(write=False)
    return coef, lo, bound


def _speed_rows(params: MpcParams, u_prev: np.ndarray, terminal: bool
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    N = params.horizon
    v, dv = params.v_max, params.dv_max
    if params.speed_mode == "polygon":
        return _polygon_rows(N, float(v), float(dv), int(params.speed_polygon_sides),
                             bool(terminal), False)
    if params.speed_mode != "thesis":
        raise ValueError(f"unknown speed_mode {params.speed_mode!r}")
    vb = np.hypot(u_prev[:, 0], u_prev[:, 1])
    fast = vb > dv
    vmax = np.full(N, v)
    if terminal:
        vmax[-1] = dv
    coef = np.zeros((N, 2, 2))
    lo = np.zeros((N, 2))
    hi = np.zeros((N, 2))
    safe = np.where(fast, vb, 1.0)
    coef[:, 0, 0] = np.where(fast, u_prev[:, 0] / safe, 1.0)
    coef[:, 0, 1] = np.where(fast, u_prev[:, 1] / safe, 0.0)
    coef[:, 1, 1] = np.where(fast, 0.0, 1.0)
    lo[:, 0] = np.where(fast, 0.0, -vmax)
    hi[:, 0] = vmax
    lo[:, 1] = np.where(fast, -INF, -vmax)
    hi[:, 1] = np.where(fast, INF, vmax)
    return coef, lo, hi


def turn_column(params: MpcParams) -> int:
    """Index of the turn row among a step's speed rows (``mpc.turn_row``): the last but
    the reverse row."""
    return n_speed_rows(params) - 1 - (1 if np.isfinite(params.reverse_speed) else 0)


def turn_row(params: MpcParams, heading: float, u_last: np.ndarray, w_max: float
             ) -> tuple[np.ndarray, float, float]:
    """The executed step's turn row (``mpc.turn_row``): coefficients ``n`` (2,) (the
    heading's normal, signed by eps) and bounds [m/s] of ``n' u(0) = |eps| w``:
    ``|eps| w_max``, relaxed to what u(0) reaches from ``u_last`` (2,) [m/s] within
    ``dv_max`` (never infeasible against the acceleration rows)."""
    sgn = 1.0 if params.eps >= 0 else -1.0
    n = sgn * np.array([-np.sin(heading), np.cos(heading)])
    c, b, dv = float(n @ u_last), abs(params.eps) * w_max, float(params.dv_max)
    return n, min(-b, c + dv), max(b, c - dv)


def n_speed_rows(params: MpcParams) -> int:
    """Speed rows per horizon step of the configured mode (+1 for the reverse bound,
    +1 for the turn row)."""
    extra = (1 if np.isfinite(params.reverse_speed) else 0) + (1 if params.turn_row else 0)
    if params.speed_mode == "thesis":
        return 2 + extra
    n = params.speed_polygon_sides
    return (n // 2 if n % 2 == 0 else n) + extra
