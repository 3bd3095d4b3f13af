"""The links' coding: what the in-process runner passes is exactly what pymavlink and the Zenoh
records carry, the frames map as documented (PX4 conventions as the oracle), and bad payloads are
refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.frames import dcm_to_quat, rot_x, rot_z
from awe_core.params import load_params
from firmware_py.modes import FlightMode
from links.ground import (
    AWE_FLIGHT_COMMAND,
    Action,
    DroneCommand,
    DroneTelemetry,
    TelemetryAssembler,
    available_modes,
    command_from_params,
    custom_mode,
    flight_mode,
    split_custom_mode,
    telemetry_messages,
)
from links.hil import (
    ActuatorControls,
    HilEstimator,
    actuator_message,
    actuators_from_message,
    f32,
    gps_message,
    hil_messages,
    hil_sample_from_messages,
)
from links.winch import (
    N_TRUTH,
    DriveState,
    RecordError,
    Truth,
    WinchReport,
    WinchSetpoint,
)
from sim.hil_encoding import hil_sample
from sim.plant import (
    MEAS_ACC,
    MEAS_H,
    MEAS_POS,
    MEAS_RATES,
    MEAS_VEL,
    N_DIAG,
    N_MEAS,
    N_STATE,
    QUAT,
)

PARAMS = load_params(overrides=["wind.speed=0"])


def mav() -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def through_the_wire(*msgs):
    """Pack with pymavlink, parse with a second pymavlink instance."""
    sender, receiver = mav(), mav()
    data = b"".join(m.pack(sender) for m in msgs)
    return receiver.parse_buffer(data)


def sample_for(
    H,
    position=(10.0, -20.0, 30.0),
    velocity=(1.0, 2.0, -3.0),
    acc=(0.1, 0.2, 0.3),
    rates=(0.1, -0.2, 0.3),
    airspeed=25.0,
):
    """The simulator's encoding of a measurement (sim.plant's MEAS_* layout) and a quaternion."""
    H = np.asarray(H, dtype=float)
    meas, x = np.zeros(N_MEAS), np.zeros(N_STATE)
    meas[MEAS_POS], meas[MEAS_VEL], meas[MEAS_ACC] = position, velocity, acc
    meas[MEAS_H], meas[MEAS_RATES] = H.reshape(-1), rates
    x[QUAT] = dcm_to_quat(H)
    return hil_sample(12.345, meas, x, airspeed, PARAMS)


def test_hil_sample_survives_pymavlink_exactly():
    s = sample_for(rot_x(0.3) @ rot_z(1.2))
    state, sensor = through_the_wire(*hil_messages(mav(), s))
    assert hil_sample_from_messages(state, sensor) == s


def test_estimator_recovers_the_state_within_the_field_resolution():
    H = rot_x(0.3) @ rot_z(1.2)
    s = sample_for(H)
    est = HilEstimator(PARAMS).estimate(s)
    assert est.t == pytest.approx(12.345, abs=1e-6)
    assert np.allclose(est.position, [10.0, -20.0, 30.0], atol=0.012)  # 1e-7 deg, 1 mm
    assert np.allclose(est.velocity, [1.0, 2.0, -3.0], atol=0.005)  # 1 cm/s
    assert np.allclose(est.acceleration, [0.1, 0.2, 0.3], atol=1e-5)
    assert np.allclose(est.H, H, atol=1e-6)
    assert np.allclose(est.rates, [0.1, -0.2, 0.3], atol=1e-6)
    # no wind: the air-relative velocity is the velocity, in B
    assert np.allclose(est.air_velocity, H @ est.velocity, atol=1e-9)


def test_level_hover_is_px4s_identity_attitude_and_the_accelerometer_reads_minus_g():
    s = sample_for(np.eye(3), acc=(0.0, 0.0, 0.0))
    assert s.attitude_quaternion == (1.0, 0.0, 0.0, 0.0)
    g = PARAMS.environment.gravity
    assert s.acc == pytest.approx((0.0, 0.0, -g), abs=1e-5)  # FRD: resting on the gear
    assert s.zacc_mg == -1000


def test_yaw_towards_plus_y_is_west_in_ned():
    # x_B along +y_F (rot_z is the passive yaw): y_F is west, so the heading is -90 deg
    s = sample_for(rot_z(math.pi / 2))
    w, x, y, z = s.attitude_quaternion
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert yaw == pytest.approx(-math.pi / 2, abs=1e-6)
    # and the position: +y_F is west, i.e. a longitude below home
    s2 = sample_for(np.eye(3), position=(0.0, 100.0, 0.0))
    assert s2.lon < sample_for(np.eye(3), position=(0.0, 0.0, 0.0)).lon


def test_the_encoded_fields_have_the_message_types_and_saturate_at_the_field_limits():
    """Integers where the MAVLink field is an integer, float32 values where it is a float
    (``f32``, the struct cast, is the oracle), and the int16 velocity and acceleration fields
    and the uint16 airspeeds clamp instead of wrapping."""
    s = sample_for(rot_x(0.3) @ rot_z(1.2), velocity=(1.234567, -2.345678, 0.5))
    floats = [*s.attitude_quaternion, s.rollspeed, s.pitchspeed, s.yawspeed, *s.acc, *s.gyro]
    floats += [*s.mag, s.abs_pressure, s.diff_pressure, s.pressure_alt, s.temperature]
    assert all(type(v) is float and f32(v) == v for v in floats)
    ints = [s.time_usec, s.lat, s.lon, s.alt, s.vx, s.vy, s.vz, s.ind_airspeed, s.true_airspeed]
    assert all(type(v) is int for v in [*ints, s.xacc_mg, s.yacc_mg, s.zacc_mg])
    assert (s.vx, s.vy, s.vz) == (123, 235, -50)  # cm/s, NED: east = -y_F, down = -z_F
    fast = sample_for(np.eye(3), velocity=(400.0, -400.0, 0.0), acc=(0.0, 0.0, 400.0))
    assert (fast.vx, fast.vy, fast.zacc_mg) == (32767, 32767, -32768)
    assert sample_for(np.eye(3), airspeed=1000.0).true_airspeed == 65535
    assert sample_for(np.eye(3), airspeed=1.005).true_airspeed == 100  # 100.49...: rounded


def test_gps_message_parses():
    s = sample_for(np.eye(3))
    (gps,) = through_the_wire(gps_message(mav(), s))
    assert (gps.lat, gps.lon, gps.alt, gps.vn, gps.ve, gps.vd) == (
        s.lat,
        s.lon,
        s.alt,
        s.vx,
        s.vy,
        s.vz,
    )
    assert gps.fix_type == 3


def test_actuator_controls_survive_pymavlink_exactly():
    a = ActuatorControls.encode(
        1000, np.array([500.0, 510.0, 520.0, 530.0]), np.array([0.1, -0.5, 1.0]), True, PARAMS
    )
    (msg,) = through_the_wire(actuator_message(mav(), a, lockstep=True))
    assert actuators_from_message(msg) == a
    assert np.allclose(a.rotor_speeds(PARAMS), [500.0, 510.0, 520.0, 530.0], rtol=1e-6)
    assert msg.flags & 1  # the lockstep flag


def test_ground_telemetry_survives_pymavlink_exactly():
    tm = DroneTelemetry.rounded(
        40_000, (1.5, -2.25, 30.1), (0.3, 0.2, -0.1), 17.3, True, False, FlightMode.TETHERED, 3
    )
    msgs = through_the_wire(
        *telemetry_messages(mav(), tm),
        mav().timesync_encode(0, tm.time_usec * 1000),
    )
    assembler = TelemetryAssembler()
    got = [assembler.add(m) for m in msgs]
    assert got[:-1] == [None] * (len(msgs) - 1)
    assert got[-1] == tm


def test_every_flight_mode_has_its_own_custom_mode():
    modes = {custom_mode(m) for m in FlightMode}
    assert len(modes) == len(FlightMode)
    for m in FlightMode:
        assert flight_mode(custom_mode(m)) == m
    with pytest.raises(ValueError):
        flight_mode(12345)


def test_every_mode_the_tools_see_has_a_px4_name_and_its_own_value():
    """pymavlink names a PX4 mode from main and sub mode alone (as MAVProxy, MAVSDK and
    QGroundControl's PX4 plugin do): every mode shown must be one it knows, never UNKNOWN, and the
    standard-modes names must still tell each apart."""
    from pymavlink import mavutil

    from groundstation.supervisor import Phase

    modes = available_modes({int(p): p.name for p in Phase})
    assert len({m.custom_mode for m in modes}) == len(modes) == 10 + len(Phase)
    assert len({m.name for m in modes}) == len(modes)
    for m in modes:
        shown = mavutil.interpret_px4_mode(0, m.custom_mode)
        assert shown in ("TAKEOFF", "LOITER", "MISSION", "RTL", "LAND"), (m.name, shown)
        main, sub, tag = split_custom_mode(m.custom_mode)
        assert m.selectable == (tag == 0)  # the five a user asks for are the plain PX4 modes
        assert m.custom_mode == (main << 16) | (sub << 24) | tag
    traction = next(m for m in modes if m.name == "AWE Traction")
    assert mavutil.interpret_px4_mode(0, traction.custom_mode) == "MISSION"


def test_command_int_reads_as_command_long_with_degrees_and_altitude_above_sea_level():
    from links.ground import command_int_params
    from links.hil import HOME_ALT_M

    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    m = mav().command_int_encode(
        1, 1, frame, 192, 0, 0, -1, 1, 0, math.nan, 473977420, 85455940, 25
    )
    p = command_int_params(through_the_wire(m)[0])
    assert p[:3] == (-1.0, 1.0, 0.0) and math.isnan(p[3])
    assert p[4] == pytest.approx(47.397742) and p[5] == pytest.approx(8.545594)
    assert p[6] == pytest.approx(HOME_ALT_M + 25.0)
    amsl = mav().command_int_encode(
        1, 1, mavlink.MAV_FRAME_GLOBAL, 192, 0, 0, 0, 0, 0, 0, 2**31 - 1, 0, 500
    )
    p = command_int_params(through_the_wire(amsl)[0])
    assert math.isnan(p[4]) and p[6] == 500.0  # INT32_MAX: not given
    local = mav().command_int_encode(
        1, 1, mavlink.MAV_FRAME_MISSION, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0
    )
    assert command_int_params(through_the_wire(local)[0]) == (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_commands_survive_command_long_and_bad_ones_are_refused():
    cmd = DroneCommand.make(Action.HOVER_TO, 50.1, -3.3, 30.0, 0.7)
    (msg,) = through_the_wire(mav().command_long_encode(1, 1, AWE_FLIGHT_COMMAND, 0, *cmd.params()))
    params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
    assert command_from_params(params) == cmd
    with pytest.raises(ValueError, match="not an AWE action"):
        command_from_params([99.0] + [math.nan] * 6)
    with pytest.raises(ValueError, match="not an AWE action"):
        command_from_params([1.5] + [math.nan] * 6)
    with pytest.raises(ValueError, match="finite"):
        command_from_params([float(Action.TAKEOFF), math.nan] + [math.nan] * 5)
    # LAND without a target point means straight down
    land = command_from_params([float(Action.LAND)] + [math.nan] * 6)
    assert land.action == Action.LAND


def test_winch_records_round_trip_and_bad_payloads_are_refused():
    assert N_TRUTH == N_STATE + N_DIAG
    records = [
        DriveState(4000, 1.5, -0.2, 321.0),
        WinchReport(4000, 101.5, -0.4, 321.0, 1),
        WinchSetpoint(4000, 2, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3)),
        Truth(4000, tuple(float(i) for i in range(N_TRUTH))),
    ]
    for r in records:
        assert type(r).unpack(r.pack()) == r
    data = records[0].pack()
    with pytest.raises(RecordError, match="bytes"):
        DriveState.unpack(data[:-1])
    with pytest.raises(RecordError, match="version"):
        DriveState.unpack(b"\x09" + data[1:])
    with pytest.raises(RecordError, match="record type"):
        DriveState.unpack(data[:1] + b"\x02" + data[2:])
    with pytest.raises(RecordError, match="winch mode"):
        WinchSetpoint.unpack(WinchSetpoint(0, 99, (0.0,) * 3, (0.0,) * 3).pack())
