"""Every controller gain, computed from the paper's pole table (table controllers_poles).

First-order loops (x' = u on the design model, u = k e) get k = pole; the free-flight attitude is an
LQR (continuous algebraic Riccati equation) on its design model. docs/control.md derives each one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_are

from awe_core.params import Control

Array = NDArray[np.float64]


def first_order_gain(pole: float) -> float:
    """Gain k placing the closed-loop pole of x' = k (x_ref - x) at -pole."""
    return float(pole)


def lqr(A: Array, B: Array, Q: Array, R: Array) -> Array:
    """State-feedback gain K of u = -K x minimising the integral of x'Qx + u'Ru."""
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def flight_attitude_design_model(rate_pole: float) -> tuple[Array, Array]:
    """Per axis: Euler-angle error e and its rate r; e' = r, r' = p_r (u - r) with the rate loop
    (pole p_r) inside; the input u is the Euler-rate reference. Three decoupled axes."""
    a = np.array([[0.0, 1.0], [0.0, -rate_pole]])
    b = np.array([[0.0], [rate_pole]])
    A = np.kron(np.eye(3), a)
    B = np.kron(np.eye(3), b)
    return A, B


def flight_attitude_lqr(control: Control) -> Array:
    """LQR gain (3 x 6) of the free-flight attitude loop; state order [e1, r1, e2, r2, e3, r3]."""
    A, B = flight_attitude_design_model(control.pole_rates)
    q = np.diag([control.lqr_angle_weight, control.lqr_rate_weight])
    Q = np.kron(np.eye(3), q)
    R = control.lqr_input_weight * np.eye(3)
    return lqr(A, B, Q, R)


@dataclass(frozen=True)
class Gains:
    """All flight-software gains (units: 1/s unless noted)."""

    rates: float
    thrust: float
    hover_attitude: float
    hover_altitude: float
    hover_speed: float
    hover_position: float
    flight_altitude: float
    tethered_attitude: float
    flight_attitude: Array  # LQR, 3 x 6

    @classmethod
    def from_poles(cls, control: Control) -> Gains:
        return cls(
            rates=first_order_gain(control.pole_rates),
            thrust=first_order_gain(control.pole_thrust),
            hover_attitude=first_order_gain(control.pole_hover_attitude),
            hover_altitude=first_order_gain(control.pole_hover_attitude),
            hover_speed=first_order_gain(control.pole_hover_speed),
            hover_position=first_order_gain(control.pole_hover_position),
            flight_altitude=first_order_gain(control.pole_flight_altitude),
            tethered_attitude=first_order_gain(control.pole_tethered_attitude),
            flight_attitude=flight_attitude_lqr(control),
        )
