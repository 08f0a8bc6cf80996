"""Frozen parameter sets of the core, with the defaults of SPEC.md.

Each parameter is declared once, here: ``param(default, unit=..., ge=..., gt=...)`` gives
its default, unit and bounds, the docstring under it its meaning. Constructing a set
outside the bounds raises ValueError (``paramspec.ParamSet``); the scenario file's
pydantic models and JSON Schema are generated from these fields (``scenario.models``),
the YAML keys one to one. Units are SI; angles in radians.

Derived quantities (e.g. the terminal weight ``s`` of the MPC, the virtual box
radius ``R``) are properties, so a parameter set can never be inconsistent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from hawheel_core.paramspec import ParamSet, param

SpeedMode = Literal["polygon", "thesis"]
CrowdCostMode = Literal["exposure", "thesis"]
PlannerName = Literal["rrt", "lattice"]
Behaviour = Literal["constant", "social_force", "orca", "replay"]
ChairName = Literal["mpc", "orca", "sf", "straight"]
FootprintMode = Literal["point", "rectangle"]
PeopleFilter = Literal["reach", "range"]
EvadeMode = Literal["off", "violation", "always"]
GuideMode = Literal["off", "near", "search"]
PassingFrame = Literal["aim", "sight"]
PersonMemory = Literal["row", "id"]

#: Hall's proxemic zones [m] (SPEC section 1).
INTIMATE_M = 0.45
PERSONAL_M = 1.2
SOCIAL_M = 3.6
#: Radius of a pedestrian's body disc [m] (SPEC section 4; lidar and collisions).
BODY_RADIUS_M = 0.25


# --- limits: sizes that bound a scenario's time and memory (issue 21) -----------------------
# Far above any real use (the thesis scenarios use horizon 20, 16 sides); the bounds of the
# parameters below use them, ``scenario.models`` the rest (see scenarios/README.md "Limits").

MAX_HORIZON = 100
"""mpc.horizon [steps]: QP size grows linearly, the dense active-set solve cubically."""
MAX_POLYGON_SIDES = 64
"""mpc.speed_polygon_sides, mpc.ped_sides, map.obstacles[].n_sides [vertices]."""
MAX_POLYGONS = 10_000
"""map.walls, crowds [polygons] (and mpc.max_walls)."""
MAX_SUBSTEPS = 100
"""sim.substeps per controller step."""
MIN_TAU = 0.01
"""Lower bound of mpc.tau [s]."""
MAX_DURATION = 3_600.0
"""sim.duration [s] of simulated time."""
MAX_ITERATIONS = 100_000_000
"""global_planner.iterations (RRT* n_iter; the tree holds up to 2 n_iter nodes)."""
MAX_QP_ITERATIONS = 1_000_000
"""mpc.max_iter (QP solver iteration cap)."""


@dataclass(frozen=True)
class VehicleParams(ParamSet):
    """Differential-drive wheelchair (Degonda Twist T4 2x2 class)."""

    wheel_radius: float = param(0.16, unit="m", gt=0)
    """Drive wheel radius r [m]."""
    track: float = param(0.56, unit="m", gt=0)
    """Distance d between the drive wheels [m]."""
    length: float = param(1.05, unit="m", gt=0)
    """Footprint length along the heading [m]."""
    width: float = param(0.66, unit="m", gt=0)
    """Footprint width [m]."""
    footprint_offset: float = param(0.0, unit="m")
    """Footprint centre ahead of the odometric centre C along the heading [m]."""
    w_max: float = param(1.0, unit="rad/s", gt=0)
    """Angular speed limit [rad/s]."""
    wheel_speed_max: float = param(6.5, unit="rad/s", gt=0)
    """Drive wheel angular speed limit [rad/s] (|wR|, |wL|)."""

    @property
    def circumradius(self) -> float:
        """Radius [m] of the smallest disc about C that contains the footprint."""
        half_w = self.width / 2
        front = self.length / 2 + abs(self.footprint_offset)
        return math.hypot(front, half_w)


@dataclass(frozen=True)
class MpcParams(ParamSet):
    """The linear MPC of thesis chapter 4 (SPEC section 3)."""

    tau: float = param(0.2, unit="s", ge=MIN_TAU, le=10.0)
    """Controller sampling time [s]."""
    horizon: int = param(20, unit="steps", ge=2, le=MAX_HORIZON)
    """Prediction horizon N [steps]."""
    eps: float = param(0.2, unit="m", nonzero="T(theta, eps) is singular")
    """Feedback-linearisation offset of point P ahead of C [m]."""
    q: float = param(1.0, ge=0)
    """State weight (Q = q I)."""
    r: float = param(1.0, gt=0)
    """Input weight (R = r I)."""
    accel_weight: float = param(0.0, unit="1/(m/s^2)^2", ge=0, le=1e3)
    """Weight per step of P's commanded acceleration ``(u(i) - u(i-1)) / tau`` in the
    cost, ``u(-1)`` the last applied command (``mpc.problem``; beyond the thesis: a
    smoother ride); 0: the thesis's cost."""
    jerk_weight: float = param(0.3, unit="1/(m/s^3)^2", ge=0, le=1e3)
    """Weight per step of P's commanded jerk ``(u(i) - 2 u(i-1) + u(i-2)) / tau^2`` in
    the cost, ``u(-1)``, ``u(-2)`` the last two applied commands (``mpc.problem``;
    beyond the thesis: a smoother ride); 0: the thesis's cost."""
    chair_jerk_weight: float = param(0.0, unit="1/(m/s^3)^2", ge=0, le=1e3)
    """Weight of C's jerk in the executed step, ``|(u(0) - u_c) / tau^2|^2`` with u_c the
    command that continues C's own speed trend and lateral acceleration
    (``mpc.shaper``; beyond the thesis: P's jerk term lets the turn rate ramp, a steady
    lateral jerk of C); 0: off."""
    turn_rate_weight: float = param(0.0, unit="1/(m/s^3)^2", ge=0, le=1e3)
    """Weight per step of C's lateral jerk from its turn rate's change over the horizon,
    ``(v(k) (w(k) - w(k-1)) / tau)^2`` with ``w(k) = n' u(k) / eps`` at the previous plan's
    headings and speeds (re-linearised every step), ``w(-1)`` the executed turn rate
    (``mpc.turn_cost``; beyond the thesis: C's jerk from a swinging turn rate); 0: off."""
    horizon_jerk_weight: float = param(0.0, unit="1/(m/s^3)^2", ge=0, le=1e3)
    """Weight per step of C's planar jerk over the horizon, ``|(V(k) - 2 V(k-1) + V(k-2))
    / tau^2|^2`` with C's velocity ``V(k) = e e' u(k)`` linearised about the previous plan
    (its headings through the turn rates; re-linearised every step), ``V(-1)``, ``V(-2)``
    the last two executed (``mpc.turn_cost.chair_jerk_cost``; beyond the thesis: the jerk
    the ride is judged by, which P's jerk term misses); 0: off."""
    horizon_jerk_fade: float = param(0.0, unit="s", ge=0, le=10)
    """Time to contact [s] below which ``horizon_jerk_weight`` fades linearly to 0: the
    weight times ``min(1, t_c / horizon_jerk_fade)``, ``t_c`` the soonest contact of a
    person's body with the chair's circumradius disc about C at constant velocities;
    off below C's speed ``turn_cost.FADE_MPS`` (``mpc.turn_cost.jerk_fade``: the ride
    smooth, the reaction to a walker who keeps coming and a chair at rest not held to
    the motion it had); 0: the whole weight always."""
    n_aux: float = param(2.0, gt=0.5)
    """Auxiliary law gain k = -1/(n tau); sets the terminal weight s."""
    v_max: float = param(0.7, unit="m/s", gt=0, le=3.0)
    """Speed limit of P [m/s]; in (0, 3]."""
    a_max: float = param(0.35, unit="m/s^2", gt=0, le=3.0)
    """Acceleration limit [m/s^2], in (0, 3]; dv_max = a_max tau per step and axis."""
    speed_mode: SpeedMode = "polygon"
    """``polygon``: inscribed regular polygon of the speed disc; ``thesis``: ch. 4.4.2."""
    speed_polygon_sides: int = param(16, ge=3, le=MAX_POLYGON_SIDES)
    """Sides of the inscribed speed polygon (``polygon`` mode)."""
    soft_position: bool = True
    """Use the position slack s_pos with the tightening dl (thesis 4.5.2)."""
    dl_sl: float = param(0.5, unit="m", ge=0)
    """Tightening of the position constraints [m] (dl = dl_sl |h|)."""
    s_p: float = param(1e4, gt=0)
    """Weight of the position slack."""
    s_a: float = param(1e4, gt=0)
    """Weight of the acceleration slack."""
    dv_sl_max: float = param(0.07, unit="m/s", ge=0)
    """Upper bound of the acceleration slack [m/s per step]."""
    first_slack_weight: float = param(0.0, unit="1/(m/s)", ge=0)
    """Linear weight [1/(m/s)] of the executed step's own acceleration slack at full
    speed (beyond the thesis: a smoother ride). The rows of u(0) take a slack of their
    own, bounded by ``dv_sl_max`` and priced ``first_slack_weight min(1, |v| / v_max)^2 s
    + s_a s^2`` (v: C's last forward speed), so the executed command exceeds ``dv_max``
    only where the position rows are worth it; the later steps keep the shared slack
    (``mpc.problem``). 0: one slack for the whole horizon (the thesis)."""
    l1_weight: float = param(1e5, unit="1/m", gt=0)
    """Weight [1/m] of the last-resort exact-penalty slack on the position rows."""
    ped_side: float = param(0.5, unit="m", gt=0)
    """Side of a pedestrian's virtual box [m] (R = side / (2 sin(pi/n)))."""
    ped_sides: int = param(4, ge=3, le=MAX_POLYGON_SIDES)
    """Vertices of a pedestrian's virtual box."""
    v_still: float = param(0.05, unit="m/s", ge=0)
    """Below this speed [m/s] a virtual box faces the robot."""
    wall_range: float = param(4.0, unit="m", gt=0)
    """Walls farther than this from the robot [m] are left out of the QP."""
    max_walls: int = param(16, ge=0, le=MAX_POLYGONS)
    """At most this many convex wall pieces enter the QP: all within ``wall_range`` while
    they fit, else those P sees first (``wall_select``). Drawn maps have at most 5 in
    range; a traced ROS map has hundreds (box outlines, speckles)."""
    wall_margin: float = param(0.4, unit="m", ge=0)
    """Hard tightening of wall half-planes [m] (margin |h|): P keeps this far from walls,
    so the chair's side (half width 0.33 m) stays off them (capped at P's current
    clearance, so a start closer than this is not infeasible). With ``footprint:
    rectangle`` a wall row moves in by the larger of this and the footprint's support."""
    ped_margin: float = param(0.0, unit="m", ge=0)
    """Added to a pedestrian virtual box's circumradius in the MPC's hard constraint [m]
    (the soft tightening shrinks by the apothem growth, so the preferred distance stays
    dl). Off by default: measured 0.2 m raises the body clearance of 6.1.3 from 0.18 to
    0.24 m but makes 6.1.5b exceed the acceleration bound (0.91 m/s^2)."""
    footprint: FootprintMode = "rectangle"
    """What the position rows keep out of obstacles: ``rectangle`` the chair's footprint
    (``VehicleParams`` length, width, footprint_offset; each row's limit moves in by the
    footprint's support beyond P at the heading the previous prediction gives, swept over
    the step, ``mpc.footprint``; the collision-cone test and edge choice see the chair's
    length and width, ``mpc.constraints``); ``point`` only P (the thesis; the footprint
    then relies on ``wall_margin`` and ``ped_margin``). Same number of QP rows."""
    side_rows: bool = True
    """With ``footprint: rectangle``: when the controller's own rows need the exact
    penalty (status ``violation``), the same QP once more with *lane lines* (a point
    obstacle's row becomes the line parallel to the relative motion through its extreme
    point where the predicted footprint crosses that one less; beside a box, past its
    lateral vertex, the face's line cuts the chair's rear: ``footprint.lane_rows``), and
    the one with the smaller penalty is kept. False: the thesis's rows only."""
    turn_row: bool = True
    """Beyond the thesis: the executed step keeps C's turn-rate limit in the QP, ``|n'
    u(0)| <= |eps| w_max`` (n the heading's normal; ``constraints.turn_row``), so the
    command needs no saturation, which scales v down with w (C's speed dips, jerk).
    False: the thesis's rows (the loop saturates)."""
    reverse_speed: float = param(0.1, unit="m/s", ge=0)
    """P's velocity along the current heading is at least -reverse_speed [m/s] (inf: no
    bound, the thesis). Reversing P with a sideways part spins the chair round."""
    forward_row: bool = False
    """Beyond the thesis (``polygon`` mode, finite ``reverse_speed``): the speed polygon's
    faces are at ``v_max`` (it circumscribes the speed disc) and the reverse row also
    bounds P's velocity along the heading, ``e' u(i) <= v_max``: C's forward speed
    (``v = e' u``), so the chair cruises at ``v_max`` rather than at the inscribed
    polygon's apothem ``v_max cos(pi/n)``. False: the inscribed polygon, ``|u| <= v_max``."""
    turn_clearance: float = param(0.05, unit="m", ge=0)
    """Turning on the spot (final pose) only when the disc of the footprint's circumradius
    about C keeps this far [m] from walls and pedestrians' body discs; else wait."""
    switch_radius: float = param(0.3, unit="m", gt=0)
    """Intermediate waypoints count as reached within this distance of C [m]."""
    goal_tolerance: float = param(0.05, unit="m", gt=0)
    """The final goal counts as reached within this distance of C [m]."""
    heading_tolerance: float = param(0.05, unit="rad", gt=0)
    """Final heading tolerance [rad]."""
    k_theta: float = param(1.5, unit="1/s", gt=0)
    """Gain [1/s] of the saturated proportional heading law (thesis 4.6)."""
    max_iter: int = param(4000, ge=1, le=MAX_QP_ITERATIONS)
    """Hard iteration cap of the QP solver."""
    time_limit: float = param(0.016, unit="s", gt=0)
    """Hard wall-time cap of one QP solve [s]: 16 ms, so that a capped solve plus the
    rest of the step (constraint building, update, output: median 0.5-0.65 ms, at most
    3.3 ms measured by ``benchmarks/mpc_step.py`` at load 2 on 2 cores) stays within
    the 20 ms worst-step target of issue 3."""
    reference: Literal["trajectory", "waypoints", "line"] = "trajectory"
    """What P tracks with a global plan: ``trajectory``, the plan's time-parameterised
    samples over the horizon, re-synchronised to the chair's progress, final-pose
    control at the end (``mpc/reference.py``); ``waypoints``, the thesis's regulation to
    one waypoint at a time. Without a plan (goals only) ``waypoints``, except ``line``:
    the straight line from P to the current goal, re-anchored every step, its speed
    ramped from and to rest, led towards the goal while people across the way stall it
    (``reference.line_reference``; the benchmark's chair); with a plan ``line`` is
    ``trajectory``."""
    backend: str = param("activeset", min_length=1)
    """QP backend name: ``activeset`` (dense dual active set, the default by the
    benchmark) or ``osqp`` (see ``mpc.solver``)."""
    passing_people: int = param(2, ge=0, le=3)
    """People whose passing side is decided per step (``mpc.passing``: one QP per side
    combination of the most threatening ones, plus wait; the best feasible one is
    executed) [-], 0..3; 0: one side per person from the previous plan (the thesis)."""
    step_iter_budget: int = param(0, ge=0, le=MAX_QP_ITERATIONS)
    """QP iterations [-] the passing-side candidates of one step share (``mpc.decide``):
    the first gets what it needs up to ``max_iter``, each later one what is left; once
    it is spent the rest are skipped and the best so far stands (an infeasible one goes
    to ``evade``). A deterministic proxy of the step's wall time (an active-set
    iteration costs ~10-20 us among 50 people). 0 (default): no budget; 600 halves the
    dense p99 but changed the ethucy outcomes (``docs/performance.md``). Active-set
    iterations: none with ``backend: osqp``. The thesis solves one QP per step
    (``passing_people: 0``), so it has none."""
    passing_keep: int = param(0, unit="steps", ge=0, le=50)
    """Steps [-] a person who drops out of the ``passing_people`` nearest threats stays a
    threat on their committed side (at most ``passing_people`` such; ``mpc.decide``): a third
    walker trading places with one of the two step by step swaps the passing rows (soft
    gap, growth) in and out each step, and the plan with them; 0: the nearest only."""
    person_memory: PersonMemory = "row"
    """What the controller's memory of a person (committed passing side, relative frame,
    threat stint, QP slot) is keyed by: ``id``, their id (``Obstacles.ped_ids``, else
    matched between steps, ``mpc.identity``), so it follows them; ``row``, their row in
    the detector's arrays, which changes owner when someone listed before comes or goes
    (the memory is then handed to another person or lost; the default, with which the
    benchmark's figures were measured; what ``id`` costs there: docs/benchmark.md)."""
    passing_frame: PassingFrame = "aim"
    """A standing person's passing frame when the chair's predicted motion is slow
    (``passing.relative_frame``): ``aim`` the way P is asked to go (P's reference at the
    horizon's end), ``sight`` the line of sight to the person (the frame, and with it a
    committed side, swings as the chair turns on the spot)."""
    passing_group_gap: float = param(1.1, unit="m", ge=0, le=5.0)
    """People standing, or walking together (``passing.GROUP_SPEED_MPS``), whose boxes are
    nearer each other than this gap [m] are passed as one group
    (``passing.people_groups``): a threat's group members take its passing side and
    frame, so no candidate goes between them (the chair's width plus twice
    ``passing.STANDING_GAP_M`` is 1.06 m); 0: each person on their own."""
    passing_range: float = param(1.5, unit="m", ge=0)
    """A person is a threat (gets a passing-side decision) when the previous plan comes
    within this gap [m] of their predicted box over the horizon."""
    narrow_passage: float = param(3.0, unit="m", ge=0, le=10.0)
    """Reach [m] within which wall edges on opposite sides of P (a corridor, a door) make
    a narrow passage, where the walkers' gap is not ramped (``personal_gap_ramp``;
    ``mpc.narrow``: the far gap alone let a counter-flow herd the chair back); 0: the
    ramp everywhere."""
    passing_hysteresis: float = param(0.05, ge=0, le=1)
    """A committed passing side is only left for a candidate whose cost is lower by this
    fraction [-] of the committed one's (plus ``passing_hysteresis_abs``); an infeasible
    committed side is always left."""
    passing_hysteresis_abs: float = param(1.0, ge=0)
    """Absolute part [cost units] of the switching margin (``passing_hysteresis``)."""
    wait_not_turn: float = param(0.0, unit="deg", ge=0, le=180)
    """When the chosen passing candidate turns a slow chair (under ``decide.TURN_MPS``)
    by more than this angle [deg] in its first ``decide.TURN_S`` (a turn on the spot
    among walkers), *wait* is executed instead if feasible, for at most
    ``decide.TURN_WAIT_S`` in a row (``mpc.decide``; 0: off)."""
    lane_leave: float = param(0.0, unit="s", ge=0, le=8.0)
    """Look-ahead [s] of the lane-leaving decision (``mpc.lane``): while the chair's route
    enters a walker's predicted lane within it, a manoeuvre rolled out with the unicycle's
    limits (curve out at speed, cross ahead, slow, back out) that keeps clear of every
    lane is P's reference and fixes the passing sides; 0: off."""
    ped_growth: float = param(0.15, unit="m/s", ge=0)
    """Growth [m/s] of a predicted person's box over the horizon in the passing-side rows
    (``mpc.passing``; prediction uncertainty: the hard row of step k keeps the footprint
    ``ped_growth k tau`` farther, capped as the footprint move is, ``mpc.footprint``);
    0: a fixed box. People without a passing decision keep the thesis's fixed box. With
    ``personal_gap_ramp`` 4 s, 0.15 keeps blind crowds as clear as 0.1 did without the
    ramp (docs/benchmark.md, "the ramp with a faster-growing box")."""
    personal_gap: float = param(0.45, unit="m", ge=0)
    """Gap [m] the footprint prefers to keep from a person's box in the passing-side rows
    (soft, the position slack s_pos gives it back at cost s_p; Hall's intimate zone
    0.45 m); the hard row keeps the box (``mpc.passing``)."""
    threat_gap_ramp: float = param(2.0, unit="s", ge=0, le=10.0)
    """Time [s] over which a walker's soft gap (``personal_gap``) grows in after they
    become a threat (``mpc.decide``: ``min(1, (steps as a threat) tau / threat_gap_ramp)``
    of it; a threat again within ``passing.STINT_GAP_STEPS`` keeps their stint): the
    plan moves aside over that time instead of in one step (the swerve a new threat
    set draws is much of the chair's jerk among dense walkers). A held lane manoeuvre
    (``lane_leave``) takes the whole gap: it was rolled out to keep it. 0: the whole gap
    at once."""
    personal_gap_ramp: float = param(4.0, unit="s", ge=0, le=60.0)
    """Time [s] over which ``personal_gap`` to a walker ramps in along the horizon: the
    soft gap of step k is ``personal_gap min(1, k tau / personal_gap_ramp)``
    (``mpc.passing``), so the plan opens the gap ahead instead of demanding it at once
    (among walkers who ignore the chair that braking or swerving is what gets it caught;
    with ``ped_growth`` 0.15: circle and square faster, blind crowds as clear, ETH/UCY
    arrivals up on tuning seeds and even on fresh ones, docs/benchmark.md, "the ramp
    with a faster-growing box"); standing people keep their fixed gap, walkers between
    walls the full one (``narrow_passage``); 0: the full gap at every step."""
    proxemic_weight: float = param(20.0, unit="1/m^2", ge=0)
    """Weight [1/m^2 per step] of the personal-space cost ``sum max(0, PERSONAL_M -
    gap)^2`` that ranks passing-side candidates (``mpc.passing``); 0: progress only."""
    personal_gap_weight: float = param(300.0, gt=0)
    """Price [cost units] of giving back a passing-side person's whole soft gap
    (``personal_gap``, standing people's ``passing.STANDING_GAP_M``): a share f of it
    costs ``personal_gap_weight f^2`` (``mpc.passing``; beyond the thesis). At the
    position slack's ``s_p`` (>= ``s_p`` is ``s_p``) the gap is all but hard and the plan
    lurches wherever it cannot be kept: the jerk among people (docs/benchmark.md)."""
    people_filter: PeopleFilter = "reach"
    """Which people enter the QP: ``reach`` only those whose predicted body (box grown by
    ``ped_growth``) can reach the chair's reachable footprint (C within ``v_max t``)
    within the horizon, at most ``max_people`` (earliest first; ``mpc.reach``);
    ``range`` all within ``obstacle_range`` (the thesis)."""
    max_people: int = param(12, ge=1)
    """At most this many people enter the QP with ``people_filter: reach`` [-]."""
    density_radius: float = param(2.0, unit="m", ge=0)
    """Radius [m] about C in which people count towards the local density."""
    density_speed: float = param(0.05, unit="m/s", ge=0)
    """Speed limit reduction [(m/s) per person] within ``density_radius`` beyond the
    first (0: no density adaptation); the limit never drops below ``density_v_min``."""
    density_v_min: float = param(0.4, unit="m/s", gt=0)
    """Lowest density-adapted speed limit of P [m/s]."""
    density_band: float = param(0.5, unit="m", ge=0)
    """Width [m] of the band about ``density_radius`` over which a person's count in the
    density fades from 1 to 0 (``mpc.density``; 0: the hard count within the radius)."""
    density_recede: float = param(0.0, unit="m/s", ge=0, le=3.0)
    """People moving away from C count less towards the density (``mpc.density``): a
    person's count is scaled by ``clip(1 - r / density_recede, 0, 1)``, r [m/s] the rate
    at which their distance to C grows (their velocity against P's next input), so
    people walking away or left behind do not slow the chair; 0: everyone counts."""
    density_lookahead: float = param(0.0, unit="s", ge=0)
    """How far ahead [s] each horizon step's density limit counts the people about C's
    predicted position (``mpc.density``; 0: every step counts them about C now)."""
    react_share: float = param(0.0, ge=0, le=1)
    """A walker whose observed share of giving way to the chair (``mpc.reaction``) is at
    least this [-] counts as reacting: their soft gap ramps in over ``react_gap_ramp``,
    their box grows at ``react_growth`` of ``ped_growth``, their soft gap is priced at
    ``react_gap_weight`` and they weigh ``react_density`` in the density count; 0
    (default): nobody does (the estimate is not taken)."""
    react_prior: bool = False
    """With ``react_share`` > 0: every walker counts as reacting until the evidence
    (``mpc.reaction``, pooled) is confident (``react_evidence``) that their share is
    below ``react_share``, instead of only once it shows them giving way: a cautious prior
    that circle-like crowds give way, revoked as soon as walkers keep their course in
    conflict with the chair. False: nobody reacts until the evidence shows it."""
    react_window: float = param(5.0, unit="s", gt=0, le=10)
    """Memory [s] of the evidence of giving way (``mpc.reaction``)."""
    react_evidence: float = param(0.2, unit="s", gt=0, le=10)
    """Time in conflict [s] (within the memory) for a share at full confidence."""
    react_pool: float = param(3.0, ge=0, le=10)
    """Weight [-] of the whole crowd's evidence in each walker's (``mpc.reaction``; 0:
    each walker's own alone): people who meet the chair in one scene tend to be alike."""
    react_radius: float = param(0.9, unit="m", gt=0, le=3)
    """Combined radius [m] of the chair and a walker in the velocity obstacle that
    measures a conflict (``mpc.reaction``; the chair's circumradius plus a body)."""
    react_horizon: float = param(5.0, unit="s", gt=0, le=20)
    """Time horizon [s] of that velocity obstacle (RVO2's usual 5 s)."""
    react_gap_ramp: float = param(6.0, unit="s", ge=0, le=60)
    """``personal_gap_ramp`` [s] for a reacting walker (``react_share``)."""
    react_gap_weight: float = param(300.0, gt=0)
    """``personal_gap_weight`` for a reacting walker (``react_share``)."""
    react_growth: float = param(0.5, ge=0, le=1)
    """Share [-] of ``ped_growth`` a reacting walker's box grows at."""
    react_density: float = param(0.0, ge=0, le=1)
    """Weight [-] of a reacting walker in the density count (1: as anyone; 0: not
    counted)."""
    evade: EvadeMode = "violation"
    """``violation``: when no QP candidate keeps clear (violation) or the solve fails,
    execute the sampled motion (or the QP's plan) that keeps the footprint clear of the
    people's predicted bodies longest (``mpc.evade``); ``always``: check the QP's plan so
    at every step; ``off``: the least-violating QP plan (the thesis)."""
    evade_directions: int = param(16, ge=4, le=64)
    """Directions of P's target velocity sampled by the evasion (two speeds each) [-]."""
    evade_near: float = param(2.0, unit="s", ge=0)
    """The QP's plan is only replaced by an evasion sample when it touches a predicted
    body within this time [s] (farther contacts are left to the next QPs)."""
    evade_margin: float = param(0.05, unit="m", ge=0, le=1)
    """Clearance [m] between the footprint and a predicted body below which an evasion
    sample counts as a contact (``mpc.evade``)."""
    evade_jerk: float = param(1.0, unit="m/s^3", ge=0)
    """Jerk bound [m/s^3] of P's velocity in the evasion's sampled motions, from the last
    two applied commands (``mpc.evade.shaped_targets``): taken when the chosen one keeps
    clear for over half the horizon (``evade.SHAPED_CLEAR``) or as long as the samples at
    full ``dv_max`` steps (0: those only)."""
    guard_decel: float = param(1.5, unit="m/s^2", ge=0, le=5)
    """Emergency deceleration [m/s^2] of the guard (``mpc.evade.guard``): when the plan
    would drive the footprint into a person within 0.6 s, P brakes at this rate instead
    of ``a_max`` (a powered wheelchair's emergency stop); 0: no guard."""
    speed_ramp: float = param(0.0, unit="m/s^2", ge=0, le=5)
    """Largest rise per second [m/s^2] of C's forward speed magnitude in the executed
    command, before the sweep and fault guards (``mpc.controller``; beyond the thesis):
    P's acceleration rows bound P, not C, so a spin turning into a run jumps C's speed;
    braking is never limited; 0: off."""
    turn_jerk: float = param(0.0, unit="m/s^3", ge=0, le=50)
    """Largest change per second [m/s^3] of C's lateral acceleration ``v w`` by a turn
    rate change in the executed command, ``|v| |w - w_last| <= turn_jerk tau``, with
    ``speed_ramp`` (``mpc.controller``; beyond the thesis: a slow chair still turns
    freely); 0: off."""
    sweep_guard: bool = True
    """Check every executed command's footprint swept over the step against walls and
    body discs and replace it by the nearest safe one (``mpc.sweep``: turn rate
    scaled, then speed, then stop); False: execute the QP's command (the thesis)."""
    sweep_clearance: float = param(0.03, unit="m", ge=0, le=0.5)
    """Clearance [m] the swept footprint must keep from anything it was not already
    closer to (``mpc.sweep``)."""
    unstick_after: float = param(1.0, unit="s", ge=0, le=60)
    """Time [s] the sweep guard may hold the chair at rest before it creeps out
    (``mpc.sweep.unstick_command``: forward or back at ``unstick_speed``, the way that
    leaves the footprint farthest from what holds it; beyond the thesis: the QP keeps
    asking for the turn a wall blocks); 0: held for as long as the QP asks."""
    unstick_speed: float = param(0.1, unit="m/s", gt=0, le=0.5)
    """Speed [m/s] of the held chair's creep (``unstick_after``), at most ``a_max tau``
    forward and ``reverse_speed`` back."""
    predict_blend: float = param(0.0, ge=0, le=1)
    """Share [-] of a person's observed mean velocity over the last ``predict_history``
    in their predicted velocity (``mpc.predict``; the QP's boxes and the evasion), the
    rest the detector's; 0: the detector's alone (0.5 gains a seed or two in a hundred on
    ETH/UCY but costs circle_blind two contacts, docs/benchmark.md)."""
    predict_history: float = param(0.8, unit="s", gt=0, le=5)
    """How far back [s] the observed mean velocity of ``predict_blend`` reaches."""
    predict_growth: float = param(0.0, unit="m/s", ge=0, le=2)
    """Growth [m/s] of a predicted body's radius over the evasion's look-ahead
    (``mpc.predict``; the prediction's error spread): the evasion ranks its samples
    against the grown bodies, while the QP's plan stands as long as it keeps clear of
    the bodies' own size for ``evade_near`` (grown bodies deciding that put 6.1.5b's
    chair into the walker)."""
    fault_guard: bool = True
    """Last check of the executed command (``mpc.evade.fault_guard``): when holding it
    for two steps would bring the footprint into a person (constant velocity) while
    closing on them, the speed is scaled towards what the emergency deceleration allows
    and the turn rate towards 0 until it does not (the person then strikes a chair at
    rest, or misses it); False: the command stands (the thesis)."""
    guide: GuideMode = "off"
    """``near``: while the previous plan comes near a person's predicted body, a search
    over the horizon through the people's constant-velocity futures (``mpc.guide``)
    finds a clear motion; if one is clear over the whole horizon it is P's reference and
    fixes the passing sides; ``off`` (default: on held-out ETH/UCY seeds ``near`` did not
    do better, docs/benchmark.md): the controller's own reference and sides (the
    thesis); ``search``: as ``near`` with the oracle's space-time A* to the horizon
    (``oracle.receding``: time there plus time to the goal) as the search."""
    guide_growth: float = param(0.1, unit="m/s", ge=0, le=2)
    """Growth [m/s] of a predicted body's radius over the guide's horizon (uncertainty)."""
    guide_margin: float = param(0.05, unit="m", ge=0, le=1)
    """Clearance [m] the guide keeps from a predicted body at t = 0 (beyond its
    ``BODY_RADIUS_M`` disc)."""
    guide_gap: float = param(0.3, unit="m", ge=0, le=2)
    """Clearance [m] beyond the grown body below which a guide step pays the
    personal-space cost, and the plan counts as threatened (``mpc.guide``)."""
    guide_nodes: int = param(1000, ge=10, le=1_000_000)
    """State budget of the guide's search per step [-] (bounds its time)."""

    @property
    def k_aux(self) -> float:
        """Gain of the auxiliary law u = k xi [1/s]."""
        return -1.0 / (self.n_aux * self.tau)

    @property
    def s(self) -> float:
        """Terminal weight s = (q + k^2 r) / (1 - (1 + tau k)^2); 9.67 for the defaults."""
        k = self.k_aux
        return (self.q + k * k * self.r) / (1.0 - (1.0 + self.tau * k) ** 2)

    @property
    def dv_max(self) -> float:
        """Largest speed change per step and axis [m/s]."""
        return self.a_max * self.tau

    @property
    def ped_radius(self) -> float:
        """Circumradius R of a pedestrian's virtual box [m]."""
        return self.ped_side / (2.0 * math.sin(math.pi / self.ped_sides))


@dataclass(frozen=True)
class GoalRegion(ParamSet):
    """Goal region of the global planner."""

    center: tuple[float, float] = param(unit="m")
    """Centre of the rectangle [m]."""
    size: tuple[float, float] = param((1.0, 1.0), unit="m", gt=0)
    """Width and height of the rectangle [m]."""
    heading: float | None = param(None, unit="rad")
    """Required final heading [rad], or None for any."""
    heading_tolerance: float = param(0.3, unit="rad", gt=0)
    """Accepted heading error [rad] when a heading is given."""
    speed: float = param(0.0, unit="m/s", ge=0)
    """Final speed on the lattice [m/s]."""


@dataclass(frozen=True)
class GlobalPlannerParams(ParamSet):
    """RRT* Motion Primitives and the exact lattice search (SPEC section 6)."""

    goal_region: GoalRegion
    """Where the plan must end."""
    planner: PlannerName = "rrt"
    """``rrt`` (RRT* Motion Primitives, anytime) or ``lattice`` (the exact lattice search)."""
    database: str = param("wheelchair", min_length=1)
    """``wheelchair``, ``thesis`` or a path to a database file."""
    iterations: int = param(200_000, ge=1, le=MAX_ITERATIONS)
    """n_iter; the tree holds at most 2 n_iter nodes."""
    w_p: float = param(10.0, ge=0)
    """Weight of the crowd cost."""
    crowd_cost: CrowdCostMode = "exposure"
    """``exposure``: the exposure time [s] to the crowd layer along an edge; ``thesis``: the
    probability summed at ``n_sigma`` samples per primitive (thesis 5.5; ``rrt.edges``)."""
    n_sigma: int = param(10, ge=1, le=1000)
    """Samples per primitive in ``thesis`` crowd-cost mode."""
    goal_bias: float = param(0.0, ge=0, le=1)
    """Probability of sampling inside the goal region."""
    gamma: float | None = param(None, gt=0)
    """Cost-radius constant of d(n); None picks one from the map size."""
    start_speed: float = param(0.0, unit="m/s", ge=0)
    """Speed of the start state on the lattice [m/s]."""
    time_limit: float | None = param(None, unit="s", gt=0)
    """Wall-time cap of one plan [s], or None."""
    segment_spacing: float = param(1.0, unit="m", gt=0)
    """Waypoint spacing along the plan [m] (segmentation)."""


@dataclass(frozen=True)
class SimParams(ParamSet):
    """Closed-loop simulation (SPEC section 7)."""

    duration: float = param(60.0, unit="s", gt=0, le=MAX_DURATION)
    """Simulated time cap [s]."""
    substeps: int = param(4, ge=1, le=MAX_SUBSTEPS)
    """Exact unicycle integration sub-steps per controller step."""
    perception: bool = False
    """MPC sees lidar-perceived obstacles (True) or the simulated detector (False)."""
    detector_noise: float = param(0.0, unit="m", ge=0)
    """Std of the detector's position noise [m]."""
    detector_velocity: Literal["difference", "true"] = "difference"
    """Pedestrian velocities the detector reports: ``difference`` of its last two
    detections over tau, or the ``true`` ones (the benchmark, CrowdNav's observation)."""
    lidar: bool = True
    """Simulate the two TiM561 units and record their rays."""
    stop_on_collision: bool = False
    """End the run at the first collision."""
    wall_clock_limits: bool = False
    """Honour the MPC's wall-clock ``time_limit`` in simulation (runs then depend on the
    machine's load and are not reproducible); False keeps only the iteration cap."""
    chair: ChairName = "mpc"
    """Chair policy: ``mpc`` (the thesis's MPC), or a benchmark baseline: ``orca``,
    ``sf`` (social force), ``straight`` (straight line, blind)."""
    goal_radius: float | None = param(None, unit="m", gt=0)
    """End the run as reached when C comes within this distance [m] of the last goal
    (the benchmark's 0.3 m, CrowdNav); None: when the chair policy reports done."""


@dataclass(frozen=True)
class LidarParams(ParamSet):
    """Two SICK TiM561 units at opposite corners of the footprint (SPEC section 4)."""

    fov: float = param(math.radians(270.0), unit="rad", gt=0, le=2 * math.pi)
    """Field of view of one unit [rad]."""
    resolution: float = param(math.radians(0.33), unit="rad", gt=0)
    """Angle between two beams [rad]."""
    range_max: float = param(10.0, unit="m", gt=0, le=1000.0)
    """Longest range measured [m]."""
    rate_hz: float = param(15.0, unit="Hz", gt=0, le=1000.0)
    """Scans per second of each unit [Hz]."""


__all__ = [
    "BODY_RADIUS_M",
    "MAX_DURATION",
    "MAX_HORIZON",
    "MAX_ITERATIONS",
    "MAX_POLYGONS",
    "MAX_POLYGON_SIDES",
    "MAX_QP_ITERATIONS",
    "MAX_SUBSTEPS",
    "MIN_TAU",
    "INTIMATE_M",
    "PERSONAL_M",
    "SOCIAL_M",
    "Behaviour",
    "ChairName",
    "CrowdCostMode",
    "GlobalPlannerParams",
    "GoalRegion",
    "LidarParams",
    "MpcParams",
    "PeopleFilter",
    "PlannerName",
    "SimParams",
    "SpeedMode",
    "VehicleParams",
]
