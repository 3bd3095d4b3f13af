"""The winch drive's own watchdog: when its controller is lost, the drive holds the tether with
the tension-hold law (awe_core/tension_hold.py, failsafe.winch_hold_force) on its own drum and
load-cell measurements, within the machine's limits; when torque commands come again, the
controller has it back.

Lost means: the controller's liveliness token vanished (the process tells :meth:`check`), or, in
real time, no torque command for failsafe.winch_timeout [s, simulated = wall x speed]. No I/O and
no clock: the sim process calls it.
"""

from __future__ import annotations

from awe_core.params import Params
from awe_core.tension_hold import TensionHold
from links.winch import DriveCommand, DriveState


class DriveFailsafe:
    def __init__(self, params: Params) -> None:
        self.winch = params.winch
        self.failsafe = params.failsafe
        self.timeout = params.failsafe.winch_timeout
        self.dt = 1.0 / params.winch_control.rate_hz  # the drive's law runs at winch instants
        self.lost = False
        self.hold: TensionHold | None = None
        self._last: float | None = None  # simulated time [s] of the last torque command

    def commanded(self, t: float) -> str | None:
        """A torque command arrived at ``t`` [s]; a message if this ends the hold."""
        self._last = t
        if self.lost:
            self.lost = False
            return f"winch controller back at t = {t:.3f} s: the drive follows it again"
        return None

    def check(self, t: float, controller_gone: bool) -> str | None:
        """Whether the controller is lost at ``t`` [s]; a message when the hold starts."""
        silent = self._last is not None and t - self._last > self.timeout
        if not self.lost and (controller_gone or silent):
            self.lost = True
            why = "its token is gone" if controller_gone else f"silent {t - self._last:.2f} s"
            self.hold = None  # chosen by the tether's state at the first hold step
            return f"winch controller lost at t = {t:.3f} s ({why}): the drive holds the tether"
        return None

    def torque(self, drive: DriveState) -> DriveCommand:
        """The drive's own command for its measured state (the plant applies its limits)."""
        if self.hold is None:
            self.hold = TensionHold(self.failsafe, self.winch, drive.tether_force)
        torque = self.hold.update(drive.tether_force, drive.drum_speed, self.dt)
        return DriveCommand(drive.time_usec, torque)
