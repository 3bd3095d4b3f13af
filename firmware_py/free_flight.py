"""Free-flight controller (slack tether): attitude by LQR on the free-flight Euler set, altitude and
airspeed loops, waypoint navigation with yaw-based steering.

Loop structure (docs/control.md):
- airspeed: thrust along the nose z_B gives the acceleration k_V (V_ref - V) after cancelling the
  observed drag and the weight component;
- altitude: climb-rate reference k_z (z_ref - z) -> flight-path angle gamma_ref -> pitch reference
  theta_f = alpha_trim + gamma_ref + K_gamma (gamma_ref - gamma); the climb-rate (flight-path) loop
  has the paper's altitude pole, the altitude loop is ``flight_path_separation`` times slower;
- steering: yaw-based. The course chi (direction of the ground velocity) turns by the side force of
  the lateral wings, i.e. by side-slip; the heading reference leads the air-relative course by a
  side-slip proportional to the course error, limited to ``max_sideslip``; wings stay level;
- attitude: LQR gain on (Euler error, Euler rate) for each axis, output Euler-rate references mapped
  to body rates with the exact kinematics of the set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import flight_euler_from_dcm
from awe_core.params import Params
from firmware_py.attitude import flight_body_rates, wrap_angle
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]


@dataclass(slots=True)
class FlightSetpoint:
    """Waypoints (x, y) [m] flown in order and repeated when ``loop``; altitude [m]; airspeed
    [m/s]. With no waypoints the course ``course`` [rad] is held."""

    waypoints: list[Array] = field(default_factory=list)
    loop: bool = True
    altitude: float = 30.0
    airspeed: float = 28.0
    course: float = 0.0


def circle_waypoints(radius: float, count: int) -> list[Array]:
    """``count`` points on a circle of ``radius`` [m] about the ground station, anticlockwise from
    its upwind point (-x_F)."""
    angles = math.pi + np.arange(count) * 2 * math.pi / count
    return [radius * np.array([math.cos(a), math.sin(a)]) for a in angles]


@dataclass(frozen=True, slots=True)
class FlightOutput:
    thrust: float
    rate_ref: Array
    angles_ref: Array
    course_ref: float
    waypoint_index: int


class FreeFlightController:
    def __init__(self, params: Params, gains: Gains) -> None:
        c = params.control
        self.params = params
        self.mass = params.drone.mass
        self.g = params.environment.gravity
        self.rho = params.environment.air_density
        self.surface = params.drone.wing_surface
        self.gains = gains
        self.k_climb = gains.flight_altitude  # climb-rate (flight-path) loop pole
        self.k_alt = gains.flight_altitude / c.flight_path_separation
        self.waypoint_index = 0
        self.leg_start: Array | None = None

    def reset(self) -> None:
        self.waypoint_index = 0
        self.leg_start: Array | None = None

    def _course_ref(self, state: VehicleState, sp: FlightSetpoint) -> float:
        """Course to a carrot point ``waypoint_lookahead`` ahead on the current leg (a leg starts
        at the previous waypoint, the first one where free flight began)."""
        if not sp.waypoints:
            return sp.course
        p = state.position[:2]
        if self.leg_start is None:
            self.leg_start = p.copy()
        for _ in range(len(sp.waypoints)):
            end = sp.waypoints[self.waypoint_index][:2]
            leg = end - self.leg_start
            length = float(np.hypot(leg[0], leg[1]))
            u = leg / length if length > 1e-6 else np.zeros(2)
            along = float((p - self.leg_start) @ u)
            near = float(np.hypot(*(end - p))) < self.params.control.waypoint_radius
            last = self.waypoint_index == len(sp.waypoints) - 1 and not sp.loop
            if (along < length and not near) or last:
                break
            self.leg_start = end.copy()
            self.waypoint_index = (self.waypoint_index + 1) % len(sp.waypoints)
        carrot = self.leg_start + u * min(along + self.params.control.waypoint_lookahead, length)
        d = carrot - p
        return math.atan2(d[1], d[0])

    def update(self, state: VehicleState, sp: FlightSetpoint, disturbance: Array) -> FlightOutput:
        """Thrust and rate reference; ``disturbance`` is the observed external acceleration in F
        (in flight mostly lift and drag)."""
        c = self.params.control
        H = state.H
        nose = H[2]
        dist = disturbance
        airspeed = max(state.airspeed, 1.0)
        v = state.velocity
        ground_speed = math.hypot(v[0], v[1])

        # airspeed: thrust along the nose
        a_nose = self.params.control.flight_speed_gain * (sp.airspeed - airspeed)
        thrust = max(self.mass * (a_nose - float(dist @ nose) + self.g * nose[2]), 0.0)

        # altitude -> climb rate -> flight-path angle -> pitch
        climb_ref = self.k_alt * (sp.altitude - state.position[2])
        climb_ref = min(max(climb_ref, -c.max_climb_rate), c.max_climb_rate)
        gamma_ref = math.asin(max(-0.5, min(0.5, climb_ref / airspeed)))
        gamma = math.atan2(v[2], max(ground_speed, 1.0))
        qbar_s = 0.5 * self.rho * airspeed * airspeed * self.surface
        cl_needed = self.mass * self.g * math.cos(gamma_ref) / qbar_s
        alpha_trim = (cl_needed - c.design_cl0) / c.design_cla
        alpha_trim = max(-0.1, min(0.22, alpha_trim))
        k_gamma = max(0.0, self.k_climb / self._path_bandwidth(qbar_s, airspeed) - 1.0)
        theta_ref = alpha_trim + gamma_ref + k_gamma * (gamma_ref - gamma)
        theta_ref = max(-0.5, min(0.6, theta_ref))

        # yaw-based steering: the nose leads the air-relative course by a limited side-slip,
        # proportional to the error of the course over ground
        course_ref = self._course_ref(state, sp)
        course = math.atan2(v[1], v[0]) if ground_speed > 1.0 else course_ref
        air_f = H.T @ state.air_velocity
        air_course = math.atan2(air_f[1], air_f[0])
        lead = c.course_gain * wrap_angle(course_ref - course)
        lead = max(-c.max_sideslip, min(c.max_sideslip, lead))
        heading_ref = air_course + lead

        angles = flight_euler_from_dcm(H)
        angles_ref = np.array([heading_ref, theta_ref, 0.0])
        err = angles_ref - angles
        err[0] = wrap_angle(err[0])
        err[2] = wrap_angle(err[2])
        euler_rates = self._euler_rates(angles, state.rates)
        K = self.gains.flight_attitude
        x = np.empty(6)
        x[0::2] = -err
        x[1::2] = euler_rates
        rate_ref = flight_body_rates(angles, -K @ x)
        return FlightOutput(thrust, rate_ref, angles_ref, course_ref, self.waypoint_index)

    def _path_bandwidth(self, qbar_s: float, airspeed: float) -> float:
        """Flight-path response to pitch, q S dcL/dalpha / (m V) [1/s] (lift-curve lag)."""
        return qbar_s * self.params.control.design_cla / (self.mass * airspeed)

    @staticmethod
    def _euler_rates(angles: Array, rates: Array) -> Array:
        """Euler rates of the free-flight set from body rates (inverse of flight_body_rates)."""
        _, theta, psi = angles
        p, q, r = rates.tolist()
        s_psi, c_psi, s_th, c_th = math.sin(psi), math.cos(psi), math.sin(theta), math.cos(theta)
        d_phi = (c_psi * p - s_psi * q) / c_th
        return np.array([d_phi, s_psi * p + c_psi * q, r - s_th * d_phi])
