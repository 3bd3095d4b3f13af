"""Elastic tether: the smooth slack law (paper eq. stiffness2) and the equivalent tether drag."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def tether_tension(
    elongation: float,
    elongation_rate: float,
    breaking_force: float,
    max_elongation: float,
    smoothing_elongation: float,
    damping_time: float,
) -> float:
    """Tether force magnitude [N] for relative elongation eps = (d - L)/L.

    Linear law k eps with k = F_max/eps_max above eps_0; below it the exponential
    k eps_0 exp(eps/eps_0 - 1), which meets the linear law with equal value and slope at eps_0 and
    tends to zero when slack. Optional Kelvin-Voigt damping k tau deps/dt, weighted by the local
    slope so that it fades with the slack; the result is never negative (a tether cannot push).
    """
    k = breaking_force / max_elongation
    if elongation >= smoothing_elongation:
        elastic = k * elongation
        slope = 1.0
    else:
        slope = math.exp(elongation / smoothing_elongation - 1.0)
        elastic = k * smoothing_elongation * slope
    force = elastic + k * damping_time * elongation_rate * slope
    return force if force > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def equivalent_drag_coefficient(
    drag_coeff: float, diameter: float, length: float, surface: float, factor: float
) -> float:
    """Tether drag lumped at the drone, as extra drag coefficient on surface S: f c_D,l d L / S.

    f = 1/4 follows from equating the moment about the ground station of the drag of a straight
    tether whose speed grows linearly from the winch to the drone (docs/model.md).
    """
    return factor * drag_coeff * diameter * length / surface
