"""What a sweep flies and what it makes of the results, as pure functions: the grid (wind speeds x
reentry strategies x the values of any parameters varied with ``--vary``), the Monte Carlo draws
of model errors and wind around each grid point, one table row per run, the power curve's points
and the Markdown score report.

Monte Carlo draws are truncated normal distributions, cut at ``TRUNCATION`` standard deviations
as Makani's crosswind Monte Carlo did (DESIGN notes §1.7); each run's draws come from its own
generator seeded by (seed, run index), so a run's parameters do not depend on how many runs the
sweep has nor on the order the cluster flies them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import Any

import numpy as np

from awe_core.params import ConfigError, Params, params_from_dict, params_to_dict

STRATEGIES = ("free-flight", "rotation", "climb-descend")
#: Draws are cut at this many standard deviations.
TRUNCATION = 2.0


@dataclass(frozen=True)
class Normal:
    """A truncated normal draw: mean, standard deviation (cut at TRUNCATION sigma)."""

    mean: float
    sigma: float


#: Monte Carlo: the parameter each draw sets (group.name[index]) and its distribution; the wind's
#: mean is the grid point's speed. Inertia scales per principal axis; the CG offset per axis of B.
MONTE_CARLO: dict[str, Normal] = {
    "plant_errors.mass_scale": Normal(1.0, 0.014),
    "plant_errors.inertia_scale[0]": Normal(1.0, 0.025),
    "plant_errors.inertia_scale[1]": Normal(1.0, 0.010),
    "plant_errors.inertia_scale[2]": Normal(1.0, 0.022),
    "plant_errors.lift_scale": Normal(1.0, 0.05),
    "plant_errors.drag_offset": Normal(0.0, 0.01),
    "plant_errors.cg_offset[0]": Normal(0.0, 0.025),
    "plant_errors.cg_offset[1]": Normal(0.0, 0.025),
    "plant_errors.cg_offset[2]": Normal(0.0, 0.025),
    "wind.speed": Normal(0.0, 0.5),  # around the grid point's speed
}
#: Monte Carlo with the inflow law on (propellers.zero_thrust_pitch > 0): the plant's rotor
#: pitches against the ones the mixer designs on.
ROTOR_PITCH_ERROR = Normal(1.0, 0.05)
#: Columns of the run table that say what a run flew (every row has them).
FACTORS = (
    "mass_scale",
    "inertia_scale_x",
    "inertia_scale_y",
    "inertia_scale_z",
    "lift_scale",
    "drag_offset",
    "cg_offset_x",
    "cg_offset_y",
    "cg_offset_z",
    "rotor_pitch_scale",
    "wind_speed",
    "turbulence_intensity",
    "turbulence_seed",
)
#: Summary numbers copied into the run table.
SUMMARY_KEYS = (
    "completed",
    "failure",
    "completed_cycles",
    "mean_cycle_power_w",
    "mean_traction_power_w",
    "cycle_efficiency",
    "net_mean_cycle_power_w",
    "loyd_bound_w",
    "max_tether_force_n",
    "touchdown_speed_mps",
    "duration_s",
)


def parse_values(text: str) -> list[float]:
    """``LO:HI:STEP`` (HI included when on the grid) or ``V,V,...`` or ``V`` -> the values."""
    try:
        if ":" in text:
            lo, hi, step = (float(v) for v in text.split(":"))
            if step <= 0 or hi < lo:
                raise ValueError
            n = math.floor((hi - lo) / step + 1e-9) + 1
            return [round(lo + i * step, 10) for i in range(n)]
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{text!r}: expected LO:HI:STEP with STEP > 0, or V,V,...") from None


#: Parameters that ``--vary`` may not name: the grid's own axes (--wind, --strategy).
GRID_AXES = {"wind.speed": "--wind", "supervisor.strategy": "--strategy"}


def drawn_keys(base: Params) -> set[str]:
    """The parameters a Monte Carlo draw around ``base`` sets (so that a ``--vary`` of one would
    be drawn over): the keys of :func:`draw` itself."""
    return set(draw(0, 0, 0.0, 0.0, base))


def parse_vary(text: str, base: Params) -> tuple[str, list[Any]]:
    """``GROUP.NAME=VALUES`` -> (``GROUP.NAME``, the values). VALUES as :func:`parse_values` for a
    number (whole numbers for an integer parameter), ``A,B,...`` for a choice; each value is
    checked in the tree ``base`` (ConfigError naming the key and the bad value)."""
    key, sep, values_text = (part.strip() for part in text.partition("="))
    group, dot, name = key.partition(".")
    if not sep or not dot or not values_text:
        raise ConfigError(f"--vary {text!r}: expected GROUP.NAME=LO:HI:STEP or GROUP.NAME=V,V,...")
    if key in GRID_AXES:
        raise ConfigError(f"--vary {key}: the grid's own axis, use {GRID_AXES[key]}")
    tree = params_to_dict(base)
    if group not in tree or name not in tree[group]:
        known = ", ".join(tree) if group not in tree else ", ".join(tree[group])
        raise ConfigError(f"--vary {key}: unknown parameter (known: {known})")
    current = tree[group][name]
    if isinstance(current, bool) or not isinstance(current, int | float | str):
        raise ConfigError(f"--vary {key}: only a number or a choice can be varied")
    if isinstance(current, str):
        values: list[Any] = [v.strip() for v in values_text.split(",")]
    else:
        try:
            values = parse_values(values_text)
        except ValueError as exc:
            raise ConfigError(f"--vary {key}: {exc}") from None
        if isinstance(current, int):
            if any(v != int(v) for v in values):
                raise ConfigError(f"--vary {key}: an integer parameter, got {values_text!r}")
            values = [int(v) for v in values]
    if len(set(values)) != len(values):
        raise ConfigError(f"--vary {key}: a value is listed twice in {values_text!r}")
    for v in values:
        try:
            apply_overrides(base, {key: v})
        except ConfigError as exc:  # a value out of range
            raise ConfigError(f"--vary {exc}") from None
    return key, values


def parse_strategies(text: str) -> list[str]:
    """``all`` or a comma-separated list of reentry strategies."""
    if text == "all":
        return list(STRATEGIES)
    names = [s.strip() for s in text.split(",")]
    for s in names:
        if s == "all":
            raise ValueError(f"{text!r}: 'all' stands alone (or list: {', '.join(STRATEGIES)})")
        if s not in STRATEGIES:
            raise ValueError(f"{s!r}: not a strategy (all, {', '.join(STRATEGIES)})")
    return names


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its id, grid point, sample number and parameter overrides
    (``{"group.name": value}``, vectors whole); ``point``: the varied parameters' values of its
    grid point (``{"group.name": value}``, empty without ``--vary``)."""

    run_id: str
    strategy: str
    wind: float
    sample: int
    overrides: Mapping[str, Any] = field(default_factory=dict)
    point: Mapping[str, Any] = field(default_factory=dict)


def point_label(strategy: str, point: Mapping[str, Any]) -> str:
    """A grid point's name in the power curve and the report: the strategy, then each varied
    parameter, e.g. ``free-flight, tethered.target_elevation=0.45``."""
    return ", ".join([strategy, *(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                  for k, v in point.items())])  # fmt: skip


def truncated_normal(rng: np.random.Generator, d: Normal) -> float:
    """One draw of ``d`` cut at TRUNCATION sigma (by rejection: exact, and at 2 sigma it keeps
    95 % of the draws)."""
    if d.sigma == 0:
        return d.mean
    while True:
        z = float(rng.standard_normal())
        if abs(z) <= TRUNCATION:
            return d.mean + d.sigma * z


def draw(seed: int, index: int, wind: float, turbulence: float, base: Params) -> dict[str, Any]:
    """The Monte Carlo overrides of run ``index`` of a sweep seeded ``seed``."""
    rng = np.random.default_rng([seed, index])
    values: dict[str, Any] = {}
    vectors = {
        "plant_errors.inertia_scale": list(base.plant_errors.inertia_scale),
        "plant_errors.cg_offset": list(base.plant_errors.cg_offset),
    }
    for key, dist in MONTE_CARLO.items():
        x = truncated_normal(rng, dist)
        if "[" in key:
            name, i = key[:-1].split("[")
            vectors[name][int(i)] = x
        elif key == "wind.speed":
            values[key] = max(0.0, wind + x)
        else:
            values[key] = x
    values.update({k: tuple(v) for k, v in vectors.items()})
    values["wind.turbulence_intensity"] = turbulence
    values["wind.turbulence_seed"] = int(rng.integers(0, 2**31 - 1))
    if base.propellers.zero_thrust_pitch > 0.0:
        # drawn last, so that the draws above stay the same for a seed with the paper's rotors
        values["plant_errors.rotor_pitch_scale"] = truncated_normal(rng, ROTOR_PITCH_ERROR)
    return values


def plan_runs(
    winds: Sequence[float],
    strategies: Sequence[str],
    samples: int = 0,
    seed: int = 0,
    turbulence: float = 0.05,
    base: Params | None = None,
    varied: Sequence[tuple[str, Sequence[Any]]] = (),
) -> list[RunSpec]:
    """The runs of a sweep: every (strategy, wind, varied values) of the grid once (``samples``
    = 0), or ``samples`` Monte Carlo draws around each. ``varied``: (``group.name``, values)
    pairs (:func:`parse_vary`); the grid takes every combination of their values. Without them
    the run ids and draws are those of a plain (strategy, wind) grid."""
    base = Params() if base is None else base
    keys = [k for k, _ in varied]
    points = [dict(zip(keys, combo, strict=True)) for combo in product(*(v for _, v in varied))]
    runs: list[RunSpec] = []
    for strategy in strategies:
        for wind in winds:
            for point in points:
                for sample in range(max(samples, 1)):
                    index = len(runs)
                    overrides: dict[str, Any] = {
                        "supervisor.strategy": strategy,
                        "wind.speed": wind,
                        **point,
                    }
                    if samples > 0:
                        overrides.update(draw(seed, index, wind, turbulence, base))
                    runs.append(RunSpec(f"r{index:04d}", strategy, wind, sample, overrides, point))
    return runs


def apply_overrides(base: Params, overrides: Mapping[str, Any]) -> Params:
    """``base`` with ``{"group.name": value}`` overrides (validated like any tree)."""
    tree = params_to_dict(base)
    for key, value in overrides.items():
        group, name = key.split(".")
        tree[group][name] = list(value) if isinstance(value, tuple) else value
    return params_from_dict(tree)


def factors(params: Params) -> dict[str, Any]:
    """What a run flew, as the run table's factor columns."""
    e, w = params.plant_errors, params.wind
    return dict(
        zip(
            FACTORS,
            (
                e.mass_scale,
                *e.inertia_scale,
                e.lift_scale,
                e.drag_offset,
                *e.cg_offset,
                e.rotor_pitch_scale,
                w.speed,
                w.turbulence_intensity,
                w.turbulence_seed,
            ),
            strict=True,
        )
    )


def table_row(
    spec: RunSpec, params: Params, summary: Mapping[str, Any], run_folder: str
) -> dict[str, Any]:
    """One row of the run table: id, grid point, factors, summary numbers and scores."""
    row: dict[str, Any] = {
        "run_id": spec.run_id,
        "strategy": spec.strategy,
        "wind": float(spec.wind),
        **spec.point,
        "sample": spec.sample,
    }
    row.update(factors(params))
    for key in SUMMARY_KEYS:
        v = summary.get(key)
        row[key] = float(v) if isinstance(v, int | float) and not isinstance(v, bool) else v
    row["completed"] = bool(summary.get("completed", False))
    row["failure"] = summary.get("failure")
    for name, s in (summary.get("scores") or {}).items():
        row[f"score_{name}"] = _num(s["score"])
        row[f"value_{name}"] = _num(s["value"])
    row["worst_score"] = summary.get("worst_score")
    row["failed_scores"] = ",".join(summary.get("failed_scores") or [])
    row["run_folder"] = run_folder
    return row


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def row_label(row: Mapping[str, Any], varied: Sequence[str] = ()) -> str:
    """:func:`point_label` of a table row, whose ``varied`` columns hold its grid point."""
    return point_label(row["strategy"], {k: row[k] for k in varied})


def power_curve(
    rows: Sequence[Mapping[str, Any]],
    key: str = "mean_cycle_power_w",
    varied: Sequence[str] = (),
) -> dict[str, list[tuple[float, float]]]:
    """Per strategy, or per strategy and values of the ``varied`` columns (:func:`row_label`):
    (wind, mean of ``key`` over that wind's runs where it is a number) points [m/s, W]; by
    default the mean cycle power (runs with a cycle)."""
    curve: dict[str, dict[float, list[float]]] = {}
    for r in rows:
        p = r.get(key)
        if p is None or not math.isfinite(p):
            continue
        curve.setdefault(row_label(r, varied), {}).setdefault(r["wind"], []).append(p)
    return {
        s: sorted((w, float(np.mean(ps))) for w, ps in by_wind.items())
        for s, by_wind in curve.items()
    }


def run_badness(row: Mapping[str, Any], severities: Mapping[str, int]) -> float:
    """How bad a run is: an incomplete run first, then its largest severity x score."""
    worst = 0.0
    for name, sev in severities.items():
        s = row.get(f"score_{name}")
        if s is not None and math.isfinite(s):
            worst = max(worst, sev * s)
    return worst + (1000.0 if not row.get("completed") else 0.0)


def report_markdown(
    rows: Sequence[Mapping[str, Any]],
    severities: Mapping[str, int],
    title: str,
    n_worst: int = 5,
    varied: Sequence[str] = (),
) -> str:
    """The sweep's score report: counts, the power curve table (a line per strategy and values
    of the ``varied`` parameters), failures per score and the worst runs with their worst
    scores."""
    n = len(rows)
    done = sum(1 for r in rows if r.get("completed"))
    lines = [f"# {title}", "", f"{n} runs, {done} completed the mission.", ""]
    curve = power_curve(rows, varied=varied)
    if curve:
        winds = sorted({w for pts in curve.values() for w, _ in pts})
        lines += ["## Mean cycle power [W]", ""]
        lines.append("| strategy | " + " | ".join(f"{w:g} m/s" for w in winds) + " |")
        lines.append("|---|" + "---|" * len(winds))
        for s, pts in curve.items():
            by = dict(pts)
            cells = [f"{by[w]:.0f}" if w in by else "-" for w in winds]
            lines.append(f"| {s} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## Failed scores",
        "",
        "| score | severity | runs failed | runs scored |",
        "|---|---|---|---|",
    ]
    for name, sev in severities.items():
        vals = [r.get(f"score_{name}") for r in rows]
        scored = [v for v in vals if v is not None and math.isfinite(v)]
        lines.append(f"| `{name}` | {sev} | {sum(1 for v in scored if v > 1.0)} | {len(scored)} |")
    ranked = sorted(rows, key=lambda r: (-run_badness(r, severities), r["run_id"]))[:n_worst]
    lines += ["", f"## The {len(ranked)} worst runs", ""]
    lines += [
        f"| run | {'grid point' if varied else 'strategy'} | wind [m/s] | completed | worst score "
        "| score | failed scores | folder |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in ranked:
        w = r.get("worst_score")
        s = r.get(f"score_{w}") if w else None
        lines.append(
            f"| {r['run_id']} | {row_label(r, varied)} | {r['wind_speed']:.2f} | "
            f"{'yes' if r.get('completed') else 'no: ' + str(r.get('failure'))} | {w or '-'} | "
            f"{'-' if s is None or not math.isfinite(s) else f'{s:.2f}'} | "
            f"{r.get('failed_scores') or '-'} | {r['run_folder']} |"
        )
    return "\n".join(lines) + "\n"
