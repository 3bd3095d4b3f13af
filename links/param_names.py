"""MAVLink names of the tunable parameters (docs/links.md, "Parameters"): every field of the
controller, supervisor and winch-controller groups of the parameter tree as a MAVLink parameter id
of at most 16 characters, with its wire type and the encoding of its value.

The rule: the group's prefix (:data:`PREFIXES`), then the field name in upper case. When that is
longer than 16 characters, every word (or phrase, matched first) found in :data:`ABBREVIATIONS` is
abbreviated; a name still too long is an error at import (add an abbreviation). So
``control.pole_rates`` is ``CTL_POLE_RATES`` and ``control.pole_hover_attitude`` is
``CTL_P_HOV_ATT``.

Types: floats are REAL32, ints INT32, bools INT32 0/1, and choice strings (``supervisor.strategy``)
INT32 indices into the field's choices. INT32 values travel bytewise in the float field
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, as PX4 does): the int32's bits read as a float32.
Tuple-valued fields are left out (the tunable groups have none).
"""

from __future__ import annotations

import dataclasses
import struct
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params

#: The groups ground tools may see, with their prefixes: the flight software's controllers, the
#: winch controller and the supervisor. Not the plant (environment, drone, propellers, aero, tether,
#: winch, wind, ground), the simulation, the stack's links or the offline analyses (steering,
#: plant_demo): those describe the world or the wiring and are fixed for a run.
PREFIXES = {
    "control": "CTL",
    "low_force": "LF",
    "tethered": "TT",
    "winch_control": "WC",
    "supervisor": "SUP",
}

#: Abbreviations of words (and phrases, which are matched first) in names that are too long.
ABBREVIATIONS = {
    "climb_descend": "CD",
    "glide_slope": "GS",
    "ground_speed": "GSPD",
    "reel_in": "RIN",
    "side_force": "SF",
    "sink_rate": "SNK",
    "time_constant": "TC",
    "yaw_rate": "YAWR",
    "airspeed": "ASPD",
    "alpha": "AOA",
    "altitude": "ALT",
    "attitude": "ATT",
    "azimuth": "AZ",
    "climb": "CLB",
    "coeff": "CF",
    "descent": "DSC",
    "deceleration": "DECEL",
    "design": "DES",
    "distance": "DST",
    "disturbance": "DIST",
    "down": "DN",
    "elevation": "ELEV",
    "engage": "ENG",
    "flight": "FLT",
    "force": "F",
    "frequency": "FREQ",
    "generation": "GEN",
    "glide": "GLD",
    "height": "HGT",
    "hover": "HOV",
    "input": "IN",
    "landing": "LAND",
    "length": "LEN",
    "limit": "LIM",
    "loop": "LP",
    "margin": "MARG",
    "natural": "NAT",
    "overrun": "OVR",
    "pole": "P",
    "position": "POS",
    "progress": "PROG",
    "rate": "RT",
    "reentry": "RE",
    "rotation": "ROT",
    "separation": "SEP",
    "slack": "SLK",
    "speed": "V",
    "switch": "SW",
    "target": "TGT",
    "tethered": "TET",
    "time": "T",
    "tolerance": "TOL",
    "traction": "TRAC",
    "transition": "TR",
    "waypoint": "WP",
    "weight": "W",
}

#: Longest parameter id (PARAM_VALUE.param_id is char[16], not NUL-terminated at 16).
MAX_ID_LENGTH = 16

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32


@dataclass(frozen=True)
class ParamEntry:
    """One tunable parameter: its MAVLink id and the tree field it stands for."""

    param_id: str
    group: str
    field: str
    kind: type  # float, int, bool or str
    choices: tuple[str, ...] | None

    @property
    def key(self) -> str:
        """``group.field`` as in the tree, TOML files and ``--set``."""
        return f"{self.group}.{self.field}"

    @property
    def param_type(self) -> int:
        """MAV_PARAM_TYPE on the wire."""
        return REAL32 if self.kind is float else INT32


def abbreviate(name: str) -> str:
    """``name`` (lower case, words joined by ``_``) with :data:`ABBREVIATIONS` applied."""
    words = name.split("_")
    out: list[str] = []
    i = 0
    while i < len(words):
        for n in (2, 1):  # phrases of two words first
            phrase = "_".join(words[i : i + n])
            if len(words) - i >= n and phrase in ABBREVIATIONS:
                out.append(ABBREVIATIONS[phrase])
                i += n
                break
        else:
            out.append(words[i].upper())
            i += 1
    return "_".join(out)


def param_id_for(group: str, field: str) -> str:
    """The MAVLink id of ``group.field`` by the documented rule (ValueError if it cannot fit)."""
    prefix = PREFIXES[group] + "_"
    full = prefix + field.upper()
    if len(full) <= MAX_ID_LENGTH:
        return full
    short = prefix + abbreviate(field)
    if len(short) > MAX_ID_LENGTH:
        raise ValueError(f"{group}.{field}: {short!r} is longer than 16; add an abbreviation")
    return short


def _entries() -> tuple[ParamEntry, ...]:
    groups = typing.get_type_hints(Params)
    rows = []
    for group in PREFIXES:
        cls = groups[group]
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            kind = hints[f.name]
            if kind not in (float, int, bool, str):
                continue  # tuples: left out
            if kind is str and f.metadata["choices"] is None:
                continue  # free text has no number
            rows.append(
                ParamEntry(param_id_for(group, f.name), group, f.name, kind, f.metadata["choices"])
            )
    return tuple(rows)


#: Every tunable parameter, in the order of the tree (param_index is the position here).
PARAM_TABLE: tuple[ParamEntry, ...] = _entries()
BY_ID = {e.param_id: e for e in PARAM_TABLE}
BY_KEY = {e.key: e for e in PARAM_TABLE}
if len(BY_ID) != len(PARAM_TABLE):
    raise ValueError("two tunable parameters map to the same MAVLink id")


def _float_of_int_bits(i: int) -> float:
    return struct.unpack("<f", struct.pack("<i", i))[0]


def _int_of_float_bits(x: float) -> int:
    return struct.unpack("<i", struct.pack("<f", x))[0]


def encode_value(entry: ParamEntry, value: Any) -> float:
    """The tree's value as PARAM_VALUE.param_value (REAL32 as float32, INT32 bytewise)."""
    if entry.kind is float:
        return float(np.float32(value))
    if entry.kind is str:
        assert entry.choices is not None
        return _float_of_int_bits(entry.choices.index(value))
    return _float_of_int_bits(int(value))


def decode_value(entry: ParamEntry, wire: float) -> Any:
    """A PARAM_SET.param_value as the tree's value, before validation (the validation refuses a
    choice index out of range, a NaN or an infinity).

    REAL32: the shortest decimal that is the same float32 (0.6 stays 0.6, not 0.60000002)."""
    if entry.kind is float:
        return float(str(np.float32(wire)))
    i = _int_of_float_bits(wire)
    if entry.kind is bool:
        return {0: False, 1: True}.get(i, i)  # anything else fails the tree's type check
    if entry.kind is str:
        assert entry.choices is not None
        return entry.choices[i] if 0 <= i < len(entry.choices) else f"index {i}"
    return i


def param_names_markdown() -> str:
    """The table of MAVLink parameter ids (the generated part of docs/links.md)."""
    words = {REAL32: "REAL32", INT32: "INT32"}
    lines = ["| MAVLink id | parameter | type |", "|---|---|---|"]
    for e in PARAM_TABLE:
        kind = words[e.param_type]
        if e.choices is not None:
            kind += " (" + ", ".join(f"{i} {c}" for i, c in enumerate(e.choices)) + ")"
        elif e.kind is bool:
            kind += " (0 false, 1 true)"
        lines.append(f"| `{e.param_id}` | `{e.key}` | {kind} |")
    return "\n".join(lines) + "\n"
