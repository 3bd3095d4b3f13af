"""The landing's last centimetres on the full plant: the rotors spool down at ground contact, not
before it, so the drone touches the pad at its descent speed (docs/control.md, "Landing")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.flight_software import LANDING_SPEED
from firmware_py.modes import FlightMode
from sim.simulator import PLANT_COLUMNS
from tests.conftest import arm_in_hover, hovering_loop, make_params
from tools.closed_loop import ClosedLoop

COL = {name: i for i, name in enumerate(PLANT_COLUMNS)}


def landing(wind: float, height: float = 3.0) -> tuple[ClosedLoop, tuple[float, float] | None]:
    """Hover ``height`` [m] above the pad in ``wind`` [m/s], land; (the loop at the end or after
    40 s, (sink, drift) [m/s] at the first ground contact)."""
    loop = hovering_loop(make_params(f"wind.speed={wind}"), height)
    fsw = arm_in_hover(loop)
    fsw.land(loop.vehicle_state())
    contact = None
    while loop.t < 40.0 and fsw.mode != FlightMode.IDLE:
        loop.advance()
        row = loop.sim.log_row()
        if contact is None and row[COL["ground_normal"]] > 0.0:
            contact = (-row[COL["vz"]], math.hypot(row[COL["vx"]], row[COL["vy"]]))
    return loop, contact


@pytest.mark.parametrize("wind", [0.0, 4.0])
def test_a_level_landing_touches_down_at_the_descent_speed(wind):
    """Level in still air and light wind (at 4 m/s the pumping missions touched down at
    0.6-0.7 m/s when the spool-down began 8 cm above the pad: a fall at half the weight)."""
    loop, contact = landing(wind)
    fsw = loop.fsw
    assert fsw.mode == FlightMode.IDLE and fsw.landed  # landed and disarmed
    assert contact is not None
    sink, drift = contact
    # no fall at the end: it sinks onto the pad at the commanded descent speed (a spool-down from
    # 8 cm at half the weight gives sqrt(0.3^2 + 2 (g / 2) 0.08) = 0.94 m/s)
    assert sink < LANDING_SPEED + 0.05, contact
    assert drift < 0.2, contact
    assert np.hypot(*loop.sim.log_row()[COL["x"] : COL["x"] + 2]) < 0.5


def test_in_a_strong_wind_the_drone_stays_on_the_pad_and_disarms():
    """At 12 m/s, with the rotors held at half the weight after contact, the drone slid downwind
    on its feet at up to 1.8 m/s and never landed; spooled down to zero it stays put."""
    loop, contact = landing(12.0)
    assert contact is not None
    assert loop.fsw.mode == FlightMode.IDLE and loop.fsw.landed, loop.t
    row = loop.sim.log_row()
    assert math.hypot(row[COL["x"]], row[COL["y"]]) < 2.0  # the pumping missions' bar
