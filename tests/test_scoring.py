"""Scores (issue 7) on synthetic logs: the good/bad mapping, each score restricted to its phases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from awe_core.params import Params
from firmware_py.modes import FlightMode
from groundstation.supervisor import Phase, WinchMode
from groundstation.winch_laws import generation_constant
from tools.scoring import SPECS, normalised, score_run, scores_summary, worst

PARAMS = Params()
N = 100


def synthetic(**columns: object) -> dict[str, np.ndarray]:
    """A calm log of N rows in TRACTION (taut tether, generation law) with ``columns`` replaced."""
    log = {
        name: np.zeros(N)
        for name in (
            "t", "x", "y", "z", "vx", "vy", "vz", "x_ref", "y_ref", "tether_force", "reel_speed",
            "ground_normal", "nu", "nu_ref", "half_figures",
        )
    }  # fmt: skip
    log["t"] = np.arange(N) * 0.02
    log["z"] = np.full(N, 50.0)
    log["phase"] = np.full(N, int(Phase.TRACTION))
    log["mode"] = np.full(N, int(FlightMode.TETHERED))
    log["winch_mode"] = np.full(N, int(WinchMode.GENERATION))
    log["tether_force"] = np.full(N, 400.0)
    for k, v in columns.items():
        log[k] = np.broadcast_to(np.asarray(v, dtype=float), (N,)).copy()
    return log


def by_name(log, summary=None) -> dict:
    return {s.name: s for s in score_run(log, summary or {}, PARAMS)}


def test_normalised_maps_good_to_0_and_bad_to_1_either_way():
    assert normalised(20.0, good=20.0, bad=5.0) == 0.0
    assert normalised(5.0, good=20.0, bad=5.0) == 1.0
    assert normalised(12.5, good=20.0, bad=5.0) == pytest.approx(0.5)
    assert normalised(30.0, good=20.0, bad=5.0) == 0.0  # better than good
    assert normalised(0.0, good=20.0, bad=5.0) == pytest.approx(20 / 15)  # past bad: fails
    assert normalised(0.3, good=0.1, bad=0.5) == pytest.approx(0.5)
    assert math.isnan(normalised(math.nan, 0.0, 1.0))


def test_tether_force_margin_counts_only_tethered_phases():
    force = np.full(N, 400.0)
    force[10] = 1500.0
    phase = np.full(N, int(Phase.TRACTION))
    phase[:20] = int(Phase.HOVER_TO_START)  # the spike is outside the tethered phases
    s = by_name(synthetic(tether_force=force, phase=phase))["tether_force_margin"]
    f_max = PARAMS.tether.breaking_force
    assert s.value == pytest.approx((f_max - 400.0) / f_max)
    s = by_name(synthetic(tether_force=force))["tether_force_margin"]
    assert s.value == pytest.approx((f_max - 1500.0) / f_max)
    assert s.failed and s.severity == 3


def test_min_height_ignores_take_off_and_landing():
    z = np.full(N, 50.0)
    z[:10] = 1.0
    phase = np.full(N, int(Phase.TRACTION))
    phase[:10] = int(Phase.TAKEOFF)
    assert by_name(synthetic(z=z, phase=phase))["min_height"].value == 50.0
    z[50] = 4.0
    s = by_name(synthetic(z=z, phase=phase))["min_height"]
    assert s.value == 4.0 and s.failed


def test_velocity_angle_error_wraps_the_angle():
    nu = np.full(N, math.pi - 0.025)
    nu_ref = np.full(N, -math.pi + 0.025)  # 0.05 rad apart across +-pi
    s = by_name(synthetic(nu=nu, nu_ref=nu_ref))["velocity_angle_error"]
    assert s.value == pytest.approx(math.degrees(0.05))


def two_half_figures(
    turn_rows: int, steady_error: float, counted: bool = True
) -> dict[str, np.ndarray]:
    """Two half figures of N/2 rows: each starts with a new target, nu_ref 160 deg from the
    drone's course, which the drone turns through linearly in ``turn_rows`` rows, then tracks
    ``steady_error`` [rad] off. ``counted``: the second target is a side switch of the pattern
    (``half_figures`` counts it), else only nu_ref's step marks it (a new pattern)."""
    half = N // 2
    err = np.full(N, steady_error)
    for start in (0, half):
        err[start : start + turn_rows] = np.linspace(math.radians(160.0), steady_error, turn_rows)
    nu_ref = np.repeat([0.0, math.radians(160.0)], half)
    count = np.repeat([0.0, 1.0 if counted else 0.0], half)
    return synthetic(nu=nu_ref - err, nu_ref=nu_ref, half_figures=count)


@pytest.mark.parametrize("counted", [True, False])
def test_the_turn_after_a_new_target_is_the_turn_share_not_the_tracking_error(counted):
    named = by_name(two_half_figures(turn_rows=20, steady_error=0.01, counted=counted))
    assert named["velocity_angle_error"].value == pytest.approx(math.degrees(0.01))
    # 160 deg in 19 steps of 8.4 deg: the 20th row (the last of the turn) is the first within
    # 5 deg, so 19 of each 50 rows are turning
    assert named["turn_share"].value == pytest.approx(19 / 50)
    assert not named["turn_share"].failed and not named["velocity_angle_error"].failed


def test_a_drone_that_never_reaches_its_target_fails_the_turn_share():
    # stuck 40 deg off in both half figures
    named = by_name(two_half_figures(turn_rows=0, steady_error=math.radians(40.0)))
    assert named["turn_share"].value == 1.0 and named["turn_share"].failed
    assert math.isnan(named["velocity_angle_error"].value)  # never settled: no tracking rows


def test_losing_the_target_after_settling_counts_as_tracking_error():
    log = two_half_figures(turn_rows=10, steady_error=0.01)
    log["nu"][35:50] -= math.radians(30.0)  # 15 rows 30 deg off in the first half figure
    s = by_name(log)["velocity_angle_error"]
    assert s.value > 10.0 and s.failed


def test_touchdown_speed_is_the_speed_before_contact():
    vz = np.full(N, -0.6)
    vz[60:] = 0.0
    ground = np.zeros(N)
    ground[60:] = 100.0
    phase = np.full(N, int(Phase.LANDING))
    s = by_name(synthetic(vz=vz, ground_normal=ground, phase=phase))["touchdown_speed"]
    assert s.value == pytest.approx(0.6)
    assert s.score == pytest.approx(
        normalised(0.6, SPECS["touchdown_speed"].good, SPECS["touchdown_speed"].bad)
    )


def test_winch_force_error_against_the_generation_law():
    w, c = PARAMS.winch, PARAMS.winch_control
    v = np.full(N, 2.0)
    f_law = generation_constant(PARAMS) * (2.0 / w.radius) ** 2 / w.radius
    assert c.min_force < f_law < c.max_force  # the law itself, not a limit
    exact = by_name(synthetic(reel_speed=v, tether_force=f_law))["winch_force_error"]
    assert exact.value == pytest.approx(0.0, abs=1e-12)
    force = np.full(N, f_law)
    force[30] += 160.0
    off = by_name(synthetic(reel_speed=v, tether_force=force))["winch_force_error"]
    assert off.value == pytest.approx(160.0 / PARAMS.tether.breaking_force)
    # in low force the generation law is not what the winch holds: not applicable
    low = synthetic(reel_speed=v, tether_force=force, winch_mode=int(WinchMode.LOW_FORCE))
    assert math.isnan(by_name(low)["winch_force_error"].value)


def test_hover_drift_counts_from_the_set_point_on():
    """The landing's descent starts up to 2 m off the pad (the pad gate's radius) and closes in:
    that is no drift; moving away once on the set-point is."""
    phase = np.full(N, int(Phase.LANDING))
    x = np.r_[np.linspace(2.0, 0.1, 40), np.full(N - 40, 0.1)]
    drift = by_name(synthetic(phase=phase, x=x, mode=int(FlightMode.LAND)))["hover_drift"]
    assert drift.value < 0.5 and drift.score == 0.0  # its first row within 0.5 m
    x[70:] = np.linspace(0.1, 1.5, N - 70)  # blown off the pad after reaching it
    assert by_name(synthetic(phase=phase, x=x, mode=int(FlightMode.LAND)))[
        "hover_drift"
    ].value == pytest.approx(1.5)
    never = np.full(N, 2.5)  # never on the set-point: all of it counts
    assert by_name(synthetic(phase=phase, x=never, mode=int(FlightMode.LAND)))[
        "hover_drift"
    ].value == pytest.approx(2.5)


def test_scores_without_samples_are_not_applicable_and_the_worst_is_named():
    phase = np.full(N, int(Phase.TAKEOFF))
    x = np.linspace(0.0, 4.0, N)  # drifts 4 m off the set-point in the climb
    scores = score_run(synthetic(phase=phase, x=x, mode=int(FlightMode.HOVER)), {}, PARAMS)
    named = {s.name: s for s in scores}
    assert math.isnan(named["tether_force_margin"].score)
    assert math.isnan(named["mean_cycle_power"].score)  # no cycle
    assert named["hover_drift"].value == pytest.approx(4.0) and named["hover_drift"].failed
    assert worst(scores).name == "hover_drift"
    summary = scores_summary(scores)
    assert summary["failed_scores"] == ["hover_drift"]


def test_mean_cycle_power_comes_from_the_summary():
    s = by_name(synthetic(), {"mean_cycle_power_w": 250.0, "completed_cycles": 2})[
        "mean_cycle_power"
    ]
    assert s.value == 250.0 and s.score == pytest.approx(0.5)
