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


def test_a_spinning_receive_takes_what_comes_within_the_spin_and_sleeps_after_it():
    a, b = _pair()
    a.spin = 0.05
    try:
        # within the spin: taken by the polling loop (no wait in poll)
        timer = threading.Timer(0.01, lambda: b.send(b.mav.ping_encode(1, 8, 0, 0)))
        timer.start()
        msgs = a.recv(5.0)
        timer.join()
        assert [m.seq for m in msgs] == [8]
        # after the spin: the receive sleeps in poll and a late datagram still wakes it
        timer = threading.Timer(0.2, lambda: b.send(b.mav.ping_encode(1, 9, 0, 0)))
        timer.start()
        start = time.monotonic()
        msgs = a.recv(5.0)
        timer.join()
        assert [m.seq for m in msgs] == [9]
        assert time.monotonic() - start < 4.0
        # a timeout shorter than the spin bounds the spin, and the spin counts into the timeout
        a.spin = 0.2
        start = time.monotonic()
        assert a.recv(0.1) == []
        assert 0.1 <= time.monotonic() - start < 0.19
        a.spin = 0.05
        start = time.monotonic()
        assert a.recv(0.1) == []
        assert 0.1 <= time.monotonic() - start < 0.14
        start = time.process_time()
        assert a.recv(0.3) == []  # 0.05 s of spinning, then asleep: far less CPU than wall
        assert time.process_time() - start < 0.2
    finally:
        a.close()
        b.close()


def test_only_lockstep_at_a_real_time_priority_spins(tmp_path, monkeypatch):
    import os

    from awe_core.params import load_params
    from tools.stack.component import ComponentContext, lockstep_spin

    params = load_params(overrides=("stack.lockstep_spin=0.002",))

    def ctx(realtime: bool) -> ComponentContext:
        return ComponentContext.make("sim", params, 0, tmp_path, realtime, 1.0)

    for policy, realtime, spin in (
        (os.SCHED_FIFO, False, 0.002),
        (os.SCHED_RR, False, 0.002),
        (os.SCHED_FIFO, True, 0.0),  # real time paces to the clock: nothing to spin for
        (os.SCHED_OTHER, False, 0.0),  # shared by CFS: spinning takes CPU from the peers
    ):
        monkeypatch.setattr(os, "sched_getscheduler", lambda pid, p=policy: p)
        assert lockstep_spin(ctx(realtime)) == spin, (policy, realtime)
