"""Power generation as the vehicle sees it: the operator's start and stop requests, which the
flight software passes on to the supervisor (the supervisor flies the pumping cycles), and whether a
generation is running. The ground-tool commands ``AWE_START_GENERATION`` / ``AWE_STOP_GENERATION``
and the mission item of the same number both go through :class:`GenerationControl`.

``AWE_START_GENERATION`` (31011, MAV_CMD_USER_2): param1 cycles (0 or NaN: ``supervisor.cycles``),
param2 strategy (:data:`STRATEGY_CODES` index; NaN or -1: ``supervisor.strategy``).
``AWE_STOP_GENERATION`` (31012, MAV_CMD_USER_3): stop generating and land at the pad.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from firmware_py.modes import FlightMode
from links.ground import (  # noqa: F401  (re-exported: the command numbers users look up here)
    AWE_START_GENERATION,
    AWE_STOP_GENERATION,
    STRATEGY_CODES,
    OperatorRequest,
)

Answer = tuple[int, str | None]  # MAV_RESULT, text for STATUSTEXT (None: nothing to say)


class GenerationControl(Protocol):
    """The vehicle's handle on the supervisor's power generation."""

    @property
    def running(self) -> bool:
        """True from an accepted start until the supervisor reports its sequence ended (landed on
        the pad, after the cycles or a stop)."""
        ...

    def start(self, cycles: int | None, strategy: str | None) -> Answer:
        """Ask for power generation (None: the parameter's value); refused when it cannot start
        now (no supervisor, disarmed, in forward flight, already running)."""
        ...

    def stop(self) -> Answer:
        """Stop generating and land at the pad (refused when not running)."""
        ...

    @property
    def phase(self) -> int | None:
        """The supervisor's phase while a generation runs (groundstation.supervisor.Phase), else
        None."""
        ...


class SupervisorGeneration:
    """The vehicle's :class:`GenerationControl`: checks a request against the drone's state, queues
    it for the supervisor (sent with the next telemetry bundle) and follows the phase the supervisor
    reports. Pure: the flight-software process moves the requests and reports.

    ``running`` is true from an accepted start until the supervisor reports its first phase (or
    refuses), and then while it reports a phase (any, IDLE included: it may wait on the pad for
    wind in the window). The supervisor's answer and its first phase come in the same bundle, the
    phase of the instant before the start first, so the answer alone does not end the wait.
    """

    def __init__(self, fsw: FlightSoftwareView, connected: Callable[[], bool]) -> None:
        self.fsw = fsw
        self.connected = connected
        self.outbox: list[OperatorRequest] = []
        self.phase: int | None = None  # the supervisor's phase (None: no generation)
        self._pending = False  # a start sent, no phase reported for it yet

    @property
    def running(self) -> bool:
        return self._pending or self.phase is not None

    def start(self, cycles: int | None, strategy: str | None) -> Answer:
        fsw = self.fsw
        if not self.connected():
            return mavlink.MAV_RESULT_DENIED, "Generation: no supervisor connected"
        if self.running:
            return mavlink.MAV_RESULT_DENIED, "Generation already running"
        if not fsw.armed:
            return mavlink.MAV_RESULT_DENIED, "Generation: arm first"
        if not (fsw.landed or fsw.mode == FlightMode.HOVER):
            return mavlink.MAV_RESULT_DENIED, "Generation: only from the pad or hovering"
        self.outbox.append(OperatorRequest(AWE_START_GENERATION, cycles, strategy))
        self._pending = True
        what = f"{cycles} cycles" if cycles is not None else "default cycles"
        return mavlink.MAV_RESULT_ACCEPTED, f"Requested: {what}, {strategy or 'default'} reentry"

    def stop(self) -> Answer:
        if not self.running:
            return mavlink.MAV_RESULT_DENIED, "Stop generation: not generating"
        self.outbox.append(OperatorRequest(AWE_STOP_GENERATION))
        return mavlink.MAV_RESULT_ACCEPTED, "Stop requested: landing at the pad"

    def take_outbox(self) -> tuple[OperatorRequest, ...]:
        """The requests to send with this telemetry bundle (the outbox is emptied)."""
        out, self.outbox = tuple(self.outbox), []
        return out

    # --- the supervisor's side ------------------------------------------------------------------

    def on_ack(self, command: int, result: int) -> None:
        """The supervisor's COMMAND_ACK for an operator request: a refused start ends the wait."""
        if command == AWE_START_GENERATION and result != mavlink.MAV_RESULT_ACCEPTED:
            self._pending = False

    def on_report(self, name: str, value: float) -> None:
        """A NAMED_VALUE_FLOAT of the supervisor: AWE_PHASE (< 0: none) is the one it follows."""
        if name == "AWE_PHASE":
            self.phase = int(value) if value >= 0 else None
            if self.phase is not None:
                self._pending = False


class FlightSoftwareView(Protocol):
    """What :class:`SupervisorGeneration` reads of the flight software."""

    armed: bool
    landed: bool
    mode: FlightMode
