"""The free-flight controller's angle-of-attack limit (control.flight_max_alpha) on synthetic
states: wings level, nose pitched by theta, the air flowing past at path angle gamma, so that the
angle of attack is theta - gamma (built here by hand, not with the controller's frames)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.free_flight import FlightSetpoint, FreeFlightController
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState
from tests.conftest import make_params


def gliding(pitch: float, path: float, airspeed: float, height: float) -> VehicleState:
    """Still air, heading +x_F: rows of H are x_B (lift side), y_B (right wing, -y_F), z_B (nose)."""
    s, c = math.sin(pitch), math.cos(pitch)
    H = np.array([[-s, 0.0, c], [0.0, -1.0, 0.0], [c, 0.0, s]])
    v = airspeed * np.array([math.cos(path), 0.0, math.sin(path)])
    z = np.zeros(3)
    return VehicleState(0.0, np.array([0.0, 0.0, height]), v, z, H, z, H @ v)


def pitch_reference(limit: float, state: VehicleState, altitude: float) -> float:
    params = make_params(f"control.flight_max_alpha={limit!r}")
    ff = FreeFlightController(params, Gains.from_poles(params.control))
    sp = FlightSetpoint(altitude=altitude, airspeed=26.0, course=0.0)
    return float(ff.update(state, sp, np.zeros(3)).angles_ref[1])


def test_a_stalled_glide_below_its_altitude_is_pitched_to_the_limit_not_beyond():
    """The default mission's reentry glide before the limit: 26 m/s down a 13 deg path with the
    nose 15 deg up (alpha 28 deg, c_L 1.0 where 12.9 deg gives 2.0), 40 m below its altitude
    reference. The climb demand alone asks the pitch clip's 0.6 rad; with the limit the pitch
    reference is where alpha would be flight_max_alpha: gamma + 0.22 rad."""
    gamma, limit = math.radians(-13.0), make_params().control.flight_max_alpha
    state = gliding(math.radians(15.0), gamma, 26.0, 100.0)
    assert pitch_reference(math.pi / 2, state, 140.0) == pytest.approx(0.6)
    assert pitch_reference(limit, state, 140.0) == pytest.approx(gamma + limit, abs=1e-9)


def test_below_the_limit_the_pitch_reference_is_that_of_no_limit():
    """Level at its altitude at 5 deg of angle of attack, and climbing below it at 10 deg: the
    limit (12.6 deg) is not reached and changes nothing."""
    for pitch, path, height in ((0.087, 0.0, 100.0), (0.3, 0.3 - 0.175, 90.0)):
        state = gliding(pitch, path, 26.0, height)
        free = pitch_reference(math.pi / 2, state, 100.0)
        assert free < path + 0.22
        assert pitch_reference(0.22, state, 100.0) == free
