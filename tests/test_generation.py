"""Power generation from ground tools, without processes: the vehicle's checks and hand-over to the
supervisor (SupervisorGeneration), the commander's AWE commands and Land / Return during a
generation, the request coding, and the operator job flying a generation started from hover."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from firmware_py.commander import Commander
from firmware_py.flight_software import FlightSoftware
from firmware_py.generation import SupervisorGeneration
from firmware_py.modes import FlightMode
from groundstation.supervisor import Gate, Phase
from links.ground import (
    AWE_START_GENERATION,
    AWE_STOP_GENERATION,
    PX4_HOLD,
    PX4_LAND,
    PX4_MISSION,
    PX4_RTL,
    PX4_TAKEOFF,
    OperatorRequest,
    TelemetryAssembler,
    phase_custom_mode,
    split_custom_mode,
    telemetry_messages,
)
from tests.test_commander import flying, on_pad, params7, state
from tests.test_supervisor import gusty_wind, make_inputs
from tools.closed_loop import ClosedLoop
from tools.missions.operator import OperatorMission

OK, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
NAN = math.nan
PARAMS = load_params()


def with_generation(cmd: Commander, fsw: FlightSoftware, connected: bool = True):
    gen = SupervisorGeneration(fsw, lambda: connected)
    cmd.generation = gen
    return gen


def test_start_is_checked_against_the_state_and_passed_on():
    cmd, fsw = on_pad()
    s = state()
    gen = with_generation(cmd, fsw)
    result, text = cmd.command(AWE_START_GENERATION, params7(2, 1), s)
    assert result == DENIED and "arm" in text  # disarmed on the pad
    fsw.arm()
    assert cmd.command(AWE_START_GENERATION, params7(2, 1), s)[0] == OK
    assert gen.running and gen.take_outbox() == (
        OperatorRequest(AWE_START_GENERATION, 2, "rotation"),
    )
    assert gen.take_outbox() == ()  # sent once
    result, text = cmd.command(AWE_START_GENERATION, params7(), s)
    assert result == DENIED and "already" in text


@pytest.mark.parametrize(
    ("p", "why"), [((1.5, 0), "whole"), ((-3, 0), "whole"), ((2, 7), "strategy"), ((2, 0.5), "")]
)
def test_start_with_bad_arguments_is_refused(p, why):
    cmd, fsw = on_pad()
    fsw.arm()
    gen = with_generation(cmd, fsw)
    result, text = cmd.command(AWE_START_GENERATION, params7(*p), state())
    assert result == DENIED and why in text and not gen.running


def test_start_needs_the_supervisor_and_the_pad_or_hover():
    cmd, fsw = on_pad()
    fsw.arm()
    with_generation(cmd, fsw, connected=False)
    result, text = cmd.command(AWE_START_GENERATION, params7(), state())
    assert result == DENIED and "supervisor" in text
    cmd, fsw, s = flying()  # hovering: allowed
    gen = with_generation(cmd, fsw)
    assert cmd.command(AWE_START_GENERATION, params7(), s)[0] == OK
    assert gen.take_outbox() == (OperatorRequest(AWE_START_GENERATION, None, None),)
    # in forward flight without a generation (e.g. a scripted job): refused
    cmd, fsw, s = flying()
    gen = with_generation(cmd, fsw)
    fsw.mode = FlightMode.FREE_FLIGHT
    result, text = cmd.command(AWE_START_GENERATION, params7(), s)
    assert result == DENIED and "hovering" in text
    assert Commander(PARAMS, fsw).command(AWE_START_GENERATION, params7(), s)[0] == (
        mavlink.MAV_RESULT_UNSUPPORTED
    )


def test_during_a_generation_land_and_return_stop_it_hold_and_takeoff_are_refused():
    cmd, fsw, s = flying()
    gen = with_generation(cmd, fsw)
    # no generation: stop refused
    result, text = cmd.command(AWE_STOP_GENERATION, params7(), s)
    assert result == DENIED and "not generating" in text
    assert cmd.command(AWE_START_GENERATION, params7(1), s)[0] == OK
    gen.take_outbox()
    gen.on_ack(AWE_START_GENERATION, OK)
    gen.on_report("AWE_PHASE", float(Phase.TRACTION))
    fsw.mode = FlightMode.TETHERED  # the drone flies on the tether
    for main_sub in (PX4_HOLD, PX4_TAKEOFF):
        result, text = cmd.set_mode(*main_sub, s)
        assert result == DENIED and "Land or Return" in text
    for ask in (
        lambda: cmd.command(mavlink.MAV_CMD_NAV_LAND, params7(), s),
        lambda: cmd.set_mode(*PX4_LAND, s),
        lambda: cmd.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, params7(), s),
        lambda: cmd.set_mode(*PX4_RTL, s),
        lambda: cmd.command(AWE_STOP_GENERATION, params7(), s),
    ):
        result, text = ask()
        assert result == OK and "landing" in text
        assert gen.take_outbox() == (OperatorRequest(AWE_STOP_GENERATION),)
    # the phases are not modes a user selects (SET_MODE of a shown phase value: its low 16 bits)
    main, sub, tag = split_custom_mode(phase_custom_mode(Phase.TRACTION))
    result, text = cmd.set_mode(main, sub, s, tag)
    assert result == DENIED and "start power generation" in text
    # Mission is what a generation shows: asking for it changes nothing
    assert cmd.set_mode(*PX4_MISSION, s) == (OK, None) and gen.take_outbox() == ()
    # the supervisor reports the end: no generation, Hold is a hover request again
    gen.on_report("AWE_PHASE", -1.0)
    assert not gen.running


def test_a_start_is_running_until_the_supervisor_refuses_it_or_its_generation_ends():
    cmd, fsw = on_pad()
    fsw.arm()
    gen = with_generation(cmd, fsw)
    cmd.command(AWE_START_GENERATION, params7(), state())
    gen.on_report("AWE_PHASE", -1.0)  # a report from before the supervisor saw the request
    assert gen.running
    gen.on_ack(AWE_START_GENERATION, DENIED)
    assert not gen.running
    # accepted: the answer's bundle still carries the phase of the instant before the start
    cmd.command(AWE_START_GENERATION, params7(), state())
    gen.on_report("AWE_PHASE", -1.0)
    gen.on_ack(AWE_START_GENERATION, OK)
    assert gen.running
    gen.on_report("AWE_PHASE", float(Phase.TAKEOFF))
    gen.on_report("AWE_PHASE", float(Phase.LANDED))
    assert gen.running
    gen.on_report("AWE_PHASE", -1.0)  # the generation has ended
    assert not gen.running


def test_operator_requests_travel_with_the_telemetry_bundle():
    from pymavlink.dialects.v20 import common

    from firmware_py.modes import FlightMode
    from links.ground import DroneTelemetry

    tm = DroneTelemetry(
        1_000_000, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 0.0, True, True, FlightMode.IDLE, 0,
        (OperatorRequest(AWE_START_GENERATION, 3, "climb-descend"),
         OperatorRequest(AWE_STOP_GENERATION)),
    )  # fmt: skip
    tx, rx = common.MAVLink(None, 1, 1), common.MAVLink(None, 255, 190)
    frames = b"".join(m.pack(tx) for m in telemetry_messages(tx, tm))
    frames += tx.timesync_encode(0, tm.time_usec * 1000).pack(tx)
    assembler = TelemetryAssembler()
    got = None
    for m in rx.parse_buffer(frames):
        got = assembler.add(m) or got
    assert got == tm


def hover_at(loop: ClosedLoop, height: float, limit: float = 60.0) -> None:
    fsw = loop.fsw
    fsw.arm()
    fsw.takeoff(loop.vehicle_state(), height)
    while loop.t < limit and not (
        loop.vehicle_state().position[2] > height - 0.5
        and np.linalg.norm(loop.vehicle_state().velocity) < 0.3
    ):
        loop.tick()
    assert loop.vehicle_state().position[2] > height - 0.5, "the drone did not reach its hover"


def test_a_generation_started_from_hover_flies_a_cycle_and_lands_then_the_job_waits():
    params = load_params(overrides=["supervisor.strategy=rotation"])
    job = OperatorMission(params, progress=False)
    loop = ClosedLoop(params, mission=job)
    hover_at(loop, 12.0)
    loop.operator.append(OperatorRequest(AWE_START_GENERATION, 1, "free-flight"))
    while loop.t < 700.0 and not job.generations:
        loop.tick()
    assert job.generations, "the generation did not end"
    summary = job.generations[0]
    names = [p["name"] for p in summary["phases"]]
    assert names[0] == "TAKEOFF"  # from hover: no arming, no IDLE
    assert names[-1] == "LANDED" and "TRACTION" in names and "REENTRY" in names
    assert summary["strategy"] == "free-flight"  # the request's, not the parameter's
    assert summary["completed"] and summary["completed_cycles"] == 1
    assert summary["touchdown_speed_mps"] < 0.5 and summary["touchdown_distance_m"] < 2.0
    # idle again: a stop is refused, the winch follows the drone in low force
    outputs = []
    update = job.update
    job.update = lambda inputs: outputs.append(update(inputs)) or outputs[-1]
    loop.operator.append(OperatorRequest(AWE_STOP_GENERATION))
    for _ in range(loop.schedule.mission + 1):
        loop.tick()
    assert [o.answers for o in outputs][:2] == [[DENIED], []]  # one answer per request
    assert outputs[0].phase is None and outputs[0].winch.mode == 0  # WinchMode.LOW_FORCE
    assert job.active is None and len(job.generations) == 1


def test_a_generation_judges_the_gusts_on_the_wind_the_idle_job_has_watched():
    """The ``up`` job watches the wind while it waits (here a minute of 12.5 +- 2 m/s before the
    run): a generation started then stays on the pad in 10.5 m/s, inside the 4-13 m/s window,
    because its supervisor goes on with the station's estimate (16.5 m/s of gusts)."""
    job = OperatorMission(PARAMS, progress=False)
    for k in range(1500):
        job.observe_wind(-60.0 + 0.04 * k, gusty_wind(k, 12.5, 2.0))
    job._start(SimpleNamespace(t=0.0, drone=SimpleNamespace(landed=True)), None, None)
    assert job.active is not None
    out = job.active.supervisor.update(make_inputs(0.0, armed=True, wind_speed=10.5))
    assert out.phase is Phase.IDLE and out.missing == Gate.WIND_IN_WINDOW
    assert job.active.supervisor.gust == pytest.approx(16.5, abs=0.01)
