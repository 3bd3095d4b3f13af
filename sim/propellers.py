"""Propeller geometry and the ω² ↔ thrust/moment map (derived from rotor positions, DESIGN §4)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Params, Propellers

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
    """A with [U1, dU_p2, dU_p3, dU_p4] = A w^2 (w in rad/s): thrust along z_B, moment r x F plus
    the reaction torque -s_j c w_j^2 about z_B."""
    b, c, _ = si_coefficients(props)
    pos = np.array(props.positions)
    spin = np.array(props.spin)
    return np.vstack([b * np.ones(4), b * pos[:, 1], -b * pos[:, 0], -spin * c])


def hover_trim_speeds(params: Params) -> NDArray[np.float64]:
    """Rotor speeds [rad/s] whose thrust carries the weight with zero moments."""
    A = allocation_matrix(params.propellers)
    w2 = np.linalg.solve(A, [params.drone.mass * params.environment.gravity, 0.0, 0.0, 0.0])
    return np.sqrt(w2)
