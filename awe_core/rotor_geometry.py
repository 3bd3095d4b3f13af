"""The omega^2 <-> thrust/moment map of the four rotors, derived from their positions (DESIGN §4).

Shared by the plant (hover trim) and the flight software (mixer); the plant's force computation does
not use it, so tests can check one against the other.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Propellers

RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def si_coefficients(props: Propellers) -> tuple[float, float, float]:
    """(b [N/(rad/s)^2], c [N m/(rad/s)^2], w_max [rad/s]) from the paper's rpm-based values."""
    per_rpm2 = 1.0 / RPM_TO_RAD_S**2
    return (
        props.thrust_coeff * per_rpm2,
        props.drag_coeff * per_rpm2,
        props.max_speed * RPM_TO_RAD_S,
    )


def allocation_matrix(props: Propellers) -> NDArray[np.float64]:
    """A with [U1, dU_p2, dU_p3, dU_p4] = A w^2 (w in rad/s): thrust along z_B, moment r x F about
    x_B and y_B, and the reaction torque -s_j c w_j^2 about z_B."""
    b, c, _ = si_coefficients(props)
    pos = np.array(props.positions)
    spin = np.array(props.spin)
    return np.vstack([b * np.ones(4), b * pos[:, 1], -b * pos[:, 0], -spin * c])
