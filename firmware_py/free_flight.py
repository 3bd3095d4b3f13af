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
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import flight_euler_from_dcm
from awe_core.params import Params
from awe_core.scalar import clip
from firmware_py.attitude import flight_body_rates, wrap_angle
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState, angle_of_attack

Array = NDArray[np.float64]


@dataclass(slots=True)
class FlightSetpoint:
    """Waypoints (x, y) [m] flown in order and repeated when ``loop``; altitude [m]; airspeed
    [m/s]. With no waypoints the course ``course`` [rad] is held.

    ``slope`` [-]: the altitude reference rises by this much per metre of horizontal distance
    from the last waypoint (a cone about it: a glide gets down to ``altitude`` only there; 0:
    level)."""

    waypoints: list[Array] = field(default_factory=list)
    loop: bool = True
    altitude: float = 30.0
    airspeed: float = 28.0
    course: float = 0.0
    slope: float = 0.0


def circle_waypoints(radius: float, count: int) -> list[Array]:
    """``count`` points on a circle of ``radius`` [m] about the ground station, anticlockwise from
    its upwind point (-x_F)."""
    angles = math.pi + np.arange(count) * 2 * math.pi / count
    return [radius * np.array([math.cos(a), math.sin(a)]) for a in angles]


class FlightOutput(NamedTuple):
    thrust: float
    rate_ref: Array
    angles_ref: Array
    course_ref: float
    waypoint_index: int
    altitude_ref: float  # m, the set-point's altitude, on the cone if it has a slope


class FreeFlightController:
    def __init__(self, params: Params, gains: Gains) -> None:
        c = params.control
        self.params = params
        self.mass = params.drone.mass
        self.g = params.environment.gravity
        self.rho = params.environment.air_density
        self.surface = params.drone.wing_surface
        self.gains = gains
        self._gain = gains.flight_attitude.tolist()  # the LQR gain (3 x 6) as plain floats
        self.k_climb = gains.flight_altitude  # climb-rate (flight-path) loop pole
        self.k_alt = gains.flight_altitude / c.flight_path_separation
        self.waypoint_index = 0
        self.leg_start: tuple[float, float] | None = None  # (x, y) in F [m]

    def reset(self) -> None:
        self.waypoint_index = 0
        self.leg_start = None

    def _course_ref(self, state: VehicleState, sp: FlightSetpoint) -> float:
        """Course to a carrot point ``waypoint_lookahead`` ahead on the current leg (a leg starts
        at the previous waypoint, the first one where free flight began)."""
        if not sp.waypoints:
            return sp.course
        px, py = state.position[:2].tolist()
        if self.leg_start is None:
            self.leg_start = (px, py)
        sx, sy = self.leg_start
        for _ in range(len(sp.waypoints)):
            ex, ey = sp.waypoints[self.waypoint_index][:2].tolist()
            lx, ly = ex - sx, ey - sy
            length = math.hypot(lx, ly)
            ux, uy = (lx / length, ly / length) if length > 1e-6 else (0.0, 0.0)
            along = (px - sx) * ux + (py - sy) * uy
            near = math.hypot(ex - px, ey - py) < self.params.control.waypoint_radius
            last = self.waypoint_index == len(sp.waypoints) - 1 and not sp.loop
            if (along < length and not near) or last:
                break
            self.leg_start = sx, sy = ex, ey
            self.waypoint_index = (self.waypoint_index + 1) % len(sp.waypoints)
        ahead = min(along + self.params.control.waypoint_lookahead, length)
        return math.atan2(sy + uy * ahead - py, sx + ux * ahead - px)

    def update(self, state: VehicleState, sp: FlightSetpoint, disturbance: Array) -> FlightOutput:
        """Thrust and rate reference; ``disturbance`` is the observed external acceleration in F
        (in flight mostly lift and drag). On plain floats: it runs every flight-software step."""
        c = self.params.control
        H = state.H.tolist()  # rows x_B, y_B, z_B in F
        nx, ny, nz = H[2]  # the nose
        dx, dy, dz = np.asarray(disturbance).tolist()
        bx, by, bz = state.air_velocity.tolist()
        airspeed = max(math.sqrt(bx * bx + by * by + bz * bz), 1.0)
        vx, vy, vz = state.velocity.tolist()
        ground_speed = math.hypot(vx, vy)

        # airspeed: thrust along the nose
        a_nose = c.flight_speed_gain * (sp.airspeed - airspeed)
        thrust = max(self.mass * (a_nose - (dx * nx + dy * ny + dz * nz) + self.g * nz), 0.0)

        # altitude -> climb rate -> flight-path angle -> pitch
        altitude_ref, altitude_rate = self.altitude_reference(state, sp)
        climb_ref = altitude_rate + self.k_alt * (altitude_ref - float(state.position[2]))
        climb_ref = clip(climb_ref, -c.max_climb_rate, c.max_climb_rate)
        gamma_ref = math.asin(clip(climb_ref / airspeed, -0.5, 0.5))
        gamma = math.atan2(vz, max(ground_speed, 1.0))
        qbar_s = 0.5 * self.rho * airspeed * airspeed * self.surface
        cl_needed = self.mass * self.g * math.cos(gamma_ref) / qbar_s
        alpha_trim = (cl_needed - c.design_cl0) / c.design_cla
        alpha_trim = clip(alpha_trim, -0.1, 0.22)
        k_gamma = max(0.0, self.k_climb / self._path_bandwidth(qbar_s, airspeed) - 1.0)
        theta_ref = alpha_trim + gamma_ref + k_gamma * (gamma_ref - gamma)
        theta_ref = clip(theta_ref, -0.5, 0.6)
        # beyond c_L's maximum more pitch gives less lift: a climb demand would hold the drone
        # stalled (a glide at 25 deg, L/D 2); so no higher than where alpha reaches the limit
        angles = flight_euler_from_dcm(H).tolist()
        theta_ref = min(theta_ref, angles[1] + c.flight_max_alpha - angle_of_attack(bx, bz))

        # yaw-based steering: the nose leads the air-relative course by a limited side-slip,
        # proportional to the error of the course over ground
        course_ref = self._course_ref(state, sp)
        course = math.atan2(vy, vx) if ground_speed > 1.0 else course_ref
        # the air-relative velocity in F (H^T v_B): its course
        air_x = H[0][0] * bx + H[1][0] * by + H[2][0] * bz
        air_y = H[0][1] * bx + H[1][1] * by + H[2][1] * bz
        air_course = math.atan2(air_y, air_x)
        lead = c.course_gain * wrap_angle(course_ref - course)
        lead = clip(lead, -c.max_sideslip, c.max_sideslip)
        heading_ref = air_course + lead

        angles_ref = (heading_ref, theta_ref, 0.0)
        err = (
            wrap_angle(heading_ref - angles[0]),
            theta_ref - angles[1],
            wrap_angle(-angles[2]),
        )
        euler_rates = self._euler_rates(angles, state.rates).tolist()
        # LQR on the state (-err_0, rate_0, -err_1, rate_1, -err_2, rate_2): -K x
        x = (-err[0], euler_rates[0], -err[1], euler_rates[1], -err[2], euler_rates[2])
        u = [-sum(k * xi for k, xi in zip(row, x, strict=True)) for row in self._gain]
        rate_ref = flight_body_rates(angles, u)
        return FlightOutput(
            thrust, rate_ref, np.array(angles_ref), course_ref, self.waypoint_index, altitude_ref
        )

    def altitude_reference(self, state: VehicleState, sp: FlightSetpoint) -> tuple[float, float]:
        """Altitude reference [m] and its rate [m/s] as the drone moves: ``sp.altitude`` plus
        ``sp.slope`` times the horizontal distance to the last waypoint (the rate fed forward, so
        that a glide down the cone does not lag it by rate / k_alt)."""
        if sp.slope <= 0.0 or not sp.waypoints:
            return sp.altitude, 0.0
        ex, ey = sp.waypoints[-1][:2].tolist()
        px, py = state.position[:2].tolist()
        vx, vy = state.velocity[:2].tolist()
        dx, dy = px - ex, py - ey
        distance = math.hypot(dx, dy)
        rate = (dx * vx + dy * vy) / distance if distance > 1e-6 else 0.0
        return sp.altitude + sp.slope * distance, sp.slope * rate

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
