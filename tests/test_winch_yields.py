"""The winch yields before the tether does, in every winch mode (issue 8; docs/winch.md, "Force
limits"; docs/reliability.md).

A drone that pulls harder than the tether can hold: a quasi-steady kite F = a C_F (u - v)^2 on a
point mass (drone.mass) at the end of an elastic tether (stiffness F_break / (eps_max L), slack
below zero strain). It starts in equilibrium at 300 N at the mode's reel speed; then a 1-cosine
gust of 8 m/s along the wind raises u by 8 cos(25 deg) over 4 s, so that the drone held still
would pull 2.1 kN (a = 1) or 5.4 kN (a = 4), more than the tether's 1.6 kN. The drum is the plant's
(J lambda'' = F r_w - T - beta_f lambda') with the drive's torque and power limits written out
here; the winch station runs at winch_control.rate_hz with its command held. In every mode the
tether force must stay below tether.breaking_force, and the drive limits must hold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from awe_core.params import Params, load_params
from groundstation.supervisor import WinchMode
from groundstation.winch_laws import traction_force_coefficient
from groundstation.winch_station import WinchMeasurement, WinchStation

DT = 2e-3  # s, integration step (the fastest mode, drum-tether, is ~20 rad/s)
LENGTH = 200.0  # m, tether length at the start
ELEVATION = math.radians(25.0)


def drive(torque: float, drum_speed: float, params: Params) -> float:
    """The machine: |T| <= T_max and |T w| <= P_max."""
    limit = params.winch.max_torque
    if drum_speed != 0.0:
        limit = min(limit, params.winch.max_power / abs(drum_speed))
    return min(max(torque, -limit), limit)


START_FORCE = 300.0  # N


def rk4_step(deriv, t: float, s: tuple[float, ...], command: float) -> tuple[float, ...]:
    """One classical RK4 step of DT with the command held."""

    def shifted(k, h):
        return tuple(a + h * b for a, b in zip(s, k, strict=True))

    k1 = deriv(t, s, command)
    k2 = deriv(t + DT / 2, shifted(k1, DT / 2), command)
    k3 = deriv(t + DT / 2, shifted(k2, DT / 2), command)
    k4 = deriv(t + DT, shifted(k3, DT), command)
    return tuple(
        a + DT / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
    )


GUST = 8.0  # m/s


def fly(mode: WinchMode, kite_factor: float, gust: float, v0: float, t_end: float = 10.0):
    """Forces [N], commands [N m] and drum speeds [rad/s] at the controller's samples."""
    params = load_params()
    r, j, beta = params.winch.radius, params.winch.inertia, params.winch.friction
    m = params.drone.mass
    ea = params.tether.breaking_force / params.tether.max_elongation
    c_f = kite_factor * traction_force_coefficient(params)
    still = v0 + math.sqrt(START_FORCE / c_f)  # effective wind of the equilibrium at v0

    def pull(t: float, u: float) -> float:
        g = 0.5 * gust * (1 - math.cos(2 * math.pi * (t - 1.0) / 8.0)) if 1.0 <= t <= 9.0 else 0.0
        effective = still + g * math.cos(ELEVATION)
        return c_f * (effective - u) ** 2 if u < effective else 0.0

    def tension(x: float, tether: float) -> float:
        return max(ea * (x - tether) / tether, 0.0)

    def deriv(t, s, command):
        x, u, tether, w = s
        f = tension(x, tether)
        return (u, (pull(t, u) - f) / m, r * w, (f * r - drive(command, w, params) - beta * w) / j)

    station = WinchStation(params)
    station.set_mode(mode)
    # start in equilibrium with the kite at reel speed v0 (drone and drum at v0)
    f0 = pull(0.0, v0)
    s = (LENGTH * (1 + f0 / ea), v0, LENGTH, v0 / r)
    hold = round(1.0 / (params.winch_control.rate_hz * DT))
    t, rows = 0.0, []
    while t < t_end:
        f = tension(s[0], s[2])
        p = (s[0] * math.cos(ELEVATION), 0.0, s[0] * math.sin(ELEVATION))
        v = (s[1] * math.cos(ELEVATION), 0.0, s[1] * math.sin(ELEVATION))
        command = station.update(WinchMeasurement(s[2], r * s[3], f, p, v))
        rows.append((f, drive(command, s[3], params), s[3]))
        for _ in range(hold):
            s = rk4_step(deriv, t, s, command)
            t += DT
    return params, np.array(rows)


#: (mode, reel speed at the start [m/s]): the mode's own operating point.
MODES = [
    (WinchMode.GENERATION, 2.1),
    (WinchMode.REENTRY_SPEED, -0.7),
    (WinchMode.LOW_FORCE, 2.0),
    (WinchMode.BRAKE, 0.0),
]


@pytest.mark.parametrize(("mode", "v0"), MODES, ids=[m.name for m, _ in MODES])
@pytest.mark.parametrize("kite_factor", [1.0, 4.0])
def test_a_gust_beyond_the_tether_strength_is_yielded_in_every_mode(mode, v0, kite_factor):
    params, run = fly(mode, kite_factor, GUST, v0)
    # the drone, held at its starting reel speed at the gust's peak, would break the tether
    c_f = kite_factor * traction_force_coefficient(params)
    held = c_f * (math.sqrt(START_FORCE / c_f) + GUST * math.cos(ELEVATION)) ** 2
    assert held > params.tether.breaking_force
    force, torque, drum = run[:, 0], run[:, 1], run[:, 2]
    assert force.max() < params.tether.breaking_force, f"{mode.name}: {force.max():.0f} N"
    assert np.all(np.abs(torque) <= params.winch.max_torque * (1 + 1e-12))
    assert np.all(np.abs(torque * drum) <= params.winch.max_power * (1 + 1e-9))
