"""The in-process runner: simulator, flight software, winch controller and mission wired by direct
calls, in the same order and with the same coded values as the multi-process stack's lockstep
(docs/links.md), so both give the same flight.

At every physics step where a controller runs (awe_core.schedule), in this order:
1. flight-software instant: the simulator's HIL sample goes to the estimator;
   the commands of the last mission instant are applied (through the command codec);
2. winch instant: the last mission instant's set-point is applied;
3. mission instant: the mission reads the ground telemetry, the winch report, the anemometer and
   the truth; its commands and set-point take effect at the next flight-software and winch
   instants (a link's latency of one step, which lockstep hides behind the next round trip);
4. the flight software steps and its actuator controls reach the plant; the winch controller steps
   on the drive state and its torque reaches the plant;
5. log rows at log instants; the plant integrates to the next instant with the inputs held.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.params import Params
from firmware_py.flight_node import FLIGHT_COLUMNS, FlightNode, SteppedFlightSoftware
from firmware_py.flight_software import Telemetry
from firmware_py.vehicle_state import VehicleState
from groundstation.winch_node import WinchNode
from links.ground import DroneCommand, OperatorRequest, command_from_params
from links.winch import WinchSetpoint
from sim.simulator import PLANT_COLUMNS, Simulator
from tools.missions.mission import MISSION_COLUMNS, HoldMission, Mission, MissionInputs, TruthView
from tools.run_folder import COMPONENT_LOGS, TimeSeriesLog, write_json
from tools.run_log import finish_run_logs


class ClosedLoop:
    """The whole stack in one process (default mission: hold, for loop tests)."""

    def __init__(
        self,
        params: Params,
        x0: np.ndarray | None = None,
        flight_software: SteppedFlightSoftware | None = None,
        mission: Mission | None = None,
        log_dir: Path | None = None,
    ) -> None:
        """``flight_software``: anything with ``dt`` and ``step(state) -> Telemetry`` (tests use
        it to close single loops); default: the full flight software. ``log_dir``: write the
        component logs there."""
        self.params = params
        self.sim = Simulator(params, x0)
        self.flight = FlightNode(params, flight_software)
        self.winch = WinchNode(params)
        self.mission: Mission = HoldMission() if mission is None else mission
        self.schedule = self.sim.schedule
        self.logs: list[TimeSeriesLog] = []
        if log_dir is not None:
            self.logs = [
                TimeSeriesLog(log_dir / name, cols)
                for name, cols in zip(
                    COMPONENT_LOGS, (PLANT_COLUMNS, FLIGHT_COLUMNS, MISSION_COLUMNS), strict=True
                )
            ]
        self._estimate: tuple[int, VehicleState] | None = None
        # a mission instant's answer takes effect at the next flight-software / winch instant
        self._commands: list[DroneCommand] = []
        self._setpoint: WinchSetpoint | None = None
        #: operator requests for the next mission instant (what the vehicle passes on from the
        #: ground tools across processes; tests put them here)
        self.operator: list[OperatorRequest] = []

    # --- views for tests and benches ----------------------------------------------------------

    @property
    def t(self) -> float:
        return self.sim.t

    @property
    def fsw(self):
        return self.flight.fsw

    @property
    def telemetry(self) -> Telemetry:
        return self.flight.telemetry

    def vehicle_state(self) -> VehicleState:
        """The flight software's estimate at the current physics step."""
        k = self.sim.step_count
        if self._estimate is None or self._estimate[0] != k:
            self._estimate = (k, self.flight.estimator.estimate(self.sim.hil_sample()))
        return self._estimate[1]

    def diagnostics(self) -> dict[str, float]:
        return self.sim.diagnostics()

    # --- running --------------------------------------------------------------------------------

    def tick(self) -> bool:
        """Run the controllers due at this step and integrate to the next instant; False once the
        mission is done (after the instant at which it finished)."""
        sim, s = self.sim, self.schedule
        k = sim.step_count
        fsw_tick, winch_tick = k % s.fsw == 0, k % s.winch == 0
        if fsw_tick:
            self.flight.receive(sim.hil_sample())
            for cmd in self._commands:  # the last mission instant's commands
                self.flight.command(command_from_params(cmd.params()))
            self._commands = []
        drive = sim.drive_state() if winch_tick else None
        if winch_tick and self._setpoint is not None:  # the last mission instant's set-point
            self.winch.set_setpoint(self._setpoint)
            self._setpoint = None
        done = False
        if k % s.mission == 0:
            assert drive is not None
            drone = self.flight.ground_telemetry()
            if self.operator:
                drone = dataclasses.replace(drone, operator=tuple(self.operator))
                self.operator.clear()
            inputs = MissionInputs(
                t=drone.t,  # from the time stamp in us, as across processes
                drone=drone,
                winch=self.winch.report(drive),
                wind_speed=sim.anemometer().wind_speed,
                truth=TruthView(sim.truth()),
            )
            out = self.mission.update(inputs)
            self._commands, self._setpoint = out.commands, out.winch
            if self.logs:
                self.logs[2].write(self.mission.log_row())
            done = self.mission.done
        if fsw_tick:
            sim.apply_actuators(self.flight.step())
        if drive is not None:
            sim.apply_torque(self.winch.update(drive))
        if self.logs and k % s.log == 0:
            self.logs[0].write(sim.log_row())
            self.logs[1].write(self.flight.log_row())
        if done:
            return False
        sim.advance(s.next_event(k))
        return True

    def advance(self) -> None:
        """Run one flight-software period."""
        end = (self.sim.step_count // self.schedule.fsw + 1) * self.schedule.fsw
        while self.sim.step_count < end and self.tick():
            pass

    def close(self) -> None:
        for log in self.logs:
            log.close()


def run_in_process(params: Params, mission: Mission, out_dir: Path) -> dict[str, Any]:
    """Fly ``mission`` to its end; writes the component logs, log.csv, the run log log.parquet
    (tools.run_log) and summary.json into ``out_dir`` and returns the summary."""
    loop = ClosedLoop(params, mission=mission, log_dir=out_dir)
    try:
        while loop.tick():
            pass
    finally:
        loop.close()
        summary = mission.summary()
        summary["transport"] = "in-process"
        write_json(out_dir / "summary.json", summary)
        finish_run_logs(out_dir)
    return summary
