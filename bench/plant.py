"""Real-time factor of the plant: 1 kHz RK4 with aerodynamics, taut tether, winch and wind active.

The drone hangs on a taut tether in 7 m/s wind under hover thrust while the winch brakes, i.e. every
force model is evaluated on every step. The plant is stepped in chunks of 4 RK4 steps, as the 250 Hz
flight software will call it, and also in one long call (kernel only).

    python bench/plant.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from awe_core.params import load_params
from sim.plant import ROTOR_CMD, WINCH_TORQUE, Plant, hover_inputs, initial_state


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    args = parser.parse_args()
    params = load_params()
    plant = Plant(params)
    u = hover_inputs(params)
    u[ROTOR_CMD] *= 1.05
    u[WINCH_TORQUE] = 5.0
    x0 = initial_state(
        params, position=(3.0, 0.0, 5.0), rotor_speeds=u[ROTOR_CMD], tether_length=5.0
    )
    plant.step(x0, u, 0.0, 10)  # compile / load the cached kernel
    diag = plant.diagnostics(x0, u, 0.0)
    assert diag["airspeed"] > 1.0 and diag["tether_force"] > 1.0, "not every model is active"

    n = round(args.seconds / plant.dt)
    results = {}
    for label, chunk in (("250 Hz calls of 4 steps", 4), ("one call (kernel only)", n)):
        x = x0.copy()
        t = 0.0
        start = time.perf_counter()
        for _ in range(n // chunk):
            x = plant.step(x, u, t, chunk)
            t += chunk * plant.dt
        wall = time.perf_counter() - start
        assert np.all(np.isfinite(x))
        results[label] = args.seconds / wall
        print(
            f"plant real-time factor, {label}: {results[label]:8.0f}x "
            f"({args.seconds:.0f} s simulated in {wall:.3f} s wall)"
        )


if __name__ == "__main__":
    main()
