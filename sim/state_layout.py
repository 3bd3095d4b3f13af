"""The layout of the plant's state, input and diagnostic vectors (sim/plant.py): names for the
indices, with no dependence on the plant's compiled kernels, so that the ground station's
components (the mission's truth view, the summary's metrics) read the simulator's records without
importing numba.

State x (SI units, float64, length ``N_STATE``):
    0-2   p_F      position of the centre of gravity in F [m]
    3-5   U, V, W  velocity in B [m/s]
    6-8   P, Q, R  body rates about x_B, y_B, z_B [rad/s]
    9-12  q        quaternion F -> B, scalar first (renormalised after every step)
    13-16 w_j      rotor speeds [rad/s] (first-order motor lag)
    17    lambda   drum angle [rad] (tether length L = L_0 + r_w lambda)
    18    lambda'  drum speed [rad/s] (> 0 reels out)
    19    E_w      mechanical energy taken by the winch machine, integral of T lambda' dt [J]

Inputs u (length ``N_INPUT``):
    0-3   rotor speed commands [rad/s] (clamped to [0, w_max])
    4-6   control-surface deflections for moments about x_B, y_B, z_B [-1, 1]
    7     winch machine torque command T [N m] (> 0 brakes reel-out; drive limits applied)
"""

from __future__ import annotations

N_STATE = 20
N_INPUT = 8
POS, VEL, RATES, QUAT, ROTORS = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 13), slice(13, 17)
DRUM_ANGLE, DRUM_SPEED, WINCH_ENERGY = 17, 18, 19
ROTOR_CMD, SURFACES, WINCH_TORQUE = slice(0, 4), slice(4, 7), 7
ACTUATOR_CMD = slice(0, 7)  # what the flight software commands: ROTOR_CMD, then SURFACES

#: Names of the diagnostic outputs computed with every derivative (index = position).
DIAGNOSTICS = (
    "airspeed",  # m/s
    "alpha",  # rad
    "beta",  # rad
    "cL",
    "cD",  # includes the tether's equivalent drag
    "cS",
    "tether_force",  # N
    "tether_length",  # m
    "elongation",  # relative
    "distance",  # m, ground station to attachment point
    "reel_speed",  # m/s, r_w lambda'
    "winch_torque",  # N m, after the drive limits
    "winch_power",  # W, T lambda' (> 0 generating)
    "wind_x",  # m/s in F
    "wind_y",
    "wind_z",
    "aero_fx",  # N in B
    "aero_fy",
    "aero_fz",
    "aero_mx",  # N m in B
    "aero_my",
    "aero_mz",
    "thrust",  # N, total along z_B
    "ground_normal",  # N
    "tether_cd",  # equivalent tether drag coefficient
    "rotor_power",  # W, shaft power the motors give the rotors: sum of (Q_j + J_p w_j') w_j
    "tether_intact",  # 1 while the tether holds, 0 after faults.tether_break_time (or disabled)
)
N_DIAG = len(DIAGNOSTICS)
D = {name: i for i, name in enumerate(DIAGNOSTICS)}
