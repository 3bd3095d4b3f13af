"""The hover-demo mission in still air and in 7 m/s wind: issue 'flight software core' criteria;
and in 16 m/s, the hover's wind limit."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.hover_demo import HoverDemo
from tools.run_folder import read_log


@pytest.fixture(scope="module", params=[0.0, 7.0], ids=["no-wind", "wind-7"])
def flown(request, tmp_path_factory):
    params = make_params(f"wind.speed={request.param}")
    summary = run_in_process(
        params, HoverDemo(params, progress=False), tmp_path_factory.mktemp("demo")
    )
    return request.param, params, summary


def test_mission_completes_and_lands_on_the_pad(flown):
    _, _, s = flown
    assert s["completed"], s["failure"]
    assert s["landed"]
    assert s["touchdown_speed_mps"] is not None and s["touchdown_speed_mps"] < 0.5
    assert s["touchdown_distance_m"] < 1.0
    assert 150.0 < s["duration_s"] < 400.0  # the whole mission, every step within its timeout


def test_hover_position_error_after_settling(flown):
    wind, _, s = flown
    assert s["max_hover_error_m"] < (0.5 if wind == 0.0 else 2.0)


def test_rotors_within_limits_and_tether_slack_while_hovering(flown):
    _, params, s = flown
    assert s["min_rotor_rpm"] >= 0.0 and s["max_rotor_rpm"] <= params.propellers.max_speed + 1e-6
    lo, hi = s["hover_tether_slack_m"]
    assert lo > 0.0 and hi < params.low_force.extra_length + 2.0
    assert s["max_hover_tether_force_n"] < 1.0


def test_free_flight_altitude_and_transitions(flown):
    _, _, s = flown
    assert s["max_flight_altitude_error_m"] < 2.0
    assert s["transition_forward_altitude_loss_m"] < 10.0
    assert s["transition_back_altitude_loss_m"] < 10.0


def test_the_hover_holds_its_place_in_16_m_s_of_wind(tmp_path):
    """Steady 16 m/s, above the supervisor's 15 m/s gust cut-out that a landing may meet. With the
    hover's tilt limit at 0.6 rad (until 2026-12-25) the take-off could not hold its place there
    and timed out (15 m/s flew); at 0.75 rad the demo flies, and at 17 m/s its landing times out.
    After the first contact the drone slides downwind on the pad: 16 m/s on the upright wings
    pushes harder than the friction (0.6 of the weight) holds, so the distance is checked at the
    first contact (docs/workbench.md)."""
    params = make_params("wind.speed=16")
    summary = run_in_process(params, HoverDemo(params, progress=False), tmp_path)
    assert summary["completed"], summary["failure"]
    assert summary["max_hover_error_m"] < 2.0
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    top = int(np.argmax(log["z"]))
    contact = top + int(np.argmax(log["ground_normal"][top:] > 0.0))  # the landing's first
    assert log["ground_normal"][contact] > 0.0
    assert np.hypot(log["x"][contact], log["y"][contact]) < 1.0
