"""The multi-process stack: real-time factor of the default mission in lockstep, and the flight
software's loop timing in real time.

    python bench/stack.py              # both
    python bench/stack.py --lockstep   # the lockstep real-time factor only
    python bench/stack.py --realtime 60

Lockstep: simulated time over wall time of the whole run, and of the flight alone (after the four
processes are up). Real time: for a run of the given simulated length, the deviation of the flight
software's loop period from 1/control.rate_hz: p50, p99 and max.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from awe_core.params import load_params
from tools.run_folder import read_log
from tools.stack.ports import find_free_instance


def awe_sitl(*args: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "run", "--quiet", "--json", *args],
        capture_output=True,
        text=True,
    )
    if not proc.stdout:
        sys.exit(f"bench: the run failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def lockstep() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        s = awe_sitl("--out", tmp, "--instance", str(find_free_instance()))
    flight = s["wall_time_s"] - (s["startup_wall_time_s"] or 0.0)
    print(
        f"lockstep, {s['job']}: {s['duration_s']:.1f} s simulated in {s['wall_time_s']:.1f} s wall "
        f"(start-up {s['startup_wall_time_s']:.1f} s): real-time factor "
        f"{s['duration_s'] / s['wall_time_s']:.1f}x overall, {s['duration_s'] / flight:.1f}x "
        f"flight only (completed: {s['completed']})"
    )


def realtime(duration: float) -> None:
    period = 1.0 / load_params().control.rate_hz
    with tempfile.TemporaryDirectory() as tmp:
        s = awe_sitl(
            "--out", tmp, "--instance", str(find_free_instance()), "--realtime",
            "--mission", "pumping", "--max-time", str(duration),
        )  # fmt: skip
        timing = read_log(Path(tmp) / "flight_timing.csv")
    dev = np.abs(np.asarray(timing["period_s"][1:]) - period) * 1e3
    print(
        f"real time, {s['duration_s']:.0f} s: {dev.size} loop periods of {period * 1e3:.1f} ms; "
        f"deviation p50 {np.percentile(dev, 50):.3f} ms, p99 {np.percentile(dev, 99):.3f} ms, "
        f"max {dev.max():.3f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lockstep", action="store_true", help="only the lockstep factor")
    parser.add_argument("--realtime", type=float, metavar="S", help="only real time, S seconds")
    args = parser.parse_args()
    if args.realtime is None or args.lockstep:
        lockstep()
    if not args.lockstep:
        realtime(args.realtime or 60.0)


if __name__ == "__main__":
    main()
