"""A stop signal ends a component even when it lands inside library code that turns every
Exception into its own error: pymavlink builds each received message inside ``except Exception``
and hands back a BAD_DATA for it, so a stop raised there as an Exception was swallowed, the
handler had already turned the signals off, and the simulator flew on until the launcher's SIGKILL
took the plant log's unflushed second with it (a CI run lost 0.94 s of plant.csv that way). A
process parsing heartbeats in a loop under run_component hung on SIGTERM 15 times in 90 so (0 in
60 since); rather than a test that catches that by chance, this one raises the stop inside the
message's constructor itself.

And a stop signal that one of Zenoh's threads takes (the kernel hands a process's signal to any
thread that does not block it) still ends a component waiting on an inbox, within the launcher's
grace: Python only runs the handler in the main thread, at its next bytecode."""

from __future__ import annotations

import sys
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.test_launcher import wait_for
from tools.stack.component import StoppedError
from tools.stack.launcher import Component, Launcher


def test_a_stop_raised_while_pymavlink_builds_a_message_is_not_swallowed(monkeypatch):
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = sender.heartbeat_encode(0, 0, 0, 0, 0).pack(sender)
    receiver = mavlink.MAVLink(None)
    receiver.robust_parsing = True  # as tools/stack/mavlink_udp.py parses

    def stopped_here(self, *args):
        # what the signal handler does when SIGTERM arrives during the message's constructor
        raise StoppedError("SIGTERM")

    monkeypatch.setattr(mavlink.MAVLink_heartbeat_message, "__init__", stopped_here)
    with pytest.raises(StoppedError):
        receiver.parse_buffer(frame)


# A component waiting 10 s on an inbox with SIGTERM blocked in its main thread only: Zenoh's
# threads, started before the block, are the only ones the kernel can hand the signal to.
WAITS_ON_AN_INBOX = """
import signal, socket, sys
from pathlib import Path
import zenoh
from awe_core.params import load_params
from links.winch import DriveState
from tools.stack.component import ComponentContext, run_component
from tools.stack.zenoh_link import Inbox, session_config

def wait_for_a_drive_state_that_never_comes():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with zenoh.open(session_config("127.0.0.1", port, True)) as session:
        inbox = Inbox(session, "stop-test", DriveState)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
        print("ready", flush=True)
        inbox.next(10.0)

ctx = ComponentContext.make("waiter", load_params(), 0, Path(sys.argv[1]), False, 1.0)
sys.exit(run_component(ctx, wait_for_a_drive_state_that_never_comes))
"""


def test_a_stop_signal_another_thread_takes_ends_an_inbox_wait(tmp_path):
    code = [sys.executable, "-c", WAITS_ON_AN_INBOX, str(tmp_path)]
    launcher = Launcher([Component("waiter", code)], tmp_path / "logs")
    log = launcher.log_path("waiter")
    try:
        launcher.start()
        wait_for(lambda: "ready" in log.read_text(), timeout=60.0)
        t0 = time.monotonic()
        launcher.stop(grace=2.0)
        stop_s = time.monotonic() - t0
    finally:
        launcher.stop()
    # it stopped itself (a wait of 10 s would have been killed at the end of the 2 s grace)
    assert launcher.killed_at_stop == (), log.read_text()
    assert launcher.returncodes() == {"waiter": 0}
    assert "waiter: stopped (SIGTERM)" in log.read_text()
    assert stop_s < 1.0
