"""Ground tools read and tune the vehicle's parameters: ``awe-sitl up`` (idle stack in real time)
with a pymavlink client on the ground-station port and MAVSDK-Python on the API port, the
flight software's own and those it forwards to the supervisor and the winch controller. One
stack for all: a start-up costs more than the test."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from links.param_names import PARAM_TABLE
from tools.stack.testing import receive, receive_saying

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


def param_value(conn, param_id: str, timeout: float = 10.0):
    return receive(conn, "PARAM_VALUE", timeout, where=lambda m: m.param_id == param_id)


def answer_and_texts(conn, param_id: str, timeout: float = 10.0):
    """The PARAM_VALUE of ``param_id``, and the STATUSTEXT texts that came before it."""
    return receive_saying(conn, "PARAM_VALUE", timeout, where=lambda m: m.param_id == param_id)


def until_logged(path: Path, line: str, timeout: float = 10.0) -> None:
    """Wait until the process log ``path`` holds ``line`` (AssertionError after ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    while line not in (path.read_text() if path.exists() else ""):
        assert time.monotonic() < deadline, f"{path.name}: no {line!r}"
        time.sleep(0.2)


def test_tools_list_set_and_read_back_parameters(awe_stack):
    gcs = awe_stack.client
    # the whole list, as MAVProxy and QGroundControl fetch it
    gcs.param_fetch_all()
    deadline = time.monotonic() + 15.0
    retry = time.monotonic() + 3.0
    seen: dict[int, str] = {}
    while len(seen) < len(PARAM_TABLE):
        now = time.monotonic()
        assert now < deadline, f"{len(seen)} of {len(PARAM_TABLE)} parameters"
        if now > retry:  # as QGroundControl does: ask for each missing index (UDP may drop)
            for i in set(range(len(PARAM_TABLE))) - set(seen):
                gcs.mav.param_request_read_send(1, 1, b"", i)
            retry = now + 3.0
        m = gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None:
            assert m.param_count == len(PARAM_TABLE)
            seen[m.param_index] = m.param_id
    assert sorted(seen) == list(range(len(PARAM_TABLE)))
    # pymavlink's own parameter cache
    assert gcs.params["CTL_MAX_TILT"] == pytest.approx(Params().control.max_tilt)

    # set one: the PARAM_VALUE answer carries the new value, and reading it back gives it
    gcs.param_set_send("CTL_MAX_TILT", 0.5, REAL32)
    assert param_value(gcs, "CTL_MAX_TILT").param_value == pytest.approx(0.5)
    gcs.mav.param_request_read_send(1, 1, b"CTL_MAX_TILT", -1)
    assert param_value(gcs, "CTL_MAX_TILT").param_value == pytest.approx(0.5)

    # out of range: the old value stays, and the vehicle says why
    gcs.param_set_send("CTL_MAX_TILT", 5.0, REAL32)
    assert param_value(gcs, "CTL_MAX_TILT").param_value == pytest.approx(0.5)
    text = receive(gcs, "STATUSTEXT", where=lambda m: m.text.startswith("CTL_MAX_TILT"))
    assert "must be < 1.5" in text.text

    # the supervisor's and the winch controller's: forwarded, in force once the owner took them
    gcs.param_set_send("SUP_TAKEOFF_ALT", 40.0, REAL32)
    assert param_value(gcs, "SUP_TAKEOFF_ALT").param_value == pytest.approx(40.0)
    gcs.param_set_send("WC_MAX_FORCE", 1000.0, REAL32)
    value, texts = answer_and_texts(gcs, "WC_MAX_FORCE")
    assert value.param_value == pytest.approx(1000.0)
    # only the supervisor says this; the vehicle relays it at its next ground-tool update, so it
    # comes just before or just after the PARAM_VALUE
    said = "WC_MAX_FORCE: applies at next winch mode change"
    if said not in texts:
        receive(gcs, "STATUSTEXT", 5, where=lambda m: m.text == said)
    gcs.mav.param_request_read_send(1, 1, b"WC_MAX_FORCE", -1)
    assert param_value(gcs, "WC_MAX_FORCE").param_value == pytest.approx(1000.0)
    # out of range: refused on the vehicle, the old value stays, and it says why
    gcs.param_set_send("WC_MAX_FORCE", -100.0, REAL32)
    assert param_value(gcs, "WC_MAX_FORCE").param_value == pytest.approx(1000.0)
    text = receive(gcs, "STATUSTEXT", where=lambda m: m.text.startswith("WC_MAX_FORCE: must"))
    assert "must be > 0" in text.text
    # the owners' own logs: the supervisor took both, the winch controller got its value
    logs = awe_stack.out / "logs"
    until_logged(logs / "supervisor.log", "parameter supervisor.takeoff_altitude = 40.0 at t =")
    until_logged(logs / "supervisor.log", "parameter winch_control.max_force = 1000.0 at t =")
    until_logged(
        logs / "winch.log", "winch_control.max_force 1100 -> 1000 (at the next mode change)"
    )

    # MAVSDK on the API port: INT32 values decode bytewise, floats set and read back
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.param import Param, ParamError

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    with Mavsdk(cfg) as sdk:
        sdk.add_any_connection(f"udpin://127.0.0.1:{awe_stack.ports.api}")
        drone = sdk.first_autopilot(timeout_s=30.0)
        assert drone is not None, "MAVSDK found no autopilot"
        param = Param(drone)
        assert param.get_param_int("SUP_CYCLES") == 2
        assert param.get_param_float("CTL_MAX_TILT") == pytest.approx(0.5)
        param.set_param_float("CTL_POLE_RATES", 35.0)
        assert param.get_param_float("CTL_POLE_RATES") == pytest.approx(35.0)
        param.set_param_int("SUP_CYCLES", 3)  # the supervisor's, through it
        assert param.get_param_int("SUP_CYCLES") == 3
        with pytest.raises(ParamError):
            param.set_param_float("SUP_RATE_HZ", 20.0)  # the schedule's: read-only
    while gcs.recv_match(blocking=False) is not None:
        pass  # what queued up meanwhile (a full socket buffer would drop the answer)
    gcs.mav.param_request_read_send(1, 1, b"SUP_CYCLES", -1)
    cycles = param_value(gcs, "SUP_CYCLES")
    assert struct.pack("<f", cycles.param_value) == struct.pack("<i", 3)
