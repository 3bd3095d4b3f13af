"""The multi-process stack: real-time factor of the default mission in lockstep, and the flight
software's loop timing in real time.

    python bench/stack.py              # both
    python bench/stack.py --lockstep   # the lockstep real-time factor only
    python bench/stack.py --realtime 60
    python bench/stack.py --lockstep --out runs/bench   # keep the run folder (cmp its logs)
    python bench/stack.py --lockstep --set stack.lockstep_spin=0   # A/B a parameter

Lockstep: simulated time over wall time of the whole run, and of the flight alone (after the four
processes are up); the CPU time (user, sys) of each process, also per simulated second. Real
time: for a run of the given simulated length, the deviation of the flight software's loop period
from 1/control.rate_hz: p50, p99 and max.
"""

from __future__ import annotations

import argparse
import json
import re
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


CPU_LINE = re.compile(r"cpu: user ([0-9.]+) s sys ([0-9.]+) s, main thread ([0-9.]+) s")


def component_cpu(logs: Path) -> dict[str, tuple[float, float, float]]:
    """name -> (user, sys, main thread) CPU seconds of each component, from the line it logs on
    exit (the main thread runs the Python loop; the other threads are mostly Zenoh's)."""
    cpu = {}
    for log in sorted(logs.glob("*.log")):
        if found := CPU_LINE.findall(log.read_text(errors="replace")):
            cpu[log.stem] = tuple(float(x) for x in found[-1])
    return cpu


def _set(sets: tuple[str, ...]) -> list[str]:
    """``--set KEY=VALUE`` options of the run for each of ``sets``."""
    return [a for kv in sets for a in ("--set", kv)]


def lockstep(keep: Path | None = None, sets: tuple[str, ...] = ()) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = keep or Path(tmp)
        s = awe_sitl("--out", str(out), "--instance", str(find_free_instance()), *_set(sets))
        cpu = component_cpu(out / "logs")
    flight = s["wall_time_s"] - (s["startup_wall_time_s"] or 0.0)
    print(
        f"lockstep, {s['job']}: {s['duration_s']:.1f} s simulated in {s['wall_time_s']:.1f} s wall "
        f"(start-up {s['startup_wall_time_s']:.1f} s): real-time factor "
        f"{s['duration_s'] / s['wall_time_s']:.1f}x overall, {s['duration_s'] / flight:.1f}x "
        f"flight only (completed: {s['completed']})"
    )
    sim_s = s["duration_s"]
    if cpu:  # components that do not log their CPU (an older stack) print none
        cpu["all"] = tuple(sum(c[i] for c in cpu.values()) for i in range(3))
    for name, (user, system, main) in cpu.items():
        print(
            f"  {name:10s} cpu user {user:6.1f} s sys {system:5.1f} s (main thread {main:5.1f} s):"
            f" {(user + system) / sim_s * 1e3:5.1f} ms per simulated s"
        )


def realtime(duration: float, sets: tuple[str, ...] = ()) -> None:
    period = 1.0 / load_params(overrides=sets).control.rate_hz
    with tempfile.TemporaryDirectory() as tmp:
        s = awe_sitl(
            "--out", tmp, "--instance", str(find_free_instance()), "--realtime",
            "--mission", "pumping", "--max-time", str(duration), *_set(sets),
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
    parser.add_argument("--out", type=Path, help="keep the lockstep run's folder here")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="a parameter of the runs"
    )
    args = parser.parse_args()
    sets = tuple(args.set)
    if args.realtime is None or args.lockstep:
        lockstep(args.out, sets)
    if not args.lockstep:
        realtime(args.realtime or 60.0, sets)


if __name__ == "__main__":
    main()
