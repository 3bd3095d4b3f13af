"""Real-time factor of the in-process runner flying a mission (default: the default mission,
pumping, 7 m/s wind, 2 cycles): plant at 1 kHz RK4, flight software at 250 Hz, winch controller at
125 Hz, mission at 25 Hz, logs at 50 Hz.

    python bench/closed_loop.py [--mission pumping|hover-demo] [--repeat N | --against REV]

With ``--repeat N`` it flies the mission N times and prints each figure, then their median and
range: on a shared machine one run can be off by a third. ``--against REV [--pairs N]`` flies this
code and the commit REV (its own bench, from ``git archive``) in turn, each in a fresh process, N
pairs after one unmeasured flight each, and prints the ratio of the medians: a figure that does not
move with the machine (a target in real-time factor does; docs/model.md).

``--breakdown`` times the loop's parts as well (each call of the parts below through a timing
wrapper, which adds ~1 us a call and so lowers the factor a little) and prints, per part, its
calls, microseconds a call and share of the wall time: where a faster loop has to come from.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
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


#: The loop's timed parts: (label, module, class or None, attribute). The flight node's step
#: includes the flight software's; the simulator's advance includes the plant kernel's.
PARTS = (
    ("flight software step", "firmware_py.flight_software", "FlightSoftware", "step"),
    ("flight node step (incl. the above)", "firmware_py.flight_node", "FlightNode", "step"),
    ("flight node receive (HIL in)", "firmware_py.flight_node", "FlightNode", "receive"),
    ("simulator HIL sample", "sim.simulator", "Simulator", "hil_sample"),
    ("simulator advance (plant RK4)", "sim.simulator", "Simulator", "advance"),
    ("simulator apply actuators", "sim.simulator", "Simulator", "apply_actuators"),
    ("winch controller", "groundstation.winch_node", "WinchNode", "update"),
    ("mission instant", "tools.closed_loop", "ClosedLoop", "_mission_instant"),
    ("log rows", "tools.run_folder", "TimeSeriesLog", "write"),
    ("after the flight: run log", "tools.closed_loop", None, "finish_run_logs"),
)


@contextlib.contextmanager
def timed_parts() -> Iterator[dict[str, list[float]]]:
    """Wraps each of :data:`PARTS` for the duration: {label: [calls, seconds]}."""
    totals: dict[str, list[float]] = {}
    restore = []
    for label, module_name, class_name, attribute in PARTS:
        owner = importlib.import_module(module_name)
        if class_name is not None:
            owner = getattr(owner, class_name)
        original = getattr(owner, attribute)
        entry = totals.setdefault(label, [0, 0.0])

        def wrapper(*args, _original=original, _entry=entry, **kwargs):
            start = time.perf_counter()
            try:
                return _original(*args, **kwargs)
            finally:
                _entry[0] += 1
                _entry[1] += time.perf_counter() - start

        setattr(owner, attribute, wrapper)
        restore.append((owner, attribute, original))
    try:
        yield totals
    finally:
        for owner, attribute, original in restore:
            setattr(owner, attribute, original)


def print_breakdown(totals: dict[str, list[float]], wall: float) -> None:
    print(f"{'part':<38} {'calls':>8} {'us/call':>9} {'share':>7}")
    for label, (calls, seconds) in totals.items():
        per_call = 1e6 * seconds / calls if calls else 0.0
        print(f"{label:<38} {calls:>8d} {per_call:>9.1f} {seconds / wall:>6.1%}")
    # the flight node's step holds the flight software's: count each second once
    counted = sum(s for label, (_, s) in totals.items() if label != "flight software step")
    print(f"{'the rest (tick, checks, commands)':<38} {'':>8} {'':>9} {1 - counted / wall:>6.1%}")


FACTOR = re.compile(r"in-process real-time factor ([0-9.]+)x")
REPO = Path(__file__).resolve().parent.parent


def flown_factor(tree: Path, mission: str) -> float:
    """One flight of ``mission`` by the code in ``tree`` (its bench, in a new process): the
    real-time factor it printed."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "bench/closed_loop.py", "--mission", mission]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=1800)
    match = FACTOR.search(proc.stdout)
    if proc.returncode != 0 or match is None:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"bench/closed_loop.py in {tree} failed: {last}")
    return float(match.group(1))


def against(rev: str, pairs: int, mission: str) -> None:
    """This code against the commit ``rev``, ``pairs`` alternating flights each."""
    git = ["git", "-C", str(REPO)]
    found = subprocess.run(
        [*git, "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
        capture_output=True, text=True,
    )  # fmt: skip
    if found.returncode != 0:
        raise SystemExit(f"--against {rev}: not a commit of {REPO}")
    commit = found.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="awe-bench-") as tmp:
        tree = Path(tmp)
        archive = subprocess.run([*git, "archive", commit], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        probe = subprocess.run(
            [sys.executable, "-c", "import awe_core; print(awe_core.__file__)"],
            cwd=tree, env=dict(os.environ, PYTHONPATH=tmp), capture_output=True, text=True,
        )  # fmt: skip
        if not probe.stdout.startswith(tmp):
            raise SystemExit(f"the commit's code does not come first on the path: {probe.stdout}")
        print(f"{mission}: warming up (each compiles or loads its kernels)", flush=True)
        flown_factor(tree, mission)
        flown_factor(REPO, mission)
        ours, theirs = [], []
        for i in range(pairs):
            ours.append(flown_factor(REPO, mission))
            theirs.append(flown_factor(tree, mission))
            print(f"pair {i + 1}: this code {ours[-1]:.1f}x, {commit[:7]} {theirs[-1]:.1f}x")
    mine, other = statistics.median(ours), statistics.median(theirs)
    print(
        f"{mission}: this code median {mine:.1f}x, {commit[:7]} median {other:.1f}x over "
        f"{pairs} pairs: ratio {mine / other:.3f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", choices=("pumping", "hover-demo"), default="pumping")
    parser.add_argument("--repeat", type=int, default=1, help="flights to time (default 1)")
    parser.add_argument(
        "--breakdown", action="store_true", help="also time the loop's parts (last flight)"
    )
    parser.add_argument(
        "--against", metavar="REV", help="fly this code and the commit REV in turn: their ratio"
    )
    parser.add_argument("--pairs", type=int, default=5, help="with --against (default 5)")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    if args.pairs < 1:
        parser.error(f"--pairs must be at least 1, got {args.pairs}")
    if args.against is not None:
        if args.breakdown or args.repeat != 1:
            parser.error("--against flies its own pairs: without --repeat and --breakdown")
        against(args.against, args.pairs, args.mission)
        return
    params = load_params()
    # load every compiled kernel the simulator calls from the cache before timing (a one-time
    # cost of ~0.3 s; after a change to sim/, the compilation itself)
    Simulator(params).load_kernels()
    factors = []
    totals: dict[str, list[float]] = {}
    for i in range(args.repeat):
        if args.breakdown and i == args.repeat - 1:
            with timed_parts() as totals:
                summary, wall = fly(args.mission, params)
        else:
            summary, wall = fly(args.mission, params)
        factors.append(summary["duration_s"] / wall)
        print(
            f"{args.mission}: {summary['duration_s']:.1f} s simulated in {wall:.2f} s wall, "
            f"in-process real-time factor {factors[-1]:.1f}x "
            f"(completed: {summary['completed']})",
            flush=True,
        )
    if totals:
        print_breakdown(totals, wall)
    if args.repeat > 1:
        print(
            f"{args.mission}: in-process real-time factor median {statistics.median(factors):.1f}x "
            f"over {args.repeat} flights (min {min(factors):.1f}x, max {max(factors):.1f}x)"
        )


if __name__ == "__main__":
    main()
