"""One MAVLink 2 endpoint on one UDP socket. pymavlink encodes and parses every message; this class
only moves the bytes and remembers the peer (a server endpoint answers whoever wrote first)."""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Callable, Iterator
from typing import TypeVar

from pymavlink.dialects.v20 import common as mavlink

from tools.stack.errors import LinkTimeoutError

T = TypeVar("T")
ANNOUNCE_PERIOD = 0.5  # s between announcements while waiting for a peer
#: Receive buffer [bytes]. The kernel counts each datagram's overhead (~2 kB for a small one), so
#: the default 208 kB holds only about a hundred: a reader busy for a second would lose datagrams.
RECEIVE_BUFFER = 4 << 20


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
    ) -> None:
        """``bind``: local address (port 0: any); ``peer``: where to send (None: learn it from the
        first datagram received); ``only_peer``: drop datagrams from any other address (a link
        between two components: nobody else may write into it)."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        enlarge_receive_buffer(self.sock)
        self.sock.bind(bind)
        self.peer = peer
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.only_peer = only_peer
        self.rejected = 0  # datagrams or frames that did not parse (bad CRC, garbage)
        self.foreign = 0  # datagrams dropped because they came from another address (only_peer)
        # see every frame sent / received (a .tlog writer)
        self.tap_sent: Callable[[bytes], None] | None = None
        self.tap_received: Callable[[bytes], None] | None = None

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def send(self, *msgs: mavlink.MAVLink_message) -> None:
        """Send the messages in one datagram (no-op while the peer is unknown)."""
        if self.peer is None:
            return
        frames = []
        for m in msgs:
            frames.append(m.pack(self.mav))
            self.mav.seq = (self.mav.seq + 1) % 256
            if self.tap_sent is not None:
                self.tap_sent(frames[-1])
        self.sock.sendto(b"".join(frames), self.peer)

    def recv(self, timeout: float | None) -> list[mavlink.MAVLink_message]:
        """The messages of the next datagram ([] on timeout); ``timeout`` None blocks, 0 polls."""
        self.sock.settimeout(timeout)
        try:
            data, addr = self.sock.recvfrom(65535)
        except (TimeoutError, BlockingIOError):
            return []
        return self._parse(data, addr)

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
        self.sock.setblocking(False)
        msgs: list[mavlink.MAVLink_message] = []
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
    ) -> T:
        """Receive until ``accept(messages)`` returns something; meanwhile send ``announce`` every
        ANNOUNCE_PERIOD s (so the peer learns this address). LinkTimeoutError after ``timeout``."""
        deadline = time.monotonic() + timeout
        next_announce = 0.0
        while True:
            now = time.monotonic()
            if now > deadline:
                raise LinkTimeoutError(f"no {what} for {timeout:g} s")
            if announce is not None and now >= next_announce:
                self.send(announce)
                next_announce = now + ANNOUNCE_PERIOD
            got = accept(self.recv(min(ANNOUNCE_PERIOD, deadline - now)))
            if got is not None:
                return got

    def close(self) -> None:
        self.sock.close()


@contextlib.contextmanager
def link_counters(ctx, links: dict[str, MavlinkUdp]) -> Iterator[None]:
    """On the way out (also when stopped), log what each link refused: frames that did not parse
    or did not check, and datagrams from strangers."""
    try:
        yield
    finally:
        counts = ", ".join(
            f"{n} {u.rejected} rejected {u.foreign} foreign" for n, u in links.items()
        )
        ctx.log(f"links: {counts}")
