"""Steering-authority analysis of the box-wing drone (paper section "Steering authority analysis").

The steering authority of the tethered drone is its minimum turning radius under high lift and
apparent speed. The paper compares two ways of producing the centripetal force of a turn:

* yaw-based steering: the lateral wings fly at a side-slip angle and their whole lift is
  centripetal, ``F = 1/2 rho S_lat c_L,lat v^2``;
* roll-based steering: the drone banks by ``phi`` and the horizontal part of the main-wing lift is
  centripetal, ``F = 1/2 rho S_main c_L sin(phi) v^2``.

Turning radii, with ``m`` the mass, ``g`` gravity and ``v`` the front speed (apparent speed = flight
speed, no wind):

* parallel to ground: ``r = m v^2 / F``, i.e. ``2 m / (rho S c_L)`` (times ``1/sin(phi)`` when roll
  based), independent of speed;
* top of a vertical loop (gravity helps): ``r_top = m v^2 / (F + m g)``;
* bottom of a vertical loop (gravity opposes): ``r_bottom = m v^2 / (F - m g)``, which exists
  only above ``v_lim = sqrt(2 m g / (rho S c_L))`` (``sin(phi)`` again in the denominator when
  roll based).

The module holds the pure, vectorised formulas, the analysis of a parameter tree
(:func:`steering_analysis`), the two figures of the paper (:func:`plot_radius_vs_speed`,
:func:`plot_surface_sensitivity`) and the command body the CLI calls (:func:`steering_command`).
Units: SI throughout (m, m/s, kg, N, m^2, kg/m^3, m/s^2); the roll angle is in degrees.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from awe_core.params import Params

FloatArray = NDArray[np.float64]

RADIUS_VS_SPEED_PNG = "steering_radius_vs_speed.png"
SURFACE_SENSITIVITY_PNG = "steering_surface_sensitivity.png"
ANALYSIS_JSON = "steering.json"

#: Default upper limit of the radius axis of both figures [m] (raised if an asymptote needs it).
RADIUS_AXIS_MAX = 300.0

# --------------------------------------------------------------------------------------------------
# pure formulas (numpy, vectorised over speed)


def _lift_per_v2(air_density: float, surface: ArrayLike, lift_coeff: ArrayLike) -> FloatArray:
    """Lift per squared speed ``1/2 rho S c_L`` [N s^2/m^2 = kg/m]."""
    s = np.asarray(surface, dtype=float)
    return 0.5 * air_density * s * np.asarray(lift_coeff, dtype=float)


def yaw_centripetal_force(
    speed: ArrayLike, air_density: float, lateral_surface: float, lateral_lift_coeff: float
) -> FloatArray:
    """Centripetal force of yaw-based steering ``1/2 rho S_lat c_L,lat v^2`` [N].

    Args:
        speed: front (apparent) speed v [m/s], scalar or array.
        air_density: rho [kg/m^3].
        lateral_surface: S_right + S_left [m^2].
        lateral_lift_coeff: lift coefficient of the lateral wings c_L,lat [-].
    """
    v = np.asarray(speed, dtype=float)
    return _lift_per_v2(air_density, lateral_surface, lateral_lift_coeff) * v**2


def roll_centripetal_force(
    speed: ArrayLike,
    air_density: float,
    main_surface: float,
    main_lift_coeff: float,
    roll_angle_deg: float,
) -> FloatArray:
    """Centripetal force of roll-based steering ``1/2 rho S_main c_L sin(phi) v^2`` [N].

    Args:
        speed: front (apparent) speed v [m/s], scalar or array.
        air_density: rho [kg/m^3].
        main_surface: S_up + S_down [m^2].
        main_lift_coeff: lift coefficient of the main wings c_L [-].
        roll_angle_deg: bank angle phi [deg].
    """
    v = np.asarray(speed, dtype=float)
    sin_phi = math.sin(math.radians(roll_angle_deg))
    return _lift_per_v2(air_density, main_surface, main_lift_coeff) * sin_phi * v**2


def radius_parallel(speed: ArrayLike, mass: float, force: ArrayLike) -> FloatArray:
    """Turning radius of a path parallel to ground ``r = m v^2 / F`` [m].

    Args:
        speed: front speed v [m/s] (> 0).
        mass: drone mass m [kg].
        force: centripetal force F at that speed [N] (> 0).
    """
    v = np.asarray(speed, dtype=float)
    return mass * v**2 / np.asarray(force, dtype=float)


def radius_top(speed: ArrayLike, mass: float, force: ArrayLike, gravity: float) -> FloatArray:
    """Turning radius at the top of a vertical loop ``r_top = m v^2 / (F + m g)`` [m].

    Gravity is centripetal there and helps the turn, so ``r_top`` is below the parallel-to-ground
    radius and grows towards it with speed.

    Args:
        speed: front speed v [m/s].
        mass: drone mass m [kg].
        force: centripetal force F at that speed [N].
        gravity: g [m/s^2].
    """
    v = np.asarray(speed, dtype=float)
    return mass * v**2 / (np.asarray(force, dtype=float) + mass * gravity)


def radius_bottom(speed: ArrayLike, mass: float, force: ArrayLike, gravity: float) -> FloatArray:
    """Turning radius at the bottom of a vertical loop ``r_bottom = m v^2 / (F - m g)`` [m].

    Gravity is centrifugal there. Where ``F <= m g`` (speed at or below ``v_lim``) the aerodynamic
    force cannot even carry the weight, no turn is possible and the result is NaN. Above ``v_lim``
    ``r_bottom`` is above the parallel-to-ground radius and falls towards it with speed.

    Args:
        speed: front speed v [m/s].
        mass: drone mass m [kg].
        force: centripetal force F at that speed [N].
        gravity: g [m/s^2].
    """
    v = np.asarray(speed, dtype=float)
    margin = np.asarray(force, dtype=float) - mass * gravity
    with np.errstate(divide="ignore", invalid="ignore"):
        r = mass * v**2 / margin
    return np.where(margin > 0.0, r, np.nan)


def yaw_radius_parallel(
    mass: float, air_density: float, lateral_surface: float, lateral_lift_coeff: float
) -> float:
    """Speed-independent yaw-based radius parallel to ground ``2 m / (rho S_lat c_L,lat)`` [m].

    Args:
        mass: m [kg]; air_density: rho [kg/m^3]; lateral_surface: S_lat [m^2];
        lateral_lift_coeff: c_L,lat [-].
    """
    return 2.0 * mass / (air_density * lateral_surface * lateral_lift_coeff)


def roll_radius_parallel(
    mass: float,
    air_density: float,
    main_surface: float,
    main_lift_coeff: float,
    roll_angle_deg: float,
) -> float:
    """Speed-independent roll-based radius parallel to ground ``2 m / (rho S c_L sin phi)`` [m].

    Args:
        mass: m [kg]; air_density: rho [kg/m^3]; main_surface: S_up + S_down [m^2];
        main_lift_coeff: c_L [-]; roll_angle_deg: phi [deg].
    """
    sin_phi = math.sin(math.radians(roll_angle_deg))
    return 2.0 * mass / (air_density * main_surface * main_lift_coeff * sin_phi)


def yaw_limit_speed(
    mass: float,
    gravity: float,
    air_density: float,
    lateral_surface: float,
    lateral_lift_coeff: float,
) -> float:
    """Lowest speed able to turn at the bottom of a loop, yaw based: ``sqrt(2 m g/(rho S c_L))``.

    Args:
        mass: m [kg]; gravity: g [m/s^2]; air_density: rho [kg/m^3];
        lateral_surface: S_lat [m^2]; lateral_lift_coeff: c_L,lat [-].

    Returns:
        v_lim [m/s].
    """
    return math.sqrt(2.0 * mass * gravity / (air_density * lateral_surface * lateral_lift_coeff))


def roll_limit_speed(
    mass: float,
    gravity: float,
    air_density: float,
    main_surface: float,
    main_lift_coeff: float,
    roll_angle_deg: float,
) -> float:
    """Lowest speed able to turn at the bottom of a loop, roll based.

    ``v_lim = sqrt(2 m g / (rho S c_L sin phi))``.

    Args:
        mass: m [kg]; gravity: g [m/s^2]; air_density: rho [kg/m^3];
        main_surface: S_up + S_down [m^2]; main_lift_coeff: c_L [-]; roll_angle_deg: phi [deg].

    Returns:
        v_lim [m/s].
    """
    sin_phi = math.sin(math.radians(roll_angle_deg))
    return math.sqrt(
        2.0 * mass * gravity / (air_density * main_surface * main_lift_coeff * sin_phi)
    )


# --------------------------------------------------------------------------------------------------
# analysis of a parameter tree


def speed_grid(params: Params, oversample: int = 1) -> FloatArray:
    """Front speeds ``speed_min, speed_min + step, ...`` up to ``speed_max`` [m/s].

    ``speed_max`` is included when it lies on the grid.

    Args:
        params: parameter tree (uses ``params.steering.speed_min/max/step``).
        oversample: subdivide each step this many times (the figures use a finer grid so that the
            curves stay smooth near the singularity at ``v_lim``).
    """
    s = params.steering
    step = s.speed_step / oversample
    n = math.floor((s.speed_max - s.speed_min) / step + 1e-9)
    return s.speed_min + step * np.arange(n + 1, dtype=float)


def _yaw_curves(params: Params, speeds: FloatArray, surface_factor: float = 1.0) -> dict[str, Any]:
    """Yaw-based force, radii and limit speed for ``surface_factor`` times the lateral surface."""
    s, env = params.steering, params.environment
    surface = s.lateral_surface * surface_factor
    force = yaw_centripetal_force(speeds, env.air_density, surface, s.lateral_lift_coeff)
    return {
        "surface_m2": surface,
        "r_parallel_m": yaw_radius_parallel(s.mass, env.air_density, surface, s.lateral_lift_coeff),
        "v_lim_mps": yaw_limit_speed(
            s.mass, env.gravity, env.air_density, surface, s.lateral_lift_coeff
        ),
        "r_top_m": radius_top(speeds, s.mass, force, env.gravity),
        "r_bottom_m": radius_bottom(speeds, s.mass, force, env.gravity),
    }


def _roll_curves(params: Params, speeds: FloatArray) -> dict[str, Any]:
    """Roll-based force, radii and limit speed."""
    s, env = params.steering, params.environment
    args = (env.air_density, s.main_surface, s.main_lift_coeff, s.roll_angle)
    force = roll_centripetal_force(speeds, *args)
    return {
        "surface_m2": s.main_surface,
        "r_parallel_m": roll_radius_parallel(s.mass, *args),
        "v_lim_mps": roll_limit_speed(s.mass, env.gravity, *args),
        "r_top_m": radius_top(speeds, s.mass, force, env.gravity),
        "r_bottom_m": radius_bottom(speeds, s.mass, force, env.gravity),
    }


def _to_list(values: FloatArray) -> list[float | None]:
    """Array to a JSON-ready list: NaN (no turn possible) becomes None (JSON null)."""
    return [float(x) if math.isfinite(x) else None for x in values]


def steering_analysis(params: Params) -> dict[str, Any]:
    """Steering authority of the yaw-based baseline, plus roll-based and sensitivity values.

    Args:
        params: parameter tree (groups ``steering`` and ``environment``).

    Returns:
        A JSON-ready dict:

        * ``r_parallel_m`` [m]: yaw-based radius of a path parallel to ground;
        * ``v_lim_mps`` [m/s]: lowest speed that can turn at the bottom of a vertical loop;
        * ``speeds_mps`` [m/s]: the speed grid of the curves;
        * ``r_top_m`` [m]: radius at the top of a vertical loop at each speed;
        * ``r_bottom_m`` [m]: radius at the bottom at each speed, ``None`` where ``v <= v_lim``;
        * ``extra``: ``inputs`` (the parameters used), ``weight_n`` (m g [N]), ``roll`` (the same
          five quantities for roll-based steering, plus ``roll_angle_deg``),
          ``roll_over_yaw_radius`` (roll / yaw parallel radius [-]) and ``surface_factors``
          (per lateral-surface multiple: ``factor``, ``lateral_surface_m2``, ``r_parallel_m``,
          ``v_lim_mps``).
    """
    s, env = params.steering, params.environment
    speeds = speed_grid(params)
    yaw = _yaw_curves(params, speeds)
    roll = _roll_curves(params, speeds)
    factors = [
        {
            "factor": float(k),
            "lateral_surface_m2": c["surface_m2"],
            "r_parallel_m": c["r_parallel_m"],
            "v_lim_mps": c["v_lim_mps"],
        }
        for k in s.surface_factors
        for c in [_yaw_curves(params, speeds[:1], k)]
    ]
    return {
        "r_parallel_m": yaw["r_parallel_m"],
        "v_lim_mps": yaw["v_lim_mps"],
        "speeds_mps": [float(v) for v in speeds],
        "r_top_m": _to_list(yaw["r_top_m"]),
        "r_bottom_m": _to_list(yaw["r_bottom_m"]),
        "extra": {
            "inputs": {
                "mass_kg": s.mass,
                "air_density_kgpm3": env.air_density,
                "gravity_mps2": env.gravity,
                "lateral_surface_m2": s.lateral_surface,
                "lateral_lift_coeff": s.lateral_lift_coeff,
                "main_surface_m2": s.main_surface,
                "main_lift_coeff": s.main_lift_coeff,
                "roll_angle_deg": s.roll_angle,
            },
            "weight_n": s.mass * env.gravity,
            "roll": {
                "roll_angle_deg": s.roll_angle,
                "r_parallel_m": roll["r_parallel_m"],
                "v_lim_mps": roll["v_lim_mps"],
                "r_top_m": _to_list(roll["r_top_m"]),
                "r_bottom_m": _to_list(roll["r_bottom_m"]),
            },
            "roll_over_yaw_radius": roll["r_parallel_m"] / yaw["r_parallel_m"],
            "surface_factors": factors,
        },
    }


# --------------------------------------------------------------------------------------------------
# figures


def _radius_axis_max(curves: list[dict[str, Any]]) -> float:
    """Radius-axis limit [m] of a figure showing ``curves`` (outputs of the ``_*_curves`` helpers).

    RADIUS_AXIS_MAX, raised in 50 m steps when needed to show 1.6x every asymptote and 1.25x every
    ``r_bottom`` at the highest speed (so each bottom curve enters the plot), the latter capped at
    3x the largest asymptote (a bottom curve that is still near its singularity stays clipped).
    """
    r_par = max(c["r_parallel_m"] for c in curves)
    need = [1.6 * r_par]
    need += [
        min(1.25 * float(c["r_bottom_m"][-1]), 3.0 * r_par)
        for c in curves
        if np.isfinite(c["r_bottom_m"][-1])
    ]
    return max(RADIUS_AXIS_MAX, 50.0 * math.ceil(max(need) / 50.0))


def _mark_asymptote(ax: Any, x0: float, r_par: float, ls: str, text: str) -> None:
    """Horizontal line at the parallel-to-ground radius ``r_par`` [m], labelled at the left."""
    ax.axhline(r_par, color="0.4", lw=0.9, ls=ls)
    ax.annotate(
        text,
        (x0, r_par),
        xytext=(4, 3),
        textcoords="offset points",
        ha="left",
        va="bottom",
        fontsize=9,
        color="0.2",
    )


def _mark_limit_speed(
    ax: Any, v_lim: float, r_max: float, ls: str, text: str, *, right: bool = False
) -> None:
    """Vertical line at ``v_lim`` [m/s], labelled along its top (left of the line, or right)."""
    ax.axvline(v_lim, color="0.4", lw=0.9, ls=ls)
    ax.annotate(
        text,
        (v_lim, r_max),
        xytext=(3 if right else -3, -4),
        textcoords="offset points",
        ha="left" if right else "right",
        va="top",
        rotation=90,
        fontsize=9,
        color="0.2",
    )


def _new_figure() -> tuple[Any, Any]:
    """A figure on the headless Agg canvas (no pyplot, no global backend state) and its axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 5.0), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def plot_radius_vs_speed(params: Params, path: str | Path) -> Path:
    """Paper figure "SKP125_radius": loop radii vs front speed, yaw based and roll based.

    Solid: yaw-based ``r_top`` (blue) and ``r_bottom`` (red) with the green band of radii met along
    a whole vertical loop; dashed: the same for roll-based steering. Grey horizontal lines are the
    parallel-to-ground radii (the common asymptote of top and bottom), vertical ones mark
    ``v_lim``. The curves use a grid 20x finer than ``steering.speed_step``.

    Args:
        params: parameter tree.
        path: PNG file to write (parent folders created).

    Returns:
        The written path.
    """
    speeds = speed_grid(params, oversample=20)
    yaw = _yaw_curves(params, speeds)
    roll = _roll_curves(params, speeds)
    r_max = _radius_axis_max([yaw, roll])
    phi = params.steering.roll_angle

    fig, ax = _new_figure()
    ax.fill_between(
        speeds,
        yaw["r_top_m"],
        np.minimum(yaw["r_bottom_m"], r_max),
        where=np.isfinite(yaw["r_bottom_m"]),
        color="tab:green",
        alpha=0.25,
        linewidth=0,
        label=r"yaw: whole loop, $r_{top} \leq r \leq r_{bottom}$",
    )
    ax.plot(speeds, yaw["r_top_m"], color="tab:blue", lw=2, label=r"yaw: $r_{top}$")
    ax.plot(speeds, yaw["r_bottom_m"], color="tab:red", lw=2, label=r"yaw: $r_{bottom}$")
    ax.plot(speeds, roll["r_top_m"], color="tab:blue", lw=1.5, ls="--", label=r"roll: $r_{top}$")
    ax.plot(
        speeds, roll["r_bottom_m"], color="tab:red", lw=1.5, ls="--", label=r"roll: $r_{bottom}$"
    )
    for curves, ls, name in ((yaw, "-", "yaw"), (roll, "--", "roll")):
        r_par, v_lim = curves["r_parallel_m"], curves["v_lim_mps"]
        _mark_asymptote(ax, speeds[0], r_par, ls, rf"{name}: $r_{{\parallel}}$ = {r_par:.1f} m")
        if speeds[0] <= v_lim <= speeds[-1]:
            text = rf"{name}: $v_{{lim}}$ = {v_lim:.1f} m/s"
            _mark_limit_speed(ax, v_lim, r_max, ls, text, right=True)
    ax.set_xlim(speeds[0], speeds[-1])
    ax.set_ylim(0.0, r_max)
    ax.set_xlabel("front speed v [m/s]")
    ax.set_ylabel("turning radius r [m]")
    ax.set_title(
        "Turning radius in a vertical loop: yaw-based (solid) vs roll-based "
        rf"($\varphi$ = {phi:g}°, dashed)",
        fontsize=11,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=9, framealpha=0.95)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


def plot_surface_sensitivity(params: Params, path: str | Path) -> Path:
    """Paper figure "Radius_sensitivity": yaw-based loop radii for multiples of the lateral surface.

    ``r_top`` blue, ``r_bottom`` red; the first, second and third of ``steering.surface_factors``
    (default 1x, 2x, 4x) are dotted, dash-dotted and solid as in the paper. Grey lines mark each
    parallel-to-ground radius (asymptote) and ``v_lim``. The curves use a grid 20x finer than
    ``steering.speed_step``.

    Args:
        params: parameter tree.
        path: PNG file to write (parent folders created).

    Returns:
        The written path.
    """
    speeds = speed_grid(params, oversample=20)
    factors = params.steering.surface_factors
    curves = [_yaw_curves(params, speeds, k) for k in factors]
    r_max = _radius_axis_max(curves)
    styles = (":", "-.", "-")

    fig, ax = _new_figure()
    for k, c, ls in zip(factors, curves, styles, strict=True):
        tag = rf"{k:g}× $S_{{lat}}$ = {c['surface_m2']:.3g} m²"
        ax.plot(speeds, c["r_top_m"], color="tab:blue", lw=2, ls=ls, label=rf"$r_{{top}}$, {tag}")
        ax.plot(
            speeds, c["r_bottom_m"], color="tab:red", lw=2, ls=ls, label=rf"$r_{{bottom}}$, {tag}"
        )
        r_par, v_lim = c["r_parallel_m"], c["v_lim_mps"]
        _mark_asymptote(ax, speeds[0], r_par, ls, rf"{k:g}×: $r_{{\parallel}}$ = {r_par:.1f} m")
        if speeds[0] <= v_lim <= speeds[-1]:
            _mark_limit_speed(ax, v_lim, r_max, ls, rf"{k:g}×: $v_{{lim}}$ = {v_lim:.1f} m/s")
    ax.set_xlim(speeds[0], speeds[-1])
    ax.set_ylim(0.0, r_max)
    ax.set_xlabel("front speed v [m/s]")
    ax.set_ylabel("turning radius r [m]")
    ax.set_title("Yaw-based turning radius in a vertical loop vs lateral wing surface", fontsize=11)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", bbox_to_anchor=(1.0, 0.85), fontsize=9, framealpha=0.95)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


# --------------------------------------------------------------------------------------------------
# command


def format_summary(result: dict[str, Any]) -> str:
    """Short human-readable summary of a :func:`steering_analysis` result (one item a line)."""
    extra = result["extra"]
    roll = extra["roll"]
    lines = [
        f"yaw-based:  r_parallel = {result['r_parallel_m']:.2f} m, "
        f"v_lim = {result['v_lim_mps']:.2f} m/s",
        f"roll-based (phi = {roll['roll_angle_deg']:g} deg): "
        f"r_parallel = {roll['r_parallel_m']:.2f} m, v_lim = {roll['v_lim_mps']:.2f} m/s",
    ]
    for f in extra["surface_factors"]:
        lines.append(
            f"lateral surface x{f['factor']:g} ({f['lateral_surface_m2']:.3g} m^2): "
            f"r_parallel = {f['r_parallel_m']:.2f} m, v_lim = {f['v_lim_mps']:.2f} m/s"
        )
    for name in extra.get("files", {}).values():
        lines.append(f"wrote {name}")
    return "\n".join(lines)


def steering_command(params: Params, out_dir: Path, as_json: bool) -> dict[str, Any]:
    """Run the analysis and write its figures and JSON into ``out_dir`` (created if needed).

    Writes ``steering_radius_vs_speed.png``, ``steering_surface_sensitivity.png`` and
    ``steering.json`` (the returned dict, with ``extra.files`` naming the three files relative to
    ``out_dir``).

    Args:
        params: parameter tree.
        out_dir: output folder.
        as_json: True when the caller prints the returned dict as JSON on stdout: nothing is printed
            here, so stdout stays valid JSON. False: a short human-readable summary is printed.

    Returns:
        The analysis dict of :func:`steering_analysis` (JSON-ready).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = steering_analysis(params)
    plot_radius_vs_speed(params, out / RADIUS_VS_SPEED_PNG)
    plot_surface_sensitivity(params, out / SURFACE_SENSITIVITY_PNG)
    result["extra"]["files"] = {
        "radius_vs_speed_png": RADIUS_VS_SPEED_PNG,
        "surface_sensitivity_png": SURFACE_SENSITIVITY_PNG,
        "analysis_json": ANALYSIS_JSON,
    }
    (out / ANALYSIS_JSON).write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    if not as_json:
        print(format_summary(result))
    return result
