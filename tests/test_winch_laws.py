"""Winch generation and taut-tether reentry laws (groundstation/winch_laws.py, docs/winch.md).

The oracles are independent of the code under test: the traction coefficient is recomputed from
C_R (1 + E^2), the quasi-steady "kite" and the drum J lambda'' = F r - T - beta lambda' are integrated
here (RK4, dt = 1 ms, the controller sampled at winch_control.rate_hz with the command held), and the
expected operating points are closed-form solutions of those two equations.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from awe_core.params import Params, load_params
from groundstation.winch_laws import (
    GenerationController,
    ReentryController,
    WinchLimit,
    generation_constant,
    optimal_operating_point,
    traction_force_coefficient,
)

DT = 1e-3  # s, integration step of the drum
ELEVATION = math.radians(25.0)
WIND = 7.0  # m/s

ForceModel = Callable[[float, float], float]  # (t [s], reel speed [m/s]) -> tether force [N]


def hand_c_f(params: Params) -> float:
    """C_F = 1/2 rho S C_R (1 + E^2), C_R = sqrt(C_L^2 + C_D^2), C_D = C_L / E (other form)."""
    rho = params.environment.air_density
    s = params.drone.wing_surface
    c_l = params.winch_control.generation_lift_coeff
    e = params.winch_control.generation_glide_ratio
    c_r = math.hypot(c_l, c_l / e)
    return 0.5 * rho * s * c_r * (1.0 + e * e)


def kite(c_f: float, wind: float = WIND, elevation: float = ELEVATION, azimuth: float = 0.0):
    """Quasi-steady massless kite: F = C_F (v_w cos(theta) cos(phi) - v)^2, zero once v exceeds it."""
    effective = wind * math.cos(elevation) * math.cos(azimuth)

    def force(_t: float, v: float) -> float:
        return c_f * (effective - v) ** 2 if v < effective else 0.0

    return force


@dataclass
class Run:
    t: np.ndarray  # s, sample times of the controller
    speed: np.ndarray  # m/s, reel speed at the samples
    force: np.ndarray  # N, tether force at the samples
    torque: np.ndarray  # N m, commands
    limit: np.ndarray  # WinchLimit of each command

    def tail(self, seconds: float) -> slice:
        return slice(int(np.searchsorted(self.t, self.t[-1] - seconds)), None)


def drive(torque: float, drum_speed: float, params: Params) -> float:
    """The machine: |T| <= T_max and |T w| <= P_max (written here, not imported)."""
    limit = params.winch.max_torque
    if drum_speed != 0.0:
        limit = min(limit, params.winch.max_power / abs(drum_speed))
    return min(max(torque, -limit), limit)


def simulate(
    controller: GenerationController | ReentryController,
    force: ForceModel,
    params: Params,
    t_end: float,
    v0: float = 0.0,
) -> Run:
    r, j, beta = params.winch.radius, params.winch.inertia, params.winch.friction
    hold = round(1.0 / (params.winch_control.rate_hz * DT))
    w, t = v0 / r, 0.0
    rows = []

    def accel(time: float, w_: float, command: float) -> float:
        return (force(time, r * w_) * r - drive(command, w_, params) - beta * w_) / j

    for _ in range(round(t_end * params.winch_control.rate_hz)):
        f = force(t, r * w)
        command = controller.update(f, r * w)
        rows.append((t, r * w, f, command, int(controller.limit)))
        for _ in range(hold):
            k1 = accel(t, w, command)
            k2 = accel(t + DT / 2, w + DT / 2 * k1, command)
            k3 = accel(t + DT / 2, w + DT / 2 * k2, command)
            k4 = accel(t + DT, w + DT * k3, command)
            w += DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += DT
    a = np.array(rows)
    return Run(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4].astype(int))


def assert_within_drive_limits(run: Run, params: Params) -> None:
    drum = np.abs(run.speed) / params.winch.radius
    assert np.all(np.abs(run.torque) <= params.winch.max_torque * (1 + 1e-12))
    assert np.all(np.abs(run.torque) * drum <= params.winch.max_power * (1 + 1e-9))


# ------------------------------------------------------------------------------------------------
# (a) the constant


def test_constant_by_hand_for_the_defaults():
    params = load_params()
    c_f = hand_c_f(params)
    # 1/2 * 1.225 * 0.21 * sqrt(1.8^2 + 0.225^2) * 65 = 15.166 N s^2/m^2
    assert math.isclose(c_f, 15.16624, rel_tol=1e-6)
    assert math.isclose(traction_force_coefficient(params), c_f, rel_tol=1e-12)
    k = 4.0 * c_f * 0.159**3  # N m s^2
    assert math.isclose(k, 0.243854, rel_tol=1e-5)
    assert math.isclose(generation_constant(params), k, rel_tol=1e-12)
    # The paper's printed constant 2 rho S C_L r_w^2 E (a force gain, N s^2) is a different number.
    paper = 2 * 1.225 * 0.21 * 1.8 * 0.159**2 * 8.0
    assert abs(paper - k) / k > 0.2


@pytest.mark.parametrize(
    "overrides",
    [
        ["environment.air_density=1.0", "winch.radius=0.2"],
        ["winch_control.generation_lift_coeff=1.0", "winch_control.generation_glide_ratio=5"],
        ["drone.wing_surface=0.5", "winch_control.generation_glide_ratio=20"],
    ],
)
def test_constant_by_hand_for_other_parameters(overrides):
    params = load_params(overrides=overrides)
    assert math.isclose(
        generation_constant(params), 4 * hand_c_f(params) * params.winch.radius**3, rel_tol=1e-12
    )


def test_optimum_by_brute_force():
    params = load_params()
    c_f = hand_c_f(params)
    effective = WIND * math.cos(ELEVATION)
    v = np.linspace(0.0, effective, 200001)
    power = c_f * (effective - v) ** 2 * v
    i = int(np.argmax(power))
    speed, force, p = optimal_operating_point(params, WIND, ELEVATION)
    assert math.isclose(speed, v[i], abs_tol=1e-4)
    assert math.isclose(p, power[i], rel_tol=1e-8)
    assert math.isclose(force, c_f * (effective - v[i]) ** 2, rel_tol=1e-4)
    # the defaults: v_r* = 2.115 m/s, F* = 271.3 N, P* = 573.7 W
    assert math.isclose(speed, 2.11472, rel_tol=1e-5)
    assert math.isclose(force, 271.296, rel_tol=1e-5)
    assert math.isclose(p, 573.714, rel_tol=1e-5)


def test_law_is_quadratic_in_drum_speed_and_zero_when_not_reeling_out():
    params = load_params(overrides=["winch.friction=0"])
    ctl = GenerationController(params)
    k = 4 * hand_c_f(params) * 0.159**3
    for v in (0.5, 1.0, 2.0, 3.0):
        assert math.isclose(ctl.law_torque(v), k * (v / 0.159) ** 2, rel_tol=1e-12)
    assert ctl.law_torque(0.0) == 0.0
    assert ctl.law_torque(-1.0) == 0.0
    # between the limits the command is the law itself
    v = 2.0
    f = 4 * hand_c_f(params) * v * v  # the force that goes with it, inside [150, 1100] N
    assert ctl.update(f, v) == ctl.law_torque(v)
    assert ctl.limit == WinchLimit.NONE


def test_signs_of_the_force_limits():
    """Force too low: brake more (reel out slower). Force too high: brake less."""
    params = load_params()
    ctl = GenerationController(params)
    # lower limit: below F_min the command never brakes less than F_min r (the law would, at 1 m/s)
    assert ctl.law_torque(1.0) < 150.0 * 0.159
    assert ctl.update(50.0, 1.0) > ctl.law_torque(1.0)
    assert ctl.limit == WinchLimit.LOWER_FORCE
    # upper limit: above F_max the command never brakes more than F_max r (the law would, at 5 m/s)
    assert ctl.law_torque(5.0) > 1100.0 * 0.159
    assert ctl.update(1500.0, 5.0) < ctl.law_torque(5.0)
    assert ctl.limit == WinchLimit.UPPER_FORCE
    # and the more the force leaves its limit, the more the torque corrects
    assert ctl.update(40.0, 1.0) > ctl.update(50.0, 1.0)
    assert ctl.update(1600.0, 5.0) < ctl.update(1500.0, 5.0)
    ctl.reset()
    assert ctl.limit == WinchLimit.NONE and ctl.torque == 0.0


# ------------------------------------------------------------------------------------------------
# (b) closed loop with the quasi-steady kite


@pytest.mark.parametrize(
    ("wind", "elevation_deg", "azimuth_deg"),
    [(7.0, 25.0, 0.0), (5.0, 10.0, 0.0), (10.0, 40.0, 20.0)],
)
def test_generation_settles_at_the_loyd_optimum(wind, elevation_deg, azimuth_deg):
    params = load_params()
    c_f = hand_c_f(params)
    theta, phi = math.radians(elevation_deg), math.radians(azimuth_deg)
    run = simulate(GenerationController(params), kite(c_f, wind, theta, phi), params, 4.0)
    effective = wind * math.cos(theta) * math.cos(phi)
    v_opt = effective / 3.0
    tail = run.tail(1.0)
    v, f = run.speed[tail], run.force[tail]
    # Bearing friction: the law subtracts beta lambda' so the total braking is k lambda'^2 and the
    # equilibrium is exact; had it not, beta lambda' = 0.13 N m against 43 N m would move v by < 0.2 %.
    assert np.all(np.abs(v / v_opt - 1) < 0.02)
    assert np.all(np.abs(f / (4 * c_f * v_opt**2) - 1) < 0.02)
    assert np.all(np.abs(f * v / ((4 / 27) * c_f * effective**3) - 1) < 0.03)
    # much tighter in fact, and steady long before the end (the loop's time constant is ~20 ms)
    assert abs(v[-1] / v_opt - 1) < 1e-3
    i = int(np.searchsorted(run.t, 0.5))
    assert abs(run.speed[i] / v_opt - 1) < 0.01
    assert np.all(run.limit[tail] == WinchLimit.NONE)
    assert_within_drive_limits(run, params)


def test_generation_follows_a_wind_change_without_measuring_it():
    params = load_params()
    c_f = hand_c_f(params)
    slow, fast = kite(c_f, 6.0), kite(c_f, 9.0)

    def gusty(t: float, v: float) -> float:
        return slow(t, v) if t < 2.0 else fast(t, v)

    run = simulate(GenerationController(params), gusty, params, 4.0)
    assert math.isclose(run.speed[run.tail(0.5)][0], 9.0 * math.cos(ELEVATION) / 3, rel_tol=1e-3)
    before = run.speed[int(np.searchsorted(run.t, 1.99))]
    assert math.isclose(before, 6.0 * math.cos(ELEVATION) / 3, rel_tol=1e-3)


# ------------------------------------------------------------------------------------------------
# (c) the force limits


def law_equilibrium_speed(factor: float, effective_wind: float) -> float:
    """Speed law T = 4 C_F r^3 lambda'^2 against a kite of factor * C_F (friction compensated):
    factor C_F (v_e - v)^2 = 4 C_F v^2, so v = sqrt(factor) v_e / (sqrt(factor) + 2)."""
    return math.sqrt(factor) * effective_wind / (math.sqrt(factor) + 2.0)


@pytest.mark.parametrize(
    ("factor", "wind", "overrides"),
    [
        # the defaults: the law reaches F_max at v = sqrt(F_max / (4 C_F)) = 4.26 m/s and the drive
        # can hold F_max up to P_max / F_max = 4.55 m/s; this kite holds F_max at 4.40 m/s
        (4.0, 8.658 / math.cos(ELEVATION), []),
        # a drive without a power limit to speak of: F_max held at 5.96 m/s, 6.6 kW
        (3.0, 12.0, ["winch.max_power=20000"]),
    ],
)
def test_strong_kite_is_held_at_max_force(factor, wind, overrides):
    params = load_params(overrides=overrides)
    c_f = factor * hand_c_f(params)
    f_max = params.winch_control.max_force
    effective = wind * math.cos(ELEVATION)
    law_speed = law_equilibrium_speed(factor, effective)
    assert 4 * hand_c_f(params) * law_speed**2 > 1.03 * f_max  # the law alone would exceed F_max
    run = simulate(GenerationController(params), kite(c_f, wind), params, 4.0)
    tail = run.tail(2.0)
    # Steady state: at constant drum speed F r = T + beta lambda' exactly and the upper force
    # controller's torque is F_max r - beta lambda' + K_f (F_max - F), so F = F_max up to the
    # integration error; bound the overshoot at 0.1 %.
    assert np.all(run.force[tail] <= f_max * 1.001)
    assert np.all(run.force[tail] >= f_max * 0.999)
    expected_speed = effective - math.sqrt(f_max / c_f)  # the kite at F_max
    assert np.all(np.abs(run.speed[tail] / expected_speed - 1) < 0.005)
    assert np.all(run.limit[tail] == WinchLimit.UPPER_FORCE)
    # The kite at rest pulls C_F v_e^2 (4.5 and 5.4 kN): the transient is over within 0.3 s.
    assert run.force[0] > 2.0 * f_max
    after = run.t >= 0.3
    assert np.all(run.force[after] <= f_max * 1.01)
    assert_within_drive_limits(run, params)


def test_power_limit_takes_over_from_the_force_limit_and_the_force_drops():
    """Defaults, 3 C_F at 12 m/s: holding F_max would need 6.6 kW. The drive brakes less, the
    winch runs faster and the kite pulls less: F v = P_max with F < F_max."""
    params = load_params()
    c_f = 3.0 * hand_c_f(params)
    run = simulate(GenerationController(params), kite(c_f, 12.0), params, 3.0)
    tail = run.tail(1.0)
    v, f = run.speed[tail], run.force[tail]
    assert np.all(f < params.winch_control.max_force)
    assert np.all(run.limit[tail] == WinchLimit.DRIVE)
    # the drum equation at constant speed: F v = P_max + beta (v / r)^2
    p_drive = params.winch.max_power + params.winch.friction * (v / params.winch.radius) ** 2
    assert np.allclose(f * v, p_drive, rtol=1e-6)
    assert np.all(run.force[run.t >= 0.3] <= params.winch_control.max_force)
    assert_within_drive_limits(run, params)


def test_force_limit_during_a_gust():
    params = load_params()
    c_f = hand_c_f(params)
    calm, gust = kite(c_f, 7.0), kite(c_f, 16.0)  # the law alone would give 1.42 kN at 16 m/s

    def wind(t: float, v: float) -> float:
        return gust(t, v) if 2.0 <= t < 4.0 else calm(t, v)

    run = simulate(GenerationController(params), wind, params, 6.0)
    f_max = params.winch_control.max_force
    # the quasi-steady kite jumps to 2.3 kN when the gust hits; 0.3 s later the force is below
    # F_max (here the power limit governs: holding F_max at 16 m/s would take 6.6 kW)
    in_gust = (run.t > 2.3) & (run.t < 4.0)
    assert np.all(run.force[in_gust] <= f_max * 1.001)
    assert math.isclose(run.speed[-1], 7.0 * math.cos(ELEVATION) / 3, rel_tol=1e-3)
    assert_within_drive_limits(run, params)


@pytest.mark.parametrize("min_force", [150.0, 120.0])
def test_weak_kite_is_held_at_min_force_while_paying_out(min_force):
    params = load_params(overrides=[f"winch_control.min_force={min_force}"])
    c_f = 0.3 * hand_c_f(params)
    law_speed = law_equilibrium_speed(0.3, WIND * math.cos(ELEVATION))
    assert 4 * hand_c_f(params) * law_speed**2 < 113.0  # the law alone would settle at 112.9 N
    run = simulate(GenerationController(params), kite(c_f), params, 5.0)
    tail = run.tail(2.0)
    assert np.all(np.abs(run.force[tail] / min_force - 1) < 1e-3)
    expected_speed = WIND * math.cos(ELEVATION) - math.sqrt(min_force / c_f)
    assert expected_speed > 0
    assert np.all(np.abs(run.speed[tail] / expected_speed - 1) < 0.005)
    assert np.all(run.limit[tail] == WinchLimit.LOWER_FORCE)
    assert_within_drive_limits(run, params)


def test_generation_reel_in_bound_comes_from_the_parameters():
    assert GenerationController(load_params()).max_reel_in_speed == 0.0
    params = load_params(overrides=["winch_control.generation_max_reel_in_speed=2.5"])
    assert GenerationController(params).max_reel_in_speed == 2.5


def test_weak_kite_reels_in_to_keep_min_force():
    params = load_params(overrides=["winch_control.min_force=100"])
    c_f = 0.1 * hand_c_f(params)  # at rest the kite pulls only 61 N
    run = simulate(GenerationController(params, max_reel_in_speed=3.0), kite(c_f), params, 5.0)
    tail = run.tail(2.0)
    expected_speed = WIND * math.cos(ELEVATION) - math.sqrt(100.0 / c_f)  # -1.78 m/s
    assert np.all(np.abs(run.speed[tail] - expected_speed) < 0.005)
    assert np.all(np.abs(run.force[tail] / 100.0 - 1) < 1e-3)


def test_very_weak_kite_reels_in_no_faster_than_the_force_scaled_bound():
    params = load_params()
    bound, f_min = 3.0, params.winch_control.min_force
    c_f = 0.1 * hand_c_f(params)  # even at -3 m/s the kite pulls only C_F (6.34 + 3)^2 = 132 N
    run = simulate(GenerationController(params, max_reel_in_speed=bound), kite(c_f), params, 5.0)
    tail = run.tail(2.0)
    # the bound is 3 m/s * F / min_force: the drum settles where v = -3 c_f (u - v)^2 / F_min
    u = WIND * math.cos(ELEVATION)
    a = bound * c_f / f_min  # a v^2 + (1 - 2 a u) v + a u^2 = 0, the root with v in (-3, 0)
    v_star = ((2 * a * u - 1) + math.sqrt((1 - 2 * a * u) ** 2 - 4 * a * a * u * u)) / (2 * a)
    assert -bound < v_star < -2.0  # -2.23 m/s
    assert np.all(np.abs(run.speed[tail] - v_star) < 0.01)
    assert np.all(run.force[tail] < f_min)
    assert np.all(run.limit[tail] == WinchLimit.REEL_IN_SPEED)
    # Either the force is at least min_force or the winch does not pay out.
    ok = (run.force >= f_min * 0.999) | (run.speed <= 1e-3)
    assert np.all(ok[run.t > 1.0])


def test_very_weak_kite_stops_the_winch_when_reel_in_is_not_allowed():
    params = load_params()
    c_f = 0.1 * hand_c_f(params)
    run = simulate(GenerationController(params, max_reel_in_speed=0.0), kite(c_f), params, 5.0)
    tail = run.tail(2.0)
    assert np.all(np.abs(run.speed[tail]) < 1e-3)
    assert np.allclose(run.force[tail], c_f * (WIND * math.cos(ELEVATION)) ** 2, rtol=1e-3)


def test_slack_tether_is_not_reeled_in_even_with_a_reel_in_bound():
    """A slack tether (handed over from low force) must not be snatched taut by the drum."""
    params = load_params()
    controller = GenerationController(params, max_reel_in_speed=3.0)
    assert controller.reel_in_bound(0.0) == 0.0
    assert controller.reel_in_bound(params.winch_control.min_force) == 3.0
    run = simulate(controller, lambda _t, _v: 0.0, params, 3.0, v0=1.0)
    assert np.all(run.speed >= -0.01)
    assert abs(run.speed[-1]) < 0.01


# ------------------------------------------------------------------------------------------------
# (d) reentry


def test_reentry_settles_at_the_reference_under_a_constant_pull():
    params = load_params()
    run = simulate(ReentryController(params), lambda _t, _v: 200.0, params, 2.0, v0=-0.0)
    ref = params.winch_control.reentry_speed
    assert np.all(np.abs(run.speed[run.tail(1.0)] / ref - 1) < 0.01)
    assert np.all(run.limit[run.tail(1.0)] == WinchLimit.NONE)
    # first order with time constant J / (r k) = 31 ms: within 1 % of the reference after 0.2 s
    assert abs(run.speed[int(np.searchsorted(run.t, 0.2))] / ref - 1) < 0.01
    assert_within_drive_limits(run, params)


def test_paper_reentry_law_has_the_offset_f_r_over_k():
    params = load_params()
    ctl = ReentryController(params, force_feedforward=False)
    run = simulate(ctl, lambda _t, _v: 200.0, params, 2.0)
    # J lambda'' = F r - k (v - v_ref) - beta v / r = 0
    r, k, beta = 0.159, params.winch_control.reentry_speed_gain, params.winch.friction
    expected = (200.0 * r + k * params.winch_control.reentry_speed) / (k + beta / r)
    assert math.isclose(expected, -2.2, abs_tol=0.01)
    assert math.isclose(run.speed[-1], expected, rel_tol=1e-3)


def test_reentry_yields_to_a_pull_beyond_max_force():
    params = load_params()
    run = simulate(ReentryController(params), lambda _t, _v: 1300.0, params, 1.0, v0=-3.0)
    ref = params.winch_control.reentry_speed
    f_max, r = params.winch_control.max_force, params.winch.radius
    # never brakes harder than what holds max_force; a constant pull above it pays the tether out
    assert np.all(run.torque <= f_max * r + 1e-9)
    assert np.all(run.speed[1:] > ref)
    assert run.speed[-1] > 0.0
    # the upper force limit, until the power limit takes over as the pay-out speeds up
    assert np.all(np.isin(run.limit[1:], [WinchLimit.UPPER_FORCE, WinchLimit.DRIVE]))
    assert run.limit[1] == WinchLimit.UPPER_FORCE


def test_reentry_reels_in_slower_to_keep_max_force():
    params = load_params()
    # a pull that grows with the reel-in speed: 1600 N at -3 m/s
    run = simulate(ReentryController(params), lambda _t, v: 1000.0 - 200.0 * v, params, 3.0)
    tail = run.tail(1.0)
    assert np.all(np.abs(run.force[tail] / params.winch_control.max_force - 1) < 1e-3)
    assert np.all(np.abs(run.speed[tail] - (-0.5)) < 0.005)  # 1000 - 200 v = 1100
    assert_within_drive_limits(run, params)


def test_reentry_reels_in_faster_to_keep_min_force_up_to_the_bound():
    params = load_params()
    ref = params.winch_control.reentry_speed
    run = simulate(ReentryController(params), lambda _t, v: 60.0 - 20.0 * v, params, 3.0, v0=ref)
    tail = run.tail(1.0)
    assert np.all(np.abs(run.force[tail] / params.winch_control.min_force - 1) < 1e-3)
    assert np.all(np.abs(run.speed[tail] - (-4.5)) < 0.005)  # 60 - 20 v = 150
    run = simulate(ReentryController(params), lambda _t, v: 20.0 - 10.0 * v, params, 3.0, v0=ref)
    assert np.all(np.abs(run.speed[run.tail(1.0)] - 2 * ref) < 0.01)  # bound 2 |L'_ref|


# ------------------------------------------------------------------------------------------------
# elastic tether and a point-mass drone (the limits and laws must not rely on a rigid tether)


def simulate_elastic(
    controller: GenerationController | ReentryController,
    pull: Callable[[float], float],
    params: Params,
    length: float,
    t_end: float,
    v0: float,
    f0: float,
) -> Run:
    """Drum - linear elastic tether (slack below zero strain) - point mass m = drone.mass pulled
    radially by ``pull(u)`` [N] (u its radial speed). Tether stiffness F_break / (eps_max L)."""
    r, j, beta = params.winch.radius, params.winch.inertia, params.winch.friction
    m, ea = params.drone.mass, params.tether.breaking_force / params.tether.max_elongation
    hold = round(1.0 / (params.winch_control.rate_hz * DT))

    def tension(x: float, tether: float) -> float:
        return max(ea * (x - tether) / tether, 0.0)

    def deriv(s: tuple[float, ...], command: float) -> tuple[float, ...]:
        x, u, tether, w = s
        f = tension(x, tether)
        return (u, (pull(u) - f) / m, r * w, (f * r - drive(command, w, params) - beta * w) / j)

    s = (length * (1 + f0 / ea), v0, length, v0 / r)
    rows = []
    for i in range(round(t_end * params.winch_control.rate_hz)):
        f = tension(s[0], s[2])
        command = controller.update(f, r * s[3])
        rows.append((i * hold * DT, r * s[3], f, command, int(controller.limit)))
        for _ in range(hold):
            k1 = deriv(s, command)
            k2 = deriv(tuple(a + DT / 2 * b for a, b in zip(s, k1, strict=True)), command)
            k3 = deriv(tuple(a + DT / 2 * b for a, b in zip(s, k2, strict=True)), command)
            k4 = deriv(tuple(a + DT * b for a, b in zip(s, k3, strict=True)), command)
            s = tuple(
                a + DT / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
            )
    a = np.array(rows)
    return Run(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4].astype(int))


@pytest.mark.parametrize("length", [100.0, 200.0])
def test_generation_with_an_elastic_tether(length):
    params = load_params()
    c_f = hand_c_f(params)
    effective = WIND * math.cos(ELEVATION)

    def kite_on_mass(u: float) -> float:
        return c_f * (effective - u) ** 2 if u < effective else 0.0

    ctl = GenerationController(params)
    run = simulate_elastic(ctl, kite_on_mass, params, length, 4.0, 0.0, 300.0)
    tail = run.tail(1.0)
    # the drone moves out (1 + strain) times faster than the tether reels out: 0.2 % at 271 N
    assert np.all(np.abs(run.speed[tail] / (effective / 3) - 1) < 0.005)
    assert np.all(np.abs(run.force[tail] / (4 * c_f * (effective / 3) ** 2) - 1) < 0.01)
    strong = 4.0 * c_f
    effective = 8.658

    def strong_kite(u: float) -> float:
        return strong * (effective - u) ** 2 if u < effective else 0.0

    # At a force limit the drum torque does not depend on the drum speed, so the tether-drum mode
    # (10 rad/s at 200 m) is damped only through the drone: it rings, lightly damped, after the
    # start-up (kite at rest: 4.5 kN). Bound: within 1 % after 1 s, decaying, mean at F_max.
    ctl = GenerationController(params)
    run = simulate_elastic(ctl, strong_kite, params, length, 4.0, 0.0, 300.0)
    f_max = params.winch_control.max_force
    assert np.all(run.force[run.t >= 1.0] <= 1.01 * f_max)
    second = (run.t >= 1.0) & (run.t < 2.0)
    fourth = run.t >= 3.0
    assert np.ptp(run.force[fourth]) < 0.5 * np.ptp(run.force[second])
    assert abs(np.mean(run.force[fourth]) / f_max - 1) < 2e-3
    assert np.all(run.limit[fourth] == WinchLimit.UPPER_FORCE)


def test_reentry_feedforward_is_low_passed_to_keep_the_tether_mode_damped():
    """Worst case: constant pull at the far end (no aerodynamic damping), 100 m of tether (mode at
    18.5 rad/s), kicked by a 100 N initial stretch. Raw feedforward leaves it ringing; low-passed it
    decays, and the paper's proportional law (no feedforward) decays but misses the reference."""
    params = load_params()
    ref = params.winch_control.reentry_speed

    def ring(ctl: ReentryController) -> tuple[float, float]:
        run = simulate_elastic(ctl, lambda _u: 200.0, params, 100.0, 4.0, ref, 300.0)
        tail = run.tail(0.5)
        return float(np.ptp(run.force[tail])), float(np.mean(run.speed[tail]))

    ptp, speed = ring(ReentryController(params))
    assert ptp < 1.0 and abs(speed - ref) < 0.01
    ptp, speed = ring(ReentryController(params, feedforward_time_constant=0.0))
    assert ptp > 20.0 and abs(speed - ref) < 0.02
    ptp, speed = ring(ReentryController(params, force_feedforward=False))
    assert ptp < 1.0 and abs(speed - (ref + 200.0 * 0.159 / 40.0)) < 0.01


# ------------------------------------------------------------------------------------------------
# (e) machine limits


def test_power_limit_binds_and_holds():
    params = load_params(overrides=["winch.max_power=400"])  # the optimum needs 574 W
    c_f = hand_c_f(params)
    run = simulate(GenerationController(params), kite(c_f), params, 4.0)
    assert_within_drive_limits(run, params)
    tail = run.tail(1.0)
    power = run.torque[tail] * run.speed[tail] / params.winch.radius
    assert np.all(np.abs(power / 400.0 - 1) < 1e-3)
    assert np.all(run.limit[tail] == WinchLimit.DRIVE)
    # the drive cannot brake enough: the winch runs faster than the optimum
    assert np.all(run.speed[tail] > WIND * math.cos(ELEVATION) / 3)


def test_torque_limit_binds_and_holds():
    params = load_params(overrides=["winch.max_torque=30"])  # the optimum needs 43 N m
    run = simulate(GenerationController(params), kite(hand_c_f(params)), params, 4.0)
    assert_within_drive_limits(run, params)
    assert np.allclose(run.torque[run.tail(1.0)], 30.0)


@given(
    force=st.floats(-500.0, 20000.0),
    speed=st.floats(-40.0, 40.0),
    max_torque=st.floats(1.0, 1000.0),
    max_power=st.floats(10.0, 20000.0),
    reentry=st.booleans(),
)
def test_commands_always_within_torque_and_power_limits(
    force, speed, max_torque, max_power, reentry
):
    params = load_params(
        overrides=[f"winch.max_torque={max_torque}", f"winch.max_power={max_power}"]
    )
    ctl = ReentryController(params) if reentry else GenerationController(params)
    torque = ctl.update(force, speed)
    assert abs(torque) <= params.winch.max_torque * (1 + 1e-12)
    assert abs(torque * speed / params.winch.radius) <= params.winch.max_power * (1 + 1e-9)
