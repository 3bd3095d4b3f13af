"""Low-force winch law with its reel-in bound (groundstation/low_force.py, docs/winch.md).

The oracle is a synthetic drum with a slack tether, integrated here: J lambda'' = -T - beta lambda'
(RK4, 2 ms; the controller sampled at low_force.rate_hz with its command held; the drive's torque
and power clamps re-implemented). The drone is a point moving at a given radial speed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from awe_core.params import Params, load_params
from groundstation.low_force import LowForceController

DT = 2e-3  # s, integration step of the drum (the speed loop's time constant is 0.17 s)


def drive(command: float, drum_speed: float, max_torque: float, max_power: float) -> float:
    """The drive's clamps, written again here: |T| <= T_max and |T w| <= P_max."""
    limit = max_torque
    if abs(drum_speed) * limit > max_power:
        limit = max_power / abs(drum_speed)
    return -limit if command < -limit else limit if command > limit else command


def fly(
    params: Params,
    start_distance: float,
    start_length: float,
    radial_speed,
    duration: float,
    max_length: float = math.inf,
) -> dict[str, np.ndarray]:
    """Drone on the x axis at distance d(t) (d' = radial_speed(t) [m/s]), slack tether, drum from rest.

    Returns the controller's sample times [s], tether length L [m], distance d [m], reel speed
    L' [m/s] and torque command [N m] at each sample."""
    controller = LowForceController(params.low_force, params.winch, max_length)
    w = params.winch
    period = 1.0 / params.low_force.rate_hz
    steps_per_sample = round(period / DT)
    lam, omega, d, t = 0.0, 0.0, start_distance, 0.0
    out: dict[str, list[float]] = {k: [] for k in ("t", "L", "d", "v", "torque")}
    for _ in range(round(duration / period)):
        length, reel = start_length + w.radius * lam, w.radius * omega
        torque = controller.update(length, reel, (d, 0.0, 0.0), (radial_speed(t), 0.0, 0.0))
        for key, value in zip(out, (t, length, d, reel, torque), strict=True):
            out[key].append(value)

        def accel(om: float, torque: float = torque) -> float:
            return (-drive(torque, om, w.max_torque, w.max_power) - w.friction * om) / w.inertia

        for _ in range(steps_per_sample):  # RK4 on (lambda, omega)
            a1 = accel(omega)
            a2 = accel(omega + 0.5 * DT * a1)
            a3 = accel(omega + 0.5 * DT * a2)
            a4 = accel(omega + DT * a3)
            lam += DT / 6.0 * (omega + 2 * (omega + 0.5 * DT * a1) + 2 * (omega + 0.5 * DT * a2))
            lam += DT / 6.0 * (omega + DT * a3)
            omega += DT / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            d += radial_speed(t) * DT
            t += DT
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.fixture
def params() -> Params:
    return load_params()


def test_slack_is_taken_up_at_the_bound_without_overshoot(params: Params) -> None:
    """The climb-descend landing glide's start: 115 m of slack, drone still. The drum reaches the
    bound and never exceeds it, then stops at L = d + Delta L without reeling past it."""
    bound = params.low_force.max_reel_in_speed
    extra = params.low_force.extra_length
    run = fly(params, 166.0, 166.0 + extra + 115.0, lambda _t: 0.0, 25.0)
    assert -run["v"].min() <= bound * (1.0 + 1e-3)
    assert -run["v"].min() >= 0.99 * bound  # the bound is what limits the reel-in
    slack = run["L"] - run["d"]
    assert slack.min() >= extra - 0.01  # no reeling past L_ref: the tether does not snap taut
    assert abs(slack[-1] - extra) < 0.01 and abs(run["v"][-1]) < 0.01


def test_a_drone_slower_than_the_bound_is_followed_to_l_ref(params: Params) -> None:
    """Drone flying inwards at 60 % of the bound, 20 m of extra slack: the law takes the slack up
    and then holds L = d + Delta L while the drone keeps coming in."""
    bound = params.low_force.max_reel_in_speed
    extra = params.low_force.extra_length
    inward = -0.6 * bound
    run = fly(params, 250.0, 250.0 + extra + 20.0, lambda _t: inward, 15.0)
    assert -run["v"].min() <= bound * (1.0 + 1e-3)
    late = run["t"] > 10.0
    assert np.abs(run["L"][late] - run["d"][late] - extra).max() < 0.01
    assert np.abs(run["v"][late] - inward).max() < 0.01


def test_a_drone_faster_than_the_bound_piles_up_slack_at_the_bound(params: Params) -> None:
    """Drone flying inwards 2 m/s faster than the bound for 10 s, then stopping: the winch reels in
    at the bound (the slack grows by about 2 m/s) and takes the slack up once the drone stops.

    The bound is 10 m/s here: there the spin-up stays inside the drive's power limit
    (k_d v^2 / r_w = 4.7 kW < 5 kW), so the speed loop's lag is its first-order one."""
    bound = 10.0
    params = dataclasses.replace(
        params, low_force=dataclasses.replace(params.low_force, max_reel_in_speed=bound)
    )
    extra = params.low_force.extra_length
    run = fly(params, 300.0, 300.0 + extra, lambda t: -(bound + 2.0) if t < 10.0 else 0.0, 30.0)
    assert -run["v"].min() <= bound * (1.0 + 1e-3)
    slack = run["L"] - run["d"]
    at_stop = np.searchsorted(run["t"], 10.0)
    # at least the 2 m/s excess for 10 s; at most that plus the speed loop's spin-up lag from rest
    # (first order, time constant 1 / (2 zeta w_n)) at the bound
    lag = bound / (2.0 * params.low_force.damping_ratio * params.low_force.natural_frequency)
    assert 2.0 * 10.0 <= slack[at_stop] - extra <= 2.0 * 10.0 + lag
    assert abs(slack[-1] - extra) < 0.01


def test_the_bound_engages_without_a_torque_step(params: Params) -> None:
    """The torque is continuous where the speed command meets the bound: states just either side
    of it give torques that differ by no more than k_p times the length difference."""
    controller = LowForceController(params.low_force, params.winch)
    bound = params.low_force.max_reel_in_speed
    extra = params.low_force.extra_length
    for radial, reel in ((0.0, -bound), (-3.0, -0.5 * bound), (2.0, 0.0)):
        # the length error at which d' + (k_p / k_d) e = -bound
        error = (-bound - radial) * controller.kd / controller.kp
        d = 100.0
        torques = [
            controller.update(d + extra - error + side, reel, (d, 0.0, 0.0), (radial, 0.0, 0.0))
            for side in (-1e-6, 1e-6)
        ]
        assert abs(torques[1] - torques[0]) <= controller.kp * 2e-6 * (1.0 + 1e-6)


def test_inside_the_bound_it_is_the_papers_pd_and_reel_out_is_not_bounded(params: Params) -> None:
    """Inside the bound the torque is the PD T = -(k_p e + k_d e') - beta lambda' exactly; a
    taut, pulling tether (L < d) is paid out at whatever speed the law asks for."""
    w = params.winch
    controller = LowForceController(params.low_force, w)
    extra = params.low_force.extra_length
    wn, zeta = params.low_force.natural_frequency, params.low_force.damping_ratio
    kp, kd = w.inertia / w.radius * wn**2, w.inertia / w.radius * 2 * zeta * wn
    for length, reel, radial in ((103.0, 0.0, 0.0), (104.0, -2.0, -1.5), (90.0, 15.0, 20.0)):
        d = 100.0
        error, error_rate = d + extra - length, radial - reel
        pd = -(kp * error + kd * error_rate) - w.friction * reel / w.radius
        torque = controller.update(length, reel, (d, 0.0, 0.0), (radial, 0.0, 0.0))
        limit = min(w.max_torque, w.max_power * w.radius / abs(reel)) if reel else w.max_torque
        expected = max(-limit, min(limit, pd))
        assert torque == pytest.approx(expected, rel=1e-12)
    # a much lower bound does not change an unsaturated command
    low = LowForceController(dataclasses.replace(params.low_force, max_reel_in_speed=1.0), w)
    assert low.speed_command(90.0, (100.0, 0.0, 0.0), (20.0, 0.0, 0.0)) == pytest.approx(
        20.0 + kp / kd * (100.0 + extra - 90.0)
    )
    assert math.isclose(low.speed_command(200.0, (100.0, 0.0, 0.0), (0.0, 0.0, 0.0)), -1.0)


def test_paying_out_after_a_receding_drone_stops_at_the_tethers_end(params: Params) -> None:
    """A drone blown away at 15 m/s, 160 m before the tether's end: the drum follows it, then
    brakes so that the length stops at the end, its reel-out speed within the closed-form bound
    sqrt(2 a (L_max - L)) plus the speed loop's lag (time constant 0.17 s at deceleration a),
    where more than 1 m is left (at the end the bound's slope is infinite: 6 cm of overshoot).
    Without the bound the drum runs past the end at full speed."""
    a, end = params.low_force.end_deceleration, 460.0
    assert a == 1.0
    out = fly(params, 297.0, 300.0, lambda t: 15.0, 25.0, max_length=end)
    assert out["v"].max() > 14.0  # it followed the drone first
    assert out["L"].max() <= end + 0.1 and abs(out["v"][-1]) < 0.1
    room = end - out["L"]
    far = room > 1.0
    bound = np.sqrt(2.0 * a * np.maximum(room, 0.0))
    assert np.all(out["v"][far] <= bound[far] + a * 0.17 + 0.05)
    free = fly(params, 297.0, 300.0, lambda t: 15.0, 25.0)
    assert free["L"].max() > end + 100.0
