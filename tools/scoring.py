"""Scores of a run (after Makani's batch-simulation scoring, DESIGN notes §1.7, and the winch
performance indicators of WinchControllers.jl, §2.3): pure functions of a run log's columns, its
summary and the parameter tree.

Each score reduces one quantity to a number over the phases where it matters, then maps it
linearly onto a score: 0 at the *good* limit, 1 at the *bad* limit (larger is worse; values better
than the good limit score 0; beyond the bad limit the score exceeds 1 and the run fails that
score). A score with no sample in its phases is not applicable (value and score NaN). Severity
says how much a failure matters: 1 performance, 2 operation, 3 safety. The limits are the table
:data:`SCORES` (docs/workbench.md prints it); the tether-force margin is relative to the
tether's breaking force from the parameter tree.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from awe_core.params import Params
from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase, WinchMode
from groundstation.winch_laws import generation_constant

Log = Mapping[str, np.ndarray]

#: Phases of taut-tether flight and the crosswind phases around it.
TETHERED = ("TRANSITION_TO_GENERATION", "TRACTION", "REENTRY", "TRANSITION_TO_TRACTION")
AIRBORNE = (*TETHERED, "TRANSITION_TO_HOVER", "LANDING_GLIDE")


@dataclass(frozen=True)
class ScoreSpec:
    """One score: what it measures, its unit, good and bad limits, severity and phases."""

    name: str
    description: str
    unit: str
    good: float
    bad: float
    severity: int
    phases: tuple[str, ...]


@dataclass(frozen=True)
class Score:
    """A score of one run: the spec's fields, the measured value and the normalised score."""

    name: str
    description: str
    unit: str
    good: float
    bad: float
    severity: int
    phases: tuple[str, ...]
    value: float
    score: float

    @property
    def failed(self) -> bool:
        return self.score > 1.0

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["phases"] = list(self.phases)
        d["failed"] = self.failed
        return d


#: The score table: name, meaning, unit, good, bad, severity, phases.
SCORES: tuple[ScoreSpec, ...] = (
    ScoreSpec(
        "tether_force_margin",
        "smallest margin to the tether's breaking force, (F_max - F) / F_max",
        "-", 0.5, 0.1, 3, TETHERED,
    ),
    ScoreSpec(
        "min_height", "lowest height of the CG in crosswind flight", "m", 20.0, 5.0, 3, AIRBORNE
    ),
    ScoreSpec(
        "velocity_angle_error",
        "RMS velocity-angle tracking error |nu_ref - nu| in taut-tether flight, after each new "
        "target from the first instant within 5 deg (the turn towards it excluded)",
        "deg", 2.0, 10.0, 1, ("TRACTION",),
    ),
    ScoreSpec(
        "turn_share",
        "share of taut-tether flight spent turning towards a new target: from each side "
        "switch or step of nu_ref until |nu_ref - nu| first comes within 5 deg",
        "-", 0.5, 0.8, 1, ("TRACTION",),
    ),
    ScoreSpec(
        "hover_drift",
        "largest horizontal distance from the hover set-point in the vertical climb and descent, "
        "once within 0.5 m of it (the descent starts up to 2 m off, the pad gate's radius)",
        "m", 0.5, 3.0, 1, ("TAKEOFF", "LANDING"),
    ),
    ScoreSpec(
        "touchdown_speed", "speed at the first ground contact of the landing",
        "m/s", 0.3, 1.0, 2, ("LANDING",),
    ),
    ScoreSpec(
        "mean_cycle_power",
        "mean winch power over the pumping cycles (> 0 generating)",
        "W", 500.0, 0.0, 2, ("TRACTION", "REENTRY", "TRANSITION_TO_TRACTION"),
    ),
    ScoreSpec(
        "winch_force_error",
        "max |F - F_set| / F_max under the generation law, F_set = k lambda'^2 / r_w within "
        "[min_force, max_force] (WinchControllers.jl's relative force error)",
        "-", 0.05, 0.25, 1, ("TRACTION",),
    ),
)  # fmt: skip
SPECS: dict[str, ScoreSpec] = {s.name: s for s in SCORES}


def normalised(value: float, good: float, bad: float) -> float:
    """0 at ``good``, 1 at ``bad``, linear between, 0 for anything better than ``good``."""
    if not math.isfinite(value):
        return math.nan
    return max(0.0, (value - good) / (bad - good))


def in_phases(log: Log, phases: tuple[str, ...]) -> np.ndarray:
    """Mask of the rows whose phase is one of ``phases`` (names of groundstation Phase)."""
    return np.isin(log["phase"], [int(Phase[p]) for p in phases])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def tether_force_margin(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    f_max = params.tether.breaking_force
    return float(np.min((f_max - log["tether_force"][on]) / f_max)) if on.any() else math.nan


def min_height(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    return float(np.min(log["z"][on])) if on.any() else math.nan


def _runs_from_first_within(
    values: np.ndarray, limit: float, new_run: np.ndarray
) -> list[tuple[int, int | None, int]]:
    """(begin, first, end) of each run of ``values``: a run starts at row 0 and wherever
    ``new_run`` (one flag per row after the first) is set; ``first`` is its first row below
    ``limit``, None if it never gets there."""
    starts = np.flatnonzero(np.r_[True, new_run])
    runs = []
    for begin, end in zip(starts.tolist(), np.r_[starts[1:], values.size].tolist(), strict=True):
        within = np.flatnonzero(values[begin:end] < limit)
        runs.append((begin, begin + int(within[0]) if within.size else None, end))
    return runs


#: |nu_ref - nu| [rad] below which the turn towards a new target counts as done.
SETTLED_NU_ERROR = math.radians(5.0)
#: Step of nu_ref between two log rows [rad] that marks a new target (nu_ref's own motion
#: towards a target is below 0.2 deg a row at 50 Hz; a side switch steps it by 150-180 deg).
TARGET_STEP = math.radians(10.0)


def nu_tracking(log: Log, on: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The taut-tether rows in ``on`` (indices into the log), their velocity-angle errors
    nu_ref - nu [rad, wrapped] and a mask of those settled: after each new target, from the first
    row within SETTLED_NU_ERROR on. A new target is a side switch (the ``half_figures`` count
    changes), a step of nu_ref by more than TARGET_STEP (a new pattern, e.g. a traction after a
    rotation) or a gap in the rows. None without taut-tether rows.

    Each side switch steps nu_ref by 150-180 deg into a down-loop, which the drone turns at
    what its side force allows (5-7 s at 7 m/s): the turn and the tracking are two measures."""
    rows = np.flatnonzero(on & (log["mode"] == int(FlightMode.TETHERED)))
    if rows.size == 0:
        return None
    nu_ref = log["nu_ref"][rows]
    err = _wrap(nu_ref - log["nu"][rows])
    new_target = (
        (np.diff(rows) != 1)
        | (np.diff(log["half_figures"][rows]) != 0)
        | (np.abs(_wrap(np.diff(nu_ref))) > TARGET_STEP)
    )
    settled = np.zeros(rows.size, dtype=bool)
    for _, first, end in _runs_from_first_within(np.abs(err), SETTLED_NU_ERROR, new_target):
        if first is not None:
            settled[first:end] = True
    return rows, err, settled


def velocity_angle_error(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    tracking = nu_tracking(log, on)
    if tracking is None or not tracking[2].any():
        return math.nan
    _, err, settled = tracking
    return float(np.degrees(np.sqrt(np.mean(err[settled] ** 2))))


def turn_share(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    tracking = nu_tracking(log, on)
    return math.nan if tracking is None else float(1.0 - np.mean(tracking[2]))


#: Horizontal distance [m] from the hover set-point within which a climb or descent is on it
#: (the good limit of hover_drift); drift is measured from then on.
ON_SETPOINT = 0.5


def hover_drift(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    on = on & np.isin(log["mode"], [int(FlightMode.HOVER), int(FlightMode.LAND)])
    on &= np.isfinite(log["x_ref"]) & np.isfinite(log["y_ref"])
    rows = np.flatnonzero(on)
    if rows.size == 0:
        return math.nan
    off = np.hypot(log["x"][rows] - log["x_ref"][rows], log["y"][rows] - log["y_ref"][rows])
    # each climb or descent from its first instant on the set-point (all of it if never)
    runs = _runs_from_first_within(off, ON_SETPOINT, np.diff(rows) != 1)
    return max(
        float(np.max(off[begin if first is None else first : end])) for begin, first, end in runs
    )


def touchdown_speed(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    contact = np.flatnonzero(on & (log["ground_normal"] > 0.0))
    if len(contact) == 0:
        return math.nan
    # the row before contact: the speed it hit the ground with (contact stops it within a step)
    i = max(int(contact[0]) - 1, 0)
    return float(math.sqrt(sum(float(log[c][i]) ** 2 for c in ("vx", "vy", "vz"))))


def mean_cycle_power(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    value = summary.get("mean_cycle_power_w")
    if value is None or (summary.get("completed_cycles") or 0) == 0:
        return math.nan
    return float(value)


def winch_force_error(log: Log, on: np.ndarray, summary: Mapping, params: Params) -> float:
    on = on & (log["winch_mode"] == int(WinchMode.GENERATION))
    if not on.any():
        return math.nan
    w, c = params.winch, params.winch_control
    drum_speed = np.maximum(log["reel_speed"][on], 0.0) / w.radius
    f_set = np.clip(
        generation_constant(params) * drum_speed**2 / w.radius, c.min_force, c.max_force
    )
    return float(np.max(np.abs(log["tether_force"][on] - f_set)) / params.tether.breaking_force)


MEASURES: dict[str, Callable[[Log, np.ndarray, Mapping, Params], float]] = {
    "tether_force_margin": tether_force_margin,
    "min_height": min_height,
    "velocity_angle_error": velocity_angle_error,
    "turn_share": turn_share,
    "hover_drift": hover_drift,
    "touchdown_speed": touchdown_speed,
    "mean_cycle_power": mean_cycle_power,
    "winch_force_error": winch_force_error,
}


def score_run(log: Log, summary: Mapping[str, Any], params: Params) -> list[Score]:
    """Every score of :data:`SCORES` for one run."""
    scores = []
    for spec in SCORES:
        value = MEASURES[spec.name](log, in_phases(log, spec.phases), summary, params)
        fields = asdict(spec)
        scores.append(Score(**fields, value=value, score=normalised(value, spec.good, spec.bad)))
    return scores


def worst(scores: list[Score]) -> Score | None:
    """The score that matters most: highest severity x score among the applicable ones."""
    applicable = [s for s in scores if math.isfinite(s.score)]
    return max(applicable, key=lambda s: (s.severity * s.score, s.severity), default=None)


def scores_summary(scores: list[Score]) -> dict[str, Any]:
    """What the run's summary shows: each score's value and score, the failures, the worst."""
    w = worst(scores)
    return {
        "scores": {s.name: {"value": s.value, "score": s.score} for s in scores},
        "failed_scores": [s.name for s in scores if s.failed],
        "worst_score": None if w is None else w.name,
    }


def scores_markdown() -> str:
    """The score table for docs/workbench.md (a test checks the docs against it)."""
    lines = [
        "| score | measures | unit | good | bad | severity | phases |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in SCORES:
        phases = ", ".join(s.phases)
        lines.append(
            f"| `{s.name}` | {s.description} | {s.unit} | {s.good:g} | {s.bad:g} | "
            f"{s.severity} | {phases} |"
        )
    return "\n".join(lines) + "\n"
