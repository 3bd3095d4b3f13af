"""Real time with a late component: the plant waits for a late flight software or winch controller
instead of flying on an old command (tools/stack/realtime_inputs.py), over real loopback sockets
and a fake Zenoh inbox; a flight software stopped (SIGSTOP) for half a second in the air: the stack
waits for it and the drone hovers on; a simulator stopped on the pad: the vehicle reports its
sensors unhealthy and refuses to arm until the samples come again."""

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
from tools.stack.testing import _children, command, receive, receive_saying, stack_up

AGE = 0.02  # s of simulated time: the default stack.realtime_max_command_age
STOP_S = 0.5  # s of wall time the flight software is stopped in the air
SPEED = float(os.environ.get("AWE_SITL_TEST_SPEED", "3"))  # of the test stacks (stack_up)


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
    # the timer runs from a moment before the wait begins: its 0.15 s bound the wait from below
    # less that moment (the winch test's twin measured 0.09993 s of 0.1 in CI)
    assert count == 1 and 0.14 <= wall <= waited + 1e-6 and late.slipped == wall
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
    lines: list[str] = []
    inbox, peer, late = FakeInbox(), Peer(), LatePeers(AGE, log=lines.append)
    inbox.q.put(DriveCommand(0, 10.0))
    assert late.torque(inbox, 16_000, True, peer).torque == 10.0
    threading.Timer(0.1, inbox.q.put, (DriveCommand(32_000, 12.0),)).start()
    called = time.monotonic()  # the timer runs from a moment before the wait begins
    assert late.torque(inbox, 40_000, True, peer).torque == 12.0
    took = time.monotonic() - called
    count, waited = late.waits["winch controller"]
    assert count == 1 and 0.09 <= waited <= took  # 0.09993 s in CI: the timer started first
    # each wait is logged as it ends (a process killed later still leaves it)
    assert lines == [
        f"real time: late winch controller at t = 0.040 s: waited {waited:.3f} s of wall time, "
        "got its command"
    ]
    peer.lost = True  # the drive failsafe's case: no waiting for a controller that is gone
    start = time.monotonic()
    assert late.torque(inbox, 200_000, True, peer) is None
    assert time.monotonic() - start < 0.05 and late.waits["winch controller"][0] == 1
    assert len(lines) == 1  # no wait, no line


def test_a_stopped_flight_software_in_the_air_stops_the_plant_and_the_drone_hovers_on(tmp_path):
    """``up --speed 3``: take off to 30 m, hold, then SIGSTOP the flight software for 0.5 s of wall
    time (1.5 s of simulated time at 3x, on rotor commands frozen mid-air without the wait). The
    plant waits for it: the flight software's log has no gap of the stop's length, the simulator logs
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
        firmware = component_pid(stack, "firmware")
        before = receive(gcs, "GLOBAL_POSITION_INT", 5).relative_alt / 1000.0
        os.kill(firmware, signal.SIGSTOP)
        try:
            time.sleep(STOP_S)
        finally:
            os.kill(firmware, signal.SIGCONT)
        heights = []
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            heights.append(receive(gcs, "GLOBAL_POSITION_INT", 5).relative_alt / 1000.0)
        assert max(abs(h - before) for h in heights) < 1.0, (before, min(heights), max(heights))
    # The flight software logs every 5th tick the sample it took: the plant did not run on
    # through the stop (1.5 s of simulated time). Without the wait the gap is about the stop
    # (1.04 s and 1.61 s measured, realtime_max_command_age=0). With it, what is left is the
    # catch-up of a starved simulator, in steps of the command age bound: 0.04 s on a quiet
    # machine, 0.136 s with the suite and two busy processes on two cores. The bound is half
    # the stop.
    t = np.asarray(read_log(tmp_path / "flight.csv")["t"])
    t = t[t > 5.0]  # in the air (the start-up has gaps of its own)
    assert np.diff(t).max() < 0.5 * STOP_S * SPEED
    # each wait is logged as it ends (the total at the simulator's exit was missing once in CI:
    # a process that does not get to its exit leaves these lines all the same)
    sim_log = (tmp_path / "logs" / "sim.log").read_text().splitlines()
    waits = [line for line in sim_log if "real time: late flight software" in line]
    wall = sum(float(line.split("waited ")[1].split(" s")[0]) for line in waits)
    assert wall >= 0.9 * STOP_S, "\n".join(waits or sim_log[-15:])


def component_pid(stack, name: str) -> int:
    """The pid of the stack's ``name`` process (a child of the launcher)."""
    return next(
        pid
        for pid, _ in _children(stack.proc.pid)
        if f"\0{name}\0".encode() in Path(f"/proc/{pid}/cmdline").read_bytes()
    )


def test_a_silent_simulator_makes_the_sensors_unhealthy_and_arming_is_refused(tmp_path):
    """``up --speed 3`` on the pad, the simulator stopped (SIGSTOP): after 0.5 s of wall time the
    vehicle says "Sensors lost", SYS_STATUS clears the sensor and pre-arm health bits (MAVSDK's
    "armable", QGroundControl's "Not Ready"), and arming is refused with the reason; once the
    simulator runs again, "Sensors back", healthy, and arming is accepted."""
    gyro, prearm = mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, mavlink.MAV_SYS_STATUS_PREARM_CHECK
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    with stack_up(tmp_path) as stack:
        gcs = stack.client
        healthy = receive(gcs, "SYS_STATUS", 10).onboard_control_sensors_health
        assert healthy & gyro and healthy & prearm
        sim = component_pid(stack, "sim")
        os.kill(sim, signal.SIGSTOP)
        try:
            # sent at once on the change (the streams wait: they run on the frozen sample time)
            lost = lambda m: not m.onboard_control_sensors_health & gyro  # noqa: E731
            status, texts = receive_saying(gcs, "SYS_STATUS", 5, where=lost)
            assert not status.onboard_control_sensors_health & prearm
            assert status.onboard_control_sensors_present & gyro  # present, not healthy
            gcs.mav.command_long_send(1, 1, arm, 0, 1, 0, 0, 0, 0, 0, 0)
            ack, more = receive_saying(gcs, "COMMAND_ACK", 5, where=lambda m: m.command == arm)
            assert ack.result == mavlink.MAV_RESULT_DENIED
            time.sleep(0.5)
        finally:
            os.kill(sim, signal.SIGCONT)
        _, later = receive_saying(
            gcs, "SYS_STATUS", 10, where=lambda m: m.onboard_control_sensors_health & prearm
        )
        said = texts + more + later
        assert "Sensors lost: no HIL sample" in said and "Sensors back: HIL samples again" in said
        assert any("no sensor data" in t for t in said)
        assert command(gcs, arm, 1) == mavlink.MAV_RESULT_ACCEPTED
