"""The simulator's side of the HIL link: the plant's ideal measurement encoded as the HIL messages
carry it (links.hil.HilSample: integers where the MAVLink field is an integer, float32-rounded
where it is a float), compiled.

It runs 250 times a simulated second; compiled, one sample costs 1.4 us against 4.6 us for the
same arithmetic interpreted (struct packing for the float32 rounding). numba's ``round`` is
Python's (half to even, an int), and its float32 cast is the C cast that ``struct`` uses, so the
fields are those of the interpreted encoder it replaced, bit for bit (docs/model.md, speed).
tests/test_links.py holds them to the field resolution against the state they encode, to the
message's types and limits, and through pymavlink's packing exactly.
Only the simulator imports this module: the flight software decodes (links.hil.HilEstimator)
without numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from awe_core.params import Params
from links.hil import (
    HOME_ALT_M,
    MAG_NED,
    SEA_LEVEL_PRESSURE,
    SEA_LEVEL_TEMPERATURE,
    HilSample,
    lat_lon_of,
)
from sim.plant import MEAS_ACC, MEAS_H, MEAS_POS, MEAS_RATES, MEAS_VEL, QUAT

Array = NDArray[np.float64]

# the links' own flat-earth projection, compiled from the same function
_lat_lon_of = njit(cache=True)(lat_lon_of)

_POS, _VEL, _ACC, _H, _RATES, _Q = (
    MEAS_POS.start,
    MEAS_VEL.start,
    MEAS_ACC.start,
    MEAS_H.start,
    MEAS_RATES.start,
    QUAT.start,
)
_MN, _ME, _MD = MAG_NED
_HOME_ALT_MM = round(HOME_ALT_M * 1000.0)


@njit(cache=True)
def _f32(x: float) -> float:
    return np.float64(np.float32(x))


@njit(cache=True)
def _int16(x: float) -> int:
    """Rounded (half to even) and clamped to an int16 field."""
    r = round(x)
    return -32768 if r < -32768 else 32767 if r > 32767 else r


@njit(cache=True)
def _uint16(x: float) -> int:
    r = round(x)
    return r if r < 65535 else 65535


@njit(cache=True)
def hil_fields(t: float, meas: Array, x: Array, airspeed: float, g: float, rho: float) -> tuple:
    """The fields of one HilSample, in its order, from the simulated time [s], the measurement
    (sim.plant MEAS_* layout: F frame, H_BF row-major), the plant state (its quaternion, F onto
    B, scalar first) and the true airspeed [m/s]."""
    px, py, pz = meas[_POS], meas[_POS + 1], meas[_POS + 2]
    vx, vy, vz = meas[_VEL], meas[_VEL + 1], meas[_VEL + 2]
    ax, ay, az = meas[_ACC], meas[_ACC + 1], meas[_ACC + 2] + g
    h00, h01, h02 = meas[_H], meas[_H + 1], meas[_H + 2]
    h10, h11, h12 = meas[_H + 3], meas[_H + 4], meas[_H + 5]
    h20, h21, h22 = meas[_H + 6], meas[_H + 7], meas[_H + 8]
    # specific force in FRD: C H (a - g_F); C = diag(1, -1, -1) flips y and z
    fx = h00 * ax + h01 * ay + h02 * az
    fy = -(h10 * ax + h11 * ay + h12 * az)
    fz = -(h20 * ax + h21 * ay + h22 * az)
    # magnetic field in FRD: C H C m_NED
    mx = h00 * _MN - h01 * _ME - h02 * _MD
    my = -h10 * _MN + h11 * _ME + h12 * _MD
    mz = -h20 * _MN + h21 * _ME + h22 * _MD
    height = pz + HOME_ALT_M
    pressure = SEA_LEVEL_PRESSURE * (1.0 - 2.25577e-5 * height) ** 5.25588  # ISA troposphere
    rs, ps, ys = _f32(meas[_RATES]), _f32(-meas[_RATES + 1]), _f32(-meas[_RATES + 2])
    mg = 1000.0 / g
    lat, lon = _lat_lon_of(px, py)
    return (
        round(t * 1e6),
        # C H C is the conjugation by the 180 deg turn about x
        (_f32(x[_Q]), _f32(x[_Q + 1]), _f32(-x[_Q + 2]), _f32(-x[_Q + 3])),
        rs,
        ps,
        ys,
        lat,
        lon,
        _HOME_ALT_MM + round(pz * 1000.0),
        _int16(vx * 100.0),
        _int16(-vy * 100.0),
        _int16(-vz * 100.0),
        _uint16(airspeed * math.sqrt(rho / 1.225) * 100.0),  # indicated (sea-level density)
        _uint16(airspeed * 100.0),
        _int16(fx * mg),
        _int16(fy * mg),
        _int16(fz * mg),
        (_f32(fx), _f32(fy), _f32(fz)),
        (rs, ps, ys),
        (_f32(mx), _f32(my), _f32(mz)),
        _f32(pressure),
        _f32(0.5 * rho * airspeed * airspeed / 100.0),
        _f32(height),
        _f32(SEA_LEVEL_TEMPERATURE - 6.5e-3 * height),
    )


def hil_sample(t: float, meas: Array, x: Array, airspeed: float, params: Params) -> HilSample:
    """One HIL_STATE_QUATERNION + HIL_SENSOR pair of the plant at simulated time ``t`` [s] (the
    arguments of :func:`hil_fields`)."""
    e = params.environment
    return HilSample._make(hil_fields(t, meas, x, airspeed, e.gravity, e.air_density))
