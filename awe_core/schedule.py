"""When each component runs, in physics steps: the one timetable the in-process runner and every
process of the stack share (so lockstep reproduces the in-process run).

The plant steps at simulation.physics_rate. The flight software, the winch controller and the
mission (supervisor) run on exact multiples of the physics step; the mission's instants are also
flight-software and winch instants (it talks to both in the same tick), and log rows are written at
flight-software instants.
"""

from __future__ import annotations

from dataclasses import dataclass

from awe_core.params import ConfigError, Params


def _period(physics_rate: float, rate: float, key: str, unit_rate: float, unit: str) -> int:
    steps = physics_rate / rate
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ConfigError(f"{key}: must divide simulation.physics_rate ({physics_rate:g} Hz)")
    n = round(steps)
    unit_steps = round(physics_rate / unit_rate)
    if n % unit_steps:
        raise ConfigError(f"{key}: {rate:g} Hz must divide {unit} ({unit_rate:g} Hz)")
    return n


@dataclass(frozen=True)
class Schedule:
    """Periods in physics steps of the flight software, winch controller, mission and log."""

    physics_rate: float
    fsw: int
    winch: int
    mission: int
    log: int

    @staticmethod
    def from_params(params: Params) -> Schedule:
        rate = params.simulation.physics_rate
        fsw = _period(rate, params.control.rate_hz, "control.rate_hz", rate, "the physics rate")
        winch = _period(
            rate, params.low_force.rate_hz, "low_force.rate_hz", rate, "the physics rate"
        )
        if params.winch_control.rate_hz != params.low_force.rate_hz:
            raise ConfigError(
                "winch_control.rate_hz: must equal low_force.rate_hz (one controller)"
            )
        mission = _period(
            rate,
            params.supervisor.rate_hz,
            "supervisor.rate_hz",
            params.control.rate_hz,
            "control.rate_hz",
        )
        if mission % winch:
            raise ConfigError(
                f"supervisor.rate_hz: {params.supervisor.rate_hz:g} Hz must divide "
                f"low_force.rate_hz ({params.low_force.rate_hz:g} Hz)"
            )
        log = _period(
            rate,
            params.simulation.log_rate,
            "simulation.log_rate",
            params.control.rate_hz,
            "control.rate_hz",
        )
        return Schedule(rate, fsw, winch, mission, log)

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_rate

    def time_usec(self, step: int) -> int:
        return round(step * 1e6 / self.physics_rate)

    def step_of(self, time_usec: int) -> int:
        return round(time_usec * self.physics_rate / 1e6)

    def next_event(self, step: int) -> int:
        """The first step after ``step`` at which a controller runs."""
        fsw, winch = self.fsw, self.winch  # (written out: it runs at every controller instant)
        a, b = (step // fsw + 1) * fsw, (step // winch + 1) * winch
        return a if a <= b else b
