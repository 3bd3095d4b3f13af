"""Allocation-free 3-vector and rotation helpers for the compiled plant kernels (tuples, not arrays)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, inline="always", error_model="numpy")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always", error_model="numpy")
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True, inline="always", error_model="numpy")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always", error_model="numpy")
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True, inline="always", error_model="numpy")
def quat_dcm(q1, q2, q3, q4):
    """H_BF (F components -> B components) of a unit quaternion, scalar first; rows of 3-tuples."""
    r0 = (2 * (q1 * q1 + q2 * q2) - 1, 2 * (q2 * q3 + q1 * q4), 2 * (q2 * q4 - q1 * q3))
    r1 = (2 * (q2 * q3 - q1 * q4), 2 * (q1 * q1 + q3 * q3) - 1, 2 * (q3 * q4 + q1 * q2))
    r2 = (2 * (q2 * q4 + q1 * q3), 2 * (q3 * q4 - q1 * q2), 2 * (q1 * q1 + q4 * q4) - 1)
    return r0, r1, r2


@njit(cache=True, inline="always", error_model="numpy")
def to_body(H, v):
    """H v: F components -> B components."""
    return (dot(H[0], v), dot(H[1], v), dot(H[2], v))


@njit(cache=True, inline="always", error_model="numpy")
def to_frame(H, v):
    """H^T v: B components -> F components."""
    return (
        H[0][0] * v[0] + H[1][0] * v[1] + H[2][0] * v[2],
        H[0][1] * v[0] + H[1][1] * v[1] + H[2][1] * v[2],
        H[0][2] * v[0] + H[1][2] * v[1] + H[2][2] * v[2],
    )
