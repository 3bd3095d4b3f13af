"""What a mission (the job the supervisor process runs) sees and decides at each of its ticks.

A mission reads the drone's telemetry (ground link), the winch controller's report, the anemometer
and, for its metrics and log only, the simulator's ground truth; it answers with drone commands and
the winch set-point. It never calls the flight software or the plant directly, so the same mission
runs in-process and across processes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol

import numpy as np

from awe_core.frames import quat_to_dcm
from awe_core.rotor_geometry import RPM_TO_RAD_S
from groundstation.supervisor import WinchMode
from links.ground import DroneCommand, DroneTelemetry
from links.winch import Truth, WinchReport, WinchSetpoint
from sim.state_layout import DIAGNOSTICS, N_STATE, POS, QUAT, ROTORS, VEL

#: Columns of the mission's log rows.
MISSION_COLUMNS = ("t", "phase", "gates", "cycle", "winch_mode", "station_wind", "station_gust")


class TruthView:
    """The ground truth by name: ``state`` (sim.plant layout), the diagnostics ``d[name]``, the
    position and velocity in F [m, m/s] and the rotor speeds [rpm]. The velocity and the rotor
    speeds are computed when first read (a mission instant seldom needs them)."""

    def __init__(self, truth: Truth) -> None:
        values = truth.values
        self.state = x = np.array(values[:N_STATE])
        self.d = dict(zip(DIAGNOSTICS, values[N_STATE:], strict=True))
        self.position = x[POS]

    @cached_property
    def velocity(self) -> np.ndarray:
        x = self.state
        return quat_to_dcm(x[QUAT]).T @ x[VEL]

    @cached_property
    def rotor_rpm(self) -> np.ndarray:
        return self.state[ROTORS] / RPM_TO_RAD_S


@dataclass(frozen=True)
class MissionInputs:
    t: float  # s, simulated
    drone: DroneTelemetry
    winch: WinchReport
    wind_speed: float  # m/s, anemometer
    truth: TruthView
    #: the winch controller is gone (``winch`` then holds its last report): the mission aborts
    winch_lost: bool = False


@dataclass
class MissionOutput:
    commands: list[DroneCommand] = field(default_factory=list)
    winch: WinchSetpoint | None = None
    events: list[str] = field(default_factory=list)  # for the operator (STATUSTEXT)
    #: the MAV_RESULT for each of the bundle's operator requests (drone.operator), in order; the
    #: supervisor process answers UNSUPPORTED for the ones a mission leaves out
    answers: list[int] = field(default_factory=list)
    phase: int | None = None  # the power generation's phase (None: no generation running)
    cycle: int = 0  # its pumping cycle


def forward_drone_state(time_usec: int, mode: WinchMode, drone: DroneTelemetry) -> WinchSetpoint:
    """The winch set-point that carries the drone's telemetry to the low-force law."""
    return WinchSetpoint(time_usec, int(mode), drone.position, drone.velocity)


class Mission(Protocol):
    """A job for the supervisor process."""

    name: str
    done: bool

    def update(self, inputs: MissionInputs) -> MissionOutput: ...

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """The anemometer's wind [m/s] at ``t`` [s] before the first update: its history."""

    def log_row(self) -> list[float]: ...

    def summary(self) -> dict[str, Any]: ...


class HoldMission:
    """No commands; the winch stays in low force on the drone's telemetry (for loop tests)."""

    name = "hold"
    done = False

    def __init__(self) -> None:
        self.t = 0.0
        self.wind = math.nan  # the anemometer's, at the last update [m/s]

    def update(self, inputs: MissionInputs) -> MissionOutput:
        self.t = inputs.t
        self.wind = inputs.wind_speed
        return MissionOutput(
            winch=forward_drone_state(inputs.drone.time_usec, WinchMode.LOW_FORCE, inputs.drone)
        )

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """No supervisor to judge the wind: nothing to do."""

    def log_row(self) -> list[float]:
        return [self.t, 0.0, 0.0, 0.0, float(WinchMode.LOW_FORCE), self.wind, math.nan]

    def summary(self) -> dict[str, Any]:
        return {"job": self.name, "duration_s": self.t}
