"""The winch controller as one object: the three laws of the paper and the mode that selects one.

Low force (slack tether while hovering and in free-flight reentry), generation (traction),
taut-tether reentry (speed control) and brake (after a tether break: the drum is held still, no
reeling at speed with nothing on it). The supervisor sets the mode; every change re-initialises
the law that takes over, so a hand-over starts from the current measurement. HOLD is the failsafe
the winch process enters by itself when the supervisor is lost (awe_core/tension_hold.py).
"""

from __future__ import annotations

from typing import NamedTuple

from awe_core.params import Params
from awe_core.tension_hold import TensionHold
from groundstation.low_force import LowForceController
from groundstation.supervisor import WinchMode
from groundstation.winch_laws import GenerationController, ReentryController


class WinchMeasurement(NamedTuple):
    """What the winch controller reads: drum and load cell, and the drone's estimated position
    and velocity in F (for the low-force length reference). A NamedTuple: made at every winch
    instant, its constructor is three times cheaper than a frozen dataclass's."""

    tether_length: float  # m
    reel_speed: float  # m/s, > 0 reels out
    tether_force: float  # N
    drone_position: tuple[float, float, float]  # m
    drone_velocity: tuple[float, float, float]  # m/s


class WinchStation:
    def __init__(self, params: Params) -> None:
        self.retune_low_force(params)
        self.retune_laws(params)
        self.winch = params.winch
        self.failsafe = params.failsafe
        self.dt = 1.0 / params.winch_control.rate_hz
        self.hold: TensionHold | None = None
        self.mode = WinchMode.LOW_FORCE

    def retune_low_force(self, params: Params) -> None:
        """Take ``params.low_force`` now: the law holds no state (gains and the extra length
        only), so a new value is safe at any time; a new extra length steps the length
        reference, which the PD takes up at its natural frequency within the torque limits."""
        self.low_force = LowForceController(
            params.low_force, params.winch, params.tether.max_length
        )

    def retune_laws(self, params: Params) -> None:
        """Take ``params.winch_control``: new generation, reentry and brake laws. Only at a mode
        change (:meth:`set_mode` re-initialises them there anyway): a running law holds a force
        filter and works against the force limits, which must not move under it."""
        self.generation = GenerationController(params)
        self.reentry = ReentryController(params)
        # speed control on 0 m/s with no reel-in allowance: the drum stops and stays; the upper
        # force limit still yields if the tether pulls after all (a false break detection)
        self.brake = ReentryController(params, speed_reference=0.0, max_reel_in_speed=0.0)

    def set_mode(self, mode: WinchMode) -> None:
        if mode != self.mode:
            self.generation.reset()
            self.reentry.reset()
            self.brake.reset()
            self.hold = None
            self.mode = mode

    def update(self, m: WinchMeasurement) -> float:
        """Machine torque command [N m] (> 0 brakes reel-out), within the drive's limits."""
        if self.mode == WinchMode.GENERATION:
            return self.generation.update(m.tether_force, m.reel_speed)
        if self.mode == WinchMode.REENTRY_SPEED:
            return self.reentry.update(m.tether_force, m.reel_speed)
        if self.mode == WinchMode.BRAKE:
            return self.brake.update(m.tether_force, m.reel_speed)
        if self.mode == WinchMode.HOLD:
            if self.hold is None:  # its force chosen by the tether's state as the hold begins
                self.hold = TensionHold(self.failsafe, self.winch, m.tether_force)
            return self.hold.update(m.tether_force, m.reel_speed / self.winch.radius, self.dt)
        return self.low_force.update(
            m.tether_length, m.reel_speed, m.drone_position, m.drone_velocity
        )
