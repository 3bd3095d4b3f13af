"""The ground link between the flight software and the supervisor (MAVLink): the telemetry the
supervisor reads and the commands it sends, as plain values rounded as the MAVLink fields carry
them (float32), so that the in-process runner and the multi-process stack see the same numbers.

Positions and velocities travel in NED (LOCAL_POSITION_NED: north = x_F, east = -y_F,
down = -z_F); the flight mode travels PX4-style in HEARTBEAT.custom_mode (table below). AWE flight
commands use one command in MAVLink's user range, ``AWE_FLIGHT_COMMAND`` = 31010
(MAV_CMD_USER_1): param1 is the :class:`Action`, params 2-7 its arguments (README, "MAVLink").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import common as mavlink

from firmware_py.modes import FlightMode
from links.hil import f32

Vec3 = tuple[float, float, float]

AWE_FLIGHT_COMMAND = 31010  # MAV_CMD_USER_1

#: FlightMode -> (PX4 main mode, sub mode); AWE modes use AUTO's external sub modes 11-14.
PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.IDLE: (4, 1),  # AUTO.READY
    FlightMode.HOVER: (4, 3),  # AUTO.LOITER ("Hold")
    FlightMode.LAND: (4, 6),  # AUTO.LAND
    FlightMode.TRANSITION_FORWARD: (4, 11),
    FlightMode.FREE_FLIGHT: (4, 12),
    FlightMode.TRANSITION_BACK: (4, 13),
    FlightMode.TETHERED: (4, 14),
}
_MODE_OF_CUSTOM = {(main << 16) | (sub << 24): mode for mode, (main, sub) in PX4_MODES.items()}
#: EXTENDED_SYS_STATE.vtol_state per flight mode.
VTOL_STATES = {
    FlightMode.IDLE: mavlink.MAV_VTOL_STATE_MC,
    FlightMode.HOVER: mavlink.MAV_VTOL_STATE_MC,
    FlightMode.LAND: mavlink.MAV_VTOL_STATE_MC,
    FlightMode.TRANSITION_FORWARD: mavlink.MAV_VTOL_STATE_TRANSITION_TO_FW,
    FlightMode.FREE_FLIGHT: mavlink.MAV_VTOL_STATE_FW,
    FlightMode.TRANSITION_BACK: mavlink.MAV_VTOL_STATE_TRANSITION_TO_MC,
    FlightMode.TETHERED: mavlink.MAV_VTOL_STATE_FW,
}


def custom_mode(mode: FlightMode) -> int:
    main, sub = PX4_MODES[mode]
    return (main << 16) | (sub << 24)


def flight_mode(custom: int) -> FlightMode:
    try:
        return _MODE_OF_CUSTOM[custom]
    except KeyError:
        raise ValueError(f"custom_mode {custom} is not a flight mode of this vehicle") from None


@dataclass(frozen=True, slots=True)
class DroneTelemetry:
    """What the supervisor knows of the drone (F frame, SI units)."""

    time_usec: int
    position: Vec3  # m, F
    velocity: Vec3  # m/s, F
    airspeed: float  # m/s
    armed: bool
    landed: bool
    mode: FlightMode
    waypoint_index: int

    @property
    def t(self) -> float:
        return self.time_usec * 1e-6

    @staticmethod
    def rounded(
        time_usec: int,
        position: Vec3,
        velocity: Vec3,
        airspeed: float,
        armed: bool,
        landed: bool,
        mode: FlightMode,
        waypoint_index: int,
    ) -> DroneTelemetry:
        """The telemetry as the MAVLink fields carry it (float32 values)."""
        return DroneTelemetry(
            time_usec,
            tuple(f32(v) for v in position),  # type: ignore[arg-type]
            tuple(f32(v) for v in velocity),  # type: ignore[arg-type]
            f32(airspeed),
            armed,
            landed,
            mode,
            waypoint_index,
        )


class Action(IntEnum):
    """AWE_FLIGHT_COMMAND param1. Append-only (values travel over the link)."""

    ARM = 0
    DISARM = 1
    TAKEOFF = 2  # p2: height [m]
    HOVER_TO = 3  # p2-p4: position in F [m], p5: yaw of x_B [rad]
    LAND = 4  # p2, p3: x, y in F [m] (NaN: straight down)
    TRANSITION_TO_FLIGHT = 5  # p2: circuit radius [m], p3: waypoints, p4: altitude, p5: airspeed
    TRANSITION_TO_TETHERED = 6
    FLY_TETHERED = 7
    TRANSITION_TO_HOVER = 8
    FLY_FREE = 9  # p2, p3: waypoint x, y in F [m] (held), p4: altitude [m], p5: airspeed [m/s]
    #: p2: pattern (0 figure of eight, 1 rotation about the ground station), p3: target
    #: elevation [rad], p4: figure of eight: side target azimuth [rad]; rotation: azimuth lead of
    #: the target ahead of the drone [rad] (sign: direction), p5: figure of eight: switch azimuth
    #: [rad], p6: figure of eight: loops (+1 down, -1 up, 0 tethered.loops). Enters taut-tether
    #: flight unless already in it (or in a tethered transition).
    FLY_TETHERED_PATTERN = 10


@dataclass(frozen=True, slots=True)
class DroneCommand:
    action: Action
    args: tuple[float, ...] = ()  # at most 6, rounded to float32 by :meth:`make`

    @staticmethod
    def make(action: Action, *args: float) -> DroneCommand:
        if len(args) > 6:
            raise ValueError(f"{action.name}: at most 6 arguments, got {len(args)}")
        return DroneCommand(action, tuple(f32(a) for a in args))

    def params(self) -> list[float]:
        """COMMAND_LONG param1..param7 (unused ones NaN, as PX4 expects)."""
        values = [float(self.action), *self.args]
        return values + [math.nan] * (7 - len(values))


#: Arguments each action needs (the rest of params 2-7 is ignored).
ARGUMENT_COUNT = {
    Action.ARM: 0,
    Action.DISARM: 0,
    Action.TAKEOFF: 1,
    Action.HOVER_TO: 4,
    Action.LAND: 2,
    Action.TRANSITION_TO_FLIGHT: 4,
    Action.TRANSITION_TO_TETHERED: 0,
    Action.FLY_TETHERED: 0,
    Action.TRANSITION_TO_HOVER: 0,
    Action.FLY_FREE: 4,
    Action.FLY_TETHERED_PATTERN: 5,
}


def command_from_params(params: list[float]) -> DroneCommand:
    """Decode COMMAND_LONG params; ValueError with the reason if they are not a valid command."""
    p1 = params[0]
    if not math.isfinite(p1) or p1 != int(p1) or int(p1) not in Action._value2member_map_:
        raise ValueError(f"param1 = {p1} is not an AWE action")
    action = Action(int(p1))
    args = tuple(params[1 : 1 + ARGUMENT_COUNT[action]])
    needs_finite = action not in (Action.LAND,)
    if needs_finite and not all(math.isfinite(a) for a in args):
        raise ValueError(f"{action.name}: arguments must be finite, got {args}")
    return DroneCommand(action, args)


# --- MAVLink (pymavlink packs and parses; these only map fields) ---------------------------------


def vehicle_heartbeat(
    mav, mode: FlightMode, armed: bool, px4_mode: tuple[int, int] | None = None
) -> mavlink.MAVLink_message:
    """The vehicle's HEARTBEAT, PX4 style (HIL: its sensors and actuators are simulated).
    ``px4_mode`` (main, sub) replaces the flight mode's: the ground-tool link shows Mission (4, 4)
    while it flies a mission; the supervisor link always shows the flight mode."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_HIL_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
    main, sub = PX4_MODES[mode] if px4_mode is None else px4_mode
    return mav.heartbeat_encode(
        mavlink.MAV_TYPE_VTOL_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, (main << 16) | (sub << 24),
        status,
    )  # fmt: skip


def extended_sys_state(mav, mode: FlightMode, landed: bool) -> mavlink.MAVLink_message:
    landed_state = mavlink.MAV_LANDED_STATE_ON_GROUND if landed else mavlink.MAV_LANDED_STATE_IN_AIR
    return mav.extended_sys_state_encode(VTOL_STATES[mode], landed_state)


def telemetry_messages(mav, tm: DroneTelemetry) -> list:
    """HEARTBEAT, LOCAL_POSITION_NED, VFR_HUD, EXTENDED_SYS_STATE and MISSION_CURRENT."""
    x, y, z = tm.position
    vx, vy, vz = tm.velocity
    speed = math.hypot(vx, vy)
    heading = round(math.degrees(math.atan2(-vy, vx))) % 360
    ms = tm.time_usec // 1000
    return [
        vehicle_heartbeat(mav, tm.mode, tm.armed),
        mav.local_position_ned_encode(ms, x, -y, -z, vx, -vy, -vz),
        mav.vfr_hud_encode(tm.airspeed, speed, heading, 0, z, vz),
        extended_sys_state(mav, tm.mode, tm.landed),
        mav.mission_current_encode(tm.waypoint_index),
    ]


class TelemetryAssembler:
    """Collects the telemetry messages of one bundle (ended by the flight software's TIMESYNC
    request, whose ts1 is the sample time in ns) into :class:`DroneTelemetry`."""

    def __init__(self) -> None:
        self._parts: dict[str, object] = {}

    def add(self, msg) -> DroneTelemetry | None:
        """Feed one message; returns the telemetry when ``msg`` ends a complete bundle."""
        kind = msg.get_type()
        if kind != "TIMESYNC":
            self._parts[kind] = msg
            return None
        p = self._parts
        needed = ("HEARTBEAT", "LOCAL_POSITION_NED", "VFR_HUD", "EXTENDED_SYS_STATE")
        if not all(k in p for k in needed):
            return None
        hb, pos, hud, ext = (p[k] for k in needed)
        wp = p.get("MISSION_CURRENT")
        return DroneTelemetry(
            time_usec=msg.ts1 // 1000,
            position=(pos.x, -pos.y, -pos.z),
            velocity=(pos.vx, -pos.vy, -pos.vz),
            airspeed=hud.airspeed,
            armed=bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            landed=ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND,
            mode=flight_mode(hb.custom_mode),
            waypoint_index=0 if wp is None else wp.seq,
        )
