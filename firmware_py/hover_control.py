"""Hover cascade (paper section "Low level attitude controller, and hovering and free-flight
controllers"): horizontal position (pole 0.2) -> horizontal speed (pole 1) -> attitude (pole 5) on the
hover Euler set, and altitude (pole 5) -> vertical speed (thrust loop, pole 20).

Outputs the total thrust U1 and the body-rate reference for the low-level rate loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import hover_euler_from_dcm
from awe_core.params import Params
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


@dataclass(frozen=True, slots=True)
class HoverOutput:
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

    def update(self, state: VehicleState, sp: HoverSetpoint, disturbance: Array) -> HoverOutput:
        """Thrust and rate reference; ``disturbance`` is the observed external acceleration in F."""
        g = self.gains
        p, v = state.position, state.velocity
        z_axis = state.H[2]
        dist = disturbance

        # horizontal: position -> speed -> acceleration
        v_ref = np.array(sp.velocity, dtype=float)
        if sp.track_position:
            v_ref[:2] += g.hover_position * (sp.position[:2] - p[:2])
        speed = math.hypot(v_ref[0], v_ref[1])
        if speed > self.max_speed:
            v_ref[:2] *= self.max_speed / speed
        a_ref = np.zeros(3)
        a_ref[:2] = g.hover_speed * (v_ref[:2] - v[:2])
        # vertical: altitude -> vertical speed (thrust loop)
        w_ref = sp.velocity[2] + g.hover_altitude * (sp.position[2] - p[2])
        w_ref = min(max(w_ref, -self.max_descent), self.max_climb)
        v_ref[2] = w_ref
        a_ref[2] = g.thrust * (w_ref - v[2])

        f = self.mass * (a_ref - dist + np.array([0.0, 0.0, self.g]))
        f[2] = max(f[2], 0.1 * self.mass * self.g)
        horizontal = math.hypot(f[0], f[1])
        if horizontal > f[2] * math.tan(self.max_tilt):
            f[:2] *= f[2] * math.tan(self.max_tilt) / horizontal
        thrust = max(float(f @ z_axis), 0.0)

        n = f / np.linalg.norm(f)
        psi_ref = sp.yaw
        a = n[0] * math.cos(psi_ref) + n[1] * math.sin(psi_ref)
        b = -n[0] * math.sin(psi_ref) + n[1] * math.cos(psi_ref)
        angles_ref = np.array([math.asin(max(-1.0, min(1.0, -b))), math.atan2(a, n[2]), psi_ref])
        angles = hover_euler_from_dcm(state.H)
        err = angles_ref - angles
        err[2] = wrap_angle(err[2])
        euler_rates = g.hover_attitude * err + np.array([0.0, 0.0, sp.yaw_rate])
        euler_rates[2] = max(-self.max_yaw_rate, min(self.max_yaw_rate, euler_rates[2]))
        rate_ref = hover_body_rates(angles, euler_rates)
        return HoverOutput(thrust, rate_ref, angles_ref, v_ref, a_ref)
