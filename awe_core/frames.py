"""Frames, rotations and the paper's three Euler-angle sets (DESIGN.md §3).

Conventions:
- F: ground-station frame, x_F downwind, z_F up. B: body, z_B along the propeller axes, x_B towards
  the upper wing. Quaternion q = [q1, q2, q3, q4], scalar first, rotating F onto B.
- ``H_BF`` maps F components to B components (v_B = H_BF v_F); its rows are the body axes in F.
- ``rot_x/rot_y/rot_z`` are the passive (frame) rotations, so a sequence "first about z by psi, then
  about the new y by theta, then about the new x by phi" is ``rot_x(phi) @ rot_y(theta) @ rot_z(psi)``.

All angles in radians. Each Euler set has a ``*_to_dcm`` (its defining rotation sequence) and a
``*_from_dcm`` (closed-form inverse with atan2); tests round-trip them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from awe_core.scalar import clip

Array = NDArray[np.float64]
#: A 3x3 matrix as plain floats, row by row (the controllers' every-step arithmetic: ~10x cheaper
#: than numpy on 3-vectors)
Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def cross(a: ArrayLike, b: ArrayLike) -> Array:
    """a x b for 3-vectors (np.cross costs ~15 us a call; this ~1 us)."""
    return np.array(cross_floats(a, b))


def cross_floats(a: ArrayLike, b: ArrayLike) -> tuple[float, float, float]:
    """:func:`cross` as plain floats."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_to_dcm(q: ArrayLike) -> Array:
    """H_BF of the paper's eq. (rotation) for a unit quaternion [q1..q4], scalar first."""
    return np.array(quat_to_dcm_rows(q))


def quat_to_dcm_rows(q: ArrayLike) -> Rows:
    """:func:`quat_to_dcm` as plain floats (its rows: the body axes in F)."""
    # plain floats as they come (the HIL estimate's tuple), an array's own values otherwise
    q1, q2, q3, q4 = q.tolist() if isinstance(q, np.ndarray) else q
    return (
        (
            2.0 * (q1 * q1 + q2 * q2 - 0.5),
            2.0 * (q2 * q3 + q1 * q4),
            2.0 * (q2 * q4 - q1 * q3),
        ),
        (
            2.0 * (q2 * q3 - q1 * q4),
            2.0 * (q1 * q1 + q3 * q3 - 0.5),
            2.0 * (q3 * q4 + q1 * q2),
        ),
        (
            2.0 * (q2 * q4 + q1 * q3),
            2.0 * (q3 * q4 - q1 * q2),
            2.0 * (q1 * q1 + q4 * q4 - 0.5),
        ),
    )


def dcm_to_quat(H: ArrayLike) -> Array:
    """Unit quaternion (scalar first, q1 >= 0) whose H_BF is ``H`` (Shepperd's method)."""
    return np.array(dcm_to_quat_floats(np.asarray(H, dtype=float).tolist()))


def dcm_to_quat_floats(H: Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """:func:`dcm_to_quat` on plain floats (the rows of H_BF)."""
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H
    tr = h00 + h11 + h22
    # the largest of 1 + tr, 1 + 2 h_ii - tr sets the component computed from its square root
    # (the first of equal ones, as numpy's argmax)
    i = 0
    best = tr
    for j, h in ((1, h00), (2, h11), (3, h22)):
        if h > best:
            i, best = j, h
    if i == 0:
        w = 0.5 * math.sqrt(1.0 + tr)
        q = (w, (h12 - h21) / (4 * w), (h20 - h02) / (4 * w), (h01 - h10) / (4 * w))
    elif i == 1:
        x = 0.5 * math.sqrt(1.0 + 2 * h00 - tr)
        q = ((h12 - h21) / (4 * x), x, (h01 + h10) / (4 * x), (h02 + h20) / (4 * x))
    elif i == 2:
        y = 0.5 * math.sqrt(1.0 + 2 * h11 - tr)
        q = ((h20 - h02) / (4 * y), (h01 + h10) / (4 * y), y, (h12 + h21) / (4 * y))
    else:
        z = 0.5 * math.sqrt(1.0 + 2 * h22 - tr)
        q = ((h01 - h10) / (4 * z), (h02 + h20) / (4 * z), (h12 + h21) / (4 * z), z)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = 1.0 if q[0] >= 0 else -1.0
    return (sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n)


def spherical(p: ArrayLike) -> tuple[float, float, float]:
    """Distance d [m], elevation theta_el and azimuth phi_az [rad] of a point in F (paper eq. 1)."""
    x, y, z = np.asarray(p, dtype=float)
    return (
        float(np.sqrt(x * x + y * y + z * z)),
        float(np.arctan2(z, np.hypot(x, y))),
        float(np.arctan2(y, x)),
    )


def tether_frame(elevation: float, azimuth: float) -> Array:
    """H_FL: rows are L_T (outward along the tether), L_N (towards zenith), L_W = L_T x L_N, in F.

    The paper prints a matrix whose rows are a permutation of these with mixed signs; this is the
    frame its text defines (docs/model.md, deviations).
    """
    return np.array(tether_frame_rows(elevation, azimuth))


def tether_frame_rows(elevation: float, azimuth: float) -> Rows:
    """:func:`tether_frame` as plain floats (for the controllers' every-step arithmetic)."""
    ce, se = math.cos(elevation), math.sin(elevation)
    ca, sa = math.cos(azimuth), math.sin(azimuth)
    return (ce * ca, ce * sa, se), (-se * ca, -se * sa, ce), (sa, -ca, 0.0)


def _rows(H: ArrayLike) -> Sequence[Sequence[float]]:
    """A 3x3 matrix's rows as plain floats: an array's own values, rows of floats as they are."""
    if isinstance(H, np.ndarray):
        return H.tolist()
    if isinstance(H, (list, tuple)) and isinstance(H[0], (list, tuple)):
        return H
    return np.asarray(H, dtype=float).tolist()


def dot3(a: Sequence[float], b: Sequence[float]) -> float:
    """a . b of two 3-vectors given as plain floats."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# --- hover set: Z-Y-X from F to B ---------------------------------------------------------------


def hover_euler_to_dcm(angles: ArrayLike) -> Array:
    """H_BF = rot_x(phi_h) rot_y(theta_h) rot_z(psi_h)."""
    phi, theta, psi = angles
    return rot_x(phi) @ rot_y(theta) @ rot_z(psi)


def hover_euler_from_dcm(H: ArrayLike) -> Array:
    """(phi_h, theta_h, psi_h), paper eq. euler-ho, with atan2."""
    (h00, h01, h02), (_, _, h12), (_, _, h22) = _rows(H)
    return np.array([math.atan2(h12, h22), math.asin(clip(-h02, -1.0, 1.0)), math.atan2(h01, h00)])


# --- free-flight set: X-Y-Z from the level-flight attitude ---------------------------------------

#: H_BF of level flight with the nose downwind: x_B up, y_B = -y_F (right wing), z_B = x_F.
LEVEL_FLIGHT = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def flight_euler_to_dcm(angles: ArrayLike) -> Array:
    """H_BF = rot_z(psi_f) rot_y(theta_f) rot_x(phi_f) LEVEL_FLIGHT.

    phi_f turns the nose about x_B (vertical at level flight, heading measured from x_F towards
    y_F), theta_f raises the nose about y_B (nose up > 0), psi_f rolls about the nose z_B (right wing
    down > 0).
    """
    phi, theta, psi = angles
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi) @ LEVEL_FLIGHT


def flight_euler_from_dcm(H: ArrayLike) -> Array:
    """(phi_f, theta_f, psi_f) of :func:`flight_euler_to_dcm`.

    The paper (eq. euler-ff) prints theta_f = asin(-H33) and psi_f = atan(H23/H13); its own X-Y-Z
    sequence gives the opposite signs for both, used here (docs/model.md, deviations).
    """
    (_, _, h02), (_, _, h12), (h20, h21, h22) = _rows(H)
    return np.array([math.atan2(h21, h20), math.asin(clip(h22, -1.0, 1.0)), math.atan2(-h12, h02)])


# --- taut-tether set: relative to the tether frame L -------------------------------------------


def body_from_tether(H_BF: ArrayLike, elevation: float, azimuth: float) -> Array:
    """H_BL = H_BF H_FL^T (maps L components to B; the paper prints H_FL H_BF)."""
    return np.asarray(H_BF, dtype=float) @ tether_frame(elevation, azimuth).T


def tether_euler_to_dcm(angles: ArrayLike, elevation: float, azimuth: float) -> Array:
    """H_BF for tether-set angles (phi_L, theta_L, psi_L) at the given position.

    Defining sequence: H_BL = rot_x(-psi_L) rot_y(-theta_L) rot_z(-phi_L), i.e. B is reached from L
    by turning about L_W by phi_L, then about the new y by theta_L, then about the tether axis x_B by
    psi_L, each angle positive for a right-handed turn of the body. phi_L = theta_L = 0 means x_B
    along the tether; the paper's formulas (eq. euler-tt) are exactly the inverse of this.
    """
    phi, theta, psi = angles
    H_BL = rot_x(-psi) @ rot_y(-theta) @ rot_z(-phi)
    return H_BL @ tether_frame(elevation, azimuth)


def tether_euler_from_dcm(H_BF: ArrayLike, elevation: float, azimuth: float) -> Array:
    """(phi_L, theta_L, psi_L), paper eq. euler-tt with atan2, from H_BF at the given position."""
    return tether_euler_from_frames(H_BF, tether_frame(elevation, azimuth))


def tether_euler_from_frames(H_BF: ArrayLike, H_FL: ArrayLike) -> Array:
    """:func:`tether_euler_from_dcm` with the tether frame H_FL = tether_frame(...) given (the
    taut-tether controller has it already)."""
    return np.array(tether_euler_from_rows(np.asarray(H_BF).tolist(), np.asarray(H_FL).tolist()))


def tether_euler_from_rows(
    H_BF: Sequence[Sequence[float]], H_FL: Sequence[Sequence[float]]
) -> tuple[float, float, float]:
    """:func:`tether_euler_from_frames` on plain floats (rows of both matrices): of H_BL =
    H_BF H_FL^T only the five entries that the angles need."""
    b0, b1, b2 = H_BF
    lt, ln, lw = H_FL
    return (
        math.atan2(-dot3(b0, ln), dot3(b0, lt)),
        math.asin(clip(dot3(b0, lw), -1.0, 1.0)),
        math.atan2(-dot3(b1, lw), dot3(b2, lw)),
    )
