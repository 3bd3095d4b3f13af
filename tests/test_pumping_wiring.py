"""The experimental pumping mission: the supervisor drives the flight software and the winch station
in the closed loop. Checks the wiring only (phase order, winch modes, logged gates); the traction
flight itself is not yet good enough to assert on (docs/control.md, taut tether)."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.supervisor import Phase, WinchMode
from sim.simulator import Simulator
from tests.conftest import make_params
from tests.test_stack import OVERRIDES
from tools.closed_loop import ClosedLoop, run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import read_log


def test_supervisor_drives_the_closed_loop_into_traction(tmp_path):
    params = make_params(*OVERRIDES)
    summary = run_in_process(params, PumpingMission(params, False, max_time=60.0), tmp_path)
    names = [p["name"] for p in summary["phases"]]
    assert names[:5] == [
        "IDLE",
        "TAKEOFF",
        "HOVER_TO_START",
        "TRANSITION_TO_GENERATION",
        "TRACTION",
    ]
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    traction = log["phase"] == Phase.TRACTION
    hover_to_start = log["phase"] == Phase.HOVER_TO_START
    assert np.all(log["winch_mode"][traction] == WinchMode.GENERATION)
    assert np.all(log["winch_mode"][hover_to_start] == WinchMode.LOW_FORCE)
    assert np.all(log["gates"] >= 0) and log["gates"].max() > 0
    # the generation law brakes reel-out under load: force and reel-out go together in traction
    assert log["tether_force"][traction].max() > 100.0
    assert np.nanmax(log["reel_speed"][traction]) > 0.5


def test_loyds_bound_takes_the_wind_at_the_drone_not_at_the_mast(tmp_path):
    """With wind shear the drone in traction (60-100 m up) flies in more wind than the mast's
    anemometer at 10 m measures; the summary's traction wind, which Loyd's bound cubes, is the
    wind at the drone. Oracle: the power law 7 (z / 10)^0.14 at the logged heights."""
    alpha = 0.14
    params = make_params(*OVERRIDES, f"wind.shear_exponent={alpha}")
    summary = run_in_process(params, PumpingMission(params, False, max_time=60.0), tmp_path)
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    traction = log["phase"] == Phase.TRACTION
    assert traction.sum() > 100
    w = params.wind
    at_drone = (
        w.speed * (np.maximum(log["z"][traction], w.min_height) / w.reference_height) ** alpha
    )
    assert at_drone.mean() > 1.25 * w.speed  # the oracle: far more than the mast's 7 m/s
    # the summary samples at 25 Hz, the log at 50 Hz
    assert summary["traction_mean_wind_m_s"] == pytest.approx(at_drone.mean(), rel=0.01)


def test_the_supervisor_judges_the_gusts_on_the_wind_before_the_run():
    """The in-process loop gives the mission the mast's minute before t = 0, as the stack's
    simulator sends it: the first gust estimate is the mean + 2 sd of those readings and the
    first one (numpy over the simulator's readings), not of the first reading alone."""
    params = make_params("wind.turbulence_intensity=0.15")
    mission = PumpingMission(params, False, max_time=10.0)
    loop = ClosedLoop(params, mission=mission)
    loop.tick()  # t = 0: a mission instant
    seen = np.array(
        [r.wind_speed for r in loop.sim.anemometer_history(params.supervisor.gust_window)]
        + [Simulator(params).anemometer().wind_speed]
    )
    assert seen.std() > 0.1
    assert mission.supervisor.gust == pytest.approx(seen.mean() + 2.0 * seen.std(), abs=1e-9)
