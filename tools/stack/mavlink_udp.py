"""One MAVLink 2 endpoint on one UDP socket. pymavlink encodes and parses every message; this class
only moves the bytes and remembers the peer (a server endpoint answers whoever wrote first)."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import TypeVar

from pymavlink.dialects.v20 import common as mavlink

from tools.stack.errors import LinkTimeoutError

T = TypeVar("T")
ANNOUNCE_PERIOD = 0.5  # s between announcements while waiting for a peer


class MavlinkUdp:
    def __init__(
        self,
        system_id: int,
        component_id: int,
        bind: tuple[str, int] = ("127.0.0.1", 0),
        peer: tuple[str, int] | None = None,
    ) -> None:
        """``bind``: local address (port 0: any); ``peer``: where to send (None: learn it from the
        first datagram received)."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.peer = peer
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.rejected = 0  # datagrams or frames that did not parse (bad CRC, garbage)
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
        if self.peer is None:
            self.peer = addr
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
