"""Velocity-angle tracking of taut-tether flight (the paper's figure "Production phase: velocity
angle tracking during figure-of-eight path", DESIGN.md section 8): velocity_angle.png.

nu is the angle of the drone's velocity in the tether frame's tangent plane and nu_ref the
direction to the current target point (firmware_py/tethered_control.py). The figure shows them
over the whole taut-tether flight, the tracking error with what the velocity_angle_error score
counts (tools.scoring: settled after each new target, the turn towards it apart), and one figure
of eight of the first traction, after the figure the traction starts with.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from groundstation.supervisor import Phase
from tools.calibration import SETTLED_HALF_FIGURES
from tools.scoring import nu_tracking
from tools.time_bands import shade_phases


def broken_at_wraps(t: np.ndarray, angle_deg: np.ndarray, rows: np.ndarray) -> tuple:
    """(t, angle) of the log rows ``rows`` for a line plot: NaN between two rows that are not
    consecutive in the log, or where the angle wraps (a step of more than 180 deg), so that
    neither draws a line across the axes."""
    t, a = t[rows].astype(float), angle_deg[rows].astype(float)
    breaks = np.flatnonzero((np.diff(rows) != 1) | (np.abs(np.diff(a)) > 180.0)) + 1
    return np.insert(t, breaks, np.nan), np.insert(a, breaks, np.nan)


def one_figure_rows(log: Mapping[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
    """The taut-tether ``rows`` of one figure of eight of the first traction: the first two
    half figures that count as settled (tools.calibration.SETTLED_HALF_FIGURES: the planner
    counts from 0 in every traction, and the first figure starts from the transition), or the
    whole first traction if it flew fewer."""
    traction = rows[log["phase"][rows] == Phase.TRACTION]
    if traction.size == 0:
        return traction
    first = traction[: np.argmax(np.diff(np.r_[traction, -1]) != 1) + 1]  # up to the first gap
    settled = (SETTLED_HALF_FIGURES, SETTLED_HALF_FIGURES + 1)
    figure = first[np.isin(log["half_figures"][first], settled)]
    return figure if figure.size else first


def traction_tracking_text(
    log: Mapping[str, np.ndarray], rows: np.ndarray, err: np.ndarray, settled: np.ndarray
) -> str:
    """The tracking over the traction rows, as the scores velocity_angle_error and turn_share
    measure it: the settled RMS error [deg] and the share of rows turning."""
    traction = log["phase"][rows] == Phase.TRACTION
    if not traction.any():
        return "ν reference − ν (no traction)"
    on = settled & traction
    rms = math.degrees(math.sqrt(np.mean(err[on] ** 2))) if on.any() else math.nan
    turning = 100.0 * np.mean(~settled[traction])
    return (
        f"ν reference − ν in traction: RMS {rms:.2f}° once settled (velocity_angle_error), "
        f"{turning:.0f} % of the time turning to a new target (turn_share)"
    )


def velocity_angle_figure(log: Mapping[str, np.ndarray]) -> Figure:
    """Three panels: nu and nu_ref [deg] over the taut-tether flight (bands: traction green,
    reentry red); the error nu_ref - nu, settled rows in colour and turning rows grey, with the
    settled RMS over the tractions; one figure of eight of the first traction."""
    fig = Figure(figsize=(10, 8))
    FigureCanvasAgg(fig)
    top, middle, bottom = fig.subplots(3, 1)
    middle.sharex(top)
    t = np.asarray(log["t"], dtype=float)
    tracking = nu_tracking(log, np.ones(t.size, dtype=bool))
    if tracking is None:
        for ax in (top, middle, bottom):
            ax.text(0.5, 0.5, "no taut-tether flight", ha="center", va="center",
                    transform=ax.transAxes)  # fmt: skip
        fig.suptitle("Velocity-angle tracking")
        fig.tight_layout()
        return fig
    rows, err, settled = tracking
    nu, nu_ref = np.degrees(log["nu"]), np.degrees(log["nu_ref"])
    for ax in (top, middle):  # the rotation and climb-descend reentries fly on a taut tether
        shade_phases(ax, t, log["phase"])
    top.plot(*broken_at_wraps(t, nu, rows), lw=0.8, label="ν")
    top.plot(*broken_at_wraps(t, nu_ref, rows), "--", lw=0.8, label="ν reference")
    top.set_ylabel("velocity angle [deg]")

    err_deg = np.degrees(err)
    for mask, colour, label in ((settled, "tab:blue", "settled"), (~settled, "0.6", "turning")):
        middle.plot(t[rows][mask], err_deg[mask], ".", ms=1.5, color=colour, label=label)
    middle.set_title(traction_tracking_text(log, rows, err, settled), fontsize=9)
    middle.set_ylabel("error [deg]")
    middle.set_xlabel("time [s]")

    figure = one_figure_rows(log, rows)
    bottom.plot(*broken_at_wraps(t, nu, figure), lw=1.0, label="ν")
    bottom.plot(*broken_at_wraps(t, nu_ref, figure), "--", lw=1.0, label="ν reference")
    bottom.set_title("one figure of eight of the first traction", fontsize=9)
    bottom.set_ylabel("velocity angle [deg]")
    bottom.set_xlabel("time [s]")
    for ax in (top, middle, bottom):
        ax.set_ylim(-180.0, 180.0)
        ax.set_yticks([-180, -90, 0, 90, 180])
    for ax in (top, middle, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=2, markerscale=6)
    fig.suptitle("Velocity-angle tracking in taut-tether flight (green: traction, red: reentry)")
    fig.tight_layout()
    return fig
