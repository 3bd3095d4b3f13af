"""Zenoh for the stack: an isolated loopback session (peer mode, multicast scouting off, explicit
endpoints; docs/links.md) and typed inboxes that decode records and wait for the one of a given
time stamp, as lockstep needs.

An inbox refuses and counts every payload that is not a valid record (links/winch.py: wrong
size, version or type, a field NaN, infinite or out of range): nothing it refuses reaches a
component. Publishers apply the Zenoh faults (``faults.zenoh_loss`` and ``zenoh_delay``,
links/message_faults.py). :class:`ZenohLinks` makes a process's inboxes and outboxes and logs
their counts when the process ends ("zenoh: KEY N rejected M lost").
"""

from __future__ import annotations

import collections
import dataclasses
import json
import queue
import threading
import time
from types import TracebackType

import zenoh

from links.message_faults import MessageFaults, lost_marker, lost_time
from links.winch import KEYS, Record, RecordError
from tools.stack.errors import LinkTimeoutError

#: Longest single wait of a main thread on an inbox [s]. A stop signal that the kernel hands to one
#: of Zenoh's threads only trips Python's flag there: the main thread runs the handler at its next
#: bytecode, so a wait must come back to Python well within the launcher's grace (a winch waiting
#: out its 10 s lockstep timeout after the run ended is the likely cause of one SIGKILLed in CI).
SIGNAL_CHECK_S = 0.1


def session_config(
    host: str, hub_port: int, is_hub: bool, protocol: str = "tcp", config_file: str = ""
) -> zenoh.Config:
    """The hub listens on ``hub_port``; every other peer listens on an ephemeral loopback port
    (so gossip can link peers directly) and connects to the hub. ``protocol``: ``tcp`` or
    ``tls``; ``config_file``: a Zenoh config file (JSON5: TLS certificates, access control) that
    these settings go over."""
    cfg = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    hub = f"{protocol}/{host}:{hub_port}"
    own = [hub] if is_hub else [f"{protocol}/{host}:0"]
    cfg.insert_json5("listen/endpoints", json.dumps(own))
    cfg.insert_json5("connect/endpoints", json.dumps([] if is_hub else [hub]))
    cfg.insert_json5("transport/link/tx/lease", "1000")  # a frozen peer is noticed within ~1 s
    return cfg


def key(prefix: str, record: type[Record]) -> str:
    return f"{prefix}/{KEYS[record.__name__]}"


class Inbox:
    """Records of one type from one key, queued by a callback subscriber (a blocking ``get`` in the
    main thread stays interruptible by signals). ``holds_lost``: a LOST marker (lockstep with
    Zenoh loss) gives the last record received, stamped with the marker's time; otherwise a
    marker is refused like any other bad payload."""

    def __init__(
        self, session: zenoh.Session, prefix: str, record: type[Record], holds_lost: bool = False
    ) -> None:
        self.record = record
        self.key = KEYS[record.__name__]
        self.rejected = 0  # payloads that are not a valid record
        self.lost = 0  # LOST markers held over
        self.waited = 0.0  # wall time spent in next() [s]: how long lockstep waited for it
        self.holds_lost = holds_lost
        self._last: Record | None = None
        self._held: Record | None = None  # read ahead by before(), the next to be read
        # SimpleQueue: put and get in C, no Python-level condition (the callback runs on Zenoh's
        # thread with the GIL); its blocking get is interruptible by a signal the main thread
        # takes, and waits in slices (SIGNAL_CHECK_S) for one another thread takes
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._sub = session.declare_subscriber(key(prefix, record), self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.put(sample.payload.to_bytes())

    def _decode(self, data: bytes):
        if self.holds_lost and (t := lost_time(self.record, data)) is not None:
            self.lost += 1
            if self._last is None:  # nothing to hold (the first record is never lost)
                return None
            return dataclasses.replace(self._last, time_usec=t)  # type: ignore[type-var]
        try:
            rec = self.record.unpack(data)
        except RecordError:
            self.rejected += 1
            return None
        self._last = rec
        return rec

    def latest(self):
        """The newest record queued, or None (older ones are dropped)."""
        newest, self._held = self._held, None
        while True:
            try:
                data = self._queue.get_nowait()
            except queue.Empty:
                return newest
            rec = self._decode(data)
            if rec is not None:
                newest = rec

    def next(self, timeout: float):
        """The next record (LinkTimeoutError after ``timeout`` s)."""
        start = time.monotonic()
        try:
            return self._next(start + timeout, timeout)
        finally:
            self.waited += time.monotonic() - start

    def _next(self, deadline: float, timeout: float):
        if self._held is not None:
            rec, self._held = self._held, None
            return rec
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkTimeoutError(f"no {self.record.__name__} for {timeout:g} s")
            try:
                data = self._queue.get(timeout=min(left, SIGNAL_CHECK_S))
            except queue.Empty:
                continue
            rec = self._decode(data)
            if rec is not None:
                return rec

    def before(self, time_usec: int, timeout: float) -> list:
        """Every record stamped before ``time_usec``, in order, up to the first one that is not
        (which the next read returns): the history a peer sends ahead of its first instant."""
        history = []
        while True:
            rec = self.next(timeout)
            if rec.time_usec >= time_usec:
                self._held = rec
                return history
            history.append(rec)

    def at(self, time_usec: int, timeout: float):
        """The record stamped ``time_usec`` (older ones are dropped)."""
        while True:
            rec = self.next(timeout)
            if rec.time_usec == time_usec:
                return rec
            if rec.time_usec > time_usec:
                raise LinkTimeoutError(
                    f"{self.record.__name__} at {rec.time_usec} us while waiting for "
                    f"{time_usec} us: lockstep lost"
                )


class DelayLine:
    """Publishes each payload ``delay`` s of wall time after it was handed over, in order, from a
    thread of its own (the process's loop may be waiting for an answer to it meanwhile)."""

    def __init__(self, pub: zenoh.Publisher, delay: float) -> None:
        self._pub = pub
        self._delay = delay
        self._queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self._wake = threading.Condition()
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="zenoh-delay", daemon=True)
        self._thread.start()

    def put(self, payload: bytes) -> None:
        with self._wake:
            self._queue.append((time.monotonic() + self._delay, payload))
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._stopped and not self._queue:
                    self._wake.wait()
                if self._stopped:
                    return
                due, payload = self._queue[0]
                left = due - time.monotonic()
                if left > 0:
                    self._wake.wait(left)
                    continue
                self._queue.popleft()
            try:
                self._pub.put(payload)
            except zenoh.ZError:  # the session is closing
                return

    def stop(self) -> None:
        """Stop publishing (what is still delayed is lost, as on a link that goes down)."""
        with self._wake:
            self._stopped = True
            self._wake.notify()
        self._thread.join(1.0)


class Outbox:
    """A publisher of one record type (lossless: BLOCK, express). ``faults``: lose or delay its
    messages (``lockstep``: a lost record is sent as a LOST marker; ``wall_delay``: the delay in
    s of wall time)."""

    def __init__(
        self,
        session: zenoh.Session,
        prefix: str,
        record: type[Record],
        faults: MessageFaults | None = None,
        lockstep: bool = True,
        wall_delay: float = 0.0,
    ) -> None:
        self.record = record
        self.key = KEYS[record.__name__]
        self.faults = faults if faults is not None and faults.active else None
        self.lockstep = lockstep
        self.lost = 0  # messages the fault model dropped
        self._pub = session.declare_publisher(
            key(prefix, record),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
            express=True,
        )
        self._delayed = DelayLine(self._pub, wall_delay) if wall_delay > 0 else None

    def put(self, rec: Record) -> None:
        payload = rec.pack()
        if self.faults is not None and self.faults.fate().lost:
            self.lost += 1
            if not self.lockstep:
                return
            payload = lost_marker(self.record, rec.time_usec)  # the content is lost, not the sync
        if self._delayed is not None:
            self._delayed.put(payload)
        else:
            self._pub.put(payload)

    def close(self) -> None:
        if self._delayed is not None:
            self._delayed.stop()

    def wait_subscribed(self, timeout: float) -> None:
        """Block until a subscriber matches (a put before that is lost)."""
        deadline = time.monotonic() + timeout
        while not self._pub.matching_status.matching:
            if time.monotonic() > deadline:
                raise LinkTimeoutError(
                    f"nobody subscribed to {self.record.__name__} in {timeout:g} s"
                )
            time.sleep(0.02)


class ZenohLinks:
    """A process's inboxes and outboxes on one session, with the run's Zenoh faults, and their
    counts in the process log when it ends (also when stopped)::

        with zenoh.open(cfg) as session, ZenohLinks(ctx, session) as z:
            torque_in = z.inbox(DriveCommand)
            drive_out = z.outbox(DriveState)
    """

    def __init__(self, ctx, session: zenoh.Session) -> None:
        self.ctx = ctx
        self.session = session
        self.inboxes: list[Inbox] = []
        self.outboxes: list[Outbox] = []
        f = ctx.params.faults
        self._loss, self._delay, self._seed = f.zenoh_loss, f.zenoh_delay, f.seed

    @property
    def _prefix(self) -> str:
        return self.ctx.params.stack.key_prefix

    def inbox(self, record: type[Record]) -> Inbox:
        lockstep = not self.ctx.realtime
        box = Inbox(self.session, self._prefix, record, holds_lost=lockstep and self._loss > 0)
        self.inboxes.append(box)
        return box

    def outbox(self, record: type[Record]) -> Outbox:
        # real time: the delay is simulated time, so the wall waits delay / speed
        wall = self._delay if not self.ctx.realtime else self._delay / self.ctx.speed
        faults = MessageFaults(self._loss, self._delay, self._seed, record.TYPE)
        box = Outbox(self.session, self._prefix, record, faults, not self.ctx.realtime, wall)
        self.outboxes.append(box)
        return box

    def __enter__(self) -> ZenohLinks:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        for out in self.outboxes:
            out.close()
        for box in self.inboxes:
            self.ctx.log(
                f"zenoh: {box.key} {box.rejected} rejected {box.lost} lost, "
                f"waited {box.waited:.3f} s"
            )
        for out in self.outboxes:
            if out.faults is not None and out.faults.loss > 0:
                self.ctx.log(f"zenoh: {out.key} {out.lost} dropped by the loss fault")
