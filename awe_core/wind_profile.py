"""The mean wind's profile over height: one law for the plant (sim.wind, compiled), the flight
software's air-velocity estimate (links.hil) and the traction bound (tools.traction_limit).
Plain Python, so that the processes that do not simulate need not import numba."""

from __future__ import annotations


def mean_wind_speed(
    height: float, speed: float, shear_exponent: float, reference_height: float, min_height: float
) -> float:
    """Mean wind speed along x_F [m/s] at ``height`` [m]: ``speed`` at ``reference_height`` and
    the power law (h / h_ref)^alpha above and below it, held at its value at ``min_height``
    further down; uniform when alpha = 0."""
    if shear_exponent <= 0.0:
        return speed
    h = height if height > min_height else min_height
    return speed * (h / reference_height) ** shear_exponent
