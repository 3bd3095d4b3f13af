"""The velocity-angle tracking figure (tools.velocity_angle_plot, the paper's "velocity angle
tracking during figure-of-eight path"), on a synthetic log whose tracking is known by
construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase
from tools.scoring import nu_tracking
from tools.velocity_angle_plot import (
    broken_at_wraps,
    one_figure_rows,
    traction_tracking_text,
    velocity_angle_figure,
)

DT = 0.02  # s, the log's 50 Hz
HALF = 100  # rows per half figure
TURN = 30  # rows of each turn towards a new target, before the error is within 5 deg


def traction_rows(halves: int) -> tuple[list, list, list]:
    """nu_ref, nu [rad] and half_figures of a traction of ``halves`` half figures: nu_ref
    switches between +60 and -60 deg; nu turns towards it, 90 deg off at the switch and falling
    linearly to 6 deg over TURN rows, then 1 deg off (settled)."""
    nu_ref, nu, half = [], [], []
    for h in range(halves):
        ref = math.radians(60.0 if h % 2 else -60.0)
        off = np.r_[np.linspace(90.0, 6.0, TURN), np.full(HALF - TURN, 1.0)]
        nu_ref += [ref] * HALF
        nu += (ref - np.radians(off)).tolist()
        half += [h] * HALF
    return nu_ref, nu, half


def synthetic_log(halves: int = 5) -> dict[str, np.ndarray]:
    """Hover (40 rows), a traction, a free-flight reentry (60 rows), a second traction."""
    cols = {k: [] for k in ("phase", "mode", "nu", "nu_ref", "half_figures")}

    def add(phase, mode, nu_ref, nu, half):
        cols["phase"] += [float(phase)] * len(nu)
        cols["mode"] += [float(mode)] * len(nu)
        cols["nu_ref"] += list(nu_ref)
        cols["nu"] += list(nu)
        cols["half_figures"] += list(half)

    add(Phase.HOVER_TO_START, FlightMode.HOVER, [0.0] * 40, [0.0] * 40, [0] * 40)
    add(Phase.TRACTION, FlightMode.TETHERED, *traction_rows(halves))
    add(Phase.REENTRY, FlightMode.FREE_FLIGHT, [2.0] * 60, [-2.0] * 60, [0] * 60)
    add(Phase.TRACTION, FlightMode.TETHERED, *traction_rows(halves))
    log = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    log["t"] = DT * np.arange(log["nu"].size)
    return log


def test_a_line_breaks_where_the_angle_wraps_or_the_rows_jump():
    t = np.arange(8.0)
    angle = np.array([170.0, 178.0, -178.0, -170.0, 0.0, 10.0, 20.0, 30.0])
    bt, ba = broken_at_wraps(t, angle, np.array([0, 1, 2, 3, 5, 6]))
    # a NaN between 178 and -178 (the wrap) and between rows 3 and 5 (not consecutive)
    assert np.isnan(bt[[2, 5]]).all() and np.isnan(ba[[2, 5]]).all()
    kept = ~np.isnan(ba)
    assert ba[kept].tolist() == [170.0, 178.0, -178.0, -170.0, 10.0, 20.0]
    assert bt[kept].tolist() == [0.0, 1.0, 2.0, 3.0, 5.0, 6.0]


def test_the_zoom_is_one_figure_of_eight_of_the_first_traction():
    log = synthetic_log()
    rows = np.flatnonzero(log["mode"] == FlightMode.TETHERED)
    figure = one_figure_rows(log, rows)
    # half figures 2 and 3 of the first traction: after the hover's 40 rows and two halves
    assert figure.tolist() == list(range(40 + 2 * HALF, 40 + 4 * HALF))
    short = synthetic_log(halves=2)  # no second figure: the whole first traction
    rows = np.flatnonzero(short["mode"] == FlightMode.TETHERED)
    assert one_figure_rows(short, rows).tolist() == list(range(40, 40 + 2 * HALF))
    assert one_figure_rows(short, np.array([], dtype=int)).size == 0


def test_the_tracking_text_gives_what_the_scores_measure():
    log = synthetic_log()
    rows, err, settled = nu_tracking(log, np.ones(log["t"].size, dtype=bool))
    # by construction: settled rows are 1 deg off; each half figure turns for TURN rows, but
    # nothing in the first traction's first row marks a new target (it is the first row)
    text = traction_tracking_text(log, rows, err, settled)
    assert "RMS 1.00° once settled" in text
    assert f"{round(100 * TURN / HALF)} % of the time turning" in text
    # a taut-tether reentry (as the rotation flies it), 3 deg off: not counted
    log["mode"][log["phase"] == Phase.REENTRY] = FlightMode.TETHERED
    log["nu"][log["phase"] == Phase.REENTRY] = log["nu_ref"][0] - math.radians(3.0)
    log["nu_ref"][log["phase"] == Phase.REENTRY] = log["nu_ref"][0]
    rows, err, settled = nu_tracking(log, np.ones(log["t"].size, dtype=bool))
    assert traction_tracking_text(log, rows, err, settled) == text
    hover = {k: v[:40] for k, v in log.items()}
    assert "no traction" in traction_tracking_text(
        hover, np.arange(40), np.zeros(40), np.ones(40, bool)
    )


def test_the_figure_draws_the_taut_tether_rows_only():
    log = synthetic_log()
    fig = velocity_angle_figure(log)
    top, middle, bottom = fig.axes
    nu_line, ref_line = top.get_lines()
    tethered = log["mode"] == FlightMode.TETHERED
    got = np.asarray(nu_line.get_ydata())
    assert got[~np.isnan(got)] == pytest.approx(np.degrees(log["nu"][tethered]))
    # the free-flight reentry is not drawn
    t = np.asarray(nu_line.get_xdata())
    assert not np.isin(log["t"][log["phase"] == Phase.REENTRY], t).any()
    ref = np.asarray(ref_line.get_ydata())
    assert ref[~np.isnan(ref)] == pytest.approx(np.degrees(log["nu_ref"][tethered]))
    assert np.isnan(ref).sum() == 1  # nu_ref never wraps here: the one break is the reentry
    assert "RMS 1.00°" in middle.get_title()
    b_nu = np.asarray(bottom.get_lines()[0].get_xdata())
    assert np.nanmin(b_nu) == pytest.approx(log["t"][40 + 2 * HALF])
    assert np.nanmax(b_nu) == pytest.approx(log["t"][40 + 4 * HALF - 1])


def test_without_taut_tether_flight_the_figure_says_so():
    log = synthetic_log()
    log["mode"] = np.full(log["t"].size, float(FlightMode.HOVER))
    fig = velocity_angle_figure(log)
    assert all([t.get_text() for t in ax.texts] == ["no taut-tether flight"] for ax in fig.axes)
