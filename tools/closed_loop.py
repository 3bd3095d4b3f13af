"""The in-process closed loop: plant, flight software and winch controller wired by direct calls.

One code path with the multi-process stack (which will wire the same objects over MAVLink and
Zenoh): the plant owns time; the flight software runs every 1/control.rate_hz, the winch controller
every 1/low_force.rate_hz, both on exact multiples of the physics step, with their outputs held in
between (zero-order hold, as over a real link).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from awe_core.params import ConfigError, Params
from firmware_py.flight_software import FlightSoftware, Telemetry
from firmware_py.vehicle_state import VehicleState
from groundstation.winch_station import WinchMeasurement, WinchStation
from sim.plant import (
    DRUM_ANGLE,
    DRUM_SPEED,
    MEAS_ACC,
    MEAS_AIR,
    MEAS_H,
    MEAS_POS,
    MEAS_RATES,
    MEAS_VEL,
    N_INPUT,
    ROTOR_CMD,
    SURFACES,
    WINCH_TORQUE,
    D,
    Plant,
    initial_state,
)


def _period(params: Params, rate_hz: float, key: str) -> int:
    steps = params.simulation.physics_rate / rate_hz
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ConfigError(
            f"{key}: must divide simulation.physics_rate ({params.simulation.physics_rate} Hz)"
        )
    return round(steps)


class ClosedLoop:
    """Plant + flight software + winch low-force controller, stepped together."""

    def __init__(
        self,
        params: Params,
        x0: np.ndarray | None = None,
        flight_software: FlightSoftware | None = None,
    ) -> None:
        """``flight_software``: anything with ``dt`` and ``step(state) -> Telemetry`` (tests use
        it to close single loops); default: the full flight software."""
        self.params = params
        self.plant = Plant(params)
        self.fsw = FlightSoftware(params) if flight_software is None else flight_software
        self.winch = WinchStation(params)
        self.fsw_period = _period(params, params.control.rate_hz, "control.rate_hz")
        self.winch_period = _period(params, params.low_force.rate_hz, "low_force.rate_hz")
        self.x = initial_state(params) if x0 is None else np.array(x0, dtype=float)
        self.u = np.zeros(N_INPUT)
        self.step_count = 0
        self.telemetry = Telemetry()
        self.diag: dict[str, float] = {}
        self._diag = np.zeros(len(D))
        self._diag_dict: dict[str, float] | None = None
        self._state: VehicleState | None = None
        self._state_step = -1

    @property
    def t(self) -> float:
        return self.step_count * self.plant.dt

    def vehicle_state(self) -> VehicleState:
        """Pass-through estimator: the true state (the paper assumes full state knowledge).

        Computed once per plant step count (the flight software and the mission share it)."""
        if self._state_step == self.step_count and self._state is not None:
            return self._state
        self._state = self._estimate()
        self._state_step = self.step_count
        self._diag_dict = None
        return self._state

    def _estimate(self) -> VehicleState:
        m, self._diag = self.plant.measure(self.x, self.u, self.t)
        return VehicleState(
            t=self.t,
            position=m[MEAS_POS],
            velocity=m[MEAS_VEL],
            acceleration=m[MEAS_ACC],
            H=m[MEAS_H].reshape(3, 3),
            rates=m[MEAS_RATES],
            air_velocity=m[MEAS_AIR],
        )

    def diagnostics(self) -> dict[str, float]:
        """Named plant outputs at the last estimated state."""
        if self._diag_dict is None:
            self._diag_dict = dict(zip(D, self._diag.tolist(), strict=True))
        return self._diag_dict

    def advance(self, on_tick: Callable[[VehicleState, Telemetry], None] | None = None) -> None:
        """Run one flight-software period: controllers at their instants, plant in between."""
        end = self.step_count + self.fsw_period
        while self.step_count < end:
            k = self.step_count
            if k % self.fsw_period == 0:
                state = self.vehicle_state()
                if on_tick is not None:
                    on_tick(state, self.telemetry)
                self.telemetry = self.fsw.step(state)
                self.u[ROTOR_CMD] = self.telemetry.rotor_speeds
                self.u[SURFACES] = self.telemetry.surfaces
            if k % self.winch_period == 0:
                # the winch controller sees the drone's last estimated state (as over a link)
                drone = self.vehicle_state() if k % self.fsw_period == 0 else self._state
                assert drone is not None
                length = self.params.tether.initial_length + self.params.winch.radius * float(
                    self.x[DRUM_ANGLE]
                )
                self.u[WINCH_TORQUE] = self.winch.update(
                    WinchMeasurement(
                        tether_length=length,
                        reel_speed=self.params.winch.radius * float(self.x[DRUM_SPEED]),
                        tether_force=float(self._diag[D["tether_force"]]),
                        drone_position=tuple(drone.position.tolist()),
                        drone_velocity=tuple(drone.velocity.tolist()),
                    )
                )
            nxt = min(
                end,
                (k // self.fsw_period + 1) * self.fsw_period,
                (k // self.winch_period + 1) * self.winch_period,
            )
            self.x = self.plant.step(self.x, self.u, self.t, nxt - k)
            self.step_count = nxt
            if not math.isfinite(float(self.x.sum())):  # NaN and inf propagate into the sum
                raise FloatingPointError(f"plant state not finite at t = {self.t:.3f} s")
