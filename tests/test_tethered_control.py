"""Pure pieces of taut-tether flight: velocity angle, its reference, tether-set kinematics, the
figure-of-eight planner, the tethered transition attitude."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from awe_core.frames import rot_x, rot_y, rot_z, tether_euler_to_dcm, tether_frame
from firmware_py.attitude import slerp_dcm, tether_body_rates
from firmware_py.gains import Gains
from firmware_py.tethered_control import (
    FigureEightPlanner,
    TetheredController,
    velocity_angle,
    velocity_angle_reference,
)
from firmware_py.transition import (
    TETHERED_PITCH_SHARE,
    TransitionController,
    ramp_attitude,
    tethered_attitude,
)
from firmware_py.vehicle_state import VehicleState
from sim.aerodynamics import flow_angles
from tests.conftest import make_params

small = st.floats(-1.2, 1.2)


@given(st.floats(0.1, 1.2), st.floats(-1.0, 1.0), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_reference_points_towards_the_target(elevation, azimuth, d_az, d_el):
    """Moving along nu_ref brings the drone closer to the target (first order on the sphere)."""
    if abs(d_az) + abs(d_el) < 1e-3:
        return
    nu = velocity_angle_reference(azimuth, elevation, azimuth + d_az, elevation + d_el)
    L = tether_frame(elevation, azimuth)
    direction = math.cos(nu) * L[1] + math.sin(nu) * L[2]  # unit tangent with that nu
    assert abs(velocity_angle(direction, L) - nu) < 1e-9
    target = tether_frame(elevation + d_el, azimuth + d_az)[0]
    here = L[0]
    step = here + 1e-4 * direction
    assert np.linalg.norm(step / np.linalg.norm(step) - target) < np.linalg.norm(here - target)


@given(small, small, small, small, small, small)
def test_tether_set_body_rates_match_the_defining_sequence(phi, theta, psi, dphi, dtheta, dpsi):
    def h_bl(a):
        return rot_x(-a[2]) @ rot_y(-a[1]) @ rot_z(-a[0])

    a = np.array([phi, theta, psi])
    rates = np.array([dphi, dtheta, dpsi])
    h = 1e-6
    W = -(h_bl(a + h * rates) - h_bl(a - h * rates)) / (2 * h) @ h_bl(a).T
    numeric = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(tether_body_rates(a, rates), numeric, atol=1e-6)


def test_aligned_drone_has_nu_equal_to_half_pi_minus_psi():
    el, az, psi = 0.4, 0.2, 0.9
    H = tether_euler_to_dcm((0.0, 0.0, psi), el, az)
    L = tether_frame(el, az)
    assert abs(velocity_angle(H[2], L) - (math.pi / 2 - psi)) < 1e-12


def test_planner_switches_sides_and_forces_down_loops():
    p = make_params("tethered.switch_azimuth=0.3", "tethered.target_azimuth=0.5")
    planner = FigureEightPlanner(p)
    planner.reset(0.0, -math.pi / 2)  # in the middle, heading towards positive azimuth
    assert planner.target(0.1)[0] == 0.5
    assert planner.target(0.31)[0] == -0.5 and planner.turning == -1.0  # nu decreasing: down
    assert planner.target(-0.31)[0] == 0.5 and planner.turning == 1.0
    assert planner.figures == 2


def test_planner_heads_back_to_the_middle_before_switching():
    planner = FigureEightPlanner(make_params("tethered.switch_azimuth=0.3"))
    planner.reset(0.5, -math.pi / 2)  # beyond the switch azimuth, still heading outwards
    assert planner.target(0.5)[0] < 0 and planner.turning == 0.0  # no loop, no switch count
    assert planner.figures == 0


def test_tethered_attitude_aligns_the_upper_wing_with_the_tether():
    p = np.array([120.0, 30.0, 70.0])
    H = tethered_attitude(p, np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(H @ H.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(H[0], p / np.linalg.norm(p))
    assert abs(H[2] @ H[0]) < 1e-12 and H[2][1] > 0.9  # nose crosswind, in the tangent plane


def test_slerp_ends_and_midpoint():
    A = rot_z(0.3)
    B = rot_x(1.1) @ rot_z(0.3)
    np.testing.assert_allclose(slerp_dcm(A, B, 0.0), A, atol=1e-12)
    np.testing.assert_allclose(slerp_dcm(A, B, 1.0), B, atol=1e-12)
    np.testing.assert_allclose(slerp_dcm(A, B, 0.5), rot_x(0.55) @ rot_z(0.3), atol=1e-12)


def _controller(*overrides):
    p = make_params(*overrides)
    return p, TetheredController(p, Gains.from_poles(p.control))


def test_level_flight_across_the_window_asks_for_side_force_upwards():
    """nu = +-pi/2 (horizontal on the sphere), no nu error: the lateral wings must carry the
    weight's share across the path, m g cos(theta); the lead points the nose towards the zenith
    (towards nu = 0), by the design slope."""
    p, c = _controller()
    el, speed = 0.5, 30.0
    q_s = 0.5 * p.environment.air_density * speed**2 * p.drone.wing_surface
    expected = (
        p.drone.mass
        * p.environment.gravity
        * math.cos(el)
        / (q_s * p.tethered.design_side_force_slope)
    )
    west = c.sideslip_for(0.0, math.pi / 2, el, speed, speed)
    east = c.sideslip_for(0.0, -math.pi / 2, el, speed, speed)
    assert math.isclose(west, -expected, rel_tol=1e-12)  # nu = pi/2: lead towards smaller nu
    assert math.isclose(east, expected, rel_tol=1e-12)
    # flying straight up or down, gravity is along the path: no side force for it
    assert abs(c.sideslip_for(0.0, 0.0, el, speed, speed)) < 1e-15


@given(st.floats(-0.05, 0.05), st.floats(-math.pi, math.pi), st.floats(0.1, 1.2), st.floats(25, 45))
def test_side_slip_lead_gives_the_pole_on_the_design_model(err, nu, el, speed):
    """Unsaturated, the lead's side force turns the velocity at nu' = k (nu_ref - nu) on the
    design model m V nu' = F_S + m g cos(theta) sin(nu)."""
    p, c = _controller()
    lead = c.sideslip_for(err, nu, el, speed, speed)
    if abs(lead) >= p.tethered.max_sideslip:
        return
    q_s = 0.5 * p.environment.air_density * speed**2 * p.drone.wing_surface
    side = q_s * p.tethered.design_side_force_slope * lead
    m, g = p.drone.mass, p.environment.gravity
    nu_dot = (side + m * g * math.cos(el) * math.sin(nu)) / (m * speed)
    assert math.isclose(nu_dot, c.k * err, rel_tol=1e-9, abs_tol=1e-12)


def test_side_slip_lead_is_limited_below_the_lateral_wing_stall():
    p, c = _controller()
    assert c.sideslip_for(1.0, 0.0, 0.4, 30.0, 30.0) == p.tethered.max_sideslip
    assert c.sideslip_for(-1.0, 0.0, 0.4, 30.0, 30.0) == -p.tethered.max_sideslip


@given(st.floats(-math.pi, math.pi), st.floats(0.02, 0.3))
def test_pitch_offset_tilts_the_upper_wing_away_from_the_nose(psi, offset):
    """The (phi_L, theta_L) references of a body pitched nose-up by d against the tether:
    x_B . L_T = cos d and x_B . n = -sin d, n the nose direction of heading psi_L."""
    _, c = _controller(f"tethered.pitch_offset={offset}")
    el, az = 0.5, -0.2
    phi, theta = c.tilt_reference(psi, c.pitch_offset)
    H = tether_euler_to_dcm((phi, theta, psi), el, az)
    L = tether_frame(el, az)
    nose = math.sin(psi) * L[1] + math.cos(psi) * L[2]  # nu_n = pi/2 - psi_L
    assert abs(H[0] @ L[0] - math.cos(offset)) < 1e-12
    assert abs(H[0] @ nose + math.sin(offset)) < 1e-12


def test_no_pitch_offset_keeps_the_upper_wing_on_the_tether():
    _, c = _controller("tethered.pitch_offset=0")
    assert c.tilt_reference(0.7, c.pitch_offset) == (0.0, 0.0)


def _flying(c: TetheredController, psi: float, inflow: float, d: float) -> tuple[float, float]:
    """(angle of attack from the plant's flow angles, pitch_for) of a body pitched ``d`` against
    the tether at heading ``psi``, moving at 25 m/s along its nose direction n with the air
    flowing in along the tether at 25 tan(inflow) m/s (air-relative velocity 25 n - b L_T)."""
    el, az = 0.4, 0.3
    L = tether_frame(el, az)
    H = tether_euler_to_dcm((*c.tilt_reference(psi, d), psi), el, az)
    nose = math.sin(psi) * L[1] + math.cos(psi) * L[2]
    v = 25.0 * nose - 25.0 * math.tan(inflow) * L[0]
    air = H @ v
    state = VehicleState(0.0, 300.0 * L[0], v, np.zeros(3), H, np.zeros(3), air)
    return flow_angles(*air.tolist())[1], c.pitch_for(state, L)


@given(st.floats(-math.pi, math.pi), st.floats(0.0, 0.4), st.floats(-0.3, 0.3))
def test_pitch_for_holds_the_angle_of_attack_at_its_limit(psi, inflow, d):
    """A body pitched by what pitch_for asks flies at min(alpha_0 + pitch_offset, max_alpha),
    alpha_0 the angle with the nose in the tangent plane (here the inflow angle), whatever the
    body's pitch when it was asked (pitch_for has no loop of its own)."""
    _, c = _controller("tethered.pitch_offset=0.05", "tethered.max_alpha=0.22")
    alpha, _ = _flying(c, psi, inflow, 0.0)
    assert alpha == pytest.approx(inflow, abs=1e-9)  # nose in the tangent plane: alpha_0
    _, asked = _flying(c, psi, inflow, d)
    alpha, again = _flying(c, psi, inflow, asked)
    # 1e-3 rad: the tilt (phi_L, theta_L) of the taut-tether Euler set is a pitch about y_B only
    # to first order (it also turns the nose about x_B by their product): 7e-5 rad measured from
    # a body pitched 0.25 rad
    assert alpha == pytest.approx(min(inflow + 0.05, 0.22), abs=1e-3)
    assert again == pytest.approx(asked, abs=1e-3)


def test_the_angle_of_attack_limit_pitches_the_nose_down_only_above_it():
    _, c = _controller("tethered.pitch_offset=0", "tethered.max_alpha=0.22")
    assert _flying(c, 0.7, 0.1, 0.0)[1] == 0.0  # below the limit: the paper's theta_L = 0
    assert _flying(c, 0.7, 0.35, 0.0)[1] == pytest.approx(0.22 - 0.35, abs=1e-9)
    assert _flying(c, 0.7, 1.2, 0.0)[1] == -0.5  # at most 0.5 rad nose-down


def test_speed_floor_thrust():
    p, c = _controller("tethered.min_airspeed=30", "tethered.thrust=10", "tethered.max_thrust=60")
    assert c.thrust_for(35.0) == 10.0
    assert math.isclose(c.thrust_for(28.0), 10.0 + p.drone.mass * c.speed_gain * 2.0)
    assert c.thrust_for(5.0) == 60.0
    _, off = _controller("tethered.min_airspeed=0", "tethered.thrust=10")
    assert off.thrust_for(1.0) == 10.0


def test_planner_waits_for_the_target_elevation_before_a_loop():
    p = make_params(
        "tethered.switch_azimuth=0.3",
        "tethered.target_azimuth=0.5",
        "tethered.target_elevation=0.6",
        "tethered.switch_elevation_margin=0.05",
    )
    planner = FigureEightPlanner(p)
    planner.reset(0.0, -math.pi / 2)
    assert planner.target(0.35, 0.4, 200.0)[0] == 0.5  # too low: keep climbing towards it
    assert planner.figures == 0
    assert planner.target(0.35, 0.56, 200.0)[0] == -0.5  # within the margin: down-loop
    assert planner.turning == -1.0 and planner.figures == 1


def test_planner_turns_up_when_too_low_for_a_down_loop():
    p = make_params(
        "tethered.switch_azimuth=0.3",
        "tethered.target_azimuth=0.5",
        "tethered.down_loop_min_height=90",
    )
    planner = FigureEightPlanner(p)
    planner.reset(0.0, -math.pi / 2)
    # past the target azimuth the switch happens at any elevation, upwards below 90 m
    assert planner.target(0.51, 0.1, 40.0)[0] == -0.5
    assert planner.turning == 1.0  # nu increasing from -pi/2: towards the zenith


def _hover_state(H, position):
    z = np.zeros(3)
    return VehicleState(0.0, np.asarray(position, float), z, z, H, z, z)


def test_tethered_transition_pitches_over_before_rolling_about_the_nose():
    """First stage: the plain ramp (rotation about y_B only, no turn about the nose z_B, which
    hover cannot make fast); last stage: from level flight onto the tether attitude."""
    p = make_params()
    tr = TransitionController(p, Gains.from_poles(p.control))
    position = np.array([120.0, -40.0, 130.0])
    f = np.array([0.3, 1.0, 0.0]) / math.hypot(0.3, 1.0)
    hover = ramp_attitude(f, 0.0)
    tr.start(_hover_state(hover, position), forward=True, tethered=True)
    share = TETHERED_PITCH_SHARE * math.pi / 2
    for sigma in np.linspace(0.0, share, 7):
        np.testing.assert_allclose(
            tr._tethered_reference(position, sigma), ramp_attitude(f, sigma / TETHERED_PITCH_SHARE)
        )
    np.testing.assert_allclose(
        tr._tethered_reference(position, math.pi / 2), tethered_attitude(position, tr.direction)
    )


def test_tethered_transition_thrust_is_bounded_by_the_speed_loop():
    p = make_params("control.transition_min_airspeed=22", "tethered.thrust=10")
    g = Gains.from_poles(p.control)
    tr = TransitionController(p, g)
    H = tethered_attitude(np.array([120.0, 0.0, 100.0]), np.array([0.0, 1.0, 0.0]))
    fast = VehicleState(
        0.0,
        np.array([120.0, 0.0, 100.0]),
        np.zeros(3),
        np.zeros(3),
        H,
        np.zeros(3),
        np.array([0.0, 0.0, 30.0]),
    )
    assert tr._tethered_speed_thrust(fast, np.zeros(3)) == 10.0  # above the speed: no push
    slow = VehicleState(
        0.0, fast.position, np.zeros(3), np.zeros(3), H, np.zeros(3), np.array([0.0, 0.0, 12.0])
    )
    expected = p.drone.mass * g.hover_speed * 10.0
    assert math.isclose(tr._tethered_speed_thrust(slow, np.zeros(3)), expected)
