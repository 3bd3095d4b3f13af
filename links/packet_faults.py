"""Injected faults of one direction of a datagram link: loss, added latency, duplication and
reordering (``faults.ground_*``, ``faults.hil_*``; docs/reliability.md).

Pure and seeded: the caller passes every datagram and the current time in (seconds on any
monotonic clock), and asks :meth:`PacketFaults.due` for what is to be delivered by then. Each
datagram draws three uniform numbers whatever the levels, so one seed gives one sequence of
decisions: with the same seed, a higher loss drops a superset of the datagrams a lower one drops.

What happens to a datagram, in this order:

* lost with probability ``loss`` (counted, never delivered);
* otherwise delivered ``delay`` seconds after it was submitted, twice with probability
  ``duplicate``;
* held back with probability ``reorder`` until the next datagram of this direction has been
  delivered (it then follows that one), or at most ``max_hold`` seconds when no next one comes.
"""

from __future__ import annotations

import hashlib
import heapq
import random
from dataclasses import dataclass
from typing import Generic, TypeVar

from awe_core.params import Faults

T = TypeVar("T")

#: Longest time a datagram held back for reordering waits for the next one [s]. A link whose
#: sender has gone quiet still delivers it (lockstep resends make a next datagram much sooner).
MAX_HOLD = 0.2


@dataclass(frozen=True)
class FaultLevels:
    """The fault levels of one link (probabilities per datagram; ``delay`` in seconds)."""

    loss: float = 0.0
    delay: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0

    @property
    def active(self) -> bool:
        return any(v > 0 for v in (self.loss, self.delay, self.duplicate, self.reorder))

    @staticmethod
    def of(faults: Faults, link: str) -> FaultLevels:
        """The levels of ``link`` ("ground" or "hil") from the ``faults`` parameter group."""
        return FaultLevels(
            getattr(faults, f"{link}_loss"),
            getattr(faults, f"{link}_delay"),
            getattr(faults, f"{link}_duplicate"),
            getattr(faults, f"{link}_reorder"),
        )


def stream_seed(seed: int, name: str) -> int:
    """The seed of one direction of one link, derived from ``faults.seed`` and its name (stable
    across runs and machines, unlike ``hash``): directions fault independently."""
    digest = hashlib.sha256(f"{seed}/{name}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


@dataclass
class FaultCounts:
    """What one direction did to its datagrams."""

    submitted: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0  # held back behind the next one

    def line(self) -> str:
        share = self.dropped / self.submitted if self.submitted else 0.0
        return (
            f"{self.submitted} sent {self.dropped} dropped ({100 * share:.1f} %) "
            f"{self.duplicated} duplicated {self.reordered} reordered"
        )


class PacketFaults(Generic[T]):
    """One direction's fault model; the datagrams are opaque (bytes, or (bytes, address))."""

    def __init__(self, levels: FaultLevels, seed: int, max_hold: float = MAX_HOLD) -> None:
        self.levels = levels
        self.max_hold = max_hold
        self.counts = FaultCounts()
        self._random = random.Random(seed)
        self._queue: list[tuple[float, int, T]] = []  # (due time, order, datagram), a heap
        self._order = 0
        self._held: tuple[float, T, int] | None = None  # (latest release, datagram, copies)

    def submit(self, datagram: T, now: float) -> list[T]:
        """Take one datagram sent at ``now``; the datagrams due by ``now`` (this one first when
        it goes out at once, then any held one that was waiting behind it)."""
        c, lv, draw = self.counts, self.levels, self._random.random
        c.submitted += 1
        lost, twice, hold = draw() < lv.loss, draw() < lv.duplicate, draw() < lv.reorder
        held, self._held = self._held, None
        copies = 2 if twice else 1
        if lost:
            c.dropped += 1
        else:
            c.duplicated += copies - 1
            if hold and held is None:  # one held at a time
                c.reordered += 1
                self._held = (now + lv.delay + self.max_hold, datagram, copies)
            else:
                self._push(now + lv.delay, datagram, copies)
        if held is not None:  # right behind this one (or in its place, if it was lost)
            self._push(now + lv.delay, held[1], held[2])
        return self.due(now)

    def _push(self, due: float, datagram: T, copies: int = 1) -> None:
        for _ in range(copies):
            heapq.heappush(self._queue, (due, self._order, datagram))
            self._order += 1

    def due(self, now: float) -> list[T]:
        """The datagrams whose delivery time has come by ``now``, in delivery order."""
        if self._held is not None and self._held[0] <= now:
            self._push(*self._held)
            self._held = None
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(heapq.heappop(self._queue)[2])
        return out

    def next_due(self) -> float | None:
        """When the next datagram is due (None: nothing waits), for a caller's wait."""
        times = [self._queue[0][0]] if self._queue else []
        if self._held is not None:
            times.append(self._held[0])
        return min(times) if times else None
