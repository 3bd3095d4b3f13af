"""Packet loss on the ground links, across the processes (issue 8: "20 % packet loss on the ground
link — the mission still completes"): a one-cycle pumping mission in lockstep with 20 % of the
datagrams dropped both ways on the supervisor link flies the phases of the lossless flight, and
``awe-sitl up`` with 20 % loss each way on the ground-tool links still answers PING and
PARAM_REQUEST_READ after a few retries. Every process started here is stopped by its id."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time

from pymavlink.dialects.v20 import common as mavlink

from groundstation.supervisor import Phase, ReentryStrategy, forward_transition
from links.ground import AWE_START_GENERATION, phase_custom_mode
from tools.stack.testing import free_instance, receive, stack_up

#: A short one-cycle mission (about 100 s simulated): start point 150 m out, a 15 m traction,
#: the rotation reentry, a quicker hover back and descent.
SHORT_MISSION = (
    "supervisor.cycles=1",
    "supervisor.strategy=rotation",
    "tethered.loops=up",
    "supervisor.takeoff_altitude=15",
    "supervisor.start_distance=150",
    "supervisor.start_elevation=0.52",
    "supervisor.traction_end_length=165",
    "supervisor.reentry_end_length=150",
    "control.max_hover_speed=10",
    "control.max_descent_rate=3",
    "control.pole_hover_position=0.3",
)
MAX_TIME = 300.0
LOSS = 0.2


def lossless_phases() -> list[str]:
    """The phases a lossless one-cycle flight goes through: the supervisor's forward transitions
    from the pad to the pad (the in-process flight of SHORT_MISSION flies exactly these, in
    98-100 s; test_pumping_mission checks the full missions against them)."""
    phases, phase = [], Phase.IDLE
    while phase is not None:
        phases.append(phase.name)
        step = forward_transition(phase, ReentryStrategy.ROTATION, last_cycle=True)
        phase = None if step is None else step.target
    return phases


def _fault_counts(log: str, link: str) -> tuple[int, int]:
    """(sent, dropped) of one faulted direction, from a component's exit lines."""
    m = re.search(rf"link faults: {link} out: (\d+) sent (\d+) dropped", log)
    assert m is not None, log
    return int(m[1]), int(m[2])


def _within_4_sigma(dropped: int, sent: int, p: float) -> bool:
    return abs(dropped - sent * p) <= 4 * math.sqrt(sent * p * (1 - p))


def test_pumping_mission_completes_with_20_percent_loss_on_the_supervisor_link(tmp_path):
    out = tmp_path
    sets = [a for o in SHORT_MISSION for a in ("--set", o)]
    argv = [sys.executable, "-m", "tools.cli", "run", "--mission", "pumping", "--max-time",
            str(MAX_TIME), "--instance", str(free_instance()), "--out", str(out), "--quiet",
            "--json", "--fault", f"ground_loss={LOSS}", *sets]  # fmt: skip
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["transport"] == "lockstep"
    assert got["completed"], got["failure"]
    assert [p["name"] for p in got["phases"]] == lossless_phases()
    assert got["commands"]["sent"] > 0 and got["commands"]["unacknowledged"] == 0
    # the vehicle executed each command once, whatever copies arrived
    firmware_log = (out / "logs" / "firmware.log").read_text()
    executed = re.search(r"supervisor commands: (\d+) executed", firmware_log)
    assert executed is not None and int(executed[1]) == got["commands"]["sent"], firmware_log
    # both directions of the supervisor link dropped a fifth of their datagrams
    for name in ("firmware", "supervisor"):
        log = (out / "logs" / f"{name}.log").read_text()
        sent, dropped = _fault_counts(log, "supervisor")
        assert sent > 1000 and _within_4_sigma(dropped, sent, LOSS), (name, sent, dropped)


def _ask(conn, send, kind: str, where, tries: int = 10, wait: float = 0.3) -> int:
    """Send a request until its answer comes; the number of tries it took."""
    for attempt in range(1, tries + 1):
        send()
        deadline = time.monotonic() + wait
        while (left := deadline - time.monotonic()) > 0:
            m = conn.recv_match(type=kind, blocking=True, timeout=left)
            if m is not None and where(m):
                return attempt
    raise AssertionError(f"no {kind} after {tries} tries")


def test_up_starts_a_generation_and_answers_pings_and_parameter_reads_through_20_percent_loss(
    tmp_path,
):
    """... and a power generation asked for through the lossy link reaches the supervisor (its
    request is repeated in the telemetry bundles until the supervisor answers it)."""
    with stack_up(tmp_path, "--fault", f"ground_loss={LOSS}") as stack:
        gcs = stack.client
        arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        _ask(gcs, lambda: gcs.mav.command_long_send(1, 1, arm, 0, 1, 0, 0, 0, 0, 0, 0),
             "COMMAND_ACK", lambda m: m.command == arm and m.result == 0)  # fmt: skip
        # a lost ACK makes the next try DENIED (already running): either answer will do
        _ask(gcs, lambda: gcs.mav.command_long_send(1, 1, AWE_START_GENERATION, 0, 1, 0, 0, 0,
                                                    0, 0, 0),
             "COMMAND_ACK", lambda m: m.command == AWE_START_GENERATION)  # fmt: skip
        # the supervisor flies it: the vehicle shows its phase as the mode
        phases = {phase_custom_mode(p) for p in (Phase.TAKEOFF, Phase.HOVER_TO_START)}
        receive(gcs, "HEARTBEAT", 60, where=lambda m: m.custom_mode in phases)
        tries = []
        for i in range(15):
            stamp = 1_000_000 + i

            def ping(s=stamp, i=i):
                gcs.mav.ping_send(s, i, 0, 0)

            def read():
                gcs.mav.param_request_read_send(1, 1, b"CTL_MAX_TILT", -1)

            tries.append(_ask(gcs, ping, "PING", lambda m, s=stamp: m.time_usec == s))
            tries.append(_ask(gcs, read, "PARAM_VALUE", lambda m: m.param_id == "CTL_MAX_TILT"))
    # a request and its answer each cross a 20 % loss: 64 % get through at the first try; all
    # got through, and the loss was really there (not every request at the first try)
    assert max(tries) <= 10
    assert 1 < sum(tries) / len(tries) < 3, tries
    log = (tmp_path / "logs" / "firmware.log").read_text()
    sent, dropped = _fault_counts(log, "gcs")
    assert _within_4_sigma(dropped, sent, LOSS), (sent, dropped)
