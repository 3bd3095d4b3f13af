"""Traction ends out of a dive (gate OUT_OF_DIVE, docs/supervisor.md).

With the figure of eight's targets lower (tethered.target_elevation 0.45 rad instead of 0.55) the
second traction reaches traction_end_length in the dive of a down-loop, at 101 m and 33 m/s
downwards. Before the gate the free-flight reentry took over there, with the winch in low force,
and its wings alone did not pull up in time: the drone hit the ground 4 s later. Now the traction
goes on through the loop, and the reentry starts climbing out of its bottom.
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

#: The min_height score's good bound [m] (tools/scoring.py): a reentry out of a loop's bottom
#: must not sink below it.
REENTRY_MIN_HEIGHT = 20.0


@pytest.fixture(scope="module")
def low_figure_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("low-figure")
    params = make_params("tethered.target_elevation=0.45")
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
