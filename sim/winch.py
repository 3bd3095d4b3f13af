"""Winch drum with its electric machine (paper eq. GS_equation): J lambda'' = F r_w - T - beta_f lambda'."""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def applied_torque(command: float, drum_speed: float, max_torque: float, max_power: float) -> float:
    """Machine torque [N m] after the drive's torque and power limits (|T| <= T_max, |T w| <= P_max)."""
    limit = max_torque
    w = abs(drum_speed)
    if w * limit > max_power:
        limit = max_power / w
    if command > limit:
        return limit
    if command < -limit:
        return -limit
    return command


@njit(cache=True, error_model="numpy")
def drum_acceleration(
    tether_force: float,
    torque: float,
    drum_speed: float,
    radius: float,
    inertia: float,
    friction: float,
) -> float:
    """Angular acceleration of the drum [rad/s^2]; positive speed reels out."""
    return (tether_force * radius - torque - friction * drum_speed) / inertia
