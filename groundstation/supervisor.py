"""Supervisor: the mission's phase state machine (paper section "Supervisory controller and transition
management", DESIGN.md §6; docs/supervisor.md).

The supervisor picks, for every phase of a mission (take-off, move to the start point, transition to
generation, repeated traction/reentry pumping cycles, landing glide, transition to hover, return to the
pad, landing), what the drone is asked to do and which winch controller runs. It is a *pure* state
machine: no I/O and no clock. Every :meth:`Supervisor.update` gets the time ``t`` [s] and the measured
state in :class:`SupervisorInputs`; the step ``dt`` is the difference of successive ``t``.

Built after Makani's flight planner (notes/awe-references.md §1.2-1.3, §1.8):

* :class:`Phase` is append-only: its values are logged, new phases go at the end.
* A forward transition happens only when all of its named gates are set. Each gate is one bit of
  :class:`Gate`; the mask of gates satisfied *now* and the mask the next forward transition needs are
  output every update, so that a stuck transition explains itself in the log
  (:attr:`SupervisorOutput.missing`).
* Aborts towards landing (land request, wind outside the cut-in/cut-out window, tether break) need
  no gates.
* One step per update at most; :attr:`SupervisorOutput.first_entry` tells the controllers to
  re-initialise (bumpless hand-over happens in them, not here).

Frame F: origin at the ground station (and the pad), x_F downwind, z_F up. Lengths [m], speeds [m/s],
forces [N], times [s], angles [rad].

This module never imports ``sim/`` or ``firmware_py/``: the drone's state comes in as plain booleans.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum, IntFlag, StrEnum
from typing import NamedTuple

from awe_core.params import Params
from groundstation.approach_watch import ApproachWatch
from groundstation.tether_break import TetherBreakDetector
from groundstation.wind_gusts import GustEstimator

Vec3 = tuple[float, float, float]

# --------------------------------------------------------------------------------------------------
# Enumerations (all append-only: their values are logged)


class Phase(IntEnum):
    """Mission phase. Append-only: never renumber, new phases go at the end (values are logged).

    The numeric order is *not* the flight order (TRANSITION_TO_TRACTION and LANDING_GLIDE were
    appended); never compare phases with ``<``.
    """

    IDLE = 0  # on the pad, waiting for arming and a wind in the window
    TAKEOFF = 1  # vertical climb to supervisor.takeoff_altitude above the pad
    HOVER_TO_START = 2  # hover to the generation start point (downwind, start_elevation)
    TRANSITION_TO_GENERATION = 3  # drone: hover with speed + yaw-rate references; winch: generation
    TRACTION = 4  # taut-tether figure of eight, reel-out under the generation law
    REENTRY = 5  # retraction, by strategy
    TRANSITION_TO_HOVER = 6  # pitch up, slow down, until the hover cascade engages
    HOVER_TO_PAD = 7  # hover back above the pad
    LANDING = 8  # vertical descent onto the pad
    LANDED = 9  # on the pad after the mission (terminal)
    TRANSITION_TO_TRACTION = 10  # after a free-flight reentry: free flight -> taut tether
    LANDING_GLIDE = 11  # free-flight glide down to about supervisor.landing_glide_altitude


class Gate(IntFlag):
    """Named conditions of the forward transitions, one bit each. Append-only (bits are logged).

    All gates are evaluated at every update, whatever the phase; docs/supervisor.md has the table.
    """

    NONE = 0
    ARMED_ON_PAD = 1 << 0  # the drone reports armed and landed
    WIND_IN_WINDOW = 1 << 1  # cut_in_wind <= ground-station wind <= cut_out_wind
    LAND_NOT_REQUESTED = 1 << 2  # no land request latched
    ALTITUDE_REACHED = 1 << 3  # z >= takeoff_altitude - altitude_tolerance
    HOVER_ENGAGED = 1 << 4  # the drone reports its hover cascade engaged
    AT_START_POINT = 1 << 5  # |p - p_start| <= start_radius and |v| <= hold_max_speed
    TETHER_SLACK_OK = 1 << 6  # force <= slack_max_force, L - |p| <= extra_length + tolerance
    AIRSPEED_OK = 1 << 7  # airspeed >= tethered_min_airspeed
    TETHER_TAUT = 1 << 8  # force >= taut_min_force
    TETHERED_FLIGHT = 1 << 9  # the drone reports its taut-tether controller engaged
    TETHER_AT_MAX_LENGTH = 1 << 10  # L >= traction_end_length
    TETHER_AT_START_LENGTH = 1 << 11  # L <= reentry_end_length
    GLIDE_ALTITUDE_REACHED = 1 << 12  # z <= landing_glide_altitude + glide_end_margin
    ABOVE_PAD = 1 << 13  # horizontal distance <= pad_radius and |v| <= hold_max_speed
    TOUCHED_DOWN = 1 << 14  # the drone reports landed
    OUT_OF_DIVE = 1 << 15  # vz >= -traction_end_sink_rate, or L >= traction end + overrun


#: Every gate bit (for iteration in logs and tests).
ALL_GATES: tuple[Gate, ...] = tuple(g for g in Gate if g is not Gate.NONE)


def gate_names(mask: Gate | int) -> str:
    """Human-readable gate mask, e.g. ``"ARMED_ON_PAD|WIND_IN_WINDOW"``; ``"-"`` for none."""
    names = [g.name for g in ALL_GATES if int(mask) & g and g.name is not None]
    return "|".join(names) if names else "-"


class WinchMode(IntEnum):
    """Ground-station controller (paper section "Ground station control"). Append-only."""

    LOW_FORCE = 0  # L_ref = |p| + Delta L (slack tether)
    GENERATION = 1  # T = k lambda'^2, reel-out under force
    REENTRY_SPEED = 2  # taut-tether reentry: speed control on a negative reel-speed reference
    BRAKE = 3  # tether broken: the drum is held still (speed control on 0, inside the force limits)
    HOLD = 4  # failsafe (supervisor lost): brake the drum, yield above failsafe.winch_hold_force


class DroneRequest(IntEnum):
    """What the drone is asked to do. Append-only."""

    STAY_ON_PAD = 0  # rotors stopped (disarm allowed)
    TAKEOFF = 1  # hover cascade: climb vertically to the target
    HOVER_TO = 2  # hover cascade: move to the target position
    TRANSITION_TO_TETHERED = 3  # hover cascade with speed + yaw-rate references into crosswind
    TETHERED_TRACTION = 4  # taut-tether controller, figure-of-eight targets (traction)
    REENTRY_FREE_FLIGHT = 5  # free flight: glide upwind to one side of the ground station
    REENTRY_ROTATION = 6  # taut tether: complete rotation around the ground station
    REENTRY_CLIMB_DESCEND = 7  # taut tether: figure of eight above 60 deg elevation
    TRANSITION_TO_HOVER = 8  # pitch up from flight, engage the hover cascade when close
    HOVER_TO_PAD = 9  # hover cascade: move above the pad (the target)
    LAND = 10  # hover cascade: descend onto the pad
    FREE_FLIGHT_TO_TETHERED = 11  # after a free-flight reentry: engage the taut-tether controller
    LANDING_GLIDE = 12  # free flight: glide towards the ground station down to the target altitude


#: Controller family on the drone for each request, as in the paper's table "active_controllers":
#: HO hovering, FF free flight, TT taut tether ("-": none, on the pad).
DRONE_CONTROLLER: dict[DroneRequest, str] = {
    DroneRequest.STAY_ON_PAD: "-",
    DroneRequest.TAKEOFF: "HO",
    DroneRequest.HOVER_TO: "HO",
    DroneRequest.TRANSITION_TO_TETHERED: "HO",
    DroneRequest.TETHERED_TRACTION: "TT",
    DroneRequest.REENTRY_FREE_FLIGHT: "FF",
    DroneRequest.REENTRY_ROTATION: "TT",
    DroneRequest.REENTRY_CLIMB_DESCEND: "TT",
    DroneRequest.TRANSITION_TO_HOVER: "FF",
    DroneRequest.HOVER_TO_PAD: "HO",
    DroneRequest.LAND: "HO",
    DroneRequest.FREE_FLIGHT_TO_TETHERED: "TT",
    DroneRequest.LANDING_GLIDE: "FF",
}


class ReentryStrategy(StrEnum):
    """Reentry strategy (``supervisor.strategy``; paper section "Alternative reentry strategies")."""

    FREE_FLIGHT = "free-flight"
    ROTATION = "rotation"
    CLIMB_DESCEND = "climb-descend"


# --------------------------------------------------------------------------------------------------
# Inputs and outputs


@dataclass(frozen=True)
class SupervisorInputs:
    """What the supervisor sees at one update (the caller maps the drone's modes to the booleans).

    Attributes:
        t: time [s]; must not decrease between updates.
        position: drone position in F [m] (x downwind, z up, origin at the ground station).
        velocity: drone velocity in F [m/s].
        airspeed: drone's apparent-wind speed [m/s].
        armed: the drone reports armed.
        landed: the drone reports landed (resting on the ground).
        hovering: the drone reports its hover cascade engaged (take-off, hover, landing modes).
        in_tethered_flight: the drone reports its taut-tether controller engaged.
        tether_length: unrolled tether length L [m].
        tether_force: tether force at the winch [N] (>= 0).
        reel_speed: reel-out speed dL/dt [m/s] (> 0 reels out); logged, not used by any gate.
        wind_speed: wind speed measured at the ground station [m/s].
        land_requested: an operator land request (latched by the supervisor).
        winch_lost: the winch controller is gone (its reports stopped, or its liveliness token
            vanished); the drive holds the tether (failsafe.winch_hold_force) and the mission
            aborts towards landing. ``tether_*`` then hold the last report.
    """

    t: float
    position: Vec3
    velocity: Vec3
    airspeed: float
    armed: bool
    landed: bool
    hovering: bool
    in_tethered_flight: bool
    tether_length: float
    tether_force: float
    reel_speed: float
    wind_speed: float
    land_requested: bool = False
    winch_lost: bool = False


#: The abort reason when the winch controller is lost (the summary and STATUSTEXT carry it).
WINCH_LOST = "winch controller lost"


@dataclass(frozen=True)
class SupervisorOutput:
    """The supervisor's decision at one update (log every field).

    Attributes:
        phase: phase after this update.
        gates: mask of the gates satisfied by this update's inputs.
        required: mask the next forward transition out of ``phase`` needs (NONE when terminal).
        drone_request: what the drone is asked to do in ``phase``.
        target: position set-point in F [m] of the request (take-off, hover-to, glide aim point,
            return to the pad, landing), or None.
        winch_mode: the ground-station controller to run in ``phase``.
        cycle: number of the current pumping cycle (1-based; 0 before the first traction).
        events: human-readable events of this update, e.g. ``"TRACTION -> REENTRY (cycle 1)"``.
        next_phase: where the next forward transition leads (None when terminal).
        phase_time: time since ``phase`` was entered [s].
        first_entry: ``phase`` was entered at this update (controllers re-initialise).
    """

    phase: Phase
    gates: Gate
    required: Gate
    drone_request: DroneRequest
    target: Vec3 | None
    winch_mode: WinchMode
    cycle: int
    events: tuple[str, ...]
    next_phase: Phase | None
    phase_time: float
    first_entry: bool

    @property
    def missing(self) -> Gate:
        """Gates the next forward transition still waits for."""
        return Gate(self.required & ~self.gates)


class PhaseRecord(NamedTuple):
    """One entry of the mission's phase log: start and end time [s] (end None while active)."""

    phase: Phase
    start: float
    end: float | None


class Transition(NamedTuple):
    """A forward transition: ``source -> target`` once all ``required`` gates are set."""

    source: Phase
    target: Phase
    required: Gate


# --------------------------------------------------------------------------------------------------
# The tables (pure functions of the phase, the strategy and the flight plan)

_G = Gate
_FORWARD: dict[Phase, tuple[Phase, Gate]] = {
    Phase.IDLE: (Phase.TAKEOFF, _G.ARMED_ON_PAD | _G.WIND_IN_WINDOW | _G.LAND_NOT_REQUESTED),
    Phase.TAKEOFF: (Phase.HOVER_TO_START, _G.ALTITUDE_REACHED | _G.HOVER_ENGAGED),
    Phase.HOVER_TO_START: (
        Phase.TRANSITION_TO_GENERATION,
        _G.AT_START_POINT | _G.TETHER_SLACK_OK | _G.WIND_IN_WINDOW,
    ),
    Phase.TRANSITION_TO_GENERATION: (Phase.TRACTION, _G.AIRSPEED_OK | _G.TETHER_TAUT),
    Phase.TRACTION: (Phase.REENTRY, _G.TETHER_AT_MAX_LENGTH | _G.OUT_OF_DIVE),
    Phase.TRANSITION_TO_TRACTION: (
        Phase.TRACTION,
        _G.TETHERED_FLIGHT | _G.AIRSPEED_OK | _G.TETHER_TAUT,
    ),
    Phase.LANDING_GLIDE: (Phase.TRANSITION_TO_HOVER, _G.GLIDE_ALTITUDE_REACHED),
    Phase.TRANSITION_TO_HOVER: (Phase.HOVER_TO_PAD, _G.HOVER_ENGAGED),
    Phase.HOVER_TO_PAD: (Phase.LANDING, _G.ABOVE_PAD),
    Phase.LANDING: (Phase.LANDED, _G.TOUCHED_DOWN),
}


def forward_transition(
    phase: Phase, strategy: ReentryStrategy, last_cycle: bool
) -> Transition | None:
    """The forward transition out of ``phase`` (None for LANDED).

    ``last_cycle`` is true when the current cycle is the last one of the flight plan: the reentry
    then ends in the landing glide instead of the next traction. After a free-flight reentry the
    next traction is entered through TRANSITION_TO_TRACTION (the tether must become taut again);
    after a taut-tether reentry the tether must pull (TETHER_TAUT) as well as be back to its start
    length.
    """
    if phase is Phase.REENTRY:
        required = Gate.TETHER_AT_START_LENGTH
        if last_cycle:
            target = Phase.LANDING_GLIDE
        elif strategy is ReentryStrategy.FREE_FLIGHT:
            target = Phase.TRANSITION_TO_TRACTION
        else:
            # a taut-tether reentry hands over to traction only with the tether pulling: the
            # reentry winch keeps reeling in until the slack the drone made is taken up
            target = Phase.TRACTION
            required |= Gate.TETHER_TAUT
        return Transition(phase, target, required)
    if phase in _FORWARD:
        target, required = _FORWARD[phase]
        return Transition(phase, target, required)
    return None


#: Phases left by an abort (land request or wind outside the window); the others are already on
#: the way down (or on the pad) and ignore it, but for the landing glide when the winch
#: controller is lost (abort_target).
ABORTABLE_PHASES: frozenset[Phase] = frozenset(
    {
        Phase.TAKEOFF,
        Phase.HOVER_TO_START,
        Phase.TRANSITION_TO_GENERATION,
        Phase.TRACTION,
        Phase.REENTRY,
        Phase.TRANSITION_TO_TRACTION,
    }
)


def glide_end_altitude(params: Params) -> float:
    """Height [m] below which a landing glide is over (gate GLIDE_ALTITUDE_REACHED), and below
    which an abort from flight skips the glide: landing_glide_altitude + glide_end_margin."""
    s = params.supervisor
    return s.landing_glide_altitude + s.glide_end_margin


def abort_target(phase: Phase, inputs: SupervisorInputs, params: Params) -> Phase | None:
    """Where an abort leads from ``phase`` (None: not abortable, nothing to do). No gates.

    * TAKEOFF (above the pad): LANDING.
    * HOVER_TO_START (hovering away from the pad): HOVER_TO_PAD, then the normal landing.
    * TRANSITION_TO_GENERATION: HOVER_TO_PAD while the drone still reports hovering, else
      TRANSITION_TO_HOVER.
    * TRACTION, REENTRY, TRANSITION_TO_TRACTION (flight): the paper's landing manoeuvre, i.e.
      LANDING_GLIDE when above the glide altitude (landing_glide_altitude + glide_end_margin),
      else straight to TRANSITION_TO_HOVER. With the winch controller lost, always straight to
      TRANSITION_TO_HOVER: the glide flies over the ground station and on, further than the
      tether the braked drum holds (at 13 m/s the slack tether snatched taut at 1145 N).
    * LANDING_GLIDE, already on the way down: TRANSITION_TO_HOVER when the winch controller is
      lost, for the same reason (killed in the default mission's glide: 986 N); else nothing.
    """
    if phase is Phase.LANDING_GLIDE:
        return Phase.TRANSITION_TO_HOVER if inputs.winch_lost else None
    if phase not in ABORTABLE_PHASES:
        return None
    if phase is Phase.TAKEOFF:
        return Phase.LANDING
    if phase is Phase.HOVER_TO_START:
        return Phase.HOVER_TO_PAD
    if phase is Phase.TRANSITION_TO_GENERATION:
        return Phase.HOVER_TO_PAD if inputs.hovering else Phase.TRANSITION_TO_HOVER
    glide = inputs.position[2] > glide_end_altitude(params) and not inputs.winch_lost
    return Phase.LANDING_GLIDE if glide else Phase.TRANSITION_TO_HOVER


_REENTRY_REQUEST = {
    ReentryStrategy.FREE_FLIGHT: DroneRequest.REENTRY_FREE_FLIGHT,
    ReentryStrategy.ROTATION: DroneRequest.REENTRY_ROTATION,
    ReentryStrategy.CLIMB_DESCEND: DroneRequest.REENTRY_CLIMB_DESCEND,
}
_REQUEST: dict[Phase, DroneRequest] = {
    Phase.IDLE: DroneRequest.STAY_ON_PAD,
    Phase.TAKEOFF: DroneRequest.TAKEOFF,
    Phase.HOVER_TO_START: DroneRequest.HOVER_TO,
    Phase.TRANSITION_TO_GENERATION: DroneRequest.TRANSITION_TO_TETHERED,
    Phase.TRACTION: DroneRequest.TETHERED_TRACTION,
    Phase.TRANSITION_TO_TRACTION: DroneRequest.FREE_FLIGHT_TO_TETHERED,
    Phase.LANDING_GLIDE: DroneRequest.LANDING_GLIDE,
    Phase.TRANSITION_TO_HOVER: DroneRequest.TRANSITION_TO_HOVER,
    Phase.HOVER_TO_PAD: DroneRequest.HOVER_TO_PAD,
    Phase.LANDING: DroneRequest.LAND,
    Phase.LANDED: DroneRequest.STAY_ON_PAD,
}
_WINCH: dict[Phase, WinchMode] = {
    Phase.TRANSITION_TO_GENERATION: WinchMode.GENERATION,
    Phase.TRACTION: WinchMode.GENERATION,
    Phase.TRANSITION_TO_TRACTION: WinchMode.GENERATION,
}


#: Phases in which the tether must pull, so that a long slack there is a tether break
#: (groundstation.tether_break). The transitions into traction begin slack and are watched only
#: once the tether has pulled in them (SLACK_START_PHASES). REENTRY is not watched, even for the
#: taut-tether strategies: their reentries go slack for 38 s (rotation) and 63 s (climb-descend)
#: below 20 N in normal flights (docs/reliability.md).
TAUT_TETHER_PHASES: frozenset[Phase] = frozenset(
    {Phase.TRANSITION_TO_GENERATION, Phase.TRACTION, Phase.TRANSITION_TO_TRACTION}
)
#: The watched phases that may begin slack, so that they are watched only once the tether has
#: pulled for failsafe.tether_pull_time: the transitions into traction, and every traction. Each
#: is handed over on one pull (TETHER_TAUT), which can be a snatch of a tether that then goes
#: slack for 8 s: climb-descend at 7 m/s (after a taut-tether reentry) and free-flight at 10 m/s
#: (after TRANSITION_TO_TRACTION), a tether break to the slack cue though the traction went on to
#: pull (docs/supervisor.md). The overstretch cue still watches from the first instant.
SLACK_START_PHASES: frozenset[Phase] = frozenset(
    {Phase.TRANSITION_TO_GENERATION, Phase.TRANSITION_TO_TRACTION, Phase.TRACTION}
)
#: Phases near the pad, in hover, where the overstretch cue does not watch: the low-force winch
#: pays out behind the drone there, so a break cannot show, and a winch report older than the
#: drone's position (real time, a loaded machine) put a drone flying out to the start point
#: beyond its reach (seen in CI: "tether break" in HOVER_TO_START with the tether slack).
HOVER_PHASES: frozenset[Phase] = frozenset(
    {
        Phase.IDLE,
        Phase.TAKEOFF,
        Phase.HOVER_TO_START,
        Phase.HOVER_TO_PAD,
        Phase.LANDING,
        Phase.LANDED,
    }
)


def drone_request(phase: Phase, strategy: ReentryStrategy) -> DroneRequest:
    """The drone request of ``phase`` (REENTRY: by strategy)."""
    if phase is Phase.REENTRY:
        return _REENTRY_REQUEST[strategy]
    return _REQUEST[phase]


def winch_mode(phase: Phase, strategy: ReentryStrategy) -> WinchMode:
    """The winch controller of ``phase``: generation from the transition to generation through
    traction, taut-tether reentry speed control for the taut strategies, low force otherwise."""
    if phase is Phase.REENTRY:
        if strategy is ReentryStrategy.FREE_FLIGHT:
            return WinchMode.LOW_FORCE
        return WinchMode.REENTRY_SPEED
    return _WINCH.get(phase, WinchMode.LOW_FORCE)


def start_point(params: Params) -> Vec3:
    """Generation start point in F [m]: distance start_distance, elevation start_elevation,
    azimuth start_azimuth (from the downwind direction x_F)."""
    s = params.supervisor
    horizontal = s.start_distance * math.cos(s.start_elevation)
    return (
        horizontal * math.cos(s.start_azimuth),
        horizontal * math.sin(s.start_azimuth),
        s.start_distance * math.sin(s.start_elevation),
    )


def target_position(phase: Phase, params: Params) -> Vec3 | None:
    """Position set-point in F [m] sent with the request of ``phase`` (None: the request has none).

    TAKEOFF and HOVER_TO_PAD: above the pad at takeoff_altitude; HOVER_TO_START: the start point;
    LANDING_GLIDE: aim point above the ground station at landing_glide_altitude; LANDING: the pad.
    """
    s = params.supervisor
    if phase in (Phase.TAKEOFF, Phase.HOVER_TO_PAD):
        return (0.0, 0.0, s.takeoff_altitude)
    if phase is Phase.HOVER_TO_START:
        return start_point(params)
    if phase is Phase.LANDING_GLIDE:
        return (0.0, 0.0, s.landing_glide_altitude)
    if phase is Phase.LANDING:
        return (0.0, 0.0, 0.0)
    return None


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def distance_to_start(position: Vec3, params: Params) -> float:
    """Distance [m] from ``position`` (in F) to the generation start point."""
    start = start_point(params)
    return _norm((position[0] - start[0], position[1] - start[1], position[2] - start[2]))


def wind_in_window(wind_speed: float, params: Params, gust: float | None = None) -> bool:
    """cut_in_wind <= wind_speed <= cut_out_wind [m/s], and ``gust`` (the gust estimate,
    groundstation/wind_gusts.py; None: not known) at most cut_out_gust (0: not checked)."""
    s = params.supervisor
    if not s.cut_in_wind <= wind_speed <= s.cut_out_wind:
        return False
    return gust is None or s.cut_out_gust <= 0.0 or gust <= s.cut_out_gust


def evaluate_gates(
    inputs: SupervisorInputs, params: Params, land_requested: bool, gust: float | None = None
) -> Gate:
    """Mask of every gate satisfied by ``inputs`` (``land_requested``: the latched request;
    ``gust``: the ground station's gust estimate [m/s], None if not known)."""
    s = params.supervisor
    p, v = inputs.position, inputs.velocity
    distance = _norm(p)
    speed = _norm(v)
    to_start = distance_to_start(p, params)
    excess = inputs.tether_length - distance
    conditions = {
        Gate.ARMED_ON_PAD: inputs.armed and inputs.landed,
        Gate.WIND_IN_WINDOW: wind_in_window(inputs.wind_speed, params, gust),
        Gate.LAND_NOT_REQUESTED: not land_requested,
        Gate.ALTITUDE_REACHED: p[2] >= s.takeoff_altitude - s.altitude_tolerance,
        Gate.HOVER_ENGAGED: inputs.hovering,
        Gate.AT_START_POINT: to_start <= s.start_radius and speed <= s.hold_max_speed,
        Gate.TETHER_SLACK_OK: inputs.tether_force <= s.slack_max_force
        and excess <= params.low_force.extra_length + s.slack_length_tolerance,
        Gate.AIRSPEED_OK: inputs.airspeed >= s.tethered_min_airspeed,
        Gate.TETHER_TAUT: inputs.tether_force >= s.taut_min_force,
        Gate.TETHERED_FLIGHT: inputs.in_tethered_flight,
        Gate.TETHER_AT_MAX_LENGTH: inputs.tether_length >= s.traction_end_length,
        Gate.TETHER_AT_START_LENGTH: inputs.tether_length <= s.reentry_end_length,
        Gate.GLIDE_ALTITUDE_REACHED: p[2] <= glide_end_altitude(params),
        Gate.ABOVE_PAD: math.hypot(p[0], p[1]) <= s.pad_radius and speed <= s.hold_max_speed,
        Gate.TOUCHED_DOWN: inputs.landed,
        Gate.OUT_OF_DIVE: v[2] >= -s.traction_end_sink_rate
        or inputs.tether_length >= s.traction_end_length + s.traction_end_overrun,
    }
    mask = 0  # on the int: an IntFlag's | costs ~1 us
    for gate, ok in conditions.items():
        if ok:
            mask |= gate.value
    return Gate(mask)


# --------------------------------------------------------------------------------------------------
# The state machine


class Supervisor:
    """The mission state machine. Call :meth:`update` at ``params.supervisor.rate_hz``.

    Bookkeeping: the current phase and the time it was entered, the cycle count, the latched land
    request and the phase log (:attr:`phase_log`) for the mission summary.
    """

    def __init__(
        self,
        params: Params,
        start_phase: Phase = Phase.IDLE,
        gusts: GustEstimator | None = None,
    ) -> None:
        """``start_phase``: IDLE (on the pad) or TAKEOFF (the drone already hovers: it climbs or
        moves to the take-off point above the pad, then the mission goes on). ``gusts``: the
        ground station's gust estimate with the wind it has seen so far (None: a new one, which
        has seen nothing); the supervisor adds each update's wind to it."""
        if start_phase not in (Phase.IDLE, Phase.TAKEOFF):
            raise ValueError(f"supervisor: cannot start in {start_phase.name}")
        self.params = params
        self.strategy = ReentryStrategy(params.supervisor.strategy)
        self._phase = start_phase
        self._cycle = 0
        self._completed_cycles = 0
        self._land_latched = False
        self._land_event_pending = False
        self._wind_out_since: float | None = None
        self._gusts = GustEstimator() if gusts is None else gusts
        self.gust = math.nan  # the last gust estimate [m/s]
        self._approach = ApproachWatch()
        self._stalled_for = 0.0  # s without progress towards the start point (HOVER_TO_START)
        self._t: float | None = None
        self._phase_start = 0.0
        self._log: list[PhaseRecord] = []
        self._abort_reason: str | None = None
        self._tether_break = TetherBreakDetector(params, params.supervisor.taut_min_force)
        self._next_params: Params | None = None  # a ground tool's tree, for the next phase

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """The ground station's wind [m/s] at time ``t`` [s] before the first :meth:`update`
        (its anemometer's history): the gust estimate at the first take-off then knows the
        gusts. Without it the estimate starts from the first update's wind alone."""
        if self._t is not None:
            raise ValueError("supervisor: wind history after the first update")
        self._gusts.update(t, wind_speed, self.params.supervisor.gust_window)

    def take_params(self, params: Params) -> bool:
        """A new tree (a ground tool's set): ``low_force`` and ``winch_control`` at once (the
        slack gate reads ``low_force.extra_length`` and must agree with the winch controller,
        which takes it at once), the rest at the next phase change, where the phase's requests
        and targets are made anyway (bumpless: a phase keeps the set-points it began with). The
        reentry strategy of the mission stays: a generation is flown with one. True when some of
        it waits for the next phase."""
        s = dataclasses.replace(params.supervisor, strategy=self.params.supervisor.strategy)
        params = dataclasses.replace(params, supervisor=s)
        self.params = dataclasses.replace(
            self.params, low_force=params.low_force, winch_control=params.winch_control
        )
        self._next_params = None if params == self.params else params
        return self._next_params is not None

    # --- read-only state ------------------------------------------------------------------------

    @property
    def period(self) -> float:
        """Update period 1 / supervisor.rate_hz [s]."""
        return 1.0 / self.params.supervisor.rate_hz

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def cycle(self) -> int:
        """Number of the current pumping cycle (1-based; 0 before the first traction)."""
        return self._cycle

    @property
    def completed_cycles(self) -> int:
        """Pumping cycles whose reentry reached supervisor.reentry_end_length."""
        return self._completed_cycles

    @property
    def land_requested(self) -> bool:
        """A land request is latched (by :meth:`request_land` or an input)."""
        return self._land_latched

    @property
    def abort_reason(self) -> str | None:
        """Why the mission was aborted (None: not aborted)."""
        return self._abort_reason

    @property
    def tether_broken(self) -> bool:
        """A tether break was detected (latched): the winch brakes for the rest of the mission."""
        return self._tether_break.broken

    @property
    def phase_log(self) -> tuple[PhaseRecord, ...]:
        """Every phase entered so far with its start and end time [s] (end None: still active)."""
        return tuple(self._log)

    # --- commands --------------------------------------------------------------------------------

    def request_land(self) -> None:
        """Latch a land request: no take-off from IDLE, abort towards landing when airborne."""
        if not self._land_latched:
            self._land_latched = True
            self._land_event_pending = True

    # --- the step --------------------------------------------------------------------------------

    def next_transition(self) -> Transition | None:
        """The forward transition out of the current phase under the flight plan."""
        last_cycle = self._cycle >= self.params.supervisor.cycles
        return forward_transition(self._phase, self.strategy, last_cycle)

    def update(self, inputs: SupervisorInputs) -> SupervisorOutput:
        """Advance at most one phase for the inputs at time ``inputs.t`` [s] and say what to do."""
        t = inputs.t
        if not math.isfinite(t):
            raise ValueError(f"supervisor: time must be finite, got {t}")
        if self._t is not None and t < self._t:
            raise ValueError(f"supervisor: time went backwards ({self._t} s -> {t} s)")
        first_update = self._t is None
        if first_update:
            self._phase_start = t
            self._log.append(PhaseRecord(self._phase, t, None))
        self._t = t

        events: list[str] = []
        if inputs.land_requested:
            self.request_land()
        if self._land_event_pending:
            events.append("land requested")
            self._land_event_pending = False

        self.gust = self._gusts.update(t, inputs.wind_speed, self.params.supervisor.gust_window)
        gates = evaluate_gates(inputs, self.params, self._land_latched, self.gust)
        if gates & Gate.WIND_IN_WINDOW:
            self._wind_out_since = None
        elif self._wind_out_since is None:
            self._wind_out_since = t

        entered = first_update
        self._watch_tether(inputs, events)
        if self._phase is Phase.HOVER_TO_START:
            to_start = distance_to_start(inputs.position, self.params)
            self._stalled_for = self._approach.update(
                t, to_start, self.params.supervisor.start_radius
            )
        else:
            self._approach.reset()
            self._stalled_for = 0.0

        reason = self._abort_cause(inputs, t)
        target = abort_target(self._phase, inputs, self.params) if reason is not None else None
        if target is not None:
            self._abort_reason = reason
            self._enter(target, t, events, forward=False, note=f"abort: {reason}")
            entered = True
        else:
            transition = self.next_transition()
            if transition is not None and (gates & transition.required) == transition.required:
                self._enter(transition.target, t, events, forward=True)
                entered = True

        upcoming = self.next_transition()
        return SupervisorOutput(
            phase=self._phase,
            gates=gates,
            required=upcoming.required if upcoming is not None else Gate.NONE,
            drone_request=drone_request(self._phase, self.strategy),
            target=target_position(self._phase, self.params),
            winch_mode=WinchMode.BRAKE
            if self.tether_broken
            else winch_mode(self._phase, self.strategy),
            cycle=self._cycle,
            events=tuple(events),
            next_phase=upcoming.target if upcoming is not None else None,
            phase_time=t - self._phase_start,
            first_entry=entered,
        )

    # --- internals -------------------------------------------------------------------------------

    def _abort_cause(self, inputs: SupervisorInputs, t: float) -> str | None:
        """Why the mission should head for the ground now (None: no reason)."""
        if inputs.winch_lost:  # the most severe: nobody controls the tether any more
            return WINCH_LOST
        if self._land_latched:
            return "land requested"
        if self.tether_broken:
            return "tether break"
        if (
            self._wind_out_since is not None
            and t - self._wind_out_since >= self.params.supervisor.wind_abort_time
        ):
            s = self.params.supervisor
            held = t - self._wind_out_since
            if wind_in_window(inputs.wind_speed, self.params):  # the wind is in, its gusts not
                return (
                    f"gusts {self.gust:.1f} m/s (mean + 2 sd over {s.gust_window:g} s) above "
                    f"{s.cut_out_gust:g} m/s for {held:.1f} s"
                )
            return (
                f"wind {inputs.wind_speed:.1f} m/s outside [{s.cut_in_wind:g}, "
                f"{s.cut_out_wind:g}] m/s for {held:.1f} s"
            )
        limit = self.params.supervisor.start_progress_time
        if limit > 0.0 and self._stalled_for >= limit:
            off = distance_to_start(inputs.position, self.params)
            return f"no progress to the start point for {self._stalled_for:.0f} s ({off:.0f} m off)"
        return None

    def _watch_tether(self, inputs: SupervisorInputs, events: list[str]) -> None:
        """Feed the tether-break detector; an event at the update that detects a break."""
        was_broken = self.tether_broken
        phase = self._phase
        self._tether_break.update(
            inputs.t,
            phase,
            phase in TAUT_TETHER_PHASES,
            phase in SLACK_START_PHASES,
            inputs.tether_force,
            inputs.tether_length,
            0.0 if phase in HOVER_PHASES else _norm(inputs.position),
        )
        if self.tether_broken and not was_broken:
            if self._tether_break.cue == "slack":
                cue = f"{inputs.tether_force:.0f} N for {self._tether_break.break_time:g} s"
            else:
                cue = f"drone {_norm(inputs.position):.0f} m out on {inputs.tether_length:.0f} m"
            events.append(f"tether break: {cue} in {phase.name}")

    def _enter(
        self, new: Phase, t: float, events: list[str], *, forward: bool, note: str | None = None
    ) -> None:
        """Leave the current phase for ``new`` at ``t`` [s]: cycle count, log and event."""
        old = self._phase
        if self._next_params is not None:  # a ground tool's values, from this phase on
            self.params, self._next_params = self._next_params, None
            self._tether_break.taut_force = self.params.supervisor.taut_min_force
        notes: list[str] = []
        if note is not None:
            notes.append(note)
        if forward and old is Phase.REENTRY:
            self._completed_cycles += 1
        if new is Phase.TRACTION:
            self._cycle += 1
        if self._cycle > 0:
            notes.append(f"cycle {self._cycle}")
        if forward and old is Phase.REENTRY:
            notes.append(f"{self._completed_cycles}/{self.params.supervisor.cycles} cycles done")
        events.append(f"{old.name} -> {new.name}" + (f" ({', '.join(notes)})" if notes else ""))
        self._log[-1] = self._log[-1]._replace(end=t)
        self._log.append(PhaseRecord(new, t, None))
        self._phase = new
        self._phase_start = t
