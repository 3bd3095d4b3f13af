"""The whole pumping mission, once per reentry strategy, in-process with the default parameters:
take-off, two pumping cycles, landing glide, transition to hover, return and landing on the pad.

Asserts the mission's real criteria (docs/supervisor.md, "Measured missions"): it ends landed,
touching down slower than 0.5 m/s within 2 m of the pad, both cycles complete with positive
cycle energy at the winch, and each reentry is flown as its strategy says (free flight with a
slack tether; one full turn round the ground station; a climb above 60 deg elevation).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from awe_core.params import params_to_toml
from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase, WinchMode
from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import read_log
from tools.scoring import score_run

STRATEGIES = ("free-flight", "rotation", "climb-descend")
#: The landing's transition to hover (phase TRANSITION_TO_HOVER, from the landing glide's gate
#: at 55 m): largest climb above its start [m] and fastest descent [m/s]. Measured 0.0 m and
#: 4.0-5.0 m/s out of the level glide (24-27 m/s); before the back transition's forward-thrust
#: bound and descending altitude reference the pitch-up zoomed 13-23 m and dived back at
#: 13-17 m/s. Down the glide cone (28 m/s) 1.1-1.4 m at the ramp's rate, 0.1-0.2 m since the
#: ramp runs twice as fast while the wing lifts the drone.
LANDING_CLIMB_BOUND = 1.0
LANDING_DIVE_BOUND = 6.0
#: Down the glide cone (supervisor.landing_glide_slope = 0.12) at 7 m/s the glide ends 39 m from
#: the pad and the hover back takes 15 s; the level glide ended 121-142 m out and hovered back
#: for 21-53 s (rotation the longest).
CONE_GLIDE_END_RADIUS = 60.0
CONE_HOVER_BACK_BOUND = 25.0


@pytest.fixture(scope="module", params=STRATEGIES)
def mission_run(request, tmp_path_factory):
    strategy = request.param
    out = tmp_path_factory.mktemp(strategy)
    params = make_params(f"supervisor.strategy={strategy}")
    (out / "params.toml").write_text(params_to_toml(params))  # as the CLI's run folder has it
    summary = run_in_process(params, PumpingMission(params, progress=False), out)
    log = {k: np.asarray(v) for k, v in read_log(Path(out) / "log.csv").items()}
    return strategy, summary, log, out


def _phases(summary) -> list[str]:
    return [p["name"] for p in summary["phases"]]


def test_mission_ends_landed_on_the_pad(mission_run):
    _, summary, _, _ = mission_run
    assert summary["completed"], summary["failure"]
    assert summary["landed"]
    assert summary["touchdown_speed_mps"] < 0.5
    assert summary["touchdown_distance_m"] < 2.0
    assert _phases(summary)[-5:] == [
        "LANDING_GLIDE",
        "TRANSITION_TO_HOVER",
        "HOVER_TO_PAD",
        "LANDING",
        "LANDED",
    ]


def test_the_landing_transition_to_hover_neither_zooms_nor_dives(mission_run):
    """The pitch-up out of the landing glide bleeds the glide's speed by drag, not by climbing:
    the drone reaches hover near the glide's end altitude, descending as the glide did."""
    _, _, log, _ = mission_run
    back = log["phase"] == Phase.TRANSITION_TO_HOVER
    assert back.any()
    z = log["z"][back]
    assert z.max() - z[0] < LANDING_CLIMB_BOUND
    assert -log["vz"][back].min() < LANDING_DIVE_BOUND


def test_down_the_glide_cone_the_landing_glide_ends_near_the_pad(mission_run):
    """The landing glide's altitude reference is a cone about the pad (landing_glide_slope):
    the glide's gate (55 m) can be reached only near the pad, so the hover back is short."""
    _, summary, log, _ = mission_run
    back = log["phase"] == Phase.TRANSITION_TO_HOVER
    first = np.argmax(back)
    assert np.hypot(log["x"][first], log["y"][first]) < CONE_GLIDE_END_RADIUS
    phases = {p["name"]: p for p in summary["phases"]}
    hover_back = phases["HOVER_TO_PAD"]["end_s"] - phases["HOVER_TO_PAD"]["start_s"]
    assert hover_back < CONE_HOVER_BACK_BOUND


def test_two_cycles_with_positive_cycle_energy(mission_run):
    _, summary, _, _ = mission_run
    assert summary["completed_cycles"] == 2
    for cycle in summary["cycles"]:
        assert cycle["traction_energy_j"] > 0
        assert cycle["reentry_energy_j"] < cycle["traction_energy_j"]
        assert cycle["cycle_energy_j"] > 0
        assert 0 < cycle["cycle_efficiency"] < 1
    assert summary["mean_cycle_power_w"] > 0
    assert 0 < summary["cycle_efficiency"] < 1
    assert summary["loyd_bound_w"] > 0
    # the cycle power is the cycles' energy over their time
    e = sum(c["cycle_energy_j"] for c in summary["cycles"])
    t = sum(c["cycle_duration_s"] for c in summary["cycles"])
    assert summary["mean_cycle_power_w"] == pytest.approx(e / t)


def test_loyds_bound_is_the_cube_law_on_the_flown_traction(mission_run):
    """loyd_bound_w from the run log's traction rows, with Loyd's formula written out here:
    (4/27) (rho S / 2) C_L E^2 (1 + 1/E^2)^(3/2) (v_w cos theta)^3, E = C_L / C_D, over the
    mean elevation, coefficients and wind at the drone (the log has 50 Hz rows, the summary
    samples at 25 Hz: they agree within 0.02 % here, the test asks 0.5 %)."""
    _, summary, log, _ = mission_run
    traction = log["phase"] == Phase.TRACTION
    c_l, c_d = log["cL"][traction].mean(), log["cD"][traction].mean()
    e = c_l / c_d
    wind = np.hypot(log["wind_x"][traction], log["wind_y"][traction]).mean()
    theta = log["elevation"][traction].mean()
    c_f = 0.5 * 1.225 * 0.21 * c_l * e**2 * (1 + 1 / e**2) ** 1.5  # DESIGN.md: rho, S
    expected = 4 / 27 * c_f * (wind * np.cos(theta)) ** 3
    assert summary["loyd_bound_w"] == pytest.approx(expected, rel=0.005)
    assert summary["traction_mean_wind_m_s"] == pytest.approx(7.0)  # uniform: the mast's wind


def test_reentry_is_flown_as_its_strategy_says(mission_run):
    strategy, summary, log, _ = mission_run
    reentry = log["phase"] == Phase.REENTRY
    names = _phases(summary)
    if strategy == "free-flight":
        assert names.count("TRANSITION_TO_TRACTION") == 1  # between the two cycles
        assert np.all(log["winch_mode"][reentry] == WinchMode.LOW_FORCE)
        # free flight (mode 4) with a slack tether, heading upwind: the drone closes in
        assert np.mean(log["mode"][reentry] == 4) > 0.95
        assert np.median(log["tether_force"][reentry]) < 20.0
        assert log["distance"][reentry][-1] < log["distance"][reentry][0] - 60.0
    else:
        assert "TRANSITION_TO_TRACTION" not in names
        assert np.all(log["winch_mode"][reentry] == WinchMode.REENTRY_SPEED)
        assert np.all(log["mode"][reentry] == 6)  # taut-tether flight throughout
        t = log["t"]
        for p in summary["phases"]:
            if p["name"] != "REENTRY":
                continue
            m = (t >= p["start_s"]) & (t < p["end_s"])
            if strategy == "rotation":  # a complete turn round the ground station
                swept = np.unwrap(log["azimuth"][m])
                assert abs(swept[-1] - swept[0]) > np.radians(330)
            else:  # the climb above 60 deg elevation
                assert np.degrees(log["elevation"][m].max()) > 60.0
    for cycle in summary["cycles"]:  # the summary tells the same
        if strategy == "rotation":
            assert abs(cycle["reentry_azimuth_swept_rad"]) > np.radians(330)
        elif strategy == "climb-descend":
            assert cycle["reentry_max_elevation_rad"] > np.radians(60)
        else:
            assert abs(cycle["reentry_azimuth_swept_rad"]) < np.radians(90)


def test_the_low_force_winch_reels_in_within_its_bound_and_never_snatches(mission_run):
    """Wherever the winch is in low force (hover, landing glide, free-flight reentry) it reels in
    no faster than low_force.max_reel_in_speed, and the tether never pulls beyond the generation
    law's upper force limit (before the bound, the climb-descend landing glide reeled 115 m of
    slack in at 46.8 m/s and snatched the tether taut at 1202 N)."""
    _, _, log, _ = mission_run
    params = make_params()
    low_force = log["winch_mode"] == WinchMode.LOW_FORCE
    assert -log["reel_speed"][low_force].min() <= params.low_force.max_reel_in_speed * 1.001
    assert log["tether_force"][low_force].max() < params.winch_control.max_force


#: Angle of attack [deg] above tethered.max_alpha that 99 % of the taut-tether rows stay below.
#: Measured 12.7-13.8 deg against the 12.6 deg limit (the rest: the hand-overs into and out of
#: taut flight, up to 24 deg); without the limit 16.3-35.2 deg.
STALL_MARGIN_DEG = 2.5


def _below_the_stall(log, params) -> None:
    taut = log["mode"] == int(FlightMode.TETHERED)
    p99 = np.percentile(np.degrees(log["alpha"][taut]), 99)
    assert p99 < np.degrees(params.tethered.max_alpha) + STALL_MARGIN_DEG


def test_taut_flight_stays_below_the_stall(mission_run):
    _below_the_stall(mission_run[2], make_params())


#: Largest angle of attack [deg] above control.flight_max_alpha in free flight (the reentry's and
#: the landing's glides). Measured 11.8-13.5 deg against the 12.6 deg limit; without the limit
#: (pi/2) 38.9-48.9 deg, with the reentry glides flown stalled at 25 deg (c_L 1.0, L/D 2).
FREE_FLIGHT_STALL_MARGIN_DEG = 1.5


def test_free_flight_stays_below_the_stall(mission_run):
    _, _, log, _ = mission_run
    free = log["mode"] == int(FlightMode.FREE_FLIGHT)
    limit = np.degrees(make_params().control.flight_max_alpha)
    assert (
        free.any() and np.degrees(log["alpha"][free]).max() < limit + FREE_FLIGHT_STALL_MARGIN_DEG
    )


def test_in_strong_wind_the_figure_of_eight_keeps_its_target_and_its_pull(tmp_path):
    """At 10 m/s, one cycle of free flight: after the first figure of eight the tether pulls at
    least 50 N and the velocity angle stays within 2 deg RMS of its target once each turn is done.
    Without the angle-of-attack limit (tethered.max_alpha = pi/2) this flight's climbs fly
    stalled (alpha 32 deg at p99), the tether goes slack (3.6 N) and the error is 29 deg RMS."""
    params = make_params("wind.speed=10", "supervisor.cycles=1")
    summary = run_in_process(params, PumpingMission(params, progress=False), tmp_path)
    assert summary["completed"], summary["failure"]
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    pulling = (log["phase"] == Phase.TRACTION) & (log["half_figures"] >= 2)
    assert pulling.any() and log["tether_force"][pulling].min() > 50.0
    scores = {s.name: s for s in score_run(log, summary, params)}
    assert scores["velocity_angle_error"].value < 2.0
    _below_the_stall(log, params)


def test_the_calibration_command_checks_the_flown_run(mission_run, tmp_path, capsys):
    """``awe-sitl calibration`` on the run folder: its values are the summary's and the log's
    (read here from log.csv, the command reads log.parquet), the common targets apply to every
    strategy and the paper's traction targets only to free flight."""
    from tools.calibration import SETTLED_HALF_FIGURES
    from tools.cli import main

    strategy, summary, log, folder = mission_run
    assert main(["calibration", str(folder), "--out", str(tmp_path / "c"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    (run,) = result["runs"]
    checks = {c["name"]: c for c in run["checks"]}
    assert run["strategy"] == strategy and run["wind_speed_mps"] == 7.0
    assert checks["traction_power"]["value"] == summary["mean_traction_power_w"]
    assert checks["completed_cycles"]["value"] == 2 and checks["completed_cycles"]["met"]
    assert checks["touchdown_speed"]["met"] == (summary["touchdown_speed_mps"] <= 0.5)
    settled = (log["phase"] == int(Phase.TRACTION)) & (log["half_figures"] >= SETTLED_HALF_FIGURES)
    assert checks["force_mean"]["value"] == pytest.approx(log["tether_force"][settled].mean())
    assert checks["elevation_min"]["value"] == pytest.approx(
        np.degrees(log["elevation"][settled].min())
    )
    stated = strategy == "free-flight"
    assert (checks["force_mean"]["met"] is not None) == stated
    assert checks["loyd_share"]["met"] is not None
    assert (tmp_path / "c" / "calibration.png").read_bytes().startswith(b"\x89PNG")
    # below a folder (a sweep's), a run that left no run log is left out and named
    parent = tmp_path / "sweep"
    (parent / "died").mkdir(parents=True)
    (parent / "died" / "summary.json").write_text(json.dumps({"job": "pumping"}))
    shutil.copytree(folder, parent / "flown")
    assert main(["calibration", str(parent), "--out", str(tmp_path / "d"), "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert [r["run"] for r in result["runs"]] == [str(parent / "flown")]
    assert result["runs"][0]["checks"] == run["checks"]
    assert result["left_out"] == [
        f"{parent / 'died'}: no run log (log.parquet); did the run finish?"
    ]
    assert "left out" in captured.err
