"""A run's log as a MAVLink telemetry log (``.tlog``): the streams a ground tool hears from the
vehicle, rebuilt from ``log.parquet`` for any run (in-process, a sweep's or compare's runs, the
stack's), so that QGroundControl can replay it and MAVExplorer or pymavlink can read it.

The values are the run log's (the plant's truth at 50 Hz), not the HIL samples the live link
encodes, so they differ from a stack run's ``ground.tlog`` by the link's quantisation (1 cm,
1 cm/s, float32). The streams follow the ground link's rates in simulated time
(tools/stack/gcs_link.py, DEFAULT_RATES), each on a fixed grid (a message at the first log row at
or after each multiple of its period); every frame is stamped with ``start`` + the simulated time.
Also sent: a HEARTBEAT at once when the armed state or the shown mode changes, the mission's
phases as STATUSTEXT ("Phase TRACTION (cycle 1)") and the tether values as NAMED_VALUE_FLOAT at
5 Hz (``TETHER_F``, ``TETHER_L``, ``REEL_V``, ``REEL_P``, ``AWE_PHASE``, ``AWE_CYCLE``,
``WINCH_MODE``), as the vehicle relays the supervisor's.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.frames import dcm_to_quat, flight_euler_to_dcm, hover_euler_to_dcm
from awe_core.params import Params
from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase
from links.ground import (
    euler_frd,
    extended_sys_state,
    home_position,
    phase_custom_mode,
    tether_values,
    tool_custom_mode,
    vehicle_heartbeat,
)
from links.hil import HOME_ALT_M, lat_lon_of

#: Streams [Hz of simulated time] rebuilt from the log (the ground link's, without the messages
#: a log does not hold: SYS_STATUS, GPS_RAW_INT, BATTERY_STATUS, the mode lists, MISSION_CURRENT).
RATES = {
    "HEARTBEAT": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 20.0,
    "ATTITUDE_QUATERNION": 20.0,
    "GLOBAL_POSITION_INT": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "VFR_HUD": 4.0,
    "HOME_POSITION": 0.5,
    "NAMED_VALUE_FLOAT": 5.0,
}
SYSTEM_ID, COMPONENT_ID = 1, 1
_FRAME_TIME = struct.Struct(">Q")  # a .tlog frame: its time in us (big-endian), then the frame


def attitude_quaternion_frd(row: dict[str, float]) -> tuple[float, float, float, float]:
    """The FRD-in-NED attitude quaternion of a log row, from whichever of its Euler sets is
    farther from its singularity (the hover set's pitch or the free-flight set's pitch at 90 deg).
    F maps to NED and B to FRD by the 180 deg turn about x (links/hil.py): (w, x, -y, -z)."""
    if abs(math.cos(row["pitch_h"])) >= abs(math.cos(row["pitch_f"])):
        H = hover_euler_to_dcm((row["roll_h"], row["pitch_h"], row["yaw_h"]))
    else:
        H = flight_euler_to_dcm((row["heading_f"], row["pitch_f"], row["roll_f"]))
    w, x, y, z = dcm_to_quat(H).tolist()  # the one with w >= 0
    return w, x, -y, -z


def tlog_frames(
    log: dict[str, np.ndarray], params: Params, pumping: bool
) -> Iterator[tuple[float, bytes]]:
    """(simulated time [s], MAVLink frame) of every message rebuilt from the run ``log`` (the
    columns of tools/run_log.py), in time order. ``pumping``: the log's ``phase`` column holds
    the supervisor's phases (the mode shown is the phase, as while a generation runs)."""
    mav = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)  # no link
    max_rpm = params.propellers.max_speed
    names = list(log)
    columns = [log[n].tolist() for n in names]
    due = dict.fromkeys(RATES, 0.0)
    shown: tuple[bool, int] | None = None
    phase_shown: tuple[int, int] | None = None
    for values in zip(*columns, strict=True):
        row = dict(zip(names, values, strict=True))
        t = row["t"]
        ms = round(t * 1000.0)
        mode = FlightMode(int(row["mode"]))
        armed = mode != FlightMode.IDLE
        phase, cycle = int(row["phase"]), int(row["cycle"])
        custom = phase_custom_mode(phase) if pumping else tool_custom_mode(mode)
        msgs: list[mavlink.MAVLink_message] = []
        if pumping and (phase, cycle) != phase_shown:
            phase_shown = (phase, cycle)
            text = f"Phase {Phase(phase).name} (cycle {cycle})".encode()
            msgs.append(mav.statustext_encode(mavlink.MAV_SEVERITY_NOTICE, text))
        if (armed, custom) != shown:
            shown = (armed, custom)
            due["HEARTBEAT"] = t
        x, y, z = row["x"], row["y"], row["z"]
        vx, vy, vz = row["vx"], row["vy"], row["vz"]
        heading = math.degrees(math.atan2(-vy, vx)) % 360.0
        q = None  # the attitude, for both attitude streams when one is due
        for name, rate in RATES.items():
            if t < due[name] - 1e-9:
                continue
            due[name] = (math.floor(t * rate + 1e-9) + 1) / rate
            if name == "HEARTBEAT":
                msgs.append(vehicle_heartbeat(mav, mode, armed, custom))
            elif name == "EXTENDED_SYS_STATE":
                msgs.append(extended_sys_state(mav, mode, bool(row["landed"])))
            elif name in ("ATTITUDE", "ATTITUDE_QUATERNION"):
                q = attitude_quaternion_frd(row) if q is None else q
                rates = (row["p"], -row["q"], -row["r"])  # body B to FRD
                if name == "ATTITUDE":
                    msgs.append(mav.attitude_encode(ms, *euler_frd(q), *rates))
                else:
                    msgs.append(mav.attitude_quaternion_encode(ms, *q, *rates, [0.0] * 4))
            elif name == "GLOBAL_POSITION_INT":
                lat, lon = lat_lon_of(x, y)
                alt = round((HOME_ALT_M + z) * 1000.0)
                v_ned = (round(vx * 100.0), round(-vy * 100.0), round(-vz * 100.0))
                msgs.append(
                    mav.global_position_int_encode(
                        ms, lat, lon, alt, round(z * 1000.0), *v_ned, round(heading * 100.0)
                    )
                )
            elif name == "LOCAL_POSITION_NED":
                msgs.append(mav.local_position_ned_encode(ms, x, -y, -z, vx, -vy, -vz))
            elif name == "VFR_HUD":
                rpm = max(row[f"rotor{i}_cmd_rpm"] for i in range(1, 5))
                throttle = round(100.0 * max(rpm, 0.0) / max_rpm)
                ground_speed = math.hypot(vx, vy)
                msgs.append(
                    mav.vfr_hud_encode(
                        row["airspeed"], ground_speed, round(heading), throttle, z, vz
                    )
                )
            elif name == "HOME_POSITION":
                msgs.append(home_position(mav, round(t * 1e6)))
            elif name == "NAMED_VALUE_FLOAT" and pumping:
                msgs += tether_values(
                    mav, ms, float(phase), cycle, row["tether_force"], row["tether_length"],
                    row["reel_speed"], int(row["winch_mode"]),
                )  # fmt: skip
        for m in msgs:
            yield t, m.pack(mav)


def write_tlog(
    log: dict[str, np.ndarray], params: Params, pumping: bool, path: Path, start: float
) -> int:
    """Write the ``.tlog`` of :func:`tlog_frames` to ``path``, each frame stamped with the wall
    time ``start`` [s since the epoch] + its simulated time. Returns the number of frames."""
    count = 0
    with path.open("wb") as f:
        for t, frame in tlog_frames(log, params, pumping):
            f.write(_FRAME_TIME.pack(round((start + t) * 1e6)) + frame)
            count += 1
    return count
