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
from links.hil import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG, f32

Vec3 = tuple[float, float, float]

AWE_FLIGHT_COMMAND = 31010  # MAV_CMD_USER_1
#: The operator's commands (ground tools -> vehicle -> supervisor; firmware_py/generation.py).
AWE_START_GENERATION = 31011  # MAV_CMD_USER_2
AWE_STOP_GENERATION = 31012  # MAV_CMD_USER_3
#: param2 of AWE_START_GENERATION -> supervisor.strategy. Append-only.
STRATEGY_CODES: tuple[str, ...] = ("free-flight", "rotation", "climb-descend")

#: The PX4 modes a user asks for (main mode AUTO = 4, sub mode).
PX4_TAKEOFF = (4, 2)
PX4_HOLD = (4, 3)
PX4_MISSION = (4, 4)
PX4_RTL = (4, 5)
PX4_LAND = (4, 6)
#: FlightMode -> (PX4 main mode, sub mode) on the supervisor link; AWE modes use AUTO's external
#: sub modes 11-14. The ground tools see them otherwise (tool_custom_mode).
PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.IDLE: (4, 1),  # AUTO.READY
    FlightMode.HOVER: PX4_HOLD,  # AUTO.LOITER
    FlightMode.LAND: PX4_LAND,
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


def px4_custom_mode(main: int, sub: int) -> int:
    """HEARTBEAT.custom_mode of a PX4 (main, sub) mode."""
    return (main << 16) | (sub << 24)


def custom_mode(mode: FlightMode) -> int:
    """The flight mode as the supervisor link carries it (the supervisor reads it)."""
    return px4_custom_mode(*PX4_MODES[mode])


#: The ground tools' link shows every mode as a PX4 mode the tools know, because pymavlink (and so
#: MAVProxy), MAVSDK and QGroundControl's PX4 plugin name a PX4 mode by its main and sub mode alone
#: and call any other pair unknown. The vehicle's own modes are told apart in custom_mode's low 16
#: bits, which PX4 reserves and leaves zero (px4_custom_mode.reserved); AVAILABLE_MODES (MAVLink's
#: standard-modes protocol) names each full value. So MAVProxy shows MISSION where a tool that
#: knows the protocol shows "AWE Traction".
_TAG_MASK = 0xFFFF
#: Low-16-bit tag of the phase modes: PHASE_MODE_TAG + phase (groundstation.supervisor.Phase).
PHASE_MODE_TAG = 0x0100
_TOOL_MODES: dict[FlightMode, int] = {
    FlightMode.IDLE: px4_custom_mode(*PX4_HOLD) | 0x0001,  # "Ready", shown as Hold: PX4's pad mode
    FlightMode.HOVER: px4_custom_mode(*PX4_HOLD),
    FlightMode.LAND: px4_custom_mode(*PX4_LAND),
    FlightMode.TRANSITION_FORWARD: px4_custom_mode(*PX4_MISSION) | 0x0011,
    FlightMode.FREE_FLIGHT: px4_custom_mode(*PX4_MISSION) | 0x0012,
    FlightMode.TRANSITION_BACK: px4_custom_mode(*PX4_MISSION) | 0x0013,
    FlightMode.TETHERED: px4_custom_mode(*PX4_MISSION) | 0x0014,
}


def tool_custom_mode(mode: FlightMode) -> int:
    """The ground tools' custom mode of a flight mode (no power generation running)."""
    return _TOOL_MODES[mode]


def phase_custom_mode(phase: int) -> int:
    """The ground tools' custom mode while the supervisor is in ``phase``: Mission, tagged."""
    return px4_custom_mode(*PX4_MISSION) | (PHASE_MODE_TAG + int(phase))


def split_custom_mode(custom: int) -> tuple[int, int, int]:
    """(PX4 main mode, sub mode, the vehicle's low-16-bit tag) of a custom_mode."""
    return (custom >> 16) & 0xFF, (custom >> 24) & 0xFF, custom & _TAG_MASK


@dataclass(frozen=True, slots=True)
class ModeName:
    """One entry of the vehicle's AVAILABLE_MODES (MAVLink standard-modes protocol)."""

    custom_mode: int
    name: str  # at most 35 characters (AVAILABLE_MODES.mode_name)
    standard_mode: int = 0  # MAV_STANDARD_MODE_NON_STANDARD
    selectable: bool = False  # a user may ask for it (else MAV_MODE_PROPERTY_NOT_USER_SELECTABLE)


def available_modes(phases: dict[int, str]) -> tuple[ModeName, ...]:
    """Every mode the vehicle shows the ground tools, named: the PX4 modes a user may ask for, the
    flight modes the supervisor commands, and one per AWE phase (``phases``: number ->
    name, groundstation.supervisor.Phase)."""
    # standard-mode numbers (MAV_STANDARD_MODE): POSITION_HOLD 1, SAFE_RECOVERY 5, MISSION 6,
    # LAND 7, TAKEOFF 8 (the development dialect has the enum; common does not)
    modes = [
        ModeName(px4_custom_mode(*PX4_TAKEOFF), "Takeoff", 8, True),
        ModeName(px4_custom_mode(*PX4_HOLD), "Hold", 1, True),
        ModeName(px4_custom_mode(*PX4_MISSION), "Mission", 6, True),
        ModeName(px4_custom_mode(*PX4_RTL), "Return", 5, True),
        ModeName(px4_custom_mode(*PX4_LAND), "Land", 7, True),
        ModeName(tool_custom_mode(FlightMode.IDLE), "Ready"),
        ModeName(tool_custom_mode(FlightMode.TRANSITION_FORWARD), "Transition to flight"),
        ModeName(tool_custom_mode(FlightMode.FREE_FLIGHT), "Free flight"),
        ModeName(tool_custom_mode(FlightMode.TRANSITION_BACK), "Transition to hover"),
        ModeName(tool_custom_mode(FlightMode.TETHERED), "Tethered flight"),
    ]
    for number, name in sorted(phases.items()):
        words = name.replace("_", " ").capitalize()
        modes.append(ModeName(phase_custom_mode(number), f"AWE {words}"[:35]))
    return tuple(modes)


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
    #: the operator's requests the vehicle passes on with this bundle (ground tools -> supervisor)
    operator: tuple[OperatorRequest, ...] = ()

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


@dataclass(frozen=True, slots=True)
class OperatorRequest:
    """An operator's power-generation request, passed on by the vehicle to the supervisor
    (COMMAND_LONG AWE_START_GENERATION / AWE_STOP_GENERATION, firmware_py/generation.py).

    ``cycles`` and ``strategy`` (a STRATEGY_CODES name) are None for "the parameter's value" and
    for a stop.
    """

    command: int
    cycles: int | None = None
    strategy: str | None = None

    def params(self) -> list[float]:
        """COMMAND_LONG param1..param7."""
        code = math.nan if self.strategy is None else float(STRATEGY_CODES.index(self.strategy))
        cycles = math.nan if self.cycles is None else float(self.cycles)
        return [cycles, code] + [math.nan] * 5

    @staticmethod
    def from_params(command: int, p: tuple[float, ...] | list[float]) -> OperatorRequest:
        """Decode COMMAND_LONG params; ValueError with the reason if they are not valid."""
        if command == AWE_STOP_GENERATION:
            return OperatorRequest(command)
        if command != AWE_START_GENERATION:
            raise ValueError(f"command {command} is not an operator request")
        cycles = None
        if math.isfinite(p[0]) and p[0] != 0:
            if p[0] != int(p[0]) or not 1 <= p[0] <= MAX_CYCLES:
                raise ValueError(f"cycles must be a whole number in 1..{MAX_CYCLES}, got {p[0]:g}")
            cycles = int(p[0])
        strategy = None
        if math.isfinite(p[1]) and p[1] != -1:
            if p[1] != int(p[1]) or not 0 <= p[1] < len(STRATEGY_CODES):
                names = ", ".join(f"{i} {n}" for i, n in enumerate(STRATEGY_CODES))
                raise ValueError(f"strategy {p[1]:g} unknown ({names})")
            strategy = STRATEGY_CODES[int(p[1])]
        return OperatorRequest(command, cycles, strategy)


def sequence_number(param7: float) -> int | None:
    """A command's sequence number from its param7 (links.command_sequence; None: unnumbered)."""
    if not math.isfinite(param7) or param7 != int(param7) or not 1 <= param7 < 2**24:
        return None  # float32 holds the integers below 2**24 exactly
    return int(param7)


#: Most pumping cycles one request may ask for (a sanity bound on param1).
MAX_CYCLES = 1000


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
    #: p2, p3: waypoint x, y in F [m] (held), p4: altitude [m], p5: airspeed [m/s], p6: slope of
    #: the altitude reference with the distance from the waypoint [-] (optional: NaN is 0, level)
    FLY_FREE = 9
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
    Action.FLY_FREE: 5,
    Action.FLY_TETHERED_PATTERN: 5,
}


#: Arguments (by index into the action's) that may be left out (NaN, as unused params go): 0.
OPTIONAL_ARGUMENTS = {Action.FLY_FREE: (4,)}


def command_from_params(params: list[float]) -> DroneCommand:
    """Decode COMMAND_LONG params; ValueError with the reason if they are not a valid command."""
    p1 = params[0]
    if not math.isfinite(p1) or p1 != int(p1) or int(p1) not in Action._value2member_map_:
        raise ValueError(f"param1 = {p1} is not an AWE action")
    action = Action(int(p1))
    args = tuple(params[1 : 1 + ARGUMENT_COUNT[action]])
    optional = OPTIONAL_ARGUMENTS.get(action, ())
    args = tuple(0.0 if i in optional and math.isnan(a) else a for i, a in enumerate(args))
    needs_finite = action not in (Action.LAND,)
    if needs_finite and not all(math.isfinite(a) for a in args):
        raise ValueError(f"{action.name}: arguments must be finite, got {args}")
    return DroneCommand(action, args)


# --- MAVLink (pymavlink packs and parses; these only map fields) ---------------------------------


#: COMMAND_INT frames whose x, y are latitude and longitude [1e-7 deg]; z above home for the second
#: set (the ground is flat at home's altitude, so terrain-relative is home-relative here).
_GLOBAL_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
_RELATIVE_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})  # fmt: skip


_UNUSED = 2**31 - 1  # INT32_MAX: x or y not given (MAVLink's COMMAND_INT convention)


def command_int_params(m: mavlink.MAVLink_command_int_message) -> tuple[float, ...]:
    """A COMMAND_INT's params as COMMAND_LONG's params 1-7: in the global frames p5, p6 are
    latitude and longitude [deg] and p7 the altitude above mean sea level [m] (PX4's reading)."""
    p = (m.param1, m.param2, m.param3, m.param4)
    if m.frame in _GLOBAL_FRAMES or m.frame in _RELATIVE_FRAMES:
        base = HOME_ALT_M if m.frame in _RELATIVE_FRAMES else 0.0
        lat, lon = (math.nan if v == _UNUSED else v * 1e-7 for v in (m.x, m.y))
        return (*p, lat, lon, m.z + base)
    return (*p, float(m.x), float(m.y), m.z)


def vehicle_heartbeat(
    mav, mode: FlightMode, armed: bool, custom: int | None = None
) -> mavlink.MAVLink_message:
    """The vehicle's HEARTBEAT, PX4 style (HIL: its sensors and actuators are simulated);
    ``custom``: the custom mode to show instead of the flight mode's (ground tools: the phase)."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_HIL_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    status = mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
    return mav.heartbeat_encode(
        mavlink.MAV_TYPE_VTOL_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        base,
        custom_mode(mode) if custom is None else custom,
        status,
    )


def euler_frd(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] (aerospace z-y-x) of an FRD-in-NED quaternion."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def home_position(mav, time_usec: int) -> mavlink.MAVLink_message:
    """HOME_POSITION: the pad, at the home of links/hil.py."""
    return mav.home_position_encode(
        round(HOME_LAT_DEG * 1e7), round(HOME_LON_DEG * 1e7), round(HOME_ALT_M * 1000),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec,
    )  # fmt: skip


def tether_values(
    mav, ms: int, phase: float, cycle: int, force: float, length: float, reel_speed: float,
    winch_mode: int,
) -> list[mavlink.MAVLink_message]:  # fmt: skip
    """The generation's phase (< 0: none) and cycle and the tether's force [N], length [m],
    reel speed [m/s, > 0 out], drum power [W, > 0 generating] and winch mode, as
    NAMED_VALUE_FLOAT stamped ``ms``: what the supervisor sends and the vehicle relays."""
    values = (
        (b"AWE_PHASE", phase),
        (b"AWE_CYCLE", float(cycle)),
        (b"TETHER_F", force),
        (b"TETHER_L", length),
        (b"REEL_V", reel_speed),
        (b"REEL_P", force * reel_speed),
        (b"WINCH_MODE", float(winch_mode)),
    )
    return [mav.named_value_float_encode(ms, name, value) for name, value in values]


def extended_sys_state(mav, mode: FlightMode, landed: bool) -> mavlink.MAVLink_message:
    landed_state = mavlink.MAV_LANDED_STATE_ON_GROUND if landed else mavlink.MAV_LANDED_STATE_IN_AIR
    return mav.extended_sys_state_encode(VTOL_STATES[mode], landed_state)


def telemetry_messages(mav, tm: DroneTelemetry) -> list:
    """HEARTBEAT, LOCAL_POSITION_NED, VFR_HUD, EXTENDED_SYS_STATE, MISSION_CURRENT and the
    operator's requests (COMMAND_LONG to the supervisor, ids 0: whoever reads the link)."""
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
    ] + [mav.command_long_encode(0, 0, r.command, 0, *r.params()) for r in tm.operator]


class TelemetryAssembler:
    """Collects the telemetry messages of one bundle (ended by the flight software's TIMESYNC
    request, whose ts1 is the sample time in ns) into :class:`DroneTelemetry`."""

    def __init__(self) -> None:
        self._parts: dict[str, object] = {}
        self._operator: list[OperatorRequest] = []
        self._numbers: list[int | None] = []
        #: the sequence numbers (links.command_sequence) of the last bundle's operator requests
        self.operator_numbers: tuple[int | None, ...] = ()
        #: operator requests that did not decode: (command, reason, sequence number)
        self.refused: list[tuple[int, str, int | None]] = []

    def add(self, msg) -> DroneTelemetry | None:
        """Feed one message; returns the telemetry when ``msg`` ends a complete bundle."""
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6)
            number = sequence_number(msg.param7)
            try:
                self._operator.append(OperatorRequest.from_params(msg.command, params))
                self._numbers.append(number)
            except ValueError as exc:
                self.refused.append((msg.command, str(exc), number))
            return None
        if kind != "TIMESYNC":
            self._parts[kind] = msg
            return None
        p = self._parts
        needed = ("HEARTBEAT", "LOCAL_POSITION_NED", "VFR_HUD", "EXTENDED_SYS_STATE")
        if not all(k in p for k in needed):
            return None
        hb, pos, hud, ext = (p[k] for k in needed)
        wp = p.get("MISSION_CURRENT")
        operator, self._operator = tuple(self._operator), []
        self.operator_numbers, self._numbers = tuple(self._numbers), []
        return DroneTelemetry(
            time_usec=msg.ts1 // 1000,
            position=(pos.x, -pos.y, -pos.z),
            velocity=(pos.vx, -pos.vy, -pos.vz),
            airspeed=hud.airspeed,
            armed=bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            landed=ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND,
            mode=flight_mode(hb.custom_mode),
            waypoint_index=0 if wp is None else wp.seq,
            operator=operator,
        )
