"""Real-time factor of the in-process runner flying a mission (default: the default mission,
pumping, 7 m/s wind, 2 cycles): plant at 1 kHz RK4, flight software at 250 Hz, winch controller at
125 Hz, mission at 25 Hz, logs at 50 Hz.

    python bench/closed_loop.py [--mission pumping|hover-demo]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from awe_core.params import load_params
from sim.simulator import Simulator
from tools.cli import make_mission
from tools.closed_loop import run_in_process


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", choices=("pumping", "hover-demo"), default="pumping")
    args = parser.parse_args()
    params = load_params()
    # load every compiled kernel the simulator calls from the cache before timing (a one-time
    # cost of ~0.3 s; after a change to sim/, the compilation itself)
    Simulator(params).load_kernels()
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        mission = make_mission(args.mission, params, False, 900.0)
        summary = run_in_process(params, mission, Path(tmp))
        wall = time.perf_counter() - start
    print(
        f"{args.mission}: {summary['duration_s']:.1f} s simulated in {wall:.2f} s wall, "
        f"in-process real-time factor {summary['duration_s'] / wall:.1f}x "
        f"(completed: {summary['completed']})"
    )


if __name__ == "__main__":
    main()
