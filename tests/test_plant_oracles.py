"""The plant against oracles that do not come from the code under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from awe_core.frames import quat_to_dcm
from sim.plant import (
    DRUM_ANGLE,
    DRUM_SPEED,
    N_INPUT,
    POS,
    QUAT,
    RATES,
    ROTOR_CMD,
    ROTORS,
    VEL,
    D,
    Plant,
    initial_state,
)
from sim.winch import END_STOP_FREQUENCY
from tests.conftest import make_params

G = 9.81


def test_free_fall_matches_half_g_t_squared(bare_params):
    plant = Plant(bare_params)
    x = initial_state(bare_params, position=(0.0, 0.0, 100.0))
    x[VEL] = (2.0, -1.0, 0.5)  # body = F at identity attitude
    u = np.zeros(N_INPUT)
    t_end = 3.0
    x = plant.step(x, u, 0.0, round(t_end / plant.dt))
    expected = np.array([2.0 * t_end, -1.0 * t_end, 100.0 + 0.5 * t_end - 0.5 * G * t_end**2])
    np.testing.assert_allclose(x[POS], expected, rtol=0, atol=1e-9)


def hover_rpm_from_geometry() -> tuple[float, float]:
    """Lower and upper rotor speeds [rpm] that carry 11.3 kg with zero pitch moment (paper table)."""
    m, b = 11.3, 1.1e-6
    x_low, x_up = 0.395, 0.585
    # 2 T_l + 2 T_u = m g and T_l x_low = T_u x_up
    t_low = m * G / 2.0 * x_up / (x_low + x_up)
    t_up = m * G / 2.0 * x_low / (x_low + x_up)
    return math.sqrt(t_low / b), math.sqrt(t_up / b)


def test_hover_trim_holds_the_drone_still():
    params = make_params("wind.speed=0", "tether.initial_length=20")
    plant = Plant(params)
    rpm_low, rpm_up = hover_rpm_from_geometry()
    assert 5400 < rpm_low < 5600 and 4400 < rpm_up < 4600
    w = np.array([rpm_low, rpm_up, rpm_low, rpm_up]) * 2 * math.pi / 60
    x = initial_state(params, position=(0.0, 0.0, 3.0), rotor_speeds=w)
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = w
    max_speed = 0.0
    max_force = 0.0
    for k in range(100):  # 10 s in 0.1 s chunks
        x = plant.step(x, u, k * 0.1, 100)
        diag = plant.diagnostics(x, u, (k + 1) * 0.1)
        max_speed = max(max_speed, float(np.linalg.norm(x[VEL])))
        max_force = max(max_force, diag["tether_force"])
        assert diag["elongation"] < 0  # slack
    assert max_speed < 1e-3
    assert max_force < 1e-3


def test_quaternion_norm_stays_one_while_tumbling(bare_params):
    plant = Plant(bare_params)
    x = initial_state(bare_params, position=(0.0, 0.0, 0.0))
    x[RATES] = (1.0, -2.0, 3.0)
    u = np.zeros(N_INPUT)
    worst = 0.0
    for k in range(600):  # 10 simulated minutes in 1 s chunks
        x = plant.step(x, u, float(k), 1000)
        worst = max(worst, abs(float(np.linalg.norm(x[QUAT])) - 1.0))
    assert worst < 1e-9


def test_torque_free_body_conserves_momentum_and_energy(bare_params):
    inertia = np.array([[4.53, 0, -1.35], [0, 3.28, 0], [-1.35, 0, 5.49]])
    plant = Plant(bare_params)
    x = initial_state(bare_params, position=(0.0, 0.0, 0.0))
    x[RATES] = (0.7, -1.1, 0.4)
    u = np.zeros(N_INPUT)

    def invariants(state):
        w = state[RATES]
        h_frame = quat_to_dcm(state[QUAT]).T @ (inertia @ w)
        return h_frame, 0.5 * w @ inertia @ w

    h0, e0 = invariants(x)
    for k in range(60):
        x = plant.step(x, u, float(k), 1000)
        h, e = invariants(x)
        np.testing.assert_allclose(h, h0, rtol=0, atol=1e-7 * np.linalg.norm(h0))
        assert abs(e - e0) < 1e-7 * e0
    assert np.linalg.norm(x[RATES] - (0.7, -1.1, 0.4)) > 0.1  # it did precess


def test_unloaded_winch_spins_down_with_time_constant_j_over_beta():
    params = make_params("wind.speed=0", "aero.enabled=false")
    plant = Plant(params)
    x = initial_state(params)  # on the pad, 5 m of tether, distance ~1 m: slack
    x[DRUM_SPEED] = 10.0
    u = np.zeros(N_INPUT)
    tau = 0.2 / 0.01
    times = np.arange(1, 41)
    speeds = []
    for k in times:
        x = plant.step(x, u, float(k - 1), 1000)
        speeds.append(x[DRUM_SPEED])
    fitted = -1.0 / np.polyfit(times, np.log(speeds), 1)[0]
    assert abs(fitted - tau) / tau < 0.005
    assert abs(speeds[19] - 10.0 * math.exp(-1.0)) < 0.005 * 10.0 * math.exp(-1.0)


def test_the_drum_stops_paying_out_at_the_end_of_its_tether():
    """The tether's end is on the drum core: a drum spinning out freely stops there, as a
    critically damped stop (peak overrun at most v / (omega e)), and comes to rest at the end."""
    params = make_params("wind.speed=0", "aero.enabled=false")
    plant = Plant(params)
    r, end = params.winch.radius, params.tether.max_length
    x = initial_state(params, tether_length=end - 1.0)  # on the pad: slack
    speed = 20.0  # rad/s: 3.2 m/s of payout, 1 m before the end
    x[DRUM_SPEED] = speed
    u = np.zeros(N_INPUT)
    lengths, speeds = [], []
    for k in range(2000):  # 2 s at 1 kHz
        x = plant.step(x, u, k * plant.dt, 1)
        lengths.append(params.tether.initial_length + r * x[DRUM_ANGLE])
        speeds.append(x[DRUM_SPEED])
    lengths = np.array(lengths)
    assert lengths[250] > end - 0.5  # it did run into the end (0.31 s at 3.2 m/s)
    assert lengths.max() - end <= speed * r / (END_STOP_FREQUENCY * math.e)
    assert lengths.max() > end  # and the stop, not the friction, ended the payout
    assert abs(lengths[-1] - end) < 1e-3 and abs(speeds[-1]) < 1e-3
    assert lengths[-1] <= lengths.max()  # no rebound past where it stopped


def test_motor_lag_reaches_63_percent_after_one_time_constant(bare_params):
    plant = Plant(bare_params)
    x = initial_state(bare_params, position=(0.0, 0.0, 0.0))
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = 600.0
    x = plant.step(x, u, 0.0, 10)  # tau = 0.01 s
    np.testing.assert_allclose(x[ROTORS], 600.0 * (1 - math.exp(-1)), rtol=1e-6)


def test_rotor_commands_are_clamped_to_the_speed_limit(bare_params):
    plant = Plant(bare_params)
    x = initial_state(bare_params, position=(0.0, 0.0, 0.0))
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = (5000.0, -50.0, 2000.0, 1.0)
    x = plant.step(x, u, 0.0, 2000)
    w_max = 12000 * 2 * math.pi / 60
    np.testing.assert_allclose(x[ROTORS], (w_max, 0.0, w_max, 1.0), rtol=1e-6, atol=1e-9)


def test_drone_settles_on_the_pad_under_its_weight():
    params = make_params("wind.speed=0", "aero.enabled=false")
    plant = Plant(params)
    x = initial_state(params, position=(0.0, 0.0, 0.5))
    u = np.zeros(N_INPUT)
    x = plant.step(x, u, 0.0, 5000)
    diag = plant.diagnostics(x, u, 5.0)
    weight = 11.3 * G
    assert abs(diag["ground_normal"] - weight) < 1e-3 * weight
    deflection = weight / (4 * 2.0e4)
    assert abs(x[2] - (0.3 - deflection)) < 1e-5
    assert np.linalg.norm(x[VEL]) < 1e-4


@pytest.mark.parametrize("length", [50.0, 200.0, 450.0])
def test_equivalent_tether_drag_matches_an_integrated_straight_tether(length):
    """A drone at distance L moving perpendicular to a straight tether at speed v: each element at
    distance s moves at v s/L; the drone-equivalent force has the same moment about the ground
    station: F_eq L = integral of the element drag times s."""
    rho, cd_l, d_t, v = 1.225, 1.0, 0.83e-3, 25.0
    n = 20000
    s = (np.arange(n) + 0.5) * length / n
    element_drag = 0.5 * rho * cd_l * d_t * (v * s / length) ** 2 * (length / n)
    f_integrated = np.sum(element_drag * s) / length

    def drag_force(tether_drag_coeff: float) -> float:
        params = make_params(
            "wind.speed=0",
            "ground.enabled=false",
            f"tether.drag_coeff={tether_drag_coeff}",
            f"tether.initial_length={length}",
            "tether.max_length=500",
        )
        plant = Plant(params)
        # nose along +y_F (perpendicular to the tether along x_F); attachment slack
        x = initial_state(params, position=(0.5 * length, 0.0, 0.0))
        x[VEL] = (0.0, 0.0, v)  # along z_B
        H = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # z_B = y_F
        from awe_core.frames import dcm_to_quat

        x[QUAT] = dcm_to_quat(H)
        _, diag = plant.derivative(x, np.zeros(N_INPUT), 0.0)
        return np.array([diag[D["aero_fx"]], diag[D["aero_fy"]], diag[D["aero_fz"]]])

    extra = drag_force(cd_l) - drag_force(0.0)
    assert np.linalg.norm(extra[:2]) < 1e-9 * np.linalg.norm(extra)  # along -z_B: pure drag
    assert extra[2] < 0
    assert abs(-extra[2] - f_integrated) / f_integrated < 0.02


def test_packed_constants_unpack_to_the_same_values():
    from sim.plant import PlantConstants, pack_constants, unpack_constants

    plant = Plant(make_params("wind.turbulence_intensity=0.1"))
    back = unpack_constants(*pack_constants(plant.constants))
    for name, original, unpacked in zip(PlantConstants._fields, plant.constants, back, strict=True):
        np.testing.assert_array_equal(np.asarray(unpacked), np.asarray(original), err_msg=name)


def test_rotor_shaft_power_at_hover_trim():
    """At steady speed the motors give each rotor its drag torque times speed: P = c w^3."""
    params = make_params("wind.speed=0", "tether.initial_length=20")
    plant = Plant(params)
    rpm_low, rpm_up = hover_rpm_from_geometry()
    w = np.array([rpm_low, rpm_up, rpm_low, rpm_up]) * 2 * math.pi / 60
    x = initial_state(params, position=(0.0, 0.0, 3.0), rotor_speeds=w)
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = w
    c = 2.04e-8 * (60 / (2 * math.pi)) ** 2  # N m/(rad/s)^2 from the paper's N m/rpm^2
    expected = float(np.sum(c * w**3))
    assert abs(plant.diagnostics(x, u, 0.0)["rotor_power"] - expected) < 1e-9 * expected
