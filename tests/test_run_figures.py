"""`awe-sitl plot RUN` re-draws a finished run's figures from its log (issue 7): the same set of
files as the run drew, with the same pixels."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from matplotlib.figure import Figure

from tests.conftest import make_params
from tests.test_stack import OVERRIDES
from tools.plots import station_wind_panel

EXPECTED = {
    "position.png", "attitude.png", "rates.png", "rotors.png", "tether.png", "path.png",
    "pumping.png", "pumping_path.png", "velocity_angle.png", "aero_flown.png",
    "tether_law_flown.png",
}  # fmt: skip


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args], capture_output=True, text=True, timeout=180
    )


def test_plot_redraws_the_runs_figures(tmp_path):
    run = tmp_path / "run"
    sets = [a for o in OVERRIDES for a in ("--set", o)]
    proc = cli(
        "run", "--in-process", "--max-time", "14", "--out", str(run), "--json", "--quiet", *sets
    )
    # cut short on purpose: the mission did not complete (exit 1), its folder is whole
    assert proc.returncode == 1, proc.stderr
    assert "awe-sitl: the mission did not complete: not landed after 14 s (" in proc.stderr
    drawn = {p.name for p in run.glob("*.png")}
    assert drawn == EXPECTED
    # the run was scored from its log: scores.json and the summary agree
    scores = json.loads((run / "scores.json").read_text())["scores"]
    summary = json.loads(proc.stdout)
    assert {s["name"] for s in scores} == set(summary["scores"])
    again = tmp_path / "again"
    proc = cli("plot", str(run), "--out", str(again))
    assert proc.returncode == 0, proc.stderr
    assert {p.name for p in again.glob("*.png")} == drawn
    for name in drawn:
        assert (again / name).read_bytes() == (run / name).read_bytes(), name


def test_a_wind_outside_the_window_is_named_at_once(tmp_path):
    """The supervisor waits on the pad for the wind to come into the window; with a steady
    simulated wind it never does, so `run` says why before it flies."""
    proc = cli("run", "--in-process", "--wind", "15", "--max-time", "1", "--out", str(tmp_path))
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    warning = "awe-sitl: warning: the wind, 15 m/s, is above the operating window 4-13 m/s"
    assert lines[1].startswith(warning), lines[:3]  # after the run folder, before the flight
    assert "waiting for WIND_IN_WINDOW" in proc.stderr
    proc = cli(
        "run", "--in-process", "--wind", "7", "--max-time", "1", "--out", str(tmp_path / "b")
    )
    assert "warning" not in proc.stderr


def test_the_wind_panel_draws_the_station_wind_against_the_supervisors_limits():
    """pumping.png's last panel: the anemometer's wind, the gust estimate, and the cut-in,
    cut-out and gust limits of the run's tree (why a drone waited, or landed early)."""
    params = make_params("supervisor.cut_out_gust=16")
    t = np.linspace(0.0, 10.0, 11)
    log = {"t": t, "phase": np.zeros(11), "station_wind": 7.0 + t, "station_gust": 8.0 + t}
    fig = Figure()
    ax = fig.add_subplot()
    station_wind_panel(ax, log, params)
    curves = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    np.testing.assert_array_equal(curves["ground-station wind"], 7.0 + t)
    np.testing.assert_array_equal(curves["gust estimate (mean + 2 sd)"], 8.0 + t)
    levels = sorted(float(line.get_ydata()[0]) for line in ax.get_lines()[2:])
    assert levels == [4.0, 13.0, 16.0]
