"""The free-flight attitude LQR in closed form against scipy's Riccati solver (the oracle: it
solves the full 6-state design model numerically, not per axis)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from awe_core.params import load_params
from firmware_py.gains import axis_riccati, flight_attitude_design_model, flight_attitude_lqr


@pytest.mark.parametrize(
    ("pole", "q_angle", "q_rate", "r"),
    [
        (40.0, 100.0, 1.0, 1.0),
        (10.0, 1.0, 0.0, 3.0),
        (120.0, 5e3, 20.0, 0.2),
        (2.0, 0.01, 5.0, 50.0),
    ],
)
def test_closed_form_lqr_matches_the_riccati_solver(pole, q_angle, q_rate, r):
    control = dataclasses.replace(
        load_params().control,
        pole_rates=pole,
        lqr_angle_weight=q_angle,
        lqr_rate_weight=q_rate,
        lqr_input_weight=r,
    )
    A, B = flight_attitude_design_model(pole)
    Q = np.kron(np.eye(3), np.diag([q_angle, q_rate]))
    R = r * np.eye(3)
    P = solve_continuous_are(A, B, Q, R)
    K_oracle = np.linalg.solve(R, B.T @ P)
    # the zero cross-axis gains at the matrix's scale: the solver leaves ~1e-14 of the largest
    # gain there (1.1e-12 of 158 on one machine, 0 in the closed form)
    zero_band = 1e-12 * np.abs(K_oracle).max()
    np.testing.assert_allclose(flight_attitude_lqr(control), K_oracle, rtol=1e-9, atol=zero_band)
    np.testing.assert_allclose(
        axis_riccati(pole, q_angle, q_rate, r), P[:2, :2], rtol=1e-9, atol=1e-12
    )
    # the closed loop is stable
    assert np.all(np.linalg.eigvals(A - B @ flight_attitude_lqr(control)).real < 0.0)


def test_default_gains_and_poles_are_those_of_the_docs():
    """docs/control.md: K = [10, 0.5811] per axis, closed-loop eigenvalues -7.13 and -56.1 rad/s."""
    control = load_params().control
    K = flight_attitude_lqr(control)
    np.testing.assert_allclose(K[0, :2], [10.0, 0.5811], atol=5e-5)
    A, B = flight_attitude_design_model(control.pole_rates)
    eig = np.sort(np.linalg.eigvals(A[:2, :2] - B[:2, :1] @ K[:1, :2]).real)
    np.testing.assert_allclose(eig, [-56.1, -7.13], atol=0.05)  # the docs round to 0.1 and 0.01


def test_bad_design_weights_are_refused():
    with pytest.raises(ValueError, match="positive rate pole"):
        axis_riccati(40.0, 0.0, 1.0, 1.0)
