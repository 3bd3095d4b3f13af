"""The supervisor state machine on synthetic states (groundstation/supervisor.py, docs/supervisor.md).

Each phase has a set of *exit inputs*: a synthetic state in which all gates of its forward
transition hold. A mission is flown by feeding the exit inputs of whatever phase the supervisor is
in; single gates are broken by small *breakers* that change one field of those inputs.
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from awe_core.params import ConfigError, Params, load_params
from awe_core.params import Supervisor as SupervisorParams
from groundstation.supervisor import (
    ABORTABLE_PHASES,
    ALL_GATES,
    DRONE_CONTROLLER,
    DroneRequest,
    Gate,
    Phase,
    ReentryStrategy,
    Supervisor,
    SupervisorInputs,
    SupervisorOutput,
    WinchMode,
    evaluate_gates,
    gate_names,
    start_point,
)
from groundstation.wind_gusts import GustEstimator

P = Phase
G = Gate
STRATEGIES = ("free-flight", "rotation", "climb-descend")
HO, FF, TT = "HO", "FF", "TT"
LF, GE, RS = WinchMode.LOW_FORCE, WinchMode.GENERATION, WinchMode.REENTRY_SPEED


def make_params(strategy: str = "free-flight", cycles: int = 2) -> Params:
    return load_params(
        overrides=(f'supervisor.strategy="{strategy}"', f"supervisor.cycles={cycles}")
    )


def norm(v: tuple[float, float, float]) -> float:
    return math.sqrt(sum(c * c for c in v))


# --------------------------------------------------------------------------------------------------
# synthetic inputs

BASE: dict[str, Any] = {
    "position": (0.0, 0.0, 0.3),
    "velocity": (0.0, 0.0, 0.0),
    "airspeed": 0.0,
    "armed": False,
    "landed": True,
    "hovering": False,
    "in_tethered_flight": False,
    "tether_length": 5.0,
    "tether_force": 0.0,
    "reel_speed": 0.0,
    "wind_speed": 7.0,
    "land_requested": False,
}


def make_inputs(t: float, **fields: Any) -> SupervisorInputs:
    """A synthetic state: BASE (disarmed on the pad, 7 m/s wind) with ``fields`` replaced."""
    return SupervisorInputs(t=t, **{**BASE, **fields})


def exit_fields(phase: Phase, params: Params) -> dict[str, Any]:
    """Fields of a state in which every gate of ``phase``'s forward transition holds."""
    s = params.supervisor
    start = start_point(params)
    taut = params.supervisor.strategy != "free-flight"
    flying = {"armed": True, "landed": False}
    table: dict[Phase, dict[str, Any]] = {
        P.IDLE: {"armed": True},
        P.TAKEOFF: {
            **flying,
            "position": (0.0, 0.0, s.takeoff_altitude),
            "hovering": True,
            "tether_length": s.takeoff_altitude + 3.0,
        },
        P.HOVER_TO_START: {
            **flying,
            "position": start,
            "hovering": True,
            "tether_length": norm(start) + params.low_force.extra_length,
        },
        P.TRANSITION_TO_GENERATION: {
            **flying,
            "position": (start[0], start[1] + 10.0, start[2]),
            "velocity": (0.0, 20.0, 0.0),
            "hovering": True,
            "airspeed": s.tethered_min_airspeed + 2.0,
            "tether_length": norm(start) + 5.0,  # taut: an intact tether reaches the drone
            "tether_force": 300.0,
            "reel_speed": 1.0,
        },
        P.TRACTION: {
            **flying,
            "position": (170.0, 30.0, 100.0),
            "velocity": (5.0, 25.0, 0.0),
            "in_tethered_flight": True,
            "airspeed": 30.0,
            "tether_length": s.traction_end_length,
            "tether_force": 500.0,
            "reel_speed": 2.0,
        },
        P.REENTRY: {
            **flying,
            "position": (80.0, 20.0, 70.0),
            "velocity": (-15.0, 0.0, 0.0),
            "in_tethered_flight": taut,
            "airspeed": 22.0,
            "tether_length": s.reentry_end_length,
            "tether_force": 200.0 if taut else 0.0,
            "reel_speed": -3.0,
        },
        P.TRANSITION_TO_TRACTION: {
            **flying,
            "position": (90.0, 30.0, 60.0),
            "velocity": (5.0, 20.0, 0.0),
            "in_tethered_flight": True,
            "airspeed": 25.0,
            "tether_length": 112.0,
            "tether_force": 300.0,
        },
        P.LANDING_GLIDE: {
            **flying,
            "position": (60.0, 0.0, s.landing_glide_altitude),
            "velocity": (-15.0, 0.0, -2.0),
            "airspeed": 20.0,
            "tether_length": 83.0,
        },
        P.TRANSITION_TO_HOVER: {
            **flying,
            "position": (55.0, 0.0, s.landing_glide_altitude),
            "velocity": (-2.0, 0.0, 0.0),
            "hovering": True,
            "airspeed": 8.0,
            "tether_length": 77.0,
        },
        P.HOVER_TO_PAD: {
            **flying,
            "position": (0.5, 0.0, s.takeoff_altitude),
            "velocity": (0.1, 0.0, 0.0),
            "hovering": True,
            "tether_length": s.takeoff_altitude + 3.0,
        },
        P.LANDING: {"armed": True, "hovering": True},
        P.LANDED: {},
    }
    return table[phase]


def start(params: Params) -> tuple[Supervisor, SupervisorOutput]:
    """A supervisor after its first update at t = 0 s: disarmed on the pad, so still IDLE."""
    sup = Supervisor(params)
    return sup, sup.update(make_inputs(0.0))


def fly(
    sup: Supervisor, t0: float, until: Callable[[Supervisor], bool], params: Params
) -> tuple[list[SupervisorOutput], float]:
    """Feed exit inputs, 1 s apart from ``t0`` [s], until ``until(sup)``; the outputs, next time."""
    outputs: list[SupervisorOutput] = []
    t = t0
    while not until(sup):
        if len(outputs) > 200:
            missing = gate_names(outputs[-1].missing)
            raise AssertionError(f"stuck in {sup.phase.name}: missing {missing}")
        outputs.append(sup.update(make_inputs(t, **exit_fields(sup.phase, params))))
        t += 1.0
    return outputs, t


def drive_to(
    phase: Phase, cycle: int, params: Params
) -> tuple[Supervisor, SupervisorOutput, float]:
    """A supervisor flown to ``phase`` during ``cycle``; its last output and the next time [s]."""
    sup, first = start(params)
    outputs, t = fly(sup, 1.0, lambda s: s.phase is phase and s.cycle == cycle, params)
    return sup, (outputs[-1] if outputs else first), t


def fly_mission(params: Params) -> tuple[Supervisor, list[SupervisorOutput]]:
    """A whole nominal mission, IDLE to LANDED; every output including the first (IDLE)."""
    sup, first = start(params)
    outputs, _ = fly(sup, 1.0, lambda s: s.phase is P.LANDED, params)
    return sup, [first, *outputs]


# --------------------------------------------------------------------------------------------------
# the specification, written out independently of the module's tables

REQUIRED: dict[Phase, Gate] = {
    P.IDLE: G.ARMED_ON_PAD | G.WIND_IN_WINDOW | G.LAND_NOT_REQUESTED,
    P.TAKEOFF: G.ALTITUDE_REACHED | G.HOVER_ENGAGED,
    P.HOVER_TO_START: G.AT_START_POINT | G.TETHER_SLACK_OK | G.WIND_IN_WINDOW,
    P.TRANSITION_TO_GENERATION: G.AIRSPEED_OK | G.TETHER_TAUT,
    P.TRACTION: G.TETHER_AT_MAX_LENGTH | G.OUT_OF_DIVE,
    P.REENTRY: G.TETHER_AT_START_LENGTH,
    P.TRANSITION_TO_TRACTION: G.TETHERED_FLIGHT | G.AIRSPEED_OK | G.TETHER_TAUT,
    P.LANDING_GLIDE: G.GLIDE_ALTITUDE_REACHED,
    P.TRANSITION_TO_HOVER: G.HOVER_ENGAGED,
    P.HOVER_TO_PAD: G.ABOVE_PAD,
    P.LANDING: G.TOUCHED_DOWN,
}


def required(strategy: str, phase: Phase, cycle: int, cycles: int = 2) -> Gate:
    """REQUIRED, plus TETHER_TAUT for a taut-tether reentry that leads to the next traction."""
    mask = REQUIRED[phase]
    if phase is P.REENTRY and strategy != "free-flight" and cycle < cycles:
        mask |= G.TETHER_TAUT
    return mask


def expected_next(phase: Phase, strategy: str, last_cycle: bool) -> Phase:
    if phase is P.REENTRY:
        if last_cycle:
            return P.LANDING_GLIDE
        return P.TRANSITION_TO_TRACTION if strategy == "free-flight" else P.TRACTION
    return {
        P.IDLE: P.TAKEOFF,
        P.TAKEOFF: P.HOVER_TO_START,
        P.HOVER_TO_START: P.TRANSITION_TO_GENERATION,
        P.TRANSITION_TO_GENERATION: P.TRACTION,
        P.TRACTION: P.REENTRY,
        P.TRANSITION_TO_TRACTION: P.TRACTION,
        P.LANDING_GLIDE: P.TRANSITION_TO_HOVER,
        P.TRANSITION_TO_HOVER: P.HOVER_TO_PAD,
        P.HOVER_TO_PAD: P.LANDING,
        P.LANDING: P.LANDED,
    }[phase]


def expected_sequence(strategy: str, cycles: int) -> list[tuple[Phase, int]]:
    seq = [(P.IDLE, 0), (P.TAKEOFF, 0), (P.HOVER_TO_START, 0), (P.TRANSITION_TO_GENERATION, 0)]
    for c in range(1, cycles + 1):
        seq += [(P.TRACTION, c), (P.REENTRY, c)]
        if strategy == "free-flight" and c < cycles:
            seq.append((P.TRANSITION_TO_TRACTION, c))
    end = [P.LANDING_GLIDE, P.TRANSITION_TO_HOVER, P.HOVER_TO_PAD, P.LANDING, P.LANDED]
    return seq + [(p, cycles) for p in end]


#: Paper table "active_controllers" (plus the glide and the free-flight -> taut hand-over).
def expected_controllers(phase: Phase, strategy: str) -> tuple[str, WinchMode]:
    if phase is P.REENTRY:
        return (FF, LF) if strategy == "free-flight" else (TT, RS)
    return {
        P.IDLE: ("-", LF),
        P.TAKEOFF: (HO, LF),
        P.HOVER_TO_START: (HO, LF),
        P.TRANSITION_TO_GENERATION: (HO, GE),
        P.TRACTION: (TT, GE),
        P.TRANSITION_TO_TRACTION: (TT, GE),
        P.LANDING_GLIDE: (FF, LF),
        P.TRANSITION_TO_HOVER: (FF, LF),
        P.HOVER_TO_PAD: (HO, LF),
        P.LANDING: (HO, LF),
        P.LANDED: ("-", LF),
    }[phase]


# every forward transition of a 2-cycle mission, for each strategy: (strategy, phase, cycle)
CASES = sorted(
    {(s, p, c) for s in STRATEGIES for p, c in expected_sequence(s, 2) if p is not P.LANDED},
    key=lambda x: (STRATEGIES.index(x[0]), x[2], expected_sequence(x[0], 2).index((x[1], x[2]))),
)


def case_id(case: tuple[str, Phase, int]) -> str:
    return f"{case[0]}-{case[1].name}-c{case[2]}"


# breakers: (gate, label, change of the exit fields that unsets the gate)
Breaker = Callable[[dict[str, Any], Params], dict[str, Any]]


def _moved(f: dict[str, Any], dx: float, dy: float, dz: float) -> tuple[float, float, float]:
    x, y, z = f["position"]
    return (x + dx, y + dy, z + dz)


BREAKERS: list[tuple[Gate, str, Breaker]] = [
    (G.ARMED_ON_PAD, "disarmed", lambda f, p: {"armed": False}),
    (G.ARMED_ON_PAD, "not-landed", lambda f, p: {"landed": False}),
    (G.WIND_IN_WINDOW, "below-cut-in", lambda f, p: {"wind_speed": p.supervisor.cut_in_wind - 0.5}),
    (G.WIND_IN_WINDOW, "above-cut-out", lambda f, p: {"wind_speed": p.supervisor.cut_out_wind + 1}),
    (G.LAND_NOT_REQUESTED, "land-requested", lambda f, p: {"land_requested": True}),
    (G.ALTITUDE_REACHED, "low", lambda f, p: {"position": _moved(f, 0, 0, -3.0)}),
    (G.HOVER_ENGAGED, "not-hovering", lambda f, p: {"hovering": False}),
    (
        G.AT_START_POINT,
        "off-by-10m",  # sideways on the sphere, so the tether stays as slack as it was
        lambda f, p: {
            "position": _moved(
                f,
                -10.0 * math.sin(p.supervisor.start_azimuth),
                10.0 * math.cos(p.supervisor.start_azimuth),
                0,
            )
        },
    ),
    (G.AT_START_POINT, "moving", lambda f, p: {"velocity": (0.0, 3.0, 0.0)}),
    (G.TETHER_SLACK_OK, "pulling", lambda f, p: {"tether_force": 100.0}),
    (G.TETHER_SLACK_OK, "overlong", lambda f, p: {"tether_length": f["tether_length"] + 10.0}),
    (
        G.AIRSPEED_OK,
        "slow",
        lambda f, p: {"airspeed": p.supervisor.tethered_min_airspeed - 1.0},
    ),
    (G.TETHER_TAUT, "slack", lambda f, p: {"tether_force": 10.0}),
    (G.TETHERED_FLIGHT, "not-tethered", lambda f, p: {"in_tethered_flight": False}),
    (
        G.TETHER_AT_MAX_LENGTH,
        "short",
        lambda f, p: {"tether_length": p.supervisor.traction_end_length - 1.0},
    ),
    (
        G.TETHER_AT_START_LENGTH,
        "long",
        lambda f, p: {"tether_length": p.supervisor.reentry_end_length + 1.0},
    ),
    (G.GLIDE_ALTITUDE_REACHED, "high", lambda f, p: {"position": _moved(f, 0, 0, 20.0)}),
    (G.ABOVE_PAD, "off-by-5m", lambda f, p: {"position": _moved(f, 5.0, 0, 0)}),
    (G.ABOVE_PAD, "moving", lambda f, p: {"velocity": (2.0, 0.0, 0.0)}),
    (G.TOUCHED_DOWN, "airborne", lambda f, p: {"landed": False}),
    (
        G.OUT_OF_DIVE,
        "diving",  # the bottom half of a down-loop
        lambda f, p: {
            "velocity": (f["velocity"][0], 20.0, -p.supervisor.traction_end_sink_rate - 1)
        },
    ),
]

BLOCKED_CASES = [
    pytest.param(case, gate, breaker, id=f"{case_id(case)}-{gate.name}-{label}")
    for case in CASES
    for gate, label, breaker in BREAKERS
    if gate & required(*case)
]


# --------------------------------------------------------------------------------------------------
# forward transitions


def test_every_gate_has_a_breaker_and_is_required_somewhere():
    broken = {g for g, _, _ in BREAKERS}
    required = Gate.NONE
    for mask in REQUIRED.values():
        required |= mask
    for gate in ALL_GATES:
        assert gate in broken, gate
        assert gate & required, f"{gate.name} gates no transition"


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_advances_when_all_required_gates_are_set(case):
    strategy, phase, cycle = case
    params = make_params(strategy, cycles=2)
    sup, last, t = drive_to(phase, cycle, params)
    mask = required(strategy, phase, cycle)
    assert last.required == mask
    target = expected_next(phase, strategy, last_cycle=cycle == 2)
    assert last.next_phase is target
    out = sup.update(make_inputs(t, **exit_fields(phase, params)))
    assert out.gates & mask == mask
    assert out.phase is target
    assert out.first_entry
    assert out.phase_time == 0.0
    assert any(e.startswith(f"{phase.name} -> {target.name}") for e in out.events), out.events


@pytest.mark.parametrize(("case", "gate", "breaker"), BLOCKED_CASES)
def test_does_not_advance_when_one_required_gate_is_missing(case, gate, breaker):
    strategy, phase, cycle = case
    params = make_params(strategy, cycles=2)
    sup, _, t = drive_to(phase, cycle, params)
    fields = exit_fields(phase, params)
    fields.update(breaker(fields, params))
    out = sup.update(make_inputs(t, **fields))
    assert out.phase is phase
    assert not out.first_entry
    assert out.required == required(strategy, phase, cycle)
    assert out.missing == gate  # exactly this gate is missing: the log explains the stall
    assert not out.events or out.events == ("land requested",)
    assert out.cycle == cycle


# --------------------------------------------------------------------------------------------------
# cycles, strategies and the paper's table of active controllers


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("cycles", [1, 3])
def test_cycles_and_landing_after_the_last_cycle(strategy, cycles):
    params = make_params(strategy, cycles)
    sup, outputs = fly_mission(params)
    visited = [(o.phase, o.cycle) for o in outputs if o.first_entry]
    assert visited == expected_sequence(strategy, cycles)
    assert sup.cycle == cycles
    assert sup.completed_cycles == cycles
    assert sup.abort_reason is None
    assert [r.phase for r in sup.phase_log] == [p for p, _ in visited]
    events = [e for o in outputs for e in o.events]
    for c in range(1, cycles + 1):
        assert f"TRACTION -> REENTRY (cycle {c})" in events
    done = f"{cycles}/{cycles} cycles done"
    assert f"REENTRY -> LANDING_GLIDE (cycle {cycles}, {done})" in events


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_drone_request_and_winch_mode_follow_the_paper_table(strategy):
    params = make_params(strategy, cycles=2)
    _, outputs = fly_mission(params)
    for o in outputs:
        controller = DRONE_CONTROLLER[o.drone_request]
        assert (controller, o.winch_mode) == expected_controllers(o.phase, strategy), o.phase
    reentry = {o.drone_request for o in outputs if o.phase is P.REENTRY}
    assert reentry == {
        {
            "free-flight": DroneRequest.REENTRY_FREE_FLIGHT,
            "rotation": DroneRequest.REENTRY_ROTATION,
            "climb-descend": DroneRequest.REENTRY_CLIMB_DESCEND,
        }[strategy]
    }


def test_requests_and_targets_of_the_hover_phases():
    params = make_params()
    s = params.supervisor
    _, outputs = fly_mission(params)
    first = {o.phase: o for o in outputs if o.first_entry}
    assert first[P.TAKEOFF].drone_request is DroneRequest.TAKEOFF
    assert first[P.TAKEOFF].target == (0.0, 0.0, s.takeoff_altitude)
    hover_to = first[P.HOVER_TO_START]
    assert hover_to.drone_request is DroneRequest.HOVER_TO
    x, y, z = hover_to.target
    assert math.isclose(math.sqrt(x * x + y * y + z * z), s.start_distance)
    assert math.isclose(math.atan2(z, math.hypot(x, y)), s.start_elevation)
    assert math.isclose(math.atan2(y, x), s.start_azimuth)
    assert first[P.HOVER_TO_PAD].drone_request is DroneRequest.HOVER_TO_PAD
    assert first[P.HOVER_TO_PAD].target == (0.0, 0.0, s.takeoff_altitude)
    assert first[P.LANDING].drone_request is DroneRequest.LAND
    assert first[P.TRACTION].target is None
    assert first[P.LANDED].drone_request is DroneRequest.STAY_ON_PAD


# --------------------------------------------------------------------------------------------------
# aborts


def abort_destination(phase: Phase, fields: dict[str, Any], params: Params) -> Phase:
    """Where a land request in ``phase`` leads with the exit inputs ``fields`` (the spec)."""
    if phase is P.IDLE:
        return P.IDLE  # no take-off, nothing to abort
    if phase is P.TAKEOFF:
        return P.LANDING
    if phase is P.HOVER_TO_START:
        return P.HOVER_TO_PAD
    if phase is P.TRANSITION_TO_GENERATION:
        return P.HOVER_TO_PAD if fields["hovering"] else P.TRANSITION_TO_HOVER
    if phase in (P.TRACTION, P.REENTRY, P.TRANSITION_TO_TRACTION):
        s = params.supervisor
        high = fields["position"][2] > s.landing_glide_altitude + s.glide_end_margin
        return P.LANDING_GLIDE if high else P.TRANSITION_TO_HOVER
    return expected_next(phase, params.supervisor.strategy, last_cycle=True)  # already landing


# each phase once per strategy (its first occurrence in a 2-cycle mission)
FIRST_CASES = [c for c in CASES if c == next(d for d in CASES if d[:2] == c[:2])]
ABORT_CASES = [
    pytest.param(case, how, id=f"{case_id(case)}-{how}")
    for case in FIRST_CASES
    for how in ("method", "input")
]


@pytest.mark.parametrize(("case", "how"), ABORT_CASES)
def test_land_request_in_each_phase(case, how):
    strategy, phase, cycle = case
    params = make_params(strategy, cycles=2)
    sup, _, t = drive_to(phase, cycle, params)
    fields = exit_fields(phase, params)  # all forward gates set: the abort must win
    if how == "method":
        sup.request_land()
    else:
        fields["land_requested"] = True
    out = sup.update(make_inputs(t, **fields))
    assert out.events[0] == "land requested"
    assert out.phase is abort_destination(phase, fields, params)
    assert not out.gates & G.LAND_NOT_REQUESTED
    assert sup.land_requested
    if phase in ABORTABLE_PHASES:
        assert "abort: land requested" in out.events[1]
        assert sup.abort_reason == "land requested"
    if phase is P.IDLE:
        assert out.missing == G.LAND_NOT_REQUESTED
        return
    # the abort path ends on the pad without any further traction
    rest, _ = fly(sup, t + 1.0, lambda s: s.phase is P.LANDED, params)
    assert all(o.phase is not P.TRACTION for o in rest)
    assert sup.phase is P.LANDED


@pytest.mark.parametrize(
    ("altitude", "expected"), [(100.0, P.LANDING_GLIDE), (40.0, P.TRANSITION_TO_HOVER)]
)
def test_abort_from_traction_glides_only_when_high(altitude, expected):
    params = make_params()
    sup, _, t = drive_to(P.TRACTION, 1, params)
    fields = exit_fields(P.TRACTION, params) | {"position": (90.0, 0.0, altitude)}
    sup.request_land()
    assert sup.update(make_inputs(t, **fields)).phase is expected


def test_abort_from_transition_to_generation_after_leaving_hover():
    params = make_params()
    sup, _, t = drive_to(P.TRANSITION_TO_GENERATION, 0, params)
    fields = exit_fields(P.TRANSITION_TO_GENERATION, params) | {"hovering": False}
    sup.request_land()
    assert sup.update(make_inputs(t, **fields)).phase is P.TRANSITION_TO_HOVER


def _at_start(p: Params) -> dict[str, Any]:
    """Held at the generation start point, slack tether."""
    start = start_point(p)
    return {"position": start, "tether_length": norm(start) + p.low_force.extra_length}


def _above_pad(p: Params) -> dict[str, Any]:
    """Held 30 m above the pad, slack tether."""
    return {"position": (0.0, 0.0, 30.0), "tether_length": 30.0 + p.low_force.extra_length}


def _end_of_traction(p: Params) -> dict[str, Any]:
    """In the dive of a down-loop at the traction's end length (30 m/s along y, 10 m/s down)."""
    x, y, z = 300.0, 0.0, 100.0
    return {
        "position": (x, y, z),
        "velocity": (0.0, 30.0, -10.0),
        "tether_length": p.supervisor.traction_end_length,
    }


def _up(p: Params, dz: float) -> dict[str, Any]:
    x, y, z = start_point(p)
    return {"position": (x, y, z + dz)}


#: Each gate threshold of the parameter tree: (field, gate, held state, the state moved to the
#: threshold value v, moved just past it). The gate holds at the one and not at the other.
THRESHOLDS = [
    ("altitude_tolerance", G.ALTITUDE_REACHED, _above_pad,
     lambda p, v: {"position": (0.0, 0.0, p.supervisor.takeoff_altitude - v)},
     lambda p, v: {"position": (0.0, 0.0, p.supervisor.takeoff_altitude - v - 0.01)}),
    ("start_radius", G.AT_START_POINT, _at_start,
     lambda p, v: _up(p, v - 0.01), lambda p, v: _up(p, v + 0.01)),
    ("hold_max_speed", G.AT_START_POINT, _at_start,
     lambda p, v: {"velocity": (0.0, v, 0.0)}, lambda p, v: {"velocity": (0.0, v + 0.01, 0.0)}),
    ("hold_max_speed", G.ABOVE_PAD, _above_pad,
     lambda p, v: {"velocity": (0.0, v, 0.0)}, lambda p, v: {"velocity": (0.0, v + 0.01, 0.0)}),
    ("slack_max_force", G.TETHER_SLACK_OK, _above_pad,
     lambda p, v: {"tether_force": v}, lambda p, v: {"tether_force": v + 0.1}),
    ("slack_length_tolerance", G.TETHER_SLACK_OK, _above_pad,
     lambda p, v: {"tether_length": 30.0 + p.low_force.extra_length + v},
     lambda p, v: {"tether_length": 30.0 + p.low_force.extra_length + v + 0.01}),
    ("taut_min_force", G.TETHER_TAUT, _above_pad,
     lambda p, v: {"tether_force": v}, lambda p, v: {"tether_force": v - 0.1}),
    ("glide_end_margin", G.GLIDE_ALTITUDE_REACHED, _above_pad,
     lambda p, v: {"position": (0.0, 0.0, p.supervisor.landing_glide_altitude + v)},
     lambda p, v: {"position": (0.0, 0.0, p.supervisor.landing_glide_altitude + v + 0.01)}),
    ("traction_end_sink_rate", G.OUT_OF_DIVE, _end_of_traction,
     lambda p, v: {"velocity": (0.0, 30.0, -v)},
     lambda p, v: {"velocity": (0.0, 30.0, -v - 0.01)}),
    ("traction_end_overrun", G.OUT_OF_DIVE, _end_of_traction,
     lambda p, v: {"tether_length": p.supervisor.traction_end_length + v},
     lambda p, v: {"tether_length": p.supervisor.traction_end_length + v - 0.01}),
    ("pad_radius", G.ABOVE_PAD, _above_pad,
     lambda p, v: {"position": (v - 0.01, 0.0, 30.0)},
     lambda p, v: {"position": (v + 0.01, 0.0, 30.0)}),
]  # fmt: skip


@pytest.mark.parametrize(
    ("name", "gate", "held", "at", "past"),
    THRESHOLDS,
    ids=[f"{t[0]}-{t[1].name}" for t in THRESHOLDS],
)
@pytest.mark.parametrize("scale", [1.0, 1.7], ids=["default", "changed"])
def test_each_gate_threshold_is_a_parameter(name, gate, held, at, past, scale):
    default = getattr(SupervisorParams(), name)
    value = default * scale if default else scale - 1.0  # a zero default: changed to 0.7
    params = load_params(overrides=(f"supervisor.{name}={value}",))
    v = getattr(params.supervisor, name)
    for moved, holds in ((at(params, v), True), (past(params, v), False)):
        inputs = make_inputs(0.0, **(held(params) | moved))
        mask = evaluate_gates(inputs, params, land_requested=False)
        assert bool(mask & gate) is holds, (v, moved)


def test_the_wind_abort_waits_the_time_in_the_tree():
    params = load_params(overrides=("supervisor.wind_abort_time=3.0",))
    sup, _, t = drive_to(P.TRACTION, 1, params)
    fields = _hold(P.TRACTION, exit_fields(P.TRACTION, params), params) | {"wind_speed": 15.0}
    assert sup.update(make_inputs(t, **fields)).phase is P.TRACTION
    assert sup.update(make_inputs(t + 2.9, **fields)).phase is P.TRACTION
    assert sup.update(make_inputs(t + 3.0, **fields)).phase is P.LANDING_GLIDE


def test_the_flight_aborts_use_the_glide_end_margin():
    for margin in (5.0, 12.0):
        params = load_params(overrides=(f"supervisor.glide_end_margin={margin}",))
        glide_end = params.supervisor.landing_glide_altitude + margin
        for z, expected in (
            (glide_end + 0.5, P.LANDING_GLIDE),
            (glide_end - 0.5, P.TRANSITION_TO_HOVER),
        ):
            sup, _, t = drive_to(P.TRACTION, 1, params)
            fields = exit_fields(P.TRACTION, params)
            fields = _hold(P.TRACTION, fields, params) | {"position": (150.0, 0.0, z)}
            sup.request_land()
            assert sup.update(make_inputs(t, **fields)).phase is expected, (margin, z)


def test_slack_max_force_must_stay_below_the_taut_force():
    with pytest.raises(ConfigError, match=r"supervisor\.slack_max_force"):
        load_params(overrides=("supervisor.slack_max_force=60",))


@pytest.mark.parametrize("wind", [15.0, 3.0], ids=["above-cut-out", "below-cut-in"])
@pytest.mark.parametrize(
    "case",
    [c for c in FIRST_CASES if c[0] == "free-flight" and c[1] in ABORTABLE_PHASES],
    ids=case_id,
)
def test_wind_outside_the_window_aborts_after_the_persistence_time(case, wind):
    strategy, phase, cycle = case
    params = make_params(strategy, cycles=2)
    sup, _, t = drive_to(phase, cycle, params)
    fields = exit_fields(phase, params) | {"wind_speed": wind}
    fields = _hold(phase, fields, params)
    abort_time = params.supervisor.wind_abort_time
    for dt in (0.0, 0.5 * abort_time, abort_time - 0.1):
        out = sup.update(make_inputs(t + dt, **fields))
        assert out.phase is phase, dt
        assert not out.gates & G.WIND_IN_WINDOW
    out = sup.update(make_inputs(t + abort_time, **fields))
    assert out.phase is abort_destination(phase, fields, params)
    assert "abort: wind" in out.events[0]
    assert sup.abort_reason is not None and sup.abort_reason.startswith("wind")
    assert not sup.land_requested


def _hold(phase: Phase, fields: dict[str, Any], params: Params) -> dict[str, Any]:
    """Exit fields changed so that the phase's forward transition waits (one gate broken)."""
    for gate, _, breaker in BREAKERS:
        if gate & REQUIRED[phase] and gate is not G.WIND_IN_WINDOW:
            return fields | breaker(fields, params)
    return fields  # HOVER_TO_START: the wind gate itself holds it


def test_a_gust_shorter_than_the_persistence_time_does_not_abort():
    """The persistence timer alone: these alternating 16 and 9 m/s are gusts of 19 m/s by the
    gust estimate, which is turned off here (its own tests follow)."""
    params = dataclasses.replace(
        make_params(), supervisor=dataclasses.replace(make_params().supervisor, cut_out_gust=0.0)
    )
    sup, _, t = drive_to(P.TRACTION, 1, params)
    hold = _hold(P.TRACTION, exit_fields(P.TRACTION, params), params)
    abort_time = params.supervisor.wind_abort_time
    for k in range(4):  # out of the window for 0.6 T, back in, out again: the timer restarts
        gusty = hold | {"wind_speed": 16.0 if k % 2 == 0 else 9.0}
        for dt in (0.0, 0.3 * abort_time, 0.6 * abort_time):
            assert sup.update(make_inputs(t + dt, **gusty)).phase is P.TRACTION
        t += 0.6 * abort_time + 1.0
    assert sup.abort_reason is None


@pytest.mark.parametrize(
    ("wind", "takes_off"),
    [(3.99, False), (4.0, True), (7.0, True), (13.0, True), (13.01, False), (0.0, False)],
)
def test_take_off_only_inside_the_wind_window(wind, takes_off):
    params = make_params()
    assert (params.supervisor.cut_in_wind, params.supervisor.cut_out_wind) == (4.0, 13.0)
    sup = Supervisor(params)
    outs = [sup.update(make_inputs(float(k), armed=True, wind_speed=wind)) for k in range(30)]
    assert (outs[-1].phase is P.TAKEOFF) is takes_off
    if not takes_off:
        assert all(o.phase is P.IDLE for o in outs)
        assert outs[-1].missing == G.WIND_IN_WINDOW
        assert sup.abort_reason is None  # waiting on the pad is no abort


def gusty_wind(k: int, mean: float, spread: float) -> float:
    """Samples alternating mean + spread and mean - spread: mean ``mean``, standard deviation
    ``spread``, gust estimate mean + 2 spread."""
    return mean + spread if k % 2 == 0 else mean - spread


def test_no_take_off_in_gusts_above_the_cut_out_gust():
    """10.5 and 14.5 m/s in turn: every sample is inside the 4-13 m/s window at the 10.5 m/s
    instants, but the gusts are 12.5 + 2 * 2 = 16.5 m/s, above cut_out_gust (15): the drone
    stays on the pad; with the gust check off it takes off."""
    params = make_params()
    assert params.supervisor.cut_out_gust == 15.0
    for cut_out_gust, takes_off in ((15.0, False), (0.0, True)):
        tree = dataclasses.replace(
            params, supervisor=dataclasses.replace(params.supervisor, cut_out_gust=cut_out_gust)
        )
        sup = Supervisor(tree)
        outs = [
            sup.update(make_inputs(0.04 * k, armed=True, wind_speed=gusty_wind(k, 12.5, 2.0)))
            for k in range(1500)
        ]
        assert any(o.phase is P.TAKEOFF for o in outs) is takes_off
        if not takes_off:
            assert outs[-1].missing == G.WIND_IN_WINDOW
            assert sup.gust == pytest.approx(16.5)


def test_the_wind_before_the_run_keeps_the_drone_on_the_pad_in_gusts():
    """A minute of 12.5 +- 2 m/s before the run (the anemometer's history), then 10.5 m/s at
    the first update: inside the 4-13 m/s window. Without the history the estimate has seen only
    that one sample and the drone takes off into the gusts at once; with it the estimate is
    16.5 m/s and the drone waits."""
    params = make_params()
    history = [(-60.0 + 0.04 * k, gusty_wind(k, 12.5, 2.0)) for k in range(1500)]
    for primed, takes_off in ((False, True), (True, False)):
        sup = Supervisor(params)
        if primed:
            for t, wind in history:
                sup.observe_wind(t, wind)
        out = sup.update(make_inputs(0.0, armed=True, wind_speed=10.5))
        assert (out.phase is P.TAKEOFF) is takes_off
        if not takes_off:
            assert out.missing == G.WIND_IN_WINDOW
            assert sup.gust == pytest.approx(16.5, abs=0.01)
    with pytest.raises(ValueError, match="wind history after the first update"):
        sup.observe_wind(0.04, 10.0)


def test_a_supervisor_goes_on_with_the_ground_stations_gust_estimate():
    """A generation started later (the operator's job) gets the station's estimator, which has
    watched the wind while the job was idle, and keeps adding to it."""
    params = make_params()
    station = GustEstimator()
    for k in range(1500):
        station.update(0.04 * k, gusty_wind(k, 12.5, 2.0), params.supervisor.gust_window)
    sup = Supervisor(params, gusts=station)
    out = sup.update(make_inputs(60.0, armed=True, wind_speed=10.5))
    assert out.phase is P.IDLE and out.missing == G.WIND_IN_WINDOW
    # the station's minute and the supervisor's first sample, in one estimate
    seen = np.array([gusty_wind(k, 12.5, 2.0) for k in range(1500)] + [10.5])
    assert sup.gust == pytest.approx(seen.mean() + 2.0 * seen.std(), abs=1e-9)


def test_gusts_above_the_cut_out_gust_abort_after_the_persistence_time():
    """In traction the mean wind turns gusty (12.5 +- 2 m/s): once the estimate is above 15 m/s
    for wind_abort_time the mission lands, and says it was the gusts."""
    params = make_params()
    sup, _, t = drive_to(P.TRACTION, 1, params)
    hold = _hold(P.TRACTION, exit_fields(P.TRACTION, params), params)
    abort_time = params.supervisor.wind_abort_time
    k, out_since = 0, None
    while sup.phase is P.TRACTION:
        t += 0.04
        sup.update(make_inputs(t, **hold | {"wind_speed": gusty_wind(k, 12.5, 2.0)}))
        k += 1
        if out_since is None and sup.gust > 15.0:
            out_since = t
        assert k < 5000, "no abort"
    assert t - out_since == pytest.approx(abort_time, abs=0.05)
    assert sup.abort_reason is not None and sup.abort_reason.startswith("gusts ")
    assert "above 15 m/s" in sup.abort_reason


def test_a_cut_out_gust_below_the_cut_out_wind_is_refused():
    with pytest.raises(ConfigError, match=r"supervisor\.cut_out_gust"):
        load_params(overrides=("supervisor.cut_out_gust=12",))
    assert load_params(overrides=("supervisor.cut_out_gust=0",)).supervisor.cut_out_gust == 0.0


def test_no_take_off_while_disarmed():
    sup = Supervisor(make_params())
    out = sup.update(make_inputs(0.0))
    assert out.phase is P.IDLE
    assert out.missing == G.ARMED_ON_PAD
    assert out.drone_request is DroneRequest.STAY_ON_PAD


# --------------------------------------------------------------------------------------------------
# the gate mask, the phase log, purity


def test_gate_mask_is_complete_in_every_phase():
    """All gates are evaluated whatever the phase: on the pad, disarmed, 7 m/s wind."""
    out = Supervisor(make_params()).update(make_inputs(0.0))
    expected = (
        G.WIND_IN_WINDOW
        | G.LAND_NOT_REQUESTED
        | G.TETHER_SLACK_OK  # 5 m of tether, 0.3 m away, no force
        | G.TETHER_AT_START_LENGTH
        | G.GLIDE_ALTITUDE_REACHED
        | G.ABOVE_PAD
        | G.TOUCHED_DOWN
        | G.OUT_OF_DIVE  # at rest
    )
    assert out.gates == expected
    assert out.required == REQUIRED[P.IDLE]
    assert out.missing == G.ARMED_ON_PAD
    assert gate_names(out.missing) == "ARMED_ON_PAD"
    assert gate_names(G.NONE) == "-"


def test_a_stuck_transition_explains_itself():
    params = make_params()
    sup, _, t = drive_to(P.HOVER_TO_START, 0, params)
    fields = exit_fields(P.HOVER_TO_START, params)
    fields["tether_length"] += 20.0  # the winch did not reel in: too much tether out
    fields["velocity"] = (0.0, 0.0, 2.0)
    outs = [sup.update(make_inputs(t + k, **fields)) for k in range(5)]
    assert all(o.phase is P.HOVER_TO_START for o in outs)
    assert gate_names(outs[-1].missing) == "AT_START_POINT|TETHER_SLACK_OK"
    assert outs[-1].phase_time == pytest.approx(outs[0].phase_time + 4.0)


def test_a_hover_to_the_start_point_without_progress_aborts_after_the_time_in_the_tree():
    """A wind aloft stronger than the hover holds: the drone hovers 60 m short of the start
    point, wobbling by 2 m. After start_progress_time (1 min) without coming start_radius closer the
    mission hovers back to the pad and says why; with the check off it waits on."""
    base = make_params()
    limit = base.supervisor.start_progress_time
    assert (limit, base.supervisor.start_radius) == (60.0, 5.0)
    start = start_point(base)
    for progress_time, aborts in ((limit, True), (0.0, False)):
        params = dataclasses.replace(
            base, supervisor=dataclasses.replace(base.supervisor, start_progress_time=progress_time)
        )
        sup, _, t = drive_to(P.HOVER_TO_START, 0, params)
        fields = exit_fields(P.HOVER_TO_START, params)
        phases = []
        for k in range(100):
            short = 60.0 + 2.0 * (k % 2)  # m short of the start point, towards the pad
            fields["position"] = tuple(c * (1.0 - short / norm(start)) for c in start)
            phases.append(sup.update(make_inputs(t + k, **fields)).phase)
        if aborts:
            assert phases[:60] == [P.HOVER_TO_START] * 60  # the first update is progress
            assert phases[60] is P.HOVER_TO_PAD
            assert sup.abort_reason == "no progress to the start point for 60 s (60 m off)"
        else:
            assert set(phases) == {P.HOVER_TO_START} and sup.abort_reason is None


def test_a_slow_approach_to_the_start_point_does_not_abort():
    """Closing in at 0.1 m/s (6 m a minute, more than the 5 m radius within the 1 min) is
    progress: no abort in 10 minutes; the approach then reaches the point and the
    mission goes on."""
    params = make_params()
    sup, _, t = drive_to(P.HOVER_TO_START, 0, params)
    fields = exit_fields(P.HOVER_TO_START, params)
    start = start_point(params)
    for k in range(600):
        short = 64.0 - 0.1 * k
        fields["position"] = tuple(c * (1.0 - short / norm(start)) for c in start)
        assert sup.update(make_inputs(t + k, **fields)).phase is P.HOVER_TO_START
    fields = exit_fields(P.HOVER_TO_START, params)
    assert sup.update(make_inputs(t + 600, **fields)).phase is P.TRANSITION_TO_GENERATION


def test_a_start_radius_set_by_a_ground_tool_is_also_the_no_progress_step():
    """Closing in at 10 m a minute is progress by the default 5 m radius (no abort in 3 min),
    and none by a 20 m radius a ground tool set during the take-off: the mission aborts a
    minute after the last 20 m gained, like the AT_START_POINT gate it reads the tree of the
    phase."""
    base = make_params()
    start_xyz = start_point(base)
    for radius, aborts in ((5.0, False), (20.0, True)):
        sup, _, t = drive_to(P.TAKEOFF, 0, base)
        wider = dataclasses.replace(base.supervisor, start_radius=radius)
        sup.take_params(dataclasses.replace(base, supervisor=wider))
        _, t = fly(sup, t, lambda s: s.phase is P.HOVER_TO_START, base)
        fields = exit_fields(P.HOVER_TO_START, base)
        phases = []
        for k in range(180):
            short = 64.0 - k / 6.0
            fields["position"] = tuple(c * (1.0 - short / norm(start_xyz)) for c in start_xyz)
            phases.append(sup.update(make_inputs(t + k, **fields)).phase)
        assert sup.params.supervisor.start_radius == radius
        if aborts:
            assert P.HOVER_TO_PAD in phases, phases[-1]
            assert sup.abort_reason.startswith("no progress to the start point for 60 s")
        else:
            assert set(phases) == {P.HOVER_TO_START} and sup.abort_reason is None


def test_gate_and_phase_values_are_append_only():
    assert [(p.name, p.value) for p in Phase] == [
        ("IDLE", 0),
        ("TAKEOFF", 1),
        ("HOVER_TO_START", 2),
        ("TRANSITION_TO_GENERATION", 3),
        ("TRACTION", 4),
        ("REENTRY", 5),
        ("TRANSITION_TO_HOVER", 6),
        ("HOVER_TO_PAD", 7),
        ("LANDING", 8),
        ("LANDED", 9),
        ("TRANSITION_TO_TRACTION", 10),
        ("LANDING_GLIDE", 11),
    ]
    assert [g.value for g in ALL_GATES] == [1 << k for k in range(len(ALL_GATES))]
    assert [g.name for g in ALL_GATES][:3] == [
        "ARMED_ON_PAD",
        "WIND_IN_WINDOW",
        "LAND_NOT_REQUESTED",
    ]
    assert [w.value for w in WinchMode] == [0, 1, 2, 3, 4]  # 3: BRAKE, 4: HOLD (failsafe)
    assert DroneRequest.STAY_ON_PAD == 0 and DroneRequest.LANDING_GLIDE == 12
    assert set(DRONE_CONTROLLER) == set(DroneRequest)


def test_strategies_match_the_parameter_choices():
    field = next(f for f in dataclasses.fields(SupervisorParams) if f.name == "strategy")
    assert set(field.metadata["choices"]) == {s.value for s in ReentryStrategy}


def test_phase_log_is_contiguous_and_closed():
    params = make_params(cycles=1)
    sup, outputs = fly_mission(params)
    log = sup.phase_log
    assert log[0].phase is P.IDLE and log[0].start == 0.0
    for a, b in itertools.pairwise(log):
        assert a.end == b.start
        assert a.start <= a.end
    assert log[-1].phase is P.LANDED and log[-1].end is None
    assert sum(1 for o in outputs if o.first_entry) == len(log)


def test_time_must_not_go_backwards():
    sup = Supervisor(make_params())
    sup.update(make_inputs(5.0))
    sup.update(make_inputs(5.0))  # equal times are fine (dt = 0)
    with pytest.raises(ValueError, match="backwards"):
        sup.update(make_inputs(4.0))
    with pytest.raises(ValueError, match="finite"):
        sup.update(make_inputs(math.nan))


def test_deterministic_and_one_step_per_update():
    params = make_params("rotation", cycles=2)
    (a, outs_a), (b, outs_b) = fly_mission(params), fly_mission(params)
    assert outs_a == outs_b
    assert a.phase_log == b.phase_log
    changes = [o for o in outs_a if o.first_entry][1:]
    assert all(len([e for e in o.events if "->" in e]) == 1 for o in changes)
    assert a.period == pytest.approx(1.0 / params.supervisor.rate_hz)


def test_groundstation_imports_neither_sim_nor_firmware():
    root = Path(__file__).resolve().parents[1] / "groundstation"
    for path in root.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] not in ("sim", "firmware_py"), (path.name, name)
