"""Mission mode on synthetic states: the commander and flight software are real (not stepped), the
vehicle is put where it was sent, and the power generation is a fake. Items are reached in order,
and each refusal says why."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from firmware_py.commander import Commander
from firmware_py.flight_software import FlightSoftware
from firmware_py.generation import AWE_START_GENERATION
from firmware_py.mission_items import MissionItem
from firmware_py.mission_protocol import MissionPlan
from firmware_py.mission_runner import MissionRunner, leaves_mission
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from links.hil import lat_lon_of, position_of

PARAMS = load_params()
OK, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
NAN = math.nan


class FakeGeneration:
    """Accepts a start (or refuses with ``refusal``) and runs until the test ends it."""

    def __init__(self, refusal: str | None = None) -> None:
        self.running = False
        self.refusal = refusal
        self.started: list[tuple[int | None, str | None]] = []

    def start(self, cycles, strategy):
        if self.refusal:
            return DENIED, self.refusal
        self.started.append((cycles, strategy))
        self.running = True
        return OK, "Generation started"

    def stop(self):
        self.running = False
        return OK, None


def state(position, t: float = 0.0) -> VehicleState:
    return VehicleState(
        t=t,
        position=np.array(position, dtype=float),
        velocity=np.zeros(3),
        acceleration=np.zeros(3),
        H=np.eye(3),
        rates=np.zeros(3),
        air_velocity=np.zeros(3),
    )


def takeoff(height: float = 10.0) -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_NAV_TAKEOFF, REL, 0, 0, 0, NAN, 0, 0, height)


def waypoint(x: float, y: float, height: float, hold: float = 0.0) -> MissionItem:
    lat, lon = lat_lon_of(x, y)
    return MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, REL, hold, 0, 0, NAN, lat, lon, height)


def point(x: float, y: float, height: float) -> list[float]:
    """(x, y, height) as a waypoint carries it: latitude and longitude in 1e-7 deg."""
    return [*position_of(*lat_lon_of(x, y)), height]


def generation(cycles: int = 3, strategy: int = 1) -> MissionItem:
    frame = mavlink.MAV_FRAME_MISSION
    return MissionItem(AWE_START_GENERATION, frame, cycles, strategy, 0, 0, 0, 0, 0.0)


def land() -> MissionItem:
    return MissionItem(mavlink.MAV_CMD_NAV_LAND, REL, 0, 0, 0, NAN, 0, 0, 0.0)


class Vehicle:
    """Commander, flight software and runner; ``at`` puts the vehicle somewhere at rest."""

    def __init__(self, items, generation=None) -> None:
        self.fsw = FlightSoftware(PARAMS)
        self.commander = Commander(PARAMS, self.fsw)
        self.plan = MissionPlan()
        self.plan.replace(tuple(items))
        self.runner = MissionRunner(self.commander, self.plan, generation)
        self.commander.mission = self.runner
        self.reached: list[int] = []
        self.said: list[str] = []
        self.s = state(self.fsw.pad)

    def at(self, position, t: float | None = None) -> None:
        self.s = state(position, self.s.t if t is None else t)
        self.fsw.landed = position[2] < 0.5

    def step(self) -> None:
        out = self.runner.step(self.s)
        self.reached += out.reached
        self.said += [text for text, _ in out.said]

    def mode(self, main: int, sub: int):
        return self.commander.command(
            mavlink.MAV_CMD_DO_SET_MODE, (1, main, sub, 0, 0, 0, 0), self.s
        )


def test_takeoff_waypoint_generation_land_are_flown_and_reached_in_order():
    gen = FakeGeneration()
    v = Vehicle([takeoff(10.0), waypoint(0.0, -5.0, 10.0, hold=2.0), generation(3, 1), land()], gen)
    # Mission mode on the pad, disarmed: accepted, starts when armed (as PX4)
    result, text = v.mode(4, 4)
    assert result == OK and "armed" in text and v.runner.active
    v.step()
    assert v.fsw.mode == FlightMode.IDLE and v.reached == []
    assert v.commander.arm(v.s)[0] == OK
    v.step()  # take-off begun: climbing above the pad
    assert v.fsw.mode == FlightMode.HOVER and v.fsw.setpoint.position[2] == 10.0
    v.at((0.0, 0.0, 5.0))
    v.step()
    assert v.reached == []  # still climbing
    v.at((0.0, 0.0, 9.5))
    v.step()
    assert v.reached == [0] and v.plan.current == 1
    v.step()  # the waypoint: 5 m east, held 2 s
    assert v.fsw.setpoint.position.tolist() == point(0.0, -5.0, 10.0)
    v.at((0.1, -5.0, 10.0), t=20.0)
    v.step()
    v.at((0.1, -5.0, 10.0), t=21.9)
    v.step()
    assert v.reached == [0]  # holding
    v.at((0.1, -5.0, 10.0), t=22.0)
    v.step()
    assert v.reached == [0, 1]
    v.step()  # the generation: the strategy index names the parameter's value
    assert gen.started == [(3, "rotation")]
    v.at((0.0, 0.0, 0.1))  # the supervisor flies the cycles and lands on the pad (disarmed)
    v.fsw.disarm()
    v.step()
    assert v.reached == [0, 1] and v.runner.active  # a disarm is no pause while it runs
    gen.running = False
    v.step()
    assert v.reached == [0, 1, 2]
    v.step()  # land: already down
    v.step()
    assert v.reached == [0, 1, 2, 3] and v.plan.complete and not v.runner.active
    assert v.said[-1] == "Mission complete"


def test_a_land_item_lands_where_it_is_and_is_reached_on_touchdown():
    v = Vehicle([takeoff(10.0), land()])
    v.commander.arm(v.s)
    assert v.mode(4, 4)[0] == OK
    v.step()
    v.at((0.3, 0.2, 10.0))
    v.step()
    v.step()
    assert v.fsw.mode == FlightMode.LAND and v.reached == [0]
    v.at((0.3, 0.2, 0.1))
    v.fsw.disarm()  # touchdown
    v.step()
    assert v.reached == [0, 1] and v.plan.complete


def test_mission_start_begins_at_its_first_item_and_set_current_jumps():
    v = Vehicle([takeoff(10.0), waypoint(0, 0, 10.0), waypoint(5.0, 0, 12.0), land()])
    v.commander.arm(v.s)
    v.at((0.0, 0.0, 10.0))
    v.fsw.goto(v.s, v.s.position, 0.0)  # hovering
    start = (2, 0, NAN, NAN, NAN, NAN, NAN)
    assert v.commander.command(mavlink.MAV_CMD_MISSION_START, start, v.s)[0] == OK
    v.step()
    assert v.plan.current == 2 and v.fsw.setpoint.position.tolist() == point(5.0, 0.0, 12.0)
    v.plan.current = 1  # MISSION_SET_CURRENT while flying: that item at once
    v.step()
    v.step()
    assert v.fsw.setpoint.position.tolist() == point(0.0, 0.0, 10.0)


def test_another_mode_pauses_the_mission_and_mission_mode_resumes_it():
    v = Vehicle([takeoff(10.0), waypoint(5.0, 0.0, 10.0), land()])
    v.commander.arm(v.s)
    v.mode(4, 4)
    v.step()
    v.at((0.0, 0.0, 10.0))
    v.step()
    v.step()
    assert v.plan.current == 1
    v.at((2.0, 0.0, 10.0))  # on the way to the waypoint
    # Hold is accepted by the commander; the link then leaves Mission mode
    assert v.mode(4, 3)[0] == OK and leaves_mission(mavlink.MAV_CMD_DO_SET_MODE, (1, 4, 3))
    v.runner.leave()
    v.step()
    assert v.plan.state == mavlink.MISSION_STATE_PAUSED
    assert v.fsw.setpoint.position.tolist() == [2.0, 0.0, 10.0]  # held where it was
    assert v.mode(4, 4)[0] == OK
    v.step()
    assert v.plan.current == 1 and v.fsw.setpoint.position.tolist() == point(5.0, 0.0, 10.0)


def test_what_leaves_mission_mode():
    p = (1.0, 4.0, 4.0, 0, 0, 0, 0)
    assert not leaves_mission(mavlink.MAV_CMD_DO_SET_MODE, p)
    assert not leaves_mission(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, *p[1:]))
    assert not leaves_mission(mavlink.MAV_CMD_MISSION_START, p)
    for cmd in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH):
        assert leaves_mission(cmd, p)
    assert leaves_mission(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, *p[1:]))


def test_mission_mode_refusals_say_why():
    v = Vehicle([])
    result, text = v.mode(4, 4)
    assert result == DENIED and "no mission" in text
    v = Vehicle([takeoff(), generation(), land()], generation=None)
    result, text = v.mode(4, 4)
    assert result == DENIED and "generation" in text
    v = Vehicle([waypoint(5.0, 0.0, 10.0), land()])
    result, text = v.mode(4, 4)
    assert result == DENIED and "take-off" in text  # on the ground: must start with one
    v = Vehicle([takeoff(), land()])
    v.commander.arm(v.s)
    v.at((50.0, 0.0, 40.0))
    v.fsw.mode = FlightMode.FREE_FLIGHT
    result, text = v.mode(4, 4)
    assert result == DENIED and "hovering" in text
    # without a mission runner the commander refuses Mission mode too
    fsw = FlightSoftware(PARAMS)
    result, text = Commander(PARAMS, fsw).set_mode(4, 4, state(fsw.pad))
    assert result == DENIED and "not offered" in text


def test_an_item_that_cannot_start_pauses_the_mission_with_the_reason():
    gen = FakeGeneration(refusal="Generation refused: wind below cut-in")
    v = Vehicle([takeoff(10.0), generation(), land()], gen)
    v.commander.arm(v.s)
    v.mode(4, 4)
    v.step()
    v.at((0.0, 0.0, 10.0))
    v.step()
    v.step()
    assert v.reached == [0] and not v.runner.active and v.plan.current == 1
    assert "cut-in" in v.said[-1]


def test_a_disarm_on_the_way_pauses_the_mission():
    v = Vehicle([takeoff(10.0), waypoint(5.0, 0.0, 10.0)])
    v.commander.arm(v.s)
    v.mode(4, 4)
    v.step()
    v.at((0.0, 0.0, 4.0))
    v.commander.disarm(force=True)
    v.step()
    assert not v.runner.active and v.said[-1] == "Mission paused: disarmed"


def test_a_finished_mission_starts_over():
    v = Vehicle([takeoff(10.0), land()])
    v.plan.current, v.plan.complete = 1, True
    v.commander.arm(v.s)
    assert v.mode(4, 4)[0] == OK and v.plan.current == 0 and not v.plan.complete
