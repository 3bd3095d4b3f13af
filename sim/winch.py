"""Winch drum with its electric machine (paper eq. GS_equation): J lambda'' = F r_w - T - beta_f lambda',
and the end of the tether on the drum core (tether.max_length), where the drum stops paying out."""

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


#: Natural frequency [rad/s] of the drum on its end stop: stiff against the flight (a stop within
#: about a centimetre of tether at 2 m/s), slow against the 1 kHz RK4 step (omega dt = 0.2).
END_STOP_FREQUENCY = 200.0


@njit(cache=True, error_model="numpy")
def end_stop_torque(overrun: float, drum_speed: float, radius: float, inertia: float) -> float:
    """Torque [N m] of the drum's end stop, against paying out, once the tether is ``overrun`` [m]
    past its length on the drum: a critically damped spring-damper on the drum angle, zero before
    the end. Critical damping brings a drum that ran into the end back to it without a rebound
    (a damper that let go on the way back would let the drum coast on, reeling in)."""
    if overrun <= 0.0:
        return 0.0
    w = END_STOP_FREQUENCY
    return inertia * w * w * overrun / radius + 2.0 * inertia * w * drum_speed
