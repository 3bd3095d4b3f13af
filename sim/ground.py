"""Ground contact on the pad (z_F = 0): spring-damper landing-gear points with regularised friction."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from sim.vec import add, cross, to_body, to_frame


@njit(cache=True, error_model="numpy", inline="always")
def contact_force_moment(
    pos,
    vel_f,
    omega_b,
    H,
    gear: NDArray[np.float64],
    stiffness: float,
    damping: float,
    friction: float,
    slip_speed: float,
):
    """Total contact force in B [N], moment about the CG in B [N m] and normal force [N].

    ``gear`` has one landing-gear point in B per row; pos, vel_f are the CG position and velocity in
    F, omega_b the body rates, H = H_BF.
    """
    fb = (0.0, 0.0, 0.0)
    mb = (0.0, 0.0, 0.0)
    total_normal = 0.0
    for i in range(gear.shape[0]):
        r = (gear[i, 0], gear[i, 1], gear[i, 2])
        pf = add(pos, to_frame(H, r))
        if pf[2] >= 0.0:
            continue
        vf = add(vel_f, to_frame(H, cross(omega_b, r)))
        normal = -stiffness * pf[2] - damping * vf[2]
        if normal <= 0.0:
            continue
        scale = (
            friction * normal / math.sqrt(vf[0] * vf[0] + vf[1] * vf[1] + slip_speed * slip_speed)
        )
        f_b = to_body(H, (-scale * vf[0], -scale * vf[1], normal))
        fb = add(fb, f_b)
        mb = add(mb, cross(r, f_b))
        total_normal += normal
    return fb, mb, total_normal
