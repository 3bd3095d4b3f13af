"""The hover demo mission, flown by the in-process closed loop:

pad -> vertical take-off to 30 m -> hover to a point 50 m downwind -> transition into free flight ->
one closed circuit at constant altitude -> transition back to hover -> return above the pad ->
vertical landing, with the tether attached and the winch in low force throughout.

The mission is a list of named steps; each starts with a command to the flight software and ends
when its condition holds (or fails the mission at its timeout). Metrics are gathered on the way.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.frames import flight_euler_from_dcm, hover_euler_from_dcm
from awe_core.params import Params
from awe_core.rotor_geometry import RPM_TO_RAD_S
from firmware_py.free_flight import FlightSetpoint
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from tools.closed_loop import ClosedLoop
from tools.run_folder import TimeSeriesLog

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

LOG_COLUMNS = (
    "t",
    "mode",
    "step",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "x_ref",
    "y_ref",
    "z_ref",
    "roll_h",
    "pitch_h",
    "yaw_h",
    "roll_h_ref",
    "pitch_h_ref",
    "yaw_h_ref",
    "heading_f",
    "pitch_f",
    "roll_f",
    "p",
    "q",
    "r",
    "p_ref",
    "q_ref",
    "r_ref",
    "thrust",
    "rotor1_rpm",
    "rotor2_rpm",
    "rotor3_rpm",
    "rotor4_rpm",
    "surface_x",
    "surface_y",
    "surface_z",
    "moment_scale",
    "transition_angle",
    "airspeed",
    "alpha",
    "beta",
    "tether_length",
    "distance",
    "tether_force",
    "reel_speed",
    "winch_torque",
)


@dataclass
class Step:
    name: str
    start: Callable[[ClosedLoop, VehicleState], None]
    done: Callable[[ClosedLoop, VehicleState, float], bool]
    timeout: float


def circuit_waypoints() -> list[np.ndarray]:
    """A circle around the ground station, flown anticlockwise from its upwind point."""
    angles = math.pi + np.arange(CIRCUIT_WAYPOINTS) * 2 * math.pi / CIRCUIT_WAYPOINTS
    return [CIRCUIT_RADIUS * np.array([math.cos(a), math.sin(a)]) for a in angles]


class HoverDemo:
    """Runs the steps, logs every 1/log_rate and keeps the metrics of the summary."""

    def __init__(self, params: Params, progress: bool = True) -> None:
        self.params = params
        self.loop = ClosedLoop(params)
        self.progress = progress
        self.step_index = 0
        self.step_time = 0.0
        self._settled = 0.0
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
        self.steps = self._steps()

    # --- the mission ---------------------------------------------------------------------

    def _reached(self, target: np.ndarray) -> Callable[[ClosedLoop, VehicleState, float], bool]:
        def done(loop: ClosedLoop, s: VehicleState, t: float) -> bool:
            close = math.dist(s.position.tolist(), target.tolist()) < REACHED_DISTANCE
            slow = math.hypot(*s.velocity.tolist()) < REACHED_SPEED
            self._settled = self._settled + loop.fsw.dt if close and slow else 0.0
            return self._settled >= SETTLE_TIME

        return done

    def _steps(self) -> list[Step]:
        fsw = self.loop.fsw
        return [
            Step("on the pad", lambda lp, s: None, lambda lp, s, t: t >= 1.0, 5.0),
            Step(
                "take-off",
                lambda lp, s: fsw.takeoff(s, ALTITUDE),
                self._reached(np.array([0.0, 0.0, ALTITUDE])),
                60.0,
            ),
            Step(
                "hover to the start point",
                lambda lp, s: fsw.goto(s, HOVER_POINT, 0.0),
                self._reached(HOVER_POINT),
                90.0,
            ),
            Step("hold", lambda lp, s: None, lambda lp, s, t: t >= HOLD_TIME, HOLD_TIME + 1),
            Step(
                "transition to free flight",
                self._start_forward,
                lambda lp, s, t: fsw.mode == FlightMode.FREE_FLIGHT,
                30.0,
            ),
            Step(
                "free-flight circuit",
                lambda lp, s: None,
                lambda lp, s, t: self.laps_legs > CIRCUIT_WAYPOINTS,
                240.0,
            ),
            Step(
                "transition to hover",
                self._start_back,
                lambda lp, s, t: fsw.mode == FlightMode.HOVER,
                30.0,
            ),
            Step(
                "return above the pad",
                lambda lp, s: fsw.goto(s, ABOVE_PAD, 0.0),
                self._reached(ABOVE_PAD),
                180.0,
            ),
            Step(
                "hold above the pad",
                lambda lp, s: None,
                lambda lp, s, t: t >= HOLD_TIME,
                HOLD_TIME + 1,
            ),
            Step(
                "landing",
                lambda lp, s: fsw.land(s, ABOVE_PAD),
                lambda lp, s, t: fsw.mode == FlightMode.IDLE,
                120.0,
            ),
        ]

    def _start_forward(self, loop: ClosedLoop, s: VehicleState) -> None:
        self._transition_start_altitude = float(s.position[2])
        setpoint = FlightSetpoint(
            waypoints=circuit_waypoints(),
            altitude=ALTITUDE,
            airspeed=self.params.control.flight_speed,
        )
        loop.fsw.transition_to_flight(s, setpoint)

    def _start_back(self, loop: ClosedLoop, s: VehicleState) -> None:
        self._transition_start_altitude = float(s.position[2])
        loop.fsw.transition_to_hover(s)

    # --- running -------------------------------------------------------------------------

    def run(self, out_dir: Path) -> dict[str, Any]:
        loop = self.loop
        p = self.params
        log_every = max(1, round(p.simulation.physics_rate / p.simulation.log_rate))
        next_log = 0
        with TimeSeriesLog(out_dir / "log.csv", LOG_COLUMNS) as log:
            state = loop.vehicle_state()
            self._begin(0, state)
            while self.step_index < len(self.steps):
                step = self.steps[self.step_index]
                loop.advance()
                state = loop.vehicle_state()
                self.step_time += loop.fsw.dt
                if loop.step_count >= next_log:  # metrics and log at the log rate
                    self._measure(state)
                    log.write(self._row(state))
                    next_log += log_every
                if step.done(loop, state, self.step_time):
                    self._begin(self.step_index + 1, state)
                elif self.step_time > step.timeout:
                    self.failed = f"{step.name}: not done after {step.timeout:.0f} s"
                    break
        return self._summary()

    def _begin(self, index: int, state: VehicleState) -> None:
        self.step_index = index
        self.step_time = 0.0
        self._settled = 0.0
        if index < len(self.steps):
            step = self.steps[index]
            if self.progress:
                print(f"hover-demo: t = {self.loop.t:7.1f} s  {step.name}", file=sys.stderr)
            step.start(self.loop, state)

    def _measure(self, s: VehicleState) -> None:
        loop = self.loop
        tm = loop.telemetry
        name = self.steps[self.step_index].name
        rpm = tm.rotor_speeds / RPM_TO_RAD_S
        if loop.fsw.armed:
            self.min_rpm = min(self.min_rpm, float(rpm.min()))
        self.max_rpm = max(self.max_rpm, float(rpm.max()))
        d = loop.diagnostics()
        if tm.mode in (FlightMode.HOVER, FlightMode.LAND) and not tm.landed:
            slack = d["tether_length"] - d["distance"]
            self.hover_slack = [min(self.hover_slack[0], slack), max(self.hover_slack[1], slack)]
            self.max_hover_tether_force = max(self.max_hover_tether_force, d["tether_force"])
        if name.startswith("hold"):
            self.hold_errors.append(float(np.linalg.norm(s.position - tm.position_ref)))
        if name == "free-flight circuit":
            self.flight_altitude_errors.append(abs(float(s.position[2]) - ALTITUDE))
            wp = tm.waypoint_index
            if wp != self._last_wp:
                self.laps_legs += 1
                self._last_wp = wp
        if name.startswith("transition") and self._transition_start_altitude is not None:
            key = "forward" if "free" in name else "back"
            loss = self._transition_start_altitude - float(s.position[2])
            self.transition_losses[key] = max(self.transition_losses[key], loss)
        if name == "landing" and self.touchdown_speed is None and d["ground_normal"] > 0.0:
            self.touchdown_speed = float(-s.velocity[2])

    def _row(self, s: VehicleState) -> list[float]:
        loop = self.loop
        tm = loop.telemetry
        d = loop.diagnostics()
        return [
            loop.t,
            int(tm.mode),
            self.step_index,
            *s.position,
            *s.velocity,
            *tm.position_ref,
            *hover_euler_from_dcm(s.H),
            *tm.angles_ref,
            *flight_euler_from_dcm(s.H),
            *s.rates,
            *tm.rate_ref,
            tm.thrust,
            *(tm.rotor_speeds / RPM_TO_RAD_S),
            *tm.surfaces,
            tm.moment_scale,
            tm.transition_angle,
            d["airspeed"],
            d["alpha"],
            d["beta"],
            d["tether_length"],
            d["distance"],
            d["tether_force"],
            d["reel_speed"],
            d["winch_torque"],
        ]

    def _summary(self) -> dict[str, Any]:
        loop = self.loop
        final = loop.vehicle_state()
        landed = self.failed is None and loop.fsw.mode == FlightMode.IDLE and loop.fsw.landed
        return {
            "job": "hover-demo",
            "completed": self.failed is None,
            "failure": self.failed,
            "landed": landed,
            "touchdown_speed_mps": self.touchdown_speed,
            "touchdown_distance_m": float(np.linalg.norm(final.position[:2] - ABOVE_PAD[:2])),
            "max_hover_error_m": max(self.hold_errors, default=math.nan),
            "max_flight_altitude_error_m": max(self.flight_altitude_errors, default=math.nan),
            "transition_forward_altitude_loss_m": self.transition_losses["forward"],
            "transition_back_altitude_loss_m": self.transition_losses["back"],
            "min_rotor_rpm": self.min_rpm,
            "max_rotor_rpm": self.max_rpm,
            "hover_tether_slack_m": self.hover_slack,
            "max_hover_tether_force_n": self.max_hover_tether_force,
            "duration_s": loop.t,
            "wind_mps": self.params.wind.speed,
        }


def run_hover_demo(params: Params, out_dir: Path, progress: bool = True) -> dict[str, Any]:
    """Fly the demo, write the log and the plots into out_dir, return the summary."""
    from tools.plots import plot_flight

    demo = HoverDemo(params, progress=progress)
    summary = demo.run(out_dir)
    plot_flight(out_dir / "log.csv", out_dir)
    return summary
