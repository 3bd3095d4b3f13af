"""Bad input for the MAVLink links (fuzz tests, docs/reliability.md): random bytes, truncated
frames, frames with flipped bytes (bad CRC) and well-formed messages whose fields are NaN,
infinite or out of range. Deterministic from the seed, so a failure can be replayed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

#: Field values that break careless code: NaN, infinities, huge, negative, zero.
BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e38, -1e38, -1.0, 0.0, 1e-45, 65535.0)
#: Commands the vehicle serves (and a few it does not), for well-formed COMMAND_LONGs.
COMMANDS = (
    mavlink.MAV_CMD_NAV_TAKEOFF,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_SET_MODE,
    mavlink.MAV_CMD_REQUEST_MESSAGE,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
    mavlink.MAV_CMD_GET_HOME_POSITION,
    mavlink.MAV_CMD_DO_SET_ROI,
    31010,  # AWE_FLIGHT_COMMAND
    31011,  # AWE_START_GENERATION
    31012,  # AWE_STOP_GENERATION
)


def _bad(rng: np.random.Generator) -> float:
    if rng.random() < 0.5:
        return float(BAD_FLOATS[rng.integers(len(BAD_FLOATS))])
    return float(rng.normal(0.0, 1e4))


def well_formed(mav: mavlink.MAVLink, rng: np.random.Generator) -> mavlink.MAVLink_message:
    """A valid frame with bad values: COMMAND_LONG, SET_MODE, HIL_ACTUATOR_CONTROLS, PARAM_SET,
    MISSION_COUNT, SET_POSITION_TARGET_LOCAL_NED, PING or a REQUEST_DATA_STREAM."""
    kind = int(rng.integers(8))
    target = int(rng.choice([0, 1, 2, 255]))
    if kind == 0:
        cmd = int(COMMANDS[rng.integers(len(COMMANDS))])
        return mav.command_long_encode(target, 1, cmd, 0, *[_bad(rng) for _ in range(7)])
    if kind == 1:
        return mav.set_mode_encode(target, int(rng.integers(256)), int(rng.integers(2**32)))
    if kind == 2:
        controls = [_bad(rng) for _ in range(16)]
        return mav.hil_actuator_controls_encode(int(rng.integers(2**63)), controls, 128, 1)
    if kind == 3:
        pid = bytes(rng.integers(32, 127, size=int(rng.integers(1, 17))).astype(np.uint8))
        return mav.param_set_encode(target, 1, pid, _bad(rng), int(rng.integers(12)))
    if kind == 4:
        return mav.mission_count_encode(target, 1, int(rng.integers(65536)), int(rng.integers(256)))
    if kind == 5:
        values = [_bad(rng) for _ in range(11)]
        return mav.set_position_target_local_ned_encode(0, target, 1, 1, 0, *values)
    if kind == 6:
        return mav.ping_encode(int(rng.integers(2**63)), int(rng.integers(2**32)), 0, 0)
    return mav.request_data_stream_encode(target, 1, int(rng.integers(256)), 65535, 1)


def bad_frames(seed: int, count: int) -> Iterator[bytes]:
    """``count`` bad frames: a quarter each random bytes, truncated, corrupted, well-formed."""
    rng = np.random.default_rng(seed)
    mav = mavlink.MAVLink(None, srcSystem=200, srcComponent=1)
    for i in range(count):
        kind = i % 4
        if kind == 0:
            n = int(rng.integers(1, 280))
            data = bytearray(rng.integers(0, 256, size=n).astype(np.uint8).tobytes())
            if rng.random() < 0.5:
                data[0] = 0xFD  # looks like the start of a MAVLink 2 frame
            yield bytes(data)
            continue
        frame = bytearray(well_formed(mav, rng).pack(mav))
        mav.seq = (mav.seq + 1) % 256
        if kind == 1:
            yield bytes(frame[: int(rng.integers(1, len(frame)))])
        elif kind == 2:
            for _ in range(int(rng.integers(1, 4))):
                frame[int(rng.integers(len(frame)))] ^= int(rng.integers(1, 256))
            yield bytes(frame)
        else:
            yield bytes(frame)


def datagrams(seed: int, count: int, per_datagram: int = 20) -> Iterator[bytes]:
    """The bad frames packed ``per_datagram`` to a UDP datagram."""
    batch: list[bytes] = []
    for frame in bad_frames(seed, count):
        batch.append(frame)
        if len(batch) == per_datagram:
            yield b"".join(batch)
            batch = []
    if batch:
        yield b"".join(batch)
