"""The ``up`` job: the supervisor waits for the operator. Idle, it keeps the winch in low force on
the drone's telemetry (as :class:`HoldMission`); an operator's AWE_START_GENERATION (passed on by
the vehicle, links.ground.OperatorRequest) starts a :class:`PumpingMission` with the requested
cycles and strategy, from the pad or from hover; AWE_STOP_GENERATION (or Land / Return in a ground
tool) lands it. When a generation has landed the job is idle again, ready for the next one.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from groundstation.wind_gusts import GustEstimator
from links.ground import AWE_START_GENERATION
from tools.missions.mission import HoldMission, MissionInputs, MissionOutput
from tools.missions.pumping import PumpingMission

#: Simulated time one generation may take before it gives up [s] (as ``run --max-time``).
GENERATION_TIME_LIMIT = 1800.0


class OperatorMission:
    name = "operator"
    done = False  # runs until the stack is stopped

    def __init__(self, params: Params, progress: bool = True) -> None:
        self.params = params
        self.progress = progress
        self.idle = HoldMission()
        self.active: PumpingMission | None = None
        # the ground station's gust estimate: it watches the wind while idle, and each
        # generation's supervisor goes on with it (take-off judged on the gusts seen before)
        self.gusts = GustEstimator()
        self.generations: list[dict[str, Any]] = []  # the summary of each finished generation
        self.t = 0.0
        self.gust = math.nan  # the gust estimate at the last idle update [m/s]
        self._request: tuple[int | None, str | None] = (None, None)  # the running generation's

    def _requested(self, params: Params) -> Params:
        """``params`` with the running request's cycles and strategy (None: the parameter's)."""
        cycles, strategy = self._request
        s = params.supervisor
        supervisor = dataclasses.replace(
            s,
            cycles=s.cycles if cycles is None else cycles,
            strategy=s.strategy if strategy is None else strategy,
        )
        return dataclasses.replace(params, supervisor=supervisor)

    def take_params(self, params: Params, key: str) -> str | None:
        """A ground tool's new tree: idle, at once (the next generation starts with it); while a
        generation runs, as :meth:`PumpingMission.take_params`, and a generation asked for with
        its own cycles or strategy keeps them."""
        self.params = params
        if self.active is None:
            return None
        if key == "supervisor.cycles" and self._request[0] is not None:
            return "applies at next generation"
        return self.active.take_params(self._requested(params), key)

    def _start(self, inputs: MissionInputs, cycles: int | None, strategy: str | None) -> str:
        self._request = (cycles, strategy)
        params = self._requested(self.params)
        supervisor = params.supervisor
        self.active = PumpingMission(
            params,
            progress=self.progress,
            max_time=inputs.t + GENERATION_TIME_LIMIT,
            airborne=not inputs.drone.landed,
            gusts=self.gusts,
        )
        return f"Generation: {supervisor.cycles} cycles, {supervisor.strategy}"

    def observe_wind(self, t: float, wind_speed: float) -> None:
        """The anemometer's wind [m/s] at ``t`` [s] before the first update: its history."""
        self.gusts.update(t, wind_speed, self.params.supervisor.gust_window)

    def update(self, inputs: MissionInputs) -> MissionOutput:
        self.t = inputs.t
        if self.active is None:
            window = self.params.supervisor.gust_window
            self.gust = self.gusts.update(inputs.t, inputs.wind_speed, window)
            out = self.idle.update(inputs)
            for request in inputs.drone.operator:
                if request.command == AWE_START_GENERATION and self.active is None:
                    out.events.append(self._start(inputs, request.cycles, request.strategy))
                    out.answers.append(mavlink.MAV_RESULT_ACCEPTED)
                else:
                    out.events.append(
                        "Not generating" if self.active is None else "Already started"
                    )
                    out.answers.append(mavlink.MAV_RESULT_DENIED)
            return out
        out = self.active.update(inputs)
        if self.active.done:
            summary = self.active.summary()
            self.generations.append(summary)
            out.events.append(
                f"Generation ended: {summary['completed_cycles']} cycles"
                + ("" if summary["completed"] else " (incomplete)")
            )
            self.active = None
        return out

    def log_row(self) -> list[float]:
        if self.active is not None and self.active.output is not None:
            return self.active.log_row()
        return [*self.idle.log_row()[:-1], self.gust]

    def summary(self) -> dict[str, Any]:
        running = [] if self.active is None else [self.active.summary()]
        return {"job": self.name, "duration_s": self.t, "generations": self.generations + running}
