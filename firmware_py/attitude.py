"""Attitude kinematics for the controllers: Euler-rate <-> body-rate maps and attitude errors."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from awe_core.frames import dcm_to_quat_floats, dot3, quat_to_dcm
from awe_core.scalar import clip

Array = NDArray[np.float64]


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def hover_body_rates(angles: ArrayLike, euler_rates: ArrayLike) -> Array:
    """Body rates of the hover set (Z-Y-X): w = E(phi, theta) [phi', theta', psi']."""
    phi, theta, _ = angles
    d_phi, d_theta, d_psi = euler_rates
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return np.array(
        [d_phi - st * d_psi, cp * d_theta + sp * ct * d_psi, -sp * d_theta + cp * ct * d_psi]
    )


def flight_body_rates(angles: ArrayLike, euler_rates: ArrayLike) -> Array:
    """Body rates of the free-flight set: H = R_z(psi) R_y(theta) R_x(phi) H_0 gives
    w = phi' [c_psi c_theta, -s_psi c_theta, s_theta] + theta' [s_psi, c_psi, 0] + psi' e_z."""
    _, theta, psi = angles
    d_phi, d_theta, d_psi = euler_rates
    s_psi, c_psi, s_th, c_th = math.sin(psi), math.cos(psi), math.sin(theta), math.cos(theta)
    return np.array(
        [
            c_psi * c_th * d_phi + s_psi * d_theta,
            -s_psi * c_th * d_phi + c_psi * d_theta,
            s_th * d_phi + d_psi,
        ]
    )


def tether_body_rates(angles: ArrayLike, euler_rates: ArrayLike) -> Array:
    """Body rates (relative to the tether frame L) of the taut-tether set, whose defining sequence is
    H_BL = R_x(-psi) R_y(-theta) R_z(-phi) (awe_core.frames.tether_euler_to_dcm):
    w = -psi' e_x - theta' [0, c_psi, s_psi] - phi' [s_theta, -s_psi c_theta, c_psi c_theta].

    The paper's matrix (eq. rot_tethered) is this map with the x and z body axes exchanged; the
    kinematics of the sequence as defined here are used (docs/control.md)."""
    _, theta, psi = angles
    d_phi, d_theta, d_psi = euler_rates
    s_psi, c_psi, s_th, c_th = math.sin(psi), math.cos(psi), math.sin(theta), math.cos(theta)
    return np.array(
        [
            -d_psi - s_th * d_phi,
            -c_psi * d_theta + s_psi * c_th * d_phi,
            -s_psi * d_theta - c_psi * c_th * d_phi,
        ]
    )


def slerp_dcm(H0: ArrayLike, H1: ArrayLike, s: float) -> Array:
    """The attitude a fraction s in [0, 1] of the way from H0 to H1 (quaternion slerp)."""
    q0 = dcm_to_quat_floats(np.asarray(H0, dtype=float).tolist())
    q1 = dcm_to_quat_floats(np.asarray(H1, dtype=float).tolist())
    d = sum(a * b for a, b in zip(q0, q1, strict=True))
    if d < 0.0:
        q1, d = tuple(-b for b in q1), -d
    if d > 0.9995:
        q = [a + s * (b - a) for a, b in zip(q0, q1, strict=True)]
    else:
        angle = math.acos(d)
        k0, k1 = math.sin((1 - s) * angle), math.sin(s * angle)
        q = [(k0 * a + k1 * b) / math.sin(angle) for a, b in zip(q0, q1, strict=True)]
    n = math.sqrt(sum(c * c for c in q))
    return quat_to_dcm([c / n for c in q])


def rotation_error(H: ArrayLike, H_ref: ArrayLike) -> Array:
    """Rotation vector [rad] in B that turns the body onto the reference attitude (both H_BF).

    For small errors it is the body-rate direction times angle to reach H_ref.
    """
    # E = H_ref H^T maps current-body components to reference-body ones (on plain floats: this
    # runs every step of the transitions)
    rows, ref = np.asarray(H, dtype=float).tolist(), np.asarray(H_ref, dtype=float).tolist()
    E = [[dot3(r, h) for h in rows] for r in ref]
    # axis-angle of the passive rotation E: E = I - sin(a) [n x] + (1 - cos a) [n x]^2
    cos_a = clip(0.5 * (E[0][0] + E[1][1] + E[2][2] - 1.0), -1.0, 1.0)
    angle = math.acos(cos_a)
    v = np.array([E[1][2] - E[2][1], E[2][0] - E[0][2], E[0][1] - E[1][0]]) * 0.5
    s = math.sin(angle)
    if s < 1e-9:
        if cos_a > 0:
            return v
        # 180 degrees: axis from the symmetric part
        M = 0.5 * (np.array(E) + np.eye(3))
        n = M[:, int(np.argmax(np.diag(M)))]
        return math.pi * n / np.linalg.norm(n)
    return v * (angle / s)
