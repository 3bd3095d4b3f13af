"""Disturbance-acceleration observer: the part of the measured acceleration that the thrust model
does not explain (aerodynamic drag, tether, model errors), low-pass filtered.

Subtracting it from the commanded acceleration rejects constant disturbances (hover in wind) without
an integrator in the loops, so their poles stay where the pole table puts them.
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
        self.estimate = np.zeros(3)
        self.thrust = 0.0  # model of the delivered thrust [N]

    def reset(self, thrust: float, estimate: ArrayLike | None = None) -> None:
        self.thrust = thrust
        self.estimate = np.zeros(3) if estimate is None else np.array(estimate, dtype=float)

    def update(
        self, acceleration: ArrayLike, thrust_axis: ArrayLike, thrust_command: float, dt: float
    ) -> Array:
        """Update with the measured acceleration in F [m/s^2], the body z axis in F and the thrust
        command of the previous step [N]; returns the disturbance acceleration estimate in F."""
        # thrust ~ w^2 follows its command roughly with twice the motor time constant
        self.thrust += min(1.0, dt / (2.0 * self.motor_lag)) * (thrust_command - self.thrust)
        model = self.thrust / self.mass * np.asarray(thrust_axis) - np.array([0, 0, self.gravity])
        k = min(1.0, dt / self.time_constant)
        self.estimate += k * (np.asarray(acceleration) - model - self.estimate)
        return self.estimate
