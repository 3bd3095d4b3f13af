"""Winch low-force controller (paper section "Low tether force").

Keeps the unrolled tether a constant extra length Delta L longer than the drone's distance, so that the
tether stays slack without piling up: L_ref = |p_F| + Delta L. The paper uses a PD with a filtered
derivative; here the derivative is taken from the measured reel speed and the drone's radial speed (no
filter needed), and the gains follow from the drum model J lambda'' = -T - beta_f lambda' (tether slack):
with L = L_0 + r_w lambda, T = -(J/r_w)(w_n^2 e + 2 zeta w_n e') + beta_f lambda' gives
e'' + 2 zeta w_n e' + w_n^2 e = L''_ref for e = L_ref - L (the reference acceleration is not fed
forward: the slack Delta L absorbs the small lag while the drone accelerates).
"""

from __future__ import annotations

import math

from awe_core.params import LowForce, Winch


def limit_torque(torque: float, drum_speed: float, winch: Winch) -> float:
    """Clamp a torque command [N m] to the machine's torque and power limits."""
    limit = winch.max_torque
    if abs(drum_speed) * limit > winch.max_power:
        limit = winch.max_power / abs(drum_speed)
    return max(-limit, min(limit, torque))


class LowForceController:
    """Torque command [N m] (> 0 brakes reel-out) that tracks L_ref = |p| + Delta L."""

    def __init__(self, low_force: LowForce, winch: Winch) -> None:
        self.config = low_force
        self.winch = winch
        wn, zeta = low_force.natural_frequency, low_force.damping_ratio
        self.kp = winch.inertia / winch.radius * wn * wn  # N m per m of length error
        self.kd = winch.inertia / winch.radius * 2.0 * zeta * wn  # N m per m/s

    def length_reference(self, drone_position: tuple[float, float, float]) -> float:
        return math.sqrt(sum(c * c for c in drone_position)) + self.config.extra_length

    def update(
        self,
        tether_length: float,
        reel_speed: float,
        drone_position: tuple[float, float, float],
        drone_velocity: tuple[float, float, float],
    ) -> float:
        """Torque for the measured length L [m], reel speed L' [m/s] and the drone's position and
        velocity in F [m, m/s]."""
        distance = math.sqrt(sum(c * c for c in drone_position))
        radial_speed = (
            sum(p * v for p, v in zip(drone_position, drone_velocity, strict=True)) / distance
            if distance > 1e-6
            else 0.0
        )
        error = distance + self.config.extra_length - tether_length
        error_rate = radial_speed - reel_speed
        drum_speed = reel_speed / self.winch.radius
        torque = -(self.kp * error + self.kd * error_rate) + self.winch.friction * drum_speed
        return limit_torque(torque, drum_speed, self.winch)
