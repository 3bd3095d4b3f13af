"""Pure pieces of taut-tether flight: velocity angle, its reference, tether-set kinematics, the
figure-of-eight planner, the tethered transition attitude."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from awe_core.frames import rot_x, rot_y, rot_z, tether_euler_to_dcm, tether_frame
from firmware_py.attitude import slerp_dcm, tether_body_rates
from firmware_py.tethered_control import (
    FigureEightPlanner,
    velocity_angle,
    velocity_angle_reference,
)
from firmware_py.transition import tethered_attitude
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
