"""Real-time factor of the in-process runner flying a mission (default: the default mission,
pumping, 7 m/s wind, 2 cycles): plant at 1 kHz RK4, flight software at 250 Hz, winch controller at
125 Hz, mission at 25 Hz, logs at 50 Hz.

    python bench/closed_loop.py [--mission pumping|hover-demo] [--repeat N]

With ``--repeat N`` it flies the mission N times and prints each figure, then their median and
range: on a shared machine one run can be off by a third.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from awe_core.params import Params, load_params
from sim.simulator import Simulator
from tools.cli import make_mission
from tools.closed_loop import run_in_process


def fly(mission_name: str, params: Params) -> tuple[dict, float]:
    """One in-process flight of the mission: its summary and the wall time it took [s]."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        mission = make_mission(mission_name, params, False, 900.0)
        summary = run_in_process(params, mission, Path(tmp))
        return summary, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", choices=("pumping", "hover-demo"), default="pumping")
    parser.add_argument("--repeat", type=int, default=1, help="flights to time (default 1)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    params = load_params()
    # load every compiled kernel the simulator calls from the cache before timing (a one-time
    # cost of ~0.3 s; after a change to sim/, the compilation itself)
    Simulator(params).load_kernels()
    factors = []
    for _ in range(args.repeat):
        summary, wall = fly(args.mission, params)
        factors.append(summary["duration_s"] / wall)
        print(
            f"{args.mission}: {summary['duration_s']:.1f} s simulated in {wall:.2f} s wall, "
            f"in-process real-time factor {factors[-1]:.1f}x "
            f"(completed: {summary['completed']})",
            flush=True,
        )
    if args.repeat > 1:
        print(
            f"{args.mission}: in-process real-time factor median {statistics.median(factors):.1f}x "
            f"over {args.repeat} flights (min {min(factors):.1f}x, max {max(factors):.1f}x)"
        )


if __name__ == "__main__":
    main()
