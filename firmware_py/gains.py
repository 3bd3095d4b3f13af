"""Every controller gain, computed from the paper's pole table (table controllers_poles).

First-order loops (x' = u on the design model, u = k e) get k = pole; the free-flight attitude is an
LQR (continuous algebraic Riccati equation) on its design model, solved in closed form: the model
is three decoupled second-order axes. docs/control.md derives each one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Control

Array = NDArray[np.float64]


def first_order_gain(pole: float) -> float:
    """Gain k placing the closed-loop pole of x' = k (x_ref - x) at -pole."""
    return float(pole)


def axis_riccati(
    rate_pole: float, angle_weight: float, rate_weight: float, input_weight: float
) -> Array:
    """The stabilising solution P (2 x 2) of the continuous algebraic Riccati equation
    A'P + PA - P B B'P / r + Q = 0 of one axis of the attitude design model, A = [[0, 1], [0, -p]],
    B = [0, p]', Q = diag(q_e, q_r), R = r. In closed form (docs/control.md): with s = p^2 / r,
    P = [[a, b], [b, c]], the (1,1) entry gives b = sqrt(q_e / s), the (2,2) entry the positive
    root c of s c^2 + 2 p c - (2 b + q_r) = 0, and the (1,2) entry a = p b + s b c.
    The Riccati solver is not needed at start-up (scipy.linalg: 0.14 s of CPU per process;
    tests/test_gains.py checks this against it)."""
    p, q_e, q_r, r = rate_pole, angle_weight, rate_weight, input_weight
    if p <= 0.0 or q_e <= 0.0 or q_r < 0.0 or r <= 0.0:
        raise ValueError(
            f"LQR design needs a positive rate pole, angle and input weight and a rate weight"
            f" >= 0; got p = {p}, q_e = {q_e}, q_r = {q_r}, r = {r}"
        )
    s = p * p / r
    b = math.sqrt(q_e / s)
    c = (math.sqrt(p * p + s * (2.0 * b + q_r)) - p) / s
    a = p * b + s * b * c
    return np.array([[a, b], [b, c]])


def flight_attitude_design_model(rate_pole: float) -> tuple[Array, Array]:
    """Per axis: Euler-angle error e and its rate r; e' = r, r' = p_r (u - r) with the rate loop
    (pole p_r) inside; the input u is the Euler-rate reference. Three decoupled axes."""
    a = np.array([[0.0, 1.0], [0.0, -rate_pole]])
    b = np.array([[0.0], [rate_pole]])
    A = np.kron(np.eye(3), a)
    B = np.kron(np.eye(3), b)
    return A, B


def flight_attitude_lqr(control: Control) -> Array:
    """LQR gain K (3 x 6) of the free-flight attitude loop, u = -K x; state order
    [e1, r1, e2, r2, e3, r3]: per axis K = R^-1 B' P = (p / r) [b, c]."""
    p, r = control.pole_rates, control.lqr_input_weight
    P = axis_riccati(p, control.lqr_angle_weight, control.lqr_rate_weight, r)
    k_axis = (p / r) * P[1]  # B' P picks P's second row, times p
    return np.kron(np.eye(3), k_axis[np.newaxis, :])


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
