"""Pumping mission (experimental): the supervisor drives the flight software and the winch station
in the in-process closed loop, as the multi-process stack will over MAVLink and Zenoh.

What is wired: take-off, hover to the start point, tethered transition, taut-tether traction with
the generation law, taut-tether reentry (rotation and climb-descend strategies are flown as
taut-tether flight with the winch reeling in at the reentry speed), the next cycle, and the ending
through transition to hover, return and landing. Not wired yet: the free-flight reentry and the
landing glide (the mission stops with a failure naming the missing piece). The taut-tether flight
itself does not yet hold a figure of eight (docs/control.md), so this mission is not the default.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from awe_core.params import Params
from firmware_py.free_flight import FlightSetpoint
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from groundstation.supervisor import (
    DroneRequest,
    Phase,
    Supervisor,
    SupervisorInputs,
    SupervisorOutput,
    gate_names,
)
from tools.closed_loop import ClosedLoop
from tools.run_folder import TimeSeriesLog

LOG_COLUMNS = (
    "t",
    "phase",
    "gates",
    "cycle",
    "mode",
    "winch_mode",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "airspeed",
    "alpha",
    "beta",
    "elevation",
    "azimuth",
    "nu",
    "nu_ref",
    "tether_length",
    "tether_force",
    "reel_speed",
    "winch_torque",
    "winch_power",
    "rotor_power",
)

#: Drone requests this mission cannot fly yet.
NOT_WIRED = {
    DroneRequest.REENTRY_FREE_FLIGHT: "free-flight reentry",
    DroneRequest.LANDING_GLIDE: "landing glide",
}


class PumpingMission:
    def __init__(self, params: Params, progress: bool = True) -> None:
        self.params = params
        self.loop = ClosedLoop(params)
        self.supervisor = Supervisor(params)
        self.progress = progress
        self.period = max(1, round(params.control.rate_hz / params.supervisor.rate_hz))
        self.failure: str | None = None
        self.output: SupervisorOutput | None = None
        self.energy = {"TRACTION": [], "REENTRY": []}  # per cycle, at the winch [J]
        self.rotor_energy = {"TRACTION": [], "REENTRY": []}  # per cycle, rotor shaft [J]
        self.durations = {"TRACTION": [], "REENTRY": []}  # per cycle [s]
        self.max_tether_force = 0.0
        self.touchdown_speed: float | None = None

    def _inputs(self, s: VehicleState) -> SupervisorInputs:
        fsw = self.loop.fsw
        d = self.loop.diagnostics()
        return SupervisorInputs(
            t=self.loop.t,
            position=tuple(s.position.tolist()),
            velocity=tuple(s.velocity.tolist()),
            airspeed=s.airspeed,
            armed=fsw.armed,
            landed=fsw.landed,
            hovering=fsw.mode in (FlightMode.HOVER, FlightMode.LAND),
            in_tethered_flight=fsw.mode == FlightMode.TETHERED,
            tether_length=d["tether_length"],
            tether_force=d["tether_force"],
            reel_speed=d["reel_speed"],
            wind_speed=self.params.wind.speed,
        )

    def _apply(self, out: SupervisorOutput, s: VehicleState) -> None:
        fsw = self.loop.fsw
        self.loop.winch.set_mode(out.winch_mode)
        if not out.first_entry:
            return
        request = out.drone_request
        if request in NOT_WIRED:
            self.failure = f"{out.phase.name}: {NOT_WIRED[request]} is not wired yet"
            return
        target = None if out.target is None else list(out.target)
        if request == DroneRequest.TAKEOFF:
            fsw.takeoff(s, target[2])
        elif request in (DroneRequest.HOVER_TO, DroneRequest.HOVER_TO_PAD):
            # the upper wing faces the opposite way of the crosswind dash (+ azimuth)
            yaw = math.atan2(target[1], target[0]) - math.pi / 2 if target[0] > 1 else 0.0
            fsw.goto(s, target, yaw)
        elif request == DroneRequest.TRANSITION_TO_TETHERED:
            fsw.transition_to_flight(s, FlightSetpoint(), tethered=True)
        elif request in (
            DroneRequest.TETHERED_TRACTION,
            DroneRequest.REENTRY_ROTATION,
            DroneRequest.REENTRY_CLIMB_DESCEND,
            DroneRequest.FREE_FLIGHT_TO_TETHERED,
        ):
            # a tethered transition still under way ends in taut-tether flight by itself
            if fsw.mode not in (FlightMode.TETHERED, FlightMode.TRANSITION_FORWARD):
                fsw.fly_tethered(s)
        elif request == DroneRequest.TRANSITION_TO_HOVER:
            fsw.transition_to_hover(s)
        elif request == DroneRequest.LAND:
            fsw.land(s, target)

    def run(self, out_dir: Path, max_time: float = 900.0) -> dict[str, Any]:
        loop, fsw = self.loop, self.loop.fsw
        fsw.arm()  # the operator arms the drone on the pad
        log_every = max(
            1, round(self.params.simulation.physics_rate / self.params.simulation.log_rate)
        )
        next_log = 0
        tick = 0
        phase_energy = 0.0
        phase_rotor_energy = 0.0
        phase_start = 0.0
        with TimeSeriesLog(out_dir / "log.csv", LOG_COLUMNS) as log:
            while loop.t < max_time and self.failure is None:
                state = loop.vehicle_state()
                if tick % self.period == 0:
                    out = self.supervisor.update(self._inputs(state))
                    if out.first_entry and self.output is not None:
                        name = self.output.phase.name
                        if name in self.energy:
                            self.energy[name].append(phase_energy)
                            self.rotor_energy[name].append(phase_rotor_energy)
                            self.durations[name].append(loop.t - phase_start)
                        phase_energy, phase_rotor_energy, phase_start = 0.0, 0.0, loop.t
                        if self.progress:
                            print(
                                f"pumping: t = {loop.t:7.1f} s  {out.phase.name} "
                                f"(cycle {out.cycle})",
                                file=sys.stderr,
                            )
                    self.output = out
                    self._apply(out, state)
                    if out.phase == Phase.LANDED:
                        break
                loop.advance()
                tick += 1
                d = loop.diagnostics()
                phase_energy += d["winch_power"] * fsw.dt
                phase_rotor_energy += d["rotor_power"] * fsw.dt
                self.max_tether_force = max(self.max_tether_force, d["tether_force"])
                if not math.isfinite(state.position[2]) or (
                    state.position[2] < 1.0 and fsw.mode == FlightMode.TETHERED
                ):
                    self.failure = f"{self.output.phase.name}: the drone hit the ground"
                if loop.step_count >= next_log:
                    log.write(self._row(loop.vehicle_state()))
                    next_log += log_every
        if self.failure is None and (self.output is None or self.output.phase != Phase.LANDED):
            self.failure = f"not landed after {max_time:.0f} s"
        return self._summary()

    def _row(self, s: VehicleState) -> list[float]:
        loop, out, tm = self.loop, self.output, self.loop.telemetry
        d = loop.diagnostics()
        x, y, z = s.position.tolist()
        return [
            loop.t,
            int(out.phase),
            int(out.gates),
            out.cycle,
            int(tm.mode),
            int(loop.winch.mode),
            x,
            y,
            z,
            *s.velocity.tolist(),
            d["airspeed"],
            d["alpha"],
            d["beta"],
            math.atan2(z, math.hypot(x, y)),
            math.atan2(y, x),
            tm.velocity_angle,
            tm.velocity_angle_ref,
            d["tether_length"],
            d["tether_force"],
            d["reel_speed"],
            d["winch_torque"],
            d["winch_power"],
            d["rotor_power"],
        ]

    def _summary(self) -> dict[str, Any]:
        cycles = []
        for i, (e_t, t_t) in enumerate(
            zip(self.energy["TRACTION"], self.durations["TRACTION"], strict=False)
        ):
            e_r = self.energy["REENTRY"][i] if i < len(self.energy["REENTRY"]) else math.nan
            t_r = self.durations["REENTRY"][i] if i < len(self.durations["REENTRY"]) else math.nan
            cycles.append(
                {
                    "traction_energy_j": e_t,
                    "traction_duration_s": t_t,
                    "mean_traction_power_w": e_t / t_t if t_t > 0 else math.nan,
                    "traction_rotor_energy_j": self.rotor_energy["TRACTION"][i],
                    "reentry_energy_j": e_r,
                    "reentry_duration_s": t_r,
                }
            )
        out = self.output
        return {
            "job": "pumping",
            "strategy": self.params.supervisor.strategy,
            "completed": self.failure is None,
            "failure": self.failure,
            "phases": [
                {"name": r.phase.name, "start_s": r.start, "end_s": r.end}
                for r in self.supervisor.phase_log
            ],
            "cycles": cycles,
            "last_gates": None if out is None else gate_names(out.gates),
            "missing_gates": None if out is None else gate_names(out.missing),
            "max_tether_force_n": self.max_tether_force,
            "landed": out is not None and out.phase == Phase.LANDED,
            "duration_s": self.loop.t,
        }


def run_pumping(params: Params, out_dir: Path, progress: bool = True) -> dict[str, Any]:
    return PumpingMission(params, progress=progress).run(out_dir)
