"""Pumping mission (experimental): the supervisor drives the drone and the winch controller, in-process
or across the processes of the stack (MAVLink and Zenoh).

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
from typing import Any

from awe_core.params import Params
from firmware_py.modes import FlightMode
from groundstation.supervisor import (
    DroneRequest,
    Phase,
    Supervisor,
    SupervisorInputs,
    SupervisorOutput,
    gate_names,
)
from links.ground import Action, DroneCommand
from sim.plant import WINCH_ENERGY
from tools.missions.mission import MissionInputs, MissionOutput, forward_drone_state

#: Drone requests this mission cannot fly yet.
NOT_WIRED = {
    DroneRequest.REENTRY_FREE_FLIGHT: "free-flight reentry",
    DroneRequest.LANDING_GLIDE: "landing glide",
}


class PumpingMission:
    name = "pumping"

    def __init__(self, params: Params, progress: bool = True, max_time: float = 900.0) -> None:
        self.params = params
        self.supervisor = Supervisor(params)
        self.progress = progress
        self.max_time = max_time
        self.dt = 1.0 / params.supervisor.rate_hz
        self.t = 0.0
        self.done = False
        self.failure: str | None = None
        self.output: SupervisorOutput | None = None
        self.energy: dict[str, list[float]] = {"TRACTION": [], "REENTRY": []}  # at the winch [J]
        self.rotor_energy: dict[str, list[float]] = {"TRACTION": [], "REENTRY": []}  # shaft [J]
        self.durations: dict[str, list[float]] = {"TRACTION": [], "REENTRY": []}  # [s]
        self.max_tether_force = 0.0
        self._phase_start = (0.0, 0.0)  # time [s] and winch energy [J] at the phase's start
        self._phase_rotor_energy = 0.0
        self._armed = False

    def _supervisor_inputs(self, inputs: MissionInputs) -> SupervisorInputs:
        d, w = inputs.drone, inputs.winch
        return SupervisorInputs(
            t=inputs.t,
            position=d.position,
            velocity=d.velocity,
            airspeed=d.airspeed,
            armed=d.armed,
            landed=d.landed,
            hovering=d.mode in (FlightMode.HOVER, FlightMode.LAND),
            in_tethered_flight=d.mode == FlightMode.TETHERED,
            tether_length=w.tether_length,
            tether_force=w.tether_force,
            reel_speed=w.reel_speed,
            wind_speed=inputs.wind_speed,
        )

    def _commands(self, out: SupervisorOutput, inputs: MissionInputs) -> list[DroneCommand]:
        if not out.first_entry:
            return []
        request = out.drone_request
        if request in NOT_WIRED:
            self.failure = f"{out.phase.name}: {NOT_WIRED[request]} is not wired yet"
            return []
        target = None if out.target is None else list(out.target)
        mode = inputs.drone.mode
        if request == DroneRequest.TAKEOFF:
            return [DroneCommand.make(Action.TAKEOFF, target[2])]
        if request in (DroneRequest.HOVER_TO, DroneRequest.HOVER_TO_PAD):
            # the upper wing faces the opposite way of the crosswind dash (+ azimuth)
            yaw = math.atan2(target[1], target[0]) - math.pi / 2 if target[0] > 1 else 0.0
            return [DroneCommand.make(Action.HOVER_TO, *target, yaw)]
        if request == DroneRequest.TRANSITION_TO_TETHERED:
            return [DroneCommand.make(Action.TRANSITION_TO_TETHERED)]
        if request in (
            DroneRequest.TETHERED_TRACTION,
            DroneRequest.REENTRY_ROTATION,
            DroneRequest.REENTRY_CLIMB_DESCEND,
            DroneRequest.FREE_FLIGHT_TO_TETHERED,
        ):
            # a tethered transition still under way ends in taut-tether flight by itself
            if mode not in (FlightMode.TETHERED, FlightMode.TRANSITION_FORWARD):
                return [DroneCommand.make(Action.FLY_TETHERED)]
            return []
        if request == DroneRequest.TRANSITION_TO_HOVER:
            return [DroneCommand.make(Action.TRANSITION_TO_HOVER)]
        if request == DroneRequest.LAND:
            return [DroneCommand.make(Action.LAND, target[0], target[1])]
        return []

    def update(self, inputs: MissionInputs) -> MissionOutput:
        self.t = inputs.t
        truth = inputs.truth
        commands: list[DroneCommand] = []
        if not self._armed:  # the operator arms the drone on the pad
            commands.append(DroneCommand.make(Action.ARM))
            self._armed = True
        out = self.supervisor.update(self._supervisor_inputs(inputs))
        energy = float(truth.state[WINCH_ENERGY])
        if out.first_entry and self.output is not None:
            name = self.output.phase.name
            if name in self.energy:
                t0, e0 = self._phase_start
                self.energy[name].append(energy - e0)
                self.rotor_energy[name].append(self._phase_rotor_energy)
                self.durations[name].append(inputs.t - t0)
            if self.progress:
                print(
                    f"pumping: t = {inputs.t:7.1f} s  {out.phase.name} (cycle {out.cycle})",
                    file=sys.stderr,
                )
        if out.first_entry:
            self._phase_start = (inputs.t, energy)
            self._phase_rotor_energy = 0.0
        self._phase_rotor_energy += truth.d["rotor_power"] * self.dt
        self.output = out
        commands += self._commands(out, inputs)
        self.max_tether_force = max(self.max_tether_force, truth.d["tether_force"])
        z = float(truth.position[2])
        if not math.isfinite(z) or (z < 1.0 and inputs.drone.mode == FlightMode.TETHERED):
            self.failure = f"{out.phase.name}: the drone hit the ground"
        if out.phase == Phase.LANDED or self.failure is not None:
            self.done = True
        elif inputs.t >= self.max_time:
            self.failure = f"not landed after {self.max_time:.0f} s"
            self.done = True
        winch = forward_drone_state(inputs.drone.time_usec, out.winch_mode, inputs.drone)
        return MissionOutput(commands, winch)

    def log_row(self) -> list[float]:
        out = self.output
        assert out is not None
        return [self.t, float(out.phase), float(out.gates), float(out.cycle), float(out.winch_mode)]

    def summary(self) -> dict[str, Any]:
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
            "job": self.name,
            "strategy": self.params.supervisor.strategy,
            "completed": self.failure is None and self.done,
            "failure": self.failure if self.failure or self.done else "stopped before the end",
            "phases": [
                {"name": r.phase.name, "start_s": r.start, "end_s": r.end}
                for r in self.supervisor.phase_log
            ],
            "cycles": cycles,
            "last_gates": None if out is None else gate_names(out.gates),
            "missing_gates": None if out is None else gate_names(out.missing),
            "max_tether_force_n": self.max_tether_force,
            "landed": out is not None and out.phase == Phase.LANDED,
            "duration_s": self.t,
        }
