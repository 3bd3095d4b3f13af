"""The flight software's link failsafes, pure: link monitors with timeouts, and what the vehicle
does when the supervisor or the ground tools fall silent (docs/reliability.md).

Supervisor lost (no supervisor message for failsafe.supervisor_timeout of simulated time, and of
wall-clock time where the process gives it, or the process gave up waiting for it in lockstep):

1. HOLD: keep the flight mode as it is (taut-tether flight keeps its figure of eight, a hover
   keeps its point; no new manoeuvre) for failsafe.supervisor_land_delay [s, simulated];
2. from forward flight (free flight, taut-tether, a forward transition), TRANSITION to hover
   through the existing transition-back;
3. LAND on the spot below (the hover cascade's vertical landing, which disarms on touchdown);
4. DONE: on the ground, disarmed. Once the supervisor has also been silent for
   supervisor_timeout + supervisor_land_delay, the firmware process exits 0 (the run's end when
   the supervisor is not coming back; a drone lost its supervisor on the pad waits that long).

A supervisor heard again during HOLD clears the failsafe; once the vehicle transitions or lands,
the landing goes on and the supervisor's flight commands are refused until it is on the ground.

Ground link lost (a ground tool heard before, then silent failsafe.ground_link_timeout [s, wall
clock, as the tools' own timeouts]): failsafe.ground_link_action = "continue" (only a
STATUSTEXT) or "land" (what a ground tool's Land would do: a running power generation stops
with the supervisor's landing; else the same transition and landing on the spot as above).

Each step's STATUSTEXT is in the output's ``messages``. No clock and no I/O: the times come in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

from awe_core.params import Failsafe
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState

#: Modes left through the transition back to hover before the landing.
FORWARD_MODES = frozenset(
    {FlightMode.TRANSITION_FORWARD, FlightMode.FREE_FLIGHT, FlightMode.TETHERED}
)


class LinkMonitor:
    """Silence detector for one link: lost once it was heard and then silent ``timeout`` [s] (or
    declared lost by the caller, e.g. a lockstep wait that gave up). Given a second clock (the
    wall clock of a process paced at K times real time), the silence must last ``timeout`` on
    both, so that a short stall at K > 1 is not taken for a loss."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.last: float | None = None  # time [s] of the last message
        self.last_wall: float | None = None  # its wall-clock time [s], when given
        self._declared = False

    def heard(self, t: float, wall: float | None = None) -> None:
        """A message arrived at time ``t`` [s] (wall clock ``wall`` [s], if it counts too)."""
        self.last = t
        self.last_wall = wall
        self._declared = False

    def declare_lost(self) -> None:
        self._declared = True

    @property
    def seen(self) -> bool:
        return self.last is not None

    def lost(self, t: float, wall: float | None = None) -> bool:
        """The link is lost at time ``t`` [s] (never before it was first heard)."""
        if self.last is None:
            return False
        if self._declared:
            return True
        silent = t - self.last > self.timeout
        if silent and wall is not None and self.last_wall is not None:
            silent = wall - self.last_wall > self.timeout
        return silent


class Step(Enum):
    """Where a failsafe landing is."""

    NORMAL = "normal"
    HOLD = "hold"
    TRANSITION = "transition"
    LAND = "land"
    DONE = "done"


class Action(Enum):
    """What the firmware process must do to the flight software now."""

    TRANSITION_TO_HOVER = "transition to hover"
    LAND = "land on the spot"
    STOP_GENERATION = "stop the power generation"


@dataclass(frozen=True)
class VehicleView:
    """What the failsafe reads of the vehicle."""

    mode: FlightMode
    armed: bool
    landed: bool
    generating: bool = False  # a supervisor's power generation runs (ground-link "land")


@dataclass
class FailsafeOutput:
    actions: list[Action] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)  # STATUSTEXT (long ones go in chunks)


class LandingSequence:
    """Transition to hover if in forward flight, then land on the spot; ``cause`` names it in the
    STATUSTEXT ("Supervisor lost", "Ground link lost")."""

    def __init__(self, cause: str) -> None:
        self.cause = cause
        self.step = Step.NORMAL

    @property
    def active(self) -> bool:
        return self.step in (Step.TRANSITION, Step.LAND)

    def start(self, v: VehicleView, out: FailsafeOutput) -> None:
        if not v.armed:
            self._done(v, out)
        elif v.mode in FORWARD_MODES:
            self.step = Step.TRANSITION
            out.actions.append(Action.TRANSITION_TO_HOVER)
            out.messages.append(f"{self.cause}: transition to hover")
        else:
            self._land(v, out)

    def update(self, v: VehicleView, out: FailsafeOutput) -> None:
        if self.step is Step.TRANSITION and v.mode == FlightMode.HOVER:
            self._land(v, out)
        elif self.step is Step.LAND and not v.armed:
            self._done(v, out)
        elif self.step is Step.LAND and v.mode not in (FlightMode.LAND, FlightMode.IDLE):
            self._land(v, out)  # something else took over (a ground tool): land again

    def _land(self, v: VehicleView, out: FailsafeOutput) -> None:
        self.step = Step.LAND
        if v.mode != FlightMode.LAND:  # a landing already under way goes on
            out.actions.append(Action.LAND)
        out.messages.append(f"{self.cause}: landing on the spot")

    def _done(self, v: VehicleView, out: FailsafeOutput) -> None:
        self.step = Step.DONE
        where = "landed" if v.landed else "on the ground"
        out.messages.append(f"{self.cause}: {where}, disarmed")


class LinkFailsafe:
    """Both link failsafes of the vehicle. Call :meth:`update` every flight-software step."""

    def __init__(self, config: Failsafe) -> None:
        self.config = config
        self.supervisor = LinkMonitor(config.supervisor_timeout)
        self.ground = LinkMonitor(config.ground_link_timeout)
        self.supervisor_landing = LandingSequence("Supervisor lost")
        self.ground_landing = LandingSequence("Ground link lost")
        self._hold_until: float | None = None  # simulated time [s] the HOLD ends
        self._ground_lost = False

    @property
    def supervisor_step(self) -> Step:
        if self._hold_until is not None:
            return Step.HOLD
        return self.supervisor_landing.step

    @property
    def landing(self) -> bool:
        """A failsafe transition or landing runs: refuse the supervisor's flight commands."""
        return self.supervisor_landing.active or self.ground_landing.active

    def supervisor_done(self, t: float) -> bool:
        """Landed and disarmed after the supervisor was lost, and it has been silent at least
        supervisor_timeout + supervisor_land_delay at ``t`` [s]: the vehicle's part is over (so a
        short silence while it waits disarmed on the pad does not end anything)."""
        if self.supervisor_landing.step is not Step.DONE or self._hold_until is not None:
            return False
        last = self.supervisor.last
        quiet = self.config.supervisor_timeout + self.config.supervisor_land_delay
        return last is not None and t - last >= quiet

    def update(self, t: float, wall: float, v: VehicleView) -> FailsafeOutput:
        """``t``: simulated time [s] (the supervisor monitor's clock and the hold delay);
        ``wall``: the wall clock [s] (the ground-tool monitor's, and the supervisor monitor's
        second clock when it was heard with one)."""
        out = FailsafeOutput()
        self._update_supervisor(t, wall, v, out)
        self._update_ground(wall, v, out)
        return out

    def _update_supervisor(
        self, t: float, wall: float, v: VehicleView, out: FailsafeOutput
    ) -> None:
        seq = self.supervisor_landing
        lost = self.supervisor.lost(t, wall)
        if self._hold_until is not None:
            if not lost:
                self._hold_until = None
                out.messages.append("Supervisor back: failsafe cleared")
            elif t >= self._hold_until:
                self._hold_until = None
                seq.start(v, out)
            return
        if seq.step is Step.NORMAL and lost:
            if not v.armed:
                seq.start(v, out)  # disarmed: nothing to hold
                return
            self._hold_until = t + self.config.supervisor_land_delay
            out.messages.append(
                f"Supervisor lost: hold {v.mode.name} {self.config.supervisor_land_delay:g} s"
            )
        elif seq.active:
            seq.update(v, out)
        elif seq.step is Step.DONE and not lost:
            seq.step = Step.NORMAL  # a supervisor again, the vehicle on the ground: normal
            out.messages.append("Supervisor back")

    def _update_ground(self, wall: float, v: VehicleView, out: FailsafeOutput) -> None:
        lost = self.ground.lost(wall)
        if lost and not self._ground_lost:
            self._ground_lost = True
            action = self.config.ground_link_action
            out.messages.append(f"Ground link lost: {action}")
            if action == "land" and v.armed:
                if v.generating:  # the supervisor's own landing (glide, hover, pad)
                    out.actions.append(Action.STOP_GENERATION)
                else:
                    self.ground_landing.start(v, out)
        elif not lost and self._ground_lost:
            self._ground_lost = False
            out.messages.append("Ground link back")
        elif self.ground_landing.active:
            self.ground_landing.update(v, out)


class FlightSoftwareCommands(Protocol):
    """What the failsafe's actions call (firmware_py.flight_software.FlightSoftware)."""

    mode: FlightMode
    armed: bool
    landed: bool

    def transition_to_hover(self, state: VehicleState) -> None: ...

    def land(self, state: VehicleState, position: None = None) -> None: ...


def view_of(fsw: FlightSoftwareCommands, generating: bool = False) -> VehicleView:
    return VehicleView(fsw.mode, fsw.armed, fsw.landed, generating)


def apply_actions(
    actions: list[Action],
    fsw: FlightSoftwareCommands,
    state: VehicleState,
    stop_generation: Callable[[], object] | None = None,
) -> None:
    """Carry out the failsafe's actions on the flight software (both wirings use this)."""
    for action in actions:
        if action is Action.TRANSITION_TO_HOVER:
            fsw.transition_to_hover(state)
        elif action is Action.LAND:
            fsw.land(state)
        elif action is Action.STOP_GENERATION and stop_generation is not None:
            stop_generation()
