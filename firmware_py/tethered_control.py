"""Taut-tether flight controller (paper section "Taut-tether flight controller").

Keeps the upper wing along the tether (phi_L = theta_L = 0 on the taut-tether Euler set) and turns
the drone about the tether so that the velocity angle nu tracks the reference nu_ref towards the
current target point, each with the tethered-attitude pole (5 rad/s):
    phi_L' = -k phi_L,   theta_L' = -k theta_L,   nu' = k (nu_ref - nu).
The Euler rates become body rates through the kinematics of the set (attitude.tether_body_rates),
plus the rotation rate of the tether frame itself (the drone moves over the sphere).

The heading is where the steering happens: the nose leads the air-relative velocity by the
side-slip whose lateral-wing force gives nu' = k (nu_ref - nu) and carries the weight's share
across the path (design model in :meth:`TetheredController.sideslip_for`), limited below the
lateral wings' stall; psi_L tracks that heading with the pole plus the heading's own rate.
tethered.pitch_offset pitches the body nose-up against the tether (angle of attack), and a speed
floor (tethered.min_airspeed) lets the rotors push when the drone is slow (docs/control.md).

Velocity angle (paper): nu = atan2(v . L_W, v . L_N), 0 towards the zenith, +pi/2 towards local west.
Reference towards a target (azimuth phi_t, elevation theta_t) from (phi, theta):
    nu_ref = atan2(-(phi_t - phi) cos(theta), theta_t - theta).
The paper prints -(theta_t - theta) in the second argument, the sign of a colatitude convention;
with elevation it would point away from the target (docs/control.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import dot3, tether_euler_from_rows, tether_frame, tether_frame_rows
from awe_core.params import Params
from awe_core.scalar import clip
from firmware_py.attitude import tether_body_rates, wrap_angle
from firmware_py.gains import Gains
from firmware_py.reference_rate import ReferenceRate
from firmware_py.vehicle_state import VehicleState, angle_of_attack

Array = NDArray[np.float64]


#: Largest nose-down pitch against the tether [rad] the angle-of-attack limit may ask for (the
#: bound of tethered.pitch_offset).
MAX_NOSE_DOWN = 0.5


def velocity_angle(velocity: Sequence[float], L: Sequence[Sequence[float]]) -> float:
    """nu [rad] of a velocity in F, with L = tether_frame(...) (rows L_T, L_N, L_W; arrays or
    plain floats)."""
    return math.atan2(float(dot3(velocity, L[2])), float(dot3(velocity, L[1])))


def velocity_angle_reference(
    azimuth: float, elevation: float, target_azimuth: float, target_elevation: float
) -> float:
    """nu_ref [rad] pointing from (azimuth, elevation) towards the target on the sphere (the
    azimuth difference is wrapped to [-pi, pi): behind the ground station the short way round)."""
    return math.atan2(
        -wrap_angle(target_azimuth - azimuth) * math.cos(elevation), target_elevation - elevation
    )


class Pattern(IntEnum):
    """Target-point pattern of taut-tether flight (FLY_TETHERED_PATTERN p2). Append-only."""

    FIGURE_EIGHT = 0  # switching side targets (traction; climb-descend reentry higher up)
    ROTATION = 1  # a target running ahead of the drone in azimuth: round the ground station


@dataclass(frozen=True, slots=True)
class TetheredPattern:
    """What taut-tether flight aims at: ``pattern``, target ``elevation`` [rad], ``azimuth`` [rad]
    (figure of eight: the side targets' |azimuth|; rotation: the target's lead ahead of the drone
    in azimuth), ``switch_azimuth`` [rad] and ``loops`` (figure of eight only)."""

    pattern: Pattern
    elevation: float
    azimuth: float
    switch_azimuth: float = 0.0
    loops: float = 0.0  # figure of eight: +1 down-loops, -1 up-loops, 0 tethered.loops

    @staticmethod
    def traction(params: Params) -> TetheredPattern:
        """The traction figure of eight of params.tethered."""
        t = params.tethered
        return TetheredPattern(
            Pattern.FIGURE_EIGHT, t.target_elevation, t.target_azimuth, t.switch_azimuth
        )


class RotationPlanner:
    """A target at ``elevation`` that runs ``lead`` [rad] ahead of the drone in azimuth, in the
    direction the drone flies when the pattern starts: the drone circles the ground station
    (rotation reentry: downwind, across, upwind behind the ground station and back)."""

    def __init__(self, elevation: float, lead: float) -> None:
        self.target_elevation = elevation
        self.lead = abs(lead)
        self.direction = 1.0  # +1: towards increasing azimuth
        self.turning = 0.0  # never a forced loop
        self.figures = 0
        self.swept = 0.0  # azimuth swept since the start [rad] (signed along direction)
        self._last_azimuth: float | None = None

    def reset(self, azimuth: float, nu: float) -> None:
        # nu = -pi/2 flies towards +azimuth (velocity along -L_W, L_W local west)
        self.direction = 1.0 if math.sin(nu) < 0.0 else -1.0
        self.swept = 0.0
        self._last_azimuth = azimuth

    def target(
        self, azimuth: float, elevation: float = math.inf, height: float = math.inf
    ) -> tuple[float, float]:
        if self._last_azimuth is not None:
            self.swept += self.direction * wrap_angle(azimuth - self._last_azimuth)
        self._last_azimuth = azimuth
        return wrap_angle(azimuth + self.direction * self.lead), self.target_elevation


class FigureEightPlanner:
    """Switching target points: aim at the opposite side once |azimuth| passes the switch
    azimuth, and turn there downwards (down-loops) or upwards (up-loops).

    A down-loop dives: a half turn at the lateral wings' smallest radius r_min drops the drone by
    about 2 r_min (docs/control.md). So the switch also waits until the drone has climbed to
    within tethered.switch_elevation_margin of the target elevation, and a down-loop is flown
    only with at least tethered.down_loop_min_height [m] below the drone; otherwise the loop
    turns upwards. Past the target azimuth the switch happens whatever the elevation.
    """

    def __init__(self, params: Params, pattern: TetheredPattern | None = None) -> None:
        t = params.tethered
        pattern = TetheredPattern.traction(params) if pattern is None else pattern
        self.target_azimuth = pattern.azimuth
        self.target_elevation = pattern.elevation
        self.switch_azimuth = pattern.switch_azimuth
        self.elevation_margin = t.switch_elevation_margin
        self.down_min_height = t.down_loop_min_height
        self.down = 1.0 if t.loops == "down" else -1.0
        if pattern.loops != 0.0:
            self.down = math.copysign(1.0, pattern.loops)
        self.side = 1.0  # +1: aiming at positive azimuth
        self.turning = 0.0  # forced turn direction of nu during a loop (0: none)
        self.figures = 0  # completed half figures (side switches)
        self.armed = False

    def reset(self, azimuth: float, nu: float) -> None:
        self.side = 1.0 if math.sin(nu) < 0.0 else -1.0  # keep going the way it flies
        self.turning = 0.0
        # no switch before the drone has once been inside the switch azimuths
        self.armed = abs(azimuth) < self.switch_azimuth

    def target(
        self, azimuth: float, elevation: float = math.inf, height: float = math.inf
    ) -> tuple[float, float]:
        """Target (azimuth, elevation) [rad] for the drone at ``azimuth``, ``elevation`` [rad]
        and ``height`` [m] above the ground station."""
        if not self.armed:
            self.armed = abs(azimuth) < self.switch_azimuth
            if not self.armed:  # head back towards the middle first
                self.side = -math.copysign(1.0, azimuth)
            return self.side * self.target_azimuth, self.target_elevation
        outward = self.side * azimuth
        high_enough = elevation >= self.target_elevation - self.elevation_margin
        if (outward > self.switch_azimuth and high_enough) or outward > self.target_azimuth:
            down = self.down
            if down > 0 and height < self.down_min_height:
                down = -1.0  # too low to dive through a down-loop: turn upwards
            self.turning = -self.side * down
            self.side = -self.side
            self.figures += 1
        return self.side * self.target_azimuth, self.target_elevation


class TetheredOutput(NamedTuple):
    thrust: float
    rate_ref: Array
    angles: Array  # (phi_L, theta_L, psi_L)
    nu: float
    nu_ref: float
    target: tuple[float, float]


class TetheredController:
    def __init__(self, params: Params, gains: Gains) -> None:
        self.params = params
        self.k = gains.tethered_attitude
        self.speed_gain = gains.hover_speed
        self.max_turn_rate = params.tethered.max_turn_rate
        self.max_sideslip = params.tethered.max_sideslip
        self.lead_gain = params.tethered.lead_gain
        self.pitch_offset = params.tethered.pitch_offset
        self.max_alpha = params.tethered.max_alpha
        self.pattern = TetheredPattern.traction(params)
        self.planner: FigureEightPlanner | RotationPlanner = FigureEightPlanner(params)
        # the heading reference's own rate, for the turn's feed-forward
        self.heading_rate = ReferenceRate(
            1.0 / params.control.rate_hz, 1.0 / gains.rates, self.max_turn_rate
        )

    def pitch_for(self, state: VehicleState, L: Array) -> float:
        """Pitch of the body against the tether [rad, nose-up > 0]: tethered.pitch_offset,
        lowered as far as needed to keep the angle of attack at tethered.max_alpha.

        Pitching the nose up by d about y_B adds d to the angle of attack, so the angle of a
        body with its nose in the tangent plane is alpha_0 = alpha - asin(z_B . L_T), which the
        pitch does not change (to first order: the (phi_L, theta_L) tilt also turns the nose
        about x_B a little): d = min(pitch_offset, max_alpha - alpha_0) has no loop of its own
        (the attitude loop follows it). Without it, a slow climb of the figure (a radial inflow
        large against the speed along the path) flew at 15-30 deg, past the stall."""
        vx, _, vz = state.air_velocity.tolist()
        return self._pitch(vx, vz, state.H[2].tolist(), L[0].tolist())

    def _pitch(self, vx: float, vz: float, nose: list[float], tether: list[float]) -> float:
        """:meth:`pitch_for` on plain floats: air velocity (x_B, z_B) [m/s], z_B and L_T in F."""
        alpha = angle_of_attack(vx, vz)
        nx, ny, nz = nose
        lt0, lt1, lt2 = tether
        nose_up = math.asin(clip(nx * lt0 + ny * lt1 + nz * lt2, -1.0, 1.0))
        limit = self.max_alpha - (alpha - nose_up)
        return max(-MAX_NOSE_DOWN, min(self.pitch_offset, limit))

    def tilt_reference(self, psi_l: float, d: float) -> tuple[float, float]:
        """(phi_L, theta_L) references [rad] of a body pitched nose-up by ``d`` [rad] about its
        own y_B against the tether, at heading psi_L.

        phi_L and theta_L tilt x_B towards L_N and L_W, fixed in the tether frame; a pitch of the
        body (which sets the angle of attack whatever the heading) is a tilt of x_B away from the
        nose, so it appears in both, depending on psi_L. With x_B = cos(d) L_T - sin(d) n, n the
        nose direction in the tangent plane (nu_n = pi/2 - psi_L):
            phi_L = atan2(sin(d) sin(psi_L), cos(d)),   theta_L = -asin(sin(d) cos(psi_L)).
        """
        if d == 0.0:
            return 0.0, 0.0
        s = math.sin(d)
        return math.atan2(s * math.sin(psi_l), math.cos(d)), -math.asin(s * math.cos(psi_l))

    def sideslip_for(
        self, nu_error: float, nu: float, elevation: float, airspeed: float, speed: float
    ) -> float:
        """Lead of the nose over the air velocity [rad] (the side-slip magnitude, positive
        towards increasing nu) for a velocity-angle error [rad].

        Design model on the sphere (x_B along the tether, so lift and tether are radial and only
        the lateral wings' side force F_S and gravity act across the path):
            m V nu' = F_S + m g cos(theta) sin(nu),   F_S = q S c_S,beta * lead
        Asking nu' = k (nu_ref - nu) (tethered-attitude pole) gives the side force, and through
        the design slope c_S,beta (tethered.design_side_force_slope) the lead.
        """
        g = self.params.environment.gravity
        m = self.params.drone.mass
        q_s = (
            0.5 * self.params.environment.air_density * airspeed * airspeed
        ) * self.params.drone.wing_surface
        force = m * (speed * self.k * nu_error - g * math.cos(elevation) * math.sin(nu))
        slope = self.params.tethered.design_side_force_slope
        lead = self.lead_gain * force / max(q_s * slope, 1e-6)
        return clip(lead, -self.max_sideslip, self.max_sideslip)

    def set_pattern(self, pattern: TetheredPattern, state: VehicleState | None = None) -> None:
        """Aim at ``pattern`` from now on (with ``state``: the planner starts from it at once,
        otherwise at the next :meth:`reset`). The attitude loops are not re-initialised, so a
        change in flight is bumpless."""
        self.pattern = pattern
        if pattern.pattern == Pattern.ROTATION:
            self.planner = RotationPlanner(pattern.elevation, pattern.azimuth)
        else:
            self.planner = FigureEightPlanner(self.params, pattern)
        if state is not None:
            self._reset_planner(state)

    def reset(self, state: VehicleState) -> None:
        self.heading_rate.reset()
        self._reset_planner(state)

    def _reset_planner(self, state: VehicleState) -> None:
        p = state.position
        azimuth = math.atan2(p[1], p[0])
        elevation = math.atan2(p[2], math.hypot(p[0], p[1]))
        self.planner.reset(
            azimuth, velocity_angle(state.velocity, tether_frame(elevation, azimuth))
        )

    def update(self, state: VehicleState) -> TetheredOutput:
        # on plain floats (this runs every flight-software step; numpy costs ~1 us a call)
        x, y, z = state.position.tolist()
        vx, vy, vz = v = state.velocity.tolist()
        H = state.H.tolist()  # rows x_B, y_B, z_B in F
        horizontal = math.hypot(x, y)
        azimuth = math.atan2(y, x)
        elevation = math.atan2(z, horizontal)
        L = tether_frame_rows(elevation, azimuth)
        nu = velocity_angle(v, L)
        target = self.planner.target(azimuth, elevation, z)
        nu_ref = velocity_angle_reference(azimuth, elevation, *target)
        err = wrap_angle(nu_ref - nu)
        turning = self.planner.turning
        if turning != 0.0:
            if abs(err) < math.pi / 2 and err * turning >= 0.0:
                self.planner.turning = 0.0  # the loop is done: back to shortest turns
            elif err * turning < 0.0:
                err += turning * 2.0 * math.pi  # go round the long way: downwards
        phi_l, theta_l, psi_l = angles = tether_euler_from_rows(H, L)
        k = self.k
        # The nose leads the air-relative velocity by the side-slip whose side force turns the
        # velocity at nu' = k (nu_ref - nu) and carries the weight's share across the path;
        # limited below the lateral wings' stall. nu = pi/2 - psi_L for a drone aligned with the
        # tether, so the nose heading is the air velocity's angle plus the lead.
        bx, by, bz = state.air_velocity.tolist()
        air = [H[0][i] * bx + H[1][i] * by + H[2][i] * bz for i in range(3)]  # H^T: in F
        nu_air = velocity_angle(air, L)
        airspeed = math.sqrt(bx * bx + by * by + bz * bz)
        lead = self.sideslip_for(err, nu, elevation, airspeed, math.sqrt(dot3(v, v)))
        psi_ref = math.pi / 2 - (nu_air + lead)
        # heading rate: the reference's own rate (ReferenceRate: its difference over one step,
        # limited and low-passed at the rate pole) plus the pole-5 correction, so that a turning
        # reference is tracked without a lag of rate / k
        turn = self.heading_rate.update(psi_ref) + k * wrap_angle(psi_ref - psi_l)
        turn = clip(turn, -self.max_turn_rate, self.max_turn_rate)
        phi_ref, theta_ref = self.tilt_reference(psi_l, self._pitch(bx, bz, H[2], L[0]))
        euler_rates = (-k * (phi_l - phi_ref), -k * (theta_l - theta_ref), turn)
        # plus the rotation of the tether frame: azimuth rate about z_F, elevation rate about L_W
        r2 = x * x + y * y
        d_az = (x * vy - y * vx) / r2 if r2 > 1e-6 else 0.0
        d_el = (vz * horizontal - z * (x * vx + y * vy) / max(horizontal, 1e-6)) / (r2 + z * z)
        omega_l = (d_el * L[2][0], d_el * L[2][1], d_az)  # in F
        rate_ref = tether_body_rates(angles, euler_rates) + np.array([dot3(h, omega_l) for h in H])
        return TetheredOutput(
            self.thrust_for(airspeed), rate_ref, np.array(angles), nu, nu_ref, target
        )

    def thrust_for(self, airspeed: float) -> float:
        """Rotor thrust along the nose [N]: tethered.thrust, plus a speed floor that pushes when
        the airspeed is below tethered.min_airspeed (first-order loop with the hover-speed
        pole, m k (V_min - V)), at most tethered.max_thrust.

        Caution: with the paper's propeller law (the default) the plant's rotors give b w^2 at any
        airspeed, so the push costs the shaft power of static thrust, far below T V; with
        propellers.zero_thrust_pitch set it costs more than T V (docs/model.md, "Rotors in axial
        inflow").
        """
        t = self.params.tethered
        push = self.params.drone.mass * self.speed_gain * (t.min_airspeed - airspeed)
        return min(max(t.thrust, t.thrust + push), max(t.max_thrust, t.thrust))
