"""The estimator's output: what every controller reads (F and B frames, SI units)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def angle_of_attack(vx: float, vz: float) -> float:
    """Angle of attack [rad] of the air velocity's x_B and z_B components [m/s], the plant's
    definition (sim/aerodynamics.py): atan2(-v_x, v_z)."""
    return math.atan2(-vx, vz)


class VehicleState(NamedTuple):
    """Full vehicle state, as the paper assumes it known (estimator = pass-through for now).

    position, velocity, acceleration: centre of gravity in F [m, m/s, m/s^2] (acceleration as an
    IMU plus attitude would give it); H: H_BF; rates: body rates P, Q, R [rad/s]; air_velocity:
    velocity relative to the air in B [m/s].
    """

    t: float
    position: Array
    velocity: Array
    acceleration: Array
    H: Array
    rates: Array
    air_velocity: Array

    @property
    def airspeed(self) -> float:
        return math.hypot(*self.air_velocity.tolist())

    @property
    def ground_speed(self) -> float:
        """Speed over the ground [m/s] (3-D, climb or descent included)."""
        return math.hypot(*self.velocity.tolist())

    @property
    def height(self) -> float:
        return float(self.position[2])
