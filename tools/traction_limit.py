"""Traction limit of the design: the most a pumping traction phase can give on the wind alone.

Loyd's bound (docs/supervisor.md, ``loyd_bound``) at the best angle of attack of the plant's own
coefficient tables, with the tether's drag lumped at the drone as the plant lumps it
(``f c_D,l d L / S``, sim/tether.py): for wind ``v_w`` along x_F and elevation ``theta``,

    u = v_w cos(theta),   v_r* = u / 3,   F* = C_F (2 u / 3)^2,   P* = F* v_r* = 4/27 C_F u^3,
    C_F = 1/2 rho S C_L E^2 (1 + 1/E^2)^(3/2),   E = C_L / (C_D + f c_D,l d L / S),

maximised over the angle of attack (side-slip 0). It is an upper bound for flight without rotor
thrust: gravity, the azimuth's cosine loss, side-slip and turns only lower it. ``v_w`` is the wind
at the drone: :func:`traction_limit` takes it as given; the analysis and :func:`longest_tether_for`
take ``wind.speed`` (the wind at ``wind.reference_height``) up to the drone's height L sin(theta)
with the plant's shear law (:func:`wind_at_drone`; uniform wind by default). The apparent speed
at the optimum is ``(u - v_r*) sqrt(1 + E^2)``; below ``sqrt(2 m g / (rho S C_L))`` the lift
cannot even carry the weight.

The module holds the pure functions (:func:`traction_limit`, :func:`longest_tether_for`), the
analysis over wind speed and tether length (:func:`traction_limit_analysis`), its figure
(:func:`plot_traction_limit`) and the command body the CLI calls (:func:`traction_limit_command`).
Units: SI (m, m/s, N, W, kg/m^3); angles in the results in degrees.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from awe_core.params import Params
from awe_core.wind_profile import mean_wind_speed
from sim.plant import Plant, PlantConstants
from sim.tether import equivalent_drag_coefficient
from tools.missions.pumping import loyd_bound
from tools.sweep import power_curve

PNG = "traction_limit.png"
ANALYSIS_JSON = "traction_limit.json"
#: The run table of an ``awe-sitl sweep`` output folder.
SWEEP_TABLE = "sweep.parquet"

#: The paper's lumping of the tether drag, c_D,l d L / (8 S_up) (its eq. "drag_total"); the plant
#: uses 1/4 (tether.drag_factor, docs/model.md): DESIGN.md section 5.
PAPER_DRAG_FACTOR = 1.0 / 8.0
#: The paper's free-flight traction at 7 m/s [W], and the issue's targets at 7 m/s.
PAPER_TRACTION_W = 908.6
TARGET_POWER_W = (700.0, 1100.0)
TARGET_FORCE_N = (400.0, 600.0)
#: Default elevation [deg]: the most favourable end of the paper's 15-30 deg traction band.
DEFAULT_ELEVATION_DEG = 15.0
#: Wind speeds of the analysis [m/s].
WIND_SPEEDS = np.arange(3.0, 16.0 + 1e-9, 0.25)


class TractionLimit(NamedTuple):
    """Loyd's optimum at the best angle of attack (SI; angle in degrees)."""

    power_w: float  # P* = F* v_r*
    force_n: float  # tether force at the optimum
    reel_out_mps: float  # v_r* = v_w cos(elevation) / 3
    alpha_deg: float  # the best angle of attack of the table (side-slip 0)
    lift_coeff: float  # C_L there
    glide_ratio: float  # E = C_L / (C_D + tether's share)
    tether_drag_coeff: float  # the tether's share of C_D
    apparent_speed_mps: float  # (v_w cos(elevation) - v_r*) sqrt(1 + E^2)
    weight_speed_mps: float  # apparent speed at which this C_L carries the weight


def _constants(params: Params) -> PlantConstants:
    return Plant(params).constants


def check_conditions(wind_speed: float, elevation: float) -> None:
    """ValueError unless the wind [m/s] is positive and the elevation [rad] in [0, 90) deg."""
    if not wind_speed > 0.0:
        raise ValueError(f"wind speed must be > 0 m/s, got {wind_speed:g}")
    if not 0.0 <= elevation < math.pi / 2:
        raise ValueError(f"elevation must be in [0, 90) deg, got {math.degrees(elevation):g}")


def check_tethered(params: Params) -> None:
    """ValueError when the parameters have no tether (``tether.enabled`` false): traction power
    is drawn through the tether, so there is no bound to give."""
    if not params.tether.enabled:
        raise ValueError("tether.enabled is false: without a tether there is no traction to bound")


def traction_limit(
    params: Params,
    wind_speed: float,
    elevation: float,
    length: float,
    drag_factor: float | None = None,
    constants: PlantConstants | None = None,
) -> TractionLimit:
    """Loyd's bound at the best angle of attack for wind ``wind_speed`` [m/s], elevation
    ``elevation`` [rad] and tether length ``length`` [m]; ``drag_factor`` f of the lumped tether
    drag (default the plant's, ``tether.drag_factor``). ``constants`` (the plant's, from
    ``Plant(params).constants``) saves rebuilding them in a loop."""
    check_conditions(wind_speed, elevation)
    if not length >= 0.0:
        raise ValueError(f"tether length must be >= 0 m, got {length}")
    C = constants if constants is not None else _constants(params)
    f = C.drag_factor if drag_factor is None else drag_factor
    extra = equivalent_drag_coefficient(C.tether_cd, C.tether_diameter, length, C.surface, f)
    beta = round(-C.beta0 / C.dbeta)  # the column of side-slip 0
    c_l, c_d = C.cL[:, beta], C.cD[:, beta] + extra
    best, best_i = -math.inf, -1
    for i in range(c_l.size):
        if c_l[i] > 0.0 and c_d[i] > 0.0:
            p = loyd_bound(C.rho, C.surface, c_l[i], c_l[i] / c_d[i], wind_speed, elevation)
            if p > best:
                best, best_i = p, i
    if best_i < 0:
        raise ValueError("aero table: no angle of attack gives lift at side-slip 0")
    cl, e = float(c_l[best_i]), float(c_l[best_i] / c_d[best_i])
    u = wind_speed * math.cos(elevation)
    v_r = u / 3.0
    return TractionLimit(
        power_w=best,
        force_n=best / v_r,
        reel_out_mps=v_r,
        alpha_deg=math.degrees(C.alpha0 + best_i * C.dalpha),
        lift_coeff=cl,
        glide_ratio=e,
        tether_drag_coeff=extra,
        apparent_speed_mps=(u - v_r) * math.sqrt(1.0 + e * e),
        weight_speed_mps=math.sqrt(2.0 * C.mass * C.gravity / (C.rho * C.surface * cl)),
    )


def wind_at_drone(params: Params, wind_speed: float, elevation: float, length: float) -> float:
    """Mean wind [m/s] at a drone on a tether of ``length`` [m] at ``elevation`` [rad] (height
    L sin(theta)) for ``wind_speed`` at ``wind.reference_height``: the plant's shear law."""
    w = params.wind
    height = length * math.sin(elevation)
    return mean_wind_speed(height, wind_speed, w.shear_exponent, w.reference_height, w.min_height)


#: Step [m] of the search over tether lengths in :func:`longest_tether_for` (then bisected).
LENGTH_STEP_M = 1.0


def longest_tether_for(
    params: Params,
    power: float,
    wind_speed: float,
    elevation: float,
    drag_factor: float | None = None,
    constants: PlantConstants | None = None,
) -> float:
    """The longest tether [m] whose :func:`traction_limit` still reaches ``power`` [W], for
    ``wind_speed`` at the reference height (:func:`wind_at_drone`): 0 when no length does,
    ``tether.max_length`` when the whole drum does. With shear the bound need not fall with the
    length (the wind grows with the height), so the lengths are searched from the drum's end
    down in steps of :data:`LENGTH_STEP_M` and the last step is bisected to 1 cm."""
    C = constants if constants is not None else _constants(params)

    def reaches(length: float) -> bool:
        wind = wind_at_drone(params, wind_speed, elevation, length)
        return traction_limit(params, wind, elevation, length, drag_factor, C).power_w >= power

    hi = params.tether.max_length
    if reaches(hi):
        return hi
    steps = math.ceil(hi / LENGTH_STEP_M)
    lo = next(
        (k * LENGTH_STEP_M for k in range(steps - 1, -1, -1) if reaches(k * LENGTH_STEP_M)), None
    )
    if lo is None:
        return 0.0
    hi = min(lo + LENGTH_STEP_M, hi)
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reaches(mid) else (lo, mid)
    return lo


def flown_traction(sweep: Path) -> dict[str, list[tuple[float, float]]]:
    """Per strategy: (wind [m/s], mean traction power [W]) points of an ``awe-sitl sweep``
    output folder (its sweep.parquet, or that file), averaged over each wind's runs."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = sweep / SWEEP_TABLE if sweep.is_dir() else sweep
    if not path.is_file():
        raise ValueError(f"{sweep}: no {SWEEP_TABLE} (give an awe-sitl sweep output folder)")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"{path}: not an awe-sitl sweep table ({exc})") from None
    missing = sorted({"strategy", "wind", "mean_traction_power_w"} - set(table.column_names))
    if missing:
        raise ValueError(f"{path}: not an awe-sitl sweep table (no column {', '.join(missing)})")
    return power_curve(table.to_pylist(), "mean_traction_power_w")


def _flown_rows(
    params: Params,
    flown: dict[str, list[tuple[float, float]]],
    elevation: float,
    constants: PlantConstants,
) -> list[dict[str, Any]]:
    """Each flown point beside the bound at the traction's start (its shortest tether, the
    plant's drag law) at the same wind; the bound is for this parameter tree."""
    length = params.supervisor.reentry_end_length
    out = []
    for strategy, points in flown.items():
        for wind, power in points:
            if wind <= 0.0:
                continue  # no bound in still air (and no traction either)
            at_drone = wind_at_drone(params, wind, elevation, length)
            bound = traction_limit(params, at_drone, elevation, length, None, constants).power_w
            out.append(
                {
                    "strategy": strategy,
                    "wind_speed_mps": wind,
                    "mean_traction_power_w": power,
                    "bound_at_traction_start_w": bound,
                    "share_of_bound": power / bound,
                }
            )
    return out


def _row(limit: TractionLimit, length: float, law: str, wind: float) -> dict[str, Any]:
    return {
        "tether_length_m": length,
        "drag_law": law,
        "wind_at_drone_mps": wind,
        **limit._asdict(),
    }


def analysis_lengths(params: Params) -> list[float]:
    """Tether lengths of the analysis [m]: none (the airframe alone), 100 m, and the traction's
    start and end (``supervisor.reentry_end_length``, ``supervisor.traction_end_length``)."""
    s = params.supervisor
    return [0.0, 100.0, s.reentry_end_length, s.traction_end_length]


def traction_limit_analysis(
    params: Params,
    elevation_deg: float = DEFAULT_ELEVATION_DEG,
    flown: dict[str, list[tuple[float, float]]] | None = None,
) -> dict[str, Any]:
    """The bound at ``wind.speed`` for each length of :func:`analysis_lengths` under the plant's
    drag law and the paper's, the longest tether that reaches the paper's traction, and curves
    of power and force against wind speed (JSON-ready); with ``flown`` (:func:`flown_traction`)
    also those points beside the bound."""
    check_tethered(params)
    C = _constants(params)
    el = math.radians(elevation_deg)
    wind = params.wind.speed
    laws = {"model": float(C.drag_factor), "paper": PAPER_DRAG_FACTOR}
    rows, curves = [], []
    for length in analysis_lengths(params):
        for law, f in laws.items():
            if length == 0.0 and law == "paper":
                continue  # no tether: the law does not matter
            at_drone = wind_at_drone(params, wind, el, length)
            limit = traction_limit(params, at_drone, el, length, f, C)
            rows.append(_row(limit, length, law, at_drone))
            limits = [
                traction_limit(params, wind_at_drone(params, v, el, length), el, length, f, C)
                for v in WIND_SPEEDS
            ]
            curves.append(
                {
                    "tether_length_m": length,
                    "drag_law": law,
                    "power_w": [x.power_w for x in limits],
                    "force_n": [x.force_n for x in limits],
                }
            )
    return {
        "wind_speed_mps": wind,
        "reference_height_m": params.wind.reference_height,
        "shear_exponent": params.wind.shear_exponent,
        "elevation_deg": elevation_deg,
        "drag_factors": laws,
        "at_wind": rows,
        "longest_tether_for_paper_traction_m": {
            law: longest_tether_for(params, PAPER_TRACTION_W, wind, el, f, C)
            for law, f in laws.items()
        },
        "paper_traction_w": PAPER_TRACTION_W,
        "target_power_w": list(TARGET_POWER_W),
        "target_force_n": list(TARGET_FORCE_N),
        "wind_speeds_mps": WIND_SPEEDS.tolist(),
        "curves": curves,
        "flown": _flown_rows(params, flown, el, C) if flown else [],
    }


def plot_traction_limit(result: dict[str, Any], path: str | Path) -> Path:
    """Power and force bounds against wind speed: one colour per tether length, solid for the
    plant's drag law and dashed for the paper's; the issue's 7 m/s target bands and the paper's
    908.6 W."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.8), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_f = fig.subplots(1, 2)
    v = np.asarray(result["wind_speeds_mps"])
    lengths = sorted({c["tether_length_m"] for c in result["curves"]})
    colours = dict(zip(lengths, ("black", "tab:green", "tab:blue", "tab:red"), strict=False))
    for c in result["curves"]:
        length = c["tether_length_m"]
        name = "no tether" if length == 0.0 else f"{length:g} m"
        ls = "-" if c["drag_law"] == "model" else "--"
        label = name if length == 0.0 else f"{name}, f = {result['drag_factors'][c['drag_law']]:g}"
        for ax, key in ((ax_p, "power_w"), (ax_f, "force_n")):
            ax.plot(v, c[key], color=colours.get(length, "grey"), ls=ls, lw=1.6, label=label)
    for ax, band, unit in (
        (ax_p, result["target_power_w"], "W"),
        (ax_f, result["target_force_n"], "N"),
    ):
        ax.fill_between(
            [6.8, 7.2],
            band[0],
            band[1],
            color="tab:orange",
            alpha=0.4,
            lw=0,
            label="target at 7 m/s",
        )
        ax.set_xlabel("wind speed [m/s]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlim(v[0], v[-1])
        ax.set_ylabel(f"Loyd's bound [{unit}]")
    ax_p.plot([7.0], [result["paper_traction_w"]], "k*", ms=11, label="paper: 908.6 W at 7 m/s")
    markers = iter("osD^v")
    for strategy in dict.fromkeys(r["strategy"] for r in result["flown"]):
        points = [r for r in result["flown"] if r["strategy"] == strategy]
        ax_p.plot(
            [r["wind_speed_mps"] for r in points],
            [r["mean_traction_power_w"] for r in points],
            next(markers, "o"),
            mfc="none",
            color="tab:purple",
            label=f"flown (sweep, rotors on): {strategy}",
        )
    ax_p.set_title("traction power at the optimum, best angle of attack", fontsize=11)
    ax_f.set_title("tether force at the optimum", fontsize=11)
    ax_p.legend(fontsize=8, loc="upper left", framealpha=0.95)
    fig.suptitle(
        f"What the wind alone can give at {result['elevation_deg']:g}° elevation "
        "(no rotor thrust, gravity left out): solid = plant's tether drag law, dashed = paper's",
        fontsize=11,
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out


def format_summary(result: dict[str, Any]) -> str:
    """The table at the run's wind speed, one row per tether length and drag law."""
    shear = result["shear_exponent"]
    wind = f"{result['wind_speed_mps']:g} m/s wind" + (
        f" at {result['reference_height_m']:g} m (shear exponent {shear:g})" if shear > 0 else ""
    )
    lines = [
        f"Loyd's bound at {wind}, {result['elevation_deg']:g} deg elevation, best angle of "
        "attack, no rotor thrust:",
        f"{'tether':>7}  {'wind':>8}  {'f':>6}  {'dC_D':>5}  {'alpha':>5}  {'C_L':>4}  {'E':>5}  "
        f"{'power':>7}  {'force':>6}  {'reel-out':>8}  {'airspeed':>8}  {'lift=weight':>11}",
    ]
    factors = result["drag_factors"]
    for r in result["at_wind"]:
        f = "-" if r["tether_length_m"] == 0.0 else f"1/{1.0 / factors[r['drag_law']]:g}"
        lines.append(
            f"{r['tether_length_m']:>5g} m  {r['wind_at_drone_mps']:4.2f} m/s  {f:>6}  "
            f"{r['tether_drag_coeff']:5.3f}  "
            f"{r['alpha_deg']:5.1f}  {r['lift_coeff']:4.2f}  {r['glide_ratio']:5.2f}  "
            f"{r['power_w']:5.0f} W  {r['force_n']:4.0f} N  {r['reel_out_mps']:4.2f} m/s  "
            f"{r['apparent_speed_mps']:4.1f} m/s  {r['weight_speed_mps']:7.1f} m/s"
        )
    for strategy in dict.fromkeys(r["strategy"] for r in result["flown"]):
        points = ", ".join(
            f"{r['wind_speed_mps']:g} m/s {r['mean_traction_power_w']:.0f} W "
            f"({r['share_of_bound']:.2f})"
            for r in result["flown"]
            if r["strategy"] == strategy
        )
        lines.append(
            f"flown traction, {strategy} (share of the bound at the start length): {points}"
        )
    longest = result["longest_tether_for_paper_traction_m"]
    lines.append(
        f"{result['paper_traction_w']:g} W (the paper's traction) needs a tether of at most "
        f"{longest['model']:.0f} m (f = {factors['model']:g}) or {longest['paper']:.0f} m "
        f"(f = {factors['paper']:g})"
    )
    return "\n".join(lines)


def traction_limit_command(
    params: Params,
    out_dir: Path,
    as_json: bool,
    elevation_deg: float = DEFAULT_ELEVATION_DEG,
    flown: dict[str, list[tuple[float, float]]] | None = None,
) -> dict[str, Any]:
    """Run the analysis; write ``traction_limit.png`` and ``traction_limit.json`` into
    ``out_dir`` (created if needed). Prints the table unless ``as_json`` (the caller then prints
    the JSON, so stdout stays valid JSON). ``flown``: see :func:`traction_limit_analysis`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = traction_limit_analysis(params, elevation_deg, flown)
    plot_traction_limit(result, out / PNG)
    result["files"] = {"figure_png": PNG, "analysis_json": ANALYSIS_JSON}
    (out / ANALYSIS_JSON).write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    if not as_json:
        print(format_summary(result))
    return result
