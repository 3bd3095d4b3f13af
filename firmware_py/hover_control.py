"""Hover cascade (paper section "Low level attitude controller, and hovering and free-flight
controllers"): horizontal position (pole 0.2) -> horizontal speed (pole 1) -> attitude (pole 5) on the
hover Euler set, and altitude (pole 5) -> vertical speed (thrust loop, pole 20).

Outputs the total thrust U1 and the body-rate reference for the low-level rate loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import hover_euler_from_dcm
from awe_core.params import Params
from awe_core.scalar import clip
from firmware_py.attitude import hover_body_rates, wrap_angle
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]


@dataclass(slots=True)
class HoverSetpoint:
    """Target position [m] in F and yaw [rad] (heading of x_B); optional velocity feed-forward
    [m/s]. With ``track_position`` False the horizontal position is not held and the horizontal
    velocity follows ``velocity`` alone (transition: speed reference); ``yaw_rate`` [rad/s] then
    advances the yaw reference."""

    position: Array = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    velocity: Array = field(default_factory=lambda: np.zeros(3))
    track_position: bool = True
    yaw_rate: float = 0.0


class HoverOutput(NamedTuple):
    thrust: float
    rate_ref: Array
    angles_ref: Array
    velocity_ref: Array
    acceleration_ref: Array


class HoverController:
    def __init__(self, params: Params, gains: Gains) -> None:
        c = params.control
        self.mass = params.drone.mass
        self.g = params.environment.gravity
        self.gains = gains
        self.max_tilt = c.max_tilt
        self.max_speed = c.max_hover_speed
        self.max_climb = c.max_climb_rate
        self.max_descent = c.max_descent_rate
        self.max_yaw_rate = c.max_hover_yaw_rate

    def attitude_rates(
        self,
        state: VehicleState,
        phi_ref: float,
        theta_ref: float,
        psi_ref: float,
        yaw_rate: float = 0.0,
    ) -> Array:
        """Attitude loop (pole ``hover_attitude``) on the hover Euler set: Euler-rate references
        k (angle_ref - angle), mapped to body rates; the yaw rate is limited."""
        phi, theta, psi = hover_euler_from_dcm(state.H).tolist()
        k = self.gains.hover_attitude
        d_psi = k * wrap_angle(psi_ref - psi) + yaw_rate
        d_psi = clip(d_psi, -self.max_yaw_rate, self.max_yaw_rate)
        return hover_body_rates(
            (phi, theta, psi), (k * (phi_ref - phi), k * (theta_ref - theta), d_psi)
        )

    def update(self, state: VehicleState, sp: HoverSetpoint, disturbance: Array) -> HoverOutput:
        """Thrust and rate reference; ``disturbance`` is the observed external acceleration in F.

        Written on plain floats: it runs every flight-software step."""
        g = self.gains
        px, py, pz = state.position.tolist()
        vx, vy, vz = state.velocity.tolist()
        dx, dy, dz = disturbance.tolist()
        tx, ty, tz = sp.position.tolist()
        fx_ff, fy_ff, fz_ff = sp.velocity.tolist()

        # horizontal: position -> speed -> acceleration
        vrx, vry = fx_ff, fy_ff
        if sp.track_position:
            vrx += g.hover_position * (tx - px)
            vry += g.hover_position * (ty - py)
        speed = math.hypot(vrx, vry)
        if speed > self.max_speed:
            vrx *= self.max_speed / speed
            vry *= self.max_speed / speed
        ax = g.hover_speed * (vrx - vx)
        ay = g.hover_speed * (vry - vy)
        # vertical: altitude -> vertical speed (thrust loop)
        w_ref = fz_ff + g.hover_altitude * (tz - pz)
        w_ref = min(max(w_ref, -self.max_descent), self.max_climb)
        az = g.thrust * (w_ref - vz)

        m = self.mass
        fx, fy = m * (ax - dx), m * (ay - dy)
        fz = max(m * (az - dz + self.g), 0.1 * m * self.g)
        # The attitude follows the direction of the force with its vertical part at least what
        # holds the altitude (and half the weight): while braking a climb the thrust is small,
        # and its direction would otherwise swing with the vertical demand (tilt references
        # jumping between the limits, and in a strong wind the lean against it lost). The tilt
        # limit stays on f_z: on f_d,z, a hover taking over from fast flight delivered its whole
        # braking force through the tilt and climbed 94 m (docs/control.md).
        fz_dir = max(fz, m * (self.g - dz), 0.5 * m * self.g)
        horizontal = math.hypot(fx, fy)
        limit = fz * math.tan(self.max_tilt)
        if horizontal > limit:
            fx *= limit / horizontal
            fy *= limit / horizontal
        zx, zy, zz = state.H[2].tolist()
        thrust = max(fx * zx + fy * zy + fz * zz, 0.0)

        norm = math.sqrt(fx * fx + fy * fy + fz_dir * fz_dir)
        psi_ref = sp.yaw
        c, s = math.cos(psi_ref), math.sin(psi_ref)
        a = (fx * c + fy * s) / norm
        b = (-fx * s + fy * c) / norm
        phi_ref = math.asin(clip(-b, -1.0, 1.0))
        theta_ref = math.atan2(a, fz_dir / norm)
        rate_ref = self.attitude_rates(state, phi_ref, theta_ref, psi_ref, sp.yaw_rate)
        return HoverOutput(
            thrust,
            rate_ref,
            np.array([phi_ref, theta_ref, psi_ref]),
            np.array([vrx, vry, w_ref]),
            np.array([ax, ay, az]),
        )
