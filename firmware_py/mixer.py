"""Control allocation: thrust U1 and moments U2-U4 -> four rotor speeds and three surface deflections.

The control surfaces carry the moments first (their authority grows with dynamic pressure, so at low
airspeed they give almost nothing); the rotors add what is missing through the inverse of the
geometric omega^2 map. When a rotor would leave [0, w_max^2] the thrust is moved inside the feasible
interval first, and only if no thrust can satisfy the moments are the moments scaled down: attitude
is kept before thrust (as PX4's control allocator desaturates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Params
from awe_core.rotor_geometry import allocation_matrix, si_coefficients

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Allocation:
    rotor_speeds: Array  # rad/s
    surfaces: Array  # deflections in [-1, 1] about x_B, y_B, z_B
    thrust: float  # N, what the rotors will deliver
    moment_scale: float  # 1 when the moments were not reduced


class ControlAllocator:
    def __init__(self, params: Params) -> None:
        A = allocation_matrix(params.propellers)
        self.A = A
        A_inv = np.linalg.inv(A)
        self.per_thrust = A_inv[:, 0]  # w^2 per N of thrust
        self.per_moment = A_inv[:, 1:]  # w^2 per N m
        if np.any(self.per_thrust <= 0):
            raise ValueError("rotor geometry: every rotor must add thrust")
        _, _, w_max = si_coefficients(params.propellers)
        self.w2_max = w_max * w_max
        d, a = params.drone, params.aero
        # surface moment per unit deflection and per Pa of dynamic pressure
        self.surface_gain = np.array(
            [
                d.wing_surface * d.span * a.surface_authority[0],
                d.wing_surface * d.chord * a.surface_authority[1],
                d.wing_surface * d.span * a.surface_authority[2],
            ]
        )

    def _thrust_interval(self, m: Array) -> tuple[float, float]:
        lo = np.max(-m / self.per_thrust)
        hi = np.min((self.w2_max - m) / self.per_thrust)
        return float(lo), float(hi)

    def _largest_feasible_scale(self, fixed: Array, scaled: Array, thrust: float | None) -> float:
        """Largest s in [0, 1] for which fixed + s * scaled admits a thrust (``thrust`` itself if
        given) inside [0, w_max^2] on every rotor (bisection; feasibility is monotone in s)."""

        def ok(s: float) -> bool:
            lo, hi = self._thrust_interval(fixed + s * scaled)
            return lo <= hi if thrust is None else lo <= thrust <= hi

        if ok(1.0):
            return 1.0
        s_lo, s_hi = 0.0, 1.0
        for _ in range(30):
            s = 0.5 * (s_lo + s_hi)
            s_lo, s_hi = (s, s_hi) if ok(s) else (s_lo, s)
        return s_lo

    def allocate(self, thrust: float, moment: Array, dynamic_pressure: float) -> Allocation:
        """Rotor speeds and surface deflections for thrust [N] and body moments [N m].

        Priority when the rotors saturate: roll and pitch moments (about x_B, y_B) first, then the
        thrust, then the moment about z_B (which rotors make only through their drag torque).
        """
        moment = np.asarray(moment, dtype=float)
        surfaces = np.zeros(3)
        if dynamic_pressure > 0.0:
            authority = dynamic_pressure * self.surface_gain
            surfaces = np.clip(moment / authority, -1.0, 1.0)
            moment = moment - surfaces * authority
        m_tilt = self.per_moment[:, :2] @ moment[:2]
        m_yaw = self.per_moment[:, 2] * moment[2]
        # 1. keep thrust and tilt moments, shrink the z moment as far as needed
        yaw_scale = self._largest_feasible_scale(m_tilt, m_yaw, thrust)
        if yaw_scale == 0.0 and not self._feasible(m_tilt, thrust):
            # 2. not even without z moment: keep the tilt moments, move the thrust
            yaw_scale = self._largest_feasible_scale(m_tilt, m_yaw, None)
        m = m_tilt + yaw_scale * m_yaw
        scale = yaw_scale if moment[2] != 0.0 else 1.0
        lo, hi = self._thrust_interval(m)
        if lo > hi:  # 3. no thrust satisfies the tilt moments: shrink them
            tilt_scale = self._largest_feasible_scale(np.zeros(4), m_tilt, None)
            m = tilt_scale * m_tilt
            scale = tilt_scale
            lo, hi = self._thrust_interval(m)
        u1 = min(max(thrust, lo), hi)
        w2 = np.clip(u1 * self.per_thrust + m, 0.0, self.w2_max)
        return Allocation(np.sqrt(w2), surfaces, u1, scale)

    def _feasible(self, m: Array, thrust: float) -> bool:
        lo, hi = self._thrust_interval(m)
        return lo <= thrust <= hi

    def wrench(self, rotor_speeds: Array) -> Array:
        """[U1, M_x, M_y, M_z] of the rotors at these speeds (the design model's forward map)."""
        return self.A @ (np.asarray(rotor_speeds) ** 2)


def dynamic_pressure(air_density: float, airspeed: float) -> float:
    return 0.5 * air_density * airspeed * airspeed
