"""RRT* Motion Primitives (thesis 5.4, Algorithms 4-11) over the lattice, the tree as arrays.

Per iteration: Sample a free lattice state (informed: only states whose cost bounds
``g_lb + h`` are below the best goal cost, ``rrt.bounds``); NearNodesToCome and
FindBestParent (cheapest cost-to-come + primitive cost + w_p crowd cost among the
collision-free candidates within the cost radius ``d(n) = gamma (log n / n)^(1/4)``);
UpdateNew / UpdateExisting (a re-parented subtree's costs drop together); Rewire over
NearNodesToGo; BestTraj, the cheapest node in the goal region. Costs only fall, so the
anytime curve is non-increasing. The default gamma keeps every primitive a candidate up
to the largest tree, so RRT* MP converges to the lattice optimum.

The iterations run compiled (``treekernel.run_chunk``); the Python loop here is the
reference (``compiled=False``), and both give identical trees. Pruning rules, informed
sampling and the skipped work: ``docs/internals.md`` (RRT* MP).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from hawheel_core.rrt.bounds import (
    cost_rate,
    goal_bound,
    move_bounds,
    near_floor,
    start_bound,
)
from hawheel_core.rrt.problem import Problem, SearchResult

if TYPE_CHECKING:  # the kernels compile on import: only the planner's first run loads them
    from hawheel_core.rrt import treekernel as tkt
    from hawheel_core.rrt.edges import EdgeModel

#: Improvements smaller than this are ignored (cost units).
EPS = 1e-9
DIM = 4


def cut(bound: float, floor: float) -> float:
    """``bound - floor`` plus a 1e-9 relative margin for rounding (-inf for inf - inf):
    a sorted primitive list's costs >= it cannot give ``floor + cost < bound``; the
    same as ``treekernel._cut``."""
    x = bound - floor
    if math.isinf(x) or math.isnan(x):
        return x if x > 0 else -math.inf
    return x + 1e-9 * max(1.0, abs(bound), abs(floor))


def default_gamma(pb: Problem) -> float:
    """gamma with d(n_max) = the largest primitive cost, n_max = the free lattice states."""
    n_max = max(int(pb.free_states.size) + 1, 3)
    cmax = float(np.max(pb.table.cost))
    return cmax / (math.log(n_max) / n_max) ** (1.0 / DIM) * (1.0 + 1e-9)


def cost_radius(n: int, gamma: float) -> float:
    """d(n) = gamma (log n / n)^(1/4), with n clamped to >= 3 (where log n / n peaks)."""
    m = max(n, 3)
    return gamma * (math.log(m) / m) ** (1.0 / DIM)


def lazy_min(lb: np.ndarray, cidx: np.ndarray, extra: Callable[[np.ndarray], np.ndarray],
             bound: float = math.inf,
             extra_one: Callable[[int], float] | None = None, *, base: int = 0,
             sel: np.ndarray | None = None) -> tuple[float, int]:
    """min over i of ``lb[i] + extra(cidx[i])`` (``extra`` = w_p crowd, inf on collision)
    below ``bound``, evaluating few edges; of equal minima the least index i.

    ``lb`` (cost-to-come + primitive cost) is a lower bound of each candidate's full cost
    (the crowd cost is >= 0, inf on collision), so only candidates whose bound is below
    the best full cost found so far (or equal to it, at a smaller index) are evaluated,
    cheapest bounds first in growing batches (1, 8, 64, ...; ``extra_one``, when given,
    evaluates the first with scalar look-ups). The answer, the least (full cost, index),
    does not depend on the evaluation order (``treekernel`` finds the same). With
    ``sel``, candidate i's cache index is ``base + cidx[sel[i]]`` (built only for the
    evaluated ones). Returns (best, index), or (bound, -1) when none is below.
    """
    if sel is not None:
        table, pick = cidx, sel

        def ci(i):
            return base + table[pick[i]]
    else:
        def ci(i):
            return cidx[i]
    if bound == math.inf:
        if lb.size == 0:
            return bound, -1
        j = int(lb.argmin())
    else:
        rem = (lb < bound).nonzero()[0]
        if rem.size == 0:
            return bound, -1
        j = int(rem[int(lb[rem].argmin())])
    best = float(lb[j]) + (extra_one(int(ci(j))) if extra_one is not None
                           else float(extra(np.atleast_1d(ci(j)))[0]))
    if best >= bound:
        best, bi = bound, -1
    else:
        bi = j
        if best <= lb[j]:
            return best, bi  # the smallest bound is attained: nothing can beat it
    lbw = lb.copy()
    lbw[j] = math.inf
    index = np.arange(lb.size)
    batch = 8
    while True:
        if bi >= 0:
            rem = ((lbw < best) | ((lbw == best) & (index < bi))).nonzero()[0]
        else:
            rem = (lbw < best).nonzero()[0]
        if rem.size == 0:
            return best, bi
        if rem.size > batch:
            rem = rem[np.argpartition(lbw[rem], batch - 1)[:batch]]
        batch *= 8
        lbw[rem] = math.inf
        full = lb[rem] + extra(ci(rem))
        k = int(np.lexsort((rem, full))[0])
        f, i = float(full[k]), int(rem[k])
        if f < best or (bi >= 0 and f == best and i < bi):
            best, bi = f, i


def sample_block(pb: Problem, rng: np.random.Generator, block: int,
                 goal_bias: float, pool: np.ndarray | None = None,
                 n_pool: int = 0, goal_at: np.ndarray | None = None) -> np.ndarray:
    """``block`` samples (state indices): uniform over the free states, or with ``pool``
    uniform over its first ``n_pool`` states (the informed set, ``informed_pool``), each
    replaced by a uniform goal state with probability ``goal_bias`` (Sample of
    Algorithm 4; ``goal_at`` as for ``sample_indices``)."""
    if pool is None:
        pool, n_pool = pb.free_states, pb.free_states.size
    return pool[sample_indices(pb, rng, block, goal_bias, pool, n_pool, goal_at)]


def sample_indices(pb: Problem, rng: np.random.Generator, block: int, goal_bias: float,
                   pool: np.ndarray, n_pool: int,
                   goal_at: np.ndarray | None = None) -> np.ndarray:
    """The samples of ``sample_block`` as indices into ``pool`` (the same draws):
    ``block`` uniform indices below ``n_pool``, each replaced by a uniform goal state's
    index with probability ``goal_bias`` (``goal_at``: the pool index of each of
    ``pb.goal_states``, worked out when not given)."""
    idx = rng.integers(0, n_pool, block)
    if goal_bias > 0.0:
        gb = (rng.random(block) < goal_bias).nonzero()[0]
        if gb.size:
            if goal_at is None:
                goal_at = pool_index(pool, pb.goal_states)
            idx[gb] = goal_at[rng.integers(0, pb.goal_states.size, gb.size)]
    return idx


def pool_index(pool: np.ndarray, states: np.ndarray) -> np.ndarray:
    """The index in ``pool`` (a permutation of the free states) of each of ``states``."""
    at = np.argsort(pool, kind="stable")
    return at[np.searchsorted(pool[at], states)]


def informed_pool(pb: Problem, hgo: np.ndarray,
                  hcome: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(free states sorted by ``hcome + hgo``, the sorted bounds): the informed set of a
    best cost c is the prefix of the states whose bound is below c (``informed_size``).
    A stable sort, so the order (and the samples of a seed) is fixed."""
    fs = pb.free_states
    key = hcome[fs] + hgo[fs]
    order = np.argsort(key, kind="stable")
    return fs[order], key[order]


#: Before the first solution, block k of samples is drawn among the states with bound
#: below ``keys[0] + SEED_MARGIN 2^(k / 2) max(keys[0], 1)`` (see ``sampling_limit``).
SEED_MARGIN = 0.05


def sampling_limit(keys: np.ndarray, best: float, k: int) -> float:
    """The bound below which block k's samples are drawn: the best cost once there is one;
    before, a threshold that starts 5 % above the least bound ``keys[0]`` (the start's
    h, a lower bound of the optimum) and doubles its margin every two blocks, so the first
    samples gather where the optimum can lie and the set still grows to every state."""
    if best < math.inf or keys.size == 0 or not math.isfinite(float(keys[0])):
        return best
    lo = float(keys[0])
    return lo + SEED_MARGIN * 2.0 ** (k / 2) * max(lo, 1.0)


def informed_size(keys: np.ndarray, best: float) -> int:
    """Number of pool states whose bound ``hcome + hgo`` is below ``best`` (those the
    pruning test keeps: a state with bound >= best is never worth sampling)."""
    return int(keys.searchsorted(best, "left"))


def state_bounds(pb: Problem, beat: Callable[[], None] | None = None,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(n_states,) cost-to-go and cost-to-come lower bounds of every lattice state: the
    larger of the straight-line bounds and the move relaxation's (``bounds.move_bounds``:
    around walls, counting speed changes, the crowd along and the walls across each
    move's swept area; ``beat()`` after each of its steps and chunks)."""
    lat = pb.lat
    rate = cost_rate(lat, pb.table)
    h = goal_bound(lat, pb.goal_region.center, pb.goal_region.size, rate)
    g = start_bound(lat, pb.start, rate)
    hw, gw = move_bounds(lat, pb.table, pb.free, pb.goal, pb.start, pb.edges, beat)
    hs = np.maximum(h[:, None, None], hw[:, None, :])
    gs = np.maximum(g[:, None, None], gw[:, None, :])
    shape = (lat.n_pos, lat.n_heading, lat.n_speed)
    return (np.ascontiguousarray(np.broadcast_to(hs, shape)).ravel(),
            np.ascontiguousarray(np.broadcast_to(gs, shape)).ravel())


class RunOptions(NamedTuple):
    """How one search runs (``rrt_star``'s keywords; lifetime: one search)."""

    goal_bias: float
    time_limit: float | None
    """Wall-clock cap [s] (None: none)."""
    progress: Callable[[float], None] | None
    prune: bool


class Informed(NamedTuple):
    """The sample pool of one search and the clock it started on."""

    pool: np.ndarray | None
    """Free states in informed order (None: not pruning, the free states)."""
    keys: np.ndarray | None
    """Their bounds g_lb + h, ascending (None: not pruning)."""
    t_start: float
    """``time.perf_counter()`` when the search began [s]."""
    ev0: int
    """Edges the model had evaluated before the search."""


def rrt_star(pb: Problem, n_iter: int, rng: np.random.Generator, *, goal_bias: float = 0.0,
             gamma: float | None = None, time_limit: float | None = None,
             progress: Callable[[float], None] | None = None,
             on_iteration: Callable[[dict], None] | None = None,
             prune: bool = True, compiled: bool = True,
             beat: Callable[[], None] | None = None) -> SearchResult:
    """Run ``n_iter`` iterations of RRT* MP from ``pb.start``; the tree holds at most
    ``2 n_iter`` nodes (and never more than the free lattice states). ``prune=False``
    turns off the branch-and-bound pruning (see the module docstring). The iterations
    run compiled (``treekernel``, the same steps and results) unless ``compiled`` is
    False, ``on_iteration`` is given or the edge model has no compiled path (thesis
    crowd cost); else in ``_PyTree.run``, the Python reference. ``beat()`` is called
    while the bounds are worked out (before the first ``progress``)."""
    t_start = time.perf_counter()
    ev0 = pb.edges.n_evaluated
    lat = pb.lat
    gam = default_gamma(pb) if gamma is None else float(gamma)
    nodes_max = int(min(2 * n_iter, pb.free_states.size) + 1)
    hgo, hcome = state_bounds(pb, beat) if prune else (None, None)
    pool, keys = informed_pool(pb, hgo, hcome) if prune else (None, None)
    gnear, hnear = (near_floor(lat, pb.table, hcome), near_floor(lat, pb.table, hgo)) \
        if prune else (np.zeros(lat.n_pos), np.zeros(lat.n_pos))
    t = _PyTree(pb, nodes_max, gam, hgo, hcome, gnear, hnear)
    opts = RunOptions(goal_bias, time_limit, progress, prune)
    informed = Informed(pool, keys, t_start, ev0)
    if compiled and on_iteration is None and pb.edges.kern is not None \
            and pb.edges.compiled:
        return _rrt_compiled(pb, t, n_iter, rng, opts, informed)
    return t.run(n_iter, rng, opts, informed, on_iteration)


class _PyTree:
    """RRT* MP's tree as arrays and its steps in Python (the reference of
    ``treekernel.run_chunk``): Sample (``run``), NearNodesToCome and FindBestParent
    (``find_best_parent``), UpdateNew / UpdateExisting, Rewire (NearNodesToGo), BestTraj.
    Built rooted at ``pb.start``."""

    def __init__(self, pb: Problem, nodes_max: int, gam: float, hgo, hcome,
                 gnear: np.ndarray, hnear: np.ndarray) -> None:
        lat = pb.lat
        self.pb, self.nodes_max, self.gam = pb, nodes_max, gam
        self.hgo, self.hcome, self.gnear, self.hnear = hgo, hcome, gnear, hnear
        self.HS, self.n = lat.hs, pb.edges.n
        idx = pb.index
        self.in_top = [float(c[-1]) if c.size else -math.inf for c in idx.in_cost]
        self.node_of = np.full(lat.n_states, -1, dtype=np.int64)   # state -> node (-1: none)
        self.state = np.zeros(nodes_max, dtype=np.int64)
        self.cost = np.full(nodes_max, np.inf)
        self.hnode = np.zeros(nodes_max)
        self.stamp = np.zeros(nodes_max, dtype=np.int64)
        self.seen = np.full(nodes_max, -1, dtype=np.int64)
        self.parent = [-1] * nodes_max
        self.eprim = [-1] * nodes_max
        self.first_child = [-1] * nodes_max
        self.next_sib = [-1] * nodes_max
        self.prev_sib = [-1] * nodes_max
        self.rewired_at = [math.inf] * nodes_max
        self.goal_nodes = np.zeros(pb.goal_states.size + 1, dtype=np.int64)
        self.n_goal = 0
        self.node_of[pb.start] = 0
        self.state[0] = pb.start
        self.cost[0] = 0.0
        self.hnode[0] = hgo[pb.start] if hgo is not None else 0.0
        self.n_nodes = 1
        self.tick = 1
        if pb.goal[pb.start]:
            self.goal_nodes[0] = 0
            self.n_goal = 1
        self.best = 0.0 if self.n_goal else math.inf
        self.anytime: list[tuple[int, float, float]] = []
        if self.n_goal:
            self.anytime.append((0, 0.0, 0.0))
        self.sseen: np.ndarray | None = None

    def link(self, u: int, p: int) -> None:
        nx = self.first_child[p]
        self.next_sib[u] = nx
        self.prev_sib[u] = -1
        if nx != -1:
            self.prev_sib[nx] = u
        self.first_child[p] = u
        self.parent[u] = p

    def unlink(self, u: int) -> None:
        p, pr, nx = self.parent[u], self.prev_sib[u], self.next_sib[u]
        if pr != -1:
            self.next_sib[pr] = nx
        else:
            self.first_child[p] = nx
        if nx != -1:
            self.prev_sib[nx] = pr

    def lower_subtree(self, u: int, delta: float, t: int) -> None:
        """cost -= delta and stamp = t over u's subtree."""
        stack = [u]
        out = []
        while stack:
            x = stack.pop()
            out.append(x)
            c = self.first_child[x]
            while c != -1:
                stack.append(c)
                c = self.next_sib[c]
        self.cost[out] -= delta
        self.stamp[out] = t

    def rewire(self, u: int, d: float, limit: float) -> bool:
        """Re-parent the nodes reached more cheaply through u (NearNodesToGo(u));
        ``limit`` = the best goal cost (targets with cost + h >= it are not evaluated)."""
        pb, HS, cost = self.pb, self.HS, self.cost
        idx = pb.index
        s = int(self.state[u])
        g = s % HS
        cu = float(cost[u])
        self.rewired_at[u] = cu
        oc = idx.out_cost[g]
        m = oc.size if d >= (float(oc[-1]) if oc.size else -math.inf) \
            else int(oc.searchsorted(d, "right"))
        if limit < math.inf:   # a target v has h(v) >= hnear: c_k >= limit - cu - hnear fails
            m = min(m, int(oc.searchsorted(cut(limit - cu, float(self.hnear[s // HS])),
                                           "left")))
        if m == 0:
            return False
        tn = self.node_of[s + idx.out_sdelta[g][:m]]
        ok = (tn >= 0).nonzero()[0]
        if ok.size == 0:
            return False
        tn = tn[ok]
        ks = idx.out_prim[g][:m][ok]
        lb = cu + pb.edges.prim_cost[ks]
        gap = cost[tn] - EPS
        if limit < math.inf:
            gap = np.minimum(gap, limit - self.hnode[tn])
        imp = (lb < gap).nonzero()[0]
        if imp.size == 0:
            return False
        tn = tn[imp]
        ks = ks[imp]
        ec = lb[imp] + pb.edges.extra((s // HS) * self.n + ks)
        imp = (ec < cost[tn] - EPS).nonzero()[0]
        changed = False
        for q in imp.tolist():
            v = int(tn[q])
            nc = float(ec[q])
            if nc < cost[v] - EPS:
                self.unlink(v)
                self.link(v, u)
                self.eprim[v] = int(ks[q])
                self.tick += 1
                self.lower_subtree(v, cost[v] - nc, self.tick)
                changed = True
        return changed

    def find_best_parent(self, s: int, u: int, d: float, limit: float,
                         hs_: float) -> tuple[float, int, int] | None:
        """NearNodesToCome(s) within the cost radius d and FindBestParent: (cost through
        the best parent, parent node, primitive), or None when no candidate is below
        the bound (u's cost, and ``limit - h(s)``); None too when there is no candidate
        at all (then -1 for the node). Marks s's look (its stamp)."""
        pb, HS, idx = self.pb, self.HS, self.pb.index
        g = s % HS
        if d >= self.in_top[g]:
            sd, cd, ic = idx.in_sdelta[g], idx.in_cdelta[g], idx.in_cost[g]
        else:
            m = int(idx.in_cost[g].searchsorted(d, "right"))
            sd, cd, ic = idx.in_sdelta[g][:m], idx.in_cdelta[g][:m], idx.in_cost[g][:m]
        if not sd.size:
            return None
        cost = self.cost
        bound = float(cost[u]) - EPS if u >= 0 else math.inf
        if limit < math.inf:
            bound = min(bound, limit - hs_)
        if bound < math.inf:
            # a parent q costs >= g_lb(q) >= gnear: c_k >= bound - gnear is never below
            mb = int(ic.searchsorted(cut(bound, float(self.gnear[s // HS])), "left"))
            sd, cd, ic = sd[:mb], cd[:mb], ic[:mb]
        nodes = self.node_of[s - sd]
        ok = (nodes >= 0).nonzero()[0]
        if u >= 0:
            # only candidates whose cost fell since u's last look can beat its parent
            ok = ok[self.stamp[nodes[ok]] > self.seen[u]]
            self.seen[u] = self.tick
        else:
            # a state not in the tree: likewise since its last failed look
            ok = ok[self.stamp[nodes[ok]] > self.sseen[s]]
            self.sseen[s] = self.tick
        if not ok.size:
            return None
        nodes = nodes[ok]
        lb = cost[nodes] + ic[ok]
        c_new, j = lazy_min(lb, cd, pb.edges.extra, bound, pb.edges.extra_one,
                            base=(s // HS) * self.n, sel=ok)
        if j < 0:
            return None
        return c_new, int(nodes[j]), int(idx.in_prim[g][ok[j]])

    def update_new(self, s: int, p: int, k: int, c_new: float, hs_: float) -> int:
        """UpdateNew: add state s as a node under p by primitive k; returns the node."""
        u = self.n_nodes
        self.n_nodes += 1
        self.node_of[s] = u
        self.state[u] = s
        self.cost[u] = c_new
        self.hnode[u] = hs_
        self.tick += 1
        self.stamp[u] = self.tick
        self.seen[u] = self.tick
        self.eprim[u] = k
        self.link(u, p)
        if self.pb.goal[s]:
            self.goal_nodes[self.n_goal] = u
            self.n_goal += 1
        return u

    def update_existing(self, u: int, p: int, k: int, c_new: float) -> None:
        """UpdateExisting: re-parent node u under p by primitive k, its subtree's costs
        lowered by the same amount."""
        self.unlink(u)
        self.link(u, p)
        self.eprim[u] = k
        self.tick += 1
        self.lower_subtree(u, self.cost[u] - c_new, self.tick)

    def extend(self, s: int, d: float, limit: float, hs_: float) -> bool:
        """One iteration's work on sample s: FindBestParent, UpdateNew or UpdateExisting
        and Rewire (also from a node whose cost fell since its last Rewire); True when
        the tree changed."""
        u = int(self.node_of[s])
        found = self.find_best_parent(s, u, d, limit, hs_)
        if found is not None:
            c_new, p, k = found
            if u < 0:
                if self.n_nodes < self.nodes_max:
                    u = self.update_new(s, p, k, c_new, hs_)
                    self.rewire(u, d, limit)
                    return True
                return False
            self.update_existing(u, p, k, c_new)
            self.rewire(u, d, limit)
            return True
        if u >= 0 and self.cost[u] < self.rewired_at[u] - EPS:
            return self.rewire(u, d, limit)
        return False

    def best_traj(self, it: int, t_start: float) -> None:
        """BestTraj: the cheapest goal node's cost, recorded when it fell."""
        c_best = float(self.cost[self.goal_nodes[:self.n_goal]].min())
        if c_best < self.best:
            self.best = c_best
            self.anytime.append((it + 1, time.perf_counter() - t_start, self.best))

    def snapshot(self) -> dict:
        n = self.n_nodes
        return {"cost": self.cost[:n], "parent": np.array(self.parent[:n]),
                "eprim": np.array(self.eprim[:n]), "state": self.state[:n], "best": self.best}

    def run(self, n_iter: int, rng: np.random.Generator, opts: RunOptions, informed: Informed,
            on_iteration: Callable[[dict], None] | None) -> SearchResult:
        """The iterations: Sample per block of 1024 (informed pool, see the module
        docstring), the informed-set test, ``extend``, BestTraj."""
        pb, hgo, hcome = self.pb, self.hgo, self.hcome
        goal_bias, time_limit, progress, prune = opts
        pool, keys, t_start, ev0 = informed
        self.sseen = np.full(pb.lat.n_states, -1, dtype=np.int64)  # a state's last failed look
        block = 1024
        samples = np.zeros(0, dtype=np.int64)
        goal_at = None
        d = cost_radius(self.n_nodes, self.gam)
        d_n = self.n_nodes
        it = 0
        n_pruned = 0
        for it in range(n_iter):
            b = it % block
            if b == 0:
                if time_limit is not None and time.perf_counter() - t_start > time_limit:
                    break
                if progress is not None:
                    progress(it / n_iter)
                n_pool = informed_size(keys, sampling_limit(keys, self.best, it // block)) \
                    if keys is not None else 0
                if keys is not None and n_pool == 0:
                    break   # no state can lower the best cost (or, before one, reach the goal)
                if goal_bias > 0.0 and goal_at is None:   # once, not per block
                    goal_at = pool_index(pb.free_states if pool is None else pool,
                                         pb.goal_states)
                samples = sample_block(pb, rng, block, goal_bias, pool, n_pool, goal_at)
            s = int(samples[b])
            limit = self.best if prune else math.inf
            hs_ = float(hgo[s]) if prune else 0.0
            if prune and hcome[s] + hs_ >= limit:
                # outside the informed set: no chain through s can beat the best goal cost
                n_pruned += 1
                if on_iteration is not None:
                    on_iteration(self.snapshot())
                continue
            if d_n != self.n_nodes:
                d = cost_radius(self.n_nodes, self.gam)
                d_n = self.n_nodes
            changed = self.extend(s, d, limit, hs_)
            if changed and self.n_goal:
                self.best_traj(it, t_start)
            if on_iteration is not None:
                on_iteration(self.snapshot())
        else:
            it = n_iter
        iterations = it if it < n_iter else n_iter
        if progress is not None:
            progress(1.0)
        seconds = time.perf_counter() - t_start
        return _result(self.state, self.parent, self.eprim, self.cost, self.goal_nodes,
                       self.n_nodes, self.n_goal, self.best, self.anytime, iterations,
                       seconds, n_pruned, pb.edges.n_evaluated - ev0)


def _result(state: np.ndarray, parent, eprim, cost: np.ndarray, goal_nodes, n_nodes: int,
            n_goal: int, best: float, anytime: list, iterations: int, seconds: float,
            n_pruned: int, evaluated: int) -> SearchResult:
    """The SearchResult of a finished tree (node arrays, first ``n_nodes`` used): the
    cheapest goal node's chain of states and primitives (BestTraj), and the tree edges."""
    par = np.asarray(parent[1:n_nodes], dtype=np.int64)
    tree_edges = np.stack([state[par], state[1:n_nodes]], axis=1) if n_nodes > 1 \
        else np.zeros((0, 2), dtype=np.int64)
    any_arr = np.array(anytime).reshape(-1, 3)
    if n_goal == 0:
        return SearchResult(False, np.zeros(0, np.int64), np.zeros(0, np.int64), math.inf,
                            any_arr, iterations, n_nodes, seconds, tree_edges,
                            pruned=n_pruned, evaluated=evaluated)
    gn = goal_nodes[:n_goal]
    u = int(gn[int(cost[gn].argmin())])
    chain = []
    prims = []
    while u != -1:
        chain.append(int(state[u]))
        if parent[u] != -1:
            prims.append(int(eprim[u]))
        u = int(parent[u])
    return SearchResult(True, np.array(chain[::-1], dtype=np.int64),
                        np.array(prims[::-1], dtype=np.int64), best, any_arr, iterations,
                        n_nodes, seconds, tree_edges, pruned=n_pruned, evaluated=evaluated)


#: Flat (CSR) copies of a PrimitiveIndex for the compiled loop, by id (object kept).
_FLAT: list[tuple] = []
#: Samples per compiled call (the clock is read between calls and on improvements).
CHUNK = 1024


def flat_index(pb: Problem) -> tuple[np.ndarray, ...]:
    """The primitive index as CSR arrays (in_ptr, in_cost, in_sdelta, in_cdelta, in_prim,
    out_ptr, out_cost, out_sdelta, out_prim) for the compiled loop, kept for the last index."""
    idx = pb.index
    if _FLAT and _FLAT[0][0] is idx:
        return _FLAT[0][1]

    if idx.flat is not None:
        base = idx.flat
    else:
        def csr(parts: list[np.ndarray], dtype) -> np.ndarray:
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        def ptr(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate([[0], np.cumsum([a.size for a in parts])]).astype(np.int64)

        base = (ptr(idx.in_prim), csr(idx.in_cost, np.float64), csr(idx.in_sdelta, np.int64),
                csr(idx.in_cdelta, np.int64), csr(idx.in_prim, np.int64), ptr(idx.out_prim),
                csr(idx.out_cost, np.float64), csr(idx.out_sdelta, np.int64),
                csr(idx.out_prim, np.int64))
    flat = tuple(base)
    _FLAT.clear()
    _FLAT.append((idx, flat))
    return flat


def _compiled_tree(pb: Problem, nodes_max: int, n_goal: int, best: float, arrays: tuple
                   ) -> tkt.Tree:
    """``treekernel.Tree``: the node arrays given (``arrays``: node_of, state, cost,
    hnode, stamp, seen, goal_nodes), the links, the stamps per position and the scalars."""
    from hawheel_core.rrt import treekernel as tk

    node_of, state, cost, hnode, stamp, seen, goal_nodes = arrays
    links = [np.full(nodes_max, -1, dtype=np.int64) for _ in range(5)]
    parent, eprim, first_child, next_sib, prev_sib = links
    rewired_at = np.full(nodes_max, np.inf)
    ist = np.zeros(8, dtype=np.int64)
    ist[tk.N_NODES], ist[tk.TICK], ist[tk.N_GOAL] = 1, 1, n_goal
    ist[tk.D_N] = -1   # no radius yet
    fst = np.zeros(2)
    fst[tk.BEST] = best
    # one bit per lattice state: is it a tree node (small enough to stay in L1, so a
    # candidate edge is tested before the state -> node look-up)
    inbits = np.zeros((pb.lat.n_states + 63) // 64, dtype=np.int64)
    inbits[pb.start >> 6] |= np.int64(1) << np.int64(pb.start & 63)
    # per position: the newest change stamp of a node there (a look after it can skip
    # the position, and a sample with nothing newer within reach its whole scan)
    pstamp = np.zeros(pb.lat.n_pos, dtype=np.int64)
    nstamp = np.zeros(pb.lat.n_pos, dtype=np.int64)
    return tk.Tree(node_of, state, cost, hnode, stamp, seen, parent, eprim, first_child,
                   next_sib, prev_sib, rewired_at, goal_nodes, inbits, pstamp, nstamp, ist, fst)


def _compiled_pool(pb: Problem, prune: bool, pool: np.ndarray | None,
                   keys: np.ndarray | None, hgo: np.ndarray) -> tkt.Pool:
    """``treekernel.Pool``: per pool state (the informed set's order, or the free states
    when not pruning) the state, its bound g_lb + h, its h, its node (-1: none) and its
    last failed look, so that a sample reads a few contiguous arrays."""
    from hawheel_core.rrt import treekernel as tk

    if prune:
        pstate, pkey, phgo = pool, keys, hgo[pool]
    else:
        pstate = pb.free_states
        pkey = phgo = np.zeros(pstate.size)
    pnode = np.full(pstate.size, -1, dtype=np.int64)
    psseen = np.full(pstate.size, -1, dtype=np.int64)
    pnode[pool_index(pstate, np.array([pb.start]))] = 0
    return tk.Pool(pstate, pkey, phgo, pnode, psseen)


def _compiled_edge_cache(em: EdgeModel) -> tkt.EdgeCache:
    """``treekernel.EdgeCache`` of the edge model: dense (0), hashed (1) or none (2)."""
    from hawheel_core.rrt import treekernel as tk
    from hawheel_core.rrt.edges import HASH_BITS

    if em.cache is not None:
        kind, cache, hkeys, hvals = 0, em.cache, np.zeros(1, np.int32), np.zeros(1, np.float32)
    elif em.hkeys is not None and em.hvals is not None:
        kind, cache, hkeys, hvals = 1, np.zeros(1, np.float32), em.hkeys, em.hvals
    else:
        kind, cache, hkeys, hvals = 2, np.zeros(1, np.float32), np.zeros(1, np.int32), \
            np.zeros(1, np.float32)
    return tk.EdgeCache(kind, em.n, em.w_p, cache, hkeys, hvals, 64 - HASH_BITS)


def _compiled_scratch(gmax: int, nodes_max: int) -> tkt.Scratch:
    """``treekernel.Scratch``: candidate and rewire buffers of ``gmax``, the subtree
    stack, the anytime records of one chunk."""
    from hawheel_core.rrt import treekernel as tk

    i64 = [np.zeros(gmax, dtype=np.int64) for _ in range(4)]
    cand, cnode, rt, rk = i64
    return tk.Scratch(cand, cnode, np.zeros(gmax), rt, rk, np.zeros(gmax),
                      np.zeros(gmax, dtype=np.bool_), np.zeros(nodes_max, dtype=np.int64),
                      np.zeros(CHUNK, dtype=np.int64), np.zeros(CHUNK))


def _rrt_compiled(pb: Problem, t: _PyTree, n_iter: int, rng: np.random.Generator,
                  opts: RunOptions, informed: Informed) -> SearchResult:
    """``rrt_star``'s loop in ``treekernel.run_chunk`` (block sampling and the clock in
    Python, exactly as the Python loop draws them)."""
    from hawheel_core.rrt import treekernel as tk

    em, nodes_max, anytime = pb.edges, t.nodes_max, t.anytime
    flat = flat_index(pb)
    gmax = int(max(np.diff(flat[0]).max(initial=0), np.diff(flat[5]).max(initial=0), 1))
    tree = _compiled_tree(pb, nodes_max, t.n_goal, t.best,
                          (t.node_of, t.state, t.cost, t.hnode, t.stamp, t.seen, t.goal_nodes))
    pool_t = _compiled_pool(pb, opts.prune, informed.pool, informed.keys, t.hgo)
    tb = pb.table
    reach = int(max(np.abs(tb.dx).max(initial=0), np.abs(tb.dy).max(initial=0)))
    in_dpos = (tb.dy.astype(np.int64) * pb.lat.px + tb.dx.astype(np.int64)).astype(np.int32)[
        flat[4]]
    lists = tk.Lists(*flat, in_dpos, em.prim_cost)
    dtab = np.array([cost_radius(k, t.gam) for k in range(nodes_max + 1)])
    space = tk.Space(pb.lat.hs, pb.lat.px, reach, opts.prune, nodes_max, t.gnear, t.hnear,
                     np.ascontiguousarray(pb.goal, dtype=np.bool_), dtab)
    kernel = (tree, pool_t, lists, space, _compiled_edge_cache(em),
              _compiled_scratch(gmax, nodes_max), em.kern)
    goal_at = pool_index(pool_t.state, pb.goal_states) if opts.goal_bias > 0.0 else None
    it = _run_blocks(pb, n_iter, rng, opts, informed, goal_at, kernel, anytime)
    ist, fst = tree.ist, tree.fst
    em.n_evaluated += int(ist[tk.EVALS])
    iterations = min(it, n_iter)
    if opts.progress is not None:
        opts.progress(1.0)
    seconds = time.perf_counter() - informed.t_start
    n_nodes, n_goal, n_pruned = int(ist[tk.N_NODES]), int(ist[tk.N_GOAL]), int(ist[tk.N_PRUNED])
    return _result(t.state, tree.parent, tree.eprim, t.cost, t.goal_nodes, n_nodes, n_goal,
                   float(fst[tk.BEST]), anytime, iterations, seconds, n_pruned,
                   em.n_evaluated - informed.ev0)


def _run_blocks(pb: Problem, n_iter: int, rng: np.random.Generator, opts: RunOptions,
                informed: Informed, goal_at: np.ndarray | None, kernel: tuple,
                anytime: list) -> int:
    """Sample blocks of 1024 from the informed prefix (as the Python loop draws them),
    run them through ``treekernel.run_chunk`` per ``CHUNK`` and date the improvements
    by the clock around each chunk; the iterations done."""
    from hawheel_core.rrt import treekernel as tk

    goal_bias, time_limit, progress, _ = opts
    keys, t_start = informed.keys, informed.t_start
    tree, pool_t, _, _, _, scratch, _ = kernel
    ist, fst, pstate = tree.ist, tree.fst, pool_t.state
    block = 1024
    it = 0
    while it < n_iter:
        if time_limit is not None and time.perf_counter() - t_start > time_limit:
            break
        if progress is not None:
            progress(it / n_iter)
        n_pool = informed_size(keys, sampling_limit(keys, float(fst[tk.BEST]), it // block)) \
            if keys is not None else 0
        if keys is not None and n_pool == 0:
            break
        samples = sample_indices(pb, rng, block, goal_bias, pstate,
                                 n_pool if keys is not None else pstate.size, goal_at)
        end = min(block, n_iter - it)
        for b0 in range(0, end, CHUNK):
            ist[tk.N_ANY] = 0
            b1 = min(b0 + CHUNK, end)
            c0 = time.perf_counter()
            tk.run_chunk(it, b0, b1, samples, *kernel)
            c1 = time.perf_counter()
            for a in range(int(ist[tk.N_ANY])):  # dated within the chunk by iteration
                frac = (int(scratch.any_it[a]) - it - b0) / (b1 - b0)
                anytime.append((int(scratch.any_it[a]), c0 - t_start + frac * (c1 - c0),
                                float(scratch.any_c[a])))
        it += end
    return it
