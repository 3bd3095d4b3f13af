"""The drone's path as the ground station sees it on the sky: the paper's "elevation in polar plot"
of the reentry strategies.

Polar axes: the angle is the azimuth (0 = downwind, x_F, at the top; positive towards y_F,
clockwise: the sky seen from below, looking up from the ground station, so that positive azimuth
is on the right as on the azimuth axis of the azimuth-elevation plot); the radius is 90 deg less
the elevation (the zenith in the centre, the horizon on the rim). A complete rotation around the
ground station is a ring, the climb-descend figures sit near the centre, the traction's figure of
eight near the rim. The paper's traction window (elevation 15-30 deg, |azimuth| <= 40 deg, from
tools.calibration) is outlined.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from groundstation.supervisor import Phase
from tools.calibration import TARGETS
from tools.time_bands import stretches

Array = NDArray[np.float64]

#: (phase, colour, label) of the drawn phases; the rest of the flight is drawn thin and grey.
PHASE_STYLES = ((Phase.TRACTION, "tab:green", "traction"), (Phase.REENTRY, "tab:red", "reentry"))
ELEVATION_TICKS_DEG = (75.0, 60.0, 45.0, 30.0, 15.0, 0.0)


def sky_coordinates(azimuth: ArrayLike, elevation: ArrayLike) -> tuple[Array, Array]:
    """(polar angle [rad], radius [deg]) of azimuth and elevation [rad]: the angle is the
    azimuth, the radius 90 deg - elevation."""
    return np.asarray(azimuth, dtype=float), 90.0 - np.degrees(np.asarray(elevation, dtype=float))


def traction_window() -> tuple[float, float, float]:
    """The paper's traction window from the calibration targets: (lowest and highest elevation,
    largest |azimuth|) [deg]."""
    by_name = {t.name: t for t in TARGETS}
    elevation, azimuth = by_name["elevation_min"], by_name["azimuth_max"]
    return elevation.low, elevation.high, azimuth.high


def draw_sky(ax, log: Mapping[str, np.ndarray], title: str | None = None) -> None:
    """Draw the run log's path on polar axes ``ax`` (``projection="polar"``): traction and
    reentry in colour (one line per stretch of the phase, so that a phase flown twice is not
    joined across the other), the rest of the flight above the pad thin and grey."""
    theta, r = sky_coordinates(log["azimuth"], log["elevation"])
    phase = np.asarray(log["phase"])
    airborne = np.asarray(log["z"]) > 1.0  # on the pad the elevation and azimuth mean nothing
    drawn = np.zeros(len(phase), dtype=bool)
    for p, colour, label in PHASE_STYLES:
        on = phase == p
        drawn |= on
        for k, (a, b) in enumerate(stretches(on)):
            ax.plot(theta[a:b], r[a:b], color=colour, lw=1.0, label=label if k == 0 else None)
    for a, b in stretches(airborne & ~drawn):
        ax.plot(theta[a:b], r[a:b], color="0.6", lw=0.5)
    el_lo, el_hi, az_max = traction_window()
    az = np.radians(np.linspace(-az_max, az_max, 81))
    outline_theta = np.r_[az, az[::-1], az[0]]
    outline_r = np.r_[np.full(81, 90.0 - el_lo), np.full(81, 90.0 - el_hi), 90.0 - el_lo]
    ax.plot(outline_theta, outline_r, "k--", lw=0.8, label="the paper's traction window")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_rlim(0.0, 90.0)
    ax.set_rticks([90.0 - e for e in ELEVATION_TICKS_DEG])
    ax.set_yticklabels([f"{e:g}°" for e in ELEVATION_TICKS_DEG], fontsize=7)
    ax.set_rlabel_position(135.0)
    ax.set_xticks(np.radians([0, 90, 180, 270]))
    ax.set_xticklabels(["0° downwind", "90°", "180° upwind", "-90°"], fontsize=8)  # clockwise
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title, fontsize=10, pad=16)


def plot_reentry_paths(runs: Sequence[tuple[str, Mapping[str, np.ndarray]]], path: Path) -> Path:
    """Write :func:`reentry_figure` to ``path`` (PNG)."""
    reentry_figure(runs).savefig(path, dpi=100)
    return path


def reentry_figure(runs: Sequence[tuple[str, Mapping[str, np.ndarray]]]) -> Figure:
    """One sky view per run, side by side (the paper's polar figures of the reentry strategies):
    ``runs`` is (panel title, run log columns) pairs."""
    n = max(len(runs), 1)
    fig = Figure(figsize=(4.6 * n, 5.4))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, n, k + 1, projection="polar") for k in range(len(runs))]
    for ax, (title, log) in zip(axes, runs, strict=True):
        draw_sky(ax, log, title)
    if axes:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    fig.suptitle("The path on the sky, seen from the ground station (centre: zenith, rim: horizon)")
    fig.tight_layout(rect=(0.0, 0.08, 1.0, 0.94))  # the legend below the panels' labels
    return fig
