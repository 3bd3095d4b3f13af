"""Transitions between hover and free flight: the nose pitches over (or back up) by 90 degrees along
a ramp, tracked with an attitude-error (rotation-vector) law that no Euler set's singularity can
reach, while the thrust holds the altitude together with the observed aerodynamic force. Back
(pitch-up): the altitude reference goes on descending at the start's descent rate (at most
control.max_descent_rate), and the thrust along the flight direction never exceeds the observed
drag, so that the drag, not a climb, bleeds the speed (docs/control.md, "Transitions").

Attitudes along the ramp, sigma from 0 (hover) to pi/2 (level flight), for the flight direction f
(horizontal unit vector) and up = z_F:
    x_B = -f cos(sigma) + up sin(sigma),   z_B = up cos(sigma) + f sin(sigma),   y_B = z_B x x_B.
So in hover the upper wing (x_B) faces away from the flight direction, and at sigma = pi/2 the nose
z_B points along f with x_B up.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.frames import cross_floats, dot3
from awe_core.params import Params
from firmware_py.attitude import rotation_error, slerp_dcm
from firmware_py.gains import Gains
from firmware_py.vehicle_state import VehicleState

Array = NDArray[np.float64]

#: Back transition: the ramp runs this many times faster while the wing alone lifts more than
#: the weight and the drone climbs (climb of the pitch-up at 7 / 14 m/s, cone glide: 1x 1.4 /
#: 4.6 m, 1.5x 0.3 / 1.7 m, 2x 0.2 / 1.1 m, 3x 0.1 / 0.8 m; docs/control.md)
LIFTING_PITCH_UP_SPEEDUP = 2.0

#: Tethered transition: share of the ramp spent pitching over to level flight before the roll
#: about the nose onto the tether (the rest of the ramp).
TETHERED_PITCH_SHARE = 0.6


def ramp_attitude(direction: Array, sigma: float) -> Array:
    """H_BF on the transition ramp at pitch-over angle sigma [rad] for flight direction f."""
    fx, fy = float(direction[0]), float(direction[1])
    n = math.hypot(fx, fy)
    fx, fy = fx / n, fy / n
    c, s = math.cos(sigma), math.sin(sigma)
    x_b = (-fx * c, -fy * c, s)  # -f cos(sigma) + up sin(sigma)
    z_b = (fx * s, fy * s, c)  # up cos(sigma) + f sin(sigma)
    return np.array([x_b, cross_floats(z_b, x_b), z_b])


def tethered_attitude(position: Array, direction: Array) -> Array:
    """H_BF with the upper wing x_B along the tether (outwards) and the nose z_B along the flight
    direction projected on the tangent plane: the attitude taut-tether flight starts from."""
    p = np.asarray(position, dtype=float).tolist()
    d = np.asarray(direction, dtype=float).tolist()
    r = math.sqrt(dot3(p, p))
    x_b = [c / r for c in p]
    along = dot3(d, x_b)
    z_b = [a - along * b for a, b in zip(d, x_b, strict=True)]
    n = math.sqrt(dot3(z_b, z_b))
    z_b = [c / n for c in z_b]
    return np.array([x_b, cross_floats(z_b, x_b), z_b])


class TransitionOutput(NamedTuple):
    thrust: float
    rate_ref: Array
    sigma: float
    done: bool


class TransitionController:
    """Pitch-over (forward) or pitch-up (back) along the ramp at constant angular rate."""

    def __init__(self, params: Params, gains: Gains) -> None:
        self.params = params
        self.gains = gains
        self.mass = params.drone.mass
        self.g = params.environment.gravity
        self.direction = np.array([1.0, 0.0, 0.0])
        self.sigma = 0.0
        self.target = math.pi / 2
        self.rate = 0.0
        self.altitude = 0.0
        self.descent = 0.0  # climb rate of the altitude reference [m/s] (back: <= 0)
        self.back = False
        self.tethered = False
        self.start_attitude = np.eye(3)

    def start(self, state: VehicleState, forward: bool, tethered: bool = False) -> None:
        """Begin from the current attitude: forward from hover, or back from level flight. With
        ``tethered`` the forward ramp ends with the upper wing along the tether and the nose
        crosswind (slerp from the hover attitude), ready for taut-tether flight."""
        H = state.H
        c = self.params.control
        self.altitude = float(state.position[2])
        self.back = not forward
        self.descent = 0.0
        if not forward:
            # out of a glide the altitude reference goes on descending at the glide's rate, at
            # most control.max_descent_rate (the hover cascade's, which takes over at that
            # rate), and starts bumpless: where the altitude loop (pole hover_altitude) asks for
            # the current climb rate (stopping a 3.5 m/s descent at once made the thrust jump to
            # 2 m g along the still horizontal nose)
            vz = float(state.velocity[2])
            self.descent = min(max(vz, -c.max_descent_rate), 0.0)
            self.altitude += (vz - self.descent) / self.gains.hover_altitude
        self.tethered = tethered
        self.start_attitude = np.array(H, dtype=float)
        if forward:
            f = -H[0]  # hover: the flight direction is opposite the upper wing
            self.sigma, self.target = 0.0, math.pi / 2
            self.rate = (math.pi / 2) / c.transition_time
        else:
            f = H[2]  # level flight: the nose
            self.sigma, self.target = math.pi / 2, 0.0
            self.rate = -(math.pi / 2) / c.back_transition_time
        horizontal = np.array([f[0], f[1], 0.0])
        if np.linalg.norm(horizontal) < 1e-6:
            horizontal = np.array([1.0, 0.0, 0.0])
        self.direction = horizontal / np.linalg.norm(horizontal)

    def update(self, state: VehicleState, disturbance: Array, dt: float) -> TransitionOutput:
        """Thrust and rate reference; ``disturbance``: observed external acceleration in F."""
        g = self.gains
        nose = state.H[2]
        dist = disturbance
        step = self.rate * dt
        if self.back and dist[2] > self.g and state.velocity[2] > 0.0:
            # the wing alone lifts more than the weight and the drone climbs: through the lift's
            # peak faster, past it the lift falls and the drag bleeds the speed (at the ramp's
            # own rate the pitch-up out of a 28 m/s glide climbed 1.1-1.4 m, in strong wind 5 m)
            step *= LIFTING_PITCH_UP_SPEEDUP
        if (self.target - self.sigma) * self.rate > 0:
            self.sigma = (
                min(self.sigma + step, self.target)
                if self.rate > 0
                else max(self.sigma + step, self.target)
            )
        nxt = self.sigma + (step if self.sigma != self.target else 0.0)
        if self.tethered:
            H_ref = self._tethered_reference(state.position, self.sigma)
            H_next = self._tethered_reference(state.position, nxt)
        else:
            H_ref = ramp_attitude(self.direction, self.sigma)
            H_next = ramp_attitude(self.direction, nxt)
        feed_forward = rotation_error(H_ref, H_next) / dt
        rate_ref = g.hover_attitude * rotation_error(state.H, H_ref) + feed_forward

        # altitude hold: vertical thrust component plus the observed aerodynamic force
        w_ref = self.descent + g.hover_altitude * (self.altitude - state.position[2])
        if self.back:
            # at most the hover cascade's descent rate: lifted above the reference by the
            # pitch-up, the loop asked for 20 m/s of descent and held the thrust at its floor
            # while the stalled wing let the drone fall at 7 m/s (climb-descend landing)
            w_ref = max(w_ref, -self.params.control.max_descent_rate)
        self.altitude += self.descent * dt
        a_z = g.thrust * (w_ref - state.velocity[2])
        vertical = max(nose[2], 0.2)
        floor = 0.2 * self.mass * self.g
        thrust = self.mass * (self.g + a_z - dist[2]) / vertical
        thrust = min(max(thrust, floor), 2.0 * self.mass * self.g)
        if self.tethered:
            thrust = min(thrust, self._tethered_speed_thrust(state, dist))
        elif self.back:
            thrust = min(thrust, self._back_thrust_bound(state, dist, floor))
        done = self.sigma == self.target
        return TransitionOutput(thrust, rate_ref, self.sigma, done)

    def _tethered_reference(self, position: Array, sigma: float) -> Array:
        """Attitude reference of the tethered transition at ramp angle sigma [rad].

        Two stages, so that the body never has to turn fast about its nose z_B while the nose
        points up (in hover only the rotors' drag torques turn the drone about z_B, a few N m):
        first the plain pitch-over about y_B (rotor differential thrust, strong) to level flight
        crosswind with x_B up, over TETHERED_PITCH_SHARE of the ramp; then the roll about the
        now horizontal nose that brings x_B onto the tether (surfaces at speed, and the tether's
        own pull on the attachment point below the centre of gravity).
        """
        s = sigma / (math.pi / 2)
        pitch = min(s / TETHERED_PITCH_SHARE, 1.0)
        H_level = ramp_attitude(self.direction, pitch * math.pi / 2)
        if s <= TETHERED_PITCH_SHARE:
            return H_level
        roll = (s - TETHERED_PITCH_SHARE) / (1.0 - TETHERED_PITCH_SHARE)
        return slerp_dcm(H_level, tethered_attitude(position, self.direction), roll)

    def _tethered_speed_thrust(self, state: VehicleState, disturbance: Array) -> float:
        """Upper bound of the thrust in the tethered transition [N]: a speed loop along the nose
        towards control.transition_min_airspeed (pole: hover speed), cancelling the observed
        drag along the nose, never below tethered.thrust.

        Lift and tether take over the weight as the nose turns crosswind; the altitude-hold thrust
        (divided by a nose that becomes horizontal) would otherwise run the rotors to twice the
        weight and dive the drone into the first loop at twice the airspeed it needs.
        """
        nose = state.H[2]
        speed_error = self.params.control.transition_min_airspeed - state.airspeed
        along = float(disturbance @ nose)  # observed aerodynamic + tether acceleration along z_B
        thrust = self.mass * (self.gains.hover_speed * speed_error - along)
        return max(thrust, self.params.tethered.thrust)

    def _back_thrust_bound(self, state: VehicleState, disturbance: Array, floor: float) -> float:
        """Upper bound of the back transition's thrust [N]: its component along the flight
        direction f never exceeds the observed drag along f (or, if that is smaller, the thrust
        floor ``floor``, all of which a level nose points forward anyway). The rotors do not push
        the drone forward: the air brakes it while the nose comes up.

        The altitude-hold thrust is divided by the vertical share of the nose; at the start of
        the pitch-up (nose horizontal) it ran the rotors at 2 m g along it for 0.3 s, sped the
        landing glide's 26 m/s up to 32 m/s, and the lift of the pitch-up at that speed zoomed
        the drone up 13-23 m. With the nose up the bound is far above the altitude-hold thrust.
        """
        along = float(state.H[2] @ self.direction)  # the nose's share along f
        if along <= 0.0:
            return math.inf
        drag = -self.mass * float(disturbance @ self.direction)  # observed force against f [N]
        return max(drag, floor) / along
