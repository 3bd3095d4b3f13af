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
        self._body = [0.0, 0.0, 0.0]  # the estimate in B
        self.thrust = 0.0  # model of the delivered thrust [N]

    def reset(self, thrust: float) -> None:
        """Forget the estimate (e.g. on the pad, where the ground reaction is no disturbance)."""
        self.thrust = thrust
        self.estimate = np.zeros(3)
        self._body = [0.0, 0.0, 0.0]

    @property
    def estimate_body(self) -> Array:
        """The estimate in B [m/s^2]."""
        return np.array(self._body)

    def update(
        self, acceleration: ArrayLike, H: ArrayLike, thrust_command: float, dt: float
    ) -> Array:
        """Update with the measured acceleration in F [m/s^2], H_BF and the thrust delivered by the
        previous step's command [N]; returns the disturbance acceleration estimate in F."""
        (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = np.asarray(H).tolist()
        # thrust ~ w^2 follows its command roughly with twice the motor time constant
        self.thrust += min(1.0, dt / (2.0 * self.motor_lag)) * (thrust_command - self.thrust)
        ax, ay, az = np.asarray(acceleration).tolist()
        az += self.gravity  # specific force in F
        k = min(1.0, dt / self.time_constant)
        e0, e1, e2 = self._body
        # the residual in B, low-passed
        e0 += k * (h00 * ax + h01 * ay + h02 * az - e0)
        e1 += k * (h10 * ax + h11 * ay + h12 * az - e1)
        e2 += k * (h20 * ax + h21 * ay + h22 * az - self.thrust / self.mass - e2)
        self._body = [e0, e1, e2]
        self.estimate = np.array(
            [
                h00 * e0 + h10 * e1 + h20 * e2,
                h01 * e0 + h11 * e1 + h21 * e2,
                h02 * e0 + h12 * e1 + h22 * e2,
            ]
        )
        return self.estimate
