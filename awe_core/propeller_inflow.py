"""A rotor in axial inflow: thrust and torque falling linearly with the advance ratio.

With the axial inflow V [m/s] (the air through the disc from the front, positive in forward flight
along z_B) and the rotor speed w [rad/s]:

    thrust  T = b w (w - g_T V),   g_T = 2 pi / p_T
    torque  Q = c w (w - g_Q V),   g_Q = 2 pi / p_Q

p_T and p_Q [m] are the axial advances per revolution at which the thrust and the torque vanish
(p_T near the blade's geometric pitch; p_Q beyond it, where the profile drag is balanced). At V = 0
this is the paper's b w^2 and c w^2. A pitch of 0 keeps the paper's law at any inflow (g = 0).
Plain Python: the parameter checks and the flight software's mixer use it; the plant's compiled
kernel writes the same two lines.
"""

from __future__ import annotations

import math


def inflow_gain(pitch: float) -> float:
    """g = 2 pi / p [rad/m] of a zero-thrust or zero-torque pitch p [m]; 0 for p = 0 (no inflow
    effect)."""
    return 2.0 * math.pi / pitch if pitch > 0.0 else 0.0


def best_propulsive_efficiency(
    thrust_coeff: float, drag_coeff: float, thrust_pitch: float, torque_pitch: float
) -> float:
    """Largest T V / (Q w) over the inflows at which the rotor pushes (0 < V < p_T w / 2 pi).

    Units of b and c cancel as long as they are the same (N/rpm^2 and N m/rpm^2, or SI). With
    u = g_T V / w and r = g_Q / g_T: eta = (b p_T / (2 pi c)) u (1 - u) / (1 - r u), largest at
    u* = (1 - sqrt(1 - r)) / r (1/2 for r = 0). Returns 0 when the thrust ignores the inflow (the
    efficiency then grows without bound with V: the caller must not ask)."""
    if thrust_pitch <= 0.0:
        return 0.0
    r = thrust_pitch / torque_pitch if torque_pitch > 0.0 else 0.0
    if r >= 1.0:
        # the torque vanishes before the thrust: the rotor pushes with no shaft power
        return math.inf
    u = 0.5 if r == 0.0 else (1.0 - math.sqrt(1.0 - r)) / r
    scale = thrust_coeff * thrust_pitch / (2.0 * math.pi * drag_coeff)
    return scale * u * (1.0 - u) / (1.0 - r * u)


def rotor_speed_for_thrust(thrust: float, inflow: float, b: float, gain: float) -> float:
    """The rotor speed [rad/s] that makes ``thrust`` [N] (at least 0) at axial ``inflow`` [m/s]:
    the larger root of b w (w - g V) = T, so that the speed moves continuously with the thrust (at
    T = 0 and V > 0 it spins at the zero-thrust speed g V rather than stopping)."""
    half = 0.5 * gain * inflow
    return half + math.sqrt(half * half + max(thrust, 0.0) / b)
