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
from links.hil import ActuatorControls, HilSample
from links.winch import Anemometer, DriveCommand, DriveState, Truth
from sim.hil_encoding import hil_sample
from sim.plant import (
    ACTUATOR_CMD,
    DIAGNOSTICS,
    DRUM_ANGLE,
    DRUM_SPEED,
    MEAS_H,
    MEAS_POS,
    MEAS_RATES,
    MEAS_VEL,
    N_DIAG,
    N_INPUT,
    N_MEAS,
    ROTORS,
    WINCH_ENERGY,
    WINCH_TORQUE,
    D,
    Plant,
    initial_state,
    measure_packed,
    rk4_steps_packed,
)
from sim.wind import gust_speed, turbulence_modes, wind_velocity

_AIRSPEED, _TETHER_FORCE = D["airspeed"], D["tether_force"]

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


def _diagnostic_run(first: str, last: str) -> list[int]:
    """Indices in the diagnostics vector D of the log columns ``first`` .. ``last`` (one run of
    PLANT_COLUMNS, so the row builder and the header cannot disagree)."""
    names = PLANT_COLUMNS[PLANT_COLUMNS.index(first) : PLANT_COLUMNS.index(last) + 1]
    return [D[n] for n in names]


#: Diagnostics in the log rows, by index (the row is built every log instant).
_AERO_COLUMNS = _diagnostic_run("airspeed", "cD")
_TETHER_COLUMNS = _diagnostic_run("tether_length", "winch_power")
_LAST_COLUMNS = _diagnostic_run("rotor_power", "tether_intact")


class Simulator:
    def __init__(self, params: Params, x0: np.ndarray | None = None) -> None:
        self.params = params
        self.plant = Plant(params)
        self.schedule = Schedule.from_params(params)
        self.x = initial_state(params) if x0 is None else np.array(x0, dtype=float)
        self.u = np.zeros(N_INPUT)
        self.step_count = 0
        self._measured_at = -1
        # measurement buffers, refilled in place (every value is rewritten at each measurement)
        self._meas = np.zeros(N_MEAS)
        self._diag = np.zeros(N_DIAG)
        w = params.wind
        self._modes = turbulence_modes(w)

    def load_kernels(self) -> None:
        """Load every compiled kernel the simulation calls from the cache, or compile it (the
        first run after an install or a change of sim/: about half a minute), by flying a copy
        one controller period (this simulator is unchanged). A real-time plant must do this
        before its first sample: compiling inside the loop froze simulated time at 0 while the
        peers ran on."""
        twin = Simulator(self.params, self.x)
        twin.hil_sample()
        twin.drive_state()
        twin.truth()
        twin.anemometer()
        twin.log_row()
        twin.advance(twin.schedule.next_event(0))

    @property
    def t(self) -> float:
        return self.step_count * self.plant.dt

    @property
    def time_usec(self) -> int:
        return self.schedule.time_usec(self.step_count)

    def _measure(self) -> None:
        if self._measured_at != self.step_count:
            # Plant.measure without its argument conversions and fresh output arrays
            measure_packed(self.x, self.u, self.t, *self.plant.packed, self._meas, self._diag)
            self._measured_at = self.step_count

    def diagnostics(self) -> dict[str, float]:
        self._measure()
        return dict(zip(DIAGNOSTICS, self._diag.tolist(), strict=True))

    # --- what the links carry out -------------------------------------------------------------

    def hil_sample(self) -> HilSample:
        self._measure()
        return hil_sample(self.t, self._meas, self.x, self._diag[_AIRSPEED].item(), self.params)

    def drive_state(self) -> DriveState:
        self._measure()
        return DriveState(
            self.time_usec,
            float(self.x[DRUM_ANGLE]),
            float(self.x[DRUM_SPEED]),
            self._diag[_TETHER_FORCE].item(),
        )

    def anemometer(self) -> Anemometer:
        """Wind speed at the ground station's mast (reference height above the pad)."""
        return self._anemometer_at(self.step_count)

    def anemometer_history(self, duration: float) -> list[Anemometer]:
        """The mast's readings at the mission's instants of the ``duration`` [s] before t = 0,
        oldest first: what the ground station saw of the wind before the run began (the wind is
        a function of time, before 0 as after; the supervisor's gust estimate starts from it)."""
        period = self.schedule.mission
        count = math.ceil(duration * self.params.simulation.physics_rate / period - 1e-9)
        return [self._anemometer_at(-n * period) for n in range(count, 0, -1)]

    def _anemometer_at(self, step: int) -> Anemometer:
        t = step * self.plant.dt
        w = self.params.wind
        wx, wy, _ = wind_velocity(
            0.0,
            0.0,
            w.reference_height,
            t,
            w.speed,
            w.shear_exponent,
            w.reference_height,
            w.min_height,
            w.turbulence_intensity * w.speed,
            self._modes,
        )
        f = self.params.faults  # the gust front reaches the mast at the same instant as the drone
        wx += gust_speed(t, f.gust_amplitude, f.gust_start, f.gust_duration)
        return Anemometer(self.schedule.time_usec(step), math.hypot(wx, wy))

    def truth(self) -> Truth:
        self._measure()
        return Truth(self.time_usec, tuple(self.x.tolist() + self._diag.tolist()))

    # --- what comes back ------------------------------------------------------------------------

    def apply_actuators(self, a: ActuatorControls) -> None:
        self.u[ACTUATOR_CMD] = a.commands(self.params)  # rotor speeds [rad/s], surfaces
        self._measured_at = -1  # the diagnostics depend on the inputs

    def apply_torque(self, cmd: DriveCommand) -> None:
        self.u[WINCH_TORQUE] = cmd.torque
        self._measured_at = -1

    def advance(self, to_step: int) -> None:
        """Integrate with the inputs held up to physics step ``to_step``."""
        n = to_step - self.step_count
        if n <= 0:
            return
        # Plant.step without its argument conversions: a fresh state array, advanced in place
        x = self.x.copy()
        plant = self.plant
        total = rk4_steps_packed(
            x, self.u, self.t, plant.dt, n, *plant.packed, self._meas, self._diag
        )
        self.x = x
        self.step_count = to_step
        self._measured_at = to_step  # the kernel measured the end state with these inputs
        if not math.isfinite(total):  # the state's sum: NaN and inf propagate into it
            raise FloatingPointError(f"plant state not finite at t = {self.t:.3f} s")

    # --- the log ------------------------------------------------------------------------------

    def log_row(self) -> list[float]:
        self._measure()
        m, d, xs = self._meas.tolist(), self._diag.tolist(), self.x.tolist()
        h = m[MEAS_H]
        H = (h[0:3], h[3:6], h[6:9])  # rows of H_BF, plain floats
        x, y, z = m[MEAS_POS]
        return [
            self.t,
            x,
            y,
            z,
            *m[MEAS_VEL],
            *hover_euler_from_dcm(H).tolist(),
            *flight_euler_from_dcm(H).tolist(),
            *m[MEAS_RATES],
            *[w / RPM_TO_RAD_S for w in xs[ROTORS]],
            *[d[i] for i in _AERO_COLUMNS],
            math.atan2(z, math.hypot(x, y)),
            math.atan2(y, x),
            *[d[i] for i in _TETHER_COLUMNS],
            xs[WINCH_ENERGY],
            *[d[i] for i in _LAST_COLUMNS],
        ]
