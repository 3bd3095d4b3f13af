"""The flight software as one pure object stepped at a fixed rate: commander (modes, landed
detection), mode controllers, rate loop and mixer. The process that runs it (MAVLink, scheduling)
is thin and lives elsewhere; the in-process runner calls :meth:`FlightSoftware.step` directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Params
from firmware_py.gains import Gains
from firmware_py.hover_control import HoverController, HoverSetpoint
from firmware_py.mixer import ControlAllocator, dynamic_pressure
from firmware_py.modes import FlightMode
from firmware_py.rate_control import RateController
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]

#: Landing: descent speed near the pad [m/s] and the height below which it applies [m].
LANDING_SPEED = 0.4
LANDING_SLOW_HEIGHT = 4.0
#: Touchdown: within this height of resting on the gear [m], slower than this [m/s], for this long [s].
TOUCHDOWN_HEIGHT = 0.08
TOUCHDOWN_SPEED = 0.15
TOUCHDOWN_TIME = 0.5


@dataclass(slots=True)
class Telemetry:
    """What the flight software decided this step (for logs and ground tools)."""

    mode: FlightMode = FlightMode.IDLE
    thrust: float = 0.0
    moment: Array = field(default_factory=lambda: np.zeros(3))
    rate_ref: Array = field(default_factory=lambda: np.zeros(3))
    angles_ref: Array = field(default_factory=lambda: np.zeros(3))
    position_ref: Array = field(default_factory=lambda: np.zeros(3))
    velocity_ref: Array = field(default_factory=lambda: np.zeros(3))
    rotor_speeds: Array = field(default_factory=lambda: np.zeros(4))
    surfaces: Array = field(default_factory=lambda: np.zeros(3))
    moment_scale: float = 1.0
    landed: bool = True


class FlightSoftware:
    def __init__(self, params: Params) -> None:
        self.params = params
        self.gains = Gains.from_poles(params.control)
        c = params.control
        self.dt = 1.0 / c.rate_hz
        self.rate_loop = RateController(params.drone.inertia, self.gains.rates, c.max_body_rate)
        self.allocator = ControlAllocator(params)
        self.hover = HoverController(params, self.gains)
        self.mode = FlightMode.IDLE
        self.armed = False
        self.setpoint = HoverSetpoint()
        self.pad = np.array([0.0, 0.0, params.ground.gear_height])
        self.landed = True
        self._touchdown_timer = 0.0
        self.telemetry = Telemetry()

    # --- commands (the commander's inputs; later also reached over MAVLink) ---------------------

    def arm(self) -> None:
        self.armed = True

    def disarm(self) -> None:
        self.armed = False
        self.mode = FlightMode.IDLE

    def takeoff(self, state: VehicleState, height: float) -> None:
        self.arm()
        self.goto(state, np.array([state.position[0], state.position[1], height]),
                  self._yaw(state))

    def goto(self, state: VehicleState, position: Array, yaw: float) -> None:
        if self.mode not in (FlightMode.HOVER,):
            self.hover.reset(state)
        self.mode = FlightMode.HOVER
        self.setpoint = HoverSetpoint(position=np.array(position, dtype=float), yaw=yaw)

    def land(self, state: VehicleState, position: Array | None = None) -> None:
        """Descend onto ``position`` (x, y; default straight down) and disarm on touchdown."""
        target = state.position if position is None else np.asarray(position, dtype=float)
        self.mode = FlightMode.LAND
        self.setpoint = HoverSetpoint(
            position=np.array([target[0], target[1], state.position[2]]), yaw=self.setpoint.yaw
        )

    @staticmethod
    def _yaw(state: VehicleState) -> float:
        return math.atan2(state.H[0, 1], state.H[0, 0])

    # --- the fixed-rate step ----------------------------------------------------------------

    def step(self, state: VehicleState) -> Telemetry:
        """One loop: returns the telemetry whose ``rotor_speeds`` and ``surfaces`` are the
        actuator commands."""
        dt = self.dt
        tm = self.telemetry
        self._update_landed(state, dt)
        if not self.armed or self.mode == FlightMode.IDLE:
            tm.mode = FlightMode.IDLE
            tm.rotor_speeds = np.zeros(4)
            tm.surfaces = np.zeros(3)
            tm.thrust = 0.0
            tm.landed = self.landed
            return tm

        sp = self.setpoint
        if self.mode == FlightMode.LAND:
            height = state.position[2] - self.pad[2]
            speed = LANDING_SPEED if height < LANDING_SLOW_HEIGHT else self.params.control.max_descent_rate
            sp.position[2] = state.position[2]
            sp.velocity = np.array([0.0, 0.0, -speed])
            if self.landed:
                self.disarm()
                return self.step(state)
            if state.position[2] < self.pad[2] + TOUCHDOWN_HEIGHT:
                # ground contact: stop fighting the pad's reaction, spool down until landed
                return self._spool_down(state)
        if self.landed and self.mode == FlightMode.HOVER:
            self.hover.observer.reset(self.hover.last_thrust)  # ground reaction is no disturbance
        out = self.hover.update(state, sp, dt)
        moment = self.rate_loop.update(out.rate_ref, state.rates)
        qbar = dynamic_pressure(self.params.environment.air_density, state.airspeed)
        alloc = self.allocator.allocate(out.thrust, moment, qbar)
        self.hover.last_thrust = alloc.thrust  # the observer must see what the rotors deliver

        tm.mode = self.mode
        tm.thrust = alloc.thrust
        tm.moment = moment
        tm.rate_ref = out.rate_ref
        tm.angles_ref = out.angles_ref
        tm.position_ref = sp.position.copy()
        tm.velocity_ref = out.velocity_ref
        tm.rotor_speeds = alloc.rotor_speeds
        tm.surfaces = alloc.surfaces
        tm.moment_scale = alloc.moment_scale
        tm.landed = self.landed
        return tm

    def _spool_down(self, state: VehicleState) -> Telemetry:
        tm = self.telemetry
        thrust = 0.5 * self.params.drone.mass * self.params.environment.gravity
        alloc = self.allocator.allocate(thrust, np.zeros(3), 0.0)
        tm.mode = self.mode
        tm.thrust = alloc.thrust
        tm.moment = np.zeros(3)
        tm.rate_ref = np.zeros(3)
        tm.rotor_speeds = alloc.rotor_speeds
        tm.surfaces = np.zeros(3)
        tm.landed = self.landed
        return tm

    def _update_landed(self, state: VehicleState, dt: float) -> None:
        near = state.position[2] < self.pad[2] + TOUCHDOWN_HEIGHT
        slow = float(np.linalg.norm(state.velocity)) < TOUCHDOWN_SPEED
        if near and slow:
            self._touchdown_timer += dt
        else:
            self._touchdown_timer = 0.0
            if not near:
                self.landed = False
        if self._touchdown_timer >= TOUCHDOWN_TIME:
            self.landed = True
