"""The landing's last centimetres on the full plant: the rotors spool down at ground contact, not
before it, so the drone touches the pad at its descent speed (docs/control.md, "Landing")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.flight_software import LANDING_SPEED
from firmware_py.modes import FlightMode
from sim.plant import initial_state
from sim.propellers import hover_trim_speeds
from sim.simulator import PLANT_COLUMNS
from tests.conftest import make_params
from tools.closed_loop import ClosedLoop

COL = {name: i for i, name in enumerate(PLANT_COLUMNS)}


@pytest.mark.parametrize("wind", [0.0, 4.0])
def test_a_level_landing_touches_down_at_the_descent_speed(wind):
    """Level in still air and light wind (at 4 m/s the pumping missions touched down at
    0.6-0.7 m/s when the spool-down began 8 cm above the pad: a fall at half the weight)."""
    params = make_params(f"wind.speed={wind}")
    height = 3.0
    x0 = initial_state(
        params,
        position=(0.0, 0.0, height),
        rotor_speeds=hover_trim_speeds(params),
        tether_length=height + 5.0,
    )
    loop = ClosedLoop(params, x0)
    fsw = loop.fsw
    fsw.arm()
    fsw.mode = FlightMode.HOVER
    fsw.landed = False
    fsw.delivered_thrust = params.drone.mass * params.environment.gravity
    fsw.land(loop.vehicle_state())
    contact = None
    while loop.t < 40.0 and fsw.mode != FlightMode.IDLE:
        loop.advance()
        row = loop.sim.log_row()
        if contact is None and row[COL["ground_normal"]] > 0.0:
            contact = (-row[COL["vz"]], math.hypot(row[COL["vx"]], row[COL["vy"]]))
    assert fsw.mode == FlightMode.IDLE and fsw.landed  # landed and disarmed
    assert contact is not None
    sink, drift = contact
    # no fall at the end: it sinks onto the pad at the commanded descent speed (a spool-down from
    # 8 cm at half the weight gives sqrt(0.3^2 + 2 (g / 2) 0.08) = 0.94 m/s)
    assert sink < LANDING_SPEED + 0.05, contact
    assert drift < 0.2, contact
    assert np.hypot(*loop.sim.log_row()[COL["x"] : COL["x"] + 2]) < 0.5
