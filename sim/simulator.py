"""The plant as a component of the stack: owns simulated time, makes what the links carry out of it
(HIL samples for the flight software, the winch drive's state, the anemometer, the ground truth)
and takes what comes back (actuator controls, drive torque). No I/O: the sim process and the
in-process runner both drive this object.
"""

from __future__ import annotations

import math

import numpy as np

from awe_core.frames import flight_euler_from_dcm, hover_euler_from_dcm
from awe_core.params import Params
from awe_core.rotor_geometry import RPM_TO_RAD_S
from awe_core.schedule import Schedule
from links.hil import ActuatorControls, HilSample, hil_sample
from links.winch import Anemometer, DriveCommand, DriveState, Truth
from sim.plant import (
    DIAGNOSTICS,
    DRUM_ANGLE,
    DRUM_SPEED,
    MEAS_ACC,
    MEAS_H,
    MEAS_POS,
    MEAS_RATES,
    MEAS_VEL,
    N_INPUT,
    QUAT,
    ROTOR_CMD,
    ROTORS,
    SURFACES,
    WINCH_ENERGY,
    WINCH_TORQUE,
    D,
    Plant,
    initial_state,
)
from sim.wind import gust_speed, turbulence_modes, wind_velocity

#: Columns of the plant's log rows (F frame; angles in rad; rotor speeds in rpm).
PLANT_COLUMNS = (
    "t",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "roll_h",
    "pitch_h",
    "yaw_h",
    "heading_f",
    "pitch_f",
    "roll_f",
    "p",
    "q",
    "r",
    "rotor1_rpm",
    "rotor2_rpm",
    "rotor3_rpm",
    "rotor4_rpm",
    "airspeed",
    "alpha",
    "beta",
    "cL",
    "cD",
    "elevation",
    "azimuth",
    "tether_length",
    "distance",
    "tether_force",
    "reel_speed",
    "winch_torque",
    "winch_power",
    "winch_energy",
    "rotor_power",
    "ground_normal",
    "wind_x",
    "wind_y",
    "wind_z",
    "elongation",
    "tether_intact",
)


class Simulator:
    def __init__(self, params: Params, x0: np.ndarray | None = None) -> None:
        self.params = params
        self.plant = Plant(params)
        self.schedule = Schedule.from_params(params)
        self.x = initial_state(params) if x0 is None else np.array(x0, dtype=float)
        self.u = np.zeros(N_INPUT)
        self.step_count = 0
        self._measured_at = -1
        self._meas = np.zeros(0)
        self._diag = np.zeros(len(DIAGNOSTICS))
        w = params.wind
        self._modes = turbulence_modes(w)

    @property
    def t(self) -> float:
        return self.step_count * self.plant.dt

    @property
    def time_usec(self) -> int:
        return self.schedule.time_usec(self.step_count)

    def _measure(self) -> None:
        if self._measured_at != self.step_count:
            self._meas, self._diag = self.plant.measure(self.x, self.u, self.t)
            self._measured_at = self.step_count

    def diagnostics(self) -> dict[str, float]:
        self._measure()
        return dict(zip(DIAGNOSTICS, self._diag.tolist(), strict=True))

    # --- what the links carry out -------------------------------------------------------------

    def hil_sample(self) -> HilSample:
        self._measure()
        m = self._meas.tolist()
        return hil_sample(
            self.t,
            m[MEAS_POS],
            m[MEAS_VEL],
            m[MEAS_ACC],
            m[MEAS_H],
            self.x[QUAT].tolist(),
            m[MEAS_RATES],
            float(self._diag[D["airspeed"]]),
            self.params,
        )

    def drive_state(self) -> DriveState:
        self._measure()
        return DriveState(
            self.time_usec,
            float(self.x[DRUM_ANGLE]),
            float(self.x[DRUM_SPEED]),
            float(self._diag[D["tether_force"]]),
        )

    def anemometer(self) -> Anemometer:
        """Wind speed at the ground station's mast (reference height above the pad)."""
        w = self.params.wind
        wx, wy, _ = wind_velocity(
            0.0,
            0.0,
            w.reference_height,
            self.t,
            w.speed,
            w.shear_exponent,
            w.reference_height,
            w.min_height,
            w.turbulence_intensity * w.speed,
            self._modes,
        )
        f = self.params.faults  # the gust front reaches the mast at the same instant as the drone
        wx += gust_speed(self.t, f.gust_amplitude, f.gust_start, f.gust_duration)
        return Anemometer(self.time_usec, math.hypot(wx, wy))

    def truth(self) -> Truth:
        self._measure()
        return Truth(self.time_usec, tuple(self.x.tolist() + self._diag.tolist()))

    # --- what comes back ------------------------------------------------------------------------

    def apply_actuators(self, a: ActuatorControls) -> None:
        self.u[ROTOR_CMD] = a.rotor_speeds(self.params)
        self.u[SURFACES] = a.surfaces()
        self._measured_at = -1  # the diagnostics depend on the inputs

    def apply_torque(self, cmd: DriveCommand) -> None:
        self.u[WINCH_TORQUE] = cmd.torque
        self._measured_at = -1

    def advance(self, to_step: int) -> None:
        """Integrate with the inputs held up to physics step ``to_step``."""
        n = to_step - self.step_count
        if n <= 0:
            return
        self.x = self.plant.step(self.x, self.u, self.t, n)
        self.step_count = to_step
        if not math.isfinite(float(self.x.sum())):  # NaN and inf propagate into the sum
            raise FloatingPointError(f"plant state not finite at t = {self.t:.3f} s")

    # --- the log ------------------------------------------------------------------------------

    def log_row(self) -> list[float]:
        self._measure()
        m, d = self._meas, self._diag
        H = m[MEAS_H].reshape(3, 3)
        x, y, z = m[MEAS_POS].tolist()
        return [
            self.t,
            x,
            y,
            z,
            *m[MEAS_VEL].tolist(),
            *hover_euler_from_dcm(H).tolist(),
            *flight_euler_from_dcm(H).tolist(),
            *m[MEAS_RATES].tolist(),
            *(self.x[ROTORS] / RPM_TO_RAD_S).tolist(),
            d[D["airspeed"]],
            d[D["alpha"]],
            d[D["beta"]],
            d[D["cL"]],
            d[D["cD"]],
            math.atan2(z, math.hypot(x, y)),
            math.atan2(y, x),
            d[D["tether_length"]],
            d[D["distance"]],
            d[D["tether_force"]],
            d[D["reel_speed"]],
            d[D["winch_torque"]],
            d[D["winch_power"]],
            float(self.x[WINCH_ENERGY]),
            d[D["rotor_power"]],
            d[D["ground_normal"]],
            d[D["wind_x"]],
            d[D["wind_y"]],
            d[D["wind_z"]],
            d[D["elongation"]],
            d[D["tether_intact"]],
        ]
