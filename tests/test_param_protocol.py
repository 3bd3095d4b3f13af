"""The MAVLink parameter protocol without processes: the names of the tunable parameters, the
server's answers, and how a new value reaches the flight software (at once on the ground, at the
next mode entry in flight)."""

from __future__ import annotations

import dataclasses
import math
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from firmware_py.flight_software import FlightSoftware
from firmware_py.modes import FlightMode
from firmware_py.param_policy import AT_NEXT_MODE, vehicle_param_server
from firmware_py.tethered_control import Pattern, TetheredPattern
from firmware_py.vehicle_state import VehicleState
from links.param_names import (
    BY_ID,
    INT32,
    PARAM_TABLE,
    PREFIXES,
    REAL32,
    decode_value,
    encode_value,
    param_names_markdown,
)

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
DEFAULT_TILT = Params().control.max_tilt  # rad, what the server starts with


def wire(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """``msg`` packed and parsed again by pymavlink, as it arrives over a link."""
    (parsed,) = GCS.parse_buffer(msg.pack(GCS))
    return parsed


def int_bits(i: int) -> float:
    return struct.unpack("<f", struct.pack("<i", i))[0]


def server():
    params = Params()
    fsw = FlightSoftware(params)
    return vehicle_param_server(params, fsw, 1, 1), fsw


def ask(srv, msg) -> list:
    return [wire(r) for r in srv.handle(wire(msg))]


def param_set(param_id: str, value: float, kind: int = REAL32):
    return GCS.param_set_encode(1, 1, param_id.encode(), value, kind)


# --- names ------------------------------------------------------------------------------------


def test_every_tunable_has_a_unique_short_uppercase_id_that_maps_back():
    groups = {e.group for e in PARAM_TABLE}
    assert groups == set(PREFIXES)
    ids = [e.param_id for e in PARAM_TABLE]
    assert len(set(ids)) == len(ids)
    for e in PARAM_TABLE:
        assert len(e.param_id) <= 16 and re.fullmatch(r"[A-Z][A-Z0-9_]*", e.param_id), e.param_id
        assert e.param_id.startswith(PREFIXES[e.group] + "_")
        assert BY_ID[e.param_id].key == e.key
    # every tunable field is there (the tunable groups hold no tuples)
    defaults = Params()
    for group in PREFIXES:
        n = len(dataclasses.fields(getattr(defaults, group)))
        assert sum(e.group == group for e in PARAM_TABLE) == n


def test_values_survive_the_wire_bytewise_for_int32():
    defaults = Params()
    for e in PARAM_TABLE:
        value = getattr(getattr(defaults, e.group), e.field)
        msg = wire(GCS.param_value_encode(e.param_id.encode(), encode_value(e, value), 0, 1, 0))
        assert msg.param_id == e.param_id
        assert decode_value(e, msg.param_value) == value
    # an INT32 travels as its bits in the float field (PARAM_ENCODE_BYTEWISE), not as 5.0
    cycles = BY_ID["SUP_CYCLES"]
    assert cycles.param_type == INT32
    assert struct.pack("<f", encode_value(cycles, 5)) == struct.pack("<i", 5)
    strategy = BY_ID["SUP_STRATEGY"]
    assert decode_value(strategy, int_bits(2)) == "climb-descend"


def test_the_name_table_in_the_docs_is_current():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "links.md").read_text()
    begin, end = "<!-- mavlink-params:begin -->\n", "<!-- mavlink-params:end -->"
    table = doc.split(begin, 1)[1].split(end, 1)[0]
    assert table == param_names_markdown(), "regenerate: awe-sitl params --mavlink"


# --- the server -------------------------------------------------------------------------------


def test_request_list_answers_every_parameter_with_count_and_index():
    srv, _ = server()
    replies = ask(srv, GCS.param_request_list_encode(1, 1))
    assert [r.param_index for r in replies] == list(range(len(PARAM_TABLE)))
    assert {r.param_count for r in replies} == {len(PARAM_TABLE)}
    assert [r.param_id for r in replies] == [e.param_id for e in PARAM_TABLE]
    tilt = next(r for r in replies if r.param_id == "CTL_MAX_TILT")
    assert tilt.param_type == REAL32 and tilt.param_value == pytest.approx(DEFAULT_TILT)
    assert ask(srv, GCS.param_request_list_encode(2, 1)) == []  # another system's


def test_request_read_by_id_and_by_index():
    srv, _ = server()
    (by_id,) = ask(srv, GCS.param_request_read_encode(1, 1, b"SUP_CYCLES", -1))
    assert by_id.param_id == "SUP_CYCLES" and by_id.param_type == INT32
    assert struct.pack("<f", by_id.param_value) == struct.pack("<i", 2)
    (by_index,) = ask(srv, GCS.param_request_read_encode(1, 1, b"", by_id.param_index))
    assert by_index.param_id == "SUP_CYCLES"
    # an id of exactly 16 characters has no NUL
    (full,) = ask(srv, GCS.param_request_read_encode(1, 1, b"CTL_MAX_HOV_YAWR", -1))
    assert full.param_id == "CTL_MAX_HOV_YAWR"
    # unknown ids and indices: no answer (the parameter does not exist)
    assert ask(srv, GCS.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1)) == []
    assert ask(srv, GCS.param_request_read_encode(1, 1, b"", len(PARAM_TABLE))) == []


def test_an_accepted_set_answers_the_new_value_and_reaches_the_controllers():
    srv, fsw = server()
    replies = ask(srv, param_set("CTL_MAX_TILT", 0.5))
    assert [r.get_type() for r in replies] == ["PARAM_VALUE"]
    assert replies[0].param_value == pytest.approx(0.5)
    assert srv.params.control.max_tilt == 0.5  # the float32 read as its shortest decimal
    assert fsw.hover.max_tilt == 0.5  # disarmed: at once
    ask(srv, param_set("CTL_POLE_RATES", 30.0))
    assert fsw.gains.rates == 30.0 and fsw.rate_loop.gain == 30.0


@pytest.mark.parametrize(
    ("value", "why"),
    [(2.0, "must be < 1.5"), (-0.1, "must be > 0"), (math.nan, "finite"), (math.inf, "finite")],
)
def test_a_set_out_of_range_keeps_the_old_value_and_says_why(value, why):
    srv, fsw = server()
    value_msg, text = ask(srv, param_set("CTL_MAX_TILT", value))
    assert value_msg.param_id == "CTL_MAX_TILT" and value_msg.param_value == pytest.approx(
        DEFAULT_TILT
    )
    assert text.get_type() == "STATUSTEXT" and why in text.text
    assert text.text.startswith("CTL_MAX_TILT")
    assert srv.params.control.max_tilt == DEFAULT_TILT == fsw.hover.max_tilt


def test_a_choice_index_out_of_range_and_a_wrong_type_are_refused():
    srv, fsw = server()
    value_msg, *text = ask(srv, param_set("TT_LOOPS", int_bits(2), INT32))
    assert decode_value(BY_ID["TT_LOOPS"], value_msg.param_value) == "down"
    assert "must be one of down, up" in text[0].text
    value_msg, text = ask(srv, param_set("TT_LOOPS", 1.0, REAL32))
    assert "type is INT32" in text.text and srv.params.tethered.loops == "down"
    assert ask(srv, param_set("TT_LOOPS", int_bits(1), INT32))[0].param_value == int_bits(1)
    assert fsw.tethered.params.tethered.loops == "up"


def test_the_groups_cross_checks_refuse_too():
    srv, _ = server()
    # min_force 2000 N is within its own bounds; the group's check min_force < max_force is not
    _, text = ask(srv, param_set("WC_MIN_FORCE", 2000.0))
    assert "must be < winch_control.max_force" in text.text


def test_schedule_parameters_are_read_only_and_the_supervisors_need_its_link():
    # no supervisor link here: its parameters cannot be forwarded (tests/test_param_forwarding.py
    # sets them through one)
    srv, _ = server()
    for param_id, value, kind, why in [
        ("CTL_RATE_HZ", 200.0, REAL32, "read-only: sets the schedule"),
        ("SUP_CYCLES", int_bits(5), INT32, "no supervisor link"),
        ("WC_MAX_FORCE", 1000.0, REAL32, "no supervisor link"),
        ("CTL_FLIGHT_SPEED", 25.0, REAL32, "no supervisor link"),
    ]:
        old = srv.params
        value_msg, text = ask(srv, param_set(param_id, value, kind))
        assert text.text == f"{param_id}: {why}", text.text
        assert srv.params == old
        assert value_msg.param_value == encode_value(BY_ID[param_id], old_value(old, param_id))
    # the same value again is no change: answered, not refused
    assert len(ask(srv, param_set("CTL_RATE_HZ", 250.0))) == 1


def old_value(params: Params, param_id: str):
    e = BY_ID[param_id]
    return getattr(getattr(params, e.group), e.field)


def test_an_unknown_id_in_a_set_is_answered_with_a_statustext_only():
    srv, _ = server()
    (text,) = ask(srv, param_set("NO_SUCH_PARAM", 1.0))
    assert text.get_type() == "STATUSTEXT" and "NO_SUCH_PARAM" in text.text


# --- in flight ----------------------------------------------------------------------------------


def hovering_state(z: float = 10.0) -> VehicleState:
    return VehicleState(
        t=0.0,
        position=np.array([0.0, 0.0, z]),
        velocity=np.zeros(3),
        acceleration=np.zeros(3),
        H=np.eye(3),
        rates=np.zeros(3),
        air_velocity=np.zeros(3),
    )


def test_in_flight_a_set_applies_at_the_next_mode_entry():
    srv, fsw = server()
    state = hovering_state()
    fsw.takeoff(state, 10.0)
    for _ in range(5):
        fsw.step(state)
    hover, observer = fsw.hover, fsw.observer
    value_msg, note = ask(srv, param_set("CTL_MAX_TILT", 0.4))
    assert value_msg.param_value == pytest.approx(0.4) and AT_NEXT_MODE in note.text
    for _ in range(5):  # still the running controller, untouched
        fsw.step(state)
    assert fsw.hover is hover and fsw.hover.max_tilt == DEFAULT_TILT
    fsw.land(state)  # a mode entry
    assert fsw.hover is not hover and fsw.hover.max_tilt == 0.4
    assert fsw.observer is observer  # the disturbance estimate carries on
    assert fsw.mode == FlightMode.LAND and fsw.pending_params is None


def test_a_retune_at_a_mode_entry_is_invisible_when_the_values_are_the_same():
    """The rebuilt controllers carry on exactly as the old ones would have: the observer's
    estimate (hover) and the taut-tether pattern the supervisor asked for survive the retune."""
    params = Params()
    same, retuned = FlightSoftware(params), FlightSoftware(params)
    state = hovering_state(30.0)

    def fly_both(steps: int) -> None:
        for _ in range(steps):
            a, b = same.step(state), retuned.step(state)
            assert a.thrust == b.thrust
            np.testing.assert_array_equal(a.rate_ref, b.rate_ref)
            np.testing.assert_array_equal(a.rotor_speeds, b.rotor_speeds)

    for fsw in (same, retuned):
        fsw.takeoff(state, 30.0)
    fly_both(20)
    assert np.linalg.norm(retuned.observer.estimate) > 0.1  # a state worth keeping
    retuned.retune_at_next_mode(dataclasses.replace(params))
    for fsw in (same, retuned):
        fsw.goto(state, np.array([5.0, 0.0, 30.0]), 0.0)  # a hover-mode entry
    assert retuned.pending_params is None
    fly_both(20)
    pattern = TetheredPattern(Pattern.ROTATION, 0.5, 0.4)
    retuned.retune_at_next_mode(dataclasses.replace(params))
    for fsw in (same, retuned):
        fsw.fly_tethered_pattern(state, pattern)  # enters taut-tether flight
    assert retuned.pending_params is None and retuned.tethered.pattern == pattern
    fly_both(20)
