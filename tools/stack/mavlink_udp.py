"""One MAVLink 2 endpoint on one UDP socket. pymavlink encodes and parses every message; this class
only moves the bytes and remembers the peer (a server endpoint answers whoever wrote first)."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import common as mavlink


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
        return good

    def close(self) -> None:
        self.sock.close()
