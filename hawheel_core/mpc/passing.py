"""Passing side as a decision: one QP per side combination (issue 15, beyond the thesis).

After T-MPC (de Groot et al., IEEE T-RO 2024): homotopy-distinct guidance fixes the
linearisation of the collision rows; the candidates are solved side by side and the
best feasible one runs, preferring the one run before. Threats: the ``passing_people``
nearest people whose predicted box the previous plan comes within ``passing_range`` of,
unless a wall keeps them apart (:func:`walled_off`). Side rows: in the frame of the
relative motion the previous plan is moved to the chosen side (a guide); each step's row
is the box's tangent facing the guide, moved in by the footprint's swept support and the
prediction's growth, ``personal_gap`` ramped in as soft tightening (:func:`soft_gaps`);
only where the chair fits beside the person (:func:`open_sides`). Candidates: every side
combination (2^K QPs) and *wait*; score = the QP's cost with the true reference plus the
personal-space cost; the committed combination is kept unless infeasible or beaten by
the hysteresis margin. Rows and scores in full: ``docs/internals.md`` (Passing sides).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hawheel_core import geometry
from hawheel_core.mpc import footprint as fp
from hawheel_core.params import PERSONAL_M

LEFT, RIGHT = 1, -1
#: A person at least this fast [m/s] is walking: their box grows over the horizon and the
#: footprint prefers ``personal_gap``; a standing one keeps a fixed box and at most
#: ``STANDING_GAP_M`` [m] (CrowdNav's discomfort distance).
WALKING_MPS = 0.3
STANDING_GAP_M = 0.2
#: Most people [-] a threat's group takes in besides the threat (``people_groups``);
#: walkers whose velocities differ by less than GROUP_SPEED_MPS [m/s] walk together.
GROUP_MAX = 4
GROUP_SPEED_MPS = 0.3
#: Label of the wait candidate in :attr:`Decision.sides`.
WAIT = 0
#: Share of the new relative-motion frame taken per step (``smooth_frame``), (0, 1]; 1: the
#: raw frame.
FRAME_BLEND = 0.3
#: Below this relative speed [m/s] the frame is not the relative motion
#: (``relative_frame``); P's aim must be farther than AIM_MIN_M [m] to give it.
FRAME_MIN_MPS = 0.1
AIM_MIN_M = 0.1
#: A person out of the threats for more than this many steps [-] starts a new stint
#: (``stint_age``; ``mpc.threat_gap_ramp``), 0 .. 25.
STINT_GAP_STEPS = 5
#: Room [m] a committed side may lose before :func:`open_sides` closes it, 0 .. 0.5.
OPEN_HYSTERESIS_M = 0.3


@dataclass
class PassingState:
    """Committed passing sides (the controller workspace keeps one)."""

    side: dict = field(default_factory=dict)
    """Person (their key, ``mpc.person_memory``: id or row) -> side (+1 left, -1 right,
    in the relative-motion frame)."""
    since: dict = field(default_factory=dict)
    """Person -> controller step at which the side was last changed."""
    frame: dict = field(default_factory=dict)
    """Person -> their low-passed relative-motion frame ``e_l`` (2,) (``smooth_frame``)."""
    stint: dict = field(default_factory=dict)
    """Person -> (first, last) controller step of their current stint among the
    threats (``mpc.threat_gap_ramp``)."""
    threat_step: dict = field(default_factory=dict)
    """Person -> controller step at which they were last among the nearest threats
    (``mpc.passing_keep``)."""
    waiting: bool = False
    """The last executed candidate was *wait*."""
    turn_wait: int = 0
    """Steps in a row *wait* stood in for a turn on the spot (``mpc.wait_not_turn``)."""
    warm: dict = field(default_factory=dict)
    """(people, sides) -> (x, y) of that candidate's last solution (its warm start)."""
    evade: object = None
    """The last step's ``mpc.evade.Evasion`` (None: the QP's plan was executed)."""
    evade_hold: int | None = None
    """The evasion sample chosen at the last evasion (kept within ``evade.HOLD``)."""
    guide: object = None
    """The last step's ``mpc.guide.Guide`` (None: not consulted)."""
    guide_until: int = -1
    """Controller step up to which the guide stays on after the last threat."""
    lane: object = None
    """The held ``mpc.lane.Lane`` manoeuvre (None: none)."""
    external: object = None
    """A ``mpc.guide.Guide`` given from outside for the next step only (``oracle.guided``:
    the search chair's motion), used in place of the guide's own search."""
    u_anchor: object = None
    """u(0)'s anchor (2,) [m/s] for ``mpc.chair_jerk_weight`` given from outside for the
    next step only (``oracle.guided``), in place of ``mpc.shaper.anchor``."""
    anchor_scale: float = 1.0
    """The share [0, 1] of ``mpc.chair_jerk_weight`` in this and later steps' cost, set
    from outside (``oracle.guided``: the search's anchor faded in and out)."""


@dataclass(frozen=True)
class Decision:
    """The executed candidate of one step."""

    people: tuple[int, ...]
    """The people with a decided side, by their memory key (``mpc.person_memory``: their
    id, ``mpc.identity``, or their row)."""
    sides: tuple[int, ...]
    """Their sides (+1 / -1)."""
    wait: bool
    """The *wait* candidate was executed."""
    scores: tuple[float, ...]
    """Scores of all candidates solved (inf: unusable)."""
    n_qp: int
    """QPs solved this step."""


@functools.lru_cache(maxsize=8)
def _entry_index(horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Row step (0-based) and axis of each of a slot's N (N + 1) position-row entries
    (``QpStructure``'s order: row i = 1..N holds u(0..i-1), two axes each)."""
    steps, axes = [], []
    for i in range(1, horizon + 1):
        steps.append(np.full(2 * i, i - 1))
        axes.append(np.tile(np.arange(2), i))
    out = (np.concatenate(steps), np.concatenate(axes))
    for a in out:
        a.setflags(write=False)
    return out


def write_slot_rows(values: np.ndarray, ubound: np.ndarray, o_spos: int, o_e: int,
                    slot: int, horizon: int, tau: float, xi0: np.ndarray, h: np.ndarray,
                    lim: np.ndarray, soft: np.ndarray) -> None:
    """Position rows i = 1..N of one slot into the QP's ``values`` / ``ubound``
    (``QpStructure.set_position_rows`` for a single slot): unit normals ``h`` (N, 2),
    limits ``lim`` (N,) [m] (after the hard moves), soft tightening ``soft`` (N,) [m]."""
    N = horizon
    step, axis = _entry_index(N)
    base = slot * N * (N + 1)
    values[base:base + N * (N + 1)] = tau * h[step, axis]
    values[o_spos + slot * N:o_spos + (slot + 1) * N] = -soft
    values[o_e + slot * N:o_e + (slot + 1) * N] = -1.0
    ubound[slot * N:(slot + 1) * N] = lim - soft - h @ xi0


def gap_slack_price(s_p: float, gap_weight: float) -> float:
    """Price of a passing slot's position slack (the share of its soft gap given back,
    ``[0, 1]``): ``gap_weight`` (``mpc.personal_gap_weight``), i.e. a share f costs
    ``gap_weight f^2``; at or above the thesis's ``s_p`` it is ``s_p``."""
    return gap_weight if 0.0 < gap_weight < s_p else s_p


def relative_frame(centre: np.ndarray, vel: np.ndarray, rvel: np.ndarray,
                   xi0: np.ndarray, aim: np.ndarray | None = None) -> np.ndarray:
    """Unit ``e_l`` (2,): the chair's mean predicted velocity minus the person's; when
    that is under ``FRAME_MIN_MPS`` the way P is asked to go, P -> ``aim`` (2,) [m] (given
    for a standing person: a slow chair beside them), or else the line of sight P ->
    person.

    A slow chair's own motion is no frame: turning on the spot or backing off, its
    predicted velocity swings or reverses, and with it the meaning of a committed side
    (the chair dithered for seconds before people standing across the way)."""
    rel = rvel[1:].mean(axis=0) - vel
    n = math.hypot(rel[0], rel[1])
    if n < FRAME_MIN_MPS:
        to_aim = None if aim is None else np.asarray(aim, float) - xi0
        if to_aim is not None and math.hypot(to_aim[0], to_aim[1]) > AIM_MIN_M:
            rel = to_aim
        else:
            rel = centre[0] - xi0
        n = max(math.hypot(rel[0], rel[1]), 1e-9)
    return rel / n


def smooth_frame(state: PassingState, key: int, e_l: np.ndarray) -> np.ndarray:
    """Person ``key``'s frame for this step from the raw ``e_l`` (2,) of
    :func:`relative_frame`: low-passed, ``FRAME_BLEND`` of the new one per step (a turn
    of more than 90 degrees is taken as it is).

    The raw frame follows the previous plan's mean velocity, so with a walker keeping
    pace with the chair (a small relative velocity) it swings with the candidate
    executed last; the open sides and the executed candidate then alternate step by
    step, and the chair's speed with them."""
    e_l = np.asarray(e_l, float)
    prev = state.frame.get(key)
    if prev is not None and float(prev @ e_l) >= 0.0:
        m = prev + FRAME_BLEND * (e_l - prev)
        n = math.hypot(m[0], m[1])
        e_l = m / n if n > 1e-9 else e_l
    state.frame[key] = e_l.copy()
    return e_l


def natural_group_side(centres: np.ndarray, robot: np.ndarray, e_l: np.ndarray) -> int:
    """The side the previous plan passes a group on with the least way round: its
    lateral offsets ``d`` (left positive) at each member's closest approach, centres
    (K, N+1, 2); left past every member is short by ``-min d``, right by ``max d``, so
    left when the plan is left of the group's lateral midpoint (one person: left of
    them by more than 0.05 m); right on a tie."""
    d = np.empty(len(centres))
    for m, centre in enumerate(centres):
        r = robot - centre
        i = int(np.argmin(np.hypot(r[:, 0], r[:, 1])))
        d[m] = -e_l[1] * r[i, 0] + e_l[0] * r[i, 1]
    return LEFT if (d.min() + d.max()) / 2.0 > 0.05 else RIGHT


def side_rows(centre: np.ndarray, offsets: np.ndarray, robot: np.ndarray, e_l: np.ndarray,
              side: int, clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows (module docstring) before the hard moves: unit ``h`` (N+1, 2), ``l`` (N+1,)
    [m] for the box ``offsets`` (V, 2) at ``centre`` (N+1, 2), passed on ``side``."""
    e_n = side * np.array([-e_l[1], e_l[0]])
    r = robot - centre
    s = r @ e_l
    d = np.maximum(r @ e_n, clearance)
    g = centre + s[:, None] * e_l[None, :] + d[:, None] * e_n[None, :]
    h = centre - g
    h /= np.hypot(h[:, 0], h[:, 1])[:, None]
    lim = np.einsum("ik,ik->i", h, centre) + (h @ offsets.T).min(axis=1)
    return h, lim


def soft_gaps(gap: float, ramp: float, horizon: int, tau: float) -> np.ndarray:
    """The soft gaps (N,) [m] of rows 1..N: ``gap`` ramped in linearly over ``ramp`` [s]
    (``gap min(1, k tau / ramp)``; ``ramp`` 0: ``gap`` at every step)."""
    if ramp <= 0.0:
        return np.full(horizon, float(gap))
    return gap * np.minimum(1.0, tau * np.arange(1, horizon + 1) / ramp)


def hard_moves(h: np.ndarray, lim: np.ndarray, xi0: np.ndarray, lo: np.ndarray,
               hi: np.ndarray, corners: np.ndarray, reach: np.ndarray, growth: np.ndarray,
               soft_gap: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Limits (N+1,) moved in by the footprint's swept support plus the prediction's
    ``growth`` (N+1,) [m], capped at P's step-0 clearance plus ``reach``
    (``mpc.footprint``), and the soft tightening (N,) of rows 1..N: ``soft_gap`` [m]
    (a number or per row, :func:`soft_gaps`) beyond the hard row, the gap the footprint
    prefers to keep from the box."""
    sigma = fp.support(h[None], lo, hi, corners)[0]
    clear0 = max(float(lim[0] - h[0] @ xi0), 0.0)
    lim = lim - np.minimum(sigma + growth, clear0 + reach)
    return lim, np.broadcast_to(np.asarray(soft_gap, float), (len(lim) - 1,)).copy()


def open_sides(centre: np.ndarray, e_l: np.ndarray, segs: np.ndarray, need: float,
               room: float, keep: int | None = None) -> list[int]:
    """The sides (+1 / -1) on which the chair fits beside the person: the point ``need``
    [m] to that side of the person's predicted centre (N+1, 2), at the first and last
    step, is at least ``room`` [m] from every wall segment ``segs`` (W, 2, 2). A side
    that does not fit is left to the controller's own rows (a narrow passage). The
    committed side ``keep`` stays open down to ``room - OPEN_HYSTERESIS_M``: the test is
    sensitive to the frame, and a person beside a wall at the limit would open and close
    it step by step (the executed candidate, and the chair's speed, alternating)."""
    if not len(segs):
        return [LEFT, RIGHT]
    out = []
    ends = centre[[0, -1]]
    for side in (LEFT, RIGHT):
        e_n = side * np.array([-e_l[1], e_l[0]])
        q = ends + need * e_n[None, :]
        d = geometry.distance_point_segment(q[:, None, :], segs[None, :, 0], segs[None, :, 1])
        if d.min() >= room - (OPEN_HYSTERESIS_M if side == keep else 0.0):
            out.append(side)
    return out


def walled_off(centre: np.ndarray, robot: np.ndarray, segs: np.ndarray) -> bool:
    """Is the person at ``centre`` (N+1, 2) walled off from the plan ``robot`` (N+1, 2):
    a wall edge of ``segs`` (W, 2, 2) cuts their line of sight at step 0 and its line
    keeps the two on opposite sides at every step? Such a person is not passed on a side
    (the wall keeps them apart; the open-side test would leave only the person's own
    side, beyond the wall, and its rows hold the chair back at the walker's pace)."""
    if not len(segs):
        return False
    a, e = segs[:, 0], segs[:, 1] - segs[:, 0]

    def side(pts: np.ndarray) -> np.ndarray:  # (W, n) cross products: which side of each line
        return e[:, :1] * (pts[None, :, 1] - a[:, None, 1]) - e[:, 1:] * (
            pts[None, :, 0] - a[:, None, 0])

    s_r, s_c = side(robot), side(centre)
    apart = ((s_r > 0).all(1) & (s_c < 0).all(1)) | ((s_r < 0).all(1) & (s_c > 0).all(1))
    if not apart.any():
        return False
    d = centre[0] - robot[0]  # the line of sight at step 0 meets the edge itself
    ends = segs[apart] - robot[0]
    o = d[0] * ends[:, :, 1] - d[1] * ends[:, :, 0]
    return bool((o[:, 0] * o[:, 1] <= 0.0).any())


def threats(centre: np.ndarray, radius: float, robot: np.ndarray, half_width: float,
            passing_range: float, k: int) -> np.ndarray:
    """Indices (<= k) of the slots (S, N+1, 2 ``centre``) whose box comes within
    ``passing_range`` of the plan ``robot`` (N+1, 2), nearest first."""
    if k <= 0 or not len(centre):
        return np.zeros(0, dtype=int)
    gap = np.hypot(*(robot[None] - centre).transpose(2, 0, 1)).min(axis=1) - radius - half_width
    idx = np.flatnonzero(gap < passing_range)
    return idx[np.argsort(gap[idx], kind="stable")[:k]]


def people_groups(centre0: np.ndarray, velocity: np.ndarray, threats: np.ndarray,
                  radius: float, gap: float, passable: Callable[[int], bool]
                  ) -> list[list[int]]:
    """Each threat's group (indices into the people ``centre0`` (M, 2) [m] now,
    ``velocity`` (M, 2) [m/s]): itself first, then the people linked to it through boxes
    (circumradius ``radius`` [m]) nearer each other than ``gap`` [m], nearest link first,
    at most ``GROUP_MAX`` more, each ``passable``: with a standing threat the standing
    people, with a walking one the walkers within ``GROUP_SPEED_MPS`` of its velocity
    (walking together). A person is in one group only, the first (nearest) threat's that
    reaches them, so a threat in a nearer threat's group has none of its own."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    link = 2.0 * radius + gap
    taken: set[int] = set()
    out = []
    for t in threats.tolist():
        if t in taken:  # a threat inside a nearer threat's group is passed with it
            continue
        taken.add(t)
        group = [t]
        frontier = [t] if gap > 0.0 else []
        while frontier and len(group) <= GROUP_MAX:
            d = np.hypot(*(centre0 - centre0[frontier.pop(0)]).T)
            for j in np.argsort(d, kind="stable").tolist():
                if d[j] >= link or len(group) > GROUP_MAX:
                    break
                if j not in taken and _together(velocity, speed, t, j) and passable(j):
                    taken.add(j)
                    group.append(j)
                    frontier.append(j)
        out.append(group)
    return out


def _together(velocity: np.ndarray, speed: np.ndarray, t: int, j: int) -> bool:
    """Does person ``j`` move as threat ``t`` does: both standing, or both walking within
    ``GROUP_SPEED_MPS`` of each other's velocity?"""
    if speed[t] < WALKING_MPS:
        return bool(speed[j] < WALKING_MPS)
    dv = velocity[j] - velocity[t]
    return bool(speed[j] >= WALKING_MPS and math.hypot(dv[0], dv[1]) < GROUP_SPEED_MPS)


def unit_combinations(units: list[list[int]], k: int) -> list[tuple[int, ...]]:
    """Side tuples (length ``k``) over the positions of ``units`` (lists of positions
    0..k-1, together a partition): every member of a unit takes its side (2^len(units))."""
    out = []
    for sides in combinations(len(units)):
        combo = [0] * k
        for unit, side in zip(units, sides, strict=True):
            for j in unit:
                combo[j] = side
        out.append(tuple(combo))
    return out


def proxemic_cost(pred: np.ndarray, centres: np.ndarray, reach: float) -> float:
    """``sum max(0, PERSONAL_M - gap)^2`` over steps 1..N and people: ``pred`` (N+1, 2)
    P positions, ``centres`` (m, N+1, 2), gap = distance - ``reach`` [m]."""
    if not len(centres):
        return 0.0
    gap = np.hypot(*(pred[None, 1:] - centres[:, 1:]).transpose(2, 0, 1)) - reach
    return float(np.sum(np.maximum(PERSONAL_M - gap, 0.0) ** 2))


def choose(scores: list[float], feasible: list[bool], committed: int | None,
           hysteresis: float, hysteresis_abs: float) -> int:
    """Index of the candidate to execute (module docstring): the committed one unless
    it is infeasible or a feasible one beats it by the margin; else the best feasible;
    with none feasible the committed one unless another scores lower by the margin."""
    best_f = [i for i in range(len(scores)) if feasible[i]]
    if not best_f:
        return choose(scores, [True] * len(scores), committed, hysteresis, hysteresis_abs)
    best = min(best_f, key=lambda i: scores[i])
    if committed is None or not feasible[committed]:
        return best
    margin = hysteresis * abs(scores[committed]) + hysteresis_abs
    return best if scores[best] < scores[committed] - margin else committed


def stint_age(state: PassingState, ids: tuple[int, ...], step: int) -> list[int]:
    """Steps [-] each of ``ids`` has been a threat in their current stint, this
    controller ``step`` counted as 1 (``state.stint``, updated; a stint survives a gap
    of up to ``STINT_GAP_STEPS``)."""
    ages = []
    for i in ids:
        first, last = state.stint.get(i, (step, step))
        if step - last > STINT_GAP_STEPS:
            first = step
        state.stint[i] = (first, step)
        ages.append(step - first + 1)
    return ages


def combinations(k: int) -> list[tuple[int, ...]]:
    """Side tuples of k people (2^k)."""
    return list(itertools.product((LEFT, RIGHT), repeat=k))
