"""The ground station's Zenoh records: winch drive <-> winch controller <-> supervisor, the
anemometer, and the simulator's ground truth (for the run log and the scores only; no controller
reads it).

Each record is a fixed little-endian ``struct`` layout led by a version byte and a record type,
so a payload of the wrong version, size or type is refused (:class:`RecordError`) instead of being
misread. So is a record with a field that is not a number (NaN, infinite) or out of its range: a
negative time, an unknown winch mode, or a value beyond the record's LIMITS, which lie far outside
anything this system reaches (they catch corrupted or forged records, not a controller's limits).
Times are the simulated time in microseconds. Key expressions: ``<prefix>/<KEYS[name]>``
with the prefix from ``stack.key_prefix`` (docs/links.md).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, fields
from typing import ClassVar

from awe_core.params import MAX_GUST_WINDOW, LowForce, Params, WinchControl, with_group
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
    "WinchParams": "winch/controller/params",
}


#: field -> (lowest, highest) value
Limits = dict[str, tuple[float, float]]


#: The longest wind history before the run an anemometer record may carry [us] (the bound of
#: supervisor.gust_window).
WIND_HISTORY_USEC = round(MAX_GUST_WINDOW * 1e6)


class RecordError(ValueError):
    """A payload that is not a record of the expected kind and version."""


class Record:
    TYPE: ClassVar[int]
    FORMAT: ClassVar[str]
    #: field -> (lowest, highest) value a genuine record can hold (every float must be finite)
    LIMITS: ClassVar[Limits] = {}
    #: the earliest time stamp a genuine record carries [us] (0: the run's start)
    EARLIEST_USEC: ClassVar[int] = 0
    _struct: ClassVar[struct.Struct]

    def __init_subclass__(cls) -> None:
        cls._struct = struct.Struct("<BB" + cls.FORMAT)

    def pack(self) -> bytes:
        return self._struct.pack(VERSION, self.TYPE, *self._flat())

    def _flat(self) -> tuple:
        # getattr, not dataclasses.astuple: astuple deep-copies every field (a third of a pack)
        return tuple(getattr(self, name) for name in self._names())

    @classmethod
    def _names(cls) -> tuple[str, ...]:
        """The dataclass's field names, in order (looked up once per class)."""
        names = cls.__dict__.get("_field_names")
        if names is None:
            names = tuple(f.name for f in fields(cls))  # type: ignore[arg-type]
            cls._field_names = names  # type: ignore[attr-defined]
        return names

    @classmethod
    def unpack(cls, data: bytes):
        if len(data) != cls._struct.size:
            raise RecordError(f"{cls.__name__}: {len(data)} bytes, expected {cls._struct.size}")
        version, kind, *values = cls._struct.unpack(data)
        if version != VERSION:
            raise RecordError(f"{cls.__name__}: version {version}, expected {VERSION}")
        if kind != cls.TYPE:
            raise RecordError(f"{cls.__name__}: record type {kind}, expected {cls.TYPE}")
        if not all(math.isfinite(v) for v in values if isinstance(v, float)):
            raise RecordError(f"{cls.__name__}: a field is not a number (NaN or infinite)")
        if values[0] < cls.EARLIEST_USEC:
            earliest = "" if cls.EARLIEST_USEC == 0 else f" beyond {cls.EARLIEST_USEC} us"
            raise RecordError(f"{cls.__name__}: time {values[0]} us is negative{earliest}")
        rec = cls._build(values)
        for name in cls._names():
            lo, hi = cls.LIMITS.get(name, (-math.inf, math.inf))
            value = getattr(rec, name)
            for v in value if isinstance(value, tuple) else (value,):
                if not lo <= v <= hi:
                    raise RecordError(f"{cls.__name__}: {name} {v:g} outside [{lo:g}, {hi:g}]")
        return rec

    @classmethod
    def _build(cls, values: list):
        return cls(*values)


@dataclass(frozen=True, slots=True)
class DriveState(Record):
    """Winch drive -> controller: drum angle [rad], drum speed [rad/s], load cell [N]."""

    TYPE = 1
    FORMAT = "qddd"
    # 1e5 rad: 16 km of tether on a 0.159 m drum; 1e4 rad/s: 1.6 km/s of reel speed
    LIMITS: ClassVar[Limits] = {
        "drum_angle": (-1e5, 1e5),
        "drum_speed": (-1e4, 1e4),
        "tether_force": (-1e3, 1e6),
    }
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
    LIMITS: ClassVar[Limits] = {
        "torque": (-1e5, 1e5)
    }  # the drive applies at most winch.max_torque (300 N m)
    time_usec: int
    torque: float


@dataclass(frozen=True, slots=True)
class WinchReport(Record):
    """Controller -> supervisor: tether length [m], reel speed [m/s], force [N], active mode."""

    TYPE = 3
    FORMAT = "qdddB"
    LIMITS: ClassVar[Limits] = {
        "tether_length": (-1e4, 1e5),
        "reel_speed": (-1e4, 1e4),
        "tether_force": (-1e3, 1e6),
    }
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
    LIMITS: ClassVar[Limits] = {"position": (-1e5, 1e5), "velocity": (-1e4, 1e4)}  # m, m/s in F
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
    LIMITS: ClassVar[Limits] = {"wind_speed": (0.0, 200.0)}  # m/s, the horizontal speed
    # the readings before the run (the gust estimate's history) come stamped before 0
    EARLIEST_USEC: ClassVar[int] = -WIND_HISTORY_USEC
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


#: The fields a WinchParams record carries, in order: the winch controller's groups without the
#: schedule's ``rate_hz`` (read-only in a run).
WINCH_PARAM_FIELDS: tuple[str, ...] = tuple(
    f"{group}.{f.name}"
    for group, cls in (("low_force", LowForce), ("winch_control", WinchControl))
    for f in fields(cls)  # type: ignore[arg-type]
    if f.name != "rate_hz"
)


@dataclass(frozen=True, slots=True)
class WinchParams(Record):
    """Supervisor -> controller: the winch controller's parameters in the supervisor's copy of the
    tree (ground tools set them over MAVLink; docs/links.md, "Parameters"), ``revision`` counting
    its changes (1: the first). ``values`` in the order of :data:`WINCH_PARAM_FIELDS`, units as
    in awe_core/params.py. Published at each change and then every second, so that a record lost
    or a restarted winch controller is caught up. The receiver also validates the values as a
    tree (:meth:`tree`), bounds and cross-checks."""

    TYPE = 7
    FORMAT = f"qI{len(WINCH_PARAM_FIELDS)}d"
    # every field is a length, frequency, ratio, force [N], gain or speed: far below 1e6
    LIMITS: ClassVar[Limits] = {"values": (-1e6, 1e6)}
    time_usec: int
    revision: int
    values: tuple[float, ...]

    def _flat(self) -> tuple:
        return (self.time_usec, self.revision, *self.values)

    @classmethod
    def _build(cls, values: list) -> WinchParams:
        return cls(values[0], values[1], tuple(values[2:]))

    @staticmethod
    def of(params: Params, time_usec: int, revision: int) -> WinchParams:
        """The record of ``params``' winch groups."""
        values = []
        for key in WINCH_PARAM_FIELDS:
            group, _, name = key.partition(".")
            values.append(float(getattr(getattr(params, group), name)))
        return WinchParams(time_usec, revision, tuple(values))

    def tree(self, params: Params) -> Params:
        """``params`` with this record's values, validated (ConfigError naming the field)."""
        by_group: dict[str, dict[str, float]] = {}
        for key, value in zip(WINCH_PARAM_FIELDS, self.values, strict=True):
            group, _, name = key.partition(".")
            by_group.setdefault(group, {})[name] = value
        for group, values in by_group.items():
            params = with_group(params, group, values)
        return params
