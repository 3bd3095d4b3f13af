"""The hover demo mission:

pad -> vertical take-off to 30 m -> hover to a point 50 m downwind -> transition into free flight ->
one closed circuit at constant altitude -> transition back to hover -> return above the pad ->
vertical landing, with the tether attached and the winch in low force throughout.

The mission is a list of named steps; each starts with commands to the drone and ends when its
condition on the telemetry holds (or fails the mission at its timeout). Metrics are gathered on the
way, from the telemetry and the simulator's ground truth.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from awe_core.params import Params
from firmware_py.modes import FlightMode
from groundstation.supervisor import WinchMode
from links.ground import Action, DroneCommand
from tools.missions.mission import MissionInputs, MissionOutput, forward_drone_state

ALTITUDE = 30.0
HOVER_POINT = np.array([50.0, 0.0, ALTITUDE])
ABOVE_PAD = np.array([0.0, 0.0, ALTITUDE])
CIRCUIT_RADIUS = 150.0
CIRCUIT_WAYPOINTS = 8
#: A hover point is reached within this distance [m] and below this speed [m/s], held this long [s].
REACHED_DISTANCE = 1.0
REACHED_SPEED = 0.5
SETTLE_TIME = 3.0
HOLD_TIME = 10.0


@dataclass
class Step:
    name: str
    start: Callable[[MissionInputs], list[DroneCommand]]
    done: Callable[[MissionInputs, float], bool]
    timeout: float


class HoverDemo:
    """Runs the steps and keeps the metrics of the summary (from the telemetry and the truth)."""

    name = "hover-demo"

    def __init__(self, params: Params, progress: bool = True) -> None:
        self.params = params
        self.progress = progress
        self.dt = 1.0 / params.supervisor.rate_hz
        self.t = 0.0
        self.step_index = -1
        self.step_time = 0.0
        self._settled = 0.0
        self.done = False
        self.hold_target: np.ndarray | None = None
        self.hold_errors: list[float] = []
        self.flight_altitude_errors: list[float] = []
        self.transition_losses = {"forward": 0.0, "back": 0.0}
        self._transition_start_altitude: float | None = None
        self.min_rpm = math.inf
        self.max_rpm = 0.0
        self.hover_slack = [math.inf, -math.inf]
        self.max_hover_tether_force = 0.0
        self.touchdown_speed: float | None = None
        self.laps_legs = 0
        self._last_wp = 0
        self.failed: str | None = None
        self.final: MissionInputs | None = None
        self.steps = self._steps()

    # --- the mission ---------------------------------------------------------------------

    def _reached(self, target: np.ndarray) -> Callable[[MissionInputs, float], bool]:
        def done(inputs: MissionInputs, t: float) -> bool:
            d = inputs.drone
            close = math.dist(d.position, target.tolist()) < REACHED_DISTANCE
            slow = math.hypot(*d.velocity) < REACHED_SPEED
            self._settled = self._settled + self.dt if close and slow else 0.0
            return self._settled >= SETTLE_TIME

        return done

    def _mode_is(self, mode: FlightMode) -> Callable[[MissionInputs, float], bool]:
        return lambda inputs, t: inputs.drone.mode == mode

    def _steps(self) -> list[Step]:
        def none(inputs: MissionInputs) -> list[DroneCommand]:
            return []

        def goto(target: np.ndarray) -> Callable[[MissionInputs], list[DroneCommand]]:
            return lambda inputs: [DroneCommand.make(Action.HOVER_TO, *target.tolist(), 0.0)]

        def hold(target: np.ndarray) -> Callable[[MissionInputs], list[DroneCommand]]:
            def start(inputs: MissionInputs) -> list[DroneCommand]:
                self.hold_target = target
                return []

            return start

        def elapsed(duration: float) -> Callable[[MissionInputs, float], bool]:
            return lambda inputs, t: t >= duration

        return [
            Step("on the pad", none, elapsed(1.0), 5.0),
            Step(
                "take-off",
                lambda inputs: [DroneCommand.make(Action.TAKEOFF, ALTITUDE)],
                self._reached(np.array([0.0, 0.0, ALTITUDE])),
                60.0,
            ),
            Step("hover to the start point", goto(HOVER_POINT), self._reached(HOVER_POINT), 90.0),
            Step("hold", hold(HOVER_POINT), elapsed(HOLD_TIME), HOLD_TIME + 1),
            Step(
                "transition to free flight",
                self._start_forward,
                self._mode_is(FlightMode.FREE_FLIGHT),
                30.0,
            ),
            Step(
                "free-flight circuit",
                none,
                lambda inputs, t: self.laps_legs > CIRCUIT_WAYPOINTS,
                240.0,
            ),
            Step(
                "transition to hover",
                self._start_back,
                self._mode_is(FlightMode.HOVER),
                30.0,
            ),
            Step("return above the pad", goto(ABOVE_PAD), self._reached(ABOVE_PAD), 180.0),
            Step("hold above the pad", hold(ABOVE_PAD), elapsed(HOLD_TIME), HOLD_TIME + 1),
            Step(
                "landing",
                lambda inputs: [DroneCommand.make(Action.LAND, *ABOVE_PAD[:2].tolist())],
                self._mode_is(FlightMode.IDLE),
                120.0,
            ),
        ]

    def _start_forward(self, inputs: MissionInputs) -> list[DroneCommand]:
        self._transition_start_altitude = float(inputs.truth.position[2])
        return [
            DroneCommand.make(
                Action.TRANSITION_TO_FLIGHT,
                CIRCUIT_RADIUS,
                CIRCUIT_WAYPOINTS,
                ALTITUDE,
                self.params.control.flight_speed,
            )
        ]

    def _start_back(self, inputs: MissionInputs) -> list[DroneCommand]:
        self._transition_start_altitude = float(inputs.truth.position[2])
        return [DroneCommand.make(Action.TRANSITION_TO_HOVER)]

    # --- one tick --------------------------------------------------------------------------

    def update(self, inputs: MissionInputs) -> MissionOutput:
        self.t = inputs.t
        self.final = inputs
        out = MissionOutput(
            winch=forward_drone_state(inputs.drone.time_usec, WinchMode.LOW_FORCE, inputs.drone)
        )
        if self.done:
            return out
        if self.step_index < 0:  # the operator arms the drone on the pad
            out.commands = [DroneCommand.make(Action.ARM), *self._begin(0, inputs)]
            return out
        self.step_time += self.dt
        self._measure(inputs)
        step = self.steps[self.step_index]
        if step.done(inputs, self.step_time):
            out.commands = self._begin(self.step_index + 1, inputs)
            if not self.done:
                out.events.append(f"Step: {self.steps[self.step_index].name}")
        elif self.step_time > step.timeout:
            self.failed = f"{step.name}: not done after {step.timeout:.0f} s"
            self.done = True
            out.events.append(f"Failed: {step.name} timed out")
        return out

    def _begin(self, index: int, inputs: MissionInputs) -> list[DroneCommand]:
        self.step_index = index
        self.step_time = 0.0
        self._settled = 0.0
        self.hold_target = None
        if index >= len(self.steps):
            self.done = True
            return []
        step = self.steps[index]
        if self.progress:
            print(f"hover-demo: t = {inputs.t:7.1f} s  {step.name}", file=sys.stderr)
        return step.start(inputs)

    def _measure(self, inputs: MissionInputs) -> None:
        d, truth = inputs.drone, inputs.truth
        name = self.steps[self.step_index].name
        rpm = truth.rotor_rpm
        if d.armed:
            self.min_rpm = min(self.min_rpm, float(rpm.min()))
        self.max_rpm = max(self.max_rpm, float(rpm.max()))
        diag = truth.d
        position = truth.position
        if d.mode in (FlightMode.HOVER, FlightMode.LAND) and not d.landed:
            slack = diag["tether_length"] - diag["distance"]
            self.hover_slack = [min(self.hover_slack[0], slack), max(self.hover_slack[1], slack)]
            self.max_hover_tether_force = max(self.max_hover_tether_force, diag["tether_force"])
        if self.hold_target is not None:
            self.hold_errors.append(float(np.linalg.norm(position - self.hold_target)))
        if name == "free-flight circuit":
            self.flight_altitude_errors.append(abs(float(position[2]) - ALTITUDE))
            if d.waypoint_index != self._last_wp:
                self.laps_legs += 1
                self._last_wp = d.waypoint_index
        if name.startswith("transition") and self._transition_start_altitude is not None:
            key = "forward" if "free" in name else "back"
            loss = self._transition_start_altitude - float(position[2])
            self.transition_losses[key] = max(self.transition_losses[key], loss)
        if name == "landing" and self.touchdown_speed is None and diag["ground_normal"] > 0.0:
            self.touchdown_speed = float(-truth.velocity[2])

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """No supervisor to judge the wind: nothing to do."""

    def log_row(self) -> list[float]:
        wind = math.nan if self.final is None else self.final.wind_speed
        return [
            self.t,
            float(self.step_index),
            0.0,
            0.0,
            float(WinchMode.LOW_FORCE),
            wind,
            math.nan,
        ]

    def summary(self) -> dict[str, Any]:
        final = self.final
        drone = None if final is None else final.drone
        completed = self.failed is None and self.step_index >= len(self.steps)
        landed = completed and drone is not None and drone.mode == FlightMode.IDLE and drone.landed
        position = np.zeros(3) if final is None else final.truth.position
        return {
            "job": self.name,
            "completed": completed,
            "failure": self.failed if self.failed or completed else "stopped before the end",
            "landed": landed,
            "touchdown_speed_mps": self.touchdown_speed,
            "touchdown_distance_m": float(np.linalg.norm(position[:2] - ABOVE_PAD[:2])),
            "max_hover_error_m": max(self.hold_errors, default=math.nan),
            "max_flight_altitude_error_m": max(self.flight_altitude_errors, default=math.nan),
            "transition_forward_altitude_loss_m": self.transition_losses["forward"],
            "transition_back_altitude_loss_m": self.transition_losses["back"],
            "min_rotor_rpm": self.min_rpm,
            "max_rotor_rpm": self.max_rpm,
            "hover_tether_slack_m": self.hover_slack,
            "max_hover_tether_force_n": self.max_hover_tether_force,
            "duration_s": self.t,
            "wind_mps": self.params.wind.speed,
        }
