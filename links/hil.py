"""The HIL link's content, PX4 style: what the simulator sends the flight software
(HIL_STATE_QUATERNION and HIL_SENSOR, stamped with simulated time) and what comes back
(HIL_ACTUATOR_CONTROLS).

Values are kept exactly as the MAVLink fields carry them: integers where the field is an integer
(lat/lon in 1e-7 deg, altitude in mm, velocities in cm/s), float32-rounded where it is a float. The
in-process runner passes these same values without packing them, so both paths feed the flight
software bit-identical inputs. The simulator encodes the samples (sim/hil_encoding.py, compiled);
this module holds their content, the projection and the decoding, and needs no numba.

Frames (docs/links.md): F (x_F downwind, z_F up) maps to NED as north = x_F, east = -y_F,
down = -z_F; the body B maps to MAVLink's FRD body as x = x_B, y = -y_B, z = -z_B. Both are the
180 deg rotation C = diag(1, -1, -1) about x, so the FRD attitude matrix is C H_BF C.
"""

from __future__ import annotations

import math
import struct
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import quat_to_dcm_rows
from awe_core.params import Params
from awe_core.rotor_geometry import RPM_TO_RAD_S
from awe_core.wind_profile import mean_wind_speed
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]

#: Home (the ground station and the pad): PX4's default SITL home, so map views look familiar.
HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0
EARTH_RADIUS = 6_378_137.0  # m, WGS-84 equatorial (local flat-earth projection about home)
#: Earth's magnetic field in NED [gauss] (Zurich, roughly), rotated into the body for HIL_SENSOR.
MAG_NED = (0.216, 0.016, 0.423)
SEA_LEVEL_PRESSURE = 1013.25  # hPa
SEA_LEVEL_TEMPERATURE = 15.0  # deg C
#: HIL_ACTUATOR_CONTROLS layout: controls[0:4] rotor speed / max speed, [4:7] surface deflections.
N_CONTROLS = 16
#: HIL_SENSOR.fields_updated: acc, gyro, mag, abs/diff pressure, altitude, temperature (bits 0-12).
FIELDS_UPDATED = 0x1FFF

_C = np.array([1.0, -1.0, -1.0])  # F <-> NED and B <-> FRD (diagonal of C)
_LAT_SCALE = 1e7 * math.degrees(1.0) / EARTH_RADIUS  # 1e-7 deg per m north
_LON_SCALE = _LAT_SCALE / math.cos(math.radians(HOME_LAT_DEG))
_HOME_LAT_E7 = round(HOME_LAT_DEG * 1e7)
_HOME_LON_E7 = round(HOME_LON_DEG * 1e7)
_HOME_ALT_MM = round(HOME_ALT_M * 1000.0)


def lat_lon_of(x: float, y: float) -> tuple[int, int]:
    """Latitude and longitude [1e-7 deg] of the point (x, y) of F [m]: flat earth about home."""
    return _HOME_LAT_E7 + round(x * _LAT_SCALE), _HOME_LON_E7 + round(-y * _LON_SCALE)


def position_of(lat: int, lon: int) -> tuple[float, float]:
    """(x, y) in F [m] of a latitude and longitude [1e-7 deg] (the inverse of :func:`lat_lon_of`)."""
    return (lat - _HOME_LAT_E7) / _LAT_SCALE, -(lon - _HOME_LON_E7) / _LON_SCALE


_F32 = struct.Struct("<f")
_F32_USED = struct.Struct("<7f")  # four rotors, three surfaces
_UNUSED_CONTROLS = (0.0,) * (N_CONTROLS - 7)


def f32(x: float) -> float:
    """``x`` rounded to the nearest float32, as a MAVLink float field carries it."""
    return _F32.unpack(_F32.pack(x))[0]


class HilSample(NamedTuple):
    """One HIL_STATE_QUATERNION + HIL_SENSOR pair (field names and units of MAVLink). A
    NamedTuple, not a frozen dataclass: made 250 times a simulated second, its constructor takes
    0.4 us against 2.6 us for the dataclass's 23 fields."""

    time_usec: int
    attitude_quaternion: tuple[float, float, float, float]  # FRD in NED, scalar first
    rollspeed: float  # rad/s, FRD
    pitchspeed: float
    yawspeed: float
    lat: int  # 1e-7 deg
    lon: int
    alt: int  # mm above mean sea level
    vx: int  # cm/s, north
    vy: int  # cm/s, east
    vz: int  # cm/s, down
    ind_airspeed: int  # cm/s
    true_airspeed: int  # cm/s
    xacc_mg: int  # specific force in mG, FRD (HIL_STATE_QUATERNION's copy)
    yacc_mg: int
    zacc_mg: int
    acc: tuple[float, float, float]  # m/s^2, specific force in FRD (HIL_SENSOR)
    gyro: tuple[float, float, float]  # rad/s, FRD
    mag: tuple[float, float, float]  # gauss, FRD
    abs_pressure: float  # hPa
    diff_pressure: float  # hPa
    pressure_alt: float  # m
    temperature: float  # deg C


class HilEstimator:
    """The flight software's estimator on the HIL link: the paper assumes the state known, so this
    decodes the sample into :class:`VehicleState` (attitude, rates and position as sent).

    The air-relative velocity is not in any HIL message: it is the velocity less the mean wind of
    the wind model at the drone's height (the ground station's anemometer with the shear law);
    with turbulence on, the turbulent part is not seen (docs/links.md).
    """

    def __init__(self, params: Params) -> None:
        self.g = params.environment.gravity
        w = params.wind
        self.wind_speed = w.speed
        self.shear = w.shear_exponent
        self.reference_height = w.reference_height
        self.min_height = w.min_height

    def mean_wind(self, height: float) -> float:
        """Mean wind speed along x_F at ``height`` [m] (the plant's law,
        awe_core.wind_profile)."""
        return mean_wind_speed(
            height, self.wind_speed, self.shear, self.reference_height, self.min_height
        )

    def estimate(self, s: HilSample) -> VehicleState:
        w, qx, qy, qz = s.attitude_quaternion
        rows = quat_to_dcm_rows((w, qx, -qy, -qz))
        z = (s.alt - _HOME_ALT_MM) / 1000.0
        x, y = position_of(s.lat, s.lon)
        vx, vy, vz = s.vx / 100.0, -s.vy / 100.0, -s.vz / 100.0
        ax, ay, az = s.acc
        fx, fy, fz = ax, -ay, -az  # specific force in B
        (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = rows
        ux = vx - self.mean_wind(z)  # the air-relative velocity in F
        # one array, and the state's vectors are views of it: 2.7 us against 3.6 us for six
        # arrays, every step
        a = np.array(
            [
                x,
                y,
                z,
                vx,
                vy,
                vz,
                h00 * fx + h10 * fy + h20 * fz,  # acceleration: H^T f_B + g_F
                h01 * fx + h11 * fy + h21 * fz,
                h02 * fx + h12 * fy + h22 * fz - self.g,
                h00,
                h01,
                h02,
                h10,
                h11,
                h12,
                h20,
                h21,
                h22,
                s.rollspeed,
                -s.pitchspeed,
                -s.yawspeed,
                h00 * ux + h01 * vy + h02 * vz,  # air-relative velocity in B: H (v - w)
                h10 * ux + h11 * vy + h12 * vz,
                h20 * ux + h21 * vy + h22 * vz,
            ]
        )
        return VehicleState(
            s.time_usec * 1e-6, a[0:3], a[3:6], a[6:9], a[9:18].reshape(3, 3), a[18:21], a[21:24]
        )


class ActuatorControls(NamedTuple):
    """HIL_ACTUATOR_CONTROLS: ``controls`` normalised as the message carries them (float32)."""

    time_usec: int
    controls: tuple[float, ...]  # 16 values
    armed: bool

    @staticmethod
    def encode(
        time_usec: int, rotor_speeds: Array, surfaces: Array, armed: bool, params: Params
    ) -> ActuatorControls:
        """Rotor speed commands [rad/s] over the maximum speed, surface deflections in [-1, 1]."""
        w_max = params.propellers.max_speed * RPM_TO_RAD_S
        w0, w1, w2, w3 = np.asarray(rotor_speeds).tolist()
        s0, s1, s2 = np.asarray(surfaces).tolist()
        used = _F32_USED.unpack(
            _F32_USED.pack(w0 / w_max, w1 / w_max, w2 / w_max, w3 / w_max, s0, s1, s2)
        )
        return ActuatorControls(time_usec, used + _UNUSED_CONTROLS, armed)

    def commands(self, params: Params) -> list[float]:
        """Rotor speed commands [rad/s], then the surface deflections, as plain floats."""
        w_max = params.propellers.max_speed * RPM_TO_RAD_S
        c0, c1, c2, c3, s0, s1, s2 = self.controls[0:7]
        return [c0 * w_max, c1 * w_max, c2 * w_max, c3 * w_max, s0, s1, s2]

    def rotor_speeds(self, params: Params) -> Array:
        """Rotor speed commands [rad/s]."""
        return np.array(self.commands(params)[0:4])

    def surfaces(self) -> Array:
        return np.array(self.controls[4:7])


# --- MAVLink (pymavlink packs and parses; these only map fields) ---------------------------------


def hil_messages(mav, s: HilSample) -> tuple:
    """The two messages of one sample (pymavlink message objects, for ``mav.send`` or pack)."""
    state = mav.hil_state_quaternion_encode(
        s.time_usec,
        list(s.attitude_quaternion),
        s.rollspeed,
        s.pitchspeed,
        s.yawspeed,
        s.lat,
        s.lon,
        s.alt,
        s.vx,
        s.vy,
        s.vz,
        s.ind_airspeed,
        s.true_airspeed,
        s.xacc_mg,
        s.yacc_mg,
        s.zacc_mg,
    )
    sensor = mav.hil_sensor_encode(
        s.time_usec,
        *s.acc,
        *s.gyro,
        *s.mag,
        s.abs_pressure,
        s.diff_pressure,
        s.pressure_alt,
        s.temperature,
        FIELDS_UPDATED,
        0,
    )
    return state, sensor


def hil_sample_from_messages(state, sensor) -> HilSample:
    """Inverse of :func:`hil_messages` (both messages must carry the same time stamp)."""
    if state.time_usec != sensor.time_usec:
        raise ValueError(
            f"HIL_STATE_QUATERNION at {state.time_usec} us and HIL_SENSOR at "
            f"{sensor.time_usec} us do not belong together"
        )
    return HilSample(
        time_usec=state.time_usec,
        attitude_quaternion=tuple(state.attitude_quaternion),  # type: ignore[arg-type]
        rollspeed=state.rollspeed,
        pitchspeed=state.pitchspeed,
        yawspeed=state.yawspeed,
        lat=state.lat,
        lon=state.lon,
        alt=state.alt,
        vx=state.vx,
        vy=state.vy,
        vz=state.vz,
        ind_airspeed=state.ind_airspeed,
        true_airspeed=state.true_airspeed,
        xacc_mg=state.xacc,
        yacc_mg=state.yacc,
        zacc_mg=state.zacc,
        acc=(sensor.xacc, sensor.yacc, sensor.zacc),
        gyro=(sensor.xgyro, sensor.ygyro, sensor.zgyro),
        mag=(sensor.xmag, sensor.ymag, sensor.zmag),
        abs_pressure=sensor.abs_pressure,
        diff_pressure=sensor.diff_pressure,
        pressure_alt=sensor.pressure_alt,
        temperature=sensor.temperature,
    )


#: HIL_GPS rate [Hz] (the estimator takes position and velocity from HIL_STATE_QUATERNION; the
#: GPS message is there for tools and estimators that expect it, as PX4's simulators send it).
GPS_RATE = 10.0


def gps_message(mav, s: HilSample):
    """HIL_GPS of the sample: 3D fix, position and NED velocity as in HIL_STATE_QUATERNION."""
    ground_speed = round(math.hypot(s.vx, s.vy))
    cog = round(math.degrees(math.atan2(s.vy, s.vx)) * 100.0) % 36000
    return mav.hil_gps_encode(
        s.time_usec, 3, s.lat, s.lon, s.alt, 80, 120, ground_speed, s.vx, s.vy, s.vz, cog, 12
    )


#: HIL_ACTUATOR_CONTROLS.flags bit 0: lockstep (PX4's HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP).
FLAG_LOCKSTEP = 1
#: HIL_ACTUATOR_CONTROLS.mode: MAV_MODE_FLAG_SAFETY_ARMED when armed.
MODE_ARMED = 128


def actuator_message(mav, a: ActuatorControls, lockstep: bool):
    return mav.hil_actuator_controls_encode(
        a.time_usec,
        list(a.controls),
        MODE_ARMED if a.armed else 0,
        FLAG_LOCKSTEP if lockstep else 0,
    )


def actuators_from_message(msg) -> ActuatorControls:
    """The actuator commands of a HIL_ACTUATOR_CONTROLS; ValueError if one is not a number or out
    of its range (rotor speeds in [0, 1] of the maximum, surfaces in [-1, 1])."""
    controls = tuple(msg.controls)
    rotors, surfaces = controls[0:4], controls[4:7]
    if not all(0.0 <= c <= 1.0 for c in rotors) or not all(-1.0 <= c <= 1.0 for c in surfaces):
        raise ValueError(f"HIL_ACTUATOR_CONTROLS out of range or not a number: {controls[:7]}")
    return ActuatorControls(msg.time_usec, controls, bool(msg.mode & MODE_ARMED))
