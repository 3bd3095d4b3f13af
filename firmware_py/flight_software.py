"""The flight software as one pure object stepped at a fixed rate: commander (modes, landed
detection), mode controllers, rate loop and mixer. The process that runs it (MAVLink, scheduling)
is thin and lives elsewhere; the in-process runner calls :meth:`FlightSoftware.step` directly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import hover_euler_from_dcm
from awe_core.params import Params
from awe_core.rotor_geometry import si_coefficients
from firmware_py.disturbance import DisturbanceObserver
from firmware_py.free_flight import FlightSetpoint, FreeFlightController
from firmware_py.gains import Gains
from firmware_py.hover_control import HoverController, HoverSetpoint
from firmware_py.mixer import ControlAllocator, dynamic_pressure
from firmware_py.modes import FlightMode
from firmware_py.rate_control import RateController
from firmware_py.tethered_control import TetheredController, TetheredPattern
from firmware_py.transition import TransitionController
from firmware_py.vehicle_state import VehicleState
from firmware_py.yaw_shaping import YawMomentShaper

Array = NDArray[np.float64]

# The modes the fixed-rate step tests, looked up once (an enum member's lookup costs ~70 ns in
# Python 3.11; the step makes about ten)
_IDLE, _HOVER, _LAND, _TETHERED = (
    FlightMode.IDLE,
    FlightMode.HOVER,
    FlightMode.LAND,
    FlightMode.TETHERED,
)
_HOVER_MODES = (FlightMode.HOVER, FlightMode.LAND)
_TRANSITION_MODES = (FlightMode.TRANSITION_FORWARD, FlightMode.TRANSITION_BACK)
#: free flight and the back transition keep their thrust in the allocation (see _output)
_THRUST_KEPT_MODES = (FlightMode.FREE_FLIGHT, FlightMode.TRANSITION_BACK)

#: Landing: descent speed near the pad [m/s] and the height below which it applies [m].
LANDING_SPEED = 0.3
LANDING_SLOW_HEIGHT = 4.0
#: Touchdown: within this height of resting on the gear [m], slower than this [m/s], this long [s].
TOUCHDOWN_HEIGHT = 0.08
TOUCHDOWN_SPEED = 0.15
TOUCHDOWN_TIME = 0.5
#: Ground contact in LAND: the rotors spool down once the lowest corner is this close to the pad
#: [m], four flight-software steps at the descent speed. At TOUCHDOWN_HEIGHT (8 cm) a level drone
#: fell the last centimetres at half its weight and touched down at 0.5-0.8 m/s in light wind; a
#: tilted one touched before the spool-down.
CONTACT_HEIGHT = 0.005
#: From ground contact the collective thrust ramps from half the weight to zero over this [s]:
#: the whole weight on the feet, for the friction that holds the drone on the pad in a strong
#: wind (with half of it, at 12 m/s the drone slid downwind at 1.8 m/s and never landed).
SPOOL_DOWN_TIME = 1.0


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
    disturbance: Array = field(default_factory=lambda: np.zeros(3))
    transition_angle: float = 0.0
    waypoint_index: int = 0
    tethered_angles: Array = field(default_factory=lambda: np.zeros(3))
    velocity_angle: float = 0.0
    velocity_angle_ref: float = 0.0
    landed: bool = True
    half_figures: int = 0  # side switches of the tethered pattern since it started


@dataclass(frozen=True)
class _Tuning:
    """The controllers built from one tree, ready to be swapped in (FlightSoftware.retune)."""

    params: Params
    gains: Gains
    rate_loop: RateController
    hover: HoverController
    flight: FreeFlightController
    transition: TransitionController
    tethered: TetheredController


class FlightSoftware:
    def __init__(self, params: Params) -> None:
        self.params = params
        self.gains = Gains.from_poles(params.control)
        c = params.control
        self.dt = 1.0 / c.rate_hz
        self.rate_loop = RateController(params.drone.inertia, self.gains.rates, c.max_body_rate)
        self.allocator = ControlAllocator(params)
        _, drag_coeff, _ = si_coefficients(params.propellers)
        self.yaw_shaper = YawMomentShaper(
            params.propellers.rotor_inertia,
            drag_coeff,
            params.propellers.motor_time_constant,
            self.dt,
        )
        self._rotor_speeds = [0.0, 0.0, 0.0, 0.0]
        self.observer = DisturbanceObserver(
            params.drone.mass,
            params.environment.gravity,
            c.disturbance_time_constant,
            params.propellers.motor_time_constant,
        )
        self.hover = HoverController(params, self.gains)
        self.flight = FreeFlightController(params, self.gains)
        self.transition = TransitionController(params, self.gains)
        self.tethered = TetheredController(params, self.gains)
        self._after_transition = FlightMode.FREE_FLIGHT
        self.mode = FlightMode.IDLE
        self.armed = False
        self.setpoint = HoverSetpoint()
        self.flight_setpoint = FlightSetpoint(altitude=30.0, airspeed=c.flight_speed)
        self.pad = np.array([0.0, 0.0, params.ground.gear_height])
        ground = params.ground  # the contact box: the airframe's corners, the lower four its feet
        self._gear = (ground.gear_half_x, ground.gear_half_y, ground.gear_height)
        self.landed = True
        self.delivered_thrust = 0.0
        self._touchdown_timer = 0.0
        self._contact_time = 0.0
        self.telemetry = Telemetry()
        self._pending: _Tuning | None = None  # a retune waiting for the next mode entry

    # --- tuning (ground tools' PARAM_SET) -------------------------------------------------------

    def retune(self, params: Params) -> None:
        """Take the controller groups of ``params`` now: new gains, new controllers.

        Only at a point where no controller carries state that matters: on the ground, or at a
        mode entry (the entered mode's controller is re-initialised there anyway). The
        disturbance observer keeps its estimate (only its time constant changes); the rate loop
        and the hover cascade hold no state; a taut-tether pattern the supervisor asked for is
        kept. The plant groups and ``control.rate_hz`` (the schedule) must not change."""
        self._swap_in(self._prepare(params))

    def retune_at_next_mode(self, params: Params) -> None:
        """Build the controllers of ``params`` now and swap them in at the next mode entry (in
        flight: bumpless). The swap costs microseconds; the gains (an LQR) are computed here."""
        self._pending = self._prepare(params)

    @property
    def pending_params(self) -> Params | None:
        """The tree of a retune waiting for the next mode entry (None: none)."""
        return None if self._pending is None else self._pending.params

    def _prepare(self, params: Params) -> _Tuning:
        if params.control.rate_hz != self.params.control.rate_hz:
            raise ValueError("control.rate_hz cannot change in a run (it sets the schedule)")
        c = params.control
        # the gains (an LQR: ~10 ms) come from the pole_* and lqr_* fields alone
        keys = [f.name for f in dataclasses.fields(c) if f.name.startswith(("pole_", "lqr_"))]
        old = self.params.control
        same = all(getattr(c, k) == getattr(old, k) for k in keys)
        gains = self.gains if same else Gains.from_poles(c)
        return _Tuning(
            params,
            gains,
            RateController(params.drone.inertia, gains.rates, c.max_body_rate),
            HoverController(params, gains),
            FreeFlightController(params, gains),
            TransitionController(params, gains),
            TetheredController(params, gains),
        )

    def _swap_in(self, t: _Tuning) -> None:
        pattern = self.tethered.pattern
        if pattern != TetheredPattern.traction(self.params):  # the supervisor's: keep it
            t.tethered.set_pattern(pattern)
        self.params, self.gains = t.params, t.gains
        self.rate_loop, self.hover, self.flight = t.rate_loop, t.hover, t.flight
        self.transition, self.tethered = t.transition, t.tethered
        self.observer.time_constant = t.params.control.disturbance_time_constant
        self._pending = None

    def _mode_entry(self) -> None:
        """A mode is entered: a waiting retune takes effect now."""
        if self._pending is not None:
            self._swap_in(self._pending)

    # --- commands (the commander's inputs; later also reached over MAVLink) ---------------------

    def arm(self) -> None:
        self.armed = True

    def disarm(self) -> None:
        self._mode_entry()
        self.armed = False
        self.mode = FlightMode.IDLE

    def takeoff(self, state: VehicleState, height: float) -> None:
        self.arm()
        self.goto(state, np.array([state.position[0], state.position[1], height]), _yaw(state))

    def goto(self, state: VehicleState, position: Array, yaw: float) -> None:
        """Hover to ``position`` [m] in F with heading ``yaw`` [rad] of the upper wing x_B."""
        self._mode_entry()
        self.mode = FlightMode.HOVER
        self.setpoint = HoverSetpoint(position=np.array(position, dtype=float), yaw=yaw)

    def land(self, state: VehicleState, position: Array | None = None) -> None:
        """Descend onto ``position`` (x, y; default straight down) and disarm on touchdown."""
        target = state.position if position is None else np.asarray(position, dtype=float)
        self._mode_entry()
        self.mode = FlightMode.LAND
        self._contact_time = 0.0  # s on the ground in this landing
        self.setpoint = HoverSetpoint(
            position=np.array([target[0], target[1], state.position[2]]), yaw=self.setpoint.yaw
        )

    def transition_to_flight(
        self, state: VehicleState, setpoint: FlightSetpoint, tethered: bool = False
    ) -> None:
        """Pitch over from hover towards the side the upper wing faces away from, then fly free
        (``setpoint``) or, with ``tethered``, on the taut tether."""
        self.flight_setpoint = setpoint
        self._mode_entry()
        self.transition.start(state, forward=True, tethered=tethered)
        self._after_transition = FlightMode.TETHERED if tethered else FlightMode.FREE_FLIGHT
        self.mode = FlightMode.TRANSITION_FORWARD

    def fly_tethered(self, state: VehicleState) -> None:
        """Taut-tether flight towards the figure-of-eight target points."""
        self._mode_entry()
        self.tethered.reset(state)
        self.mode = FlightMode.TETHERED

    def fly_tethered_pattern(self, state: VehicleState, pattern: TetheredPattern) -> None:
        """Aim taut-tether flight at ``pattern``: in taut-tether flight at once (bumpless), in a
        tethered transition when it ends; otherwise enter taut-tether flight now."""
        if self.mode == FlightMode.TETHERED:
            self.tethered.set_pattern(pattern, state)
        elif (
            self.mode == FlightMode.TRANSITION_FORWARD
            and self._after_transition == FlightMode.TETHERED
        ):
            self.tethered.set_pattern(pattern)
        else:
            self.tethered.set_pattern(pattern)
            self.fly_tethered(state)

    def fly_free(self, state: VehicleState, setpoint: FlightSetpoint) -> None:
        """Free flight (slack tether) on ``setpoint``: from taut-tether or free flight at once
        (the LQR attitude loop rolls the wings level), from hover through the forward
        transition, in a forward transition when it ends."""
        self.flight_setpoint = setpoint
        if self.mode in (FlightMode.TETHERED, FlightMode.FREE_FLIGHT):
            self._mode_entry()
            self.flight.reset()
            self.mode = FlightMode.FREE_FLIGHT
        elif self.mode == FlightMode.TRANSITION_FORWARD:
            self._after_transition = FlightMode.FREE_FLIGHT
        elif self.mode == FlightMode.HOVER:
            self.transition_to_flight(state, setpoint)

    def fly(self, setpoint: FlightSetpoint) -> None:
        """New free-flight set-point (waypoints, altitude, airspeed)."""
        self.flight_setpoint = setpoint
        if self.mode == FlightMode.FREE_FLIGHT:
            self.flight.reset()

    def transition_to_hover(self, state: VehicleState) -> None:
        """Pitch up from free flight, slow down and hover where the speed has decayed."""
        self._mode_entry()
        self.transition.start(state, forward=False)
        self.mode = FlightMode.TRANSITION_BACK

    # --- the fixed-rate step ----------------------------------------------------------------

    def step(self, state: VehicleState) -> Telemetry:
        """One loop: returns the telemetry whose ``rotor_speeds`` and ``surfaces`` are the
        actuator commands."""
        dt = self.dt
        tm = self.telemetry
        self._update_landed(state, dt)
        if not self.armed or self.mode == _IDLE:
            self.delivered_thrust = 0.0
            return self._output(state, 0.0, np.zeros(3), np.zeros(3), ground=True)

        if self.landed and self.mode == _HOVER:
            self.observer.reset(self.delivered_thrust)  # the pad's reaction is no disturbance
        dist = self.observer.update(state.acceleration, state.H, self.delivered_thrust, dt)
        tm.disturbance = dist

        if self.mode == _LAND:
            height = state.position[2] - self.pad[2]
            c = self.params.control
            speed = LANDING_SPEED if height < LANDING_SLOW_HEIGHT else c.max_descent_rate
            self.setpoint.position[2] = state.position[2]
            self.setpoint.velocity = np.array([0.0, 0.0, -speed])
            if self.landed:
                self.disarm()
                return self.step(state)
            if self._contact_time > 0.0 or self._height_above_rest(state) < CONTACT_HEIGHT:
                # ground contact: stop fighting the pad's reaction, spool down until landed
                self._contact_time += self.dt
                share = 0.5 * max(0.0, 1.0 - self._contact_time / SPOOL_DOWN_TIME)
                thrust = share * self.params.drone.mass * self.params.environment.gravity
                return self._output(state, thrust, np.zeros(3), np.zeros(3), ground=True)

        if self.mode in _HOVER_MODES:
            out = self.hover.update(state, self.setpoint, dist)
            tm.angles_ref = out.angles_ref
            tm.position_ref = self.setpoint.position.copy()
            tm.velocity_ref = out.velocity_ref
            return self._output(state, out.thrust, out.rate_ref, None)

        if self.mode in _TRANSITION_MODES:
            out = self.transition.update(state, dist, dt)
            tm.transition_angle = out.sigma
            result = self._output(state, out.thrust, out.rate_ref, None)
            if out.done:
                self._end_transition(state)
            return result

        if self.mode == _TETHERED:
            out_t = self.tethered.update(state)
            tm.angles_ref = np.array([0.0, 0.0, out_t.nu_ref])
            tm.tethered_angles = out_t.angles
            tm.velocity_angle = out_t.nu
            tm.velocity_angle_ref = out_t.nu_ref
            tm.half_figures = self.tethered.planner.figures
            return self._output(state, out_t.thrust, out_t.rate_ref, None)

        out = self.flight.update(state, self.flight_setpoint, dist)
        tm.angles_ref = out.angles_ref
        tm.waypoint_index = out.waypoint_index
        tm.position_ref = np.array([math.nan, math.nan, out.altitude_ref])
        return self._output(state, out.thrust, out.rate_ref, None)

    def _end_transition(self, state: VehicleState) -> None:
        if self.mode == FlightMode.TRANSITION_FORWARD:
            if state.airspeed >= self.params.control.transition_min_airspeed:
                if self._after_transition == FlightMode.TETHERED:
                    self.fly_tethered(state)
                else:
                    self._mode_entry()
                    self.flight.reset()
                    self.mode = FlightMode.FREE_FLIGHT
        elif (
            state.airspeed < self.params.control.hover_engage_airspeed
            or state.ground_speed < self.params.control.hover_engage_ground_speed
        ):
            # at the hover attitude and slow through the air (or over the ground, held by a
            # braked tether in a strong wind): the hover cascade brakes what speed is left
            self._mode_entry()
            self.mode = FlightMode.HOVER
            self.setpoint = HoverSetpoint(position=state.position.copy(), yaw=_yaw(state))

    def _output(
        self,
        state: VehicleState,
        thrust: float,
        rate_ref: Array,
        moment: Array | None,
        ground: bool = False,
    ) -> Telemetry:
        """Rate loop (unless ``moment`` is given) and allocation; fills the telemetry."""
        tm = self.telemetry
        if moment is None:
            rate_ref, moment = self.rate_loop.limited_update(rate_ref, state.rates)
        if ground and thrust == 0.0:
            rotor_speeds, surfaces, delivered, scale = np.zeros(4), np.zeros(3), 0.0, 1.0
        else:
            qbar = dynamic_pressure(self.params.environment.air_density, state.airspeed)
            mean_speed = sum(self._rotor_speeds) / 4.0
            # free flight and the back transition keep the thrust: raised to make room for the
            # moments it would push the drone along the nose (out of 30 m/s taut flight the
            # pitch-up ran the rotors at 2.9 g and zoomed the drone up 120-170 m)
            keep_thrust = self.mode in _THRUST_KEPT_MODES
            inflow = float(state.air_velocity[2])
            # the shaper's drag-torque slope 2 c w is c (2 w - g_Q V) in axial inflow
            drag_speed = mean_speed - 0.5 * self.allocator.torque_inflow_gain * inflow
            alloc = self.allocator.allocate(
                thrust,
                moment,
                qbar,
                move_thrust=not keep_thrust,
                rotor_yaw_filter=lambda m: self.yaw_shaper.shape(m, drag_speed),
                inflow=inflow,
                mean_rotor_speed=mean_speed,
            )
            rotor_speeds, surfaces = alloc.rotor_speeds, alloc.surfaces
            delivered, scale = alloc.thrust, alloc.moment_scale
        self.delivered_thrust = delivered  # the observer must see what the rotors deliver
        self._rotor_speeds = rotor_speeds.tolist()
        tm.mode = self.mode
        tm.thrust = delivered
        tm.moment = moment
        tm.rate_ref = rate_ref
        tm.rotor_speeds = rotor_speeds
        tm.surfaces = surfaces
        tm.moment_scale = scale
        tm.landed = self.landed
        return tm

    def _height_above_rest(self, state: VehicleState) -> float:
        """Height [m] of the centre of gravity above where it would rest at the current attitude,
        on the lowest corner of the contact box: 0 at the first contact, level or tilted (it
        lands tilted into a strong wind)."""
        H = state.H  # rows: body axes in F
        gx, gy, gz = self._gear
        rest = gx * abs(H[0, 2]) + gy * abs(H[1, 2]) + gz * abs(H[2, 2])
        return float(state.position[2]) - (self.pad[2] - gz) - rest

    def _update_landed(self, state: VehicleState, dt: float) -> None:
        near = state.position[2] < self.pad[2] + TOUCHDOWN_HEIGHT
        # (the speed only near the pad: this runs every step)
        if near and state.ground_speed < TOUCHDOWN_SPEED:
            self._touchdown_timer += dt
        else:
            self._touchdown_timer = 0.0
            if not near:
                self.landed = False
        if self._touchdown_timer >= TOUCHDOWN_TIME:
            self.landed = True


def _yaw(state: VehicleState) -> float:
    """Hover-set yaw: heading of the upper wing x_B in the horizontal plane [rad]."""
    return float(hover_euler_from_dcm(state.H)[2])
