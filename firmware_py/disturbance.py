"""Disturbance-acceleration observer: the part of the measured acceleration that the thrust model
does not explain (aerodynamic drag, tether, model errors), low-pass filtered.

Subtracting it from the commanded acceleration rejects constant disturbances (hover in wind) without
an integrator in the loops, so their poles stay where the pole table puts them. The filter runs in
body axes, where the aerodynamic force of a turning or pitching drone stays nearly constant, and the
estimate is returned in F.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class DisturbanceObserver:
    def __init__(self, mass: float, gravity: float, time_constant: float, motor_lag: float) -> None:
        self.mass = mass
        self.gravity = gravity
        self.time_constant = time_constant
        self.motor_lag = motor_lag
        self.estimate = np.zeros(3)  # in F
        self.estimate_body = np.zeros(3)
        self.thrust = 0.0  # model of the delivered thrust [N]

    def reset(self, thrust: float) -> None:
        """Forget the estimate (e.g. on the pad, where the ground reaction is no disturbance)."""
        self.thrust = thrust
        self.estimate = np.zeros(3)
        self.estimate_body = np.zeros(3)

    def update(
        self, acceleration: ArrayLike, H: ArrayLike, thrust_command: float, dt: float
    ) -> Array:
        """Update with the measured acceleration in F [m/s^2], H_BF and the thrust delivered by the
        previous step's command [N]; returns the disturbance acceleration estimate in F."""
        H = np.asarray(H)
        # thrust ~ w^2 follows its command roughly with twice the motor time constant
        self.thrust += min(1.0, dt / (2.0 * self.motor_lag)) * (thrust_command - self.thrust)
        residual_b = H @ (np.asarray(acceleration) + np.array([0.0, 0.0, self.gravity]))
        residual_b[2] -= self.thrust / self.mass
        k = min(1.0, dt / self.time_constant)
        self.estimate_body += k * (residual_b - self.estimate_body)
        self.estimate = H.T @ self.estimate_body
        return self.estimate
