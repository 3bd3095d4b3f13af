"""The full nonlinear plant (paper section "System model") and its fixed-step RK4 integrator.

The layout of the state x, the inputs u and the diagnostics is in sim/state_layout.py (re-exported
here).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from awe_core.params import Params
from awe_core.propeller_inflow import inflow_gain
from sim.aero_tables import AeroTables, load_aero_tables
from sim.aerodynamics import aero_force_moment
from sim.ground import contact_force_moment
from sim.propellers import hover_trim_speeds, si_coefficients
from sim.state_layout import (  # noqa: F401 (re-exported: the plant's users find its layout here)
    ACTUATOR_CMD,
    DIAGNOSTICS,
    DRUM_ANGLE,
    DRUM_SPEED,
    N_DIAG,
    N_INPUT,
    N_STATE,
    POS,
    QUAT,
    RATES,
    ROTOR_CMD,
    ROTORS,
    SURFACES,
    VEL,
    WINCH_ENERGY,
    WINCH_TORQUE,
    D,
)
from sim.tether import equivalent_drag_coefficient, tether_tension
from sim.vec import add, cross, dot, quat_dcm, scale, to_body, to_frame
from sim.winch import applied_torque, drum_acceleration, end_stop_torque
from sim.wind import gust_speed, turbulence_modes, wind_velocity

Array = NDArray[np.float64]


class PlantConstants(NamedTuple):
    """Everything the compiled kernel needs, in SI units (built once from the parameter tree)."""

    mass: float
    gravity: float
    rho: float
    inertia: Array
    inertia_inv: Array
    rotor_pos: Array
    spin: Array
    b: float
    c: float
    omega_max: float
    tau_motor: float
    rotor_inertia: float
    aero_on: float  # 1.0 on, 0.0 off
    surface: float
    chord: float
    span: float
    cL: Array
    cD: Array
    cS: Array
    alpha0: float
    dalpha: float
    beta0: float
    dbeta: float
    moment_coeffs: Array
    authority: Array
    tether_on: float  # 1.0 on, 0.0 off
    attachment: Array
    breaking_force: float
    max_elongation: float
    smoothing_elongation: float
    damping_time: float
    tether_cd: float
    tether_diameter: float
    drag_factor: float
    initial_length: float
    drum_radius: float
    drum_inertia: float
    drum_friction: float
    max_torque: float
    max_power: float
    wind_speed: float
    shear_exponent: float
    reference_height: float
    min_height: float
    sigma: float
    modes: Array
    ground_on: float  # 1.0 on, 0.0 off
    gear: Array
    ground_stiffness: float
    ground_damping: float
    friction: float
    slip_speed: float
    # injected faults (faults.*): the 1-cosine gust and the tether break (times < 0: never)
    gust_amplitude: float
    gust_start: float
    gust_duration: float
    tether_break_time: float
    max_length: float  # tether on the drum [m]: the drum stops paying out there
    # 2 pi / propellers.zero_thrust_pitch, zero_torque_pitch [rad/m] (0: b w^2, c w^2 at any inflow)
    thrust_inflow_gain: float
    torque_inflow_gain: float


def plant_constants(params: Params, tables: AeroTables) -> PlantConstants:
    """Pack the parameter tree and coefficient tables for the kernel."""
    b, c, omega_max = si_coefficients(params.propellers)
    err = params.plant_errors  # the plant's model errors (the controllers do not see them)
    root = np.diag(np.sqrt(np.asarray(err.inertia_scale, dtype=float)))
    inertia = np.ascontiguousarray(root @ np.asarray(params.drone.inertia, dtype=float) @ root)
    cg = np.asarray(err.cg_offset, dtype=float)
    a, t, w, g = params.aero, params.tether, params.wind, params.ground
    # the corners of the airframe's bounding box touch the ground (the lower four carry it on the pad)
    gear = np.array(
        [
            [sx * g.gear_half_x, sy * g.gear_half_y, sz * g.gear_height]
            for sz in (-1.0, 1.0)
            for sx in (1.0, -1.0)
            for sy in (1.0, -1.0)
        ]
    )
    return PlantConstants(
        mass=params.drone.mass * err.mass_scale,
        gravity=params.environment.gravity,
        rho=params.environment.air_density,
        inertia=inertia,
        inertia_inv=np.ascontiguousarray(np.linalg.inv(inertia)),
        rotor_pos=np.ascontiguousarray(np.asarray(params.propellers.positions, dtype=float) - cg),
        spin=np.array(params.propellers.spin, dtype=float),
        b=b,
        c=c,
        omega_max=omega_max,
        tau_motor=params.propellers.motor_time_constant,
        rotor_inertia=params.propellers.rotor_inertia,
        aero_on=float(a.enabled),
        surface=params.drone.wing_surface,
        chord=params.drone.chord,
        span=params.drone.span,
        cL=np.ascontiguousarray(tables.cL * err.lift_scale),
        cD=np.ascontiguousarray(tables.cD + err.drag_offset),
        cS=tables.cS,
        alpha0=float(tables.alpha[0]),
        dalpha=float(tables.alpha[1] - tables.alpha[0]),
        beta0=float(tables.beta[0]),
        dbeta=float(tables.beta[1] - tables.beta[0]),
        moment_coeffs=np.array(
            [a.cm0, a.cm_alpha, a.alpha_m0, a.cn_beta, a.cl_beta, a.cl_p, a.cm_q, a.cn_r]
        ),
        authority=np.array(a.surface_authority, dtype=float),
        tether_on=float(t.enabled),
        attachment=np.array(params.drone.tether_attachment, dtype=float) - cg,
        breaking_force=t.breaking_force,
        max_elongation=t.max_elongation,
        smoothing_elongation=t.smoothing_elongation,
        damping_time=t.damping_time,
        tether_cd=t.drag_coeff,
        tether_diameter=t.diameter,
        drag_factor=t.drag_factor,
        initial_length=t.initial_length,
        drum_radius=params.winch.radius,
        drum_inertia=params.winch.inertia,
        drum_friction=params.winch.friction,
        max_torque=params.winch.max_torque,
        max_power=params.winch.max_power,
        wind_speed=w.speed,
        shear_exponent=w.shear_exponent,
        reference_height=w.reference_height,
        min_height=w.min_height,
        sigma=w.turbulence_intensity * w.speed,
        modes=turbulence_modes(w),
        ground_on=float(g.enabled),
        gear=gear,
        ground_stiffness=g.stiffness,
        ground_damping=g.damping,
        friction=g.friction,
        slip_speed=g.slip_speed,
        gust_amplitude=params.faults.gust_amplitude,
        gust_start=params.faults.gust_start,
        gust_duration=params.faults.gust_duration,
        tether_break_time=params.faults.tether_break_time,
        max_length=t.max_length,
        thrust_inflow_gain=inflow_gain(err.rotor_pitch_scale * params.propellers.zero_thrust_pitch),
        torque_inflow_gain=inflow_gain(err.rotor_pitch_scale * params.propellers.zero_torque_pitch),
    )


#: Fields kept as their own arrays when packed; every other field goes into one float vector.
_SEPARATE_FIELDS = ("cL", "cD", "cS", "modes")


def pack_constants(C: PlantConstants) -> tuple[Array, Array, Array, Array, Array]:
    """(scalars, cL, cD, cS, modes): the constants as five arrays, in field order.

    Passing a NamedTuple of 52 fields into compiled code costs ~4 us of unboxing per call, five
    arrays ~0.4 us; :func:`unpack_constants` rebuilds the NamedTuple inside compiled code.
    """
    flat = [
        np.ravel(np.asarray(getattr(C, name), dtype=float))
        for name in PlantConstants._fields
        if name not in _SEPARATE_FIELDS
    ]
    return (
        np.concatenate(flat),
        np.ascontiguousarray(C.cL),
        np.ascontiguousarray(C.cD),
        np.ascontiguousarray(C.cS),
        np.ascontiguousarray(C.modes),
    )


@njit(cache=True, error_model="numpy")
def unpack_constants(s: Array, cL: Array, cD: Array, cS: Array, modes: Array) -> PlantConstants:
    """Inverse of :func:`pack_constants` (field order of :class:`PlantConstants`)."""
    return PlantConstants(
        s[0],
        s[1],
        s[2],  # mass, gravity, rho
        s[3:12].reshape((3, 3)),
        s[12:21].reshape((3, 3)),  # inertia, inverse
        s[21:33].reshape((4, 3)),
        s[33:37],  # rotor positions, spin
        s[37],
        s[38],
        s[39],
        s[40],
        s[41],  # b, c, omega_max, tau_motor, rotor_inertia
        s[42],
        s[43],
        s[44],
        s[45],  # aero_on, surface, chord, span
        cL,
        cD,
        cS,
        s[46],
        s[47],
        s[48],
        s[49],  # alpha0, dalpha, beta0, dbeta
        s[50:58],
        s[58:61],  # moment_coeffs, authority
        s[61],
        s[62:65],  # tether_on, attachment
        s[65],
        s[66],
        s[67],
        s[68],  # breaking force, max/smoothing elongation, damping time
        s[69],
        s[70],
        s[71],
        s[72],  # tether cd, diameter, drag factor, initial length
        s[73],
        s[74],
        s[75],
        s[76],
        s[77],  # drum radius, inertia, friction, max torque/power
        s[78],
        s[79],
        s[80],
        s[81],
        s[82],  # wind speed, shear, ref. height, min height, sigma
        modes,
        s[83],
        s[84:108].reshape((8, 3)),  # ground_on, contact points
        s[108],
        s[109],
        s[110],
        s[111],  # ground stiffness, damping, friction, slip speed
        s[112],
        s[113],
        s[114],  # gust amplitude, start, duration
        s[115],  # tether break time
        s[116],  # max tether length
        s[117],
        s[118],  # propeller inflow gains of thrust and torque
    )


@njit(cache=True, error_model="numpy")
def rk4_steps_packed(
    x: Array,
    u: Array,
    t: float,
    dt: float,
    n: int,
    s: Array,
    cL: Array,
    cD: Array,
    cS: Array,
    modes: Array,
    meas: Array,
    diag: Array,
) -> float:
    """:func:`rk4_steps` on packed constants (the cheap entry point from Python), and the
    measurement of the end state at t + n dt (``meas``, layout MEAS_*, and ``diag``: what
    :func:`measure_packed` gives there). The simulator samples the sensors right after each
    advance, before its inputs change: one kernel call instead of two, and the derivative's code
    still hot (the separate call took 5 us in the loop against 1.5 us alone).

    Returns the sum of the end state's elements: finite exactly when all of them are (NaN and
    inf propagate into it), the caller's check without converting the state."""
    dx = np.empty(N_STATE)
    rk4_steps(x, u, t, dt, n, unpack_constants(s, cL, cD, cS, modes), dx, diag)
    measurement_of(x, dx, diag, meas)
    total = 0.0
    for i in range(N_STATE):
        total += x[i]
    return total


@njit(cache=True, error_model="numpy")
def derivative_packed(
    x: Array,
    u: Array,
    t: float,
    s: Array,
    cL: Array,
    cD: Array,
    cS: Array,
    modes: Array,
    dx: Array,
    diag: Array,
) -> None:
    """:func:`derivative` on packed constants."""
    derivative(x, u, t, unpack_constants(s, cL, cD, cS, modes), dx, diag)


#: Layout of :func:`measure_packed`'s output: position, velocity and acceleration in F, H_BF (row
#: major), body rates, air-relative velocity in B.
MEAS_POS, MEAS_VEL, MEAS_ACC, MEAS_H, MEAS_RATES, MEAS_AIR = (
    slice(0, 3),
    slice(3, 6),
    slice(6, 9),
    slice(9, 18),
    slice(18, 21),
    slice(21, 24),
)
N_MEAS = 24


@njit(cache=True, error_model="numpy")
def measure_packed(
    x: Array,
    u: Array,
    t: float,
    s: Array,
    cL: Array,
    cD: Array,
    cS: Array,
    modes: Array,
    out: Array,
    diag: Array,
) -> None:
    """The true state as ideal sensors would give it (layout MEAS_*), plus the diagnostics."""
    dx = np.empty(N_STATE)
    derivative(x, u, t, unpack_constants(s, cL, cD, cS, modes), dx, diag)
    measurement_of(x, dx, diag, out)


@njit(cache=True, error_model="numpy", inline="always")
def measurement_of(x: Array, dx: Array, diag: Array, out: Array) -> None:
    """Fill ``out`` (layout MEAS_*) from the state, its derivative and the diagnostics there."""
    H = quat_dcm(x[9], x[10], x[11], x[12])
    vb = (x[3], x[4], x[5])
    wb = (x[6], x[7], x[8])
    vf = to_frame(H, vb)
    wxv = cross(wb, vb)
    acc = to_frame(H, (dx[3] + wxv[0], dx[4] + wxv[1], dx[5] + wxv[2]))
    air = to_body(H, (vf[0] - diag[13], vf[1] - diag[14], vf[2] - diag[15]))
    for i in range(3):
        out[i] = x[i]
        out[3 + i] = vf[i]
        out[6 + i] = acc[i]
        out[18 + i] = x[6 + i]
        out[21 + i] = air[i]
        for j in range(3):
            out[9 + 3 * i + j] = H[i][j]


#: Shortest tether length used in the elongation (avoids dividing by zero on a fully reeled drum).
MIN_TETHER_LENGTH = 0.1


@njit(cache=True, error_model="numpy", inline="always")
def derivative(x: Array, u: Array, t: float, C: PlantConstants, dx: Array, diag: Array) -> None:
    """dx/dt of the plant at (x, u, t); fills ``dx`` and the diagnostics ``diag``."""
    q1, q2, q3, q4 = x[9], x[10], x[11], x[12]
    H = quat_dcm(q1, q2, q3, q4)
    pos = (x[0], x[1], x[2])
    vb = (x[3], x[4], x[5])
    wb = (x[6], x[7], x[8])
    vf = to_frame(H, vb)

    force = to_body(H, (0.0, 0.0, -C.mass * C.gravity))
    moment = (0.0, 0.0, 0.0)

    # wind, and the velocity of the drone through the air in B
    wind = wind_velocity(
        pos[0],
        pos[1],
        pos[2],
        t,
        C.wind_speed,
        C.shear_exponent,
        C.reference_height,
        C.min_height,
        C.sigma,
        C.modes,
    )
    wind = (
        wind[0] + gust_speed(t, C.gust_amplitude, C.gust_start, C.gust_duration),
        wind[1],
        wind[2],
    )
    v_air = to_body(H, (vf[0] - wind[0], vf[1] - wind[1], vf[2] - wind[2]))

    # propellers (awe_core/propeller_inflow.py): thrust b w (w - g_T V_j) along z_B at r_j, V_j the
    # axial inflow at the rotor's centre; reaction torque -s_j (c w (w - g_Q V_j) + J_p w'),
    # momentum h (b w^2 and c w^2 with the gains 0, the paper's law)
    thrust_total = 0.0
    h_rotor = 0.0
    rotor_power = 0.0
    yaw_reaction = 0.0
    for j in range(4):
        w = x[13 + j]
        cmd = min(max(u[j], 0.0), C.omega_max)
        wdot = (cmd - w) / C.tau_motor
        dx[13 + j] = wdot
        inflow = v_air[2] + wb[0] * C.rotor_pos[j, 1] - wb[1] * C.rotor_pos[j, 0]
        thrust = C.b * w * (w - C.thrust_inflow_gain * inflow)
        thrust_total += thrust
        moment = add(moment, (C.rotor_pos[j, 1] * thrust, -C.rotor_pos[j, 0] * thrust, 0.0))
        shaft_torque = C.c * w * (w - C.torque_inflow_gain * inflow) + C.rotor_inertia * wdot
        yaw_reaction -= C.spin[j] * shaft_torque
        rotor_power += shaft_torque * w
        h_rotor += C.spin[j] * C.rotor_inertia * w
    force = add(force, (0.0, 0.0, thrust_total))
    moment = add(moment, (0.0, 0.0, yaw_reaction))

    length = C.initial_length + C.drum_radius * x[DRUM_ANGLE]
    # a broken tether (weak link at the attachment point) leaves the drone and the drum free: no
    # force on either and no tether drag on the drone
    intact = C.tether_on > 0.0 and not (0.0 <= C.tether_break_time <= t)
    extra_cd = 0.0
    if intact:
        extra_cd = equivalent_drag_coefficient(
            C.tether_cd, C.tether_diameter, max(length, 0.0), C.surface, C.drag_factor
        )
    aero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    fa = (0.0, 0.0, 0.0)
    ma = (0.0, 0.0, 0.0)
    if C.aero_on > 0.0:
        fa, ma, aero = aero_force_moment(
            v_air[0],
            v_air[1],
            v_air[2],
            wb[0],
            wb[1],
            wb[2],
            u[4],
            u[5],
            u[6],
            C.rho,
            C.surface,
            C.chord,
            C.span,
            extra_cd,
            C.cL,
            C.cD,
            C.cS,
            C.alpha0,
            C.dalpha,
            C.beta0,
            C.dbeta,
            C.moment_coeffs,
            C.authority,
        )
        force = add(force, fa)
        moment = add(moment, ma)

    # tether: force along the attachment point -> ground station direction
    tension = 0.0
    distance = 0.0
    elongation = 0.0
    drum_speed = x[DRUM_SPEED]
    if C.tether_on > 0.0:  # the geometry is logged after a break too (d grows past L)
        r_att = (C.attachment[0], C.attachment[1], C.attachment[2])
        pa = add(pos, to_frame(H, r_att))
        distance = math.sqrt(dot(pa, pa))
        length_eff = max(length, MIN_TETHER_LENGTH)
        elongation = distance / length_eff - 1.0
        if intact and distance > 1e-9:
            va = add(vf, to_frame(H, cross(wb, r_att)))
            distance_rate = dot(pa, va) / distance
            elongation_rate = distance_rate / length_eff - distance * C.drum_radius * drum_speed / (
                length_eff * length_eff
            )
            tension = tether_tension(
                elongation,
                elongation_rate,
                C.breaking_force,
                C.max_elongation,
                C.smoothing_elongation,
                C.damping_time,
            )
            ft = to_body(H, scale(-tension / distance, pa))
            force = add(force, ft)
            moment = add(moment, cross(r_att, ft))

    # ground contact
    normal = 0.0
    if C.ground_on > 0.0:
        fg, mg, normal = contact_force_moment(
            pos,
            vf,
            wb,
            H,
            C.gear,
            C.ground_stiffness,
            C.ground_damping,
            C.friction,
            C.slip_speed,
        )
        force = add(force, fg)
        moment = add(moment, mg)

    # winch drum
    torque = applied_torque(u[7], drum_speed, C.max_torque, C.max_power)
    stop = end_stop_torque(length - C.max_length, drum_speed, C.drum_radius, C.drum_inertia)
    dx[DRUM_ANGLE] = drum_speed
    dx[DRUM_SPEED] = drum_acceleration(
        tension, torque + stop, drum_speed, C.drum_radius, C.drum_inertia, C.drum_friction
    )
    dx[WINCH_ENERGY] = torque * drum_speed

    # rigid body (paper eq. dynamic): m (v' + w x v) = F,  I w' + w x (I w + h) = M
    wxv = cross(wb, vb)
    for i in range(3):
        dx[3 + i] = force[i] / C.mass - wxv[i]
    J = C.inertia
    Iw = (
        J[0, 0] * wb[0] + J[0, 1] * wb[1] + J[0, 2] * wb[2],
        J[1, 0] * wb[0] + J[1, 1] * wb[1] + J[1, 2] * wb[2],
        J[2, 0] * wb[0] + J[2, 1] * wb[1] + J[2, 2] * wb[2] + h_rotor,
    )
    gyro = cross(wb, Iw)
    rhs = (moment[0] - gyro[0], moment[1] - gyro[1], moment[2] - gyro[2])
    Ii = C.inertia_inv
    for i in range(3):
        dx[6 + i] = Ii[i, 0] * rhs[0] + Ii[i, 1] * rhs[1] + Ii[i, 2] * rhs[2]
    # quaternion kinematics q' = 1/2 Omega(w) q
    P, Q, R = wb
    dx[9] = 0.5 * (-P * q2 - Q * q3 - R * q4)
    dx[10] = 0.5 * (P * q1 + R * q3 - Q * q4)
    dx[11] = 0.5 * (Q * q1 - R * q2 + P * q4)
    dx[12] = 0.5 * (R * q1 + Q * q2 - P * q3)
    dx[0], dx[1], dx[2] = vf

    diag[0:6] = aero
    diag[6] = tension
    diag[7] = length
    diag[8] = elongation
    diag[9] = distance
    diag[10] = C.drum_radius * drum_speed
    diag[11] = torque
    diag[12] = torque * drum_speed
    diag[13], diag[14], diag[15] = wind
    diag[16], diag[17], diag[18] = fa
    diag[19], diag[20], diag[21] = ma
    diag[22] = thrust_total
    diag[23] = normal
    diag[24] = extra_cd
    diag[25] = rotor_power
    diag[26] = 1.0 if intact else 0.0


@njit(cache=True, error_model="numpy")
def rk4_steps(
    x: Array, u: Array, t: float, dt: float, n: int, C: PlantConstants, dx: Array, diag: Array
) -> None:
    """Advance x in place by n fixed RK4 steps of dt with inputs held; renormalise q each step.
    ``dx`` and ``diag`` receive the derivative and the diagnostics at the end state (the first
    stage of one more step)."""
    k = np.empty((4, N_STATE))
    xs = np.empty(N_STATE)
    # the stages write a local buffer: writing the caller's array (which the compiler cannot
    # prove apart from x and u) at every stage made the four steps 70 % slower
    dg = np.empty(N_DIAG)
    # stage offsets and weights of the classical RK4 tableau (one call site keeps the inlined
    # derivative compact)
    offsets = (0.0, 0.5, 0.5, 1.0)
    weights = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
    for step in range(n + 1):
        ts = t + step * dt
        for stage in range(4):
            if stage == 0:
                for i in range(N_STATE):
                    xs[i] = x[i]
            else:
                h = offsets[stage] * dt
                for i in range(N_STATE):
                    xs[i] = x[i] + h * k[stage - 1, i]
            derivative(xs, u, ts + offsets[stage] * dt, C, k[stage], dg)
            if step == n:  # the end state: its derivative, no step
                break
        if step == n:
            for i in range(N_STATE):
                dx[i] = k[0, i]
            for i in range(N_DIAG):
                diag[i] = dg[i]
            break
        for i in range(N_STATE):
            x[i] += dt * (
                weights[0] * k[0, i]
                + weights[1] * k[1, i]
                + weights[2] * k[2, i]
                + weights[3] * k[3, i]
            )
        qn = math.sqrt(x[9] * x[9] + x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
        for i in range(9, 13):
            x[i] /= qn


class Plant:
    """The plant as a pure stepping function: ``x_next = plant.step(x, u, t, n_steps)``.

    The step size is fixed by ``simulation.physics_rate`` (1 kHz by default).
    """

    def __init__(self, params: Params, tables: AeroTables | None = None) -> None:
        self.params = params
        self.tables = (
            tables if tables is not None else load_aero_tables(params.aero.table_file or None)
        )
        self.constants = plant_constants(params, self.tables)
        self.packed = pack_constants(self.constants)
        self.dt = 1.0 / params.simulation.physics_rate

    def step(self, x: Array, u: Array, t: float, n_steps: int = 1) -> Array:
        """State after ``n_steps`` RK4 steps from time t [s] with inputs u held."""
        x_next = np.array(x, dtype=float)
        rk4_steps_packed(
            x_next,
            np.asarray(u, dtype=float),
            float(t),
            self.dt,
            int(n_steps),
            *self.packed,
            np.empty(N_MEAS),
            np.empty(N_DIAG),
        )
        return x_next

    def _evaluate(self, kernel, size: int, x: Array, u: Array, t: float) -> tuple[Array, Array]:
        out = np.empty(size)
        diag = np.empty(N_DIAG)
        kernel(
            np.asarray(x, dtype=float),
            np.asarray(u, dtype=float),
            float(t),
            *self.packed,
            out,
            diag,
        )
        return out, diag

    def derivative(self, x: Array, u: Array, t: float) -> tuple[Array, Array]:
        """(dx/dt, diagnostics) at (x, u, t)."""
        return self._evaluate(derivative_packed, N_STATE, x, u, t)

    def measure(self, x: Array, u: Array, t: float) -> tuple[Array, Array]:
        """(ideal measurements in the MEAS_* layout, diagnostics) at (x, u, t)."""
        return self._evaluate(measure_packed, N_MEAS, x, u, t)

    def diagnostics(self, x: Array, u: Array, t: float) -> dict[str, float]:
        """Named diagnostic outputs (aero angles and coefficients, tether, winch, wind...)."""
        _, diag = self.derivative(x, u, t)
        return {name: float(diag[i]) for i, name in enumerate(DIAGNOSTICS)}


def initial_state(
    params: Params,
    position: tuple[float, float, float] | None = None,
    quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    rotor_speeds: Array | None = None,
    tether_length: float | None = None,
) -> Array:
    """A state at rest: on the pad by default (level hover attitude, rotors stopped).

    ``tether_length`` sets the drum angle so that L equals it (default: tether.initial_length).
    """
    x = np.zeros(N_STATE)
    x[POS] = position if position is not None else (0.0, 0.0, params.ground.gear_height)
    x[QUAT] = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    if rotor_speeds is not None:
        x[ROTORS] = rotor_speeds
    if tether_length is not None:
        x[DRUM_ANGLE] = (tether_length - params.tether.initial_length) / params.winch.radius
    return x


def hover_inputs(params: Params) -> Array:
    """Inputs that hold hover trim: trim rotor speeds, surfaces neutral, no winch torque."""
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = hover_trim_speeds(params)
    return u
