"""Real-time factor of the in-process closed loop flying the hover-demo mission (7 m/s wind):
plant at 1 kHz RK4, flight software at 250 Hz, winch controller at 100 Hz, mission at 25 Hz, logs
at 50 Hz.

    python bench/closed_loop.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from awe_core.params import load_params
from sim.plant import Plant, initial_state
from tools.closed_loop import run_in_process
from tools.missions.hover_demo import HoverDemo


def main() -> None:
    params = load_params()
    # load the compiled kernels from the cache before timing (a one-time cost of ~0.3 s)
    plant = Plant(params)
    x = initial_state(params)
    plant.step(x, plant.measure(x, x[:8] * 0, 0.0)[0][:8] * 0, 0.0, 1)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        summary = run_in_process(params, HoverDemo(params, progress=False), Path(tmp))
        wall = time.perf_counter() - start
    print(
        f"hover-demo: {summary['duration_s']:.1f} s simulated in {wall:.2f} s wall, "
        f"closed-loop real-time factor {summary['duration_s'] / wall:.1f}x "
        f"(completed: {summary['completed']})"
    )


if __name__ == "__main__":
    main()
