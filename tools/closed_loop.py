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

The component kills (faults.kill_winch_time, faults.kill_supervisor_time) are flown here too, as
the stack's lockstep sees them: the killed component stops at its first instant at or after the
kill time. Winch controller: the drive holds the tether on its own (sim/drive_failsafe.py) and
the mission gets ``winch_lost`` with the last report. Supervisor: no more mission updates; the
flight software declares it lost at its next step and runs the link failsafe
(firmware_py/link_failsafe.py), the winch controller holds (mode HOLD) from its next instant,
and the run ends when the failsafe has landed and disarmed the drone. No restarts in-process.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.params import Params
from firmware_py.flight_node import FLIGHT_COLUMNS, FlightNode, SteppedFlightSoftware
from firmware_py.flight_software import Telemetry
from firmware_py.link_failsafe import LinkFailsafe, apply_actions, view_of
from firmware_py.vehicle_state import VehicleState
from groundstation.supervisor import WinchMode
from groundstation.winch_node import WinchNode
from links.ground import DroneCommand, OperatorRequest, command_from_params
from links.winch import WinchReport, WinchSetpoint
from sim.drive_failsafe import DriveFailsafe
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
        # the wind the ground station saw before the run (the stack's simulator sends the same)
        for reading in self.sim.anemometer_history(params.supervisor.gust_window):
            self.mission.observe_wind(reading.time_usec * 1e-6, reading.wind_speed)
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
        # injected component kills (module docstring)
        self.winch_alive = True
        self.supervisor_alive = True
        self.drive_failsafe = DriveFailsafe(params)
        self.link_failsafe = LinkFailsafe(params.failsafe)
        self.failsafe_messages: list[tuple[float, str]] = []  # (t [s], STATUSTEXT)
        self._report: WinchReport | None = None  # the last report the mission had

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
        mission is done (after the instant at which it finished), or, with the supervisor
        killed, once the failsafe has landed and disarmed the drone."""
        sim, s = self.sim, self.schedule
        k = sim.step_count
        fsw_tick, winch_tick = k % s.fsw == 0, k % s.winch == 0
        faults = self.params.faults
        if winch_tick and self.winch_alive and 0.0 <= faults.kill_winch_time <= sim.t:
            self.winch_alive = False
        mission_tick = k % s.mission == 0
        if mission_tick and self.supervisor_alive and 0.0 <= faults.kill_supervisor_time <= sim.t:
            self.supervisor_alive = False
        if fsw_tick:
            self.flight.receive(sim.hil_sample())
            for cmd in self._commands:  # the last mission instant's commands
                self.flight.command(command_from_params(cmd.params()))
            self._commands = []
        drive = sim.drive_state() if winch_tick else None
        if winch_tick and self._setpoint is not None:  # the last mission instant's set-point
            self.winch.set_setpoint(self._setpoint)
            self._setpoint = None
        elif winch_tick and not self.supervisor_alive and self.winch.station.mode != WinchMode.HOLD:
            self.winch.station.set_mode(WinchMode.HOLD)  # its set-point wait gives up
        done = False
        if mission_tick and self.supervisor_alive:
            assert drive is not None
            done = self._mission_instant(drive)
        if fsw_tick and not self.supervisor_alive:
            done = self._failsafe_step()
        if fsw_tick:
            sim.apply_actuators(self.flight.step())
        if drive is not None:
            if self.winch_alive:
                sim.apply_torque(self.winch.update(drive))
            else:
                self.drive_failsafe.check(sim.t, controller_gone=True)
                sim.apply_torque(self.drive_failsafe.torque(drive))
        if self.logs and (k % s.log == 0 or done):  # and the instant it ended: its last state
            self.logs[0].write(sim.log_row())
            self.logs[1].write(self.flight.log_row())
        if done:
            return False
        sim.advance(s.next_event(k))
        return True

    def _mission_instant(self, drive) -> bool:
        """The mission's update; True when it is done."""
        sim = self.sim
        drone = self.flight.ground_telemetry()
        if self.operator:
            drone = dataclasses.replace(drone, operator=tuple(self.operator))
            self.operator.clear()
        if self.winch_alive or self._report is None:
            self._report = self.winch.report(drive)
        inputs = MissionInputs(
            t=drone.t,  # from the time stamp in us, as across processes
            drone=drone,
            winch=self._report,
            wind_speed=sim.anemometer().wind_speed,
            truth=TruthView(sim.truth()),
            winch_lost=not self.winch_alive,
        )
        out = self.mission.update(inputs)
        self._commands, self._setpoint = out.commands, out.winch
        if self.logs:
            self.logs[2].write(self.mission.log_row())
        self.link_failsafe.supervisor.heard(drone.t)
        return self.mission.done

    def _failsafe_step(self) -> bool:
        """The flight software's link failsafe with the supervisor gone; True once it is done."""
        fsw, state = self.flight.fsw, self.flight.state
        logic = self.link_failsafe
        logic.supervisor.declare_lost()
        if state is None or not hasattr(fsw, "transition_to_hover"):
            return False
        out = logic.update(self.sim.t, 0.0, view_of(fsw))  # type: ignore[arg-type]
        apply_actions(out.actions, fsw, state)  # type: ignore[arg-type]
        self.failsafe_messages += [(self.sim.t, m) for m in out.messages]
        return logic.supervisor_done(self.sim.t)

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
    (tools.run_log) and summary.json into ``out_dir`` and returns the summary. A plant whose
    state stops being finite ends the run there: not completed, the reason in ``failure``."""
    loop = ClosedLoop(params, mission=mission, log_dir=out_dir)
    diverged = None
    try:
        while loop.tick():
            pass
    except FloatingPointError as exc:  # the plant's state left the finite numbers: the run
        diverged = str(exc)  # ends there, as the lockstep simulator's exit 1 ends it
    finally:
        loop.close()
        summary = mission.summary()
        summary["transport"] = "in-process"
        if diverged is not None:
            summary.update(completed=False, incomplete=True, failure=f"simulation: {diverged}")
        faults = [
            f"{name} killed (injected fault) at t = {t:g} s"
            for name, t, alive in (
                ("winch", params.faults.kill_winch_time, loop.winch_alive),
                ("supervisor", params.faults.kill_supervisor_time, loop.supervisor_alive),
            )
            if not alive
        ]
        if faults:
            summary["faults"] = faults + [f"t = {t:.2f} s: {m}" for t, m in loop.failsafe_messages]
            summary["incomplete"] = True
        write_json(out_dir / "summary.json", summary)
        finish_run_logs(out_dir)
    return summary
