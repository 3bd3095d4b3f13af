"""A ground station's mission, end to end: ``awe-sitl up`` (real time, the fixture's speed), a
pymavlink client uploads take-off, a hover waypoint and a landing, downloads them back identical,
arms, switches to Mission mode and watches each item reached until the vehicle is down."""

from __future__ import annotations

import contextlib
import math
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from links.hil import lat_lon_of
from tools.stack.testing import command, receive, receive_saying, stack_up

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION_MODE = (4 << 16) | (4 << 24)
NAN = math.nan


def plan() -> list[mavlink.MAVLink_message]:
    """Take-off to 8 m, hover 4 m east of the pad for 1 s, land there."""
    lat, lon = lat_lon_of(0.0, -4.0)  # east = -y_F
    rows = [
        (mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, NAN), 0, 0, 8.0),
        (mavlink.MAV_CMD_NAV_WAYPOINT, (1.0, 0.0, 0.0, NAN), lat, lon, 8.0),
        (mavlink.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, NAN), 0, 0, 0.0),
    ]
    return [
        mavlink.MAVLink_mission_item_int_message(1, 1, seq, REL, cmd, 0, 1, *p, x, y, z, MISSION)
        for seq, (cmd, p, x, y, z) in enumerate(rows)
    ]


def upload(conn, items: list) -> int:
    """The ground station's side of an upload; the vehicle's MISSION_ACK result."""
    conn.mav.mission_count_send(1, 1, len(items), MISSION)
    while True:
        m = receive(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 5.0)
        if m.get_type() == "MISSION_ACK":
            return m.type
        conn.mav.send(items[m.seq])  # re-requests (the vehicle's retries) are answered again


def download(conn) -> list:
    conn.mav.mission_request_list_send(1, 1, MISSION)
    count = receive(conn, "MISSION_COUNT", 5.0).count
    got = []
    for seq in range(count):
        conn.mav.mission_request_int_send(1, 1, seq, MISSION)
        got.append(receive(conn, "MISSION_ITEM_INT", 5.0, where=lambda m, s=seq: m.seq == s))
    conn.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, MISSION)
    return got


def reached(conn, seq: int, timeout: float) -> None:
    """Wait for MISSION_ITEM_REACHED ``seq``; a failure tells what the vehicle said meanwhile."""
    receive_saying(conn, "MISSION_ITEM_REACHED", timeout, where=lambda m: m.seq == seq)


def fields(m) -> tuple:
    values = (m.param1, m.param2, m.param3, m.param4, m.z)
    floats = tuple("nan" if math.isnan(v) else v for v in values)
    return (m.seq, m.frame, m.command, m.autocontinue, m.x, m.y, *floats)


def test_a_ground_station_uploads_a_mission_and_the_vehicle_flies_it(awe_stack):
    gcs = awe_stack.client
    items = plan()
    assert upload(gcs, items) == mavlink.MAV_MISSION_ACCEPTED
    got = download(gcs)
    packed = [mavlink.MAVLink(None).parse_buffer(m.pack(gcs.mav))[0] for m in items]
    assert [fields(m) for m in got] == [fields(m) for m in packed]
    # Mission mode, then arm: the mission starts on arming (as PX4)
    assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4) == mavlink.MAV_RESULT_ACCEPTED
    receive(gcs, "HEARTBEAT", 10, where=lambda m: m.custom_mode == MISSION_MODE)
    assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    for seq in range(len(items)):
        reached(gcs, seq, 90)
        if seq == 1:  # the waypoint: hovering 4 m east of the pad at 8 m
            pos = receive(gcs, "LOCAL_POSITION_NED")
            assert abs(pos.y - 4.0) < 1.5 and abs(-pos.z - 8.0) < 1.5
    cur = receive(gcs, "MISSION_CURRENT", 5, where=lambda m: m.mission_state != 0)
    assert cur.mission_state == mavlink.MISSION_STATE_COMPLETE and cur.total == len(items)
    on_ground = mavlink.MAV_LANDED_STATE_ON_GROUND
    receive(gcs, "EXTENDED_SYS_STATE", 10, where=lambda m: m.landed_state == on_ground)
    hb = receive(gcs, "HEARTBEAT", 10, where=lambda m: m.get_srcComponent() == 1)
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # disarmed on touchdown
    assert hb.custom_mode != MISSION_MODE  # the mission is over


def until(test, timeout: float, what: str) -> None:
    """Poll ``test`` every 0.2 s until it holds (AssertionError ``what`` after ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while not test():
        assert time.monotonic() < deadline, what
        time.sleep(0.2)


@contextlib.contextmanager
def mavsdk_drone(port: int):
    """MAVSDK-Python (sync API) as a ground station on ``port``: the vehicle's mission_raw,
    action and telemetry plugins, once it has found the autopilot."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.telemetry import Telemetry

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as sdk:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        drone = sdk.first_autopilot(timeout_s=30.0)
        assert drone is not None, "MAVSDK found no autopilot"
        yield MissionRaw(drone), Action(drone), Telemetry(drone)


def test_mavsdk_uploads_downloads_and_flies_a_raw_mission(awe_stack):
    """MAVSDK-Python (4.x, sync API, mission_raw) on the API port: the same mission."""
    from mavsdk.plugins.mission_raw import MissionItem

    items = [
        MissionItem(m.seq, m.frame, m.command, int(m.seq == 0), m.autocontinue, m.param1,
                    m.param2, m.param3, m.param4, m.x, m.y, m.z, MISSION)
        for m in plan()
    ]  # fmt: skip
    with mavsdk_drone(awe_stack.ports.api) as (mission, action, telemetry):
        mission.upload_mission(items)
        got = mission.download_mission()
        assert [fields(m) for m in got] == [fields(m) for m in items]
        until(lambda: telemetry.health_all_ok(), 30, "MAVSDK never saw the vehicle healthy")
        action.arm()
        mission.start_mission()
        until(lambda: telemetry.in_air(), 30, "never in the air")
        until(lambda: mission.is_mission_finished(), 120, "the mission did not finish")
        until(lambda: not telemetry.armed(), 30, "not disarmed after touchdown")


#: The traction of the MAVSDK generation mission ends at this tether length [m] (from 280 m):
#: 10 s of traction instead of 56 s, the mission 145 s instead of 196 s simulated (17 s less
#: of the test at 3x real time); what the test checks is the mission protocol, not the power.
SHORT_TRACTION_END = 300.0


@pytest.fixture
def generation_stack(tmp_path):
    """``awe-sitl up`` with the shorter traction."""
    with stack_up(tmp_path, "--set", f"supervisor.traction_end_length={SHORT_TRACTION_END:g}") as s:
        yield s


def test_mavsdk_flies_a_mission_with_power_generation_to_its_landing(generation_stack):
    """MAVSDK-Python mission_raw: take-off, one pumping cycle (AWE_START_GENERATION item, free
    flight reentry), land. The supervisor flies the cycle and its landing; the mission finishes
    with the drone disarmed on the pad."""
    from mavsdk.plugins.mission_raw import MissionItem

    from links.ground import AWE_START_GENERATION

    frame_mission = mavlink.MAV_FRAME_MISSION
    items = [
        MissionItem(0, REL, mavlink.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0, NAN, 0, 0, 10.0, MISSION),
        MissionItem(1, frame_mission, AWE_START_GENERATION, 0, 1, 1, 0, 0, 0, 0, 0, 0, MISSION),
        MissionItem(2, REL, mavlink.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, NAN, 0, 0, 0.0, MISSION),
    ]
    with mavsdk_drone(generation_stack.ports.api) as (mission, action, telemetry):
        mission.upload_mission(items)
        until(lambda: telemetry.health_all_ok(), 30, "MAVSDK never saw the vehicle healthy")
        action.arm()
        mission.start_mission()
        until(lambda: telemetry.in_air(), 30, "never in the air")
        # the generation start point lies far above the take-off height: only the supervisor flies there
        until(lambda: telemetry.position().relative_altitude_m > 30.0, 120, "never climbed out")
        until(lambda: mission.is_mission_finished(), 240, "the mission did not finish")
        until(lambda: not telemetry.armed(), 30, "not disarmed after touchdown")
        position = telemetry.position_velocity_ned().position
        assert math.hypot(position.north_m, position.east_m) < 2.0  # on the pad
    # the generation item is reached only when the supervisor has landed the drone (ground.tlog)
    time.sleep(1.0)  # the tlog is flushed every 0.5 s
    log = mavutil.mavlink_connection(
        str(generation_stack.out / "ground.tlog"), dialect="development"
    )
    height = None
    while (m := log.recv_match(type=["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"])) is not None:
        if m.get_type() == "GLOBAL_POSITION_INT":
            height = m.relative_alt / 1000.0
        elif m.seq == 1:
            break
    assert m is not None, "the generation item was never reached"
    assert height is not None and height < 1.0, f"generation item reached at {height} m"
