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

from awe_core.frames import quat_to_dcm
from awe_core.params import ConfigError, Params
from firmware_py.flight_software import FlightSoftware, Telemetry
from firmware_py.vehicle_state import VehicleState
from groundstation.low_force import LowForceController
from sim.plant import (
    DRUM_ANGLE,
    DRUM_SPEED,
    N_INPUT,
    POS,
    QUAT,
    RATES,
    ROTOR_CMD,
    SURFACES,
    VEL,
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

    def __init__(self, params: Params, x0: np.ndarray | None = None) -> None:
        self.params = params
        self.plant = Plant(params)
        self.fsw = FlightSoftware(params)
        self.winch = LowForceController(params.low_force, params.winch)
        self.fsw_period = _period(params, params.control.rate_hz, "control.rate_hz")
        self.winch_period = _period(params, params.low_force.rate_hz, "low_force.rate_hz")
        self.x = initial_state(params) if x0 is None else np.array(x0, dtype=float)
        self.u = np.zeros(N_INPUT)
        self.step_count = 0
        self.telemetry = Telemetry()
        self.diag: dict[str, float] = {}
        self._dx = np.zeros_like(self.x)
        self._diag = np.zeros(len(D))

    @property
    def t(self) -> float:
        return self.step_count * self.plant.dt

    def vehicle_state(self) -> VehicleState:
        """Pass-through estimator: the true state (the paper assumes full state knowledge)."""
        x = self.x
        dx, diag = self.plant.derivative(x, self.u, self.t)
        self._diag = diag
        H = quat_to_dcm(x[QUAT])
        w = x[RATES]
        v_b = x[VEL]
        accel = H.T @ (dx[VEL] + np.cross(w, v_b))
        wind = np.array([diag[D["wind_x"]], diag[D["wind_y"]], diag[D["wind_z"]]])
        vel = H.T @ v_b
        return VehicleState(
            t=self.t,
            position=x[POS].copy(),
            velocity=vel,
            acceleration=accel,
            H=H,
            rates=w.copy(),
            air_velocity=H @ (vel - wind),
        )

    def diagnostics(self) -> dict[str, float]:
        return {name: float(self._diag[i]) for name, i in D.items()}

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
                vel = quat_to_dcm(self.x[QUAT]).T @ self.x[VEL]
                length = (
                    self.params.tether.initial_length
                    + self.params.winch.radius * self.x[DRUM_ANGLE]
                )
                self.u[WINCH_TORQUE] = self.winch.update(
                    length,
                    self.params.winch.radius * self.x[DRUM_SPEED],
                    tuple(self.x[POS]),
                    tuple(vel),
                )
            nxt = min(
                end,
                (k // self.fsw_period + 1) * self.fsw_period,
                (k // self.winch_period + 1) * self.winch_period,
            )
            self.x = self.plant.step(self.x, self.u, self.t, nxt - k)
            self.step_count = nxt
            if not np.all(np.isfinite(self.x)):
                raise FloatingPointError(f"plant state not finite at t = {self.t:.3f} s")


def heading(state: VehicleState) -> float:
    return math.atan2(state.H[0, 1], state.H[0, 0])
