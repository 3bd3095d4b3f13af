"""The paper's calibration targets (DESIGN.md section 4: 7 m/s wind, free-flight reentry) checked
on flown pumping runs: what each target asks, the value a run flew, and whether it is inside.

The traction targets are taken over the traction rows after each traction phase's first figure
of eight (``half_figures >= 2``, the planner counts half figures from 0 in every traction), as
the paper's figures show the settled pattern. The paper states the traction and cycle targets
for its free-flight run; a run of another strategy gets them as ``None`` (not applicable), and
the common ones (cycles, landing, force limit, finite states, efficiency, Loyd's bound) apply to
every run. Runs of the three strategies at one wind speed are also ranked by cycle efficiency
(tools.strategy_comparison).

Pure: run logs, summaries and parameter trees in, checks out; :func:`calibration_command` reads
run folders and writes the table, ``calibration.json`` and ``calibration.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.params import Params
from groundstation.supervisor import Phase
from tools.run_log import RUN_LOG, read_run_log, read_run_params_toml
from tools.strategy_comparison import (
    PAPER_CYCLE_W,
    PAPER_EFFICIENCY,
    PAPER_TRACTION_W,
    as_number,
    comparison_row,
    ranking_verdict,
)

PNG = "calibration.png"
CALIBRATION_JSON = "calibration.json"
#: Half figures of eight flown in a traction before its rows count (the first figure is the
#: entry into the pattern).
SETTLED_HALF_FIGURES = 2
#: Run-log columns of the flown state that must stay finite (set-point columns are NaN where a
#: mode has no such set-point, by design).
STATE_COLUMNS = (
    "x", "y", "z", "vx", "vy", "vz", "p", "q", "r", "airspeed", "tether_force", "tether_length",
    "reel_speed", "winch_power", "winch_torque", "thrust",
    "rotor1_rpm", "rotor2_rpm", "rotor3_rpm", "rotor4_rpm",
)  # fmt: skip

Log = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Target:
    """One calibration target: the band [low, high] a run's value must be in (inf where open;
    ``above``: the value must exceed ``low``), the paper's own value where it gives one, and the
    strategies it applies to (None: all)."""

    name: str
    description: str
    unit: str
    low: float
    high: float
    paper: float | None = None
    strategies: tuple[str, ...] | None = None
    above: bool = False

    def holds(self, value: float) -> bool:
        """Whether ``value`` is inside the band (NaN never is)."""
        return bool((value > self.low if self.above else value >= self.low) and value <= self.high)


@dataclass(frozen=True)
class Check:
    """A target checked on one run: its value and whether it is inside (None: not applicable)."""

    name: str
    description: str
    unit: str
    low: float
    high: float
    above: bool
    paper: float | None
    value: float
    met: bool | None


FREE = ("free-flight",)
INF = math.inf
#: DESIGN.md section 4 and issue 4's "Done means" (7 m/s wind, default parameters).
TARGETS = (
    Target("completed_cycles", "pumping cycles completed", "-", 2, INF),
    Target("touchdown_speed", "touchdown speed", "m/s", 0.0, 0.5),
    Target("touchdown_distance", "touchdown distance from the pad", "m", 0.0, 2.0),
    Target("max_tether_force", "peak tether force, at most winch_control.max_force", "N", 0, INF),
    Target("non_finite_rows", "log rows with a non-finite state", "-", 0, 0),
    Target(
        "cycle_efficiency", "cycle efficiency (cycle / traction power)", "-", 0, INF, above=True
    ),
    Target("loyd_share", "traction power / loyd_bound_w", "-", 0.6, INF),
    Target("elevation_min", "traction elevation, lowest", "deg", 15.0, 30.0, None, FREE),
    Target("elevation_max", "traction elevation, highest", "deg", 15.0, 30.0, None, FREE),
    Target("azimuth_max", "traction |azimuth|, largest", "deg", 0.0, 40.0, None, FREE),
    Target("force_mean", "traction tether force, mean", "N", 400.0, 600.0, 500.0, FREE),
    Target("force_variation", "traction tether force, max - min", "N", 200, INF, None, FREE, True),
    Target("reel_out_mean", "traction reel-out speed, mean", "m/s", 1.5, 2.5, 2.0, FREE),
    Target(
        "traction_power",
        "mean traction power",
        "W",
        700.0,
        1100.0,
        PAPER_TRACTION_W["free-flight"],
        FREE,
    ),
    Target("cycle_power", "mean cycle power", "W", 450.0, INF, PAPER_CYCLE_W["free-flight"], FREE),
)


def settled_traction(log: Log) -> np.ndarray:
    """Rows of traction after each traction phase's first figure of eight."""
    return (log["phase"] == int(Phase.TRACTION)) & (log["half_figures"] >= SETTLED_HALF_FIGURES)


def _over(values: np.ndarray, reduce: Callable[[np.ndarray], float]) -> float:
    return float(reduce(values)) if values.size else math.nan


def run_values(log: Log, summary: Mapping[str, Any]) -> dict[str, float]:
    """The value of each target's quantity in one run (NaN where the run has none)."""
    on = settled_traction(log)
    force, reel = log["tether_force"][on], log["reel_speed"][on]
    elevation, azimuth = np.degrees(log["elevation"][on]), np.degrees(log["azimuth"][on])
    flown = np.column_stack([log[c] for c in STATE_COLUMNS])
    traction, loyd = (as_number(summary.get(k)) for k in ("mean_traction_power_w", "loyd_bound_w"))
    return {
        "completed_cycles": as_number(summary.get("completed_cycles")),
        "touchdown_speed": as_number(summary.get("touchdown_speed_mps")),
        "touchdown_distance": as_number(summary.get("touchdown_distance_m")),
        "max_tether_force": as_number(summary.get("max_tether_force_n")),
        "non_finite_rows": float(np.count_nonzero(~np.isfinite(flown).all(axis=1))),
        "cycle_efficiency": as_number(summary.get("cycle_efficiency")),
        "loyd_share": traction / loyd if loyd > 0.0 else math.nan,
        "elevation_min": _over(elevation, np.min),
        "elevation_max": _over(elevation, np.max),
        "azimuth_max": _over(np.abs(azimuth), np.max),
        "force_mean": _over(force, np.mean),
        "force_variation": _over(force, np.ptp),
        "reel_out_mean": _over(reel, np.mean),
        "traction_power": traction,
        "cycle_power": as_number(summary.get("mean_cycle_power_w")),
    }


def targets_for(params: Params) -> tuple[Target, ...]:
    """:data:`TARGETS` with the force limit of this parameter tree."""
    limit = params.winch_control.max_force
    return tuple(
        dataclasses.replace(t, high=limit) if t.name == "max_tether_force" else t for t in TARGETS
    )


def check_run(log: Log, summary: Mapping[str, Any], params: Params) -> list[Check]:
    """Every target checked on one run (a NaN value is not met: the run did not fly it)."""
    values = run_values(log, summary)
    strategy = params.supervisor.strategy
    checks = []
    for t in targets_for(params):
        value = values[t.name]
        applies = t.strategies is None or strategy in t.strategies
        met = t.holds(value) if applies else None
        checks.append(
            Check(t.name, t.description, t.unit, t.low, t.high, t.above, t.paper, value, met)
        )
    return checks


def tally(checks: Sequence[Check]) -> tuple[int, int, list[str]]:
    """How many of the targets that apply the run met, how many apply, and the missed ones'
    names."""
    applicable = [c for c in checks if c.met is not None]
    missed = [c.name for c in applicable if not c.met]
    return len(applicable) - len(missed), len(applicable), missed


def calibration_result(runs: Sequence[tuple[str, Log, Mapping[str, Any], Params]]) -> dict:
    """Checks of each run ``(label, log, summary, params)`` and, per wind speed with all three
    strategies, the paper's efficiency ranking (JSON-ready)."""
    rows = []
    for label, log, summary, params in runs:
        checks = check_run(log, summary, params)
        met, applicable, _ = tally(checks)
        rows.append(
            {
                "run": label,
                "strategy": params.supervisor.strategy,
                "wind_speed_mps": params.wind.speed,
                "met": met,
                "applicable": applicable,
                "checks": [asdict(c) for c in checks],
                "comparison": comparison_row(params.supervisor.strategy, summary),
            }
        )
    rankings = []
    for wind in sorted({r["wind_speed_mps"] for r in rows}):
        at_wind = [r["comparison"] for r in rows if r["wind_speed_mps"] == wind]
        if len({c["strategy"] for c in at_wind}) < len(at_wind):
            continue  # several runs of one strategy: no single ranking
        ok, text = ranking_verdict(at_wind)
        if ok is not None:
            rankings.append({"wind_speed_mps": wind, "as_paper": ok, "text": text})
    return {"runs": rows, "rankings": rankings, "paper_efficiency": PAPER_EFFICIENCY}


def _band(c: Mapping[str, Any]) -> str:
    lo, hi = c["low"], c["high"]
    if lo == hi:
        return f"= {lo:g}"
    if hi == INF:
        return f"> {lo:g}" if c["above"] else f">= {lo:g}"
    return f"<= {hi:g}" if lo == 0.0 else f"{lo:g} .. {hi:g}"


#: Column heads of the text table.
STRATEGY_ABBREVIATIONS = {"free-flight": "ff", "rotation": "rot", "climb-descend": "cd"}


def format_summary(result: Mapping[str, Any]) -> str:
    """The checks as a text table, one column per run (``!``: outside the band; in brackets:
    not a target of that run's strategy), then the rankings."""
    runs = result["runs"]
    columns = [
        f"{STRATEGY_ABBREVIATIONS.get(r['strategy'], r['strategy'])} {r['wind_speed_mps']:g}"
        for r in runs
    ]
    if len(set(columns)) < len(columns):  # runs of one strategy and wind: name their folders
        columns = [f"{c} {Path(r['run']).name}" for c, r in zip(columns, runs, strict=True)]
    head = ["target", "unit", "band", "paper", *columns]
    lines = []
    for i, c in enumerate(runs[0]["checks"] if runs else []):
        paper = "" if c["paper"] is None else f"{c['paper']:g}"
        cells = [c["description"], c["unit"], _band(c), paper]
        for r in runs:
            x = r["checks"][i]
            value = f"{x['value']:.4g}"
            cells.append({True: value, False: f"{value} !", None: f"({value})"}[x["met"]])
        lines.append(cells)
    lines.append(["targets met", "", "", ""] + [f"{r['met']}/{r['applicable']}" for r in runs])
    widths = [max(len(row[k]) for row in [head, *lines]) for k in range(len(head))]
    text = [
        "  ".join(
            x.rjust(w) if k >= 4 else x.ljust(w)
            for k, (x, w) in enumerate(zip(row, widths, strict=True))
        )
        for row in [head, *lines]
    ]
    text.append(
        "columns: strategy (ff free-flight, rot rotation, cd climb-descend) and wind [m/s] (and "
        "the run folder where those repeat); "
        "! outside the band; (in brackets) stated by the paper for free flight only"
    )
    for r in result["rankings"]:
        text.append(f"ranking at {r['wind_speed_mps']:g} m/s: {r['text']}")
    return "\n".join(line.rstrip() for line in text)


#: The figure's panels: the targets drawn in each (one band per panel).
PANELS = (
    ("traction elevation, lowest and highest", ("elevation_min", "elevation_max")),
    ("traction |azimuth|, largest", ("azimuth_max",)),
    ("traction tether force, mean", ("force_mean",)),
    ("traction tether force, max - min", ("force_variation",)),
    ("traction reel-out speed, mean", ("reel_out_mean",)),
    ("mean traction power", ("traction_power",)),
    ("mean cycle power", ("cycle_power",)),
    ("traction power / loyd_bound_w", ("loyd_share",)),
    ("cycle efficiency (paper: free flight 0.60, rotation 0.55)", ("cycle_efficiency",)),
)
#: The wind speed the paper's targets are stated at [m/s].
PAPER_WIND_MPS = 7.0


def plot_calibration(result: Mapping[str, Any], path: str | Path) -> Path:
    """One panel per target: its band (shaded), each run's value against its wind speed (one
    marker per strategy, hollow where the target does not apply) and the paper's value."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 9.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 3).ravel()
    runs = result["runs"]
    winds = [r["wind_speed_mps"] for r in runs] + [PAPER_WIND_MPS]
    x_lo, x_hi = min(winds) - 1.0, max(winds) + 1.0
    markers = dict(zip(("free-flight", "rotation", "climb-descend"), "osD", strict=True))
    colours = dict(
        zip(("free-flight", "rotation", "climb-descend"), ("C0", "C1", "C2"), strict=True)
    )
    for ax, (title, names) in zip(axes, PANELS, strict=True):
        points = [(r, _check(r, n)) for n in names for r in runs]
        spec = points[0][1]
        finite = [c["value"] for _, c in points if math.isfinite(c["value"])]
        lo, hi = spec["low"], spec["high"]
        top = hi if math.isfinite(hi) else 1.3 * max([lo, *finite]) + 1e-9
        ax.fill_between([x_lo, x_hi], lo, top, color="tab:green", alpha=0.15, lw=0)
        for edge in (lo, hi) if math.isfinite(hi) else (lo,):
            ax.axhline(edge, color="tab:green", lw=0.8)
        if spec["paper"] is not None:
            ax.plot([PAPER_WIND_MPS], [spec["paper"]], "k*", ms=10)
        for r, c in points:
            colour = colours.get(r["strategy"], "grey")
            ax.plot(
                [r["wind_speed_mps"]],
                [c["value"]],
                markers.get(r["strategy"], "o"),
                color=colour,
                mfc=colour if c["met"] is not None else "none",
                ms=6,
            )
        if "cycle_efficiency" in names:
            for strategy, e in PAPER_EFFICIENCY.items():
                ax.plot([PAPER_WIND_MPS], [e], "*", color=colours[strategy], mec="k", ms=11)
        ax.set_title(title, fontsize=9)
        ax.set_xlim(x_lo, x_hi)
        ax.set_xlabel("wind speed [m/s]", fontsize=8)
        ax.set_ylabel(f"[{spec['unit']}]", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
    handles = [
        axes[0].plot([], [], markers[s], color=colours[s], label=s)[0]
        for s in dict.fromkeys(r["strategy"] for r in runs)
        if s in markers
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=9)
    fig.suptitle(
        "The paper's calibration targets (green: the band; hollow: the target is stated for the "
        "free-flight run only; star: the paper's value at 7 m/s)",
        fontsize=10,
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


def _check(run: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    return next(c for c in run["checks"] if c["name"] == name)


def unusable(run: Path) -> str | None:
    """Why the run folder ``run`` cannot be checked (None: it can)."""
    job = json.loads((run / "summary.json").read_text()).get("job")
    if job != "pumping":
        return f"a {job!r} run, not a pumping mission's"
    if not (run / RUN_LOG).exists():
        return f"no run log ({RUN_LOG}); did the run finish?"
    if not read_run_params_toml(run):
        # its strategy, wind and force limit would be guessed from the defaults
        return "its run log holds no parameter tree"
    return None


def find_runs(folders: Sequence[Path]) -> tuple[list[Path], list[str]]:
    """The pumping run folders among ``folders`` and what was left out: each folder itself if it
    holds a summary.json, else every run folder below it (a compare or sweep output folder), in
    name order. Below a folder, a run that cannot be checked is left out with the reason (a sweep
    may hold a run that died); ValueError for a named run that cannot be, or a folder with no
    run to check."""
    runs: list[Path] = []
    skipped: list[str] = []
    for folder in map(Path, folders):
        if not folder.is_dir():
            raise ValueError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'}")
        if (folder / "summary.json").exists():
            if (why := unusable(folder)) is not None:
                raise ValueError(f"{folder}: {why}")
            runs.append(folder)
            continue
        below = [p.parent for p in sorted(folder.glob("**/summary.json"))]
        if not below:
            raise ValueError(f"{folder}: no run folder in it (no summary.json)")
        reasons = {run: unusable(run) for run in below}
        usable = [run for run, why in reasons.items() if why is None]
        skipped += [f"{run}: {why}" for run, why in reasons.items() if why is not None]
        if not usable:
            raise ValueError(f"{folder}: no run in it can be checked ({skipped[-1]})")
        runs += usable
    return runs, skipped


def read_run(run: Path) -> tuple[Log, dict[str, Any], Params]:
    """A run folder's log, summary and parameter tree."""
    from tools.run_figures import run_params

    return read_run_log(run), json.loads((run / "summary.json").read_text()), run_params(run)


def calibration_command(
    runs: Sequence[Path], out_dir: Path, as_json: bool, left_out: Sequence[str] = ()
) -> dict[str, Any]:
    """Check ``runs`` (from :func:`find_runs`, with what it ``left_out``); write
    ``calibration.json`` and ``calibration.png`` into ``out_dir`` and, unless ``as_json``, print
    the table."""
    from tools.run_folder import write_json

    labelled = [(str(run), *read_run(run)) for run in runs]
    result = calibration_result(labelled)
    result["left_out"] = list(left_out)
    plot_calibration(result, out_dir / PNG)
    result["files"] = {"figure_png": PNG, "calibration_json": CALIBRATION_JSON}
    write_json(out_dir / CALIBRATION_JSON, result)
    if not as_json:
        print(format_summary(result))
    return result


def calibrate_flown(folders: Sequence[Path], out_dir: Path) -> dict[str, Any] | None:
    """:func:`calibration_command` without the table on those of ``folders`` that left a run log
    and a summary (the runs of a compare or a pumping sweep; a run that died left none); None
    when none did."""
    flown = [f for f in folders if (f / "summary.json").exists() and unusable(f) is None]
    return calibration_command(flown, out_dir, as_json=True) if flown else None
