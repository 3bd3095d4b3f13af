"""Rotations and the three Euler-angle sets, against their defining rotation sequences."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from awe_core import frames
from sim.vec import quat_dcm

angle = st.floats(min_value=-math.pi + 1e-6, max_value=math.pi - 1e-6)
pitch = st.floats(min_value=-math.pi / 2 + 1e-3, max_value=math.pi / 2 - 1e-3)
quat = st.tuples(*[st.floats(min_value=-1, max_value=1)] * 4).filter(
    lambda q: np.linalg.norm(q) > 1e-3
)


def unit(q):
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q)


@given(quat)
def test_rotation_matrix_is_orthonormal(q):
    H = frames.quat_to_dcm(unit(q))
    np.testing.assert_allclose(H @ H.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(H) - 1.0) < 1e-12


@given(quat)
def test_kernel_dcm_equals_reference_and_quaternion_round_trips(q):
    q = unit(q)
    H = frames.quat_to_dcm(q)
    np.testing.assert_allclose(np.array(quat_dcm(*q)), H, atol=1e-14)
    q_back = frames.dcm_to_quat(H)
    assert min(np.linalg.norm(q_back - q), np.linalg.norm(q_back + q)) < 1e-9


def test_quaternion_rotating_about_z_gives_passive_rot_z():
    a = 0.7
    q = (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))
    np.testing.assert_allclose(frames.quat_to_dcm(q), frames.rot_z(a), atol=1e-15)


@given(angle, pitch, angle)
def test_hover_set_round_trips(phi, theta, psi):
    H = frames.hover_euler_to_dcm((phi, theta, psi))
    np.testing.assert_allclose(frames.hover_euler_from_dcm(H), (phi, theta, psi), atol=1e-9)


@given(angle, pitch, angle)
def test_flight_set_round_trips(phi, theta, psi):
    H = frames.flight_euler_to_dcm((phi, theta, psi))
    np.testing.assert_allclose(frames.flight_euler_from_dcm(H), (phi, theta, psi), atol=1e-9)


@given(angle, pitch, angle, st.floats(0.05, 1.5), angle)
def test_tether_set_round_trips(phi, theta, psi, elevation, azimuth):
    H = frames.tether_euler_to_dcm((phi, theta, psi), elevation, azimuth)
    back = frames.tether_euler_from_dcm(H, elevation, azimuth)
    np.testing.assert_allclose(back, (phi, theta, psi), atol=1e-9)


def test_hover_set_meaning():
    # yaw turns x_B from x_F towards y_F; B = F when level
    H = frames.hover_euler_to_dcm((0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(H[0], (0.0, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(frames.hover_euler_to_dcm((0, 0, 0)), np.eye(3))


def test_flight_set_meaning():
    H0 = frames.flight_euler_to_dcm((0.0, 0.0, 0.0))
    np.testing.assert_allclose(H0[0], (0, 0, 1))  # x_B up
    np.testing.assert_allclose(H0[2], (1, 0, 0))  # nose downwind
    nose_up = frames.flight_euler_to_dcm((0.0, 0.2, 0.0))
    assert nose_up[2, 2] > 0  # z_B gains an upward component
    right_down = frames.flight_euler_to_dcm((0.0, 0.0, 0.2))
    assert right_down[1, 2] < 0  # y_B (right wing) points down
    turned = frames.flight_euler_to_dcm((0.3, 0.0, 0.0))
    np.testing.assert_allclose(turned[2], (math.cos(0.3), math.sin(0.3), 0.0), atol=1e-15)


def test_tether_frame_is_right_handed_and_points_outward():
    el, az = 0.4, -0.3
    L = frames.tether_frame(el, az)
    np.testing.assert_allclose(L @ L.T, np.eye(3), atol=1e-15)
    assert abs(np.linalg.det(L) - 1.0) < 1e-14
    p = 120.0 * L[0]
    d, el_back, az_back = frames.spherical(p)
    assert abs(d - 120.0) < 1e-12 and abs(el_back - el) < 1e-12 and abs(az_back - az) < 1e-12
    assert L[1, 2] > 0  # L_N towards zenith
    # x_B along the tether when phi_L = theta_L = 0
    H = frames.tether_euler_to_dcm((0.0, 0.0, 1.0), el, az)
    np.testing.assert_allclose(H[0], L[0], atol=1e-15)
