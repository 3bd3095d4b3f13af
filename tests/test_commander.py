"""The commander's answers to ground tools on synthetic states: each request accepted or refused
as the state allows, with the reason, and the return-to-launch sequence."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import load_params
from firmware_py.commander import Commander
from firmware_py.flight_software import FlightSoftware
from firmware_py.modes import FlightMode
from firmware_py.vehicle_state import VehicleState
from links.hil import HOME_ALT_M

PARAMS = load_params()
OK, DENIED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED
NAN = math.nan


def state(position=(0.0, 0.0, 0.1), velocity=(0.0, 0.0, 0.0)) -> VehicleState:
    return VehicleState(
        t=0.0,
        position=np.array(position),
        velocity=np.array(velocity),
        acceleration=np.zeros(3),
        H=np.eye(3),
        rates=np.zeros(3),
        air_velocity=np.zeros(3),
    )


def on_pad() -> tuple[Commander, FlightSoftware]:
    fsw = FlightSoftware(PARAMS)
    return Commander(PARAMS, fsw), fsw


def flying(height: float = 30.0) -> tuple[Commander, FlightSoftware, VehicleState]:
    cmd, fsw = on_pad()
    s = state((5.0, 3.0, height))
    fsw.arm()
    fsw.goto(s, s.position, 0.0)
    fsw.landed = False
    return cmd, fsw, s


def params7(*p: float) -> tuple[float, ...]:
    return tuple(p) + (NAN,) * (7 - len(p))


def test_takeoff_asked_while_disarmed_starts_when_armed():
    cmd, fsw = on_pad()
    s = state()
    result, _ = cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(-1, 0, 0), s)
    assert result == OK and fsw.mode == FlightMode.IDLE and not fsw.armed
    result, text = cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(1), s)
    assert result == OK and text == "Armed"
    assert fsw.armed and fsw.mode == FlightMode.HOVER
    assert fsw.setpoint.position[2] == PARAMS.supervisor.takeoff_altitude


def test_arming_is_refused_while_the_sensor_samples_do_not_come():
    """The pre-arm check: no HIL samples (the process clears sensors_ok), no arming; a take-off
    asked meanwhile waits for the arming that follows once they come again."""
    cmd, fsw = on_pad()
    s = state()
    assert cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(-1, 0, 0), s)[0] == OK
    cmd.sensors_ok = False
    result, text = cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(1), s)
    assert result == DENIED and "no sensor data" in text and not fsw.armed
    assert fsw.mode == FlightMode.IDLE
    cmd.sensors_ok = True
    assert cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(1), s) == (OK, "Armed")
    assert fsw.mode == FlightMode.HOVER


def test_takeoff_altitude_is_above_mean_sea_level_as_px4():
    cmd, fsw = on_pad()
    fsw.arm()
    s = state()
    result, _ = cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(*(NAN,) * 6, HOME_ALT_M + 12), s)
    assert result == OK and fsw.setpoint.position[2] == 12.0
    # 5 m AMSL is far below home: refused, with the reason
    cmd, fsw = on_pad()
    result, text = cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(*(NAN,) * 6, 5.0), s)
    assert result == DENIED and "too low" in text


def test_what_needs_the_ground_is_refused_in_the_air_and_the_other_way_round():
    cmd, fsw, s = flying()
    assert cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(0), s)[0] == DENIED
    assert fsw.armed
    assert cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(), s)[0] == DENIED
    # a forced disarm is obeyed
    assert cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(0, 21196), s)[0] == OK
    assert not fsw.armed
    cmd, fsw = on_pad()
    result, text = cmd.command(mavlink.MAV_CMD_NAV_LAND, params7(), state())
    assert result == DENIED and "ground" in text
    assert cmd.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, params7(), state())[0] == DENIED


def test_modes():
    cmd, fsw, s = flying()
    assert cmd.set_mode(4, 6, s)[0] == OK and fsw.mode == FlightMode.LAND
    cmd, fsw, s = flying()
    result, text = cmd.set_mode(4, 4, s)
    assert result == DENIED and "not offered" in text  # no mission runner given
    assert cmd.set_mode(7, 0, s)[0] == DENIED  # STABILIZED: not offered
    assert cmd.command(mavlink.MAV_CMD_DO_SET_MODE, params7(1, 4, 3), s)[0] == OK  # Hold
    assert fsw.mode == FlightMode.HOVER and np.allclose(fsw.setpoint.position, s.position)
    fsw.mode = FlightMode.FREE_FLIGHT
    assert cmd.set_mode(4, 3, s)[0] == DENIED  # Hold from forward flight: transition first


def test_return_to_launch_flies_above_the_pad_then_lands():
    cmd, fsw, s = flying(height=20.0)
    assert cmd.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, params7(), s)[0] == OK
    # not below the take-off altitude on the way back
    assert fsw.setpoint.position.tolist() == [0.0, 0.0, PARAMS.supervisor.takeoff_altitude]
    assert cmd.step(s) is None and fsw.mode == FlightMode.HOVER  # still 5.8 m away
    above = state((0.3, -0.2, 30.0), (0.1, 0.0, 0.0))
    assert cmd.step(above) is not None
    assert fsw.mode == FlightMode.LAND
    assert fsw.setpoint.position[:2].tolist() == [0.0, 0.0]


def test_the_shown_mode_is_takeoff_while_it_climbs_and_return_until_the_landing():
    cmd, fsw = on_pad()
    assert cmd.shown_mode() is None  # the flight mode tells
    ground = state()
    assert cmd.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, params7(1), ground)[0] == OK
    assert (
        cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(0, 0, 0, NAN, 0, 0, NAN), ground)[0] == OK
    )
    fsw.landed = False
    height = PARAMS.supervisor.takeoff_altitude
    assert cmd.step(state((0.0, 0.0, height - 0.6))) is None and cmd.shown_mode() == (4, 2)
    cmd.step(state((0.0, 0.0, height - 0.4)))
    assert cmd.shown_mode() is None  # reached: PX4 holds after a take-off
    # a take-off replaced by another request is over at once
    cmd, fsw = on_pad()
    fsw.arm()
    cmd.command(mavlink.MAV_CMD_NAV_TAKEOFF, params7(0, 0, 0, NAN, 0, 0, NAN), ground)
    fsw.landed = False
    low = state((0.0, 0.0, 5.0))
    assert cmd.shown_mode() == (4, 2)
    assert cmd.set_mode(4, 3, low)[0] == OK  # Hold
    assert cmd.shown_mode() is None
    # Return: shown until the landing above the pad starts
    cmd, fsw, s = flying(height=20.0)
    assert cmd.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, params7(), s)[0] == OK
    assert cmd.shown_mode() == (4, 5)
    cmd.step(state((0.3, -0.2, 30.0), (0.1, 0.0, 0.0)))
    assert fsw.mode == FlightMode.LAND and cmd.shown_mode() is None


def test_reposition_hovers_to_a_global_point_and_is_refused_where_it_cannot_fly():
    """DO_REPOSITION (MAVSDK goto_location, QGroundControl's Go to location): lat/lon [deg] and
    altitude AMSL [m] map to F by the HIL link's projection (lat_lon_of is the oracle)."""
    from links.hil import lat_lon_of

    reposition = mavlink.MAV_CMD_DO_REPOSITION
    lat, lon = lat_lon_of(20.0, -10.0)
    p = params7(-1, 0, 0, NAN, lat * 1e-7, lon * 1e-7, HOME_ALT_M + 25.0)
    cmd, fsw = on_pad()
    assert cmd.command(reposition, p, state())[0] == DENIED  # on the ground
    cmd, fsw, s = flying(height=30.0)
    assert cmd.command(reposition, p, s)[0] == OK
    assert np.allclose(fsw.setpoint.position, [20.0, -10.0, 25.0], atol=0.02)
    keep = params7(-1, 0, 0, NAN, NAN, NAN, NAN)  # NaN everywhere: hover where it is
    assert cmd.command(reposition, keep, s)[0] == OK
    assert np.allclose(fsw.setpoint.position, s.position)
    low = params7(-1, 0, 0, NAN, NAN, NAN, HOME_ALT_M + 1.0)
    result, text = cmd.command(reposition, low, s)
    assert result == DENIED and "too low" in text
    far_lat, far_lon = lat_lon_of(PARAMS.tether.max_length, 0.0)
    far = params7(-1, 0, 0, NAN, far_lat * 1e-7, far_lon * 1e-7, NAN)
    result, text = cmd.command(reposition, far, s)
    assert result == DENIED and "farther" in text
    fsw.mode = FlightMode.FREE_FLIGHT
    assert cmd.command(reposition, p, s)[0] == DENIED  # only while hovering
