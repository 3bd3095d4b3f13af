"""The default job until a mission can be flown: the drone hangs under hover-trim rotor speeds with
the tether slack, then the rotors are cut and it falls onto the pad (open loop, no controller)."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from awe_core.frames import hover_euler_from_dcm, quat_to_dcm
from awe_core.params import Params
from sim.plant import POS, QUAT, ROTOR_CMD, ROTORS, Plant, hover_inputs, initial_state
from sim.propellers import RPM_TO_RAD_S
from tools.run_folder import TimeSeriesLog, read_log

COLUMNS = (
    "t",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "roll",
    "pitch",
    "yaw",
    "rotor1_rpm",
    "rotor2_rpm",
    "rotor3_rpm",
    "rotor4_rpm",
    "tether_force",
    "tether_length",
    "distance",
    "ground_normal",
    "airspeed",
)
#: Slack given to the tether at the start [m], so that it stays slack through the whole demo.
TETHER_SLACK = 3.0


def run_plant_demo(params: Params, out_dir: Path, progress: bool = True) -> dict[str, Any]:
    """Fly the demo, write ``log.csv`` and ``plant_demo.png`` into out_dir, return the summary."""
    demo = params.plant_demo
    params = dataclasses.replace(
        params, wind=dataclasses.replace(params.wind, speed=demo.wind_speed)
    )
    plant = Plant(params)
    u = hover_inputs(params)
    attach = np.array(params.drone.tether_attachment)
    start = np.array([0.0, 0.0, demo.height])
    x = initial_state(
        params,
        position=tuple(start),
        rotor_speeds=u[ROTOR_CMD],
        tether_length=float(np.linalg.norm(start + attach)) + TETHER_SLACK,
    )
    steps_per_row = max(1, round(params.simulation.physics_rate / params.simulation.log_rate))
    n_rows = round(demo.duration * params.simulation.physics_rate / steps_per_row)
    t = 0.0
    cut_done = False
    max_hover_speed = 0.0
    impact_speed = 0.0
    impact_time = math.nan
    with TimeSeriesLog(out_dir / "log.csv", COLUMNS) as log:
        for row in range(n_rows + 1):
            H = quat_to_dcm(x[QUAT])
            vel = H.T @ x[3:6]
            diag = plant.diagnostics(x, u, t)
            log.write(
                [
                    t,
                    *x[POS],
                    *vel,
                    *hover_euler_from_dcm(H),
                    *(x[ROTORS] / RPM_TO_RAD_S),
                    diag["tether_force"],
                    diag["tether_length"],
                    diag["distance"],
                    diag["ground_normal"],
                    diag["airspeed"],
                ]
            )
            if t < demo.hover_time:
                max_hover_speed = max(max_hover_speed, float(np.linalg.norm(vel)))
            elif diag["ground_normal"] > 0.0 and math.isnan(impact_time):
                impact_time = t
            if t >= demo.hover_time and math.isnan(impact_time):
                impact_speed = max(impact_speed, float(-vel[2]))
            if row == n_rows:
                break
            if not cut_done and t + 1e-12 >= demo.hover_time:
                u[ROTOR_CMD] = 0.0
                cut_done = True
            x = plant.step(x, u, t, steps_per_row)
            t = (row + 1) * steps_per_row * plant.dt
            if progress and row % max(1, n_rows // 10) == 0:
                print(f"plant-demo: {100 * row / n_rows:5.1f} %  t = {t:6.2f} s", file=sys.stderr)
    drop = demo.height - params.ground.gear_height
    summary = {
        "job": "plant-demo",
        "duration_s": t,
        "hover_time_s": demo.hover_time,
        "max_hover_speed_mps": max_hover_speed,
        "drop_height_m": drop,
        "fall_time_s": impact_time - demo.hover_time,
        "vacuum_fall_time_s": math.sqrt(2 * drop / params.environment.gravity),
        "impact_speed_mps": impact_speed,
        "final_height_m": float(x[2]),
        "final_speed_mps": float(np.linalg.norm(x[3:6])),
        "max_tether_force_n": max(read_log(out_dir / "log.csv")["tether_force"]),
    }
    plot_plant_demo(
        out_dir / "log.csv",
        out_dir / "plant_demo.png",
        demo.hover_time,
        params.environment.gravity,
    )
    return summary


def plot_plant_demo(log_path: Path, png_path: Path, cut_time: float, gravity: float) -> None:
    """Height, vertical speed, rotor speeds and tether state of the demo against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = {k: np.asarray(v) for k, v in read_log(log_path).items()}
    t = log["t"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(t, log["z"], label="height of the CG")
    fall = t >= cut_time
    vacuum = log["z"][fall][0] - 0.5 * gravity * (t[fall] - cut_time) ** 2
    axes[0].plot(
        t[fall][vacuum > 0],
        vacuum[vacuum > 0],
        "k--",
        lw=1,
        label="vacuum free fall from the cut (no motor lag, no drag)",
    )
    axes[0].set_ylabel("z_F [m]")
    axes[1].plot(t, log["vz"], label="vertical speed")
    axes[1].set_ylabel("v_z [m/s]")
    for j in range(1, 5):
        axes[2].plot(t, log[f"rotor{j}_rpm"], label=f"rotor {j}")
    axes[2].set_ylabel("rotor speed [rpm]")
    axes[3].plot(t, log["tether_length"] - log["distance"], label="tether slack L - d")
    axes[3].plot(t, log["tether_force"], label="tether force [N]")
    axes[3].set_ylabel("[m] / [N]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.axvline(cut_time, color="k", ls=":", lw=1)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title("Plant demo: hover trim (open loop), rotors cut, fall onto the pad")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
