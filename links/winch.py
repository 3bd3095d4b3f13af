"""The ground station's Zenoh records: winch drive <-> winch controller <-> supervisor, the
anemometer, and the simulator's ground truth (for the run log and the scores only; no controller
reads it).

Each record is a fixed little-endian ``struct`` layout led by a version byte and a record type,
so a payload of the wrong version, size or type is refused (:class:`RecordError`) instead of being
misread. Times are the simulated time in microseconds. Key expressions: ``<prefix>/<KEYS[name]>``
with the prefix from ``stack.key_prefix`` (docs/links.md).
"""

from __future__ import annotations

import struct
from dataclasses import astuple, dataclass
from typing import ClassVar

from groundstation.supervisor import WinchMode

VERSION = 1

#: Key expression of each record, below the configured prefix.
KEYS = {
    "DriveState": "winch/drive/state",
    "DriveCommand": "winch/drive/command",
    "WinchReport": "winch/controller/report",
    "WinchSetpoint": "winch/controller/setpoint",
    "Anemometer": "ground/anemometer",
    "Truth": "sim/truth",
}


class RecordError(ValueError):
    """A payload that is not a record of the expected kind and version."""


class Record:
    TYPE: ClassVar[int]
    FORMAT: ClassVar[str]
    _struct: ClassVar[struct.Struct]

    def __init_subclass__(cls) -> None:
        cls._struct = struct.Struct("<BB" + cls.FORMAT)

    def pack(self) -> bytes:
        return self._struct.pack(VERSION, self.TYPE, *self._flat())

    def _flat(self) -> tuple:
        return astuple(self)  # type: ignore[call-overload]

    @classmethod
    def unpack(cls, data: bytes):
        if len(data) != cls._struct.size:
            raise RecordError(f"{cls.__name__}: {len(data)} bytes, expected {cls._struct.size}")
        version, kind, *values = cls._struct.unpack(data)
        if version != VERSION:
            raise RecordError(f"{cls.__name__}: version {version}, expected {VERSION}")
        if kind != cls.TYPE:
            raise RecordError(f"{cls.__name__}: record type {kind}, expected {cls.TYPE}")
        return cls._build(values)

    @classmethod
    def _build(cls, values: list):
        return cls(*values)


@dataclass(frozen=True, slots=True)
class DriveState(Record):
    """Winch drive -> controller: drum angle [rad], drum speed [rad/s], load cell [N]."""

    TYPE = 1
    FORMAT = "qddd"
    time_usec: int
    drum_angle: float
    drum_speed: float
    tether_force: float


@dataclass(frozen=True, slots=True)
class DriveCommand(Record):
    """Controller -> drive: machine torque [N m] (> 0 brakes reel-out), for the drive state of
    the same time."""

    TYPE = 2
    FORMAT = "qd"
    time_usec: int
    torque: float


@dataclass(frozen=True, slots=True)
class WinchReport(Record):
    """Controller -> supervisor: tether length [m], reel speed [m/s], force [N], active mode."""

    TYPE = 3
    FORMAT = "qdddB"
    time_usec: int
    tether_length: float
    reel_speed: float
    tether_force: float
    mode: int

    @classmethod
    def _build(cls, values: list) -> WinchReport:
        *rest, mode = values
        if mode not in WinchMode._value2member_map_:
            raise RecordError(f"WinchReport: mode {mode} is not a winch mode")
        return cls(*rest, mode)


@dataclass(frozen=True, slots=True)
class WinchSetpoint(Record):
    """Supervisor -> controller: the winch mode and the drone's position [m] and velocity [m/s]
    in F from its telemetry (the low-force law's length reference)."""

    TYPE = 4
    FORMAT = "qB6d"
    time_usec: int
    mode: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]

    def _flat(self) -> tuple:
        return (self.time_usec, self.mode, *self.position, *self.velocity)

    @classmethod
    def _build(cls, values: list) -> WinchSetpoint:
        t, mode, *v = values
        if mode not in WinchMode._value2member_map_:
            raise RecordError(f"WinchSetpoint: mode {mode} is not a winch mode")
        return cls(t, mode, tuple(v[0:3]), tuple(v[3:6]))  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class Anemometer(Record):
    """Ground-station wind: speed [m/s] at the anemometer."""

    TYPE = 5
    FORMAT = "qd"
    time_usec: int
    wind_speed: float


N_TRUTH = 20 + 27  # plant state + diagnostics (sim.plant.N_STATE, N_DIAG; checked in tests)


@dataclass(frozen=True, slots=True)
class Truth(Record):
    """Simulator -> recorder: the plant state and its diagnostics (sim.plant layouts)."""

    TYPE = 6
    FORMAT = f"q{N_TRUTH}d"
    time_usec: int
    values: tuple[float, ...]

    def _flat(self) -> tuple:
        return (self.time_usec, *self.values)

    @classmethod
    def _build(cls, values: list) -> Truth:
        return cls(values[0], tuple(values[1:]))
