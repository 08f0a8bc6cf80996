"""The frozen record of one closed-loop run, which the workbench only renders.

Arrays are indexed by controller step k = 0..K-1 (time ``t[k]``), pedestrians by
j = 0..J-1 in the order of ``ped_ids``. The simulator (``sim.py``) is the only
producer; metrics (``metrics.py``) and the workbench are consumers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import numpy as np


class StepStatus(IntEnum):
    """Outcome of one controller step (the MPC's status codes; baselines report OK)."""

    OK = 0
    SLACK = 1
    """The soft position constraints' slack was used."""
    VIOLATION = 2
    """The last-resort L1 slack was needed: a position constraint was violated."""
    FAILED = 3
    """The solver failed; the chair brakes."""
    TURNING = 4
    """Turning on the spot to the final heading."""
    DONE = 5
    """Goal (and final heading) reached."""

    @property
    def infeasible(self) -> bool:
        """The thesis's problem had no solution this step (violation or failure)."""
        return self in (StepStatus.VIOLATION, StepStatus.FAILED)


class ContactKind(StrEnum):
    """What the footprint touched."""

    PEDESTRIAN = "pedestrian"
    OBSTACLE = "obstacle"
    WALL = "wall"


class Fault(StrEnum):
    """Who ran into whom (issue 14; ``collision.fault_of``): the chair moving towards the
    other one, and whether it could have known of them in time (passive safety)."""

    AT_FAULT = "at_fault"
    """The chair's velocity at its nearest footprint point, along the line to the other
    one, exceeded ``collision.FAULT_SPEED``, and the other one had been in the world at
    least the chair's stopping time (``collision.stopping_time``)."""
    UNSEEN = "unseen"
    """The chair moved towards the other one, but they appeared in the world less than
    the chair's stopping time before the contact (a replayed track that begins beside
    the chair): no controller could have stopped in time."""
    STRUCK = "struck"
    """The chair was at rest or moving away: the other one ran into it."""


@dataclass(frozen=True)
class Contact:
    """The start of one contact of the footprint with a body, obstacle or wall."""

    t: float
    """Time [s] of the sub-step at which the contact began."""
    kind: ContactKind
    index: int
    """Index of the pedestrian (``Trace.ped_ids``), obstacle or wall polygon."""
    name: str
    """Pedestrian id, or ``obstacle i`` / ``wall i``."""
    fault: Fault
    chair_speed: float
    """Chair's speed towards the other one [m/s] (negative: moving away)."""
    other_speed: float
    """The other one's speed towards the chair [m/s] (0 for walls and obstacles)."""
    present_s: float = math.inf
    """How long [s] the other one had been in the world at the contact (inf: since the
    run began, and for walls and obstacles)."""

    def record(self) -> dict[str, object]:
        """The contact as a JSON object (``present_s`` None: in the world from the start)."""
        return {"t": round(self.t, 6), "kind": self.kind.value, "with": self.name,
                "label": self.fault.value, "chair_speed": round(self.chair_speed, 4),
                "other_speed": round(self.other_speed, 4),
                "present_s": round(self.present_s, 4) if math.isfinite(self.present_s)
                else None}


class EventKind(StrEnum):
    """Kinds of notable events of a run."""

    CONTACT = "contact"
    WAYPOINT = "waypoint"
    GOAL = "goal"
    INFEASIBLE = "infeasible"
    STOPPED = "stopped"
    NOTE = "note"


@dataclass(frozen=True)
class Event:
    """A notable event; ``t, text = event`` unpacks it for display."""

    t: float
    """Time [s]."""
    kind: EventKind
    detail: str = ""
    """What, for display (waypoint number, status name, note text)."""
    contact: Contact | None = None
    """The contact, for ``EventKind.CONTACT``."""

    @property
    def text(self) -> str:
        """One line for people to read."""
        if self.kind is EventKind.CONTACT and self.contact is not None:
            c = self.contact
            who = f"pedestrian {c.name}" if c.kind is ContactKind.PEDESTRIAN else c.name
            return f"collision with {who} ({c.fault.value.replace('_', ' ')})"
        if self.kind is EventKind.WAYPOINT:
            return f"waypoint {self.detail} reached"
        if self.kind is EventKind.GOAL:
            return "goal reached"
        if self.kind is EventKind.INFEASIBLE:
            return f"infeasible step: {self.detail}"
        if self.kind is EventKind.STOPPED:
            return "stopped on collision"
        return self.detail

    def __iter__(self):  # noqa: ANN204 - (t, text) for display loops
        return iter((self.t, self.text))

    def __getitem__(self, i: int) -> float | str:
        return (self.t, self.text)[i]


@dataclass(frozen=True)
class Plan:
    """A global plan and what the workbench shows of its search."""

    found: bool
    path: np.ndarray
    """Lattice states along the plan (m, 4): x [m], y [m], heading [rad], speed [m/s]."""
    samples: np.ndarray
    """Dense states along the plan (q, 5): t [s], x, y, heading, speed."""
    waypoints: np.ndarray
    """MPC waypoints (w, 3): x, y [m], heading [rad] (NaN where free)."""
    cost: float
    crowd_cost: float
    duration_s: float
    tree_segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    """Edges of the search tree as start/end points (e, 2, 2) [m] (chords of the primitives)."""
    anytime: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(iteration, seconds, best cost) rows of the anytime curve."""
    planner: str = "rrt"
    seconds: float = 0.0
    iterations: int = 0
    tree_nodes: int = 0


@dataclass(frozen=True)
class Trace:
    """A closed-loop run, step by step (fixed step order: sense, predict, plan,
    control, integrate, log)."""

    t: np.ndarray
    """Times (K,) [s]."""
    pose: np.ndarray
    """Chair pose (K, 3): x, y [m] of C, heading [rad]."""
    speed: np.ndarray
    """Applied longitudinal speed v (K,) [m/s]."""
    omega: np.ndarray
    """Applied angular speed w (K,) [rad/s]."""
    accel: np.ndarray
    """Longitudinal acceleration (K,) [m/s^2] (finite difference of ``speed``)."""
    u: np.ndarray
    """MPC command for P (K, 2) [m/s]."""
    predicted: np.ndarray
    """Predicted P positions of the MPC horizon (K, N+1, 2) [m]."""
    ped_ids: tuple[str, ...]
    ped_pos: np.ndarray
    """True pedestrian positions (K, J, 2) [m]; NaN where a replayed pedestrian is absent."""
    ped_vel: np.ndarray
    """True pedestrian velocities (K, J, 2) [m/s]."""
    waypoint_index: np.ndarray
    """Index of the waypoint being tracked (K,)."""
    status: np.ndarray
    """Per-step solver outcome codes (K,) int8: :class:`StepStatus` values."""
    solve_ms: np.ndarray
    """Full MPC step time (K,) [ms]: constraint building + update + solve."""
    waypoints: np.ndarray
    """Waypoints tracked (w, 3): x, y [m], heading [rad] (NaN where free)."""
    lidar_origin: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    """Per step the two units' positions (K, 2, 2) [m] (empty when lidar is off)."""
    lidar_hits: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 0, 2)))
    """Per step and unit the beam end points (K, 2, B, 2) [m], float32."""
    u_applied: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """P velocity of the applied (saturated) command (K, 2) [m/s]: as the MPC counts it
    (its workspace's ``u_last``), else T(theta_k) [v, w]."""
    acc_slack: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Largest acceleration slack |s_acc| the MPC used per step (K,) [m/s]; NaN if unknown."""
    guard: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    """What the MPC's footprint-sweep guard changed per step (K,) (``mpc.sweep.GUARD_NAMES``:
    0 nothing; baselines 0)."""
    track_ids: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))
    """Perceived (confirmed) track ids per step (K, M), -1 in unused columns (``sim.perception``;
    empty otherwise)."""
    track_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """Their estimated centres (K, M, 2) [m], NaN in unused columns."""
    track_vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    """Their estimated velocities (K, M, 2) [m/s]."""
    track_pos_cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2, 2)))
    """Their position covariances (K, M, 2, 2) [m^2]."""
    plan: Plan | None = None
    seed: int = 0
    reached: bool = False
    """All waypoints reached (and the final heading, if one was asked)."""
    events: tuple[Event, ...] = ()
    """Notable events in time order: contacts, waypoints, infeasible steps, goal reached."""
    contacts: tuple[Contact, ...] = ()
    """Every contact start (decided by ``collision.py`` at each sub-step), labelled."""
    chair: str = "mpc"
    """The chair policy that drove (``sim.CHAIRS``)."""

    @property
    def accel_p_cmd(self) -> np.ndarray:
        """P's command acceleration on its larger axis, signed (K,) [m/s^2]:
        ``(u_k - u_applied_{k-1}) / tau`` per axis (``u_applied_{-1}`` = the first applied
        command), the quantity ``mpc.a_max`` bounds (plus the slack ``|s_acc| / tau``) and
        ``metrics``' ``max_accel_cmd_axis_mps2`` / ``accel_violation_steps`` count."""
        u = np.asarray(self.u, dtype=float).reshape(-1, 2)
        ua = np.asarray(self.u_applied, dtype=float).reshape(-1, 2)
        if len(u) < 2 or len(ua) != len(u):
            return np.zeros(len(u))
        dt = np.maximum(np.diff(np.asarray(self.t, dtype=float)), 1e-9)
        a = (u[1:] - ua[:-1]) / dt[:, None]
        big = np.take_along_axis(a, np.argmax(np.abs(a), axis=1)[:, None], axis=1)[:, 0]
        return np.concatenate([[0.0], big])
