"""Each loop settles with the time constant its pole implies (within 25 %), on the full nonlinear
plant: 63 % of a small step is reached after about 1/pole."""

from __future__ import annotations

import math

import numpy as np
import pytest

from awe_core.frames import hover_euler_from_dcm
from firmware_py.flight_software import FlightSoftware, Telemetry
from firmware_py.hover_control import HoverSetpoint
from firmware_py.modes import FlightMode
from sim.propellers import hover_trim_speeds
from tests.conftest import arm_in_hover, hovering_loop, make_params
from tools.closed_loop import ClosedLoop

PARAMS = make_params("wind.speed=0")
HEIGHT = 30.0


def hovering(flight_software=None) -> ClosedLoop:
    """Hovering still at 30 m, rotors at trim, tether slack."""
    return hovering_loop(PARAMS, HEIGHT, flight_software)


def rise_time(loop: ClosedLoop, signal, start: float, target: float, horizon: float) -> float:
    """Time [s] until ``signal(state)`` has covered 63.2 % of the way from start to target."""
    level = start + (1 - math.exp(-1)) * (target - start)
    sign = math.copysign(1.0, target - start)
    t0 = loop.t
    prev_t, prev = 0.0, signal(loop.vehicle_state())
    while loop.t - t0 < horizon:
        loop.advance()
        now = signal(loop.vehicle_state())
        if sign * (now - level) >= 0:  # interpolate between the two loop samples
            return prev_t + (loop.t - t0 - prev_t) * (level - prev) / (now - prev)
        prev_t, prev = loop.t - t0, now
    raise AssertionError(f"no 63 % rise within {horizon} s")


class InnerLoops:
    """Rate loop (and optionally the hover attitude loop) alone, thrust = weight / tilt."""

    def __init__(self, rate_ref=None, angles_ref=None) -> None:
        self.fsw = FlightSoftware(PARAMS)
        self.dt = self.fsw.dt
        self.rate_ref = rate_ref
        self.angles_ref = angles_ref
        self.speeds = hover_trim_speeds(PARAMS)

    def step(self, state) -> Telemetry:
        fsw = self.fsw
        if self.angles_ref is not None:
            rate_ref = fsw.hover.attitude_rates(state, *self.angles_ref)
        else:
            rate_ref = np.asarray(self.rate_ref)
        moment = fsw.rate_loop.update(fsw.rate_loop.limit(rate_ref), state.rates)
        moment[2] = fsw.yaw_shaper.shape(float(moment[2]), float(np.mean(self.speeds)))
        thrust = PARAMS.drone.mass * PARAMS.environment.gravity / max(state.H[2, 2], 0.5)
        alloc = fsw.allocator.allocate(thrust, moment, 0.0)
        self.speeds = alloc.rotor_speeds
        return Telemetry(
            mode=FlightMode.HOVER,
            rotor_speeds=alloc.rotor_speeds,
            surfaces=alloc.surfaces,
            rate_ref=rate_ref,
        )


def expect(measured: float, pole: float) -> None:
    assert abs(measured * pole - 1.0) < 0.25, f"63 % after {measured:.3f} s, pole {pole}"


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rate_loop(axis):
    step = np.zeros(3)
    step[axis] = 0.05
    loop = hovering(InnerLoops(rate_ref=step))
    t63 = rise_time(loop, lambda s: s.rates[axis], 0.0, step[axis], 0.5)
    expect(t63, PARAMS.control.pole_rates)


@pytest.mark.parametrize("axis", [0, 1])
def test_hover_attitude_loop(axis):
    ref = [0.0, 0.0, 0.0]
    ref[axis] = 0.03  # small: the rotors stay far from their limits
    loop = hovering(InnerLoops(angles_ref=ref))
    t63 = rise_time(loop, lambda s: hover_euler_from_dcm(s.H)[axis], 0.0, 0.03, 2.0)
    expect(t63, PARAMS.control.pole_hover_attitude)


def armed_hover(setpoint: HoverSetpoint) -> ClosedLoop:
    loop = hovering()
    arm_in_hover(loop).setpoint = setpoint
    return loop


def test_hover_speed_loop():
    loop = armed_hover(
        HoverSetpoint(
            position=np.array([0.0, 0.0, HEIGHT]),
            velocity=np.array([1.0, 0.0, 0.0]),
            track_position=False,
        )
    )
    t63 = rise_time(loop, lambda s: s.velocity[0], 0.0, 1.0, 5.0)
    expect(t63, PARAMS.control.pole_hover_speed)


def test_hover_position_loop():
    loop = armed_hover(HoverSetpoint(position=np.array([2.0, 0.0, HEIGHT])))
    t63 = rise_time(loop, lambda s: s.position[0], 0.0, 2.0, 20.0)
    expect(t63, PARAMS.control.pole_hover_position)


def test_hover_altitude_loop():
    loop = armed_hover(HoverSetpoint(position=np.array([0.0, 0.0, HEIGHT + 0.3])))
    t63 = rise_time(loop, lambda s: s.position[2], HEIGHT, HEIGHT + 0.3, 2.0)
    expect(t63, PARAMS.control.pole_hover_attitude)
