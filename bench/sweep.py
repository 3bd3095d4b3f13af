"""Sweep throughput: the same missions on a 2-worker Dask local cluster (awe-sitl sweep's default)
against one after the other in one process; prints the ratio (issue 7's target: >= 1.6x on the
2-core machine). The machine is shared: run it when it is as quiet as you can get.

    python bench/sweep.py [--runs 6] [--max-time 60] [--workers 2]
    python bench/sweep.py --wind 5:12:1 --strategy all --max-time 300   # the issue's sweep

Both sides fly the same runs (grid: rotation reentry, winds 6, 7, 8, ... m/s) with scoring and
without figures; the Dask side's time includes starting the cluster and the workers' imports,
the sequential side's does not (its process is warm). Dask's nanny starts every worker with one
BLAS/OpenMP thread (OMP_NUM_THREADS=1 and the like); the sequential side gets the same here (set
before NumPy loads), or the ratio would include the cost of NumPy's multi-threaded BLAS on the
plant's tiny matrices (``--blas-threads-default`` measures that way).
"""

from __future__ import annotations

import os
import sys

if "--blas-threads-default" not in sys.argv:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"

import argparse
import tempfile
import time
from pathlib import Path

from awe_core.params import load_params
from tools.sweep import parse_strategies, parse_values, plan_runs
from tools.sweep_command import dask_client, run_sweep
from tools.sweep_runner import fly_one

#: Missions that reach traction soon (as in tests/test_stack.py).
OVERRIDES = (
    "supervisor.start_distance=150",
    "supervisor.start_elevation=0.52",
    "tethered.loops=up",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=6)
    parser.add_argument("--max-time", type=float, default=60.0, help="simulated s per mission")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--wind",
        help="the grid's winds, LO:HI:STEP or V,V,... (default: 6, 7, ... m/s, --runs of them)",
    )
    parser.add_argument(
        "--strategy", default="rotation", help="with --wind: all or a list (default rotation)"
    )
    parser.add_argument(
        "--blas-threads-default",
        action="store_true",
        help="leave the sequential side's BLAS threads",
    )
    args = parser.parse_args()
    if args.wind:  # the default missions over a grid, as awe-sitl sweep flies them
        params = load_params()
        runs = plan_runs(parse_values(args.wind), parse_strategies(args.strategy), base=params)
    else:
        params = load_params(overrides=OVERRIDES)
        runs = plan_runs([6.0 + i for i in range(args.runs)], ["rotation"], base=params)
    with tempfile.TemporaryDirectory() as tmp:
        fly_one(runs[0], params, f"{tmp}/warm", "pumping", 1.0)  # load the compiled kernels
        start = time.perf_counter()
        seq = [fly_one(r, params, f"{tmp}/seq", "pumping", args.max_time) for r in runs]
        t_seq = time.perf_counter() - start
        start = time.perf_counter()
        with dask_client(None, args.workers) as client:
            par = run_sweep(client, runs, params, Path(tmp) / "dask", "pumping", args.max_time)
        t_par = time.perf_counter() - start
    same = [r["duration_s"] for r in seq] == [r["duration_s"] for r in par]
    print(
        f"{len(runs)} missions of up to {args.max_time:g} s simulated: one after the other "
        f"{t_seq:.1f} s, Dask {args.workers} workers {t_par:.1f} s (incl. cluster start); "
        f"throughput ratio {t_seq / t_par:.2f}x (same flights: {same})"
    )


if __name__ == "__main__":
    main()
