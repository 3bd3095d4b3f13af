"""Figures of a flight from its time-series log (positions, attitude, rates, rotors, path, tether)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from awe_core.params import Params
from firmware_py.modes import FlightMode
from tools.run_folder import read_log
from tools.sky_plot import PHASE_STYLES, draw_sky
from tools.time_bands import shade, shade_phases
from tools.velocity_angle_plot import velocity_angle_figure


def load_log(log_path: Path) -> dict[str, np.ndarray]:
    """A run's columns from its run log (log.parquet, or the run folder) or a CSV log."""
    if log_path.suffix == ".csv":
        return {k: np.asarray(v) for k, v in read_log(log_path).items()}
    from tools.run_log import read_run_log

    return read_run_log(log_path)


def _figure(rows: int, height: float = 2.4) -> tuple[Figure, list]:
    fig = Figure(figsize=(10, height * rows))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True)
    return fig, list(np.atleast_1d(axes))


def _shade_modes(ax, t: np.ndarray, mode: np.ndarray) -> None:
    """Background bands for the flight modes other than hover."""
    colours = {
        FlightMode.TRANSITION_FORWARD: "#ffe9b3",
        FlightMode.FREE_FLIGHT: "#d9f0ff",
        FlightMode.TRANSITION_BACK: "#ffe9b3",
        FlightMode.LAND: "#e6ffe6",
    }
    for m, colour in colours.items():
        shade(ax, t, mode == m, colour)


def _save(fig: Figure, path: Path, title: str) -> Path:
    fig.axes[0].set_title(title)
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7, ncol=2)
    fig.axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def _tracking_figure(log: dict[str, np.ndarray], channels: str, ylabel: str) -> Figure:
    """One panel per channel: the logged value and its ``<channel>_ref`` reference."""
    fig, axes = _figure(len(channels))
    for ax, c in zip(axes, channels, strict=True):
        _shade_modes(ax, log["t"], log["mode"])
        ax.plot(log["t"], log[c], label=c)
        ax.plot(log["t"], log[f"{c}_ref"], "--", label=f"{c} reference")
        ax.set_ylabel(ylabel.format(c))
    return fig


def plot_flight(log_path: Path, out_dir: Path) -> list[Path]:
    """Write position.png, attitude.png, rates.png, rotors.png, path.png, tether.png."""
    log = load_log(log_path)
    t, mode = log["t"], log["mode"]
    written = []

    written.append(
        _save(
            _tracking_figure(log, "xyz", "{}_F [m]"),
            out_dir / "position.png",
            "Position and hover set-points (bands: transition, free flight, landing)",
        )
    )

    fig, axes = _figure(3)
    names = (("roll_h", "roll"), ("pitch_h", "pitch"), ("yaw_h", "yaw"))
    hover = np.isin(mode, (FlightMode.HOVER, FlightMode.LAND))
    for ax, (key, label) in zip(axes, names, strict=True):
        _shade_modes(ax, t, mode)
        ax.plot(t, np.degrees(log[key]), label=f"{label} (hover set)")
        ref = np.where(hover, np.degrees(log[f"{key}_ref"]), np.nan)
        ax.plot(t, ref, "--", label=f"{label} reference (hover)")
        ax.set_ylabel(f"{label} [deg]")
    axes[0].plot(t, np.degrees(log["transition_angle"]), ":", label="transition angle")
    written.append(_save(fig, out_dir / "attitude.png", "Attitude (hover Euler set)"))

    written.append(
        _save(
            _tracking_figure(log, "pqr", "{} [rad/s]"),
            out_dir / "rates.png",
            "Body rates and rate-loop references",
        )
    )

    fig, axes = _figure(2)
    _shade_modes(axes[0], t, mode)
    for j in range(1, 5):
        axes[0].plot(t, log[f"rotor{j}_rpm"], lw=0.8, label=f"rotor {j}")
    axes[0].axhline(12000, color="k", ls=":", lw=1)
    axes[0].set_ylabel("rotor speed [rpm]")
    for c in "xyz":
        axes[1].plot(t, log[f"surface_{c}"], lw=0.8, label=f"surface, moment about {c}_B")
    axes[1].set_ylabel("deflection [-]")
    written.append(_save(fig, out_dir / "rotors.png", "Rotor speeds and control surfaces"))

    fig, axes = _figure(2)
    _shade_modes(axes[0], t, mode)
    axes[0].plot(t, log["tether_length"] - log["distance"], label="slack L - d")
    axes[0].set_ylabel("[m]")
    axes[1].plot(t, log["tether_force"], label="tether force")
    axes[1].plot(t, log["winch_torque"], label="winch torque [N m]")
    axes[1].set_ylabel("[N]")
    written.append(_save(fig, out_dir / "tether.png", "Tether and winch (low force)"))

    fig = Figure(figsize=(11, 5))
    FigureCanvasAgg(fig)
    ax1 = fig.add_subplot(1, 2, 1)
    ax1.plot(log["x"], log["y"], lw=0.8)
    ax1.plot([0], [0], "k^", label="ground station / pad")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_xlabel("x_F (downwind) [m]")
    ax1.set_ylabel("y_F [m]")
    ax1.legend(fontsize=8)
    ax1.grid(True, alpha=0.3)
    _path_3d(fig.add_subplot(1, 2, 2, projection="3d"), log)
    written.append(_save_wide(fig, out_dir / "path.png", "Flight path"))
    return written


def _path_3d(ax, log: dict[str, np.ndarray]) -> None:
    ax.plot(log["x"], log["y"], log["z"], lw=0.7)
    ax.set_xlabel("x_F (downwind) [m]")
    ax.set_ylabel("y_F [m]")
    ax.set_zlabel("z_F [m]")


def _save_wide(fig: Figure, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def station_wind_panel(ax, log: dict[str, np.ndarray], params: Params | None) -> None:
    """The anemometer's wind and the supervisor's gust estimate, and the limits they are held to
    (why a drone waited on the pad, or why a mission landed early)."""
    t = log["t"]
    shade_phases(ax, t, log["phase"])
    ax.plot(t, log["station_wind"], lw=0.8, label="ground-station wind")
    ax.plot(t, log["station_gust"], lw=0.8, label="gust estimate (mean + 2 sd)")
    if params is not None:
        s = params.supervisor
        for value, style, label in (
            (s.cut_in_wind, ":", "cut-in / cut-out"),
            (s.cut_out_wind, ":", None),
            (s.cut_out_gust, "--", "gust limit"),
        ):
            if value > 0.0:
                ax.axhline(value, color="0.4", ls=style, lw=0.8, label=label)
    ax.set_ylabel("[m/s]")


def plot_pumping(log_path: Path, out_dir: Path, params: Params | None = None) -> list[Path]:
    """pumping.png (tether force, reel speed, winch and rotor power, tether length, elevation and
    azimuth over time, and the ground station's wind with its gust estimate against the
    supervisor's cut-in, cut-out and gust limits of ``params``; bands: traction green, reentry
    red) and pumping_path.png (the flight path, the elevation-azimuth track and the sky view of
    tools.sky_plot)."""
    log = load_log(log_path)
    t, phase = log["t"], log["phase"]
    station = "station_wind" in log  # (run logs from before 2026-12-25 lack it)
    fig, axes = _figure(6 if station else 5)
    rows = (
        (("tether_force", "tether force"),),
        (("reel_speed", "reel speed (> 0 out)"),),
        (("winch_power", "winch (> 0 generating)"), ("rotor_power", "rotor shaft")),
        (("tether_length", "tether length"), ("z", "height")),
        (("elevation", "elevation"), ("azimuth", "azimuth")),
    )
    units = ("[N]", "[m/s]", "[W]", "[m]", "[deg]")
    if station:
        station_wind_panel(axes[5], log, params)
    for ax, row, unit in zip(axes, rows, units, strict=False):
        shade_phases(ax, t, phase)
        for key, label in row:
            values = np.degrees(log[key]) if unit == "[deg]" else log[key]
            ax.plot(t, values, lw=0.8, label=label)
        ax.set_ylabel(unit)
        if unit == "[W]":  # the rotors' short acceleration spikes would hide the cycles
            both = np.r_[log["winch_power"], log["rotor_power"]]
            lo, hi = np.nanpercentile(both, [1, 99])
            pad = 0.1 * (hi - lo) + 1.0
            ax.set_ylim(lo - pad, hi + pad)
    written = [
        _save(fig, out_dir / "pumping.png", "Pumping cycles (green: traction, red: reentry)")
    ]

    fig = Figure(figsize=(16, 5))
    FigureCanvasAgg(fig)
    _path_3d(fig.add_subplot(1, 3, 1, projection="3d"), log)
    ax2 = fig.add_subplot(1, 3, 2)
    for p, colour, label in PHASE_STYLES:
        on = phase == p
        ax2.plot(
            np.degrees(log["azimuth"][on]), np.degrees(log["elevation"][on]), ".", ms=1,
            color=colour, label=label,
        )  # fmt: skip
    ax2.set_xlabel("azimuth [deg]")
    ax2.set_ylabel("elevation [deg]")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8, markerscale=8)
    draw_sky(fig.add_subplot(1, 3, 3, projection="polar"), log, "seen from the ground station")
    title = "Flight path and the figure of eight"
    written.append(_save_wide(fig, out_dir / "pumping_path.png", title))
    fig = velocity_angle_figure(log)
    fig.savefig(out_dir / "velocity_angle.png", dpi=100)
    written.append(out_dir / "velocity_angle.png")
    return written
