"""``awe-sitl sweep``: a grid or Monte Carlo of missions on Dask (docs/workbench.md).

The client plans the runs (tools.sweep), submits one task per run (tools.sweep_runner.fly_one, the
task's key is the run id), collects the rows as the tasks finish and writes, in ``--out``:
``runs/<run_id>/`` (each run's folder), ``sweep.parquet`` and ``sweep.csv`` (one row per run),
``power_curve.png``, ``report.md`` and ``sweep.json`` (what was asked, wall time, cluster), and
for the pumping mission ``calibration.json`` and ``calibration.png`` (every run against the paper's
calibration targets, tools.calibration).

The cluster: an embedded LocalCluster (``--workers`` processes, one thread each, on 127.0.0.1, no
dashboard) unless ``--scheduler ADDRESS`` names an existing one; its workers must import this
package and share ``--out``'s file system. A worker that dies mid-task costs nothing: the
scheduler re-runs its task on another worker, and the rows are keyed by run id on the client.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import secrets
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from awe_core.params import ConfigError, Params
from tools.calibration import calibrate_flown
from tools.scoring import SCORES
from tools.sweep import (
    RunSpec,
    drawn_keys,
    parse_strategies,
    parse_values,
    parse_vary,
    plan_runs,
    power_curve,
    report_markdown,
    row_label,
)
from tools.sweep_runner import fly_one

Row = dict[str, Any]


#: Worker settings of the embedded cluster. A mission is one long pure-Python task, and Dask's
#: defaults sample it (the statistical profiler, every 10 ms) and wake its worker's event loop
#: every 20 ms (tick) and 500 ms (system monitor), taking the GIL from it: measured, a mission took
#: 19 % longer on a worker than in a plain process, and the same with these settings.
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A Dask client on ``scheduler``, or on an embedded local cluster bound to loopback whose
    workers run with :data:`QUIET_WORKERS`."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, ValueError, TypeError) as exc:  # a malformed or unreachable address
            raise ConfigError(f"sweep: --scheduler {scheduler!r}: {exc}") from None
        with client:
            yield client
        return
    with (
        dask.config.set(QUIET_WORKERS),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
            silence_logs=40,  # errors only: worker restarts are reported by the sweep itself
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


class ProgressBar:
    """``[#####-----] 12/24 runs  3.2 min`` on stderr: one live line on a terminal, else a line
    per finished run."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()

    def update(self, done: int, last: str = "") -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * done / max(self.total, 1))
        bar = "#" * filled + "-" * (width - filled)
        elapsed = (time.monotonic() - self.start) / 60.0
        line = f"awe-sitl sweep: [{bar}] {done}/{self.total} runs  {elapsed:.1f} min  {last}"
        if self.tty:
            print(f"\r\033[K{line}", end="" if done < self.total else "\n", file=sys.stderr)
        else:
            print(line, file=sys.stderr)


def run_sweep(
    client: Any,
    runs: Sequence[RunSpec],
    base: Params,
    out: Path,
    mission: str,
    max_time: float,
    plots: bool = False,
    on_row: Callable[[int, Row], None] | None = None,
) -> list[Row]:
    """Fly ``runs`` on ``client``'s cluster; returns one row per run, in run-id order. Rows are
    kept by run id, so a task run twice (its worker died) still gives one row."""
    from distributed import as_completed

    token = secrets.token_hex(4)  # this sweep's task keys: never another sweep's results
    futures = [
        client.submit(
            fly_one, spec, base, str(out.resolve()), mission, max_time, plots,
            key=f"awe-sweep-{token}-{spec.run_id}", pure=False,
        )
        for spec in runs
    ]  # fmt: skip
    rows: dict[str, Row] = {}
    for future, row in as_completed(futures, with_results=True):
        rows[row["run_id"]] = row
        future.release()  # the row is here: the cluster need not keep it
        if on_row is not None:
            on_row(len(rows), row)
    missing = {s.run_id for s in runs} - set(rows)
    if missing:  # as_completed yields every future: a gap is a bug, not a lost worker
        raise RuntimeError(f"sweep: no row for {sorted(missing)}")
    return [rows[s.run_id] for s in runs]


def write_table(rows: Sequence[Row], out: Path) -> tuple[Path, Path]:
    """sweep.parquet and sweep.csv: one row per run, the same columns in the same order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = list(rows[0]) if rows else []
    for r in rows:  # a failed run's row may lack score columns: the union, in first-seen order
        columns += [k for k in r if k not in columns]
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
    pq.write_table(table, out / "sweep.parquet")
    with (out / "sweep.csv").open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in columns])
    return out / "sweep.parquet", out / "sweep.csv"


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan"
    return v


def plot_power_curve(rows: Sequence[Row], path: Path, varied: Sequence[str] = ()) -> Path:
    """Mean cycle power vs wind speed, one line per strategy, or per strategy and values of the
    ``varied`` parameters (a marker per run behind it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for label, points in power_curve(rows, varied=varied).items():
        (line,) = ax.plot(*zip(*points, strict=True), "o-", label=label)
        runs = [r for r in rows if row_label(r, varied) == label]
        ax.plot(
            [r["wind_speed"] for r in runs], [r["mean_cycle_power_w"] for r in runs], ".",
            color=line.get_color(), alpha=0.4, ms=4,
        )  # fmt: skip
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("wind speed [m/s]")
    ax.set_ylabel("mean cycle power at the winch [W]")
    ax.set_title("Power curve (line: mean per grid wind; dots: runs)")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def window_warning(winds: Sequence[float], params: Params) -> str | None:
    """Which of the grid's winds [m/s] the supervisor will not take off in, or None: their
    pumping runs wait on the pad until --max-time."""
    from groundstation.supervisor import wind_in_window

    low, high = params.supervisor.cut_in_wind, params.supervisor.cut_out_wind
    outside = [w for w in winds if not wind_in_window(w, params)]
    if not outside:
        return None
    return (
        f"{', '.join(f'{w:g}' for w in outside)} m/s: outside the operating window {low:g}-"
        f"{high:g} m/s, those runs wait on the pad until --max-time (supervisor.cut_in_wind, "
        f"cut_out_wind widen it)"
    )


def sweep_command(args: argparse.Namespace, params: Params) -> int:
    from tools.run_folder import create_run_folder, write_json

    try:
        winds = parse_values(args.wind_grid)
        strategies = parse_strategies(args.strategies)
        varied = [parse_vary(text, params) for text in args.vary]
    except ValueError as exc:
        raise ConfigError(f"sweep: {exc}") from None
    keys = [k for k, _ in varied]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"sweep: --vary: a parameter is varied twice ({', '.join(keys)})")
    if args.samples > 0 and (drawn := sorted(set(keys) & drawn_keys(params))):
        raise ConfigError(
            f"sweep: --vary {', '.join(drawn)}: the Monte Carlo draws it (--samples); vary it "
            "in a grid without --samples"
        )
    if args.samples < 0:
        raise ConfigError(f"sweep: --samples: must be >= 0, got {args.samples}")
    if args.workers < 1:
        raise ConfigError(f"sweep: --workers: must be >= 1, got {args.workers}")
    turbulence = 0.05 if args.turbulence is None else args.turbulence
    if args.turbulence is not None and args.samples == 0:
        raise ConfigError(
            "sweep: --turbulence: sets the Monte Carlo draws' turbulence (with --samples N); "
            "for a grid in turbulence use --set wind.turbulence_intensity=..."
        )
    if not 0.0 <= turbulence <= 1.0:
        raise ConfigError(f"sweep: --turbulence: must be in [0, 1], got {turbulence:g}")
    if args.mission == "pumping" and (warning := window_warning(winds, params)):
        print(f"awe-sitl sweep: warning: {warning}", file=sys.stderr)
    if args.mission == "hover-demo":
        strategies = strategies[:1]  # no reentry: one strategy is enough
    runs = plan_runs(winds, strategies, args.samples, args.seed, turbulence, params, varied)
    bar = ProgressBar(len(runs), not args.quiet)
    start = time.monotonic()
    with dask_client(args.scheduler, args.workers) as client:
        # the folder once the cluster answers: a scheduler that cannot be reached leaves none
        out = create_run_folder(args.out, "sweep", params)
        if not args.quiet:
            where = args.scheduler or f"a local cluster of {args.workers} workers"
            print(f"awe-sitl sweep: {len(runs)} runs on {where} into {out}", file=sys.stderr)
        rows = run_sweep(
            client, runs, params, out, args.mission, args.max_time, args.plots,
            on_row=lambda n, row: bar.update(n, f"{row['run_id']} {row_label(row, keys)} "
                                             f"{row['wind_speed']:.1f} m/s"),
        )  # fmt: skip
    wall = time.monotonic() - start
    write_table(rows, out)
    plot_power_curve(rows, out / "power_curve.png", keys)
    if args.mission == "pumping":  # the paper's targets against wind speed, every run
        calibrate_flown([out / "runs" / r["run_id"] for r in rows], out)
    severities = {s.name: s.severity for s in SCORES}
    title = f"Sweep: {args.mission}, {len(runs)} runs" + (
        f", Monte Carlo seed {args.seed}" if args.samples else ""
    )
    (out / "report.md").write_text(report_markdown(rows, severities, title, varied=keys))
    info = {
        "mission": args.mission,
        "winds": winds,
        "strategies": strategies,
        "varied": dict(varied),
        "samples": args.samples,
        "seed": args.seed,
        "runs": len(runs),
        "completed": sum(1 for r in rows if r["completed"]),
        "wall_time_s": wall,
        "scheduler": args.scheduler or f"local:{args.workers}",
        "power_curve": {
            s: [list(p) for p in pts] for s, pts in power_curve(rows, varied=keys).items()
        },
    }
    write_json(out / "sweep.json", info)
    if args.json:
        import json

        print(json.dumps(info))
    elif not args.quiet:
        print(
            f"awe-sitl sweep: {len(runs)} runs in {wall:.0f} s; {out / 'report.md'}",
            file=sys.stderr,
        )
    return 0
