"""The winch controller as a component of the stack: takes the drive's state and the supervisor's
set-point, returns the drive torque and the report the supervisor reads. No I/O: the winch process
and the in-process runner both drive it.
"""

from __future__ import annotations

import dataclasses

from awe_core.params import Params
from groundstation.supervisor import WinchMode
from groundstation.winch_station import WinchMeasurement, WinchStation
from links.winch import DriveCommand, DriveState, WinchParams, WinchReport, WinchSetpoint


class WinchNode:
    def __init__(self, params: Params) -> None:
        self.params = params
        self.station = WinchStation(params)
        pad = (0.0, 0.0, params.ground.gear_height)
        self.setpoint = WinchSetpoint(0, int(WinchMode.LOW_FORCE), pad, (0.0, 0.0, 0.0))
        self.pending: Params | None = None  # winch_control waiting for the next mode change

    def take_params(self, params: Params) -> None:
        """New ``low_force`` and ``winch_control`` values (the supervisor's, set by a ground tool):
        the low-force law takes them at once, the other laws at the next mode change
        (:class:`WinchStation`). Only those two groups may differ from the tree in force."""
        self.station.retune_low_force(params)
        self.params = dataclasses.replace(self.params, low_force=params.low_force)
        if params.winch_control != self.params.winch_control:
            self.pending = params
        else:
            self.pending = None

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

    def param_values(self) -> tuple[float, ...]:
        """The values a WinchParams record carries, as this node holds them (waiting or in
        force): a record with the same is nothing new."""
        return WinchParams.of(self.pending or self.params, 0, 0).values

    def set_setpoint(self, sp: WinchSetpoint) -> bool:
        """Take the supervisor's set-point; True when a mode change took waiting parameters."""
        mode = WinchMode(sp.mode)
        retuned = self.pending is not None and mode != self.station.mode
        if retuned:
            assert self.pending is not None
            self.station.retune_laws(self.pending)
            self.params = self.pending
            self.pending = None
        self.station.set_mode(mode)
        self.setpoint = sp
        return retuned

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
