"""Loss and delay of published messages (``faults.zenoh_loss``, ``faults.zenoh_delay``;
docs/reliability.md): a pure model, seeded, of what happens to each message a publisher sends,
and the marker that stands for a lost record in lockstep.

Lockstep waits for each record by its time stamp, so a record that simply vanished would stall
the run until ``stack.lockstep_timeout``. In lockstep a lost record's content is lost but its
time stamp still arrives: the publisher sends a LOST marker (version, record type | LOST_FLAG,
time stamp) and the receiver holds the last record it had, stamped with the marker's time. In
real time nothing is sent: the receivers already hold the newest record they have.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from links.winch import VERSION, Record

#: Set in the record-type byte of a LOST marker.
LOST_FLAG = 0x80
_MARKER = struct.Struct("<BBq")  # version, record type | LOST_FLAG, time [us]


@dataclass(frozen=True)
class Fate:
    """What becomes of one message: lost, or delivered ``delay`` s late."""

    lost: bool
    delay: float


class MessageFaults:
    """The fates of one publisher's messages: each is lost with probability ``loss``
    (independently), and every one is delayed by ``delay`` [s]. The first message is never lost:
    a receiver has nothing to hold before it. ``stream`` tells publishers apart, so each has its
    own sequence from the one seed."""

    def __init__(self, loss: float, delay: float, seed: int, stream: int) -> None:
        if not 0.0 <= loss <= 1.0 or delay < 0.0:
            raise ValueError(f"loss {loss} must be in [0, 1] and delay {delay} >= 0")
        self.loss = loss
        self.delay = delay
        self._rng = np.random.default_rng([seed, stream])
        self._first = True

    @property
    def active(self) -> bool:
        return self.loss > 0.0 or self.delay > 0.0

    def fate(self) -> Fate:
        """The next message's fate."""
        lost = bool(self._rng.random() < self.loss) and not self._first
        self._first = False
        return Fate(lost, self.delay)


def lost_marker(record: type[Record], time_usec: int) -> bytes:
    """The LOST marker of the ``record`` stamped ``time_usec``."""
    return _MARKER.pack(VERSION, record.TYPE | LOST_FLAG, time_usec)


def lost_time(record: type[Record], data: bytes) -> int | None:
    """The time stamp [us] if ``data`` is a LOST marker of ``record``, else None."""
    if len(data) != _MARKER.size:
        return None
    version, kind, time_usec = _MARKER.unpack(data)
    if version != VERSION or kind != record.TYPE | LOST_FLAG or time_usec < record.EARLIEST_USEC:
        return None
    return time_usec
