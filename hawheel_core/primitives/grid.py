"""Grid profiles, pair keys and the lattice symmetry group (SPEC 5, thesis 5.4.1).

A pair is (hs, vs, dx, dy, he, ve): start heading / speed index, end offset in lattice
cells, end heading / speed index. Its key is the mixed-radix number
``((((hs S + vs) W + dx + E) W + dy + E) H + he) S + ve`` with W = 2E + 1, so sorting by
key groups pairs by start state and makes neighbouring end states adjacent.

Symmetry element ``sym`` in 0..7: mirror about the x axis when sym >= 4 (``(x, y, th)
-> (x, -y, -th)``, h -> -h mod H), then ``sym % 4`` quarter turns (h -> h + H/4,
(dx, dy) -> (-dy, dx); a symmetry only when 4 divides H). Positions stay on the integer
lattice, so the transformed primitive is exact. The representative of a pair is the
image with the smallest key; only representatives are solved.
"""

from __future__ import annotations

import numpy as np

from hawheel_core.primitives.types import GridSpec


def thesis_grid() -> GridSpec:
    """The thesis profile: cell 0.5 m, +-2 m, 24 headings, speeds 0..4 m/s."""
    return GridSpec(cell=0.5, extent=4, headings=2 * np.pi * np.arange(24) / 24,
                    speeds=np.arange(5, dtype=float), a_max=3.0, w_max=3.0, v_max=4.0,
                    r_a=0.1, r_w=0.1, profile="thesis", t_max=4.0)


def wheelchair_grid() -> GridSpec:
    """The wheelchair profile: cell 0.5 m, +-2 m, 16 headings, speeds 0, 0.35, 0.7 m/s.

    a in [-0.35, 0.35] m/s^2, w in [-1, 1] rad/s. With a_max = 0.35 a start from rest
    to 0.7 m/s takes 2 s and 0.7 m, so a +-2 m box leaves room for every speed change;
    16 headings (22.5 deg) keep the symmetry group whole (4 | 16). Cap 20 s.
    """
    return GridSpec(cell=0.5, extent=4, headings=2 * np.pi * np.arange(16) / 16,
                    speeds=np.array([0.0, 0.35, 0.7]), a_max=0.35, w_max=1.0, v_max=0.7,
                    r_a=0.1, r_w=0.1, profile="wheelchair", t_max=20.0)


PROFILES = {"thesis": thesis_grid, "wheelchair": wheelchair_grid}


def custom_grid(base: GridSpec, cell: float | None = None, extent: int | None = None,
                headings: int | None = None, speeds: list[float] | None = None,
                a_max: float | None = None, w_max: float | None = None,
                v_max: float | None = None, r_a: float | None = None,
                r_w: float | None = None, t_max: float | None = None) -> GridSpec:
    """``base`` with the given fields replaced (profile becomes ``custom`` if any is)."""
    changed = any(x is not None for x in (cell, extent, headings, speeds, a_max, w_max, v_max,
                                          r_a, r_w, t_max))
    hs = base.headings if headings is None else 2 * np.pi * np.arange(headings) / headings
    sp = base.speeds if speeds is None else np.asarray(sorted(speeds), dtype=float)
    g = GridSpec(
        cell=base.cell if cell is None else float(cell),
        extent=base.extent if extent is None else int(extent),
        headings=hs, speeds=sp,
        a_max=base.a_max if a_max is None else float(a_max),
        w_max=base.w_max if w_max is None else float(w_max),
        v_max=base.v_max if v_max is None else float(v_max),
        r_a=base.r_a if r_a is None else float(r_a),
        r_w=base.r_w if r_w is None else float(r_w),
        profile="custom" if changed else base.profile,
        t_max=base.t_max if t_max is None else float(t_max),
    )
    check_grid(g)
    return g


def check_grid(g: GridSpec) -> None:
    """Raise ValueError on an unusable grid."""
    problems = []
    if not g.cell > 0:
        problems.append("cell must be > 0")
    if g.extent < 1:
        problems.append("extent must be >= 1")
    if len(g.headings) < 1:
        problems.append("need at least one heading")
    if len(g.speeds) < 1 or np.any(g.speeds < 0) or np.any(g.speeds > g.v_max):
        problems.append("speeds must lie in [0, v_max]")
    for name in ("a_max", "w_max", "v_max", "t_max"):
        if not getattr(g, name) > 0:
            problems.append(f"{name} must be > 0")
    if g.r_a < 0 or g.r_w < 0:
        problems.append("weights must be >= 0")
    if problems:
        raise ValueError("bad grid: " + "; ".join(problems))


def dims(g: GridSpec) -> tuple[int, int, int, int]:
    """(H, S, E, W) of the grid."""
    return len(g.headings), len(g.speeds), g.extent, 2 * g.extent + 1


def encode(g: GridSpec, hs, vs, dx, dy, he, ve) -> np.ndarray:
    """Pair keys (int64) of index arrays."""
    H, S, E, W = dims(g)
    k = np.asarray(hs, dtype=np.int64) * S + vs
    k = (k * W + (np.asarray(dx) + E)) * W + (np.asarray(dy) + E)
    return (k * H + he) * S + ve


def decode(g: GridSpec, key: np.ndarray) -> tuple[np.ndarray, ...]:
    """Index arrays (hs, vs, dx, dy, he, ve) of pair keys."""
    H, S, E, W = dims(g)
    k = np.asarray(key, dtype=np.int64)
    k, ve = np.divmod(k, S)
    k, he = np.divmod(k, H)
    k, dyi = np.divmod(k, W)
    k, dxi = np.divmod(k, W)
    hs, vs = np.divmod(k, S)
    return hs, vs, dxi - E, dyi - E, he, ve


def all_keys(g: GridSpec) -> np.ndarray:
    """Keys of every pair of the full grid, ascending (origin excluded)."""
    H, S, E, W = dims(g)
    n = H * S * W * W * H * S
    keys = np.arange(n, dtype=np.int64)
    # (dx + E) W + (dy + E) is the key's digit pair above (he, ve): the origin is E W + E
    return keys[(keys // (H * S)) % (W * W) != E * W + E]


def group(g: GridSpec) -> list[int]:
    """Symmetry elements (0..7) valid for the grid's heading count."""
    H = len(g.headings)
    rots = [0, 1, 2, 3] if H % 4 == 0 else ([0, 2] if H % 2 == 0 else [0])
    return [r for r in rots] + [4 + r for r in rots]


def inverse(sym: np.ndarray) -> np.ndarray:
    """Inverse elements: rotations invert their turn; mirror-rotations are involutions."""
    sym = np.asarray(sym)
    return np.where(sym >= 4, sym, (4 - sym) % 4)


def apply_sym(g: GridSpec, sym, hs, dx, dy, he) -> tuple[np.ndarray, ...]:
    """Image (hs, dx, dy, he) of pairs under the symmetry element(s) sym."""
    H = len(g.headings)
    sym = np.asarray(sym)
    m = sym >= 4
    hs = np.where(m, (-np.asarray(hs)) % H, hs)
    he = np.where(m, (-np.asarray(he)) % H, he)
    dy = np.where(m, -np.asarray(dy), dy)
    dx = np.asarray(dx)
    r = sym % 4
    q = H // 4 if H % 4 == 0 else (H // 2 if H % 2 == 0 else 0)
    # r quarter turns: (dx, dy) -> (-dy, dx) r times.
    c = np.select([r == 0, r == 1, r == 2, r == 3], [1, 0, -1, 0])
    s = np.select([r == 0, r == 1, r == 2, r == 3], [0, 1, 0, -1])
    ndx = c * dx - s * dy
    ndy = s * dx + c * dy
    step = r * q if H % 4 == 0 else (r // 2) * q
    return (hs + step) % H, ndx, ndy, (he + step) % H


def representatives(g: GridSpec, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rep_key, sym) per key: ``pair = g_sym(rep)`` with rep the smallest-key image."""
    hs, vs, dx, dy, he, ve = decode(g, keys)
    best = keys.copy()
    best_s = np.zeros(keys.shape, dtype=np.int8)
    for s in group(g)[1:]:
        h1, x1, y1, e1 = apply_sym(g, s, hs, dx, dy, he)
        k1 = encode(g, h1, vs, x1, y1, e1, ve)
        better = k1 < best
        best = np.where(better, k1, best)
        best_s = np.where(better, s, best_s)
    # best = g_s(pair)  =>  pair = g_s^-1(best)
    return best, inverse(best_s).astype(np.int8)


def transform_states(g: GridSpec, sym: int, states: np.ndarray) -> np.ndarray:
    """States (m, 5) t, x, y, th, v mapped through the symmetry element sym."""
    out = states.copy()
    if sym >= 4:
        out[:, 2] = -out[:, 2]
        out[:, 3] = -out[:, 3]
    r = sym % 4
    if r:
        ang = r * np.pi / 2
        c, s = round(np.cos(ang)), round(np.sin(ang))
        x, y = out[:, 1].copy(), out[:, 2].copy()
        out[:, 1] = c * x - s * y
        out[:, 2] = s * x + c * y
        out[:, 3] = out[:, 3] + ang
    out[:, 3] = np.pi - np.mod(np.pi - out[:, 3], 2 * np.pi)
    return out
