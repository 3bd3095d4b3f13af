"""Every figure of a run, drawn from its run log (log.parquet) and the parameter tree in it: what
``awe-sitl run`` draws at the end of a flight and ``awe-sitl plot RUN`` re-draws without re-flying.

The flight figures (tools.plots.plot_flight), the pumping figures (tools.plots.plot_pumping, when
the run flew pumping phases), and two model-against-flight figures: the aerodynamic coefficients
as flown over the tables (aero_flown.png) and the tether force law with the flown
(elongation, force) points (tether_law_flown.png).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from awe_core.params import Params, params_from_dict
from groundstation.supervisor import Phase
from sim.aero_tables import interpolate, load_aero_tables
from sim.tether import tether_tension
from tools.plots import plot_flight, plot_pumping
from tools.run_folder import new_output_folder
from tools.run_log import find_run_log, read_run_log, read_run_params_toml

#: Phases after which a run counts as a pumping run (it has the pumping figures).
PUMPING_PHASES = (Phase.TRACTION, Phase.REENTRY, Phase.TRANSITION_TO_TRACTION)


def run_params(run: Path) -> Params:
    """The parameter tree stored in the run log's metadata (defaults if it has none)."""
    text = read_run_params_toml(run)
    return params_from_dict(tomllib.loads(text)) if text else Params()


def _flown(log: dict[str, np.ndarray]) -> np.ndarray:
    """Rows where the drone flies with some airspeed (the coefficients mean something)."""
    return (log["ground_normal"] <= 0.0) & (log["airspeed"] > 3.0)


def plot_aero_flown(log: dict[str, np.ndarray], params: Params, path: Path) -> Path:
    """c_L(α) and c_D(α) as flown (dots, coloured by |β|) over the tables at β = 0 (line).
    The flown c_D includes the tether's equivalent drag, so it lies above the table's."""
    tables = load_aero_tables(params.aero.table_file or None)
    fig = Figure(figsize=(11, 4.5))
    FigureCanvasAgg(fig)
    ax_l, ax_d = fig.subplots(1, 2)
    on = _flown(log)
    alpha = np.degrees(log["alpha"][on])
    beta = np.degrees(np.abs(log["beta"][on]))
    grid = np.radians(np.linspace(-30.0, 60.0, 181))
    cl, cd, _ = interpolate(tables, grid, np.zeros_like(grid))
    for ax, key, table, label in ((ax_l, "cL", cl, "c_L"), (ax_d, "cD", cd, "c_D")):
        ax.plot(np.degrees(grid), table, "k-", lw=1, label=f"table {label}(α, β = 0)")
        dots = ax.scatter(alpha, log[key][on], c=beta, s=2, cmap="viridis", label="flown")
        ax.set_xlabel("angle of attack α [deg]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, markerscale=4)
    fig.colorbar(dots, ax=ax_d, label="|β| [deg]")
    fig.suptitle("Aerodynamic coefficients as flown (c_D with the tether's drag)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def plot_tether_law_flown(log: dict[str, np.ndarray], params: Params, path: Path) -> Path:
    """The tether force law F(ε) (line) and the flown (ε, F) points (dots, coloured by length)."""
    t = params.tether
    eps = log["elongation"]
    lo = min(float(np.nanmin(eps)) if len(eps) else 0.0, -2 * t.smoothing_elongation)
    hi = max(float(np.nanmax(eps)) if len(eps) else 0.0, 2 * t.smoothing_elongation)
    grid = np.linspace(lo, hi, 400)
    law = [
        tether_tension(e, 0.0, t.breaking_force, t.max_elongation, t.smoothing_elongation, 0.0)
        for e in grid
    ]
    fig = Figure(figsize=(8, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(grid * 100, law, "k-", lw=1, label="force law (no damping)")
    dots = ax.scatter(
        eps * 100, log["tether_force"], c=log["tether_length"], s=2, cmap="viridis", label="flown"
    )
    fig.colorbar(dots, ax=ax, label="tether length L [m]")
    ax.set_xlabel("relative elongation ε = (d - L) / L [%]")
    ax.set_ylabel("tether force [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, markerscale=4)
    ax.set_title(f"Tether force law and the flight (F_max = {t.breaking_force:.0f} N)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def is_pumping_run(log: dict[str, np.ndarray], run: Path) -> bool:
    """A pumping mission's run (its summary's job, else a pumping phase in the log)."""
    summary = find_run_log(run).parent / "summary.json"
    if summary.exists():
        return json.loads(summary.read_text()).get("job") == "pumping"
    return bool(np.isin(log["phase"], [int(p) for p in PUMPING_PHASES]).any())


def plot_run(run: Path, out: Path | None = None) -> list[Path]:
    """Draw every figure of ``run`` (a run folder or its log.parquet) into ``out`` (default: the
    run folder); returns the files written."""
    path = find_run_log(run)
    out = path.parent if out is None else new_output_folder(out, "plot")
    log = read_run_log(path)
    params = run_params(path)
    written = plot_flight(path, out)
    if is_pumping_run(log, path):
        written += plot_pumping(path, out, params)
    written.append(plot_aero_flown(log, params, out / "aero_flown.png"))
    written.append(plot_tether_law_flown(log, params, out / "tether_law_flown.png"))
    return written
