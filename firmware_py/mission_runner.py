"""Mission mode: flies the uploaded mission item by item from the current one, through the
commander's own requests (take-off, hover to a point, land, return) and, for the power-generation
item, the :class:`~firmware_py.generation.GenerationControl`. Pure: stepped with the state, it
answers MAV_RESULTs and says which items it reached; the link sends MISSION_ITEM_REACHED.

- Mission mode (DO_SET_MODE / SET_MODE AUTO.MISSION 4.4, or MAV_CMD_MISSION_START whose param1 is
  the first item) is refused without a mission, in forward flight, and on the ground unless the
  current item is a take-off or a power generation. Disarmed on the pad it is accepted and the
  mission starts on arming, as PX4 does (QGroundControl's "start mission" arms, then asks).
- Another mode or flight request (Hold, Land, Return, Takeoff, ...) leaves Mission mode: the mission
  pauses at its current item, and Mission mode again resumes it (a finished one starts over).
- An item is reached: take-off and waypoint when within the acceptance radius and slow, after the
  waypoint's hold time; land and return on touchdown; the generation when ``running`` goes False
  after the start was accepted. An item that cannot start (the commander or the generation refuses
  it) pauses the mission with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from firmware_py.commander import RETURN_RADIUS, RETURN_SPEED, Answer, Commander
from firmware_py.generation import AWE_START_GENERATION, GenerationControl
from firmware_py.mission_items import MissionItem, strategy_of
from firmware_py.mission_protocol import MissionPlan
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from links.ground import PX4_MISSION

#: A take-off or waypoint is reached within this distance [m] and below this speed [m/s] (the
#: commander's for the point above the pad), unless the waypoint gives its own radius.
ACCEPTANCE_RADIUS = RETURN_RADIUS
ACCEPTANCE_SPEED = RETURN_SPEED
#: Requests that do not leave Mission mode (arming, and the mission's own).
_MISSION_NEUTRAL = (
    mavlink.MAV_CMD_MISSION_START,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
)
_STARTS_ON_GROUND = (mavlink.MAV_CMD_NAV_TAKEOFF, AWE_START_GENERATION)
_LANDS = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
#: Items the commander flies to a point: a disarm on the way pauses the mission. (Landings and the
#: generation, which ends on the pad, disarm on touchdown before they are reached.)
_FLOWN = (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_WAYPOINT)

Said = tuple[str, int]  # STATUSTEXT text, MAV_SEVERITY


def leaves_mission(command: int, p: tuple[float, ...]) -> bool:
    """Whether an accepted commander request (COMMAND_LONG) ends Mission mode."""
    if command in _MISSION_NEUTRAL:
        return False
    if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
        return p[0] != 1  # arming starts a waiting mission; disarming ends it
    if command == mavlink.MAV_CMD_DO_SET_MODE:
        return (int(p[1]), int(p[2])) != PX4_MISSION
    return True


@dataclass
class RunnerOutput:
    reached: list[int] = field(default_factory=list)  # items reached this step, in order
    said: list[Said] = field(default_factory=list)


class MissionRunner:
    def __init__(self, commander: Commander, plan: MissionPlan,
                 generation: GenerationControl | None = None) -> None:  # fmt: skip
        self.commander = commander
        self.fsw = commander.fsw
        self.plan = plan
        self.generation = generation
        self._executing: int | None = None  # the item begun (None: begin the current one)
        self._target: np.ndarray | None = None  # take-off / waypoint / landing point, F [m]
        self._hold_until: float | None = None  # s of the state's time
        self._landing = False  # land item: descending (after the approach to its point)
        self._out = RunnerOutput()

    @property
    def active(self) -> bool:
        return self.plan.mode_active

    # --- requests -----------------------------------------------------------------------------

    def start(self, state: VehicleState, first: int | None = None) -> Answer:
        """Mission mode (``first``: begin at this item, as MAV_CMD_MISSION_START's param1)."""
        plan, fsw = self.plan, self.fsw
        if not plan.items:
            return _denied("Mission refused: no mission uploaded")
        if self.generation is None and any(i.command == AWE_START_GENERATION for i in plan.items):
            return _denied("Mission refused: power generation not available")
        if first is not None and not 0 <= first < len(plan.items):
            return _denied(f"Mission refused: no item {first}")
        if plan.mode_active and first is None:
            return mavlink.MAV_RESULT_ACCEPTED, None
        current = first if first is not None else (0 if plan.complete else plan.current)
        if fsw.landed:
            if plan.items[current].command not in _STARTS_ON_GROUND:
                return _denied(f"Mission refused: on the ground, item {current} is no take-off")
        elif fsw.mode not in (FlightMode.HOVER, FlightMode.LAND):
            return _denied("Mission: only while hovering or on the pad")
        plan.current = current
        plan.complete = False
        plan.mode_active = True
        self._executing = None
        self.commander.returning = False  # the mission takes over from a return or a take-off
        self.commander.pending_takeoff = None
        if not fsw.armed:
            return mavlink.MAV_RESULT_ACCEPTED, "Mission: starts when armed"
        return mavlink.MAV_RESULT_ACCEPTED, f"Mission started at item {current}"

    def leave(self) -> None:
        """Another mode was asked for: pause at the current item."""
        self.plan.mode_active = False
        self._executing = None

    # --- every step -----------------------------------------------------------------------------

    def step(self, state: VehicleState) -> RunnerOutput:
        """Begin, watch and complete the current item; returns the items reached and messages."""
        out = self._out = RunnerOutput()
        plan = self.plan
        if not plan.mode_active:
            return out
        if self._executing is not None and self._executing != plan.current:
            self._executing = None  # the current item was set: fly that one now
        if self._executing is None:
            if self.fsw.armed or plan.items[plan.current].command in _LANDS:
                self._begin(state)
            return out  # else it waits for arming
        item = plan.items[self._executing]
        if self._reached(item, state):
            self._advance()
        elif not self.fsw.armed and item.command in _FLOWN:
            self._pause("Mission paused: disarmed")
        return out

    def _begin(self, state: VehicleState) -> None:
        plan = self.plan
        seq = plan.current
        item = plan.items[seq]
        self._target, self._hold_until, self._landing = None, None, False
        result, text = self._start_item(item, state)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            self._pause(f"Mission item {seq}: {text}")
            return
        self._executing = seq
        plan.started = True

    def _start_item(self, item: MissionItem, state: VehicleState) -> Answer:
        cmd, fsw = item.command, self.fsw
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            x, y, _ = state.position.tolist()
            self._target = np.array([x, y, item.height()])
            if fsw.landed:
                return self.commander.takeoff(state, item.height())
            return self._hover_to(state, self._target, math.nan)
        if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
            self._target = np.array([*item.position(), item.height()])
            return self._hover_to(state, self._target, item.param4)
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            if fsw.landed:
                return mavlink.MAV_RESULT_ACCEPTED, None  # already down: reached at once
            if item.has_point():  # fly above the point first, then land straight down
                self._target = np.array([*item.position(), float(state.position[2])])
                return self._hover_to(state, self._target, math.nan)
            self._landing = True
            return self.commander.land(state)
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if fsw.landed:
                return mavlink.MAV_RESULT_ACCEPTED, None
            return self.commander.return_to_launch(state)
        # power generation (the only other item check_item lets in)
        if self.generation is None:
            return _denied("power generation not available")
        cycles = int(item.param1)
        return self.generation.start(cycles, strategy_of(item))

    def _hover_to(self, state: VehicleState, target: np.ndarray, yaw_deg: float) -> Answer:
        fsw = self.fsw
        if fsw.landed or fsw.mode not in (FlightMode.HOVER, FlightMode.LAND):
            return _denied("only while hovering")
        # NaN: keep the heading; else the NED heading [deg] as the yaw of x_B about z_F (up)
        yaw = float(fsw.setpoint.yaw) if math.isnan(yaw_deg) else -math.radians(yaw_deg)
        fsw.goto(state, target, yaw)
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _reached(self, item: MissionItem, state: VehicleState) -> bool:
        cmd = item.command
        if cmd == AWE_START_GENERATION:
            return self.generation is not None and not self.generation.running
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.fsw.landed
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            if self._landing or self._target is None:
                return self.fsw.landed
            if self._at(self._target, state, ACCEPTANCE_RADIUS, horizontal=True):
                self._landing = True
                result, text = self.commander.land(state)
                if result != mavlink.MAV_RESULT_ACCEPTED:
                    self._pause(f"Mission item {self.plan.current}: {text}")
            return False
        # take-off, waypoint
        assert self._target is not None
        radius = item.param2 if cmd == mavlink.MAV_CMD_NAV_WAYPOINT and item.param2 > 0 else None
        if self._hold_until is None:
            if not self._at(self._target, state, radius or ACCEPTANCE_RADIUS):
                return False
            hold = item.param1 if cmd == mavlink.MAV_CMD_NAV_WAYPOINT else 0.0
            self._hold_until = state.t + hold
        return state.t >= self._hold_until

    def _at(self, target: np.ndarray, state: VehicleState, radius: float,
            horizontal: bool = False) -> bool:  # fmt: skip
        d = state.position - target
        distance = math.hypot(d[0], d[1]) if horizontal else math.hypot(*d.tolist())
        return distance < radius and state.ground_speed < ACCEPTANCE_SPEED

    def _advance(self) -> None:
        plan = self.plan
        seq = plan.current
        self._out.reached.append(seq)
        self._executing = None
        if seq + 1 < len(plan.items):
            plan.current = seq + 1
            return
        plan.complete = True
        plan.mode_active = False
        self._out.said.append(("Mission complete", mavlink.MAV_SEVERITY_INFO))

    def _pause(self, text: str) -> None:
        self.leave()
        self._out.said.append((text, mavlink.MAV_SEVERITY_WARNING))


def _denied(text: str) -> Answer:
    return mavlink.MAV_RESULT_DENIED, text
