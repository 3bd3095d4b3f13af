"""The hover-demo mission in still air and in 7 m/s wind: issue 'flight software core' criteria."""

from __future__ import annotations

import pytest

from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.hover_demo import HoverDemo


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
