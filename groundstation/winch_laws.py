"""Winch generation and taut-tether reentry laws (paper section "Ground station control").

Sign conventions (the plant's, ``sim/winch.py``): drum angle lambda [rad], reel speed
v = r_w lambda' [m/s] (> 0 reels out), machine torque T [N m] (> 0 brakes reel-out), drum equation

    J lambda'' = F r_w - T - beta_f lambda'.

Both controllers map the measured tether force F [N] and reel speed v [m/s] to a torque command and
are meant to be called at ``winch_control.rate_hz`` with the command held in between; their only
state is a low-pass of the force fed forward by the speed controllers (:meth:`reset` on phase entry).

Generation: the quasi-steady optimal traction law T = k lambda'^2 with the corrected constant
k = 4 C_F r_w^3 (:func:`generation_constant`), inside a lower and an upper force limit (as
WinchControllers.jl: lower force limit / square-root speed law / upper force limit).

Reentry with taut tether: speed control on a negative reel-speed reference, inside the same limits.

How the limits work. A torque-driven drum turning at constant speed obeys F r_w = T + beta_f lambda'
exactly, whatever the kite or the tether does, so a force limit F_lim is held by the torque
F_lim r_w - beta_f lambda'. Each limit is the force controller

    T_hold(F_lim) = F_lim r_w - beta_f lambda' + K_f (F_lim - F)        (K_f = force_limit_gain)

whose steady state is F = F_lim exactly; K_f only speeds up the transients (the net drum torque is
(F - F_lim)(r_w + K_f)). The command is the speed law (or speed controller) clamped from below by
T_hold(F_min) and from above by T_hold(F_max), the upper limit having the last word. In steady state
this selects exactly as the three states of WinchControllers.jl (speed law for F_min <= F <= F_max, a
force controller at each limit), and it is continuous, so the hand-over between them is bumpless.

Which way the force moves: in the quasi-steady model F = C_F (v_w cos(theta) cos(phi) - v)^2 a faster
reel-out gives a lower force. To raise the force the winch must reel out slower, i.e. brake MORE
(larger T); to lower it, brake less. At a constant drum speed F = (T + beta_f lambda') / r_w: the
force follows the torque directly.

A lower force limit alone would reel in without bound on a slack tether (F ~ 0 while the limit keeps
braking), so both controllers also bound the reel-in speed: the torque is clamped from above by the
speed controller on v_floor = -max_reel_in_speed (the generation law scales the bound down by
F / min_force, so that a slack tether is not reeled in at all). Everything ends in
:func:`groundstation.low_force.limit_torque` (machine torque and power limits). docs/winch.md has the
derivations and the numbers.
"""

from __future__ import annotations

import math
from enum import IntEnum

from awe_core.params import Params, Winch, WinchControl
from awe_core.scalar import clip
from groundstation.low_force import limit_torque

# Low-pass time constant [s] of the force fed forward by the speed controllers (not in params.py).
# Fed forward raw and sampled at 100 Hz, the force cancels the tether's pull on the drum a sample late
# and leaves the tether-drone mode (13-18 rad/s at 200-100 m) undamped, even slightly excited;
# low-passed, the drum acts as the speed loop's damper at that mode, while the feedforward still
# removes the steady-state offset F r_w / k_s of a proportional speed loop (docs/winch.md).
FEEDFORWARD_TIME_CONSTANT = 0.2


class WinchLimit(IntEnum):
    """Which part of a winch law set the last torque command (for logs)."""

    NONE = 0  # the speed law (generation) or the speed controller (reentry)
    LOWER_FORCE = 1  # lower force limit (force controller on min_force)
    UPPER_FORCE = 2  # upper force limit (force controller on max_force)
    REEL_IN_SPEED = 3  # reel-in speed bound (speed controller on -max_reel_in_speed)
    DRIVE = 4  # machine torque or power limit


def traction_force_coefficient(params: Params) -> float:
    """Quasi-steady traction coefficient C_F [N s^2/m^2] of the generation law.

    F = C_F (v_w cos(theta) cos(phi) - v_r)^2 with C_F = 1/2 rho S C_L E^2 (1 + 1/E^2)^(3/2)
    = 1/2 rho S C_R (1 + E^2), C_R = sqrt(C_L^2 + C_D^2), E = C_L / C_D: rho = air density
    [kg/m^3], S = drone.wing_surface [m^2], C_L = winch_control.generation_lift_coeff [-],
    E = winch_control.generation_glide_ratio [-] (equivalent, tether drag included).
    """
    rho = params.environment.air_density
    surface = params.drone.wing_surface
    lift = params.winch_control.generation_lift_coeff
    glide = params.winch_control.generation_glide_ratio
    return 0.5 * rho * surface * lift * glide**2 * (1.0 + 1.0 / glide**2) ** 1.5


def generation_constant(params: Params) -> float:
    """Gain k [N m s^2] of the optimal traction law T = k lambda'^2 (lambda' in rad/s, T in N m).

    Quasi-steady massless kite: F = C_F (v_w cos(theta) cos(phi) - v_r)^2 (see
    :func:`traction_force_coefficient`). The traction power F v_r is maximal at
    v_r = v_w cos(theta) cos(phi) / 3, where the bracket equals 2 v_r, so F = 4 C_F v_r^2 whatever the
    wind and the tether angles. With v_r = r_w lambda' and T = F r_w at constant drum speed:

        T = 4 C_F r_w^3 lambda'^2,   k = 4 C_F r_w^3   [N s^2/m^2 * m^3 = N m s^2].

    The paper prints k = 2 rho S C_L r_w^2 E, whose unit is kg m = N s^2: k lambda'^2 would be a
    force, not a torque, and it misses one power of r_w and one of E. For large E the corrected gain
    is about 2 rho S C_L E^2 r_w^3 (the (1 + 1/E^2)^(3/2) factor is 1.024 at E = 8).
    """
    return 4.0 * traction_force_coefficient(params) * params.winch.radius**3


def optimal_operating_point(
    params: Params, wind_speed: float, elevation: float, azimuth: float = 0.0
) -> tuple[float, float, float]:
    """Quasi-steady optimum of the traction phase: reel-out speed [m/s], force [N], power [W].

    ``wind_speed`` [m/s] at the drone, ``elevation`` and ``azimuth`` [rad] of the tether (azimuth from
    the downwind direction). v_r* = v_w cos(theta) cos(phi) / 3, F* = 4 C_F v_r*^2,
    P* = F* v_r* = (4/27) C_F (v_w cos(theta) cos(phi))^3 (Loyd's pumping optimum).
    """
    c_f = traction_force_coefficient(params)
    effective = wind_speed * math.cos(elevation) * math.cos(azimuth)
    speed = max(effective, 0.0) / 3.0
    force = 4.0 * c_f * speed * speed
    return speed, force, force * speed


class _ForceLimitedWinch:
    """Shared pieces: force-limit torques, reel-in bound, force feedforward filter, drive limits."""

    def __init__(
        self, params: Params, max_reel_in_speed: float, feedforward_time_constant: float
    ) -> None:
        if not max_reel_in_speed >= 0.0:
            raise ValueError("max_reel_in_speed must be >= 0 (m/s)")
        if not feedforward_time_constant >= 0.0:
            raise ValueError("feedforward_time_constant must be >= 0 (s)")
        self.winch: Winch = params.winch
        self.config: WinchControl = params.winch_control
        self.max_reel_in_speed = max_reel_in_speed  # m/s
        self.feedforward_time_constant = feedforward_time_constant  # s
        self.limit = WinchLimit.NONE
        self.torque = 0.0  # N m, last command
        self.filtered_force: float | None = None  # N, force fed forward by the speed controllers

    def reset(self) -> None:
        """Re-initialise on phase entry: the force filter restarts from the next measurement."""
        self.limit = WinchLimit.NONE
        self.torque = 0.0
        self.filtered_force = None

    def _filter_force(self, tether_force: float) -> float:
        """One step (1 / rate_hz) of the first-order low-pass on the measured force [N].

        Backward Euler (stable for any time constant); starts at the first measurement after
        :meth:`reset` (bumpless). A time constant of 0 passes the measurement through.
        """
        if self.filtered_force is None:
            self.filtered_force = tether_force
        else:
            dt = 1.0 / self.config.rate_hz
            alpha = dt / (self.feedforward_time_constant + dt)
            self.filtered_force += alpha * (tether_force - self.filtered_force)
        return self.filtered_force

    def force_hold_torque(
        self, force_limit: float, tether_force: float, reel_speed: float
    ) -> float:
        """Torque [N m] of the force controller on ``force_limit`` [N] (steady state F = limit).

        F_lim r_w - beta_f lambda' + K_f (F_lim - F): the feedforward holds the limit at constant
        drum speed, the proportional term brakes more when F < F_lim and less when F > F_lim.
        """
        drum_speed = reel_speed / self.winch.radius
        return (
            force_limit * self.winch.radius
            - self.winch.friction * drum_speed
            + self.config.force_limit_gain * (force_limit - tether_force)
        )

    def speed_torque(
        self, speed_reference: float, force_feedforward: float, reel_speed: float
    ) -> float:
        """Torque [N m] of the speed controller on ``speed_reference`` [m/s].

        F_ff r_w - beta_f lambda' - k_s (v_ref - v), k_s = reentry_speed_gain [N m s/m], F_ff [N] the
        low-passed measured force: with F_ff = F the drum obeys (J / r_w) v' = -k_s (v - v_ref)
        (time constant J / (r_w k_s), 31 ms for the defaults) and settles at v_ref exactly.
        """
        drum_speed = reel_speed / self.winch.radius
        return (
            force_feedforward * self.winch.radius
            - self.winch.friction * drum_speed
            - self.config.reentry_speed_gain * (speed_reference - reel_speed)
        )

    def _limited(
        self,
        torque: float,
        tether_force: float,
        reel_speed: float,
        force_feedforward: float,
        max_reel_in_speed: float | None = None,
    ) -> float:
        """Apply lower force limit, reel-in bound, upper force limit, drive limits (in this order).

        ``max_reel_in_speed`` [m/s]: the reel-in bound of this call (default: the controller's).
        """
        if max_reel_in_speed is None:
            max_reel_in_speed = self.max_reel_in_speed
        limit = WinchLimit.NONE
        lower = self.force_hold_torque(self.config.min_force, tether_force, reel_speed)
        if lower > torque:
            torque, limit = lower, WinchLimit.LOWER_FORCE
        floor = self.speed_torque(-max_reel_in_speed, force_feedforward, reel_speed)
        if floor < torque:
            torque, limit = floor, WinchLimit.REEL_IN_SPEED
        upper = self.force_hold_torque(self.config.max_force, tether_force, reel_speed)
        if upper < torque:
            torque, limit = upper, WinchLimit.UPPER_FORCE
        drum_speed = reel_speed / self.winch.radius
        limited = limit_torque(torque, drum_speed, self.winch)
        if limited != torque:
            limit = WinchLimit.DRIVE
        self.limit = limit
        self.torque = limited
        return limited


class GenerationController(_ForceLimitedWinch):
    """Traction phase: T = k lambda'^2 inside the force limits; torque [N m], > 0 brakes reel-out.

    Speed law: T_law = k lambda'^2 - beta_f lambda' for lambda' > 0 (so that the total braking torque
    on the drum, machine plus bearing friction, is k lambda'^2 and the equilibrium is exactly
    F = 4 C_F v_r^2), and 0 for lambda' <= 0, so that the tether pays out from rest. Around it: the
    lower force limit (brake more when F < min_force), the reel-in bound (never reel in faster than
    ``max_reel_in_speed`` [m/s], default winch_control.generation_max_reel_in_speed = 0: when
    min_force cannot be held the winch stops instead of reeling in; a bound > 0 is scaled down
    by F / min_force so that a slack tether is never reeled in, :meth:`reel_in_bound`), the upper
    force limit (brake less when F > max_force), then the machine's torque and power limits.
    ``feedforward_time_constant`` [s] filters the force fed forward by the reel-in bound.
    """

    def __init__(
        self,
        params: Params,
        *,
        max_reel_in_speed: float | None = None,
        feedforward_time_constant: float = FEEDFORWARD_TIME_CONSTANT,
    ) -> None:
        if max_reel_in_speed is None:
            max_reel_in_speed = params.winch_control.generation_max_reel_in_speed
        super().__init__(params, max_reel_in_speed, feedforward_time_constant)
        self.gain = generation_constant(params)  # N m s^2

    def law_torque(self, reel_speed: float) -> float:
        """Speed-law torque [N m] for the reel speed [m/s], before any limit."""
        drum_speed = reel_speed / self.winch.radius
        if drum_speed <= 0.0:
            return 0.0
        return max(self.gain * drum_speed * drum_speed - self.winch.friction * drum_speed, 0.0)

    def reel_in_bound(self, tether_force: float) -> float:
        """Fastest reel-in [m/s] allowed at this tether force [N]: max_reel_in_speed scaled by
        F / min_force (at most 1). A slack tether (F ~ 0, e.g. handed over from the low-force
        law, or a drone that lost its pull) is never reeled in: the drum would snatch it taut
        against the drone when it comes back. Under load the full bound holds min_force."""
        if self.config.min_force <= 0.0:
            return self.max_reel_in_speed
        share = clip(tether_force / self.config.min_force, 0.0, 1.0)
        return self.max_reel_in_speed * share

    def update(self, tether_force: float, reel_speed: float) -> float:
        """Torque command [N m] for the measured tether force [N] and reel speed [m/s]."""
        feedforward = self._filter_force(tether_force)
        return self._limited(
            self.law_torque(reel_speed),
            tether_force,
            reel_speed,
            feedforward,
            self.reel_in_bound(tether_force),
        )


def reentry_speed_reference(params: Params) -> float:
    """Reel-speed reference [m/s] of the taut-tether reentry for the configured strategy:
    winch_control.rotation_reentry_speed, winch_control.climb_descend_reentry_speed, else
    winch_control.reentry_speed (paper: each strategy's reference "has to be suitably
    calibrated").

    The strategy is configuration shared by every component, read once here; the winch set-point
    record carries no speed reference (docs/winch.md)."""
    wc = params.winch_control
    if params.supervisor.strategy == "climb-descend":
        return wc.climb_descend_reentry_speed
    if params.supervisor.strategy == "rotation":
        return wc.rotation_reentry_speed
    return wc.reentry_speed


class ReentryController(_ForceLimitedWinch):
    """Taut-tether reentry: speed control on L'_ref < 0 inside the force limits; torque [N m].

    The paper's law T = -k_reentry (L'_ref - L') (k_reentry = reentry_speed_gain [N m s/m]) brakes
    when the tether reels in slower than L'_ref. Alone it settles at L' = L'_ref + F r_w / k_reentry
    (0.8 m/s short of -3 m/s at 200 N); with ``force_feedforward`` (default) the low-passed measured
    force and the friction are fed forward (:meth:`speed_torque`) and it settles at L'_ref
    (``speed_reference`` [m/s], default :func:`reentry_speed_reference`). The upper force limit makes
    the winch reel in slower, or pay out, rather than let the force exceed max_force; the lower force
    limit reels in faster to keep min_force, but never faster than ``max_reel_in_speed`` [m/s]
    (default 2 |L'_ref|). A tether that stays slack is the supervisor's business (low-force
    controller).
    """

    def __init__(
        self,
        params: Params,
        *,
        speed_reference: float | None = None,
        max_reel_in_speed: float | None = None,
        force_feedforward: bool = True,
        feedforward_time_constant: float = FEEDFORWARD_TIME_CONSTANT,
    ) -> None:
        reference = reentry_speed_reference(params) if speed_reference is None else speed_reference
        if max_reel_in_speed is None:
            max_reel_in_speed = 2.0 * abs(reference)
        super().__init__(params, max_reel_in_speed, feedforward_time_constant)
        self.speed_reference = reference  # m/s
        self.force_feedforward = force_feedforward

    def update(self, tether_force: float, reel_speed: float) -> float:
        """Torque command [N m] for the measured tether force [N] and reel speed [m/s]."""
        feedforward = self._filter_force(tether_force)
        if self.force_feedforward:
            torque = self.speed_torque(self.speed_reference, feedforward, reel_speed)
        else:
            torque = -self.config.reentry_speed_gain * (self.speed_reference - reel_speed)
        return self._limited(torque, tether_force, reel_speed, feedforward)
