"""The one parameter tree of awe-sitl (DESIGN.md §2, §4).

Every physical and control parameter lives here, in groups of frozen dataclasses. Defaults are the
paper's tables plus the documented choices for what the paper leaves open (docs/model.md). Each field
carries its unit, a one-line description and its allowed range in the dataclass metadata, so that
validation, the TOML file written into every run folder and (later) the MAVLink parameter list all
come from the same place.

Load with :func:`load_params` (defaults, then a TOML file, then ``group.name=value`` overrides).
Any bad input raises :class:`ConfigError` whose message is one line naming the key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.propeller_inflow import best_propulsive_efficiency


class ConfigError(ValueError):
    """Bad configuration input; the message is a single line naming the key."""


#: The longest gust window [s]: the ground station's wind history the stack sends ahead of the
#: run is at most this long (links/winch.py, Anemometer).
MAX_GUST_WINDOW = 3600.0


def spec(
    default: Any,
    unit: str,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A dataclass field with unit, description and range (bounds apply to every element)."""
    meta = {"unit": unit, "doc": doc, "gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices}
    return field(default=default, metadata=meta)


Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


@dataclass(frozen=True)
class Environment:
    air_density: float = spec(
        1.225, "kg/m^3", "air density (not in the paper: ISA sea level)", gt=0
    )
    gravity: float = spec(9.81, "m/s^2", "gravitational acceleration, acting along -z_F", gt=0)


@dataclass(frozen=True)
class Drone:
    mass: float = spec(11.3, "kg", "drone mass", gt=0)
    inertia: Mat3 = spec(
        ((4.53, 0.0, -1.35), (0.0, 3.28, 0.0), (-1.35, 0.0, 5.49)),
        "kg m^2",
        "inertia matrix about the centre of gravity in B (symmetric, positive definite)",
    )
    chord: float = spec(0.18, "m", "aerodynamic chord (pitch reference length)", gt=0)
    span: float = spec(1.17, "m", "wing span (roll and yaw reference length)", gt=0)
    wing_surface: float = spec(0.21, "m^2", "reference surface S of the lumped coefficients", gt=0)
    tether_attachment: Vec3 = spec((-1.0, 0.0, 0.0), "m", "tether attachment point in B")

    def check(self) -> None:
        inertia = np.array(self.inertia, dtype=float)
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ConfigError("drone.inertia: must be a symmetric 3x3 matrix (kg m^2)")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() <= 0:
            raise ConfigError(
                f"drone.inertia: must be positive definite (smallest eigenvalue {eig.min():.4g})"
            )
        # A rigid body's principal moments obey the triangle inequality.
        if any(2 * e > eig.sum() + 1e-12 for e in eig):
            raise ConfigError("drone.inertia: principal moments violate the triangle inequality")


@dataclass(frozen=True)
class Propellers:
    max_speed: float = spec(12000.0, "rpm", "maximum rotor speed", gt=0)
    thrust_coeff: float = spec(
        1.1e-6, "N/rpm^2", "thrust coefficient b (thrust = b w^2 without axial inflow)", gt=0
    )
    drag_coeff: float = spec(
        2.04e-8, "N m/rpm^2", "drag-torque coefficient c (c w^2 without axial inflow)", gt=0
    )
    zero_thrust_pitch: float = spec(
        0.0,
        "m",
        "axial advance per revolution at which a rotor's thrust vanishes: thrust b w (w - 2 pi V / "
        "p) at axial inflow V (not in the paper: awe_core/propeller_inflow.py). 0: thrust b w^2 "
        "at any inflow, the paper's model",
        ge=0,
    )
    zero_torque_pitch: float = spec(
        0.0,
        "m",
        "axial advance per revolution at which a rotor's drag torque vanishes: c w (w - 2 pi V / "
        "p) (not in the paper). 0: c w^2 at any inflow",
        ge=0,
    )
    # Rotor j centre in B (x towards the upper wing, y, z). Lower rotors 1, 3; upper rotors 2, 4.
    positions: tuple[Vec3, Vec3, Vec3, Vec3] = spec(
        (
            (-0.395, 0.632, 0.0),
            (0.585, -0.632, 0.0),
            (-0.395, -0.632, 0.0),
            (0.585, 0.632, 0.0),
        ),
        "m",
        "rotor positions in B relative to the centre of gravity",
    )
    spin: tuple[float, float, float, float] = spec(
        (1.0, 1.0, -1.0, -1.0),
        "-",
        "spin sign s_j: rotor angular momentum is s_j J_p w_j along z_B, reaction torque -s_j c w^2",
        ge=-1,
        le=1,
    )
    motor_time_constant: float = spec(
        0.01,
        "s",
        "first-order motor lag (not in the paper, whose rotor speeds are inputs: the rate pole 40 "
        "needs motors several times faster; docs/control.md)",
        gt=0,
    )
    rotor_inertia: float = spec(
        5.0e-4, "kg m^2", "rotor + motor inertia about its axis (not in the paper)", ge=0
    )

    def check(self) -> None:
        if any(abs(s) != 1.0 for s in self.spin):
            raise ConfigError("propellers.spin: each entry must be +1 or -1")
        if self.zero_torque_pitch > 0.0 and self.zero_thrust_pitch == 0.0:
            raise ConfigError(
                "propellers.zero_torque_pitch: needs propellers.zero_thrust_pitch > 0 (a torque "
                "falling with the inflow under a thrust that does not would push for nothing)"
            )
        eta = best_propulsive_efficiency(
            self.thrust_coeff, self.drag_coeff, self.zero_thrust_pitch, self.zero_torque_pitch
        )
        if eta > 1.0:
            # constant torque (zero_torque_pitch 0) gives the lowest efficiency for a thrust pitch
            advice = (
                "lower zero_thrust_pitch"
                if self.zero_torque_pitch == 0.0
                else "lower zero_thrust_pitch, or raise zero_torque_pitch (0: constant torque)"
            )
            raise ConfigError(
                f"propellers.zero_thrust_pitch, zero_torque_pitch: the rotors would push with a "
                f"propulsive efficiency T V / (Q w) of up to {eta:.3g} (must be <= 1): {advice} "
                f"(got {self.zero_thrust_pitch:g} m and {self.zero_torque_pitch:g} m)"
            )


@dataclass(frozen=True)
class Aero:
    enabled: bool = spec(True, "-", "aerodynamic forces and moments on/off")
    table_file: str = spec(
        "", "-", "coefficient table JSON (empty: the packaged sim/data/aero_coefficients.json)"
    )
    cm_alpha: float = spec(-0.8, "1/rad", "pitch stiffness dCm/dalpha about y_B (stable < 0)", le=0)
    cm0: float = spec(0.0, "-", "pitch moment coefficient at alpha = alpha_m0")
    alpha_m0: float = spec(
        0.1745, "rad", "angle of attack of zero pitch moment (aerodynamic trim)", ge=-1, le=1
    )
    cn_beta: float = spec(
        0.25, "1/rad", "weathercock stiffness: yaw moment into the wind per side-slip", ge=0
    )
    cl_beta: float = spec(-0.05, "1/rad", "roll moment per side-slip (dihedral effect)", le=0)
    cl_p: float = spec(-0.5, "-", "roll damping per p b/(2V)", le=0)
    cm_q: float = spec(-8.0, "-", "pitch damping per q c/(2V)", le=0)
    cn_r: float = spec(-0.3, "-", "yaw damping per r b/(2V)", le=0)
    surface_authority: Vec3 = spec(
        (0.12, 0.6, 0.25),
        "-",
        "control-surface moment coefficient per unit deflection about x_B, y_B, z_B "
        "(x_B, z_B on span, y_B on chord)",
        ge=0,
    )
    min_airspeed: float = spec(
        0.1,
        "m/s",
        "below this apparent speed aerodynamic angles are not defined (forces ~ 0)",
        gt=0,
    )


@dataclass(frozen=True)
class Tether:
    enabled: bool = spec(True, "-", "tether force and drag on/off")
    max_length: float = spec(500.0, "m", "maximum tether length", gt=0)
    initial_length: float = spec(5.0, "m", "unrolled tether length at start", gt=0)
    diameter: float = spec(0.83e-3, "m", "tether diameter", gt=0)
    max_elongation: float = spec(0.01, "-", "relative elongation at the breaking force", gt=0, lt=1)
    breaking_force: float = spec(
        1600.0, "N", "breaking force F_max (not in the paper: 0.83 mm UHMWPE)", gt=0
    )
    smoothing_elongation: float = spec(
        1.0e-4, "-", "eps_0 of the smooth slack law (paper eq. stiffness2)", gt=0, lt=0.01
    )
    drag_coeff: float = spec(1.0, "-", "tether section drag coefficient c_D,l", ge=0)
    drag_factor: float = spec(
        0.25,
        "-",
        "equivalent drag at the drone = factor c_D,l d L / S (1/4 from the moment balance; "
        "the paper prints 1/8)",
        ge=0,
    )
    damping_time: float = spec(
        0.0, "s", "Kelvin-Voigt damping time tau: F = k (eps + tau deps/dt) when taut", ge=0
    )

    def check(self) -> None:
        if self.initial_length > self.max_length:
            raise ConfigError(
                f"tether.initial_length: must be <= tether.max_length ({self.max_length} m)"
            )


@dataclass(frozen=True)
class Winch:
    radius: float = spec(0.159, "m", "drum radius r_w", gt=0)
    inertia: float = spec(0.2, "kg m^2", "drum + motor inertia J", gt=0)
    friction: float = spec(0.01, "N m s", "viscous friction beta_f", ge=0)
    max_torque: float = spec(300.0, "N m", "motor torque limit (not in the paper)", gt=0)
    max_power: float = spec(5000.0, "W", "motor power limit |T w| (not in the paper)", gt=0)


@dataclass(frozen=True)
class Wind:
    speed: float = spec(7.0, "m/s", "mean wind speed along x_F at the reference height", ge=0)
    shear_exponent: float = spec(0.0, "-", "power-law shear exponent (0: uniform wind)", ge=0, le=1)
    reference_height: float = spec(10.0, "m", "height of the mean wind speed", gt=0)
    min_height: float = spec(
        1.0, "m", "below this height the sheared wind is held at its value here", gt=0
    )
    turbulence_intensity: float = spec(
        0.0, "-", "std of the turbulent x_F component / mean speed (0: none)", ge=0, le=1
    )
    turbulence_length: float = spec(100.0, "m", "integral length scale of the turbulence", gt=0)
    turbulence_seed: int = spec(0, "-", "seed of the turbulence realisation", ge=0)
    turbulence_modes: int = spec(64, "-", "number of random Fourier modes", ge=1, le=4096)


@dataclass(frozen=True)
class Ground:
    enabled: bool = spec(True, "-", "ground contact on/off")
    stiffness: float = spec(2.0e4, "N/m", "contact stiffness of each landing-gear point", gt=0)
    damping: float = spec(600.0, "N s/m", "contact damping of each landing-gear point", ge=0)
    friction: float = spec(0.6, "-", "Coulomb friction coefficient on the pad", ge=0)
    slip_speed: float = spec(0.01, "m/s", "regularisation speed of the friction law", gt=0)
    gear_half_x: float = spec(0.5, "m", "contact box corners at x_B = +-this", gt=0)
    gear_half_y: float = spec(0.6, "m", "contact box corners at y_B = +-this", gt=0)
    gear_height: float = spec(
        0.3, "m", "contact box corners at z_B = +-this (the lower four are the landing gear)", gt=0
    )


@dataclass(frozen=True)
class Simulation:
    physics_rate: float = spec(1000.0, "Hz", "fixed RK4 step rate of the plant", ge=10, le=100000)
    log_rate: float = spec(50.0, "Hz", "time-series log rate (must divide control.rate_hz)", gt=0)

    def check(self) -> None:
        if self.log_rate > self.physics_rate:
            raise ConfigError(
                f"simulation.log_rate: must be <= simulation.physics_rate ({self.physics_rate} Hz)"
            )


@dataclass(frozen=True)
class Control:
    """Flight-software control: the paper's pole table (table controllers_poles) and the limits.

    Poles are continuous-time closed-loop pole magnitudes [rad/s]; every gain is computed from them
    in code (firmware_py/gains.py, docs/control.md).
    """

    rate_hz: float = spec(250.0, "Hz", "fixed rate of the flight-software loop", ge=10, le=2000)
    pole_rates: float = spec(40.0, "rad/s", "low-level rotation (body-rate) loop pole", gt=0)
    pole_thrust: float = spec(20.0, "rad/s", "low-level thrust (vertical-speed) loop pole", gt=0)
    pole_hover_attitude: float = spec(5.0, "rad/s", "hover attitude and altitude pole", gt=0)
    pole_hover_speed: float = spec(1.0, "rad/s", "hover horizontal speed loop pole", gt=0)
    pole_hover_position: float = spec(0.2, "rad/s", "hover horizontal position loop pole", gt=0)
    pole_flight_altitude: float = spec(
        10.0, "rad/s", "free-flight altitude pole (paper); see docs/control.md", gt=0
    )
    pole_tethered_attitude: float = spec(5.0, "rad/s", "taut-tether attitude pole", gt=0)
    lqr_angle_weight: float = spec(
        100.0, "1/rad^2", "free-flight LQR state weight on each Euler-angle error", gt=0
    )
    lqr_rate_weight: float = spec(1.0, "s^2/rad^2", "free-flight LQR weight on body rates", ge=0)
    lqr_input_weight: float = spec(
        1.0, "s^2/rad^2", "free-flight LQR weight on the rate references", gt=0
    )
    max_tilt: float = spec(
        0.75,
        "rad",
        "hover: largest tilt of the thrust axis (0.6 let gusts of 15 m/s push the landing sideways "
        "onto the pad, docs/control.md)",
        gt=0,
        lt=1.5,
    )
    max_hover_speed: float = spec(5.0, "m/s", "hover: largest horizontal speed reference", gt=0)
    max_climb_rate: float = spec(3.0, "m/s", "largest climb rate reference", gt=0)
    max_descent_rate: float = spec(1.5, "m/s", "largest descent rate reference", gt=0)
    max_body_rate: float = spec(2.0, "rad/s", "largest body-rate reference", gt=0)
    max_hover_yaw_rate: float = spec(
        0.3,
        "rad/s",
        "hover: largest yaw-rate reference (rotor drag torques give only a few N m about z_B)",
        gt=0,
    )
    disturbance_time_constant: float = spec(
        0.3, "s", "low-pass time constant of the disturbance-acceleration observer", gt=0
    )
    flight_speed: float = spec(28.0, "m/s", "free-flight airspeed reference", gt=0)
    flight_path_separation: float = spec(
        4.0, "-", "free flight: altitude loop this many times slower than the climb-rate loop", ge=2
    )
    max_sideslip: float = spec(
        0.25, "rad", "free flight: largest side-slip (heading lead) for yaw-based turns", gt=0
    )
    flight_max_alpha: float = spec(
        0.22,
        "rad",
        "free flight: angle-of-attack limit, the pitch reference is held where the angle of "
        "attack would reach it (the tables' c_L maximum is at 12.9 deg; pi/2: off)",
        gt=0,
        le=math.pi / 2,
    )
    course_gain: float = spec(
        1.0, "-", "free flight: heading lead per rad of course error (then limited)", gt=0
    )
    design_cl0: float = spec(0.32, "-", "flight software's lift model: cL at alpha = 0")
    design_cla: float = spec(9.3, "1/rad", "flight software's lift model: dcL/dalpha", gt=0)
    waypoint_radius: float = spec(25.0, "m", "free flight: a waypoint is reached within this", gt=0)
    waypoint_lookahead: float = spec(
        60.0, "m", "free flight: the course aims this far ahead along the current leg", gt=0
    )
    transition_time: float = spec(
        4.0, "s", "hover -> flight: time to pitch the nose over by 90 deg", gt=0
    )
    back_transition_time: float = spec(
        3.0, "s", "flight -> hover: time to pitch the nose up by 90 deg", gt=0
    )
    hover_engage_airspeed: float = spec(
        10.0, "m/s", "flight -> hover: the hover cascade engages below this airspeed", gt=0
    )
    hover_engage_ground_speed: float = spec(
        5.0,
        "m/s",
        "flight -> hover: the hover cascade also engages below this speed over the ground (a "
        "drone held in a strong wind by a braked tether keeps the wind's airspeed)",
        gt=0,
    )
    transition_min_airspeed: float = spec(
        22.0, "m/s", "hover -> flight: free flight engages above this airspeed", gt=0
    )
    flight_speed_gain: float = spec(
        0.5, "1/s", "free flight: thrust per airspeed error, as acceleration per m/s", gt=0
    )


@dataclass(frozen=True)
class LowForce:
    """Winch low-force controller (paper section "Low tether force")."""

    extra_length: float = spec(3.0, "m", "Delta L: tether kept this much longer than |p|", ge=0)
    natural_frequency: float = spec(
        3.0, "rad/s", "closed-loop natural frequency of the length loop", gt=0
    )
    damping_ratio: float = spec(1.0, "-", "closed-loop damping ratio of the length loop", gt=0)
    max_reel_in_speed: float = spec(
        22.0,
        "m/s",
        "reel-in speed bound: the speed command saturates here (no slack snatch); above the "
        "drone's inward speed in hover, landing and free-flight reentry",
        gt=0,
    )
    end_deceleration: float = spec(
        1.0,
        "m/s^2",
        "reel-out bound near the tether's end: the speed command stays below sqrt(2 a (L_max - L)),"
        " so that the drum stops at tether.max_length braking at most this hard, instead of the "
        "tether snapping taut there behind a drone blown away; 0: no bound",
        ge=0,
    )
    rate_hz: float = spec(
        125.0,
        "Hz",
        "fixed rate of the winch controller (on flight-software instants keeps lockstep fast)",
        ge=1,
        le=2000,
    )


@dataclass(frozen=True)
class Tethered:
    """Taut-tether flight: figure of eight by switching target points (paper section
    "Taut-tether flight controller")."""

    target_azimuth: float = spec(0.52, "rad", "azimuth of the side target points (+-)", gt=0)
    target_elevation: float = spec(0.55, "rad", "elevation of the target points", gt=0, lt=1.5)
    switch_azimuth: float = spec(
        0.35, "rad", "the target switches side when |azimuth| exceeds this", gt=0
    )
    switch_elevation_margin: float = spec(
        0.05,
        "rad",
        "the target switches side only within this of the target elevation (or past the target "
        "azimuth)",
        ge=0,
    )
    down_loop_min_height: float = spec(
        120.0,
        "m",
        "a down-loop needs this height above the ground station: its drop (about twice the "
        "smallest turn radius, 95 m median) and room below it; lower, the loop turns upwards",
        ge=0,
    )
    thrust: float = spec(
        10.0, "N", "rotor thrust along the nose in taut-tether flight (room for moments)", ge=0
    )
    min_airspeed: float = spec(
        30.0,
        "m/s",
        "speed floor: below this airspeed the rotors push along the nose (0: never)",
        ge=0,
    )
    max_thrust: float = spec(
        60.0, "N", "largest rotor thrust of the speed floor in taut-tether flight", ge=0
    )
    max_turn_rate: float = spec(
        2.0, "rad/s", "largest rate of the heading (psi_L) about the tether", gt=0
    )
    max_sideslip: float = spec(
        0.25, "rad", "largest lead of the nose over the velocity (below lateral-wing stall)", gt=0
    )
    lead_gain: float = spec(
        1.0, "-", "scale of the side-slip the side-force design model asks for", gt=0
    )
    design_side_force_slope: float = spec(
        8.0,
        "1/rad",
        "flight software's side-force model: |dc_S/dbeta| on the wing surface (lateral wings)",
        gt=0,
    )
    pitch_offset: float = spec(
        0.0,
        "rad",
        "theta_L reference: pitch of the body against the tether, which sets the angle of attack "
        "(the paper keeps 0)",
        ge=-0.5,
        le=0.5,
    )
    max_alpha: float = spec(
        0.22,
        "rad",
        "angle-of-attack limit: above it the body pitches nose-down against the tether (the "
        "tables' c_L maximum is at 12.9 deg; pi/2: off)",
        gt=0,
        le=math.pi / 2,
    )
    loops: str = spec(
        "down", "-", "turn direction at the sides of the figure of eight", choices=("down", "up")
    )


@dataclass(frozen=True)
class WinchControl:
    """Winch generation and taut-tether reentry laws (paper section "Ground station control")."""

    generation_lift_coeff: float = spec(
        1.8, "-", "generation law: lumped lift coefficient C_L of the traction phase", gt=0
    )
    generation_glide_ratio: float = spec(
        8.0, "-", "generation law: equivalent glide ratio E_eq (tether drag included)", gt=0
    )
    min_force: float = spec(150.0, "N", "generation: lower tether-force limit", ge=0)
    max_force: float = spec(
        1100.0, "N", "generation/reentry: upper tether-force limit (below breaking)", gt=0
    )
    force_limit_gain: float = spec(
        0.05, "N m/N", "torque per N by which the force leaves its limits", gt=0
    )
    generation_max_reel_in_speed: float = spec(
        0.0,
        "m/s",
        "generation: fastest reel-in to hold min_force, scaled by F/min_force (a slack tether "
        "is not reeled in; 0: the drum stops instead)",
        ge=0,
    )
    reentry_speed: float = spec(
        -3.0,
        "m/s",
        "taut-tether reentry: reel-speed reference (< 0 reels in) outside the rotation and "
        "climb-descend strategies",
        lt=0,
    )
    rotation_reentry_speed: float = spec(
        -0.7,
        "m/s",
        "rotation reentry: reel-speed reference (< 0 reels in), tuned for one full turn",
        lt=0,
    )
    climb_descend_reentry_speed: float = spec(
        -1.5,
        "m/s",
        "climb-descend reentry: reel-speed reference (< 0 reels in), tuned for cycle power",
        lt=0,
    )
    reentry_speed_gain: float = spec(
        40.0, "N m s/m", "taut-tether reentry: torque per m/s of reel-speed error", gt=0
    )
    rate_hz: float = spec(
        125.0,
        "Hz",
        "fixed rate of the winch controller (on flight-software instants keeps lockstep fast)",
        ge=1,
        le=2000,
    )

    def check(self) -> None:
        if self.min_force >= self.max_force:
            raise ConfigError("winch_control.min_force: must be < winch_control.max_force")


@dataclass(frozen=True)
class Supervisor:
    """Phase state machine (paper section "Supervisory controller and transition management")."""

    strategy: str = spec(
        "free-flight",
        "-",
        "reentry strategy",
        choices=("free-flight", "rotation", "climb-descend"),
    )
    cycles: int = spec(2, "-", "pumping cycles before landing", ge=1, le=1000)
    cut_in_wind: float = spec(4.0, "m/s", "take-off only at or above this wind speed", ge=0)
    cut_out_wind: float = spec(
        13.0,
        "m/s",
        "take-off only at or below this wind, land when it exceeds this; every strategy completes "
        "with 20 m of clearance up to 1 m/s above it, where a wind abort lands (docs/workbench.md)",
        gt=0,
    )
    takeoff_altitude: float = spec(30.0, "m", "hover altitude after take-off", gt=0)
    start_distance: float = spec(
        280.0, "m", "distance from the ground station of the generation start point", gt=0
    )
    start_elevation: float = spec(
        0.75, "rad", "elevation of the generation start point (43 deg)", gt=0, lt=1.5
    )
    start_azimuth: float = spec(
        -0.35,
        "rad",
        "azimuth of the generation start point; the crosswind dash of the transition then "
        "crosses the middle (towards + azimuth)",
        ge=-1.0,
        le=1.0,
    )
    traction_end_length: float = spec(
        360.0, "m", "traction ends when the tether reaches this length", gt=0
    )
    traction_end_sink_rate: float = spec(
        0.0,
        "m/s",
        "traction ends (at traction_end_length) only while the drone sinks no faster than this: "
        "not in the dive of a down-loop, out of which the slack-tether reentry cannot pull up",
        ge=0,
    )
    traction_end_overrun: float = spec(
        15.0,
        "m",
        "traction ends at traction_end_length plus this whatever the sink rate, so that a drone "
        "that keeps sinking does not hold the traction (a dive reeled out at most 9.5 m, 4-14 m/s)",
        ge=0,
    )
    reentry_end_length: float = spec(
        280.0, "m", "reentry ends when the tether is back to this length", gt=0
    )
    tethered_min_airspeed: float = spec(
        18.0, "m/s", "transition -> taut tether: engage above this airspeed", gt=0
    )
    landing_glide_altitude: float = spec(
        50.0, "m", "landing: glide down to about this altitude before the transition", gt=0
    )
    landing_glide_slope: float = spec(
        0.12,
        "-",
        "landing glide: its altitude reference rises by this much per m of horizontal distance "
        "from the pad (a cone: the glide gets down near the pad; 0: level, wherever it is)",
        ge=0,
        le=0.5,
    )
    reentry_glide_azimuth: float = spec(
        1.2,
        "rad",
        "free-flight reentry: azimuth of the glide's aim point (on the side the drone is on)",
        gt=0,
        lt=3.1,
    )
    reentry_glide_distance: float = spec(
        150.0, "m", "free-flight reentry: horizontal distance of the aim point", ge=0
    )
    reentry_glide_altitude: float = spec(
        150.0, "m", "free-flight reentry: altitude reference of the glide", gt=0
    )
    rotation_elevation: float = spec(
        0.45, "rad", "rotation reentry: elevation of the target running round", gt=0, lt=1.5
    )
    rotation_lead: float = spec(
        0.5, "rad", "rotation reentry: azimuth lead of the target ahead of the drone", gt=0, lt=3
    )
    climb_descend_elevation: float = spec(
        1.13, "rad", "climb-descend reentry: elevation of the figure's targets", gt=0, lt=1.5
    )
    climb_descend_azimuth: float = spec(
        1.5,
        "rad",
        "climb-descend reentry: azimuth of the figure's side targets (+-); past it the target "
        "switches side whatever the elevation, so it leaves the climb room to pass 60 deg",
        gt=0,
    )
    climb_descend_switch_azimuth: float = spec(
        0.8, "rad", "climb-descend reentry: the target switches side past this azimuth", gt=0
    )
    climb_descend_loops: str = spec(
        "down",
        "-",
        "climb-descend reentry: turn direction at the sides of the high figure of eight",
        choices=("down", "up"),
    )
    rate_hz: float = spec(
        25.0,
        "Hz",
        "fixed rate of the supervisor (must divide control.rate_hz and the winch rate)",
        ge=1,
        le=1000,
    )
    # the gates' thresholds (docs/supervisor.md, "Gates"), each named after what it bounds
    altitude_tolerance: float = spec(
        1.0,
        "m",
        "gate ALTITUDE_REACHED: the take-off altitude counts as reached this far below",
        ge=0,
    )
    start_radius: float = spec(
        5.0, "m", "gate AT_START_POINT: largest distance from the generation start point", gt=0
    )
    start_progress_time: float = spec(
        60.0,
        "s",
        "the mission aborts when the hover to the start point has come no start_radius closer for "
        "this long (a wind aloft stronger than the hover holds; in gusts an approach may wait "
        "minutes for a lull, docs/supervisor.md); 0: never",
        ge=0,
    )
    hold_max_speed: float = spec(
        1.0,
        "m/s",
        "gates AT_START_POINT, ABOVE_PAD: largest speed for a position to count as held",
        gt=0,
    )
    slack_max_force: float = spec(
        20.0, "N", "gate TETHER_SLACK_OK: largest tether force of a slack tether", ge=0
    )
    slack_length_tolerance: float = spec(
        2.0,
        "m",
        "gate TETHER_SLACK_OK: the tether may exceed the drone's distance by "
        "low_force.extra_length plus this",
        ge=0,
    )
    taut_min_force: float = spec(
        50.0,
        "N",
        "gate TETHER_TAUT and the tether-break watch: smallest force of a taut tether (above "
        "slack_max_force, below winch_control.min_force)",
        gt=0,
    )
    glide_end_margin: float = spec(
        5.0,
        "m",
        "gate GLIDE_ALTITUDE_REACHED (and the aborts from flight): the landing glide ends this "
        "far above landing_glide_altitude",
        ge=0,
    )
    pad_radius: float = spec(
        2.0, "m", "gate ABOVE_PAD: largest horizontal distance from the pad", gt=0
    )
    wind_abort_time: float = spec(
        10.0,
        "s",
        "the mission aborts once the ground station's wind has stayed outside the cut-in/cut-out "
        "window this long (one gust sample does not end it)",
        ge=0,
    )
    cut_out_gust: float = spec(
        15.0,
        "m/s",
        "take-off only while the ground station's gust estimate (mean + 2 standard deviations of "
        "its wind over gust_window) is at or below this, and land once it has stayed above it "
        "for wind_abort_time: about the wind the hover holds (docs/workbench.md); 0: off",
        ge=0,
    )
    gust_window: float = spec(
        60.0, "s", "sliding window of the gust estimate (cut_out_gust)", gt=0, le=MAX_GUST_WINDOW
    )

    def check(self) -> None:
        if self.slack_max_force >= self.taut_min_force:
            raise ConfigError("supervisor.slack_max_force: must be < supervisor.taut_min_force")
        if self.cut_in_wind >= self.cut_out_wind:
            raise ConfigError("supervisor.cut_in_wind: must be < supervisor.cut_out_wind")
        if 0.0 < self.cut_out_gust < self.cut_out_wind:
            raise ConfigError(
                "supervisor.cut_out_gust: must be >= supervisor.cut_out_wind (a gust estimate is "
                "never below the wind it sits on), or 0 to turn it off"
            )
        if self.reentry_end_length >= self.traction_end_length:
            raise ConfigError(
                "supervisor.reentry_end_length: must be < supervisor.traction_end_length"
            )


@dataclass(frozen=True)
class Stack:
    """The multi-process stack's links (docs/links.md). ``--instance N`` adds N to every port."""

    host: str = spec(
        "127.0.0.1", "-", "address every link binds and connects to (loopback by default)"
    )
    system_id: int = spec(1, "-", "MAVLink system id of the vehicle", ge=1, le=255)
    hil_port: int = spec(4560, "-", "UDP port of the simulator's HIL endpoint", ge=1024, le=65000)
    ground_port: int = spec(
        14580, "-", "UDP port of the flight software's supervisor link", ge=1024, le=65000
    )
    zenoh_port: int = spec(
        7447, "-", "TCP port of the Zenoh hub (the winch controller listens)", ge=1024, le=65000
    )
    gcs_port: int = spec(
        14550,
        "-",
        "UDP port the vehicle sends its telemetry to for ground stations (QGroundControl)",
        ge=1024,
        le=65000,
    )
    api_port: int = spec(
        14540,
        "-",
        "UDP port the vehicle sends its telemetry to for API clients (MAVSDK)",
        ge=1024,
        le=65000,
    )
    key_prefix: str = spec("awe/sys1", "-", "prefix of every Zenoh key expression")
    lockstep_timeout: float = spec(
        10.0, "s", "lockstep: longest wait for a peer's message before giving up", gt=0
    )
    lockstep_spin: float = spec(
        0.001,
        "s",
        "lockstep at a real-time priority: a wait on a MAVLink link polls this long, yielding "
        "the CPU at each try, before it sleeps; an answer within it is taken without the wake-up "
        "of a sleeping process (0: sleep at once; not used in real time nor without the priority)",
        ge=0,
        le=0.1,
    )
    realtime_max_command_age: float = spec(
        0.02,
        "s",
        "real time: the plant waits for a late flight software (simulated time slips behind the "
        "wall clock) while its newest actuator command is older than this in simulated time "
        "(0: never waits, the plant runs on the last command)",
        ge=0,
    )
    realtime_priority: int = spec(
        10,
        "-",
        "SCHED_FIFO priority of the stack's processes, where the OS allows it (0: normal scheduling)",
        ge=0,
        le=99,
    )
    startup_timeout: float = spec(
        120.0, "s", "longest wait for the other components to come up", gt=0
    )

    def check(self) -> None:
        if self.zenoh_protocol == "tls" and not self.zenoh_config_file:
            raise ConfigError(
                "stack.zenoh_protocol: tls needs stack.zenoh_config_file (the certificates)"
            )

    zenoh_protocol: str = spec(
        "tcp",
        "-",
        "transport of the Zenoh links: tcp, or tls (certificates in stack.zenoh_config_file)",
        choices=("tcp", "tls"),
    )
    zenoh_config_file: str = spec(
        "",
        "-",
        "Zenoh config file (JSON5) the stack's own settings go over: TLS certificates, "
        "access_control (docs/links.md; empty: none)",
    )
    signing_key_file: str = spec(
        "",
        "-",
        "MAVLink 2 signing of the ground-tool links: key file, a passphrase line (SHA-256, as "
        "MAVProxy) or 32 raw bytes; made by awe-sitl keygen (empty: no signing)",
    )


@dataclass(frozen=True)
class Steering:
    """Parameters of the steering-authority analysis (paper table radius_analysis_parameters)."""

    lateral_surface: float = spec(0.21, "m^2", "lateral wings' surface S_right + S_left", gt=0)
    lateral_lift_coeff: float = spec(1.0, "-", "lateral wings' lift coefficient", gt=0)
    mass: float = spec(11.0, "kg", "drone mass of the analysis", gt=0)
    main_surface: float = spec(0.21, "m^2", "upper + lower wing surface (roll-based)", gt=0)
    main_lift_coeff: float = spec(1.0, "-", "main wings' lift coefficient (roll-based)", gt=0)
    roll_angle: float = spec(30.0, "deg", "bank angle of roll-based steering", gt=0, le=90)
    surface_factors: tuple[float, float, float] = spec(
        (1.0, 2.0, 4.0), "-", "lateral-surface multiples for the sensitivity figure", gt=0
    )
    speed_min: float = spec(1.0, "m/s", "lowest front speed of the curves", gt=0)
    speed_max: float = spec(60.0, "m/s", "highest front speed of the curves", gt=0)
    speed_step: float = spec(1.0, "m/s", "speed step of the curves", gt=0)

    def check(self) -> None:
        if self.speed_max <= self.speed_min:
            raise ConfigError("steering.speed_max: must be > steering.speed_min")


@dataclass(frozen=True)
class PlantDemo:
    """The default job until a mission can be flown: hang under hover thrust, then fall."""

    height: float = spec(10.0, "m", "initial height of the centre of gravity", gt=0)
    wind_speed: float = spec(
        0.0, "m/s", "wind of the demo (replaces wind.speed: open-loop trim drifts in wind)", ge=0
    )
    hover_time: float = spec(5.0, "s", "time under hover-trim rotor speeds", ge=0)
    duration: float = spec(12.0, "s", "total simulated time", gt=0)

    def check(self) -> None:
        if self.duration <= self.hover_time:
            raise ConfigError("plant_demo.duration: must be > plant_demo.hover_time")


@dataclass(frozen=True)
class PlantErrors:
    """Model errors of the plant: the simulated drone differs from the parameters the controllers
    design on (Monte Carlo sweeps, docs/workbench.md). The plant alone applies them."""

    mass_scale: float = spec(1.0, "-", "plant mass = drone.mass x this", gt=0)
    inertia_scale: Vec3 = spec(
        (1.0, 1.0, 1.0), "-", "plant inertia = S drone.inertia S, S = diag(sqrt(scale))", gt=0
    )
    lift_scale: float = spec(1.0, "-", "plant c_L = table c_L x this", gt=0)
    drag_offset: float = spec(0.0, "-", "plant c_D = table c_D + this", ge=-0.05, le=1)
    cg_offset: Vec3 = spec(
        (0.0, 0.0, 0.0),
        "m",
        "centre of gravity shift in B: the rotors and the tether attachment sit this much less "
        "far along B (aerodynamic moments stay about the CG)",
    )
    rotor_pitch_scale: float = spec(
        1.0,
        "-",
        "plant zero-thrust and zero-torque pitches = propellers.zero_thrust_pitch, "
        "zero_torque_pitch x this (no effect while they are 0)",
        gt=0,
    )


NEVER = -1.0  # a fault time < 0: the fault never happens


@dataclass(frozen=True)
class Faults:
    """Injected faults (docs/reliability.md), all off by default. ``--fault NAME=VALUE`` is
    ``--set faults.NAME=VALUE``. Times are simulated seconds from the start of the run: a run's
    summary.json gives its phase times, and lockstep and in-process flights are deterministic."""

    seed: int = spec(
        0, "-", "seed of every random fault (packet loss, duplication, reordering)", ge=0
    )
    ground_loss: float = spec(
        0.0, "-", "MAVLink ground links: probability that a datagram is dropped", ge=0, le=1
    )
    ground_delay: float = spec(0.0, "s", "MAVLink ground links: added latency", ge=0, le=10)
    ground_duplicate: float = spec(
        0.0, "-", "MAVLink ground links: probability that a datagram is sent twice", ge=0, le=1
    )
    ground_reorder: float = spec(
        0.0,
        "-",
        "MAVLink ground links: probability that a datagram is held back behind the next one",
        ge=0,
        le=1,
    )
    hil_loss: float = spec(
        0.0, "-", "MAVLink HIL link: probability that a datagram is dropped", ge=0, le=1
    )
    hil_delay: float = spec(0.0, "s", "MAVLink HIL link: added latency", ge=0, le=10)
    hil_duplicate: float = spec(
        0.0, "-", "MAVLink HIL link: probability that a datagram is sent twice", ge=0, le=1
    )
    hil_reorder: float = spec(
        0.0,
        "-",
        "MAVLink HIL link: probability that a datagram is held back behind the next one",
        ge=0,
        le=1,
    )
    zenoh_loss: float = spec(
        0.0, "-", "Zenoh: probability that a published message is dropped", ge=0, le=1
    )
    zenoh_delay: float = spec(0.0, "s", "Zenoh: added latency of every message", ge=0, le=10)
    kill_winch_time: float = spec(
        NEVER, "s", "the winch controller is killed (SIGKILL) at this simulated time (<0: never)"
    )
    restart_winch_after: float = spec(
        NEVER,
        "s",
        "wall-clock delay before the launcher restarts a killed winch controller (<0: never)",
    )
    kill_supervisor_time: float = spec(
        NEVER, "s", "the supervisor is killed (SIGKILL) at this simulated time (<0: never)"
    )
    restart_supervisor_after: float = spec(
        NEVER, "s", "wall-clock delay before the launcher restarts a killed supervisor (<0: never)"
    )
    gust_amplitude: float = spec(
        0.0, "m/s", "peak of a 1-cosine gust added to the wind speed along x_F", ge=-20, le=20
    )
    gust_start: float = spec(NEVER, "s", "simulated time the gust starts (<0: no gust)")
    gust_duration: float = spec(10.0, "s", "length of the 1-cosine gust", gt=0)
    tether_break_time: float = spec(
        NEVER, "s", "the tether breaks at this simulated time (<0: never)"
    )


@dataclass(frozen=True)
class Failsafe:
    """What the stack does when a link or a component is lost (docs/reliability.md)."""

    ground_link_timeout: float = spec(
        5.0, "s", "a ground tool seen before and silent this long: ground link lost", gt=0
    )
    ground_link_action: str = spec(
        "continue",
        "-",
        "on ground-link loss: go on with the mission, or land",
        choices=("continue", "land"),
    )
    supervisor_timeout: float = spec(
        1.0, "s", "no supervisor message this long: supervisor lost, keep a safe state", gt=0
    )
    supervisor_land_delay: float = spec(
        10.0,
        "s",
        "supervisor lost this long: transition to hover and land on the spot below",
        ge=0,
    )
    winch_timeout: float = spec(
        0.5,
        "s",
        "no torque command this long: winch controller lost, the drive holds tension",
        gt=0,
    )
    winch_hold_force: float = spec(
        300.0,
        "N",
        "largest tension of the failsafe tension hold on a taut tether (winch controller or "
        "supervisor lost)",
        ge=0,
    )
    winch_slack_hold_force: float = spec(
        20.0,
        "N",
        "largest tension of the failsafe tension hold once the tether was slack "
        "(tether_break_force, tether_break_time): a hovering drone is not pulled",
        ge=0,
    )
    tether_break_force: float = spec(
        20.0, "N", "taut-tether phases: tether force below this means slack or broken", ge=0
    )
    tether_break_time: float = spec(
        8.0,
        "s",
        "taut-tether phases: force below tether_break_force this long is a break (normal "
        "tractions go slack up to 5.7 s at 9 m/s)",
        gt=0,
    )
    tether_pull_time: float = spec(
        1.0,
        "s",
        "a phase that begins slack is watched for a break once the tether has pulled with "
        "supervisor.taut_min_force this long without interruption (a snatch is no pull)",
        ge=0,
    )


@dataclass(frozen=True)
class Params:
    environment: Environment = field(default_factory=Environment)
    drone: Drone = field(default_factory=Drone)
    propellers: Propellers = field(default_factory=Propellers)
    aero: Aero = field(default_factory=Aero)
    tether: Tether = field(default_factory=Tether)
    winch: Winch = field(default_factory=Winch)
    wind: Wind = field(default_factory=Wind)
    ground: Ground = field(default_factory=Ground)
    simulation: Simulation = field(default_factory=Simulation)
    control: Control = field(default_factory=Control)
    low_force: LowForce = field(default_factory=LowForce)
    tethered: Tethered = field(default_factory=Tethered)
    winch_control: WinchControl = field(default_factory=WinchControl)
    supervisor: Supervisor = field(default_factory=Supervisor)
    stack: Stack = field(default_factory=Stack)
    steering: Steering = field(default_factory=Steering)
    plant_demo: PlantDemo = field(default_factory=PlantDemo)
    plant_errors: PlantErrors = field(default_factory=PlantErrors)
    faults: Faults = field(default_factory=Faults)
    failsafe: Failsafe = field(default_factory=Failsafe)


# --------------------------------------------------------------------------------------------------
# conversion and validation


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if args and typing.get_origin(args[0]) is tuple:
            return f"a {len(args)}x{len(typing.get_args(args[0]))} matrix of numbers"
        return f"a list of {len(args)} numbers"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}[tp]


def _coerce(key: str, tp: Any, value: Any) -> Any:
    """Convert a TOML value to the field type, or raise ConfigError naming the key."""
    origin = typing.get_origin(tp)
    bad = ConfigError(f"{key}: expected {_type_name(tp)}, got {value!r}")
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise bad
        try:
            return tuple(_coerce(key, a, v) for a, v in zip(args, value, strict=True))
        except ConfigError:
            raise bad from None
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        if not math.isfinite(value):
            raise ConfigError(f"{key}: must be a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    raise TypeError(f"unsupported parameter type {tp}")


def _flat(value: Any) -> Iterable[float]:
    if isinstance(value, tuple):
        for v in value:
            yield from _flat(v)
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield value


def _check_range(key: str, meta: Mapping[str, Any], value: Any) -> None:
    unit = meta["unit"]
    unit_txt = f" {unit}" if unit not in ("", "-") else ""
    for v in _flat(value):
        for bound, ok, word in (
            ("gt", lambda x, b: x > b, ">"),
            ("ge", lambda x, b: x >= b, ">="),
            ("lt", lambda x, b: x < b, "<"),
            ("le", lambda x, b: x <= b, "<="),
        ):
            b = meta[bound]
            if b is not None and not ok(v, b):
                raise ConfigError(f"{key}: must be {word} {b}{unit_txt}, got {v!r}")
    if meta["choices"] is not None and value not in meta["choices"]:
        raise ConfigError(f"{key}: must be one of {', '.join(meta['choices'])}, got {value!r}")


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _build_group(name: str, cls: type, values: Mapping[str, Any]) -> Any:
    hints = _hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in values:
        if key not in known:
            raise ConfigError(
                f"{name}.{key}: unknown parameter (known in [{name}]: {', '.join(known)})"
            )
    kwargs = {}
    for fname, f in known.items():
        key = f"{name}.{fname}"
        value = _coerce(key, hints[fname], values[fname]) if fname in values else f.default
        _check_range(key, f.metadata, value)
        kwargs[fname] = value
    group = cls(**kwargs)
    if hasattr(group, "check"):
        group.check()
    return group


def _check_tree(params: Params) -> Params:
    """Checks across groups; ``params`` itself, or ConfigError naming the key."""
    end, drum = params.supervisor.traction_end_length, params.tether.max_length
    if end > drum:  # the drum holds no more (sim/winch.py stops it there)
        raise ConfigError(
            f"supervisor.traction_end_length: must be <= tether.max_length ({drum} m), got {end}"
        )
    props, scale = params.propellers, params.plant_errors.rotor_pitch_scale
    eta = best_propulsive_efficiency(
        props.thrust_coeff,
        props.drag_coeff,
        scale * props.zero_thrust_pitch,
        scale * props.zero_torque_pitch,
    )
    if eta > 1.0:  # the plant's rotors, with the model error, must not make energy either
        raise ConfigError(
            f"plant_errors.rotor_pitch_scale: the plant's rotors would push with a propulsive "
            f"efficiency of up to {eta:.3g} (must be <= 1), got {scale:g}"
        )
    return params


def params_from_dict(data: Mapping[str, Any]) -> Params:
    """Build a validated tree from nested ``{group: {name: value}}`` (missing keys = defaults)."""
    groups = {f.name: f for f in dataclasses.fields(Params)}
    hints = _hints(Params)
    for name, values in data.items():
        if name not in groups:
            raise ConfigError(f"{name}: unknown parameter group (known: {', '.join(groups)})")
        if not isinstance(values, Mapping):
            raise ConfigError(f"{name}: expected a table [{name}] of parameters")
    built = {name: _build_group(name, hints[name], data.get(name, {})) for name in groups}
    return _check_tree(Params(**built))


def with_field(params: Params, key: str, value: Any) -> Params:
    """``params`` with ``group.name`` = ``value``, validated as in a TOML file (the field's type,
    bounds and choices, then the group's own check); ConfigError naming the key otherwise. Only
    that group is rebuilt (a ground tool's PARAM_SET in the flight loop)."""
    group, _, name = key.partition(".")
    hints = _hints(Params)
    if group not in hints:
        raise ConfigError(f"{group}: unknown parameter group")
    current = getattr(params, group)
    values = {f.name: getattr(current, f.name) for f in dataclasses.fields(current)}
    values[name] = value
    built = _build_group(group, hints[group], values)
    return _check_tree(dataclasses.replace(params, **{group: built}))


def with_group(params: Params, group: str, values: Mapping[str, Any]) -> Params:
    """``params`` with the fields ``values`` of ``group`` changed together, validated as
    :func:`with_field` (the group's cross-checks see every new value at once: a new
    ``winch_control`` record from the supervisor, links/winch.py)."""
    hints = _hints(Params)
    if group not in hints:
        raise ConfigError(f"{group}: unknown parameter group")
    current = getattr(params, group)
    merged = {f.name: getattr(current, f.name) for f in dataclasses.fields(current)}
    merged.update(values)
    built = _build_group(group, hints[group], merged)
    return _check_tree(dataclasses.replace(params, **{group: built}))


def params_to_dict(params: Params) -> dict[str, dict[str, Any]]:
    """Nested plain-data form of the tree (tuples become lists)."""

    def plain(v: Any) -> Any:
        return [plain(x) for x in v] if isinstance(v, tuple) else v

    return {
        g.name: {
            f.name: plain(getattr(getattr(params, g.name), f.name))
            for f in dataclasses.fields(getattr(params, g.name))
        }
        for g in dataclasses.fields(params)
    }


def _parse_override(text: str) -> tuple[str, str, Any]:
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected group.name=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"--set {text!r}: expected group.name=value")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is taken as a string
    return parts[0], parts[1], value


def load_params(config: str | Path | None = None, overrides: Iterable[str] = ()) -> Params:
    """Defaults, then the TOML file ``config``, then ``group.name=value`` overrides."""
    data: dict[str, dict[str, Any]] = {}
    if config is not None:
        path = Path(config)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ConfigError(f"--config {path}: cannot read ({exc.strerror})") from None
        try:
            loaded = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"--config {path}: not valid TOML ({exc})") from None
        for name, values in loaded.items():
            if not isinstance(values, dict):
                raise ConfigError(f"{name}: expected a table [{name}] of parameters")
            data[name] = dict(values)
    for text in overrides:
        group, name, value = _parse_override(text)
        data.setdefault(group, {})[name] = value
    return params_from_dict(data)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def params_to_toml(params: Params) -> str:
    """The tree as TOML, each value with its unit and description as a comment."""
    lines = ["# awe-sitl parameter tree (effective values of this run)", ""]
    for g in dataclasses.fields(params):
        group = getattr(params, g.name)
        lines.append(f"[{g.name}]")
        for f in dataclasses.fields(group):
            value = _toml_value(getattr(group, f.name))
            lines.append(f"{f.name} = {value}  # [{f.metadata['unit']}] {f.metadata['doc']}")
        lines.append("")
    return "\n".join(lines)


def describe_params() -> list[dict[str, Any]]:
    """One row per parameter: key, default, unit, description, bounds (for docs and GCS lists)."""
    rows = []
    defaults = Params()
    for g in dataclasses.fields(defaults):
        group = getattr(defaults, g.name)
        for f in dataclasses.fields(group):
            m = f.metadata
            rows.append(
                {
                    "key": f"{g.name}.{f.name}",
                    "default": getattr(group, f.name),
                    "unit": m["unit"],
                    "doc": m["doc"],
                    **{b: m[b] for b in ("gt", "ge", "lt", "le") if m[b] is not None},
                }
            )
    return rows


def params_markdown() -> str:
    """The parameter reference as a Markdown table (docs/parameters.md is this text)."""
    lines = [
        "# Parameters",
        "",
        "Generated by `awe-sitl params --markdown`; every key can be set in a `--config` TOML file",
        "(`[group]` then `name = value`) or with `--set group.name=value`.",
        "",
        "| key | default | unit | meaning | allowed |",
        "|---|---|---|---|---|",
    ]
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    for row in describe_params():
        allowed = ", ".join(f"{words[b]} {row[b]}" for b in words if b in row)
        default = _toml_value(row["default"]).replace("|", "\\|")
        lines.append(f"| `{row['key']}` | `{default}` | {row['unit']} | {row['doc']} | {allowed} |")
    return "\n".join(lines) + "\n"
