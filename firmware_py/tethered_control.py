"""Taut-tether flight controller (paper section "Taut-tether flight controller").

Keeps the upper wing along the tether (phi_L = theta_L = 0 on the taut-tether Euler set) and turns
the drone about the tether so that the velocity angle nu tracks the reference nu_ref towards the
current target point, each with the tethered-attitude pole (5 rad/s):
    phi_L' = -k phi_L,   theta_L' = -k theta_L,   nu' = k (nu_ref - nu).
The Euler rates become body rates through the kinematics of the set (attitude.tether_body_rates),
plus the rotation rate of the tether frame itself (the drone moves over the sphere).

Velocity angle (paper): nu = atan2(v . L_W, v . L_N), 0 towards the zenith, +pi/2 towards local west.
Reference towards a target (azimuth phi_t, elevation theta_t) from (phi, theta):
    nu_ref = atan2(-(phi_t - phi) cos(theta), theta_t - theta).
The paper prints -(theta_t - theta) in the second argument, the sign of a colatitude convention;
with elevation it would point away from the target (docs/control.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import tether_euler_from_dcm, tether_frame
from awe_core.params import Params
from firmware_py.attitude import tether_body_rates, wrap_angle
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]


def velocity_angle(velocity: Array, L: Array) -> float:
    """nu [rad] of a velocity in F, with L = tether_frame(...) (rows L_T, L_N, L_W)."""
    return math.atan2(float(velocity @ L[2]), float(velocity @ L[1]))


def velocity_angle_reference(
    azimuth: float, elevation: float, target_azimuth: float, target_elevation: float
) -> float:
    """nu_ref [rad] pointing from (azimuth, elevation) towards the target on the sphere."""
    return math.atan2(
        -(target_azimuth - azimuth) * math.cos(elevation), target_elevation - elevation
    )


class FigureEightPlanner:
    """Switching target points: aim at the opposite side once |azimuth| passes the switch
    azimuth, and turn downwards there (down-loops)."""

    def __init__(self, params: Params) -> None:
        t = params.tethered
        self.target_azimuth = t.target_azimuth
        self.target_elevation = t.target_elevation
        self.switch_azimuth = t.switch_azimuth
        self.down = 1.0 if t.loops == "down" else -1.0
        self.side = 1.0  # +1: aiming at positive azimuth
        self.turning = 0.0  # forced turn direction of nu during a loop (0: none)
        self.figures = 0  # completed half figures (side switches)
        self.armed = False

    def reset(self, azimuth: float, nu: float) -> None:
        self.side = 1.0 if math.sin(nu) < 0.0 else -1.0  # keep going the way it flies
        self.turning = 0.0
        # no switch before the drone has once been inside the switch azimuths
        self.armed = abs(azimuth) < self.switch_azimuth

    def target(self, azimuth: float) -> tuple[float, float]:
        if not self.armed:
            self.armed = abs(azimuth) < self.switch_azimuth
            if not self.armed:  # head back towards the middle first
                self.side = -math.copysign(1.0, azimuth)
            return self.side * self.target_azimuth, self.target_elevation
        if self.side > 0 and azimuth > self.switch_azimuth:
            self.side, self.turning = -1.0, -self.down
            self.figures += 1
        elif self.side < 0 and azimuth < -self.switch_azimuth:
            self.side, self.turning = 1.0, self.down
            self.figures += 1
        return self.side * self.target_azimuth, self.target_elevation


@dataclass(frozen=True, slots=True)
class TetheredOutput:
    thrust: float
    rate_ref: Array
    angles: Array  # (phi_L, theta_L, psi_L)
    nu: float
    nu_ref: float
    target: tuple[float, float]


class TetheredController:
    def __init__(self, params: Params, gains: Gains) -> None:
        self.params = params
        self.k = gains.tethered_attitude
        self.max_turn_rate = params.tethered.max_turn_rate
        self.max_sideslip = params.tethered.max_sideslip
        self.lead_gain = params.tethered.lead_gain
        self.pitch_offset = params.tethered.pitch_offset
        self.planner = FigureEightPlanner(params)

    def reset(self, state: VehicleState) -> None:
        p = state.position
        azimuth = math.atan2(p[1], p[0])
        elevation = math.atan2(p[2], math.hypot(p[0], p[1]))
        self.planner.reset(
            azimuth, velocity_angle(state.velocity, tether_frame(elevation, azimuth))
        )

    def update(self, state: VehicleState) -> TetheredOutput:
        p, v = state.position, state.velocity
        x, y, z = p.tolist()
        horizontal = math.hypot(x, y)
        azimuth = math.atan2(y, x)
        elevation = math.atan2(z, horizontal)
        L = tether_frame(elevation, azimuth)
        nu = velocity_angle(v, L)
        target = self.planner.target(azimuth)
        nu_ref = velocity_angle_reference(azimuth, elevation, *target)
        err = wrap_angle(nu_ref - nu)
        turning = self.planner.turning
        if turning != 0.0:
            if abs(err) < math.pi / 2 and err * turning >= 0.0:
                self.planner.turning = 0.0  # the loop is done: back to shortest turns
            elif err * turning < 0.0:
                err += turning * 2.0 * math.pi  # go round the long way: downwards
        angles = tether_euler_from_dcm(state.H, elevation, azimuth)
        phi_l, theta_l, psi_l = angles.tolist()
        k = self.k
        # The nose leads the velocity by a side-slip proportional to the nu error, limited below
        # the lateral wings' stall; nu = pi/2 - psi_L for a drone aligned with the tether.
        lead = max(-self.max_sideslip, min(self.max_sideslip, self.lead_gain * err))
        psi_ref = math.pi / 2 - (nu + lead)
        turn = max(-self.max_turn_rate, min(self.max_turn_rate, k * wrap_angle(psi_ref - psi_l)))
        euler_rates = (-k * phi_l, -k * (theta_l - self.pitch_offset), turn)
        rate_ref = tether_body_rates(angles, euler_rates)
        # rotation of the tether frame: azimuth rate about z_F, elevation rate about L_W
        r2 = x * x + y * y
        d_az = (x * v[1] - y * v[0]) / r2 if r2 > 1e-6 else 0.0
        d_el = (v[2] * horizontal - z * (x * v[0] + y * v[1]) / max(horizontal, 1e-6)) / (
            r2 + z * z
        )
        omega_l = d_az * np.array([0.0, 0.0, 1.0]) + d_el * L[2]
        rate_ref = rate_ref + state.H @ omega_l
        return TetheredOutput(self.params.tethered.thrust, rate_ref, angles, nu, nu_ref, target)
