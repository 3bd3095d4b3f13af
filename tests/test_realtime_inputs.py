"""Real time: the plant waits for a late flight software or winch controller instead of flying on an
old command (tools/stack/realtime_inputs.py), over real loopback sockets and a fake Zenoh inbox;
and a flight software stopped (SIGSTOP) for half a second in the air: the stack waits for it and
the drone hovers on."""

from __future__ import annotations

import math
import os
import queue
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

import tools.stack.realtime_inputs as realtime_inputs
from links.hil import N_CONTROLS
from links.winch import DriveCommand
from tools.run_folder import read_log
from tools.stack.errors import LinkTimeoutError
from tools.stack.mavlink_udp import MavlinkUdp
from tools.stack.realtime_inputs import LatePeers
from tools.stack.testing import _children, command, receive, stack_up

AGE = 0.02  # s of simulated time: the default stack.realtime_max_command_age


@pytest.fixture
def hil():
    """(the simulator's end, the flight software's end) of a HIL link."""
    sim = MavlinkUdp(1, 51)
    fsw = MavlinkUdp(1, 1, peer=("127.0.0.1", sim.port))
    sim.peer = ("127.0.0.1", fsw.port)
    yield sim, fsw
    sim.close()
    fsw.close()


def send_actuators(fsw: MavlinkUdp, time_usec: int) -> None:
    fsw.send(fsw.mav.hil_actuator_controls_encode(time_usec, [0.5] * N_CONTROLS, 0, 0))


class FakeInbox:
    """The two calls LatePeers makes of a Zenoh inbox, on a queue a test thread fills."""

    def __init__(self) -> None:
        self.q: queue.Queue = queue.Queue()

    def latest(self):
        newest = None
        while True:
            try:
                newest = self.q.get_nowait()
            except queue.Empty:
                return newest

    def next(self, timeout: float):
        try:
            return self.q.get(timeout=timeout)
        except queue.Empty:
            raise LinkTimeoutError("no DriveCommand") from None


class Peer:
    lost = False


def test_a_fresh_command_is_taken_without_waiting(hil):
    sim, fsw = hil
    late = LatePeers(AGE)
    send_actuators(fsw, 96_000)
    time.sleep(0.02)
    got = late.actuators(sim, 100_000, due=True)  # 4 ms old
    assert got.time_usec == 96_000 and late.waits["flight software"] == [0, 0.0]
    assert late.slipped == 0.0


def test_a_late_flight_software_is_waited_for_and_the_wait_is_the_slip(hil):
    sim, fsw = hil
    late = LatePeers(AGE)
    send_actuators(fsw, 0)
    time.sleep(0.02)
    assert late.actuators(sim, 20_000, due=True).time_usec == 0  # 20 ms: still in force
    # at 40 ms the newest command answers the sample at 0: wait until one of >= 20 ms comes
    threading.Timer(0.15, send_actuators, (fsw, 36_000)).start()
    start = time.monotonic()
    got = late.actuators(sim, 40_000, due=True)
    waited = time.monotonic() - start
    assert got.time_usec == 36_000
    count, wall = late.waits["flight software"]
    assert count == 1 and 0.15 <= wall <= waited + 1e-6 and late.slipped == wall
    # between flight-software instants nothing is waited for
    assert late.actuators(sim, 80_000, due=False) is None and late.waits["flight software"][0] == 1


def test_a_silent_flight_software_is_given_up_on_once(hil, monkeypatch):
    monkeypatch.setattr(realtime_inputs, "LATE_WAIT_MAX", 0.1)
    sim, _ = hil
    late = LatePeers(AGE)
    start = time.monotonic()
    assert late.actuators(sim, 40_000, due=True) is None
    assert 0.1 <= time.monotonic() - start < 1.0
    # the plant runs on with a new budget: no wait again before that budget is used up
    assert late.actuators(sim, 44_000, due=True) is None and late.waits["flight software"][0] == 1


def test_zero_never_waits_and_an_injected_delay_widens_the_budget(hil):
    sim, fsw = hil
    assert LatePeers(0.0).actuators(sim, 10_000_000, due=True) is None
    late = LatePeers(AGE, speed=3.0, hil_delay=0.01)  # budget 20 + 2 * 10 * 3 = 80 ms
    send_actuators(fsw, 0)
    time.sleep(0.02)
    assert late.actuators(sim, 80_000, due=True).time_usec == 0
    assert late.waits["flight software"][0] == 0


def test_a_late_winch_controller_is_waited_for_a_lost_one_is_not():
    inbox, peer, late = FakeInbox(), Peer(), LatePeers(AGE)
    inbox.q.put(DriveCommand(0, 10.0))
    assert late.torque(inbox, 16_000, True, peer).torque == 10.0
    threading.Timer(0.1, inbox.q.put, (DriveCommand(32_000, 12.0),)).start()
    assert late.torque(inbox, 40_000, True, peer).torque == 12.0
    assert late.waits["winch controller"][0] == 1 and late.waits["winch controller"][1] >= 0.1
    peer.lost = True  # the drive failsafe's case: no waiting for a controller that is gone
    start = time.monotonic()
    assert late.torque(inbox, 200_000, True, peer) is None
    assert time.monotonic() - start < 0.05 and late.waits["winch controller"][0] == 1


def test_a_stopped_flight_software_in_the_air_stops_the_plant_and_the_drone_hovers_on(tmp_path):
    """``up --speed 3``: take off to 30 m, hold, then SIGSTOP the flight software for 0.5 s of wall
    time (1.5 s of simulated time at 3x, on rotor commands frozen mid-air without the wait). The
    plant waits for it: the flight software's log has no gap in simulated time, the simulator logs
    a wait of at least the stop, and the drone stays within 1 m of its height (frozen hover
    commands alone would keep it there too: the gap is what tells the wait happened)."""
    with stack_up(tmp_path) as stack:
        gcs = stack.client
        nan = math.nan
        takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
        assert command(gcs, takeoff, -1, 0, 0, nan, nan, nan, nan) == mavlink.MAV_RESULT_ACCEPTED
        assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        receive(gcs, "GLOBAL_POSITION_INT", 60, where=lambda m: m.relative_alt > 29_000)
        time.sleep(3.0)  # settled in hover at 30 m
        firmware = next(
            pid
            for pid, _ in _children(stack.proc.pid)
            if b"\0firmware\0" in Path(f"/proc/{pid}/cmdline").read_bytes()
        )
        before = receive(gcs, "GLOBAL_POSITION_INT", 5).relative_alt / 1000.0
        os.kill(firmware, signal.SIGSTOP)
        try:
            time.sleep(0.5)
        finally:
            os.kill(firmware, signal.SIGCONT)
        heights = []
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            heights.append(receive(gcs, "GLOBAL_POSITION_INT", 5).relative_alt / 1000.0)
        assert max(abs(h - before) for h in heights) < 1.0, (before, min(heights), max(heights))
    # the flight software logs at 50 Hz of the samples it takes: it missed none while stopped
    # (without the wait the plant ran on for 1.5 s, and the first sample after it was 1.5 s on)
    t = np.asarray(read_log(tmp_path / "flight.csv")["t"])
    t = t[t > 5.0]  # in the air (the start-up has gaps of its own)
    assert np.diff(t).max() < 0.1
    report = next(
        line for line in (tmp_path / "logs" / "sim.log").read_text().splitlines()
        if "real time: waited" in line
    )  # fmt: skip
    wall = float(report.split("flight software (")[1].split(" s)")[0])
    assert wall >= 0.45, report
