"""Injected plant faults (sim/wind.py, sim/plant.py, docs/model.md): the 1-cosine gust against its
closed form, and the tether break (no force on the drone or the drum from then on, a free drum
under the drive's limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.plant import DRUM_SPEED, N_INPUT, N_STATE, WINCH_TORQUE, D, Plant, initial_state
from sim.simulator import PLANT_COLUMNS, Simulator
from sim.wind import gust_speed
from tests.conftest import make_params

A, T0, T = 5.0, 20.0, 8.0  # m/s, s, s


def one_minus_cosine(t: float) -> float:
    """The brief's closed form, written out independently: A/2 (1 - cos(2 pi (t - t0)/T))."""
    if T0 <= t <= T0 + T:
        return A / 2 * (1 - math.cos(2 * math.pi * (t - T0) / T))
    return 0.0


def test_gust_follows_the_one_minus_cosine_and_is_zero_outside():
    times = np.linspace(T0 - 5.0, T0 + T + 5.0, 2001)
    values = np.array([gust_speed(t, A, T0, T) for t in times])
    expected = np.array([one_minus_cosine(t) for t in times])
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-12)
    assert gust_speed(T0 + T / 2, A, T0, T) == pytest.approx(A, abs=1e-12)  # peak at the middle
    assert values.max() == pytest.approx(A, abs=1e-12)
    assert gust_speed(T0 - 1e-9, A, T0, T) == 0.0 and gust_speed(T0 + T + 1e-9, A, T0, T) == 0.0
    # continuous: near either end the gust is as small as the closed form's second-order start
    eps = 1e-3
    assert gust_speed(T0 + eps, A, T0, T) < A * (math.pi * eps / T) ** 2 * 1.001
    assert gust_speed(T0 + T - eps, A, T0, T) < A * (math.pi * eps / T) ** 2 * 1.001
    assert np.max(np.abs(np.diff(values))) < A * math.pi * (times[1] - times[0]) / T * 1.001
    # no gust without a start time, and a negative amplitude is a lull
    assert gust_speed(T0 + T / 2, A, -1.0, T) == 0.0
    assert gust_speed(T0 + T / 2, -A, T0, T) == pytest.approx(-A)


def test_the_plant_and_the_anemometer_see_the_gust_along_x():
    params = make_params(
        f"faults.gust_amplitude={A}", f"faults.gust_start={T0}", f"faults.gust_duration={T}"
    )
    plant = Plant(params)
    x = initial_state(params, position=(50.0, 10.0, 40.0))
    for t in (0.0, T0 + 0.3 * T, T0 + T / 2, T0 + T + 1.0):
        d = plant.diagnostics(x, np.zeros(N_INPUT), t)
        assert d["wind_x"] == pytest.approx(7.0 + one_minus_cosine(t), abs=1e-12)
        assert d["wind_y"] == 0.0 and d["wind_z"] == 0.0
    sim = Simulator(params)
    sim.advance(round((T0 + T / 2) / sim.plant.dt))
    assert sim.anemometer().wind_speed == pytest.approx(7.0 + A, abs=1e-9)


def test_the_wind_before_the_run_is_the_frozen_turbulence_downwind_of_the_mast():
    """The mast's readings before t = 0 (the gust estimate's history): at the mission's instants
    of the gust window, oldest first. Oracle, Taylor's frozen turbulence: the mast at -tau sees
    the air that is U tau downwind of it at t = 0, read from the plant's own wind at the drone
    there."""
    params = make_params("wind.turbulence_intensity=0.15")
    sim = Simulator(params)
    history = sim.anemometer_history(params.supervisor.gust_window)
    assert [r.time_usec for r in history] == [-40_000 * n for n in range(1500, 0, -1)]
    plant, h = Plant(params), params.wind.reference_height
    for reading in history[::100]:
        tau = -reading.time_usec * 1e-6
        at = initial_state(params, position=(params.wind.speed * tau, 0.0, h))
        d = plant.diagnostics(at, np.zeros(N_INPUT), 0.0)
        assert reading.wind_speed == pytest.approx(math.hypot(d["wind_x"], d["wind_y"]), abs=1e-9)
    assert np.std([r.wind_speed for r in history]) > 0.1  # turbulent, not the mean alone
    steady = Simulator(make_params()).anemometer_history(2.0)
    assert len(steady) == 50 and all(r.wind_speed == 7.0 for r in steady)


def taut_state(params):
    """Hovering attitude 60 m downwind at 20 m, tether 1 m short of the distance, drum reeling
    out at 2 m/s."""
    x = initial_state(params, position=(60.0, 0.0, 20.0), tether_length=62.0)
    x[DRUM_SPEED] = 2.0 / params.winch.radius
    return x


def test_a_broken_tether_pulls_neither_drone_nor_drum():
    t_break = 10.0
    params = make_params(f"faults.tether_break_time={t_break}")
    plant = Plant(params)
    free = Plant(make_params("tether.enabled=false"))  # the same drone without a tether
    x = taut_state(params)
    u = np.zeros(N_INPUT)
    u[WINCH_TORQUE] = 50.0
    dx_before, d_before = plant.derivative(x, u, t_break - 1e-6)
    assert d_before[D["tether_force"]] > 500.0 and d_before[D["tether_intact"]] == 1.0
    assert d_before[D["tether_cd"]] > 0.0
    dx_after, d_after = plant.derivative(x, u, t_break)
    dx_free, _ = free.derivative(x, u, t_break)
    assert d_after[D["tether_force"]] == 0.0 and d_after[D["tether_intact"]] == 0.0
    assert d_after[D["tether_cd"]] == 0.0  # the line falls away: no tether drag either
    # the drone moves as if it had never had a tether (drum states aside)
    np.testing.assert_array_equal(dx_after[:17], dx_free[:17])
    # the drum: J lambda'' = -T - beta lambda' (no tether force)
    w, J, beta = x[DRUM_SPEED], params.winch.inertia, params.winch.friction
    assert dx_after[DRUM_SPEED] == pytest.approx((-50.0 - beta * w) / J, rel=1e-12)
    assert dx_before[DRUM_SPEED] > dx_after[DRUM_SPEED]
    # the tether length is still the drum's, and the geometry is still logged
    assert d_after[D["tether_length"]] == pytest.approx(62.0)
    assert d_after[D["distance"]] == d_before[D["distance"]] > 62.0


def test_a_free_drum_is_spun_by_the_machine_within_the_drive_limits():
    params = make_params("faults.tether_break_time=0")
    plant = Plant(params)
    x = taut_state(params)
    x[DRUM_SPEED] = 0.0
    u = np.zeros(N_INPUT)
    u[WINCH_TORQUE] = -1000.0  # far beyond the drive: it drives the drum towards reel-out
    x = plant.step(x, u, 0.0, 5000)  # 5 s
    d = plant.diagnostics(x, u, 5.0)
    w = x[DRUM_SPEED]
    assert d["tether_force"] == 0.0
    assert abs(d["winch_torque"]) <= params.winch.max_torque + 1e-9
    assert abs(d["winch_power"]) <= params.winch.max_power * (1 + 1e-9)
    assert d["winch_torque"] == pytest.approx(-params.winch.max_power / w, rel=1e-9)
    # closed form: torque-limited up to w1 = P / T_max, then J w' = P / w - beta w, i.e.
    # (w^2)' = 2 (P - beta w^2) / J: w^2 = P/beta + (w1^2 - P/beta) exp(-2 beta (t - t1) / J)
    P, T_max, J, beta = (
        params.winch.max_power,
        params.winch.max_torque,
        params.winch.inertia,
        params.winch.friction,
    )
    w1 = P / T_max
    t1 = -J / beta * math.log(1 - beta * w1 / T_max)  # J w' = T_max - beta w from rest
    w_expected = math.sqrt(P / beta + (w1**2 - P / beta) * math.exp(-2 * beta * (5.0 - t1) / J))
    assert w == pytest.approx(w_expected, rel=1e-4)


def test_the_break_is_in_the_plant_log():
    params = make_params("faults.tether_break_time=0.5")
    sim = Simulator(params, taut_state(params))
    col = PLANT_COLUMNS.index("tether_intact")
    assert sim.log_row()[col] == 1.0
    sim.advance(600)
    assert sim.log_row()[col] == 0.0
    assert sim.truth().values[N_STATE + D["tether_intact"]] == 0.0
