"""The failsafe tension hold of the winch: brake the drum to a standstill, but never pull harder
than a hold force and never reel in faster than the tether lets go.

Used by the winch drive when its controller is lost (tools/stack/sim_process.py, failsafe.
winch_timeout) and by the winch controller when the supervisor is lost (groundstation/
winch_station.py, mode HOLD), so both ends of the drum fall back to the same law. In awe_core
because the drive (sim/) and the ground station (groundstation/) may not import each other.

Why this law and not a constant tension: a constant 300 N would pull a hovering or landing drone
(weight 111 N) towards the ground station. Braking the drum holds the taut tether a tethered
flight needs, yields (pays out) above the hold force so the tether is never overloaded, and
leaves a slack tether slack while the drone comes down.
"""

from __future__ import annotations

#: Time constant of the drum's braking to a standstill [s]. Gentle on purpose: a drum braked hard
#: on a slack tether (a drone zooming up in its transition to hover) jerks it taut again; with
#: 0.25 s the winch-lost test flight peaked at 906 N, with 2 s at the figure in
#: docs/reliability_component-loss.md.
HOLD_TIME_CONSTANT = 2.0


def hold_torque(
    tether_force: float,
    drum_speed: float,
    hold_force: float,
    radius: float,
    inertia: float,
    friction: float,
) -> float:
    """Machine torque [N m] (> 0 brakes reel-out) that brings ``drum_speed`` [rad/s, > 0 reels
    out] to zero within HOLD_TIME_CONSTANT, limited to |T| <= ``radius`` x ``hold_force``.

    From the drum equation J w' = F r - T - beta w, the torque for w' = -w / tau is
    T = F r - beta w + J w / tau. With the limit, a tether force above ``hold_force`` [N] turns the
    drum outwards (it yields), and a slack tether is never reeled in by more than the braking of
    a reel-in motion. ``tether_force`` [N] is the load cell; ``radius`` [m], ``inertia``
    [kg m^2] and ``friction`` [N m s] are the drum's (winch.* parameters).
    """
    limit = radius * hold_force
    torque = (
        tether_force * radius - friction * drum_speed + inertia * drum_speed / HOLD_TIME_CONSTANT
    )
    return min(limit, max(-limit, torque))
