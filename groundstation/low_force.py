"""Winch low-force controller (paper section "Low tether force").

Keeps the unrolled tether a constant extra length Delta L longer than the drone's distance, so that the
tether stays slack without piling up: L_ref = |p_F| + Delta L. The paper uses a PD with a filtered
derivative; here the derivative is taken from the measured reel speed and the drone's radial speed (no
filter needed), and the gains follow from the drum model J lambda'' = -T - beta_f lambda' (tether slack):
with L = L_0 + r_w lambda, T = -(J/r_w)(w_n^2 e + 2 zeta w_n e') - beta_f lambda' gives
e'' + 2 zeta w_n e' + w_n^2 e = L''_ref for e = L_ref - L (the reference acceleration is not fed
forward: the slack Delta L absorbs the small lag while the drone accelerates).

The PD is written as a speed loop: T = -k_d (v_cmd - L') - beta_f lambda' with the reel-speed command
v_cmd = d' + (k_p / k_d) e, which is the same law. The reel-in bound saturates v_cmd at
-max_reel_in_speed (reel-out is not bounded: a pulling tether must be paid out). The saturation is a
continuous function of the state, so the torque has no step when it engages or releases (bumpless),
and the law has no state to wind up. Bounding the speed rather than rate-limiting L_ref keeps the
law stateless and pure, and bounds what matters: the drum's stored energy 1/2 J (v / r_w)^2 that a
tether snapping taut must absorb (docs/winch.md, "The low-force law's reel-in bound").

Reel-out is bounded only near the tether's end: v_cmd <= sqrt(2 a (L_max - L)) with a =
low_force.end_deceleration, so that a drone blown away (a stalled free-flight reentry in wind shear
drifted downwind at 15 m/s) is caught by a tether that comes taut gradually, not snapped taut at the
drum's end (docs/winch.md, "The end of the tether").
"""

from __future__ import annotations

import math

from awe_core.params import LowForce, Winch
from awe_core.scalar import clip


def limit_torque(torque: float, drum_speed: float, winch: Winch) -> float:
    """Clamp a torque command [N m] to the machine's torque and power limits."""
    limit = winch.max_torque
    if abs(drum_speed) * limit > winch.max_power:
        limit = winch.max_power / abs(drum_speed)
    return clip(torque, -limit, limit)


class LowForceController:
    """Torque command [N m] (> 0 brakes reel-out) that tracks L_ref = |p| + Delta L, reeling in
    no faster than ``low_force.max_reel_in_speed``."""

    def __init__(self, low_force: LowForce, winch: Winch, max_length: float = math.inf) -> None:
        """``max_length``: the tether's full length [m] (tether.max_length), where the reel-out
        bound (low_force.end_deceleration) stops the drum."""
        self.config = low_force
        self.winch = winch
        self.max_length = max_length
        wn, zeta = low_force.natural_frequency, low_force.damping_ratio
        self.kp = winch.inertia / winch.radius * wn * wn  # N m per m of length error
        self.kd = winch.inertia / winch.radius * 2.0 * zeta * wn  # N m per m/s

    def length_reference(self, drone_position: tuple[float, float, float]) -> float:
        """L_ref = |p| + Delta L [m] for the drone's position p in F [m]."""
        return math.sqrt(sum(c * c for c in drone_position)) + self.config.extra_length

    def speed_command(
        self,
        tether_length: float,
        drone_position: tuple[float, float, float],
        drone_velocity: tuple[float, float, float],
    ) -> float:
        """Reel-speed command v_cmd = d' + (k_p / k_d)(L_ref - L) [m/s] (> 0 reels out), bounded
        below by -max_reel_in_speed, for the length L [m] and the drone's position and velocity in
        F [m, m/s]."""
        distance = math.sqrt(sum(c * c for c in drone_position))
        radial_speed = (
            sum(p * v for p, v in zip(drone_position, drone_velocity, strict=True)) / distance
            if distance > 1e-6
            else 0.0
        )
        error = distance + self.config.extra_length - tether_length
        command = radial_speed + self.kp / self.kd * error
        brake = self.config.end_deceleration
        if brake > 0.0 and command > 0.0:  # stop paying out at the tether's end
            room = max(self.max_length - tether_length, 0.0)
            command = min(command, math.sqrt(2.0 * brake * room))
        return max(command, -self.config.max_reel_in_speed)

    def update(
        self,
        tether_length: float,
        reel_speed: float,
        drone_position: tuple[float, float, float],
        drone_velocity: tuple[float, float, float],
    ) -> float:
        """Torque for the measured length L [m], reel speed L' [m/s] and the drone's position and
        velocity in F [m, m/s]."""
        command = self.speed_command(tether_length, drone_position, drone_velocity)
        drum_speed = reel_speed / self.winch.radius
        # friction compensated (the drum model has -beta_f lambda'), as in groundstation/winch_laws.py
        torque = -self.kd * (command - reel_speed) - self.winch.friction * drum_speed
        return limit_torque(torque, drum_speed, self.winch)
