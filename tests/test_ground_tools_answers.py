"""Every command and mode request of the ground-tool interface answered as the state allows, in
one table, on ``awe-sitl up`` with the drone disarmed on the pad: for each, what is refused here and
what is accepted here (the accepted flight requests, which need the drone in the air, are flown in
test_ground_tools_flying.py and test_mission_flight.py; docs/links.md lists the answers).

GET_HOME_POSITION has no refused case: home is the pad, known from the start."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase
from links.ground import (
    AWE_START_GENERATION,
    AWE_STOP_GENERATION,
    phase_custom_mode,
    px4_custom_mode,
    tool_custom_mode,
)
from links.hil import HOME_LAT_DEG, HOME_LON_DEG
from tools.stack.testing import receive

OK = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
NAN = math.nan
C = mavlink
AVAILABLE_MODES = 435
HOLD, LAND, RTL, STABILIZED = (4, 3), (4, 6), (4, 5), (7, 0)

# (what, command or ("SET_MODE", custom_mode) or ("COMMAND_INT", command), params 1-7, expected
# result), in this order
TABLE = [
    ("REQUEST_MESSAGE AUTOPILOT_VERSION", C.MAV_CMD_REQUEST_MESSAGE, (148,), OK),
    ("REQUEST_MESSAGE of an unknown message", C.MAV_CMD_REQUEST_MESSAGE, (60000,), UNSUPPORTED),
    (
        "REQUEST_MESSAGE AVAILABLE_MODES, no such index",
        C.MAV_CMD_REQUEST_MESSAGE,
        (AVAILABLE_MODES, 99),
        DENIED,
    ),
    ("SET_MESSAGE_INTERVAL ATTITUDE 10 Hz", C.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 100_000), OK),
    ("SET_MESSAGE_INTERVAL ATTITUDE 100 kHz", C.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 10), DENIED),
    (
        "SET_MESSAGE_INTERVAL of an unknown message",
        C.MAV_CMD_SET_MESSAGE_INTERVAL,
        (60000, 100_000),
        UNSUPPORTED,
    ),
    ("GET_HOME_POSITION", C.MAV_CMD_GET_HOME_POSITION, (), OK),
    ("SET_MODE Hold on the pad", ("SET_MODE", px4_custom_mode(*HOLD)), (), OK),
    ("SET_MODE an AWE phase", ("SET_MODE", phase_custom_mode(Phase.TRACTION)), (), DENIED),
    ("SET_MODE Ready (shown only)", ("SET_MODE", tool_custom_mode(FlightMode.IDLE)), (), DENIED),
    ("SET_MODE Stabilized", ("SET_MODE", px4_custom_mode(*STABILIZED)), (), DENIED),
    ("DO_SET_MODE Land on the pad", C.MAV_CMD_DO_SET_MODE, (1, *LAND), DENIED),
    ("DO_SET_MODE Return on the pad", C.MAV_CMD_DO_SET_MODE, (1, *RTL), DENIED),
    ("DO_SET_MODE Mission without a mission", C.MAV_CMD_DO_SET_MODE, (1, 4, 4), DENIED),
    ("DO_SET_MODE with NaN modes", C.MAV_CMD_DO_SET_MODE, (1, NAN, NAN), DENIED),
    ("NAV_LAND on the pad", C.MAV_CMD_NAV_LAND, (), DENIED),
    ("NAV_RETURN_TO_LAUNCH on the pad", C.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), DENIED),
    ("NAV_TAKEOFF to 5 m AMSL (below home)", C.MAV_CMD_NAV_TAKEOFF, (*(NAN,) * 6, 5.0), DENIED),
    ("MISSION_START without a mission", C.MAV_CMD_MISSION_START, (0, 0), DENIED),
    ("AWE start generation while disarmed", AWE_START_GENERATION, (1, 0), DENIED),
    ("AWE start generation with 1.5 cycles", AWE_START_GENERATION, (1.5, 0), DENIED),
    ("AWE stop generation, none running", AWE_STOP_GENERATION, (), DENIED),
    ("DO_SET_ROI (not offered)", C.MAV_CMD_DO_SET_ROI, (), UNSUPPORTED),
    ("COMMAND_INT DO_REPOSITION on the pad", ("COMMAND_INT", C.MAV_CMD_DO_REPOSITION), (), DENIED),
    ("COMMAND_INT GET_HOME_POSITION", ("COMMAND_INT", C.MAV_CMD_GET_HOME_POSITION), (), OK),
    ("disarm on the pad", C.MAV_CMD_COMPONENT_ARM_DISARM, (0,), OK),
    ("arm on the pad", C.MAV_CMD_COMPONENT_ARM_DISARM, (1,), OK),
    ("DO_SET_MODE Hold armed on the pad", C.MAV_CMD_DO_SET_MODE, (1, *HOLD), OK),
    ("disarm again", C.MAV_CMD_COMPONENT_ARM_DISARM, (0,), OK),
]


def ask(conn, request, params: tuple) -> int:
    """Send one row's request; the result of the COMMAND_ACK that answers it."""
    if isinstance(request, tuple) and request[0] == "COMMAND_INT":  # 10 m above home, at home
        command = request[1]
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        lat, lon = round(HOME_LAT_DEG * 1e7), round(HOME_LON_DEG * 1e7)
        conn.mav.command_int_send(1, 1, frame, command, 0, 0, -1, 0, 0, NAN, lat, lon, 10.0)
    elif isinstance(request, tuple):  # the SET_MODE message: answered as DO_SET_MODE (as PX4)
        _, custom = request
        conn.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom)
        command = mavlink.MAV_CMD_DO_SET_MODE
    else:
        command = request
        p = list(params) + [NAN if command == mavlink.MAV_CMD_NAV_TAKEOFF else 0.0] * 7
        conn.mav.command_long_send(1, 1, command, 0, *p[:7])
    return receive(conn, "COMMAND_ACK", 10, where=lambda m: m.command == command).result


def test_each_request_is_answered_as_the_state_on_the_pad_allows(awe_stack):
    gcs = awe_stack.client
    got = [(what, ask(gcs, request, params)) for what, request, params, _ in TABLE]
    wrong = [
        f"{what}: got {result}, expected {expected}"
        for (what, result), (_, _, _, expected) in zip(got, TABLE, strict=True)
        if result != expected
    ]
    assert not wrong, "\n".join(wrong)
