"""Real-time factor of the in-process closed loop flying the hover-demo mission (7 m/s wind):
plant at 1 kHz RK4, flight software at 250 Hz, winch controller at 100 Hz, log at 100 Hz.

    python bench/closed_loop.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from awe_core.params import load_params
from tools.missions.hover_demo import HoverDemo


def main() -> None:
    params = load_params()
    demo = HoverDemo(params, progress=False)
    # load the compiled kernels from the cache before timing (a one-time cost of ~0.3 s)
    demo.loop.plant.step(demo.loop.x, demo.loop.u, 0.0, 1)
    demo.loop.plant.measure(demo.loop.x, demo.loop.u, 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        summary = demo.run(Path(tmp))
        wall = time.perf_counter() - start
    print(
        f"hover-demo: {summary['duration_s']:.1f} s simulated in {wall:.2f} s wall, "
        f"closed-loop real-time factor {summary['duration_s'] / wall:.1f}x "
        f"(completed: {summary['completed']})"
    )


if __name__ == "__main__":
    main()
