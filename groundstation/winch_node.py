"""The winch controller as a component of the stack: takes the drive's state and the supervisor's
set-point, returns the drive torque and the report the supervisor reads. No I/O: the winch process
and the in-process runner both drive it.
"""

from __future__ import annotations

from awe_core.params import Params
from groundstation.supervisor import WinchMode
from groundstation.winch_station import WinchMeasurement, WinchStation
from links.winch import DriveCommand, DriveState, WinchReport, WinchSetpoint


class WinchNode:
    def __init__(self, params: Params) -> None:
        self.params = params
        self.station = WinchStation(params)
        pad = (0.0, 0.0, params.ground.gear_height)
        self.setpoint = WinchSetpoint(0, int(WinchMode.LOW_FORCE), pad, (0.0, 0.0, 0.0))

    def tether_length(self, drive: DriveState) -> float:
        return self.params.tether.initial_length + self.params.winch.radius * drive.drum_angle

    def report(self, drive: DriveState) -> WinchReport:
        return WinchReport(
            drive.time_usec,
            self.tether_length(drive),
            self.params.winch.radius * drive.drum_speed,
            drive.tether_force,
            int(self.station.mode),
        )

    def set_setpoint(self, sp: WinchSetpoint) -> None:
        self.station.set_mode(WinchMode(sp.mode))
        self.setpoint = sp

    def update(self, drive: DriveState) -> DriveCommand:
        """Torque for the drive state (within the drive's limits)."""
        sp = self.setpoint
        torque = self.station.update(
            WinchMeasurement(
                tether_length=self.tether_length(drive),
                reel_speed=self.params.winch.radius * drive.drum_speed,
                tether_force=drive.tether_force,
                drone_position=sp.position,
                drone_velocity=sp.velocity,
            )
        )
        return DriveCommand(drive.time_usec, torque)
