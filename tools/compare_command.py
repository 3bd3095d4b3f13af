"""``awe-sitl compare``: fly the pumping mission once per reentry strategy in the same conditions
and compare them as the paper does (tools.strategy_comparison).

Each strategy is an ``awe-sitl run --in-process`` child process (the same flight as the stack's
lockstep, tests/test_stack.py) with the comparison's parameter tree and its strategy,
into ``OUT/<strategy>/`` (a whole run folder: logs, summary, scores, figures). At most
``--workers`` fly at once. Each child runs in its own process group under a
:class:`tools.stack.launcher.Launcher`, so Ctrl-C stops the children we started and nothing else.

``OUT`` gets ``comparison.png`` (the paper's bar figure), ``comparison.md`` (the table, the
paper's numbers beside ours, the ranking check) and ``comparison.json`` (the rows, the ranking
and each strategy's summary); ``--json`` prints the latter on stdout. ``calibration.json`` and
``calibration.png`` check the flown runs against the paper's calibration targets
(tools.calibration); comparison.json says how many each met. ``reentry_paths.png`` shows each
flown strategy's path on the sky as the ground station sees it (tools.sky_plot), as the paper's
polar figures of the climb-descend and rotation reentries do.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from awe_core.params import ConfigError, Params
from tools.calibration import PNG as CALIBRATION_PNG
from tools.calibration import calibrate_flown
from tools.plots import load_log
from tools.run_folder import create_run_folder, write_json
from tools.run_log import RUN_LOG
from tools.sky_plot import plot_reentry_paths
from tools.stack.launcher import Component, Launcher, tail_of_log
from tools.strategy_comparison import (
    comparison_markdown,
    comparison_row,
    plot_comparison,
    ranking,
    ranking_verdict,
    rotor_law_note,
)
from tools.sweep import parse_strategies

#: Seconds between progress lines (each running strategy's latest progress line).
PROGRESS_PERIOD = 5.0
POLL = 0.1  # s between looks at the children
#: The paper's polar figures of the reentry strategies: each flown strategy's path on the sky.
REENTRY_PNG = "reentry_paths.png"


def run_argv(strategy: str, out: Path, max_time: float) -> list[str]:
    """The child's command line: the comparison's tree (OUT/params.toml) with ``strategy``."""
    return [
        sys.executable, "-m", "tools.cli", "run", "--in-process", "--json",
        "--config", str(out / "params.toml"), "--strategy", strategy,
        "--max-time", repr(max_time), "--out", str(out / strategy),
    ]  # fmt: skip


def _last_progress(log: Path) -> str:
    lines = [s for s in tail_of_log(log, 5).splitlines() if s.startswith("pumping:")]
    return lines[-1].removeprefix("pumping: ").strip() if lines else "starting"


def fly_strategies(
    strategies: list[str], out: Path, max_time: float, workers: int, progress: bool
) -> dict[str, dict[str, Any] | None]:
    """Fly each strategy (at most ``workers`` at once); its summary, or None when the child
    gave none (it died: its log is OUT/logs/<strategy>.log)."""
    waiting = list(strategies)
    running: dict[str, Launcher] = {}
    summaries: dict[str, dict[str, Any] | None] = {}
    start = time.monotonic()
    next_progress = start + PROGRESS_PERIOD

    def say(text: str) -> None:
        if progress:
            print(f"awe-sitl compare: {time.monotonic() - start:6.1f} s  {text}", file=sys.stderr)

    try:
        while waiting or running:
            while waiting and len(running) < workers:
                s = waiting.pop(0)
                launcher = Launcher(
                    [Component(s, run_argv(s, out, max_time), role="main")], out / "logs"
                )
                launcher.start()
                running[s] = launcher
                say(f"{s}: flying")
            for s, launcher in list(running.items()):
                code = launcher.returncodes()[s]
                if code is None:
                    continue
                launcher.stop()
                del running[s]
                path = out / s / "summary.json"
                summaries[s] = json.loads(path.read_text()) if path.exists() else None
                row = comparison_row(s, summaries[s])
                if summaries[s] is None or code != 0:
                    say(f"{s}: failed (exit {code}); see {launcher.log_path(s)}")
                else:
                    say(
                        f"{s}: done, {row['completed_cycles']} cycles, traction "
                        f"{row['mean_traction_power_w']:.0f} W, cycle "
                        f"{row['mean_cycle_power_w']:.0f} W, efficiency "
                        f"{row['cycle_efficiency']:.2f}"
                    )
            if running and time.monotonic() >= next_progress:
                next_progress += PROGRESS_PERIOD
                say(" | ".join(f"{s}: {_last_progress(r.log_path(s))}" for s, r in running.items()))
            time.sleep(POLL)
    finally:  # Ctrl-C, or an error here: stop the children we started
        for launcher in running.values():
            launcher.stop()
    return {s: summaries.get(s) for s in strategies}


def compare_command(args: argparse.Namespace, params: Params) -> int:
    try:
        strategies = parse_strategies(args.strategies)
    except ValueError as exc:
        raise ConfigError(f"compare: {exc}") from None
    if args.workers < 1:
        raise ConfigError("compare: --workers must be >= 1")
    if len(set(strategies)) != len(strategies):
        raise ConfigError(f"compare: a strategy named twice in {args.strategies!r}")
    out = create_run_folder(args.out, "compare", params)
    progress = not args.quiet
    if progress:
        print(
            f"awe-sitl compare: {', '.join(strategies)} in {params.wind.speed:g} m/s wind, "
            f"{params.supervisor.cycles} cycles each, {args.workers} at a time; folder {out}",
            file=sys.stderr,
        )
    from tools.cli import wind_window_warning  # (the cli imports this module when it runs)

    if warning := wind_window_warning(params):  # as `run`: a warning, also with --quiet
        print(f"awe-sitl compare: warning: {warning}", file=sys.stderr)
    summaries = fly_strategies(strategies, out, args.max_time, args.workers, progress)
    rows = [comparison_row(s, summaries[s]) for s in strategies]
    wind = params.wind.speed
    plot_comparison(rows, out / "comparison.png", wind)
    props = params.propellers
    table = comparison_markdown(
        rows, wind, rotor_law_note(props.zero_thrust_pitch, props.zero_torque_pitch)
    )
    (out / "comparison.md").write_text(table)
    matches, verdict = ranking_verdict(rows)
    result = {
        "wind_speed_m_s": wind,
        "cycles": params.supervisor.cycles,
        "rows": rows,
        "ranking": ranking(rows),
        "ranking_as_paper": matches,
        "verdict": verdict,
        "summaries": summaries,
        "folder": str(out),
    }
    calibration = calibrate_flown([out / s for s in strategies], out)
    flown = [
        (f"{r['strategy']}: cycle efficiency {r['cycle_efficiency']:.2f}", out / r["strategy"])
        for r in rows
        if (out / r["strategy"] / RUN_LOG).exists()
    ]
    if flown:
        plot_reentry_paths([(t, load_log(f / RUN_LOG)) for t, f in flown], out / REENTRY_PNG)
    if calibration is not None:
        result["calibration"] = {
            r["strategy"]: {"met": r["met"], "applicable": r["applicable"]}
            for r in calibration["runs"]
        }
    write_json(out / "comparison.json", result)
    if args.json:
        print(json.dumps(json.loads((out / "comparison.json").read_text())))
    elif progress:
        print(table, file=sys.stderr)
    if calibration is not None and progress and not args.json:
        met = ", ".join(
            f"{s} {c['met']} of {c['applicable']}" for s, c in result["calibration"].items()
        )
        print(
            f"awe-sitl compare: the paper's calibration targets met: {met} ({CALIBRATION_PNG})",
            file=sys.stderr,
        )
    failed = [r["strategy"] for r in rows if not r["completed"]]
    if failed and progress:
        print(f"awe-sitl compare: not completed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed or not all(math.isfinite(r["cycle_efficiency"]) for r in rows) else 0
