"""When the back transition hands over to the hover: at the hover attitude, once slow through the
air (control.hover_engage_airspeed) or over the ground (control.hover_engage_ground_speed).

The second gate is for a drone held by a braked tether in a strong wind: with the winch
controller lost, the drive holds the drum, the drone cannot drift downwind, and its airspeed
stays at the wind's 13 m/s, above the 10 m/s of the first gate; the transition never ended and
the drone sank onto the field 150 m from the pad with its rotors running (docs/reliability.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.flight_software import FlightSoftware
from firmware_py.modes import FlightMode
from firmware_py.transition import ramp_attitude
from firmware_py.vehicle_state import VehicleState
from tests.conftest import make_params

FLIGHT_DIRECTION = np.array([1.0, 0.0, 0.0])


def held_state(ground_speed: float, airspeed: float, sigma: float) -> VehicleState:
    """At 40 m on the ramp's attitude ``sigma`` [rad], moving along the flight direction at
    ``ground_speed`` [m/s], with ``airspeed`` [m/s] through the air."""
    return VehicleState(
        t=0.0,
        position=np.array([120.0, 0.0, 40.0]),
        velocity=ground_speed * FLIGHT_DIRECTION,
        acceleration=np.zeros(3),
        H=ramp_attitude(FLIGHT_DIRECTION, sigma),
        rates=np.zeros(3),
        air_velocity=np.array([0.0, 0.0, airspeed]),
    )


def mode_after_the_pitch_up(ground_speed: float, airspeed: float, *overrides: str) -> FlightMode:
    """The flight mode one second after the ramp of a back transition has reached the hover
    attitude, the state held at ``ground_speed`` and ``airspeed`` [m/s]."""
    params = make_params(*overrides)
    fsw = FlightSoftware(params)
    fsw.arm()
    fsw.landed = False
    fsw.mode = FlightMode.FREE_FLIGHT
    fsw.transition_to_hover(held_state(25.0, 25.0, math.pi / 2))
    assert fsw.mode == FlightMode.TRANSITION_BACK
    hover = held_state(ground_speed, airspeed, 0.0)
    steps = round((params.control.back_transition_time + 1.0) * params.control.rate_hz)
    for _ in range(steps):
        fsw.step(hover)
        if fsw.mode != FlightMode.TRANSITION_BACK:
            break
    assert fsw.transition.sigma == 0.0  # the ramp is over either way
    return fsw.mode


@pytest.mark.parametrize(
    ("ground_speed", "airspeed", "expected"),
    [
        (0.5, 13.0, FlightMode.HOVER),  # held by the tether in a 13 m/s wind
        (0.5, 8.0, FlightMode.HOVER),  # slow both ways
        (8.0, 8.0, FlightMode.HOVER),  # drifting with the wind: slow through the air
        (8.0, 13.0, FlightMode.TRANSITION_BACK),  # fast both ways: the drag goes on braking
    ],
)
def test_the_hover_engages_when_slow_through_the_air_or_over_the_ground(
    ground_speed, airspeed, expected
):
    assert mode_after_the_pitch_up(ground_speed, airspeed) == expected


def test_without_the_ground_speed_gate_a_held_drone_never_hovers():
    # the gate is what engages the hover there (a speed no drone flies below: off)
    off = "control.hover_engage_ground_speed=1e-9"
    assert mode_after_the_pitch_up(0.5, 13.0, off) == FlightMode.TRANSITION_BACK
