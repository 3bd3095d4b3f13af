"""Control allocation: thrust U1 and moments U2-U4 -> four rotor speeds and three surface deflections.

The control surfaces carry the moments first (their authority grows with dynamic pressure, so at low
airspeed they give almost nothing); the rotors add what is missing through the inverse of the
geometric omega^2 map. When a rotor would leave [0, w_max^2] the thrust is moved inside the feasible
interval first, and only if no thrust can satisfy the moments are the moments scaled down: attitude
is kept before thrust (as PX4's control allocator desaturates).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from awe_core.params import Params
from awe_core.propeller_inflow import inflow_gain, rotor_speed_for_thrust
from awe_core.rotor_geometry import allocation_matrix, si_coefficients
from awe_core.scalar import clip

Array = NDArray[np.float64]


class Allocation(NamedTuple):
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
        b, _, w_max = si_coefficients(params.propellers)
        self.b = b
        self.w_max = w_max
        self.w2_max = w_max * w_max
        # the rotors' thrust falls with the axial inflow (awe_core/propeller_inflow.py): the
        # allocation works in b w^2 units of static thrust and turns each rotor's into a speed
        self.thrust_inflow_gain = inflow_gain(params.propellers.zero_thrust_pitch)
        self.torque_inflow_gain = inflow_gain(params.propellers.zero_torque_pitch)
        self._per_thrust = self.per_thrust.tolist()
        self._per_moment = self.per_moment.tolist()
        d, a = params.drone, params.aero
        # surface moment per unit deflection and per Pa of dynamic pressure
        self.surface_gain = np.array(
            [
                d.wing_surface * d.span * a.surface_authority[0],
                d.wing_surface * d.chord * a.surface_authority[1],
                d.wing_surface * d.span * a.surface_authority[2],
            ]
        )
        self._surface_gain = self.surface_gain.tolist()

    def _thrust_interval(self, m: list[float], cap: float) -> tuple[float, float]:
        """Thrusts [N] for which every rotor's w^2 = t a_j + m_j stays in [0, cap]."""
        a0, a1, a2, a3 = self._per_thrust
        m0, m1, m2, m3 = m
        w = cap
        # the largest lower and smallest upper bound, compared by hand (max and min of four
        # arguments cost ~0.15 us each; this runs every step)
        lo, hi = -m0 / a0, (w - m0) / a0
        for m_j, a_j in ((m1, a1), (m2, a2), (m3, a3)):
            lo_j, hi_j = -m_j / a_j, (w - m_j) / a_j
            if lo_j > lo:
                lo = lo_j
            if hi_j < hi:
                hi = hi_j
        return lo, hi

    def _largest_feasible_scale(
        self, fixed: list[float], scaled: list[float], thrust: float | None, cap: float
    ) -> float:
        """Largest s in [0, 1] for which fixed + s * scaled admits a thrust (``thrust`` itself if
        given) inside [0, cap] on every rotor (closed form: each rotor bounds s linearly)."""

        if thrust is not None:  # every rotor bounds s on its own
            best = 1.0
            for a, f, g in zip(self._per_thrust, fixed, scaled, strict=True):
                base = thrust * a + f
                if base < 0.0 or base > cap:
                    return 0.0
                if g > 0.0:
                    best = min(best, (cap - base) / g)
                elif g < 0.0:
                    best = min(best, base / -g)
            return max(best, 0.0)

        # a thrust exists iff every rotor's lower bound is below every rotor's upper bound:
        # -(f_i + s g_i) / a_i <= (W - f_k - s g_k) / a_k for all (i, k), each linear in s
        # (c + s d <= 0); the feasible s form an interval, its top is the answer
        w = cap
        lower = [(-f / a, -g / a) for a, f, g in zip(self._per_thrust, fixed, scaled, strict=True)]
        upper = [
            ((w - f) / a, -g / a) for a, f, g in zip(self._per_thrust, fixed, scaled, strict=True)
        ]
        s_min, s_max = 0.0, 1.0
        for c_lo, d_lo in lower:
            for c_hi, d_hi in upper:
                c, d = c_lo - c_hi, d_lo - d_hi
                if d > 0.0:
                    s_max = min(s_max, -c / d)
                elif d < 0.0:
                    s_min = max(s_min, -c / d)
                elif c > 0.0:
                    return 0.0
        if s_max < s_min:
            return 0.0
        # 1e-9 inside the boundary, so that rounding leaves the interval non-empty there
        return 1.0 if s_max >= 1.0 else max(s_max - 1e-9, 0.0)

    def allocate(
        self,
        thrust: float,
        moment: Array,
        dynamic_pressure: float,
        move_thrust: bool = True,
        rotor_yaw_filter: Callable[[float], float] | None = None,
        inflow: float = 0.0,
        mean_rotor_speed: float = 0.0,
    ) -> Allocation:
        """Rotor speeds and surface deflections for thrust [N] and body moments [N m].

        Priority when the rotors saturate: roll and pitch moments (about x_B, y_B) first, then the
        thrust, then the moment about z_B (which rotors make only through their drag torque).
        With ``move_thrust`` False (crosswind flight and the back transition, where rotor thrust
        along the nose would accelerate the drone) the thrust is kept and the tilt moments give
        way instead.
        ``rotor_yaw_filter`` shapes the z_B moment left to the rotors (after the surfaces' share).
        ``inflow`` [m/s] is the axial air speed through the discs (air velocity along z_B): with
        propellers.zero_thrust_pitch set it lowers what a rotor can give at full speed and raises
        the speed each thrust needs, and ``mean_rotor_speed`` [rad/s] (the last command's) sets
        how much z_B moment a difference in thrust makes (:meth:`rotor_yaw_gain`).
        Written on plain floats: it runs every flight-software step.
        """
        gain = self.thrust_inflow_gain
        w2_max = self.w2_max
        if gain != 0.0:
            # the most static-thrust units a rotor gives at w_max: b w_max (w_max - g V) / b
            w2_max = max(self.w_max * (self.w_max - gain * inflow), 0.0)
        mx, my, mz = np.asarray(moment, dtype=float).tolist()
        surfaces = [0.0, 0.0, 0.0]
        if dynamic_pressure > 0.0:
            # per axis: the surface takes what it can, the rest is left to the rotors
            gx, gy, gz = self._surface_gain
            ax, ay, az = dynamic_pressure * gx, dynamic_pressure * gy, dynamic_pressure * gz
            sx = clip(mx / ax, -1.0, 1.0)
            sy = clip(my / ay, -1.0, 1.0)
            sz = clip(mz / az, -1.0, 1.0)
            surfaces = [sx, sy, sz]
            mx, my, mz = mx - sx * ax, my - sy * ay, mz - sz * az
        if rotor_yaw_filter is not None:
            mz = rotor_yaw_filter(mz)
        if gain != 0.0:
            mz /= self.rotor_yaw_gain(mean_rotor_speed, inflow)
        # w^2 of each rotor per moment, unrolled for the four rotors (this runs every step)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22), (r30, r31, r32) = self._per_moment
        m_tilt = [
            r00 * mx + r01 * my,
            r10 * mx + r11 * my,
            r20 * mx + r21 * my,
            r30 * mx + r31 * my,
        ]
        m_yaw = [r02 * mz, r12 * mz, r22 * mz, r32 * mz]
        m = [m_tilt[0] + m_yaw[0], m_tilt[1] + m_yaw[1], m_tilt[2] + m_yaw[2], m_tilt[3] + m_yaw[3]]
        scale = 1.0
        lo, hi = self._thrust_interval(m, w2_max)
        if not lo <= thrust <= hi:
            # 1. keep thrust and tilt moments, shrink the z moment as far as needed
            yaw_scale = self._largest_feasible_scale(m_tilt, m_yaw, thrust, w2_max)
            if yaw_scale == 0.0 and move_thrust:
                # 2. not even without z moment: keep the tilt moments, move the thrust only as
                # far as they need, and give the z moment what is left at that thrust. (Moving
                # it to make the most z moment ran the hover at 2.9 g for 2 % of a yaw demand.)
                lo, hi = self._thrust_interval(m_tilt, w2_max)
                if lo <= hi:
                    thrust = clip(thrust, lo, hi)
                    yaw_scale = self._largest_feasible_scale(m_tilt, m_yaw, thrust, w2_max)
            m = [a + yaw_scale * b for a, b in zip(m_tilt, m_yaw, strict=True)]
            scale = yaw_scale if mz != 0.0 else 1.0
            lo, hi = self._thrust_interval(m, w2_max)
            if lo > hi or (not move_thrust and not lo <= thrust <= hi):
                # 3. no (allowed) thrust satisfies the tilt moments: shrink them
                scale = self._largest_feasible_scale(
                    [0.0] * 4, m_tilt, None if move_thrust else thrust, w2_max
                )
                m = [scale * a for a in m_tilt]
                lo, hi = self._thrust_interval(m, w2_max)
        u1 = min(max(thrust, lo), hi)
        a0, a1, a2, a3 = self._per_thrust
        m0, m1, m2, m3 = m
        w2s = [
            clip(u1 * a0 + m0, 0.0, w2_max),
            clip(u1 * a1 + m1, 0.0, w2_max),
            clip(u1 * a2 + m2, 0.0, w2_max),
            clip(u1 * a3 + m3, 0.0, w2_max),
        ]
        if gain == 0.0:
            speeds = np.sqrt(np.array(w2s))
        else:
            b, w_max = self.b, self.w_max
            speeds = np.array(
                [min(rotor_speed_for_thrust(b * w2, inflow, b, gain), w_max) for w2 in w2s]
            )
        return Allocation(speeds, np.array(surfaces), u1, scale)

    def rotor_yaw_gain(self, mean_rotor_speed: float, inflow: float) -> float:
        """The rotors' z_B moment per unit of the allocation's (c b^-1 per static-thrust unit),
        linearised at a common ``mean_rotor_speed`` [rad/s] and axial ``inflow`` [m/s].

        In thrust units u = w (w - g_T V) the reaction torque is c w (w - g_Q V), so a change du
        changes it by c (2w - g_Q V) / (2w - g_T V) du: 1 in the paper's law, up to 2 near zero
        thrust with a constant torque (g_Q = 0). 1 with the rotors at rest (below 1 rad/s, as
        the yaw shaper), and held to [0.5, 2]: the pushing branch at inflows >= 0 spans
        [1, 2 - p_T / p_Q], and at a low speed in reverse inflow the ratio would fall towards 0."""
        w = mean_rotor_speed
        per_speed = 2.0 * w - self.thrust_inflow_gain * inflow  # du / dw
        if w <= 1.0 or per_speed <= 0.0:
            return 1.0
        return clip((2.0 * w - self.torque_inflow_gain * inflow) / per_speed, 0.5, 2.0)

    def wrench(self, rotor_speeds: Array) -> Array:
        """[U1, M_x, M_y, M_z] of the rotors at these speeds (the design model's forward map)."""
        return self.A @ (np.asarray(rotor_speeds) ** 2)


def dynamic_pressure(air_density: float, airspeed: float) -> float:
    return 0.5 * air_density * airspeed * airspeed
