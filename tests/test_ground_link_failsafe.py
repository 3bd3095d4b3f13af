"""Ground-link loss across processes: ``awe-sitl up`` with failsafe.ground_link_action = land. A
pymavlink ground station arms and takes off, then falls silent (it only listens); after
failsafe.ground_link_timeout of wall-clock silence the vehicle says so and lands on the spot
(docs/reliability.md)."""

from __future__ import annotations

import subprocess
import sys
import time

from pymavlink.dialects.v20 import common as mavlink

from tools.stack.ports import ports_for
from tools.stack.testing import (
    STARTUP_TIMEOUT,
    command,
    free_instance,
    mavlink_client,
    receive,
    stop_launcher,
)

TIMEOUT = 1.0  # s, wall clock: failsafe.ground_link_timeout for the test


def test_a_silent_ground_station_makes_the_vehicle_land(tmp_path):
    instance = free_instance()
    gcs = mavlink_client(ports_for(instance).gcs)
    argv = [
        sys.executable, "-m", "tools.cli", "up", "--speed", "3", "--instance", str(instance),
        "--out", str(tmp_path), "--quiet",
        "--set", 'failsafe.ground_link_action="land"',
        "--set", f"failsafe.ground_link_timeout={TIMEOUT}",
    ]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert gcs.wait_heartbeat(timeout=STARTUP_TIMEOUT) is not None, "no vehicle"
        assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        nan = float("nan")
        takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
        assert command(gcs, takeoff, 0, 0, 0, nan, nan, nan, 488.0 + 6.0) == 0  # 6 m above home
        # the ground station keeps its 1 Hz HEARTBEAT (here 4 Hz) until the drone is above 4 m,
        # then falls silent: a take-off slower than TIMEOUT on a loaded machine is no failure
        deadline = time.monotonic() + 30
        while True:
            gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.25)
            if m is not None and m.relative_alt > 4_000:
                break
            assert time.monotonic() < deadline, "no climb above 4 m within 30 s"
        silent_from = time.monotonic()  # the last thing the ground station says
        texts: list[str] = []

        def said(m) -> bool:
            texts.append(m.text)
            return m.text == "Ground link lost: landed, disarmed"

        receive(gcs, "STATUSTEXT", 60, where=said)
        lost = [t for t in texts if t.startswith("Ground link lost")]
        assert lost == [
            "Ground link lost: land",
            "Ground link lost: landing on the spot",
            "Ground link lost: landed, disarmed",
        ]
        assert time.monotonic() - silent_from > TIMEOUT
        armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        receive(
            gcs,
            "HEARTBEAT",
            10,
            where=lambda m: m.get_srcComponent() == 1 and not m.base_mode & armed,
        )
        on_ground = mavlink.MAV_LANDED_STATE_ON_GROUND
        receive(gcs, "EXTENDED_SYS_STATE", 10, where=lambda m: m.landed_state == on_ground)
    finally:
        stop_launcher(proc)
        gcs.close()
