"""A stop signal ends a component even when it lands inside library code that turns every
Exception into its own error: pymavlink builds each received message inside ``except Exception``
and hands back a BAD_DATA for it, so a stop raised there as an Exception was swallowed, the
handler had already turned the signals off, and the simulator flew on until the launcher's SIGKILL
took the plant log's unflushed second with it (a CI run lost 0.94 s of plant.csv that way). A
process parsing heartbeats in a loop under run_component hung on SIGTERM 15 times in 90 so (0 in
60 since); rather than a test that catches that by chance, this one raises the stop inside the
message's constructor itself."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tools.stack.component import StoppedError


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
