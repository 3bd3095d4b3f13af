"""Bad input for the Zenoh links (fuzz tests, docs/reliability.md): payloads that every receiver
must refuse, built with ``struct`` and the record classes of links/winch.py. Deterministic from
the seed, so a failure can be replayed.

Kinds, in turn: random bytes of a wrong size; a valid record truncated or with a byte more; the
right size with a wrong version or record type; a field NaN or infinite; a field out of its
LIMITS; a negative time; an unknown winch mode (the records that carry one); a LOST marker
(refused where no loss fault runs).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Iterator

import numpy as np

from links.message_faults import lost_marker
from links.winch import (
    N_TRUTH,
    VERSION,
    WINCH_PARAM_FIELDS,
    Anemometer,
    DriveCommand,
    DriveState,
    Record,
    Truth,
    WinchParams,
    WinchReport,
    WinchSetpoint,
)

#: A valid record of each kind, the base the mutations start from.
SAMPLES: dict[type[Record], Record] = {
    DriveState: DriveState(1_000_000, 12.0, 3.0, 250.0),
    DriveCommand: DriveCommand(1_000_000, 40.0),
    WinchReport: WinchReport(1_000_000, 60.0, 1.5, 400.0, 1),
    WinchSetpoint: WinchSetpoint(1_000_000, 1, (30.0, 0.0, 40.0), (0.0, 5.0, 0.0)),
    Anemometer: Anemometer(1_000_000, 7.0),
    Truth: Truth(1_000_000, tuple(float(i) for i in range(N_TRUTH))),
    WinchParams: WinchParams(
        1_000_000, 3, tuple(float(i + 1) for i in range(len(WINCH_PARAM_FIELDS)))
    ),
}
NOT_NUMBERS = (math.nan, math.inf, -math.inf)


def _format(record: type[Record]) -> struct.Struct:
    return record._struct  # the record's wire layout: version, type, fields


def _with_field(record: type[Record], index: int, value: object) -> bytes:
    """The sample record packed with wire field ``index`` (after version and type) replaced."""
    values = list(_format(record).unpack(SAMPLES[record].pack()))
    values[2 + index] = value
    return _format(record).pack(*values)


def _float_fields(record: type[Record]) -> list[int]:
    codes = _format(record).format[3:]  # after "<BB"
    expanded = "".join(c * int(n or 1) for n, c in _split(codes))
    return [i for i, c in enumerate(expanded) if c == "d"]


def _split(codes: str) -> list[tuple[str, str]]:
    """'q6dB' -> [('', 'q'), ('6', 'd'), ('', 'B')]."""
    out, count = [], ""
    for c in codes:
        if c.isdigit():
            count += c
        else:
            out.append((count, c))
            count = ""
    return out


def _limited(record: type[Record]) -> list[tuple[int, float, float]]:
    """(wire index, lowest, highest) of every float field that has LIMITS."""
    index, out = 0, []
    sample = SAMPLES[record]
    for name in (f.name for f in dataclasses.fields(sample)):  # type: ignore[arg-type]
        value = getattr(sample, name)
        width = len(value) if isinstance(value, tuple) else 1
        if name in record.LIMITS:
            lo, hi = record.LIMITS[name]
            out += [(index + k, lo, hi) for k in range(width)]
        index += width
    return out


def bad_payloads(record: type[Record], seed: int, count: int) -> Iterator[bytes]:
    """``count`` payloads on ``record``'s key, each of which the receiver must refuse."""
    rng = np.random.default_rng([seed, record.TYPE])
    size = _format(record).size
    good = SAMPLES[record].pack()
    floats = _float_fields(record)
    limited = _limited(record)
    has_mode = record in (WinchReport, WinchSetpoint)
    kinds = 9
    for i in range(count):
        kind = i % kinds
        if kind == 0:  # random bytes of a wrong size
            n = int(rng.integers(0, 2 * size))
            n = n if n != size else size + 1
            yield rng.integers(0, 256, size=n).astype(np.uint8).tobytes()
        elif kind == 1:  # truncated, or a byte more
            yield good[: int(rng.integers(0, size))] if rng.random() < 0.5 else good + b"\x00"
        elif kind == 2:  # wrong version
            yield bytes([int(rng.choice([v for v in range(256) if v != VERSION]))]) + good[1:]
        elif kind == 3:  # wrong record type
            others = [t for t in range(256) if t != record.TYPE]
            yield good[:1] + bytes([int(rng.choice(others))]) + good[2:]
        elif kind == 4:  # a field NaN or infinite
            bad = NOT_NUMBERS[int(rng.integers(len(NOT_NUMBERS)))]
            yield _with_field(record, int(rng.choice(floats)), bad)
        elif kind == 5 and limited:  # out of range
            index, lo, hi = limited[int(rng.integers(len(limited)))]
            yield _with_field(record, index, hi * 10 + 1 if rng.random() < 0.5 else lo * 10 - 1)
        elif kind == 6:  # negative time
            yield _with_field(record, 0, record.EARLIEST_USEC - int(rng.integers(1, 2**62)))
        elif kind == 7 and has_mode:  # unknown winch mode
            mode_index = 4 if record is WinchReport else 1
            yield _with_field(record, mode_index, int(rng.integers(10, 256)))
        else:  # a LOST marker, or (no limits / no mode) a NaN again
            if rng.random() < 0.5:
                yield lost_marker(record, int(rng.integers(0, 2**40)))
            else:
                yield _with_field(record, int(rng.choice(floats)), math.nan)
