"""Wind in F: mean speed along x_F with optional power-law shear, seeded frozen turbulence and an
injected 1-cosine gust (faults.gust_*).

Turbulence is a sum of random Fourier modes with a von Karman spectrum, advected with the mean wind
(Taylor's frozen-turbulence hypothesis). It is a smooth, deterministic function of position and time,
so the RK4 integrator sees a continuous field and a run is reproducible from its seed.

The gust is a function of time only (a gust front that arrives everywhere at once, so the ground
station's anemometer sees it at the same instant as the drone), added along x_F.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from awe_core.params import Wind
from awe_core.wind_profile import mean_wind_speed

#: std of the lateral and vertical components relative to the longitudinal one (IEC 61400-1).
LATERAL_RATIO = 0.8
VERTICAL_RATIO = 0.5


def turbulence_modes(wind: Wind) -> NDArray[np.float64]:
    """Mode table, shape (n, 7): wave vector [rad/m] (columns 0-2), the phases of the x, y, z
    components [rad] (3-5) and the amplitude for unit standard deviation (6)."""
    n = wind.turbulence_modes
    rng = np.random.default_rng(wind.turbulence_seed)
    length = wind.turbulence_length
    # Log-spaced wavenumbers over three decades around the spectral peak 1/L.
    k = np.geomspace(0.02 / length, 50.0 / length, n)
    dk = np.gradient(k)
    spectrum = length / (1.0 + (k * length) ** 2) ** (5.0 / 6.0)
    amp = np.sqrt(2.0 * spectrum * dk)
    amp /= np.sqrt(0.5 * np.sum(amp**2))  # unit variance before scaling by sigma
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    modes = np.empty((n, 7))
    modes[:, 0:3] = direction * k[:, None]
    modes[:, 3:6] = rng.uniform(0.0, 2.0 * math.pi, size=(n, 3))
    modes[:, 6] = amp
    return modes


_mean_wind_speed = njit(cache=True, error_model="numpy", inline="always")(mean_wind_speed)


@njit(cache=True, error_model="numpy", inline="always")
def wind_velocity(
    x: float,
    y: float,
    z: float,
    t: float,
    speed: float,
    shear_exponent: float,
    reference_height: float,
    min_height: float,
    sigma: float,
    modes: NDArray[np.float64],
):
    """Wind velocity in F [m/s] at position (x, y, z) [m] and time t [s]."""
    wx = _mean_wind_speed(z, speed, shear_exponent, reference_height, min_height)
    wy = 0.0
    wz = 0.0
    if sigma > 0.0:
        xa = x - speed * t
        for i in range(modes.shape[0]):
            arg = modes[i, 0] * xa + modes[i, 1] * y + modes[i, 2] * z
            a = sigma * modes[i, 6]
            wx += a * math.cos(arg + modes[i, 3])
            wy += LATERAL_RATIO * a * math.cos(arg + modes[i, 4])
            wz += VERTICAL_RATIO * a * math.cos(arg + modes[i, 5])
    return wx, wy, wz


@njit(cache=True, error_model="numpy", inline="always")
def gust_speed(t: float, amplitude: float, start: float, duration: float) -> float:
    """1-cosine gust along x_F [m/s] at time t [s]: A/2 (1 - cos(2 pi (t - t0)/T)) for
    t0 <= t <= t0 + T, zero outside (and when t0 < 0: no gust). Peak A at t0 + T/2; continuous with
    a continuous slope at both ends, so RK4 sees a smooth input."""
    if start < 0.0 or t < start or t > start + duration:
        return 0.0
    return 0.5 * amplitude * (1.0 - math.cos(2.0 * math.pi * (t - start) / duration))
