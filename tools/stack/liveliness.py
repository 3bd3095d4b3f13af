"""Whether a peer component is there, from its Zenoh liveliness token, and a lockstep wait that
gives up when the peer is gone instead of hanging until stack.lockstep_timeout.

Every component declares ``<key_prefix>/<component>/alive`` (docs/links.md). A process that dies,
even by SIGKILL, loses its TCP links at once, so its token vanishes within milliseconds; a frozen
one after the 1 s lease.
"""

from __future__ import annotations

import time

import zenoh

from tools.stack.errors import LinkTimeoutError
from tools.stack.zenoh_link import Inbox

#: How often a lockstep wait looks at the peer's token [s]: small against the lockstep timeout,
#: large against a record's normal latency (< 1 ms), so a healthy link never polls twice.
POLL = 0.05


def token_key(prefix: str, component: str) -> str:
    return f"{prefix}/{component}/alive"


class Liveliness:
    """The state of one peer's token. ``alive``: declared now; ``lost``: seen, then gone (a peer
    not yet started is not lost); ``returned``: declared again after it was lost (a restart)."""

    def __init__(self, session: zenoh.Session, prefix: str, component: str) -> None:
        self.component = component
        self.alive = False
        self.seen = False
        self.losses = 0
        self._sub = session.liveliness().declare_subscriber(
            token_key(prefix, component), self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        if self.alive and not alive:
            self.losses += 1
        self.alive = alive
        self.seen = self.seen or alive

    @property
    def lost(self) -> bool:
        return self.seen and not self.alive


def record_at(inbox: Inbox, time_usec: int, timeout: float, peer: Liveliness):
    """The record stamped ``time_usec`` (older ones dropped), as ``Inbox.at``; None as soon as
    ``peer`` is lost and nothing more is queued. LinkTimeoutError after ``timeout`` s, or when a
    newer record shows that lockstep is lost."""
    deadline = time.monotonic() + timeout
    while True:
        rec = _next_while_alive(inbox, deadline, timeout, peer)
        if rec is None:
            return None
        if rec.time_usec == time_usec:
            return rec
        if rec.time_usec > time_usec:
            raise LinkTimeoutError(
                f"{inbox.record.__name__} at {rec.time_usec} us while waiting for "
                f"{time_usec} us: lockstep lost"
            )


def record_since(inbox: Inbox, oldest_usec: int, timeout: float, peer: Liveliness):
    """The newest record stamped ``oldest_usec`` or later (older ones dropped), waited for at most
    ``timeout`` s; None on timeout or as soon as ``peer`` is lost and nothing more is queued."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            rec = _next_while_alive(inbox, deadline, timeout, peer)
        except LinkTimeoutError:
            return None
        if rec is None:
            return None
        if rec.time_usec >= oldest_usec:
            return inbox.latest() or rec


def _next_while_alive(inbox: Inbox, deadline: float, timeout: float, peer: Liveliness):
    """The next record before ``deadline`` (monotonic s); None once ``peer`` is lost and nothing
    more is queued; LinkTimeoutError at the deadline (``timeout``: its length, for the message)."""
    while (left := deadline - time.monotonic()) > 0:
        try:
            return inbox.next(min(POLL, left))
        except LinkTimeoutError:
            if peer.lost:
                return None
    raise LinkTimeoutError(f"no {inbox.record.__name__} for {timeout:g} s")
