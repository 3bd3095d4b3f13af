"""Pumping mission: the supervisor drives the drone and the winch controller, in-process or across
the processes of the stack (MAVLink and Zenoh).

Take-off, hover to the start point, tethered transition, taut-tether traction (figure of eight,
generation law), the reentry of the chosen strategy, the next cycles, and the landing (free-flight
glide to about 50 m, transition to hover, return, vertical landing, winch in low force):

* free-flight: FLY_FREE towards an aim point upwind on the drone's side of the ground station,
  winch in low force; at the start length FLY_TETHERED_PATTERN (traction) with the generation law
  (TRANSITION_TO_TRACTION) until the tether pulls again;
* rotation: taut tether, a target running ahead of the drone in azimuth (a full turn round the
  ground station), winch reeling in at winch_control.reentry_speed;
* climb-descend: taut tether, the figure of eight above 60 deg elevation, winch reeling in at
  winch_control.climb_descend_reentry_speed; the next traction's targets bring it down again.

Decisions use the telemetry only; the ground truth feeds the metrics of the summary.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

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
from groundstation.wind_gusts import GustEstimator
from links.ground import AWE_STOP_GENERATION, Action, DroneCommand
from sim.state_layout import WINCH_ENERGY
from tools.missions.mission import MissionInputs, MissionOutput, forward_drone_state

#: Tethered patterns of FLY_TETHERED_PATTERN p2 (firmware_py.tethered_control.Pattern).
FIGURE_EIGHT, ROTATION = 0.0, 1.0
#: Phases whose energy, rotor energy and duration are booked per cycle.
BOOKED = ("TRACTION", "REENTRY", "TRANSITION_TO_TRACTION")


def _waiting_for(out: SupervisorOutput) -> str:
    """Where a mission given up stood: ``" (HOVER_TO_START, waiting for AT_START_POINT)"``."""
    if not int(out.missing):
        return f" ({out.phase.name})"
    return f" ({out.phase.name}, waiting for {gate_names(out.missing)})"


def loyd_bound(
    air_density: float,
    wing_surface: float,
    lift_coeff: float,
    glide_ratio: float,
    wind_speed: float,
    elevation: float,
) -> float:
    """Loyd's limit of the traction power [W] with the cosine loss (docs/supervisor.md):
    P = 4/27 * 1/2 rho S C_L E^2 (1 + 1/E^2)^(3/2) (v_w cos(elevation))^3, the optimum of
    F v_r = C_F (v_w cos(elevation) - v_r)^2 v_r at v_r = v_w cos(elevation) / 3."""
    if not (glide_ratio > 0 and lift_coeff > 0):
        return math.nan
    c_f = 0.5 * air_density * wing_surface * lift_coeff * glide_ratio**2
    c_f *= (1.0 + 1.0 / glide_ratio**2) ** 1.5
    return 4.0 / 27.0 * c_f * (wind_speed * math.cos(elevation)) ** 3


#: What the operator is told when a new parameter value waits for the next phase.
AT_NEXT_PHASE = "applies at next phase change"

#: A progress line on stderr at every phase change and at least this often [s, simulated].
PROGRESS_PERIOD = 10.0


class PumpingMission:
    name = "pumping"

    def __init__(
        self,
        params: Params,
        progress: bool = True,
        max_time: float = 900.0,
        airborne: bool = False,
        gusts: GustEstimator | None = None,
    ) -> None:
        """``max_time``: simulated time [s] after which the mission gives up; ``airborne``: the
        drone already hovers (an operator's start from Hold): no arming, the supervisor starts at
        TAKEOFF and the drone moves to the take-off point; ``gusts``: the ground station's gust
        estimate with the wind it has seen (None: the supervisor's own, fed by
        :meth:`observe_wind`)."""
        self.params = params
        self.airborne = airborne
        self.supervisor = Supervisor(params, Phase.TAKEOFF if airborne else Phase.IDLE, gusts)
        self.progress = progress
        self._next_progress = 0.0
        self.max_time = max_time
        self._wind = math.nan  # the anemometer's, at the last update [m/s]
        self.dt = 1.0 / params.supervisor.rate_hz
        self.t = 0.0
        self.done = False
        self.failure: str | None = None
        self.output: SupervisorOutput | None = None
        self.energy: dict[str, list[float]] = {k: [] for k in BOOKED}  # at the winch [J]
        self.rotor_energy: dict[str, list[float]] = {k: [] for k in BOOKED}  # shaft [J]
        self.push_energy: dict[str, list[float]] = {k: [] for k in BOOKED}  # thrust x airspeed
        self.durations: dict[str, list[float]] = {k: [] for k in BOOKED}  # [s]
        self.max_tether_force = 0.0
        self._phase_start = (0.0, 0.0)  # time [s] and winch energy [J] at the phase's start
        self._phase_rotor_energy = 0.0
        self._phase_push_energy = 0.0
        self._armed = airborne
        self._pattern: tuple[float, ...] = self._traction_pattern()  # what the drone aims at
        # traction means for Loyd's bound (truth, metrics only): samples, elevation, cL, cD, and
        # the horizontal wind speed at the drone
        self._traction_sums = [0.0, 0.0, 0.0, 0.0, 0.0]
        self.touchdown: dict[str, float] | None = None
        self._speed_before: float | None = None  # the drone's speed at the last instant [m/s]
        # reentry geometry per cycle (truth, metrics only): azimuth swept [rad], top elevation [rad]
        self.reentry_geometry: list[list[float]] = []
        self._last_azimuth: float | None = None

    # --- a ground tool's parameters -------------------------------------------------------------

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """The anemometer's wind [m/s] at ``t`` [s], before the first update (its history)."""
        self.supervisor.observe_wind(t, wind_speed)

    def take_params(self, params: Params, key: str) -> str | None:
        """A new tree from a ground tool (groundstation/param_owner.py): the supervisor takes it
        at the next phase change (:meth:`Supervisor.take_params`), and so do the airspeed and the
        figure of eight this mission sends with that phase's commands."""
        waits = self.supervisor.take_params(params)
        self.params = self.supervisor.params
        if key == "supervisor.strategy":
            return "applies at next generation"
        return AT_NEXT_PHASE if waits else None

    # --- decisions (telemetry only) --------------------------------------------------------------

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
            winch_lost=inputs.winch_lost,
        )

    def _traction_pattern(self) -> tuple[float, ...]:
        t = self.params.tethered
        return (FIGURE_EIGHT, t.target_elevation, t.target_azimuth, t.switch_azimuth, 0.0)

    def _reentry_pattern(self, request: DroneRequest) -> tuple[float, ...]:
        s = self.params.supervisor
        if request == DroneRequest.REENTRY_ROTATION:
            return (ROTATION, s.rotation_elevation, s.rotation_lead, 0.0, 0.0)
        return (
            FIGURE_EIGHT,
            s.climb_descend_elevation,
            s.climb_descend_azimuth,
            s.climb_descend_switch_azimuth,
            1.0 if s.climb_descend_loops == "down" else -1.0,
        )

    def _tethered(self, pattern: tuple[float, ...], mode: FlightMode) -> list[DroneCommand]:
        """Taut-tether flight towards ``pattern``: nothing if the drone already aims at it in
        taut-tether flight or a tethered transition (which ends in it by itself)."""
        flying = mode in (FlightMode.TETHERED, FlightMode.TRANSITION_FORWARD)
        if flying and pattern == self._pattern:
            return []
        self._pattern = pattern
        return [DroneCommand.make(Action.FLY_TETHERED_PATTERN, *pattern)]

    def _glide_aim(self, inputs: MissionInputs) -> tuple[float, float]:
        """Free-flight reentry aim point (x, y) [m]: upwind of the drone, on its side."""
        s = self.params.supervisor
        side = 1.0 if inputs.drone.position[1] >= 0.0 else -1.0
        a = side * s.reentry_glide_azimuth
        return (s.reentry_glide_distance * math.cos(a), s.reentry_glide_distance * math.sin(a))

    def _commands(self, out: SupervisorOutput, inputs: MissionInputs) -> list[DroneCommand]:
        if not out.first_entry:
            return []
        request = out.drone_request
        target = None if out.target is None else list(out.target)
        mode = inputs.drone.mode
        s = self.params.supervisor
        airspeed = self.params.control.flight_speed
        if request == DroneRequest.TAKEOFF:
            if not inputs.drone.landed:  # started from hover: go to the take-off point
                return [DroneCommand.make(Action.HOVER_TO, *target, 0.0)]
            return [DroneCommand.make(Action.TAKEOFF, target[2])]
        if request in (DroneRequest.HOVER_TO, DroneRequest.HOVER_TO_PAD):
            # the upper wing faces the opposite way of the crosswind dash (+ azimuth)
            yaw = math.atan2(target[1], target[0]) - math.pi / 2 if target[0] > 1 else 0.0
            return [DroneCommand.make(Action.HOVER_TO, *target, yaw)]
        if request == DroneRequest.TRANSITION_TO_TETHERED:
            return [DroneCommand.make(Action.TRANSITION_TO_TETHERED)]
        if request in (DroneRequest.TETHERED_TRACTION, DroneRequest.FREE_FLIGHT_TO_TETHERED):
            return self._tethered(self._traction_pattern(), mode)
        if request in (DroneRequest.REENTRY_ROTATION, DroneRequest.REENTRY_CLIMB_DESCEND):
            return self._tethered(self._reentry_pattern(request), mode)
        if request == DroneRequest.REENTRY_FREE_FLIGHT:
            self._pattern = ()
            x, y = self._glide_aim(inputs)
            return [DroneCommand.make(Action.FLY_FREE, x, y, s.reentry_glide_altitude, airspeed)]
        if request == DroneRequest.LANDING_GLIDE:
            self._pattern = ()
            slope = s.landing_glide_slope  # down a cone about the pad
            x, y, z = target
            return [DroneCommand.make(Action.FLY_FREE, x, y, z, airspeed, slope)]
        if request == DroneRequest.TRANSITION_TO_HOVER:
            return [DroneCommand.make(Action.TRANSITION_TO_HOVER)]
        if request == DroneRequest.LAND:
            return [DroneCommand.make(Action.LAND, target[0], target[1])]
        return []

    # --- the tick ------------------------------------------------------------------------------

    def stop(self) -> str:
        """The operator's stop: land (the supervisor's abort path); before take-off, end here."""
        if self.supervisor.phase == Phase.IDLE:
            self.failure = "stopped by the operator before take-off"
            self.done = True
            return "Generation stopped on the pad"
        self.supervisor.request_land()
        return "Generation stops: landing"

    def _operator(self, inputs: MissionInputs) -> tuple[list[int], list[str]]:
        """Answers and events for the operator's requests of this bundle."""
        answers, events = [], []
        for request in inputs.drone.operator:
            if request.command == AWE_STOP_GENERATION:
                events.append(self.stop())
                answers.append(mavlink.MAV_RESULT_ACCEPTED)
            else:
                events.append("Generation already running")
                answers.append(mavlink.MAV_RESULT_DENIED)
        return answers, events

    def update(self, inputs: MissionInputs) -> MissionOutput:
        self.t = inputs.t
        self._wind = inputs.wind_speed
        truth = inputs.truth
        answers, operator_events = self._operator(inputs)
        commands: list[DroneCommand] = []
        if not self._armed:  # the operator arms the drone on the pad
            commands.append(DroneCommand.make(Action.ARM))
            self._armed = True
        out = self.supervisor.update(self._supervisor_inputs(inputs))
        self.params = self.supervisor.params  # a ground tool's values, from a phase change on
        energy = float(truth.state[WINCH_ENERGY])
        if out.first_entry and self.output is not None:
            name = self.output.phase.name
            if name in self.energy:
                t0, e0 = self._phase_start
                self.energy[name].append(energy - e0)
                self.rotor_energy[name].append(self._phase_rotor_energy)
                self.push_energy[name].append(self._phase_push_energy)
                self.durations[name].append(inputs.t - t0)
        if self.progress and (out.first_entry or inputs.t >= self._next_progress):
            self._next_progress = inputs.t + PROGRESS_PERIOD
            print(
                f"pumping: t = {inputs.t:7.1f} s  {out.phase.name} (cycle {out.cycle})  "
                f"tether {inputs.winch.tether_force:5.0f} N  winch {truth.d['winch_power']:6.0f} W",
                file=sys.stderr,
            )
        if out.first_entry:
            self._phase_start = (inputs.t, energy)
            self._phase_rotor_energy = 0.0
            self._phase_push_energy = 0.0
        self._phase_rotor_energy += truth.d["rotor_power"] * self.dt
        self._phase_push_energy += truth.d["thrust"] * truth.d["airspeed"] * self.dt
        self.output = out
        commands += self._commands(out, inputs)
        self._measure(out, inputs)
        z = float(truth.position[2])
        flying = inputs.drone.mode in (FlightMode.TETHERED, FlightMode.FREE_FLIGHT)
        if not math.isfinite(z) or (z < 1.0 and flying):
            self.failure = f"{out.phase.name}: the drone hit the ground"
        if out.phase == Phase.LANDED or self.failure is not None:
            self.done = True
        elif inputs.t >= self.max_time:
            self.failure = f"not landed after {self.max_time:.0f} s" + _waiting_for(out)
            self.done = True
        winch = forward_drone_state(inputs.drone.time_usec, out.winch_mode, inputs.drone)
        events = operator_events
        if any(e.startswith("tether break") for e in out.events):
            events.append("Tether break: landing")  # the operator learns why (STATUSTEXT)
        if out.first_entry:
            events.append(f"Phase {out.phase.name} (cycle {out.cycle})")
        if self.failure is not None:
            events.append(f"Failed: {self.failure}")
        return MissionOutput(commands, winch, events, answers, int(out.phase), out.cycle)

    def _measure(self, out: SupervisorOutput, inputs: MissionInputs) -> None:
        """Metrics from the ground truth (never used for decisions)."""
        truth = inputs.truth
        self.max_tether_force = max(self.max_tether_force, truth.d["tether_force"])
        p = truth.position
        if out.phase == Phase.TRACTION:
            sums = self._traction_sums
            sums[0] += 1.0
            sums[1] += math.atan2(float(p[2]), math.hypot(float(p[0]), float(p[1])))
            sums[2] += truth.d["cL"]
            sums[3] += truth.d["cD"]
            # the wind the drone flies in, not the mast's: with shear it grows with the height
            sums[4] += math.hypot(truth.d["wind_x"], truth.d["wind_y"])
        if out.phase == Phase.REENTRY:
            azimuth = math.atan2(float(p[1]), float(p[0]))
            elevation = math.atan2(float(p[2]), math.hypot(float(p[0]), float(p[1])))
            if out.first_entry or not self.reentry_geometry:
                self.reentry_geometry.append([0.0, elevation])
            else:
                g = self.reentry_geometry[-1]
                assert self._last_azimuth is not None
                g[0] += math.remainder(azimuth - self._last_azimuth, 2 * math.pi)
                g[1] = max(g[1], elevation)
            self._last_azimuth = azimuth
        if out.phase != Phase.LANDING or self.touchdown is not None:
            self._speed_before = None  # (the speed only while it can touch down)
            return
        speed = float(math.sqrt(float(truth.velocity @ truth.velocity)))
        if truth.d["ground_normal"] > 0:
            # the speed it hit the ground with: the instant before contact (contact brakes it
            # within a few ms, so the first instant in contact reads the braked speed)
            self.touchdown = {
                "touchdown_speed_mps": self._speed_before
                if self._speed_before is not None
                else speed,
                "touchdown_distance_m": float(math.hypot(float(p[0]), float(p[1]))),
                "touchdown_time_s": inputs.t,
            }
        self._speed_before = speed

    def log_row(self) -> list[float]:
        out = self.output
        assert out is not None
        wind = self._wind
        return [
            self.t,
            float(out.phase),
            float(out.gates),
            float(out.cycle),
            float(out.winch_mode),
            wind,
            self.supervisor.gust,
        ]

    # --- the summary ---------------------------------------------------------------------------

    def _cycles(self) -> list[dict[str, float]]:
        """One record per pumping cycle whose reentry ended (traction, reentry and, after a
        free-flight reentry, the transition back to traction that follows it)."""

        def get(name: str, key: str, i: int) -> float:
            values = getattr(self, key)[name]
            return values[i] if i < len(values) else 0.0

        cycles = []
        for i in range(len(self.energy["REENTRY"])):
            e_t, t_t = self.energy["TRACTION"][i], self.durations["TRACTION"][i]
            e_r, t_r = self.energy["REENTRY"][i], self.durations["REENTRY"][i]
            e_x, t_x = (
                get("TRANSITION_TO_TRACTION", "energy", i),
                get("TRANSITION_TO_TRACTION", "durations", i),
            )
            e_c, t_c = e_t + e_r + e_x, t_t + t_r + t_x
            geometry = (
                self.reentry_geometry[i] if i < len(self.reentry_geometry) else [math.nan] * 2
            )
            rotor = sum(get(k, "rotor_energy", i) for k in BOOKED)
            push = sum(get(k, "push_energy", i) for k in BOOKED)
            p_t = e_t / t_t if t_t > 0 else math.nan
            p_c = e_c / t_c if t_c > 0 else math.nan
            cycles.append(
                {
                    "traction_energy_j": e_t,
                    "traction_duration_s": t_t,
                    "mean_traction_power_w": p_t,
                    "traction_rotor_energy_j": self.rotor_energy["TRACTION"][i],
                    "traction_push_energy_j": self.push_energy["TRACTION"][i],
                    "reentry_energy_j": e_r,
                    "reentry_duration_s": t_r,
                    "mean_reentry_power_w": e_r / t_r if t_r > 0 else math.nan,
                    "reentry_rotor_energy_j": self.rotor_energy["REENTRY"][i],
                    "reentry_push_energy_j": self.push_energy["REENTRY"][i],
                    "reentry_azimuth_swept_rad": geometry[0],
                    "reentry_max_elevation_rad": geometry[1],
                    "transition_energy_j": e_x,
                    "transition_duration_s": t_x,
                    "cycle_energy_j": e_c,
                    "cycle_duration_s": t_c,
                    "mean_cycle_power_w": p_c,
                    "cycle_efficiency": p_c / p_t if p_t > 0 else math.nan,
                    "cycle_rotor_energy_j": rotor,
                    "cycle_push_energy_j": push,
                }
            )
        return cycles

    def summary(self) -> dict[str, Any]:
        cycles = self._cycles()
        out = self.output
        e_traction = sum(c["traction_energy_j"] for c in cycles)
        t_traction = sum(c["traction_duration_s"] for c in cycles)
        e_cycle = sum(c["cycle_energy_j"] for c in cycles)
        t_cycle = sum(c["cycle_duration_s"] for c in cycles)
        p_traction = e_traction / t_traction if t_traction > 0 else math.nan
        p_cycle = e_cycle / t_cycle if t_cycle > 0 else math.nan
        rotor = sum(c["cycle_rotor_energy_j"] for c in cycles)
        push = sum(c["cycle_push_energy_j"] for c in cycles)
        n, el, cl, cd, wind = self._traction_sums
        means = [v / n for v in (el, cl, cd, wind)] if n > 0 else [math.nan] * 4
        env = self.params.environment
        loyd = loyd_bound(
            env.air_density,
            self.params.drone.wing_surface,
            means[1],
            means[1] / means[2] if n > 0 and means[2] > 0 else math.nan,
            means[3],
            means[0],
        )
        touchdown = self.touchdown or {}
        return {
            "job": self.name,
            "strategy": self.params.supervisor.strategy,
            "completed": self.failure is None and self.done,
            "abort_reason": self.supervisor.abort_reason,
            "failure": self.failure if self.failure or self.done else "stopped before the end",
            "phases": [
                {"name": r.phase.name, "start_s": r.start, "end_s": r.end}
                for r in self.supervisor.phase_log
            ],
            "cycles": cycles,
            "completed_cycles": len(cycles),
            "mean_traction_power_w": p_traction,
            "mean_cycle_power_w": p_cycle,
            "cycle_efficiency": p_cycle / p_traction if p_traction > 0 else math.nan,
            "energy_efficiency": e_cycle / e_traction if e_traction > 0 else math.nan,
            # what the rotors put in over the cycles (the winch figures above leave it out):
            # shaft power of the plant's rotor model, and thrust x airspeed (docs/control.md)
            "mean_cycle_rotor_power_w": rotor / t_cycle if t_cycle > 0 else math.nan,
            "mean_cycle_push_power_w": push / t_cycle if t_cycle > 0 else math.nan,
            "net_mean_cycle_power_w": (e_cycle - rotor) / t_cycle if t_cycle > 0 else math.nan,
            "traction_mean_elevation_rad": means[0],
            "traction_mean_cl": means[1],
            "traction_mean_cd": means[2],
            "traction_mean_wind_m_s": means[3],
            "loyd_bound_w": loyd,
            "touchdown_speed_mps": touchdown.get("touchdown_speed_mps", math.nan),
            "touchdown_distance_m": touchdown.get("touchdown_distance_m", math.nan),
            "last_gates": None if out is None else gate_names(out.gates),
            "missing_gates": None if out is None else gate_names(out.missing),
            "max_tether_force_n": self.max_tether_force,
            "landed": out is not None and out.phase == Phase.LANDED,
            "duration_s": self.t,
        }
