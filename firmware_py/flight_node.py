"""The flight software as a component of the stack: estimator on the HIL samples, the commander's
ground commands, the fixed-rate step and what goes back (actuator controls, ground telemetry, log
rows). No I/O and no clock: the firmware process and the in-process runner both drive it.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from awe_core.rotor_geometry import RPM_TO_RAD_S
from firmware_py.flight_software import FlightSoftware, Telemetry
from firmware_py.free_flight import FlightSetpoint, circle_waypoints
from firmware_py.tethered_control import Pattern, TetheredPattern
from firmware_py.vehicle_state import VehicleState
from links.ground import Action, DroneCommand, DroneTelemetry
from links.hil import ActuatorControls, HilEstimator, HilSample

#: Columns of the flight software's log rows (set-points and commands; angles in rad).
FLIGHT_COLUMNS = (
    "t",
    "mode",
    "x_ref",
    "y_ref",
    "z_ref",
    "roll_h_ref",
    "pitch_h_ref",
    "yaw_h_ref",
    "p_ref",
    "q_ref",
    "r_ref",
    "thrust",
    "rotor1_cmd_rpm",
    "rotor2_cmd_rpm",
    "rotor3_cmd_rpm",
    "rotor4_cmd_rpm",
    "surface_x",
    "surface_y",
    "surface_z",
    "moment_scale",
    "transition_angle",
    "waypoint",
    "nu",
    "nu_ref",
    "landed",
    "moment_x",
    "moment_y",
    "moment_z",
    "vx_ref",
    "vy_ref",
    "vz_ref",
    "half_figures",
)


class SteppedFlightSoftware(Protocol):
    """What the node needs of the flight software (tests substitute single loops)."""

    dt: float

    def step(self, state: VehicleState) -> Telemetry: ...


class FlightNode:
    def __init__(
        self, params: Params, flight_software: SteppedFlightSoftware | None = None
    ) -> None:
        self.params = params
        self.fsw = FlightSoftware(params) if flight_software is None else flight_software
        self.estimator = HilEstimator(params)
        self.state: VehicleState | None = None
        self.sample: HilSample | None = None
        self.time_usec = 0
        self.telemetry = Telemetry()

    def receive(self, sample: HilSample) -> VehicleState:
        """Estimate the state from one HIL sample (the next step and commands use it)."""
        self.state = self.estimator.estimate(sample)
        self.sample = sample
        self.time_usec = sample.time_usec
        return self.state

    def ground_telemetry(self) -> DroneTelemetry:
        """The supervisor's view at the last sample (flight-software status as of its last step)."""
        s = self._state()
        fsw = self.fsw
        return DroneTelemetry.rounded(
            self.time_usec,
            tuple(s.position.tolist()),  # type: ignore[arg-type]
            tuple(s.velocity.tolist()),  # type: ignore[arg-type]
            s.airspeed,
            bool(getattr(fsw, "armed", False)),
            bool(getattr(fsw, "landed", True)),
            self.telemetry.mode,
            self.telemetry.waypoint_index,
        )

    def command(self, cmd: DroneCommand) -> int:
        """Apply one ground command; returns the MAV_RESULT of its COMMAND_ACK."""
        fsw = self.fsw
        if not isinstance(fsw, FlightSoftware):
            return mavlink.MAV_RESULT_UNSUPPORTED
        s = self._state()
        a, p = cmd.action, cmd.args
        if a == Action.ARM:
            fsw.arm()
        elif a == Action.DISARM:
            if not fsw.landed:
                return mavlink.MAV_RESULT_DENIED
            fsw.disarm()
        elif a == Action.TAKEOFF:
            fsw.takeoff(s, p[0])
        elif a == Action.HOVER_TO:
            fsw.goto(s, np.array(p[0:3]), p[3])
        elif a == Action.LAND:
            target = None if not (math.isfinite(p[0]) and math.isfinite(p[1])) else p[0:2]
            fsw.land(s, None if target is None else np.array([*target, 0.0]))
        elif a == Action.TRANSITION_TO_FLIGHT:
            if p[1] < 1 or p[0] <= 0:
                return mavlink.MAV_RESULT_DENIED
            setpoint = FlightSetpoint(
                waypoints=circle_waypoints(p[0], int(p[1])), altitude=p[2], airspeed=p[3]
            )
            fsw.transition_to_flight(s, setpoint)
        elif a == Action.TRANSITION_TO_TETHERED:
            fsw.transition_to_flight(s, FlightSetpoint(), tethered=True)
        elif a == Action.FLY_TETHERED:
            fsw.fly_tethered(s)
        elif a == Action.TRANSITION_TO_HOVER:
            fsw.transition_to_hover(s)
        elif a == Action.FLY_FREE:
            slope = p[4] if len(p) > 4 else 0.0  # (optional)
            if p[3] <= 0 or slope < 0:
                return mavlink.MAV_RESULT_DENIED
            waypoint = np.array([p[0], p[1]])
            setpoint = FlightSetpoint(
                waypoints=[waypoint], loop=False, altitude=p[2], airspeed=p[3], slope=slope
            )
            fsw.fly_free(s, setpoint)
        elif a == Action.FLY_TETHERED_PATTERN:
            if p[0] not in Pattern._value2member_map_ or not 0.0 < p[1] < math.pi / 2:
                return mavlink.MAV_RESULT_DENIED
            pattern = TetheredPattern(Pattern(int(p[0])), p[1], p[2], p[3], p[4])
            fsw.fly_tethered_pattern(s, pattern)
        else:
            return mavlink.MAV_RESULT_UNSUPPORTED
        return mavlink.MAV_RESULT_ACCEPTED

    def step(self) -> ActuatorControls:
        """One fixed-rate step on the last sample; returns the actuator controls."""
        self.telemetry = tm = self.fsw.step(self._state())
        armed = bool(getattr(self.fsw, "armed", True))
        return ActuatorControls.encode(
            self.time_usec, tm.rotor_speeds, tm.surfaces, armed, self.params
        )

    def _state(self) -> VehicleState:
        if self.state is None:
            raise RuntimeError("flight software: no HIL sample received yet")
        return self.state

    def log_row(self) -> list[float]:
        tm = self.telemetry
        return [
            self.time_usec * 1e-6,
            int(tm.mode),
            *tm.position_ref.tolist(),
            *tm.angles_ref.tolist(),
            *tm.rate_ref.tolist(),
            tm.thrust,
            *(np.asarray(tm.rotor_speeds) / RPM_TO_RAD_S).tolist(),
            *np.asarray(tm.surfaces).tolist(),
            tm.moment_scale,
            tm.transition_angle,
            tm.waypoint_index,
            tm.velocity_angle,
            tm.velocity_angle_ref,
            float(tm.landed),
            *np.asarray(tm.moment, dtype=float).tolist(),
            *np.asarray(tm.velocity_ref, dtype=float).tolist(),
            tm.half_figures,
        ]
