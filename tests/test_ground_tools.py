"""Ground tools connect: a pymavlink client listening where QGroundControl (14550) and MAVSDK
(14540) listen sees the vehicle as PX4 shows itself, gets its telemetry, has its requests answered,
and the run folder holds a .tlog pymavlink reads."""

from __future__ import annotations

import math
import subprocess
import time
from collections import Counter

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from links.hil import HOME_LAT_DEG
from tests.test_stack import find_free_instance, run_args, stop
from tools.stack.ports import ports_for

TIMEOUT = 120.0  # s: the stack's start-up includes loading the compiled plant


def client(port: int):
    return mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
    )


def receive(conn, kind: str, timeout: float = 10.0, where=lambda m: True):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.5)
        if m is not None and where(m):
            return m
    raise AssertionError(f"no {kind} within {timeout} s")


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """A running stack (pumping mission, lockstep) and clients on its GCS and API ports."""
    out = tmp_path_factory.mktemp("ground-tools")
    instance = find_free_instance()
    ports = ports_for(instance)
    gcs, api = client(ports.gcs), client(ports.api)
    proc = subprocess.Popen(
        run_args(out, instance, 300.0), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        yield gcs, api, out
    finally:
        stop(proc)
        gcs.close()
        api.close()


def test_the_vehicle_looks_like_a_px4_vtol(stack):
    gcs, api, _ = stack
    hb = gcs.wait_heartbeat(timeout=TIMEOUT)
    assert hb is not None, "no HEARTBEAT"
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mavlink.MAV_TYPE_VTOL_QUADROTOR
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert api.wait_heartbeat(timeout=10) is not None  # the API port gets it too
    pos = receive(gcs, "GLOBAL_POSITION_INT")
    assert abs(pos.lat * 1e-7 - HOME_LAT_DEG) < 0.01  # near the pad
    att = receive(gcs, "ATTITUDE")
    assert all(math.isfinite(v) for v in (att.roll, att.pitch, att.yaw))
    ext = receive(gcs, "EXTENDED_SYS_STATE")
    assert ext.vtol_state in (mavlink.MAV_VTOL_STATE_MC, mavlink.MAV_VTOL_STATE_FW)


def test_ping_and_requests_are_answered(stack):
    gcs, _, _ = stack
    gcs.wait_heartbeat(timeout=TIMEOUT)
    gcs.mav.ping_send(123456, 7, 0, 0)
    pong = receive(gcs, "PING", where=lambda m: m.seq == 7)
    assert (pong.target_system, pong.target_component, pong.time_usec) == (255, 190, 123456)

    gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    ack = receive(gcs, "COMMAND_ACK", where=lambda m: m.command == 512)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (255, 190)
    version = receive(gcs, "AUTOPILOT_VERSION")
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT

    gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = receive(gcs, "COMMAND_ACK", where=lambda m: m.command == mavlink.MAV_CMD_DO_SET_ROI)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_set_message_interval_stops_and_restores_a_stream(stack):
    gcs, _, _ = stack
    gcs.wait_heartbeat(timeout=TIMEOUT)
    attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE
    cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    gcs.mav.command_long_send(1, 1, cmd, 0, attitude, -1, 0, 0, 0, 0, 0)
    assert receive(gcs, "COMMAND_ACK", where=lambda m: m.command == cmd).result == 0
    seen = Counter()
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        m = gcs.recv_match(blocking=True, timeout=0.2)
        if m is not None:
            seen[m.get_type()] += 1
    assert seen["ATTITUDE"] == 0 and seen["ATTITUDE_QUATERNION"] > 5
    gcs.mav.command_long_send(1, 1, cmd, 0, attitude, 0, 0, 0, 0, 0, 0)  # 0: the default rate
    receive(gcs, "ATTITUDE")


def test_the_run_folder_holds_a_tlog(stack):
    gcs, _, out = stack
    gcs.wait_heartbeat(timeout=TIMEOUT)
    gcs.mav.ping_send(99, 99, 0, 0)
    receive(gcs, "PING", where=lambda m: m.seq == 99)
    log = mavutil.mavlink_connection(str(out / "ground.tlog"), dialect="common")
    kinds = Counter()
    while (m := log.recv_match()) is not None:
        kinds[m.get_type()] += 1
    assert kinds["HEARTBEAT"] > 0 and kinds["GLOBAL_POSITION_INT"] > 0
    assert kinds["PING"] >= 2  # our request and the vehicle's answer


def command(conn, cmd: int, *params: float) -> int:
    """COMMAND_LONG to the vehicle; the result of its COMMAND_ACK."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return receive(conn, "COMMAND_ACK", where=lambda m: m.command == cmd).result


def heartbeat_where(conn, test, timeout: float):
    return receive(
        conn, "HEARTBEAT", timeout, where=lambda m: m.get_srcComponent() == 1 and test(m)
    )


def test_up_flies_what_a_ground_station_asks(tmp_path):
    """awe-sitl up: arm, take off, hold, land, with refusals that say why (3x real time)."""
    instance = find_free_instance()
    gcs = client(ports_for(instance).gcs)
    argv = [*run_args(tmp_path, instance, 0.0)[:3], "up", "--speed", "3", "--instance",
            str(instance), "--out", str(tmp_path), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    try:
        assert gcs.wait_heartbeat(timeout=TIMEOUT) is not None
        # a mode this vehicle does not fly from a ground station: refused, with the reason
        assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4) == mavlink.MAV_RESULT_DENIED
        text = receive(gcs, "STATUSTEXT")
        assert "supervisor" in text.text
        assert command(gcs, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_DENIED  # on the pad
        # QGroundControl's order: take-off first (NaN: the take-off altitude), then arm
        nan = math.nan
        takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
        assert command(gcs, takeoff, -1, 0, 0, nan, nan, nan, nan) == mavlink.MAV_RESULT_ACCEPTED
        assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        heartbeat_where(gcs, lambda m: m.base_mode & armed, 10)
        receive(gcs, "GLOBAL_POSITION_INT", 60, where=lambda m: m.relative_alt > 25_000)
        # in the air: disarming is refused, Hold is accepted and shown
        disarm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        assert command(gcs, disarm, 0) == mavlink.MAV_RESULT_DENIED
        assert command(gcs, mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 3) == mavlink.MAV_RESULT_ACCEPTED
        hold = (4 << 16) | (3 << 24)
        heartbeat_where(gcs, lambda m: m.custom_mode == hold, 10)
        assert command(gcs, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
        on_ground = mavlink.MAV_LANDED_STATE_ON_GROUND
        receive(gcs, "EXTENDED_SYS_STATE", 90, where=lambda m: m.landed_state == on_ground)
        heartbeat_where(gcs, lambda m: not m.base_mode & armed, 20)  # disarmed on touchdown
    finally:
        stop(proc)
        gcs.close()
    assert proc.returncode == 0, proc.stderr.read().decode()[-2000:]


def test_mavsdk_arms_takes_off_and_lands(tmp_path):
    """MAVSDK-Python (4.x, sync API) on the API port: arm, take off, land, with its telemetry."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import Telemetry

    instance = find_free_instance()
    argv = [*run_args(tmp_path, instance, 0.0)[:3], "up", "--speed", "3", "--instance",
            str(instance), "--out", str(tmp_path), "--quiet"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    try:
        with Mavsdk(cfg) as sdk:
            sdk.add_any_connection(f"udpin://127.0.0.1:{ports_for(instance).api}")
            drone = sdk.first_autopilot(timeout_s=TIMEOUT)
            assert drone is not None, "MAVSDK found no autopilot"
            telemetry, action = Telemetry(drone), Action(drone)

            def until(test, timeout: float, what: str) -> None:
                deadline = time.monotonic() + timeout
                while not test():
                    assert time.monotonic() < deadline, what
                    time.sleep(0.1)

            until(lambda: telemetry.health_all_ok(), 30, "MAVSDK never saw the vehicle healthy")
            action.arm()
            until(lambda: telemetry.armed(), 10, "not armed")
            action.takeoff()
            until(lambda: telemetry.in_air(), 30, "never in the air")
            until(lambda: telemetry.position().relative_altitude_m > 20, 60, "no climb")
            action.land()
            until(lambda: not telemetry.in_air(), 90, "did not land")
            until(lambda: not telemetry.armed(), 20, "not disarmed after touchdown")
    finally:
        stop(proc)
    assert proc.returncode == 0, proc.stderr.read().decode()[-2000:]
