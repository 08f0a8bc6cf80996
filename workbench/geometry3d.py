"""Scene geometry for the workbench: pure numpy helpers that turn core values into
vertex/face/segment arrays (no viser here, so they are unit-testable).

Walls are prisms: the polygon's floor and top caps are ear-clipped triangulations,
the sides one quad (two triangles) per edge. Quaternions are (w, x, y, z); a yaw
``psi`` about z is ``(cos(psi/2), 0, 0, sin(psi/2))``.
"""

from __future__ import annotations

import numpy as np

from hawheel_core import lidar

#: Where a node's unused points go (far below the floor).
HIDDEN = np.array([0.0, 0.0, -1000.0], np.float32)


def yaw_wxyz(psi: np.ndarray | float) -> np.ndarray:
    """Quaternions (..., 4) of rotations by ``psi`` [rad] about z."""
    psi = np.asarray(psi, dtype=float)
    out = np.zeros((*psi.shape, 4))
    out[..., 0] = np.cos(psi / 2)
    out[..., 3] = np.sin(psi / 2)
    return out


def signed_area(poly: np.ndarray) -> float:
    """Shoelace area [m^2]; positive when counter-clockwise."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _inside_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    def cross(o: np.ndarray, u: np.ndarray, v: np.ndarray) -> float:
        return float((u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0]))

    d1, d2, d3 = cross(a, b, p), cross(b, c, p), cross(c, a, p)
    return d1 >= 0 and d2 >= 0 and d3 >= 0


def triangulate(poly: np.ndarray) -> np.ndarray:
    """Ear-clipping triangulation of a simple polygon (n, 2) -> (n-2, 3) indices (CCW)."""
    poly = np.asarray(poly, dtype=float)
    n = len(poly)
    if n < 3:
        return np.zeros((0, 3), dtype=np.int64)
    idx = list(range(n)) if signed_area(poly) >= 0 else list(range(n - 1, -1, -1))
    tris: list[tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * n * n:
        guard += 1
        m = len(idx)
        for i in range(m):
            ia, ib, ic = idx[i - 1], idx[i], idx[(i + 1) % m]
            a, b, c = poly[ia], poly[ib], poly[ic]
            if (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) <= 1e-12:
                continue  # reflex or degenerate corner
            if any(_inside_triangle(poly[j], a, b, c) for j in idx if j not in (ia, ib, ic)):
                continue
            tris.append((ia, ib, ic))
            idx.pop(i)
            break
        else:  # no ear found (self-intersecting input): fan the rest
            tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
            idx = idx[:3]
            break
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def extrude_polygons(polys: list[np.ndarray] | tuple[np.ndarray, ...],
                     height: float) -> tuple[np.ndarray, np.ndarray]:
    """One prism mesh for all polygons: vertices (V, 3) float32, faces (F, 3) uint32."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    base = 0
    for poly in polys:
        p = np.asarray(poly, dtype=float)
        if len(p) >= 2 and np.allclose(p[0], p[-1]):
            p = p[:-1]
        n = len(p)
        if n < 3:
            continue
        if signed_area(p) < 0:
            p = p[::-1]
        bottom = np.column_stack([p, np.zeros(n)])
        top = np.column_stack([p, np.full(n, height)])
        verts += [bottom, top]
        t = triangulate(p)
        faces.append(t[:, ::-1] + base)  # floor cap faces down
        faces.append(t + base + n)  # top cap faces up
        i = np.arange(n)
        j = (i + 1) % n
        faces.append(np.column_stack([base + i, base + j, base + n + j]))
        faces.append(np.column_stack([base + i, base + n + j, base + n + i]))
        base += 2 * n
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return (np.concatenate(verts).astype(np.float32),
            np.concatenate(faces).astype(np.uint32))


def polygon_outline_segments(polys: list[np.ndarray] | tuple[np.ndarray, ...],
                             z: float, closed: bool = True) -> np.ndarray:
    """Edges of polygons as segments (S, 2, 3) float32 at height ``z``."""
    segs: list[np.ndarray] = []
    for poly in polys:
        p = np.asarray(poly, dtype=float).reshape(-1, 2)
        if len(p) < 2:
            continue
        q = np.roll(p, -1, axis=0) if closed else p[1:]
        a = p if closed else p[:-1]
        s = np.zeros((len(a), 2, 3))
        s[:, 0, :2], s[:, 1, :2], s[:, :, 2] = a, q, z
        segs.append(s)
    if not segs:
        return np.zeros((0, 2, 3), np.float32)
    return np.concatenate(segs).astype(np.float32)


def polyline_segments(xy: np.ndarray, z: float) -> np.ndarray:
    """Consecutive points (m, 2) as segments (m-1, 2, 3) float32 at height ``z``."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return np.zeros((0, 2, 3), np.float32)
    s = np.empty((len(xy) - 1, 2, 3), np.float32)
    s[:, 0, :2], s[:, 1, :2], s[:, :, 2] = xy[:-1], xy[1:], z
    return s


def segments_2d_to_3d(seg: np.ndarray, z: float) -> np.ndarray:
    """Segments (e, 2, 2) -> (e, 2, 3) float32 at height ``z``."""
    seg = np.asarray(seg, dtype=float).reshape(-1, 2, 2)
    out = np.empty((len(seg), 2, 3), np.float32)
    out[..., :2], out[..., 2] = seg, z
    return out


def pedestrian_figure(height: float = 1.7, radius: float = 0.22) -> tuple[np.ndarray, np.ndarray]:
    """A simple standing figure (body prism + head + nose wedge pointing along +x),
    vertices (V, 3) float32, faces (F, 3) uint32; origin on the floor."""
    k = 12
    ang = 2 * np.pi * np.arange(k) / k
    body = np.column_stack([radius * np.cos(ang), 0.75 * radius * np.sin(ang)])
    v_body, f_body = extrude_polygons([body], height * 0.78)
    head_r = 0.11
    hv, hf = extrude_polygons([np.column_stack([head_r * np.cos(ang), head_r * np.sin(ang)])],
                              2 * head_r)
    hv = hv.copy()
    hv[:, 2] += height * 0.8
    nose = np.array([[radius, -0.06], [radius + 0.12, 0.0], [radius, 0.06]])
    nv, nf = extrude_polygons([nose], 0.08)
    nv = nv.copy()
    nv[:, 2] += height * 0.6
    verts = np.concatenate([v_body, hv, nv])
    faces = np.concatenate([f_body, hf + len(v_body), nf + len(v_body) + len(hv)])
    return verts.astype(np.float32), faces.astype(np.uint32)


def probability_image(probability: np.ndarray, occupancy: np.ndarray | None = None) -> np.ndarray:
    """Grey levels (ny, nx, 3) uint8 of a probability layer indexed [iy, ix]: p = 0 light,
    p = 1 dark, occupied cells darker still. viser's scene image shows row 0 at the
    smallest y (checked in the browser), so the layer is not flipped."""
    p = np.clip(np.nan_to_num(np.asarray(probability, dtype=float)), 0.0, 1.0)
    g = (235.0 - 175.0 * p).astype(np.uint8)
    if occupancy is not None and occupancy.shape == p.shape:
        g = np.where(occupancy, np.uint8(70), g)
    img = np.repeat(g[:, :, None], 3, axis=2)
    return np.ascontiguousarray(img)


def grid_segments(bounds: np.ndarray, step: float) -> np.ndarray:
    """Grid lines (N, 2, 3) every ``step`` metres over ``bounds``, on whole multiples."""
    b = np.asarray(bounds, float)
    xs = np.arange(np.ceil(b[0, 0] / step), np.floor(b[1, 0] / step) + 1) * step
    ys = np.arange(np.ceil(b[0, 1] / step), np.floor(b[1, 1] / step) + 1) * step
    z = 0.004
    vert = [[[x, b[0, 1], z], [x, b[1, 1], z]] for x in xs]
    horiz = [[[b[0, 0], y, z], [b[1, 0], y, z]] for y in ys]
    return np.asarray(vert + horiz, np.float32).reshape(-1, 2, 3)


def scale_bar_length(width_m: float) -> float:
    """A round length (1, 2 or 5 x 10^k m) near a fifth of ``width_m``."""
    target = max(width_m / 5.0, 1e-3)
    k = 10.0 ** np.floor(np.log10(target))
    return float(max(m * k for m in (1.0, 2.0, 5.0) if m * k <= target * 1.0001))


def velocity_arrows(xy: np.ndarray, vel: np.ndarray, ok: np.ndarray,
                    horizon_s: float = 1.0) -> np.ndarray:
    """Arrows (J*3, 2, 3): a shaft from each pedestrian to where it is ``horizon_s``
    later at its velocity, and a two-stroke head; hidden for absent or standing ones."""
    v = np.nan_to_num(np.asarray(vel, float).reshape(-1, 2))
    J = len(v)
    out = np.tile(HIDDEN, (J, 3, 2, 1)).astype(np.float32)
    speed = np.hypot(v[:, 0], v[:, 1])
    show = np.asarray(ok, bool) & (speed > 0.05)
    if not show.any():
        return out.reshape(-1, 2, 3)
    p = np.asarray(xy, float)[show]
    tip = p + horizon_s * v[show]
    d = v[show] / speed[show, None]
    head = min(0.25, 0.4 * float(horizon_s * speed[show].min()))
    out[show, :, :, 2] = 0.1
    out[show, 0, 0, :2], out[show, 0, 1, :2] = p, tip
    for i, a in enumerate((2.6, -2.6), start=1):  # +-150 degrees from the direction
        c, s_ = np.cos(a), np.sin(a)
        back = np.column_stack([c * d[:, 0] - s_ * d[:, 1], s_ * d[:, 0] + c * d[:, 1]])
        out[show, i, 0, :2], out[show, i, 1, :2] = tip, tip + head * back
    return out.reshape(-1, 2, 3)


def traced_wall_mesh(pieces: tuple[np.ndarray, ...] | list[np.ndarray],
                     height: float) -> tuple[np.ndarray, np.ndarray]:
    """Extruded walls traced from a ROS map (convex pieces, ``wall_trace``): each piece's
    top cap (a fan) and a side quad on every edge of the walls' outline (edges two pieces
    share are inside and get none); vertices (V, 3) float32, faces (F, 3) uint32."""
    if len(pieces) == 0:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    polys = [np.asarray(p, float).reshape(-1, 2) for p in pieces]
    tops, caps, base = [], [], 0
    counts = np.array([len(p) for p in polys])
    for n in np.unique(counts[counts >= 3]).tolist():
        q = np.stack([polys[i] for i in np.flatnonzero(counts == n)])  # (k, n, 2)
        tops.append(q.reshape(-1, 2))
        j = np.arange(1, n - 1)
        fan = np.stack([np.zeros_like(j), j, j + 1], axis=1)  # (n - 2, 3)
        caps.append((base + n * np.arange(len(q))[:, None, None] + fan[None]).reshape(-1, 3))
        base += q.shape[0] * n
    top2 = np.concatenate(tops) if tops else np.zeros((0, 2))
    top = np.concatenate([top2, np.full((len(top2), 1), height)], axis=1)
    segs = lidar.walls_to_segments(polys)
    a, b = segs[:, 0], segs[:, 1]
    z0, z1 = np.zeros((len(segs), 1)), np.full((len(segs), 1), height)
    side = np.concatenate([np.hstack([a, z0]), np.hstack([b, z0]), np.hstack([b, z1]),
                           np.hstack([a, z1])])
    k = np.arange(len(segs))
    s = len(segs)
    quads = np.concatenate([np.column_stack([k, k + s, k + 2 * s]),
                            np.column_stack([k, k + 2 * s, k + 3 * s])]) + len(top)
    cap = np.concatenate(caps) if caps else np.zeros((0, 3), np.int64)
    return (np.concatenate([top, side]).astype(np.float32),
            np.concatenate([cap, quads]).astype(np.uint32))


def merge_meshes(*meshes: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    verts, faces, base = [], [], 0
    for v, f in meshes:
        verts.append(v)
        faces.append(f.astype(np.int64) + base)
        base += len(v)
    return (np.concatenate(verts).astype(np.float32),
            np.concatenate(faces).astype(np.uint32))
