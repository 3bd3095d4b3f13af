"""Scripted mission tests: a pytest fixture that starts the stack and hands the test a connected
MAVLink client, plus the few helpers such a test needs.

In a project's ``conftest.py``::

    pytest_plugins = ["tools.stack.testing"]

and in a test::

    def test_take_off_and_land(awe_stack):
        gcs = awe_stack.client
        assert command(gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        ...

The stack is ``awe-sitl up`` (idle, real time, ``AWE_SITL_TEST_SPEED`` times the wall clock,
default 3) on a free instance, with its run folder in the test's ``tmp_path``. It is stopped, all
its processes with it, when the test ends, whether the test passed or failed; a test that passed
fails if a component had to be killed because it did not stop in time (the message shows the end
of its log).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil

from links.status_text import StatusTextAssembler
from tools.stack.launcher import tail_of_log
from tools.stack.mavlink_udp import enlarge_receive_buffer
from tools.stack.ports import DEFAULT_PORTS, Ports, find_free_instance, ports_for

#: Longest wait for the stack's first HEARTBEAT [s] (its start-up loads the compiled plant).
STARTUP_TIMEOUT = 120.0


def free_instance(start: int | None = None) -> int:
    """A stack instance whose ports are free, searched from a random start (other test sessions
    on the same machine pick theirs too).

    Under pytest-xdist, worker K of W takes only instances n with n % W == K. Two workers probing
    at the same moment could otherwise both take n, or take n and n + 10, whose ground-tool ports
    overlap (ports.find_free_instance): the stacks then hear each other. Residues apart by W never
    differ by 0 or by the ports' shift of 10 when W divides it (W = 2 in CI)."""
    first = random.randrange(10, 80) if start is None else start
    worker, workers = (
        os.environ.get("PYTEST_XDIST_WORKER"),
        os.environ.get("PYTEST_XDIST_WORKER_COUNT"),
    )
    shift = DEFAULT_PORTS.gcs - DEFAULT_PORTS.api
    if worker and workers and worker.startswith("gw") and shift % int(workers) == 0:
        k, w = int(worker[2:]), int(workers)
        first += (k - first) % w  # the first instance >= start of this worker's residue
        return find_free_instance(first, step=w)
    return find_free_instance(first)


def mavlink_client(port: int):
    """A pymavlink connection listening where the vehicle sends (ids of a ground station)."""
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="development"
    )
    enlarge_receive_buffer(conn.port)  # a test that looks away for a while loses nothing
    return conn


def receive_saying(conn, kind: str, timeout: float, where: Callable = lambda m: True):
    """Like :func:`receive`, also collecting the STATUSTEXT texts that came meanwhile (long ones
    put together from their chunks): (message, texts); the AssertionError after ``timeout`` s
    tells what the vehicle said."""
    texts: list[str] = []
    chunks = StatusTextAssembler()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=[kind, "STATUSTEXT"], blocking=True, timeout=0.5)
        if m is not None and m.get_type() == "STATUSTEXT":
            if (text := chunks.feed(m)) is not None:
                texts.append(text)
        elif m is not None and where(m):
            return m, texts
    raise AssertionError(f"no {kind} within {timeout:g} s; the vehicle said {texts}")


def receive(conn, kind: str, timeout: float = 10.0, where: Callable = lambda m: True):
    """The next ``kind`` message for which ``where`` holds (AssertionError after ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.5)
        if m is not None and where(m):
            return m
    raise AssertionError(f"no {kind} within {timeout} s")


def command(conn, cmd: int, *params: float, timeout: float = 10.0) -> int:
    """COMMAND_LONG to the vehicle (system 1, component 1); the result of its COMMAND_ACK."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return receive(conn, "COMMAND_ACK", timeout, where=lambda m: m.command == cmd).result


def assert_stopped_cleanly(out: Path, lines: int = 80) -> None:
    """No component of the stack run in run folder ``out`` had to be killed because it did not
    stop in time (``summary.json``'s ``killed_at_stop``). Otherwise the AssertionError carries the
    last ``lines`` lines of each such component's log: its threads' stacks."""
    path = out / "summary.json"
    killed = json.loads(path.read_text()).get("killed_at_stop", []) if path.exists() else []
    tails = "".join(
        f"\n--- the end of logs/{name}.log:\n" + tail_of_log(out / "logs" / f"{name}.log", lines)
        for name in killed
    )
    assert not killed, f"killed because they did not stop in time: {killed}{tails}"


def _start_time(pid: int) -> str | None:
    """Field 22 of /proc/PID/stat (start time in clock ticks), or None if the process is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _children(pid: int) -> list[tuple[int, str]]:
    """The children of ``pid`` with their start times (the launcher's components)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append((int(entry.name), fields[19]))
    return found


def stop_launcher(proc: subprocess.Popen, timeout: float = 30.0) -> None:
    """Ctrl-C to a launcher we started (it stops its components, then writes the run folder), then
    kill it if it hangs. A launcher killed before it stopped its components would leave them
    running in their own sessions, so their process groups are killed too (each only if its leader
    is still the process we saw, by start time: a recycled pid is never hit)."""
    components = _children(proc.pid)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    for pid, started in components:
        if _start_time(pid) == started:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)


@dataclass
class StackUnderTest:
    instance: int
    ports: Ports
    out: Path
    proc: subprocess.Popen
    client: object  # pymavlink connection on the ground-station port


def stack_speed() -> float:
    """Simulated over wall time of the test stacks (AWE_SITL_TEST_SPEED, default 3)."""
    return float(os.environ.get("AWE_SITL_TEST_SPEED", "3"))


@contextlib.contextmanager
def stack_up(out: Path, *options: str) -> Iterator[StackUnderTest]:
    """``awe-sitl up [options]`` on a free instance with its run folder in ``out``, and a
    pymavlink client that has its first HEARTBEAT; every process is stopped on the way out."""
    instance = free_instance()
    ports = ports_for(instance)
    client = mavlink_client(ports.gcs)  # listening before the vehicle starts sending
    argv = [sys.executable, "-m", "tools.cli", "up", "--speed", f"{stack_speed():g}", "--instance",
            str(instance), "--out", str(out), "--quiet", *options]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        if client.wait_heartbeat(timeout=STARTUP_TIMEOUT) is None:
            err = proc.stderr.read().decode() if proc.poll() is not None else ""
            raise AssertionError(f"no HEARTBEAT from the stack in {STARTUP_TIMEOUT:g} s {err}")
        yield StackUnderTest(instance, ports, out, proc, client)
    finally:
        stop_launcher(proc)
        client.close()
    assert_stopped_cleanly(out)  # only after a test that passed: its own failure comes first


@pytest.fixture
def awe_stack(tmp_path: Path) -> Iterator[StackUnderTest]:
    """``awe-sitl up`` on a free instance and a pymavlink client that has its first HEARTBEAT."""
    with stack_up(tmp_path) as stack:
        yield stack
