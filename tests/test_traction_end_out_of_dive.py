"""Traction ends out of a dive (gate OUT_OF_DIVE, docs/supervisor.md), and a down-loop needs room
below its drop (tethered.down_loop_min_height, docs/control.md).

With the figure of eight's targets lower (tethered.target_elevation 0.45 rad instead of 0.55, and
down-loops from 90 m up) the second traction reaches traction_end_length in the dive of a
down-loop, at 101 m and 33 m/s downwards. Before the gate the free-flight reentry took over there,
with the winch in low force, and its wings alone did not pull up in time: the drone hit the
ground 4 s later. Now the traction goes on through the loop, and the reentry starts climbing out
of its bottom.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.supervisor import Phase
from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import read_log

#: The min_height score's good bound [m] (tools/scoring.py): neither a loop's bottom nor a reentry
#: out of it may come below it.
REENTRY_MIN_HEIGHT = 20.0


@pytest.fixture(scope="module")
def low_figure_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("low-figure")
    # the down-loop bound of the flight that hit the ground (it was 90 m then): at 120 m this
    # figure's traction no longer ends in a dive
    params = make_params("tethered.target_elevation=0.45", "tethered.down_loop_min_height=90")
    summary = run_in_process(params, PumpingMission(params, progress=False), out)
    log = {k: np.asarray(v) for k, v in read_log(Path(out) / "log.csv").items()}
    return params, summary, log


def _reentry_starts(log) -> list[int]:
    reentry = log["phase"] == Phase.REENTRY
    return np.flatnonzero(reentry & ~np.r_[False, reentry[:-1]]).tolist()


def test_a_traction_that_reaches_its_end_in_a_dive_flies_on_and_the_mission_lands(
    low_figure_run,
):
    params, summary, log = low_figure_run
    assert summary["completed"], summary["failure"]
    assert summary["landed"] and summary["completed_cycles"] == 2
    starts = _reentry_starts(log)
    assert len(starts) == 2
    # the premise: one traction ran past its end length because the drone was diving there
    overrun = [
        float(log["tether_length"][i]) - params.supervisor.traction_end_length for i in starts
    ]
    assert max(overrun) > 2.0, overrun
    for i in starts:
        assert log["vz"][i] >= -params.supervisor.traction_end_sink_rate, float(log["vz"][i])


def test_the_reentries_out_of_the_low_figure_stay_clear_of_the_ground(low_figure_run):
    _, _, log = low_figure_run
    reentry = log["phase"] == Phase.REENTRY
    assert float(log["z"][reentry].min()) > REENTRY_MIN_HEIGHT


def test_a_figure_flown_lower_leaves_room_below_its_down_loops(tmp_path):
    """tethered.down_loop_min_height (120 m) is the loop's drop, 90-117 m, and room below it.
    With the targets at 0.4 rad the switches come at 106-107 m; at the old 90 m bound those
    loops bottomed at 12-13 m, now they turn upwards."""
    params = make_params("tethered.target_elevation=0.4")
    summary = run_in_process(params, PumpingMission(params, progress=False), tmp_path)
    assert summary["completed"], summary["failure"]
    log = read_log(tmp_path / "log.csv")
    traction = np.asarray(log["phase"]) == Phase.TRACTION
    assert float(np.asarray(log["z"])[traction].min()) > REENTRY_MIN_HEIGHT
