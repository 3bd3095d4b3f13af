"""Lumped aerodynamics of the box wing: table forces in the apparent-wind frame, stable moments,
rotational damping and control-surface moments proportional to dynamic pressure.

Body axes: x_B up (lift side), y_B right wing, z_B nose. With v = drone velocity relative to the
air in B: alpha = atan2(-v_x, v_z), beta = asin(v_y/|v|). Roll is about the nose z_B, pitch about
y_B, yaw about -x_B (the conventional aircraft axes are x = z_B, y = y_B, z = -x_B).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, error_model="numpy", inline="always")
def table_lookup(
    table: NDArray[np.float64], x0: float, dx: float, y0: float, dy: float, x: float, y: float
) -> float:
    """Bilinear interpolation on a uniform grid, clamped at the edges. A NaN coordinate gives
    NaN: it indexes the first cell, because int(NaN) is undefined in compiled code (a read far
    outside the table, which crashed a diverging run now and then)."""
    nx, ny = table.shape
    fx = (x - x0) / dx
    fy = (y - y0) / dy
    fx = min(max(fx, 0.0), nx - 1.000000001)
    fy = min(max(fy, 0.0), ny - 1.000000001)
    i = int(fx) if fx == fx else 0
    j = int(fy) if fy == fy else 0
    tx = fx - i
    ty = fy - j
    return (
        (1 - tx) * (1 - ty) * table[i, j]
        + tx * (1 - ty) * table[i + 1, j]
        + (1 - tx) * ty * table[i, j + 1]
        + tx * ty * table[i + 1, j + 1]
    )


@njit(cache=True, error_model="numpy", inline="always")
def flow_angles(vx: float, vy: float, vz: float):
    """(airspeed [m/s], alpha [rad], beta [rad]) of the air-relative velocity in B."""
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed < 1e-9:
        return 0.0, 0.0, 0.0
    s = vy / speed
    s = min(max(s, -1.0), 1.0)
    return speed, math.atan2(-vx, vz), math.asin(s)


@njit(cache=True, error_model="numpy", inline="always")
def aero_force_moment(
    vx: float,
    vy: float,
    vz: float,
    p: float,
    q: float,
    r: float,
    dx: float,
    dy: float,
    dz: float,
    rho: float,
    surface: float,
    chord: float,
    span: float,
    extra_drag: float,
    cL_table: NDArray[np.float64],
    cD_table: NDArray[np.float64],
    cS_table: NDArray[np.float64],
    alpha0: float,
    dalpha: float,
    beta0: float,
    dbeta: float,
    moment_coeffs: NDArray[np.float64],
    authority: NDArray[np.float64],
):
    """Aerodynamic force and moment in B [N, N m] and (airspeed, alpha, beta, cL, cD, cS).

    (vx, vy, vz): drone velocity relative to the air in B; (p, q, r): body rates about x_B, y_B,
    z_B; (dx, dy, dz): control-surface deflections in [-1, 1] for moments about x_B, y_B, z_B.
    ``moment_coeffs`` = [cm0, cm_alpha, alpha_m0, cn_beta, cl_beta, cl_p, cm_q, cn_r].
    """
    speed, alpha, beta = flow_angles(vx, vy, vz)
    if speed < 1e-9:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    cL = table_lookup(cL_table, alpha0, dalpha, beta0, dbeta, alpha, beta)
    cD = table_lookup(cD_table, alpha0, dalpha, beta0, dbeta, alpha, beta) + extra_drag
    cS = table_lookup(cS_table, alpha0, dalpha, beta0, dbeta, alpha, beta)
    qbar_s = 0.5 * rho * speed * speed * surface
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    inv = 1.0 / speed
    # lift e_L = [ca, 0, sa], side e_S = [sa sb, cb, -ca sb], drag along -v/|v|
    fx = qbar_s * (cL * ca + cS * sa * sb - cD * vx * inv)
    fy = qbar_s * (cS * cb - cD * vy * inv)
    fz = qbar_s * (cL * sa - cS * ca * sb - cD * vz * inv)

    cm0, cm_alpha, alpha_m0, cn_beta, cl_beta, cl_p, cm_q, cn_r = (
        moment_coeffs[0],
        moment_coeffs[1],
        moment_coeffs[2],
        moment_coeffs[3],
        moment_coeffs[4],
        moment_coeffs[5],
        moment_coeffs[6],
        moment_coeffs[7],
    )
    # damping per non-dimensional rate: qbar S l c (omega l / 2V) = rho V S l^2 c omega / 4
    damp = 0.25 * rho * speed * surface
    roll = qbar_s * span * cl_beta * sb + damp * span * span * cl_p * r  # about z_B
    pitch = (
        qbar_s * chord * (cm0 + cm_alpha * math.sin(alpha - alpha_m0))
        + damp * chord * chord * cm_q * q
    )
    yaw = qbar_s * span * cn_beta * sb + damp * span * span * cn_r * (-p)  # about -x_B
    mx = -yaw + qbar_s * span * authority[0] * dx
    my = pitch + qbar_s * chord * authority[1] * dy
    mz = roll + qbar_s * span * authority[2] * dz
    return (fx, fy, fz), (mx, my, mz), (speed, alpha, beta, cL, cD, cS)
