"""Power generation as the vehicle sees it: the operator's start and stop requests, which the
flight software passes on to the supervisor (the supervisor flies the pumping cycles), and whether a
generation is running. The ground-tool commands ``AWE_START_GENERATION`` / ``AWE_STOP_GENERATION``
and the mission item of the same number both go through :class:`GenerationControl`.

``AWE_START_GENERATION`` (31011, MAV_CMD_USER_2): param1 cycles (0 or NaN: ``supervisor.cycles``),
param2 strategy (:data:`STRATEGY_CODES` index; NaN or -1: ``supervisor.strategy``).
``AWE_STOP_GENERATION`` (31012, MAV_CMD_USER_3): stop generating and land at the pad.
"""

from __future__ import annotations

from typing import Protocol

#: Operator commands (MAVLink's user range; 31010 is the supervisor's AWE_FLIGHT_COMMAND).
AWE_START_GENERATION = 31011  # MAV_CMD_USER_2
AWE_STOP_GENERATION = 31012  # MAV_CMD_USER_3
#: param2 of AWE_START_GENERATION -> supervisor.strategy. Append-only.
STRATEGY_CODES: tuple[str, ...] = ("free-flight", "rotation", "climb-descend")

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
