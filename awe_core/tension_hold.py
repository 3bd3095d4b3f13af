"""The failsafe tension hold of the winch: brake the drum to a standstill, but never pull harder
than a hold force and never reel in faster than the tether lets go.

Used by the winch drive when its controller is lost (sim/drive_failsafe.py, failsafe.
winch_timeout) and by the winch controller when the supervisor is lost (groundstation/
winch_station.py, mode HOLD), so both ends of the drum fall back to the same law. In awe_core
because the drive (sim/) and the ground station (groundstation/) may not import each other.

Why this law and not a constant tension: a constant 300 N would pull a hovering or landing drone
(weight 111 N) towards the ground station. Braking the drum holds the taut tether a tethered
flight needs, yields (pays out) above the hold force so the tether is never overloaded, and
leaves a slack tether slack while the drone comes down.

Which hold force (:class:`TensionHold`): failsafe.winch_hold_force while the tether is taut, as in
traction; failsafe.winch_slack_hold_force from the moment it has been slack (below
failsafe.tether_break_force for failsafe.tether_break_time), or if it was slack already when the
hold began (a hover). Tried: a hovering drone flying away from the station on a tether held at
300 N was dragged into a climb with its rotors saturated.
"""

from __future__ import annotations

from awe_core.params import Failsafe, Winch

#: Time constant of the drum's braking to a standstill [s]. Gentle on purpose: a drum braked hard
#: on a slack tether (a drone zooming up in its transition to hover) jerks it taut again; with
#: 0.25 s the winch-lost test flight peaked at 906 N, with 2 s at the figure in
#: docs/reliability.md.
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


class TensionHold:
    """The hold law with its hold force chosen by the tether's state (module docstring)."""

    def __init__(self, failsafe: Failsafe, winch: Winch, tether_force: float) -> None:
        """``tether_force`` [N]: the load cell when the hold begins (taut or slack)."""
        self.failsafe = failsafe
        self.winch = winch
        self.taut = tether_force >= failsafe.tether_break_force
        self._slack_for = 0.0  # s

    @property
    def hold_force(self) -> float:
        f = self.failsafe
        return f.winch_hold_force if self.taut else f.winch_slack_hold_force

    def update(self, tether_force: float, drum_speed: float, dt: float) -> float:
        """Torque [N m] for the load cell [N] and drum speed [rad/s] after ``dt`` [s]."""
        f = self.failsafe
        if self.taut:
            self._slack_for = self._slack_for + dt if tether_force < f.tether_break_force else 0.0
            if self._slack_for >= f.tether_break_time:
                self.taut = False  # for good: a drone coming down is not pulled again
        w = self.winch
        return hold_torque(
            tether_force, drum_speed, self.hold_force, w.radius, w.inertia, w.friction
        )
