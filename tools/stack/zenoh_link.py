"""Zenoh for the stack: an isolated loopback session (peer mode, multicast scouting off, explicit
endpoints; docs/links.md) and typed inboxes that decode records and wait for the one of a given
time stamp, as lockstep needs."""

from __future__ import annotations

import json
import queue
import time

import zenoh

from links.winch import KEYS, Record, RecordError
from tools.stack.errors import LinkTimeoutError


def session_config(host: str, hub_port: int, is_hub: bool) -> zenoh.Config:
    """The hub listens on ``hub_port``; every other peer listens on an ephemeral loopback port
    (so gossip can link peers directly) and connects to the hub."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    hub = f"tcp/{host}:{hub_port}"
    cfg.insert_json5("listen/endpoints", json.dumps([hub] if is_hub else [f"tcp/{host}:0"]))
    cfg.insert_json5("connect/endpoints", json.dumps([] if is_hub else [hub]))
    cfg.insert_json5("transport/link/tx/lease", "1000")  # a frozen peer is noticed within ~1 s
    return cfg


def key(prefix: str, record: type[Record]) -> str:
    return f"{prefix}/{KEYS[record.__name__]}"


class Inbox:
    """Records of one type from one key, queued by a callback subscriber (a blocking ``get`` in the
    main thread stays interruptible by signals)."""

    def __init__(self, session: zenoh.Session, prefix: str, record: type[Record]) -> None:
        self.record = record
        self.rejected = 0
        self._queue: queue.Queue = queue.Queue()
        self._sub = session.declare_subscriber(key(prefix, record), self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._queue.put(sample.payload.to_bytes())

    def _decode(self, data: bytes):
        try:
            return self.record.unpack(data)
        except RecordError:
            self.rejected += 1
            return None

    def latest(self):
        """The newest record queued, or None (older ones are dropped)."""
        newest = None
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
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkTimeoutError(f"no {self.record.__name__} for {timeout:g} s")
            try:
                data = self._queue.get(timeout=left)
            except queue.Empty:
                continue
            rec = self._decode(data)
            if rec is not None:
                return rec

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


class Outbox:
    """A publisher of one record type (lossless: BLOCK, express)."""

    def __init__(self, session: zenoh.Session, prefix: str, record: type[Record]) -> None:
        self.record = record
        self._pub = session.declare_publisher(
            key(prefix, record),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
            express=True,
        )

    def put(self, rec: Record) -> None:
        self._pub.put(rec.pack())

    def wait_subscribed(self, timeout: float) -> None:
        """Block until a subscriber matches (a put before that is lost)."""
        deadline = time.monotonic() + timeout
        while not self._pub.matching_status.matching:
            if time.monotonic() > deadline:
                raise LinkTimeoutError(
                    f"nobody subscribed to {self.record.__name__} in {timeout:g} s"
                )
            time.sleep(0.02)
