"""Which wall pieces enter the MPC's QP when more than ``mpc.max_walls`` are in range
(issue 16: on a real map the MPC never misses a wall it can hit; thesis 4.4's walls).

A traced map puts hundreds of convex pieces within ``wall_range`` (box outlines, speckles
inside boxes, a jagged wall's pieces), so the nearest few can all lie on one side of a
1 m gap. 1. Depth buffer: the turn about P in ``BINS`` bins; each edge is drawn into the
bins its angle interval meets at the depth of the bin-centre ray (clamped into it); each
bin keeps its nearest piece. 2. Visible first: pieces nearest in some bin (or holding P),
nearest first, skipping one that lies behind (within ``BEHIND_TOL``) the facing edge
line of a kept one (that row holds it off too); then the skipped, then the hidden ones.
While all pieces in range fit the choice is the MPC's own. :func:`visible_reference`
is the numpy reference of the compiled :func:`visible_kernel` (tested equal).
"""

from __future__ import annotations

import math

import numpy as np

from hawheel_core.jit import njit

#: Angular bins of the depth buffer (0.5 degree: 2.6 cm apart at 3 m).
BINS = 720
#: A visible piece no farther than this [m] in front of a nearer kept piece's facing
#: edge line counts as behind it (the MPC keeps ``wall_margin`` from that line).
BEHIND_TOL = 0.02
_TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def visible_kernel(vertices, point, bins):
    """(W,) bool: pieces ``vertices`` (W, V, 2) [m] (ccw, padded by repeating the last
    vertex) nearest to ``point`` (2,) in at least one of ``bins`` angular bins, or
    holding it."""
    W, V = vertices.shape[0], vertices.shape[1]
    px, py = point[0], point[1]
    width = _TWO_PI / bins
    depth = np.full(bins, np.inf)
    owner = np.full(bins, -1, np.int64)
    seen = np.zeros(W, np.bool_)
    for w in range(W):
        inside = V >= 3
        for v in range(V):
            u = v + 1 if v + 1 < V else 0
            ax, ay = vertices[w, v, 0] - px, vertices[w, v, 1] - py
            ex, ey = vertices[w, u, 0] - px - ax, vertices[w, u, 1] - py - ay
            if ex * ex + ey * ey > 1e-24 and ex * (-ay) - ey * (-ax) < 0.0:
                inside = False
        if inside:  # holds P: seen, and not drawn (it would hide everything)
            seen[w] = True
            continue
        for v in range(V):
            u = v + 1 if v + 1 < V else 0
            ax, ay = vertices[w, v, 0] - px, vertices[w, v, 1] - py
            bx, by = vertices[w, u, 0] - px, vertices[w, u, 1] - py
            ex, ey = bx - ax, by - ay
            if ex * ex + ey * ey <= 1e-24:
                continue
            ta = math.atan2(ay, ax)
            span = math.atan2(ax * by - ay * bx, ax * bx + ay * by)
            lo = ta if span >= 0.0 else ta + span
            hi = ta + span if span >= 0.0 else ta
            k0 = int(math.floor((lo + math.pi) / width))
            k1 = int(math.floor((hi + math.pi) / width))
            near_end = min(math.sqrt(ax * ax + ay * ay), math.sqrt(bx * bx + by * by))
            for k in range(k0, k1 + 1):
                c = -math.pi + (k + 0.5) * width
                th = lo if c < lo else (hi if c > hi else c)
                dx, dy = math.cos(th), math.sin(th)
                den = dx * ey - dy * ex
                d = near_end
                if abs(den) > 1e-12 * math.sqrt(ex * ex + ey * ey):
                    t = (ax * ey - ay * ex) / den
                    d = t if t > 0.0 else 0.0
                kk = k % bins
                if d < depth[kk]:
                    depth[kk] = d
                    owner[kk] = w
    for k in range(bins):
        if owner[k] >= 0:
            seen[owner[k]] = True
    return seen


def visible_reference(vertices: np.ndarray, point: np.ndarray, bins: int = BINS
                      ) -> np.ndarray:
    """numpy reference of :func:`visible_kernel`: every (edge, bin) pair at once."""
    vert = np.asarray(vertices, float) - np.asarray(point, float)
    W, V = vert.shape[:2]
    a = vert.reshape(-1, 2)
    b = np.roll(vert, -1, axis=1).reshape(-1, 2)
    piece = np.repeat(np.arange(W), V)
    e = b - a
    ok = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1] > 1e-24
    crs_in = e[:, 0] * (-a[:, 1]) - e[:, 1] * (-a[:, 0])
    inside = np.ones(W, bool) if V >= 3 else np.zeros(W, bool)
    np.logical_and.at(inside, piece[ok], crs_in[ok] >= 0.0)
    ok &= ~inside[piece]  # a piece holding P is seen and not drawn
    a, b, e, piece = a[ok], b[ok], e[ok], piece[ok]
    if len(a) == 0:
        return inside
    width = _TWO_PI / bins
    ta = np.arctan2(a[:, 1], a[:, 0])
    span = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    lo = np.where(span >= 0.0, ta, ta + span)
    hi = np.where(span >= 0.0, ta + span, ta)
    k0 = np.floor((lo + math.pi) / width).astype(np.int64)
    k1 = np.floor((hi + math.pi) / width).astype(np.int64)
    near_end = np.minimum(np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1]),
                          np.sqrt(b[:, 0] * b[:, 0] + b[:, 1] * b[:, 1]))
    count = k1 - k0 + 1
    edge = np.repeat(np.arange(len(a)), count)
    k = k0[edge] + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    c = -math.pi + (k + 0.5) * width
    th = np.where(c < lo[edge], lo[edge], np.where(c > hi[edge], hi[edge], c))
    dx, dy = np.cos(th), np.sin(th)
    ex, ey = e[edge, 0], e[edge, 1]
    den = dx * ey - dy * ex
    t = (a[edge, 0] * ey - a[edge, 1] * ex) / np.where(den == 0.0, 1.0, den)
    d = np.where(np.abs(den) > 1e-12 * np.sqrt(ex * ex + ey * ey), np.maximum(t, 0.0),
                 near_end[edge])
    kk = k % bins
    order = np.lexsort((edge, d, kk))  # per bin: nearest, then the earlier edge
    first = order[np.r_[True, kk[order][1:] != kk[order][:-1]]]
    seen = inside.copy()
    seen[piece[edge[first]]] = True
    return seen


def prefer_visible(vertices: np.ndarray, near: np.ndarray, chosen: np.ndarray,
                   point: np.ndarray, wall_range: float, max_walls: int,
                   compiled: bool = True) -> np.ndarray:
    """The MPC's wall pieces: ``chosen`` (its nearest-first pick among the candidates
    ``near`` of all ``vertices`` (W, V, 2)) while it is not capped, else at most
    ``max_walls`` of the pieces within ``wall_range`` [m] of ``point``: the visible ones
    nearest first, skipping those behind a kept one's facing edge, then the skipped
    ones, then the hidden ones (nearest first)."""
    if len(chosen) < max_walls or len(near) <= max_walls:
        return chosen
    near = np.asarray(near, np.int64)
    sub = vertices[near]
    if compiled:
        from hawheel_core.mpc import rows_kernel as rk

        order = near[rk.select_walls(sub, point, float(wall_range), len(near))]
    else:
        from hawheel_core.mpc import constraints as cons

        pw = cons.PreparedWalls(sub, sub.mean(axis=1), np.zeros(len(sub), np.int64))
        order = near[cons.select_walls(pw, point, wall_range, len(near))]
    if len(order) <= max_walls:
        return chosen
    pts = np.asarray(point, float)
    seen = (visible_kernel(vertices[order], pts, BINS) if compiled
            else visible_reference(vertices[order], pts, BINS))
    vis = order[seen]  # nearest first
    new = _not_behind(vertices[vis], pts, max_walls)
    return np.concatenate([vis[new], vis[~new], order[~seen]])[:max_walls]


def _facing_lines(vertices: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per piece (W, V, 2) ccw: a point (W, 2) and the outward unit normal (W, 2) of its
    edge nearest to ``point`` (the edge the MPC's row for it separates P from)."""
    a = vertices
    e = np.roll(a, -1, axis=1) - a
    den = np.maximum(np.einsum("wvk,wvk->wv", e, e), 1e-18)
    ap = point[None, None, :] - a
    t = np.clip(np.einsum("wvk,wvk->wv", ap, e) / den, 0.0, 1.0)
    diff = ap - t[..., None] * e
    dist = np.einsum("wvk,wvk->wv", diff, diff)
    dist = np.where(den > 1e-17, dist, np.inf)  # the padding's zero-length edges
    j = np.argmin(dist, axis=1)
    w = np.arange(len(a))
    ej = e[w, j]
    normal = np.stack([ej[:, 1], -ej[:, 0]], axis=1) / np.sqrt(den[w, j])[:, None]
    return a[w, j], normal


def _not_behind(vertices: np.ndarray, point: np.ndarray, max_walls: int) -> np.ndarray:
    """(W,) bool over visible pieces nearest first: not (within ``BEHIND_TOL``) behind the
    facing edge line of a nearer piece already kept; at most ``max_walls`` are kept. A
    piece behind it is kept out of P's way by that piece's row (the same half-plane)."""
    W = len(vertices)
    if W == 0:
        return np.zeros(0, bool)
    base, normal = _facing_lines(vertices, point)
    front = np.einsum("wk,wk->w", point[None] - base, normal) > 0.0  # P outside
    # reach[i, j]: how far piece j sticks out in front of piece i's facing line
    reach = np.einsum("ik,jvk->ijv", normal, vertices) - np.einsum("ik,ik->i", normal,
                                                                    base)[:, None, None]
    behind = (reach.max(axis=2) <= BEHIND_TOL) & front[:, None]
    keep = np.zeros(W, bool)
    for j in range(W):
        if not behind[keep, j].any():
            keep[j] = True
            if keep.sum() >= max_walls:
                break
    return keep


def warm() -> None:
    """Compile (or load) :func:`visible_kernel` before the first step."""
    visible_kernel(np.zeros((1, 3, 2)), np.zeros(2), 8)


__all__ = ["BEHIND_TOL", "BINS", "prefer_visible", "warm", "visible_kernel", "visible_reference"]
