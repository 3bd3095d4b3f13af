"""The MAVLink UDP endpoint's receive and send paths (tools/stack/mavlink_udp.py), in-process over
real loopback sockets: a receive waits for its timeout and no longer, a datagram sent meanwhile
wakes it, and the frames of one datagram are each a datagram of their own (the supervisor sends
its TIMESYNC answer again as the last frame alone)."""

from __future__ import annotations

import threading
import time

from tools.stack.mavlink_udp import MavlinkUdp


def _pair() -> tuple[MavlinkUdp, MavlinkUdp]:
    a = MavlinkUdp(1, 1)
    b = MavlinkUdp(255, 190, peer=("127.0.0.1", a.port))
    a.peer = ("127.0.0.1", b.port)
    return a, b


def test_a_receive_waits_for_its_timeout_and_a_datagram_wakes_it():
    a, b = _pair()
    try:
        start = time.monotonic()
        assert a.recv(0.05) == []
        waited = time.monotonic() - start
        assert 0.05 <= waited < 1.0
        assert a.recv(0.0) == []  # a poll returns at once
        timer = threading.Timer(0.05, lambda: b.send(b.mav.ping_encode(1, 7, 0, 0)))
        timer.start()
        start = time.monotonic()
        msgs = a.recv(5.0)
        timer.join()
        assert [m.get_type() for m in msgs] == ["PING"]
        assert msgs[0].seq == 7
        assert time.monotonic() - start < 4.0  # woken by the datagram, not by the timeout
    finally:
        a.close()
        b.close()


def test_each_packed_frame_is_a_datagram_of_its_own():
    a, b = _pair()
    try:
        frames = b.pack(b.mav.ping_encode(1, 1, 0, 0), b.mav.timesync_encode(5, 42))
        b.send_datagram(b"".join(frames))
        assert [m.get_type() for m in a.recv(1.0)] == ["PING", "TIMESYNC"]
        b.send_datagram(frames[-1])  # the answer sent again: the same frame, alone
        (again,) = a.recv(1.0)
        assert (again.get_type(), again.tc1, again.ts1) == ("TIMESYNC", 5, 42)
        assert a.rejected == 0
    finally:
        a.close()
        b.close()
