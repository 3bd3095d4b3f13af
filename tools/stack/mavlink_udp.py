"""One MAVLink 2 endpoint on one UDP socket. pymavlink encodes and parses every message; this class
only moves the bytes and remembers the peer (a server endpoint answers whoever wrote first).

Injected link faults (:mod:`links.packet_faults`) apply to the datagrams it sends, and, for a link
whose other end is not ours (a ground tool), to the datagrams it receives. Delayed and held-back
datagrams go out (or come in) on the next send, receive or pending call once they are due; a
receive wakes up for them."""

from __future__ import annotations

import contextlib
import os
import select
import socket
import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import TypeVar

from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Faults
from links.packet_faults import FaultLevels, PacketFaults, stream_seed
from tools.stack.errors import LinkTimeoutError

T = TypeVar("T")
ANNOUNCE_PERIOD = 0.5  # s between announcements while waiting for a peer
#: Receive buffer [bytes]. The kernel counts each datagram's overhead (~2 kB for a small one), so
#: the default 208 kB holds only about a hundred: a reader busy for a second would lose datagrams.
RECEIVE_BUFFER = 4 << 20
#: Lockstep: a waiter that has no answer this long after its request sends the request again
#: [s], then after twice as long, up to RESEND_MAX (plus twice the link's injected delay). A lost
#: datagram then costs a few ms, not stack.lockstep_timeout; an answer that was only slow gets a
#: duplicate request, which the peer answers again and the waiter ignores.
RESEND_FIRST = 0.002
RESEND_MAX = 0.2
SEND_WAIT = 0.1  # s, the longest wait for room in a full send buffer

Address = tuple[str, int]


def link_faults(
    faults: Faults, link: str, name: str
) -> PacketFaults[bytes] | PacketFaults[tuple[bytes, Address]] | None:
    """The fault model of one direction of a link (``link``: "ground" or "hil"; ``name``: the
    direction, e.g. "supervisor/firmware", which seeds it), or None when its faults are off."""
    levels = FaultLevels.of(faults, link)
    if not levels.active:
        return None
    return PacketFaults(levels, stream_seed(faults.seed, name))


def enlarge_receive_buffer(sock: socket.socket) -> None:
    """Ask for RECEIVE_BUFFER (the kernel may grant less: net.core.rmem_max)."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)


class MavlinkUdp:
    def __init__(
        self,
        system_id: int,
        component_id: int,
        bind: tuple[str, int] = ("127.0.0.1", 0),
        peer: tuple[str, int] | None = None,
        only_peer: bool = False,
        faults_out: PacketFaults[bytes] | None = None,
        faults_in: PacketFaults[tuple[bytes, Address]] | None = None,
        clock: Callable[[], float] = time.monotonic,
        spin: float = 0.0,
    ) -> None:
        """``bind``: local address (port 0: any); ``peer``: where to send (None: learn it from the
        first datagram received); ``only_peer``: drop datagrams from any other address (a link
        between two components: nobody else may write into it); ``faults_out`` / ``faults_in``:
        injected faults of what it sends / receives (None: none); ``clock``: their time [s];
        ``spin``: how long a receive that waits polls, yielding the CPU at each try, before it
        sleeps [s] (:func:`tools.stack.component.lockstep_spin`)."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        enlarge_receive_buffer(self.sock)
        self.sock.bind(bind)
        # non-blocking for good, waits by poll: a settimeout per receive cost a syscall of its own
        self.sock.setblocking(False)
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)
        self.spin = spin
        self.peer = peer
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.only_peer = only_peer
        self.rejected = 0  # datagrams or frames that did not parse (bad CRC, garbage)
        self.foreign = 0  # datagrams dropped because they came from another address (only_peer)
        # see every frame sent / received (a .tlog writer)
        self.tap_sent: Callable[[bytes], None] | None = None
        self.tap_received: Callable[[bytes], None] | None = None
        self.faults_out = faults_out
        self.faults_in = faults_in
        self._clock = clock
        self._inbox: deque[tuple[bytes, Address]] = deque()  # received, through faults_in
        self.resent = 0  # lockstep requests sent again (wait_for's resend)
        self.waits = 0  # wait_for calls (lockstep waits and start-up)
        self.waited = 0.0  # wall time spent in them [s]
        self.wait_cpu = 0.0  # the main thread's CPU time in them [s] (parsing, wake-ups)
        delay = 0.0 if faults_out is None else faults_out.levels.delay
        self.resend_after = RESEND_FIRST + 2 * delay  # s, the first resend of a wait
        self.resend_max = RESEND_MAX + 2 * delay  # s, the longest between resends

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, *msgs: mavlink.MAVLink_message) -> bytes:
        """Send the messages in one datagram (no-op while the peer is unknown); the datagram,
        for :meth:`send_datagram` to send again."""
        if self.peer is None:
            return b""
        data = b"".join(self.pack(*msgs))
        self.send_datagram(data)
        return data

    def pack(self, *msgs: mavlink.MAVLink_message) -> list[bytes]:
        """The frames of the messages, numbered in sequence, for :meth:`send_datagram` (a
        datagram holds whole frames: any run of them is a datagram too)."""
        frames = []
        for m in msgs:
            frames.append(m.pack(self.mav))
            self.mav.seq = (self.mav.seq + 1) % 256
            if self.tap_sent is not None:
                self.tap_sent(frames[-1])
        return frames

    def send_datagram(self, data: bytes) -> None:
        """Send one datagram as it is (through the injected faults)."""
        if self.peer is None or not data:
            return
        if self.faults_out is None:
            self._sendto(data)
            return
        for d in self.faults_out.submit(data, self._clock()):
            self._sendto(d)

    def _sendto(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except BlockingIOError:  # the send buffer is full (the socket never blocks): wait for it
            select.select([], [self.sock], [], SEND_WAIT)
            self.sock.sendto(data, self.peer)

    def _recvfrom(self, timeout: float | None) -> tuple[bytes, Address] | None:
        """The next datagram as it arrived, or None after ``timeout`` s (None: block, 0: poll)."""
        try:
            return self.sock.recvfrom(65535)
        except BlockingIOError:
            if timeout is not None and timeout <= 0.0:
                return None
        if self.spin > 0.0:
            start = time.perf_counter()
            if got := self._spin(self.spin if timeout is None else timeout):
                return got
            if timeout is not None:  # the rest of it asleep
                timeout = max(0.0, timeout - (time.perf_counter() - start))
        if not self._poll.poll(None if timeout is None else timeout * 1e3):  # ms
            return None
        try:
            return self.sock.recvfrom(65535)
        except BlockingIOError:
            return None

    def _spin(self, timeout: float) -> tuple[bytes, Address] | None:
        """Poll for a datagram for up to ``spin`` s (at most ``timeout``), yielding the CPU to
        whatever else may run between tries. A lockstep answer that comes within it costs no
        wake-up of a sleeping process: ~45 us of latency and ~15 us of CPU per hop here, ~400
        hops per simulated second (docs/links.md, "Lockstep waits poll before they sleep")."""
        end = time.perf_counter() + min(self.spin, timeout)
        while True:
            os.sched_yield()
            try:
                return self.sock.recvfrom(65535)
            except BlockingIOError:
                if time.perf_counter() >= end:
                    return None

    def _flush(self) -> None:
        """Send the delayed datagrams that are due, and take in the received ones that are."""
        if self.faults_out is not None and self.peer is not None:
            for d in self.faults_out.due(self._clock()):
                self._sendto(d)
        if self.faults_in is not None:
            self._inbox.extend(self.faults_in.due(self._clock()))

    def _next_wakeup(self) -> float | None:
        times = [f.next_due() for f in (self.faults_out, self.faults_in) if f is not None]
        times = [t for t in times if t is not None]
        return min(times) if times else None

    def _read(self, timeout: float | None) -> tuple[bytes, Address] | None:
        """The next datagram delivered (None on timeout); ``timeout`` None blocks, 0 polls.
        Meanwhile delayed datagrams go out when they are due."""
        if self.faults_out is None and self.faults_in is None:
            return self._recvfrom(timeout)
        end = None if timeout is None else self._clock() + timeout
        while True:
            self._flush()
            if self._inbox:
                return self._inbox.popleft()
            now = self._clock()
            wait = None if end is None else max(0.0, end - now)
            wake = self._next_wakeup()
            if wake is not None:
                wait = max(0.0, wake - now) if wait is None else min(wait, max(0.0, wake - now))
            got = self._recvfrom(wait)
            if got is None:
                if end is not None and self._clock() >= end:
                    self._flush()
                    return self._inbox.popleft() if self._inbox else None
                continue
            if self.faults_in is None:
                return got
            self._inbox.extend(self.faults_in.submit(got, self._clock()))

    def recv(self, timeout: float | None) -> list[mavlink.MAVLink_message]:
        """The messages of the next datagram ([] on timeout); ``timeout`` None blocks, 0 polls."""
        got = self._read(timeout)
        return [] if got is None else self._parse(*got)

    def _parse(self, data: bytes, addr: tuple[str, int]) -> list[mavlink.MAVLink_message]:
        """The good messages of one datagram (the rest counted as rejected)."""
        if self.peer is None:
            self.peer = addr
        elif self.only_peer and addr != self.peer:
            self.foreign += 1
            return []
        self._new_datagram()
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError:
            self.rejected += 1
            return []
        good = [m for m in msgs if not isinstance(m, mavlink.MAVLink_bad_data)]
        self.rejected += len(msgs) - len(good)
        if self.tap_received is not None:
            for m in good:
                self.tap_received(m.get_msgbuf())
        return good

    def pending(self, max_datagrams: int = 256) -> list[mavlink.MAVLink_message]:
        """The messages of every datagram already queued (at most ``max_datagrams``, so that a
        flood cannot hold a fixed-rate loop); never waits. Unlike looping on ``recv(0.0)``, a
        datagram of garbage does not end the draining early."""
        msgs: list[mavlink.MAVLink_message] = []
        if self.faults_out is not None or self.faults_in is not None:
            for _ in range(max_datagrams):
                got = self._read(0.0)
                if got is None:
                    break
                msgs += self._parse(*got)
            return msgs
        for _ in range(max_datagrams):
            try:
                data, addr = self.sock.recvfrom(65535)
            except BlockingIOError:
                break
            msgs += self._parse(data, addr)
        return msgs

    def _new_datagram(self) -> None:
        """Forget the bytes of an unfinished frame: a UDP datagram holds whole frames, so the rest
        of a truncated one must not swallow the next datagram's first frame (pymavlink's parser
        keeps its buffer across calls, as for a serial stream)."""
        mav = self.mav
        if len(mav.buf) > mav.buf_index:
            self.rejected += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def wait_for(
        self,
        accept: Callable[[list[mavlink.MAVLink_message]], T | None],
        timeout: float,
        what: str,
        announce: mavlink.MAVLink_message | None = None,
        resend: bytes | None = None,
    ) -> T:
        """Receive until ``accept(messages)`` returns something; meanwhile send ``announce`` every
        ANNOUNCE_PERIOD s (so the peer learns this address), and the datagram ``resend`` (the
        request this waits on) again after ``resend_after`` s, backing off to RESEND_MAX.
        LinkTimeoutError after ``timeout``."""
        start = time.monotonic()
        c0 = time.thread_time()
        self.waits += 1
        try:
            return self._wait_for(accept, start + timeout, timeout, what, announce, resend)
        finally:
            self.waited += time.monotonic() - start
            self.wait_cpu += time.thread_time() - c0

    def _wait_for(
        self,
        accept: Callable[[list[mavlink.MAVLink_message]], T | None],
        deadline: float,
        timeout: float,
        what: str,
        announce: mavlink.MAVLink_message | None,
        resend: bytes | None,
    ) -> T:
        next_announce = 0.0
        period = self.resend_after
        next_resend = time.monotonic() + period
        while True:
            now = time.monotonic()
            if now > deadline:
                raise LinkTimeoutError(f"no {what} for {timeout:g} s")
            if announce is not None and now >= next_announce:
                self.send(announce)
                next_announce = now + ANNOUNCE_PERIOD
            wait = min(ANNOUNCE_PERIOD, deadline - now)
            if resend:
                if now >= next_resend:
                    self.send_datagram(resend)
                    self.resent += 1
                    period = min(2 * period, self.resend_max)
                    next_resend = now + period
                wait = min(wait, max(0.0, next_resend - now))
            got = accept(self.recv(wait))
            if got is not None:
                return got

    def close(self) -> None:
        self.sock.close()


@contextlib.contextmanager
def link_counters(ctx, links: dict[str, MavlinkUdp]) -> Iterator[None]:
    """On the way out (also when stopped), log what each link refused: frames that did not parse
    or did not check, and datagrams from strangers; then the lockstep requests each sent again
    and, one line per faulted direction, what the injected faults did."""
    try:
        yield
    finally:
        counts = ", ".join(
            f"{n} {u.rejected} rejected {u.foreign} foreign" for n, u in links.items()
        )
        ctx.log(f"links: {counts}")
        ctx.log("links resent: " + ", ".join(f"{n} {u.resent}" for n, u in links.items()))
        waits = (
            f"{n} {u.waits} x {u.waited:.3f} s (cpu {u.wait_cpu:.3f} s)"
            for n, u in links.items()
            if u.waits
        )
        ctx.log("links waited: " + ", ".join(waits))
        for n, u in links.items():
            for direction, f in (("out", u.faults_out), ("in", u.faults_in)):
                if f is not None:
                    ctx.log(f"link faults: {n} {direction}: {f.counts.line()}")
