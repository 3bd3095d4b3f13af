"""Pure pieces of the reentry strategies and the landing glide: the new ground commands, the
rotation planner, the tethered patterns, free flight out of taut-tether flight, the per-strategy
reel-in speed, the mission's per-strategy commands and Loyd's bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from awe_core.frames import tether_frame
from firmware_py.flight_node import FlightNode
from firmware_py.flight_software import FlightSoftware
from firmware_py.free_flight import FlightSetpoint, FreeFlightController
from firmware_py.gains import Gains
from firmware_py.modes import FlightMode
from firmware_py.tethered_control import (
    FigureEightPlanner,
    Pattern,
    RotationPlanner,
    TetheredPattern,
    velocity_angle,
    velocity_angle_reference,
)
from firmware_py.transition import tethered_attitude
from firmware_py.vehicle_state import VehicleState
from groundstation.supervisor import (
    DroneRequest,
    Gate,
    Phase,
    SupervisorOutput,
    WinchMode,
)
from groundstation.winch_laws import ReentryController, reentry_speed_reference
from links.ground import ARGUMENT_COUNT, Action, DroneCommand, command_from_params
from tests.conftest import make_params
from tools.missions.pumping import PumpingMission, loyd_bound

# --- commands ----------------------------------------------------------------------------------


def test_actions_are_append_only_and_all_have_an_argument_count():
    assert [(a.name, a.value) for a in Action][-3:] == [
        ("TRANSITION_TO_HOVER", 8),
        ("FLY_FREE", 9),
        ("FLY_TETHERED_PATTERN", 10),
    ]
    assert set(ARGUMENT_COUNT) == set(Action)
    assert ARGUMENT_COUNT[Action.FLY_FREE] == 5  # the slope optional
    assert ARGUMENT_COUNT[Action.FLY_TETHERED_PATTERN] == 5


@pytest.mark.parametrize(
    ("action", "args"),
    [
        (Action.FLY_FREE, (50.0, -140.0, 150.0, 28.0, 0.08)),
        (Action.FLY_TETHERED_PATTERN, (1, 0.45, 0.5, 0, 0)),
    ],
)
def test_new_commands_survive_the_codec(action, args):
    cmd = DroneCommand.make(action, *args)
    decoded = command_from_params(cmd.params())
    assert decoded == cmd


def test_fly_free_without_its_slope_is_level_and_a_bad_one_is_refused():
    """p6 (the slope) is optional: a sender that leaves it unused (NaN) gets a level glide."""
    decoded = command_from_params(DroneCommand.make(Action.FLY_FREE, 5.0, 6.0, 50.0, 28.0).params())
    assert decoded.args == (5.0, 6.0, 50.0, 28.0, 0.0)
    node = _Node(make_params(), _crosswind_state())
    node.fsw.arm()
    node.fsw.fly_tethered(node.state)
    assert node.command(decoded) == mavlink.MAV_RESULT_ACCEPTED
    assert node.fsw.flight_setpoint.slope == 0.0
    steep = DroneCommand.make(Action.FLY_FREE, 5.0, 6.0, 50.0, 28.0, -0.1)
    assert node.command(command_from_params(steep.params())) == mavlink.MAV_RESULT_DENIED


def _tethered_state(position, velocity) -> VehicleState:
    p = np.asarray(position, float)
    v = np.asarray(velocity, float)
    H = tethered_attitude(p, v)
    z = np.zeros(3)
    return VehicleState(0.0, p, v, z, H, z, H @ v)


class _Node(FlightNode):
    """A flight node whose state is set directly (no HIL sample)."""

    def __init__(self, params, state: VehicleState) -> None:
        super().__init__(params)
        self.state = state


def _crosswind_state() -> VehicleState:
    el, az = 0.45, 0.2
    L = tether_frame(el, az)
    return _tethered_state(320.0 * L[0], -28.0 * L[2])  # flying towards + azimuth


def test_fly_free_leaves_taut_tether_flight_at_once():
    params = make_params()
    node = _Node(params, _crosswind_state())
    fsw = node.fsw
    assert isinstance(fsw, FlightSoftware)
    fsw.arm()
    fsw.fly_tethered(node.state)
    assert fsw.mode == FlightMode.TETHERED
    cmd = command_from_params(DroneCommand.make(Action.FLY_FREE, 50.0, 140.0, 150.0, 28.0).params())
    assert node.command(cmd) == mavlink.MAV_RESULT_ACCEPTED
    assert fsw.mode == FlightMode.FREE_FLIGHT
    sp = fsw.flight_setpoint
    assert not sp.loop and sp.altitude == 150.0 and sp.airspeed == 28.0
    np.testing.assert_allclose(sp.waypoints[0], [50.0, 140.0])
    tm = fsw.step(node.state)  # the free-flight controller runs on it
    assert tm.mode == FlightMode.FREE_FLIGHT and np.all(np.isfinite(tm.rate_ref))
    bad = DroneCommand.make(Action.FLY_FREE, 0.0, 0.0, 50.0, 0.0)
    assert node.command(bad) == mavlink.MAV_RESULT_DENIED


def test_fly_free_from_hover_goes_through_the_forward_transition():
    params = make_params()
    z = np.zeros(3)
    hover = VehicleState(0.0, np.array([0.0, 0.0, 30.0]), z, z, np.eye(3), z, z)
    node = _Node(params, hover)
    node.fsw.arm()
    node.fsw.goto(hover, hover.position, 0.0)
    node.command(DroneCommand.make(Action.FLY_FREE, 0.0, 0.0, 50.0, 28.0))
    assert node.fsw.mode == FlightMode.TRANSITION_FORWARD
    assert node.fsw._after_transition == FlightMode.FREE_FLIGHT


def test_tethered_pattern_switches_the_planner_in_flight_and_enters_from_free_flight():
    params = make_params()
    state = _crosswind_state()
    node = _Node(params, state)
    fsw = node.fsw
    fsw.arm()
    fsw.fly_tethered(state)
    assert isinstance(fsw.tethered.planner, FigureEightPlanner)
    assert node.command(DroneCommand.make(Action.FLY_TETHERED_PATTERN, 1, 0.45, 0.5, 0, 0)) == 0
    assert fsw.mode == FlightMode.TETHERED
    assert isinstance(fsw.tethered.planner, RotationPlanner)
    # from free flight: enters taut-tether flight with the requested figure of eight
    fsw.fly_free(state, fsw.flight_setpoint)
    assert fsw.mode == FlightMode.FREE_FLIGHT
    node.command(DroneCommand.make(Action.FLY_TETHERED_PATTERN, 0, 1.13, 1.2, 0.8, -1))
    assert fsw.mode == FlightMode.TETHERED
    planner = fsw.tethered.planner
    assert isinstance(planner, FigureEightPlanner)
    assert (planner.target_elevation, planner.target_azimuth, planner.switch_azimuth) == (
        pytest.approx(1.13),
        pytest.approx(1.2),
        pytest.approx(0.8),
    )
    assert planner.down == -1.0  # up-loops
    for bad in ((2, 0.5, 0.5, 0.3, 0), (0, 1.7, 0.5, 0.3, 0), (0, 0.0, 0.5, 0.3, 0)):
        assert node.command(DroneCommand.make(Action.FLY_TETHERED_PATTERN, *bad)) == (
            mavlink.MAV_RESULT_DENIED
        )


# --- rotation planner ------------------------------------------------------------------------


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_rotation_target_runs_ahead_the_way_the_drone_flies(direction):
    el, az = 0.45, 0.3
    L = tether_frame(el, az)
    nu = velocity_angle(-direction * L[2], L)  # -L_W: towards + azimuth
    planner = RotationPlanner(0.45, 0.5)
    planner.reset(az, nu)
    assert planner.direction == direction
    t_az, t_el = planner.target(az)
    assert t_az == pytest.approx(az + direction * 0.5) and t_el == 0.45
    # behind the ground station the target wraps and the reference still points ahead
    back = math.pi - 0.1 if direction > 0 else -math.pi + 0.1
    t_az, _ = planner.target(back)
    assert abs(t_az) <= math.pi
    nu_ref = velocity_angle_reference(back, el, t_az, el)
    assert math.sin(nu_ref) == pytest.approx(-direction, abs=1e-9)  # along the rotation


def test_rotation_planner_counts_the_swept_azimuth_through_the_back():
    planner = RotationPlanner(0.45, 0.5)
    planner.reset(0.0, -math.pi / 2)  # towards + azimuth
    for az in np.linspace(0.0, 2 * math.pi, 73):
        planner.target(math.remainder(az, 2 * math.pi))
    assert planner.swept == pytest.approx(2 * math.pi, abs=1e-9)


def test_traction_pattern_is_the_tethered_defaults():
    params = make_params()
    t = params.tethered
    p = TetheredPattern.traction(params)
    assert p == TetheredPattern(
        Pattern.FIGURE_EIGHT, t.target_elevation, t.target_azimuth, t.switch_azimuth
    )


# --- winch -------------------------------------------------------------------------------------


def test_reentry_speed_follows_the_strategy():
    sets = (
        "winch_control.reentry_speed=-2.5",
        "winch_control.rotation_reentry_speed=-0.9",
        "winch_control.climb_descend_reentry_speed=-1.7",
    )
    for strategy, expected in (("rotation", -0.9), ("climb-descend", -1.7), ("free-flight", -2.5)):
        params = make_params(f"supervisor.strategy={strategy}", *sets)
        assert reentry_speed_reference(params) == expected
        assert ReentryController(params).speed_reference == expected


# --- mission ----------------------------------------------------------------------------------


class _Inputs:
    """The parts of MissionInputs that PumpingMission._commands reads."""

    def __init__(self, position, mode=FlightMode.TETHERED) -> None:
        self.drone = type("D", (), {"position": tuple(position), "mode": mode})()


def _entry(phase: Phase, request: DroneRequest, target=None) -> SupervisorOutput:
    return SupervisorOutput(
        phase, Gate.NONE, Gate.NONE, request, target, WinchMode.LOW_FORCE, 1, (), None, 0.0, True
    )


def test_each_strategy_commands_its_own_reentry():
    drone = (300.0, 120.0, 130.0)
    cmds = {}
    for strategy in ("free-flight", "rotation", "climb-descend"):
        mission = PumpingMission(make_params(f"supervisor.strategy={strategy}"), progress=False)
        request = mission.supervisor.update  # noqa: F841 (the supervisor is not needed here)
        req = {
            "free-flight": DroneRequest.REENTRY_FREE_FLIGHT,
            "rotation": DroneRequest.REENTRY_ROTATION,
            "climb-descend": DroneRequest.REENTRY_CLIMB_DESCEND,
        }[strategy]
        (cmd,) = mission._commands(_entry(Phase.REENTRY, req), _Inputs(drone))
        cmds[strategy] = cmd
    ff, rot, cd = cmds["free-flight"], cmds["rotation"], cmds["climb-descend"]
    assert ff.action == Action.FLY_FREE
    assert ff.args[0] < drone[0] and ff.args[1] > 0  # upwind of the drone, on its side
    assert rot.action == cd.action == Action.FLY_TETHERED_PATTERN
    assert rot.args[0] == Pattern.ROTATION
    assert cd.args[0] == Pattern.FIGURE_EIGHT and cd.args[1] > math.radians(60)
    # the next traction brings the traction figure back; a repeat is not sent
    mission = PumpingMission(make_params("supervisor.strategy=climb-descend"), progress=False)
    mission._commands(_entry(Phase.REENTRY, DroneRequest.REENTRY_CLIMB_DESCEND), _Inputs(drone))
    (back,) = mission._commands(
        _entry(Phase.TRACTION, DroneRequest.TETHERED_TRACTION), _Inputs(drone)
    )
    assert back.args[1] == pytest.approx(mission.params.tethered.target_elevation, abs=1e-6)
    assert (
        mission._commands(_entry(Phase.TRACTION, DroneRequest.TETHERED_TRACTION), _Inputs(drone))
        == []
    )


def test_landing_glide_flies_free_to_the_aim_point():
    mission = PumpingMission(make_params(), progress=False)
    (cmd,) = mission._commands(
        _entry(Phase.LANDING_GLIDE, DroneRequest.LANDING_GLIDE, (0.0, 0.0, 50.0)),
        _Inputs((280.0, 0.0, 120.0)),
    )
    assert cmd.action == Action.FLY_FREE and cmd.args[:3] == (0.0, 0.0, 50.0)


def test_loyd_bound_matches_the_generation_law_optimum():
    """docs/winch.md: C_L 1.8, E 8, S 0.21 m^2, 7 m/s at 25 deg: P* = 573.7 W."""
    p = loyd_bound(1.225, 0.21, 1.8, 8.0, 7.0, math.radians(25))
    assert p == pytest.approx(573.7, abs=0.1)
    # brute force over the reel-out speed of F v = C_F (u - v)^2 v
    c_f = 0.5 * 1.225 * 0.21 * 1.8 * 64 * (1 + 1 / 64) ** 1.5
    u = 7.0 * math.cos(math.radians(25))
    v = np.linspace(0.0, u, 200001)
    assert np.max(c_f * (u - v) ** 2 * v) == pytest.approx(p, rel=1e-6)
    assert math.isnan(loyd_bound(1.225, 0.21, 1.8, math.nan, 7.0, 0.4))


@given(
    st.floats(-400.0, 400.0),
    st.floats(-400.0, 400.0),
    st.floats(-30.0, 30.0),
    st.floats(-30.0, 30.0),
    st.floats(0.0, 0.5),
)
def test_the_glide_cone_rises_with_the_distance_from_its_waypoint(x, y, vx, vy, slope):
    """Oracle: alt + slope * |p - waypoint| by the formula, and its rate as the difference of that
    formula over a short time along the velocity."""
    assume(math.hypot(x - 20.0, y + 10.0) > 1.0)
    ff = FreeFlightController(make_params(), Gains.from_poles(make_params().control))
    sp = FlightSetpoint(waypoints=[np.array([20.0, -10.0])], loop=False, altitude=50.0, slope=slope)

    def state(t: float) -> VehicleState:
        p = np.array([x + vx * t, y + vy * t, 80.0])
        z = np.zeros(3)
        return VehicleState(t, p, np.array([vx, vy, -2.0]), z, np.eye(3), z, z)

    ref, rate = ff.altitude_reference(state(0.0), sp)
    assert ref == pytest.approx(50.0 + slope * math.hypot(x - 20.0, y + 10.0))
    h = 1e-4
    numeric = ff.altitude_reference(state(h), sp)[0] - ff.altitude_reference(state(-h), sp)[0]
    assert rate == pytest.approx(numeric / (2 * h), abs=1e-5)
    level = FlightSetpoint(waypoints=sp.waypoints, loop=False, altitude=50.0)
    assert ff.altitude_reference(state(0.0), level) == (50.0, 0.0)
