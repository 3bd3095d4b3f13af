"""Hover trim of the four rotors (the omega^2 map itself lives in awe_core.rotor_geometry)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Params
from awe_core.rotor_geometry import RPM_TO_RAD_S, allocation_matrix, si_coefficients

__all__ = ["RPM_TO_RAD_S", "hover_trim_speeds", "si_coefficients"]


def hover_trim_speeds(params: Params) -> NDArray[np.float64]:
    """Rotor speeds [rad/s] whose thrust carries the weight with zero moments."""
    A = allocation_matrix(params.propellers)
    w2 = np.linalg.solve(A, [params.drone.mass * params.environment.gravity, 0.0, 0.0, 0.0])
    return np.sqrt(w2)
