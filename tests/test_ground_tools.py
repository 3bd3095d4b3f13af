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
from tests.test_stack import run_args
from tools.stack.ports import ports_for
from tools.stack.testing import STARTUP_TIMEOUT, free_instance, receive, stop_launcher
from tools.stack.testing import mavlink_client as client


@pytest.fixture(scope="module")
def stack(tmp_path_factory):
    """A running stack (pumping mission, lockstep) and clients on its GCS and API ports."""
    out = tmp_path_factory.mktemp("ground-tools")
    instance = free_instance()
    ports = ports_for(instance)
    gcs, api = client(ports.gcs), client(ports.api)
    proc = subprocess.Popen(
        run_args(out, instance, 300.0), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    try:
        yield gcs, api, out
    finally:
        stop_launcher(proc)
        gcs.close()
        api.close()


def test_the_vehicle_looks_like_a_px4_vtol(stack):
    gcs, api, _ = stack
    hb = gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT)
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
    gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT)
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
    gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT)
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
    gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT)
    gcs.mav.ping_send(99, 99, 0, 0)
    receive(gcs, "PING", where=lambda m: m.seq == 99)
    # the writer flushes every 0.5 s of wall time: read until the frames just sent are in
    deadline = time.monotonic() + 10.0
    while True:
        log = mavutil.mavlink_connection(str(out / "ground.tlog"), dialect="common")
        kinds = Counter()
        while (m := log.recv_match()) is not None:
            kinds[m.get_type()] += 1
        log.close()
        if kinds["PING"] >= 2 or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert kinds["HEARTBEAT"] > 0 and kinds["GLOBAL_POSITION_INT"] > 0
    assert kinds["PING"] >= 2  # our request and the vehicle's answer


def test_phases_and_tether_telemetry_reach_the_tools(stack):
    gcs, _, _ = stack
    gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT)
    length = receive(gcs, "NAMED_VALUE_FLOAT", 20, where=lambda m: m.name == "TETHER_L")
    assert length.value > 0 and length.get_srcSystem() == 1
    phase = receive(gcs, "STATUSTEXT", 60, where=lambda m: m.text.startswith("Phase "))
    assert "cycle" in phase.text
