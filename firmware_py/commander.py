"""The commander's ground-tool side: standard MAVLink commands and PX4 modes onto the flight
software, with the checks that decide whether a request fits the state, and the return-to-launch
sequence. Pure: it gets the MAVLink numbers and the state, and answers MAV_RESULT and a message for
STATUSTEXT; the process sends both.

Power generation (AWE_START_GENERATION / AWE_STOP_GENERATION, firmware_py/generation.py) is the
supervisor's: the commander checks and passes the request on. While a generation runs, Land and
Return stop it (the supervisor flies the paper's landing: glide, transition to hover, back above the
pad, vertical descent), and Hold and Takeoff are refused, because they would leave the supervisor
waiting for a phase the drone no longer flies.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from firmware_py.flight_software import FlightSoftware
from firmware_py.generation import GenerationControl
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from links.ground import (
    AWE_START_GENERATION,
    AWE_STOP_GENERATION,
    PHASE_MODE_TAG,
    PX4_HOLD,
    PX4_LAND,
    PX4_MISSION,
    PX4_RTL,
    PX4_TAKEOFF,
    OperatorRequest,
)
from links.hil import HOME_ALT_M, position_of

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in the air (PX4, MAVSDK kill).
FORCE_DISARM = 21196
#: Return to launch: the point above the pad counts as reached within this distance [m] and below
#: this speed [m/s]; then the landing starts.
RETURN_RADIUS = 1.5
RETURN_SPEED = 0.7
MIN_TAKEOFF_HEIGHT = 2.0  # m


Answer = tuple[int, str | None]  # MAV_RESULT, text for STATUSTEXT (None: nothing to say)
ACCEPTED: Answer = (mavlink.MAV_RESULT_ACCEPTED, None)


def _denied(text: str) -> Answer:
    return mavlink.MAV_RESULT_DENIED, text


class MissionMode(Protocol):
    """What flies Mission mode (``firmware_py.mission_runner.MissionRunner``)."""

    def start(self, state: VehicleState, first: int | None = None) -> Answer: ...


class Commander:
    def __init__(
        self,
        params: Params,
        fsw: FlightSoftware,
        generation: GenerationControl | None = None,
        mission: MissionMode | None = None,
    ) -> None:
        self.fsw = fsw
        self.generation = generation
        self.mission = mission  # None: Mission mode is refused
        self.takeoff_height = params.supervisor.takeoff_altitude
        self.tether_reach = 0.9 * params.tether.max_length  # m: a hover point's farthest distance
        self.pending_takeoff: float | None = None  # asked while disarmed: climbs when armed
        self.returning = False
        self._climb: object | None = None  # the take-off's set-point while it climbs (Takeoff)
        #: the sensor samples are coming (the process says; pre-arm check, PX4's sensor timeout)
        self.sensors_ok = True

    def _hovering(self) -> bool:
        return self.fsw.mode in (FlightMode.HOVER, FlightMode.LAND)

    def _generating(self) -> bool:
        return self.generation is not None and self.generation.running

    # --- commands -----------------------------------------------------------------------------

    def command(self, command: int, p: tuple[float, ...], state: VehicleState) -> Answer | None:
        """Answer a COMMAND_LONG (params 1-7); None: not a commander command."""
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            return self.arm(state) if p[0] == 1 else self.disarm(p[1] == FORCE_DISARM)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            # param7: altitude above mean sea level (PX4); NaN: the take-off altitude parameter
            height = p[6] - HOME_ALT_M if math.isfinite(p[6]) else self.takeoff_height
            return self.takeoff(state, height)
        if command == mavlink.MAV_CMD_NAV_LAND:
            return self.land(state)
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.return_to_launch(state)
        if command == mavlink.MAV_CMD_DO_REPOSITION:
            return self.reposition(state, p)
        if command in (AWE_START_GENERATION, AWE_STOP_GENERATION):
            return self.generation_command(command, p)
        if command == mavlink.MAV_CMD_MISSION_START:
            if self.mission is None:
                return _denied("Mission: not offered by this vehicle")
            first = int(p[0]) if math.isfinite(p[0]) and p[0] >= 0 else None  # param1: first item
            return self.mission.start(state, first)
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            if not (math.isfinite(p[1]) and math.isfinite(p[2])):
                return _denied("set mode: main and sub mode must be numbers")
            return self.set_mode(int(p[1]), int(p[2]), state)
        return None

    def set_mode(self, main: int, sub: int, state: VehicleState, tag: int = 0) -> Answer:
        """A PX4 mode request (DO_SET_MODE or SET_MODE); ``tag``: the low 16 bits of SET_MODE's
        custom_mode, which name one of the vehicle's shown-only modes (links.ground)."""
        mode = (main, sub)
        if tag >= PHASE_MODE_TAG:
            return _denied("AWE phases: start power generation instead")
        if tag:
            return _denied("that mode is entered by the vehicle, not selectable")
        if self._generating() and mode in (PX4_HOLD, PX4_TAKEOFF):
            return _denied("Power generation runs: Land or Return stops it")
        if self._generating() and mode == PX4_MISSION:
            return ACCEPTED  # power generation is what Mission shows: already in it
        if mode == PX4_HOLD:
            if self.fsw.landed:
                return ACCEPTED  # holding on the pad: nothing to do
            if not self._hovering():
                return _denied("Hold: only while hovering (transition to hover first)")
            self.returning = False
            self.fsw.goto(state, state.position.copy(), _yaw_of(self.fsw))
            return ACCEPTED
        if mode == PX4_LAND:
            return self.land(state)
        if mode == PX4_RTL:
            return self.return_to_launch(state)
        if mode == PX4_TAKEOFF:
            return self.takeoff(state, self.takeoff_height)
        if mode == PX4_MISSION:
            if self.mission is None:
                return _denied("Mission: not offered by this vehicle")
            return self.mission.start(state)
        return _denied(f"mode {main}.{sub} is not offered by this vehicle")

    def generation_command(self, command: int, p: tuple[float, ...]) -> Answer:
        """AWE_START_GENERATION (p1 cycles, p2 strategy) or AWE_STOP_GENERATION."""
        if self.generation is None:
            return mavlink.MAV_RESULT_UNSUPPORTED, "Power generation needs the supervisor"
        if command == AWE_STOP_GENERATION:
            return self.generation.stop()
        try:
            request = OperatorRequest.from_params(command, p)
        except ValueError as exc:
            return _denied(f"Generation: {exc}")
        return self.generation.start(request.cycles, request.strategy)

    def arm(self, state: VehicleState) -> Answer:
        fsw = self.fsw
        if fsw.armed:
            return ACCEPTED
        if not fsw.landed:
            return _denied("Arming refused: not on the ground")
        if not self.sensors_ok:
            return _denied("Arming refused: no sensor data (the simulator is silent)")
        fsw.arm()
        if self.pending_takeoff is not None:
            self._take_off(state, self.pending_takeoff)
            self.pending_takeoff = None
        return mavlink.MAV_RESULT_ACCEPTED, "Armed"

    def disarm(self, force: bool) -> Answer:
        fsw = self.fsw
        if not fsw.landed and not force:
            return _denied("Disarming refused: in the air")
        fsw.disarm()
        self.returning = False
        return mavlink.MAV_RESULT_ACCEPTED, "Disarmed"

    def takeoff(self, state: VehicleState, height: float) -> Answer:
        if self._generating():
            return _denied("Takeoff refused: power generation runs")
        if height < MIN_TAKEOFF_HEIGHT:
            return _denied(f"Takeoff refused: {height:.1f} m above home is too low")
        if not self.fsw.landed:
            return _denied("Takeoff refused: already flying")
        if not self.fsw.armed:  # QGroundControl asks for take-off first, then arms
            self.pending_takeoff = height
            return mavlink.MAV_RESULT_ACCEPTED, f"Takeoff to {height:.0f} m on arming"
        self._take_off(state, height)
        return mavlink.MAV_RESULT_ACCEPTED, f"Taking off to {height:.0f} m"

    def _take_off(self, state: VehicleState, height: float) -> None:
        self.fsw.takeoff(state, height)
        self._climb = self.fsw.setpoint

    def land(self, state: VehicleState) -> Answer:
        if self._generating():
            return self.generation.stop()  # type: ignore[union-attr]
        if self.fsw.landed:
            return _denied("Land refused: on the ground")
        if not self._hovering():
            return _denied("Land: only while hovering (transition to hover first)")
        self.returning = False
        self.fsw.land(state)
        return mavlink.MAV_RESULT_ACCEPTED, "Landing"

    def reposition(self, state: VehicleState, p: tuple[float, ...]) -> Answer:
        """DO_REPOSITION (QGroundControl's "Go to location", MAVSDK's goto_location): hover to
        p5 latitude, p6 longitude [deg] (NaN: where it is) at p7 altitude above mean sea level
        [m] (NaN: its height). The heading (p4) is kept: the hover yaw sets where the upper wing
        faces, which the tether geometry decides here. Not farther from the pad than the tether."""
        if self._generating():
            return _denied("Reposition refused: power generation runs")
        if self.fsw.landed:
            return _denied("Reposition refused: on the ground (take off first)")
        if self.fsw.mode != FlightMode.HOVER:
            return _denied("Reposition: only while hovering")
        x, y, z = (float(c) for c in state.position)
        if math.isfinite(p[4]) and math.isfinite(p[5]):
            x, y = position_of(round(p[4] * 1e7), round(p[5] * 1e7))
        if math.isfinite(p[6]):
            z = p[6] - HOME_ALT_M
        if z < MIN_TAKEOFF_HEIGHT:
            return _denied(f"Reposition refused: {z:.1f} m above home is too low")
        reach = self.tether_reach
        if math.sqrt(x * x + y * y + z * z) > reach:
            return _denied(f"Reposition refused: farther than {reach:.0f} m from the pad")
        self.returning = False
        self.fsw.goto(state, np.array([x, y, z]), _yaw_of(self.fsw))
        return mavlink.MAV_RESULT_ACCEPTED, f"Going to {x:.0f}, {y:.0f}, {z:.0f} m"

    def return_to_launch(self, state: VehicleState) -> Answer:
        if self._generating():
            return self.generation.stop()  # type: ignore[union-attr]
        if self.fsw.landed:
            return _denied("Return refused: on the ground")
        if not self._hovering():
            return _denied("Return: only while hovering (transition to hover first)")
        height = max(float(state.position[2]), self.takeoff_height)
        self.fsw.goto(state, np.array([0.0, 0.0, height]), _yaw_of(self.fsw))
        self.returning = True
        return mavlink.MAV_RESULT_ACCEPTED, "Returning to the pad"

    # --- every step -------------------------------------------------------------------------

    def shown_mode(self) -> tuple[int, int] | None:
        """The PX4 mode a user's request put the vehicle in, while it lasts: Takeoff until the
        climb ends, Return until the landing starts; None: the flight mode says what it does."""
        if self.returning:
            return PX4_RTL
        if self._climb is not None and not self._climb_taken_over():
            return PX4_TAKEOFF
        return None

    def _climb_taken_over(self) -> bool:
        """Another request has replaced the take-off's set-point (or mode)."""
        return self.fsw.mode != FlightMode.HOVER or self.fsw.setpoint is not self._climb

    def step(self, state: VehicleState) -> str | None:
        """Advance the take-off and return-to-launch sequences; returns a message when the return
        lands."""
        # the take-off is over within 0.5 m of its height (PX4's Takeoff then holds)
        if self._climb is not None and (
            self._climb_taken_over() or state.position[2] > self.fsw.setpoint.position[2] - 0.5
        ):
            self._climb = None
        if not self.returning:
            return None
        if self.fsw.mode != FlightMode.HOVER:
            self.returning = False  # something else took over
            return None
        x, y, _ = state.position.tolist()
        if math.hypot(x, y) < RETURN_RADIUS and state.ground_speed < RETURN_SPEED:
            self.returning = False
            self.fsw.land(state, np.array([0.0, 0.0, 0.0]))
            return "Above the pad: landing"
        return None


def _yaw_of(fsw: FlightSoftware) -> float:
    return float(fsw.setpoint.yaw)
