"""Mission items as the vehicle stores and flies them: the MISSION_ITEM_INT fields, the checks an
uploaded item must pass (each failure with the MAV_MISSION_RESULT that names the bad field), and
the item's target in the F frame.

Items (MAVLink numbers; "alt" is param7 / z, lat/lon params 5 and 6):

- NAV_TAKEOFF (22): alt (global frame); climbs straight up from where it is.
- NAV_WAYPOINT (16), a hover point: lat/lon/alt (global frame); p1 hold time [s], p2 acceptance
  radius [m] (0 or NaN: the default), p4 yaw [deg, NED heading] (NaN: keep the heading).
- AWE_START_GENERATION (31011): p1 cycles (an integer >= 1), p2 strategy index into
  ``STRATEGY_CODES`` (NaN or -1: the parameter); MAV_FRAME_MISSION.
- NAV_LAND (21): lat/lon (global frame; both 0: straight down).
- NAV_RETURN_TO_LAUNCH (20): a global frame or MAV_FRAME_MISSION.

Global frames: MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (alt above home) and MAV_FRAME_GLOBAL_INT (alt
above mean sea level; home is ``links.hil.HOME_ALT_M``), and their non-INT twins with the same
meaning. Latitude and longitude map to F by the flat-earth projection of the HIL link
(``links.hil.position_of``). Local frames are not offered (MAV_MISSION_UNSUPPORTED_FRAME).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from firmware_py.generation import AWE_START_GENERATION, STRATEGY_CODES
from links.hil import HOME_ALT_M, position_of

#: Hover waypoints, take-off and landing points: at most this far from home horizontally [m], and
#: between these heights above home [m]. The tethered drone hovers near its ground station; 120 m
#: is the usual ceiling for drones in open airspace.
MAX_RADIUS = 100.0
MIN_HEIGHT = 2.0  # the commander's lowest take-off height
MAX_HEIGHT = 120.0
MAX_CYCLES = 1000  # as supervisor.cycles
MAX_HOLD = 3600.0  # s

NAV_COMMANDS = (
    mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_WAYPOINT,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
)
COMMANDS = (*NAV_COMMANDS, AWE_START_GENERATION)
RELATIVE_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
AMSL_FRAMES = (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL)
GLOBAL_FRAMES = RELATIVE_FRAMES + AMSL_FRAMES
#: MISSION_ITEM (float degrees) frames -> the INT frame the item is stored in (1e-7 deg).
_INT_FRAME = {
    mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}

Problem = tuple[int, str]  # MAV_MISSION_RESULT, reason for STATUSTEXT


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One item, as MISSION_ITEM_INT carries it: x, y latitude and longitude [1e-7 deg] in the
    global frames (otherwise params 5 and 6), z altitude [m] (otherwise param 7)."""

    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @staticmethod
    def from_message(m: mavlink.MAVLink_message) -> MissionItem:
        """From MISSION_ITEM_INT, or from the legacy MISSION_ITEM (float degrees: stored in the
        INT frame, rounded to 1e-7 deg)."""
        frame, x, y = m.frame, m.x, m.y
        if m.get_type() == "MISSION_ITEM":
            if frame in _INT_FRAME:
                frame, x, y = _INT_FRAME[frame], round(x * 1e7), round(y * 1e7)
            elif not (math.isfinite(x) and math.isfinite(y)):
                x, y = 0, 0  # NaN params 5, 6 of a non-positional item: unused
            else:
                x, y = round(x), round(y)
        return MissionItem(
            m.command, frame, m.param1, m.param2, m.param3, m.param4, x, y, m.z, m.autocontinue
        )

    def message(
        self, seq: int, current: bool, target: tuple[int, int]
    ) -> mavlink.MAVLink_mission_item_int_message:
        """The MISSION_ITEM_INT of this item at ``seq`` for ``target`` (system, component)."""
        return mavlink.MAVLink_mission_item_int_message(
            target[0], target[1], seq, self.frame, self.command, int(current), self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z,
            mavlink.MAV_MISSION_TYPE_MISSION,
        )  # fmt: skip

    def height(self) -> float:
        """The item's altitude as height above home [m] (global frames)."""
        return self.z - HOME_ALT_M if self.frame in AMSL_FRAMES else self.z

    def position(self) -> tuple[float, float]:
        """The item's latitude and longitude as (x, y) in F [m] (global frames)."""
        return position_of(self.x, self.y)

    def has_point(self) -> bool:
        """A landing point is given (latitude and longitude both 0: land straight down)."""
        return not (self.x == 0 and self.y == 0)


def check_item(item: MissionItem, generation_available: bool) -> Problem | None:
    """Why ``item`` cannot be flown (MAV_MISSION_RESULT and reason), or None when it can."""
    cmd = item.command
    if cmd not in COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"command {cmd} is not a mission item here"
    if cmd == AWE_START_GENERATION:
        return _check_generation(item, generation_available)
    if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        if item.frame not in (*GLOBAL_FRAMES, mavlink.MAV_FRAME_MISSION):
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"return: frame {item.frame}"
        return None
    if item.frame not in GLOBAL_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame}: use a global frame"
    if cmd == mavlink.MAV_CMD_NAV_LAND:
        return _check_point(item) if item.has_point() else None
    if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
        return _check_height(item)
    # waypoint
    if not (math.isfinite(item.param1) and 0.0 <= item.param1 <= MAX_HOLD):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"hold {item.param1} s: 0 to {MAX_HOLD:g} s"
    if not (math.isnan(item.param2) or 0.0 <= item.param2 <= MAX_RADIUS):
        return mavlink.MAV_MISSION_INVALID_PARAM2, f"acceptance radius {item.param2} m"
    if math.isinf(item.param4):
        return mavlink.MAV_MISSION_INVALID_PARAM4, "yaw must be finite (NaN: keep)"
    return _check_point(item) or _check_height(item)


def _check_point(item: MissionItem) -> Problem | None:
    if abs(item.x) > 900_000_000:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X, f"latitude {item.x * 1e-7} deg"
    if abs(item.y) > 1_800_000_000:
        return mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {item.y * 1e-7} deg"
    x, y = item.position()
    distance = math.hypot(x, y)
    if distance > MAX_RADIUS:
        # the whole point is out of range; name the coordinate that takes it farthest
        code = mavlink.MAV_MISSION_INVALID_PARAM5_X
        if abs(y) > abs(x):
            code = mavlink.MAV_MISSION_INVALID_PARAM6_Y
        return code, f"{distance:.0f} m from home (at most {MAX_RADIUS:.0f} m)"
    return None


def _check_height(item: MissionItem) -> Problem | None:
    h = item.height()
    if not (math.isfinite(h) and MIN_HEIGHT <= h <= MAX_HEIGHT):
        return mavlink.MAV_MISSION_INVALID_PARAM7, (
            f"height {h:.1f} m above home: {MIN_HEIGHT:g} to {MAX_HEIGHT:g} m"
        )
    return None


def _check_generation(item: MissionItem, generation_available: bool) -> Problem | None:
    if not generation_available:
        return mavlink.MAV_MISSION_UNSUPPORTED, "power generation is not available"
    if item.frame != mavlink.MAV_FRAME_MISSION:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME, "generation: use MAV_FRAME_MISSION"
    cycles = item.param1
    if not (math.isfinite(cycles) and cycles == int(cycles) and 1 <= cycles <= MAX_CYCLES):
        return mavlink.MAV_MISSION_INVALID_PARAM1, f"cycles {cycles}: 1 to {MAX_CYCLES}"
    if strategy_of(item) is None and not _default_strategy(item.param2):
        return (
            mavlink.MAV_MISSION_INVALID_PARAM2,
            f"strategy {item.param2}: 0 to {len(STRATEGY_CODES) - 1}",
        )
    return None


def _default_strategy(p: float) -> bool:
    return math.isnan(p) or p == -1


def strategy_of(item: MissionItem) -> str | None:
    """The generation item's strategy name (None: the parameter's, or not a known index)."""
    p = item.param2
    if math.isfinite(p) and p == int(p) and 0 <= p < len(STRATEGY_CODES):
        return STRATEGY_CODES[int(p)]
    return None
