"""The ``awe-sitl`` command."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from awe_core.params import ConfigError, Params, load_params, params_markdown, params_to_toml
from awe_core.schedule import Schedule

MISSIONS = ("hover-demo", "plant-demo", "pumping")
#: Missions the supervisor process can run (plant-demo has no flight software: in-process only).
STACK_MISSIONS = ("hover-demo", "pumping", "idle", "operator")
COMPONENT_HELP = {
    "sim": "the plant process (HIL endpoint, winch drive, ground truth)",
    "firmware": "the flight-software process (fixed-rate loop)",
    "winch": "the winch-controller process",
    "supervisor": "the supervisor process (runs a mission)",
}


def _common(p: argparse.ArgumentParser, with_out: bool = True) -> None:
    p.add_argument("--config", type=Path, help="TOML file with parameter overrides")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="GROUP.NAME=VALUE",
        help="override one parameter (repeatable), e.g. --set wind.speed=9",
    )
    p.add_argument(
        "--fault",
        dest="faults",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="inject a fault (repeatable; = --set faults.NAME=VALUE), e.g. --fault ground_loss=0.2",
    )
    if with_out:
        p.add_argument("--out", type=Path, help="output folder (default runs/<date>-<time>-<job>)")
        p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def _stack_options(p: argparse.ArgumentParser, realtime_flag: bool = True) -> None:
    p.add_argument(
        "--instance",
        type=int,
        default=0,
        help="offset every port by N so that stacks can run side by side (0-99)",
    )
    if realtime_flag:
        p.add_argument(
            "--realtime", action="store_true", help="pace simulated time to the wall clock"
        )
    p.add_argument(
        "--speed",
        type=float,
        help="in real time: simulated seconds per wall-clock second (default 1)",
    )


def _mission_options(p: argparse.ArgumentParser, strategy: bool = True) -> None:
    if strategy:
        p.add_argument(
            "--strategy",
            choices=("free-flight", "rotation", "climb-descend"),
            help="pumping: the reentry strategy (= --set supervisor.strategy=...)",
        )
    p.add_argument(
        "--cycles", type=int, help="pumping: cycles before landing (= supervisor.cycles)"
    )
    p.add_argument("--wind", type=float, help="mean wind speed [m/s] (= --set wind.speed=...)")
    p.add_argument(
        "--max-time",
        type=float,
        default=900.0,
        help="pumping: give up after this simulated time [s]",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="awe-sitl",
        description="Software-in-the-loop flight stack of a pumping airborne-wind-energy drone.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser(
        "run",
        help="fly a job and write a run folder (the four processes in lockstep by default)",
    )
    run.add_argument("--mission", choices=MISSIONS, default="pumping")
    run.add_argument("--quiet", action="store_true", help="no progress on stderr")
    run.add_argument(
        "--in-process",
        action="store_true",
        help="fly in one process (the fast path; same flight as lockstep)",
    )
    _stack_options(run)
    _mission_options(run)
    _common(run)
    up = sub.add_parser(
        "up",
        help="start the stack idle in real time (drone disarmed on the pad) for ground tools; "
        "Ctrl-C stops it",
    )
    _stack_options(up, realtime_flag=False)
    up.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _common(up, with_out=False)
    up.add_argument("--out", type=Path, help="output folder (default runs/<date>-<time>-up)")
    for name, text in COMPONENT_HELP.items():
        comp = sub.add_parser(name, help=text)
        _stack_options(comp)
        if name == "supervisor":
            comp.add_argument("--mission", choices=STACK_MISSIONS, default="hover-demo")
            _mission_options(comp)
        _common(comp)
    steering = sub.add_parser("steering", help="steering-authority analysis (paper section 3)")
    _common(steering)
    limit = sub.add_parser(
        "traction-limit",
        help="Loyd's bound of the traction on the wind alone, per tether length and drag law",
    )
    limit.add_argument("--wind", type=float, help="wind speed [m/s] (= --set wind.speed=...)")
    limit.add_argument(
        "--elevation",
        type=float,
        metavar="DEG",
        help="elevation of the traction [deg, 0 to below 90] (default 15, the favourable end of "
        "the paper's 15-30)",
    )
    limit.add_argument(
        "--sweep",
        type=Path,
        metavar="DIR",
        help="an awe-sitl sweep output folder: its flown mean traction power beside the bound",
    )
    _common(limit)
    calibration = sub.add_parser(
        "calibration",
        help="check pumping runs against the paper's calibration targets (DESIGN.md section 4)",
    )
    calibration.add_argument(
        "runs",
        type=Path,
        nargs="+",
        metavar="RUN",
        help="a run folder, or a compare or sweep output folder (every run in it)",
    )
    calibration.add_argument(
        "--out", type=Path, help="output folder (default runs/<date>-<time>-calibration)"
    )
    calibration.add_argument("--json", action="store_true", help="print the result as JSON")
    params = sub.add_parser("params", help="print the effective parameter tree as TOML")
    view = params.add_mutually_exclusive_group()
    view.add_argument(
        "--markdown", action="store_true", help="print the parameter reference table instead"
    )
    view.add_argument(
        "--mavlink", action="store_true", help="print the MAVLink names of the tunables instead"
    )
    _common(params, with_out=False)
    tables = sub.add_parser("aero-tables", help="plot the aerodynamic coefficient tables")
    _common(tables)
    log = sub.add_parser(
        "log",
        help="a run's log (log.parquet): its shape, or --csv / --tlog to export it",
    )
    log.add_argument("run", type=Path, help="run folder (or its log.parquet)")
    export = log.add_mutually_exclusive_group()
    export.add_argument(
        "--csv", action="store_true", help="export the log as CSV (stdout or --out)"
    )
    export.add_argument(
        "--tlog",
        action="store_true",
        help="write the log as a MAVLink telemetry log, log.tlog (for QGroundControl's replay, "
        "MAVExplorer, pymavlink), into the run folder or --out",
    )
    log.add_argument("--out", type=Path, help="write DIR/log_export.csv or DIR/log.tlog")
    plot = sub.add_parser("plot", help="re-draw every figure of a run from its log")
    plot.add_argument("run", type=Path, help="run folder (or its log.parquet)")
    plot.add_argument("--out", type=Path, help="output folder (default: the run folder)")
    keygen = sub.add_parser(
        "keygen",
        help="write a MAVLink signing key file (mode 0600) for stack.signing_key_file",
    )
    keygen.add_argument("file", type=Path, help="the key file to write")
    keygen.add_argument(
        "--passphrase", help="use this passphrase (default: 256 random bits, URL-safe base64)"
    )
    keygen.add_argument("--force", action="store_true", help="replace an existing file")
    _sweep_parser(sub)
    _compare_parser(sub)
    return parser


def _compare_parser(sub) -> None:
    compare = sub.add_parser(
        "compare",
        help="fly the pumping mission once per reentry strategy and compare them (the paper's "
        "bar figure and a table)",
    )
    compare.add_argument(
        "--strategy",
        dest="strategies",
        default="all",
        help="reentry strategies: all (default), or a comma-separated list",
    )
    _mission_options(compare, strategy=False)
    compare.add_argument(
        "--workers", type=int, default=2, help="strategies flown at once (one process each)"
    )
    compare.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _common(compare)


def _sweep_parser(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="a grid or Monte Carlo of missions on Dask (embedded local cluster by default)",
    )
    sweep.add_argument("--mission", choices=("pumping", "hover-demo"), default="pumping")
    sweep.add_argument(
        "--wind",
        dest="wind_grid",
        default="7",
        metavar="LO:HI:STEP|V,V,..",
        help="wind speeds [m/s] of the grid, e.g. 5:12:1 (inclusive) or 5,7,9 (default 7)",
    )
    sweep.add_argument(
        "--strategy",
        dest="strategies",
        default="free-flight",
        help="reentry strategies: all, or a comma-separated list (default free-flight)",
    )
    sweep.add_argument(
        "--samples",
        type=int,
        default=0,
        help="Monte Carlo: N draws per grid point of the model errors and the wind (0: grid only)",
    )
    sweep.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="GROUP.NAME=LO:HI:STEP|V,V,..",
        help="a parameter as one more axis of the grid (repeatable: every combination), e.g. "
        "tethered.target_elevation=0.45:0.6:0.05",
    )
    sweep.add_argument("--seed", type=int, default=0, help="Monte Carlo seed (reproducible)")
    sweep.add_argument(
        "--turbulence",
        type=float,
        help="Monte Carlo: turbulence intensity of the draws, 0-1 (default 0.05; each draws its "
        "own seed)",
    )
    sweep.add_argument(
        "--cycles", type=int, help="pumping: cycles before landing (= supervisor.cycles)"
    )
    sweep.add_argument(
        "--max-time", type=float, default=900.0, help="give up a mission after S simulated s"
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786",
    )
    sweep.add_argument(
        "--workers", type=int, default=2, help="local cluster: worker processes (1 thread each)"
    )
    sweep.add_argument("--plots", action="store_true", help="draw every run's figures as well")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    _common(sweep)


def make_mission(name: str, params: Params, progress: bool, max_time: float):
    from tools.missions.hover_demo import HoverDemo
    from tools.missions.mission import HoldMission
    from tools.missions.operator import OperatorMission
    from tools.missions.pumping import PumpingMission

    if name == "hover-demo":
        return HoverDemo(params, progress=progress)
    if name == "idle":
        return HoldMission()
    if name == "operator":
        return OperatorMission(params, progress=progress)
    return PumpingMission(params, progress=progress, max_time=max_time)


def _check_stack_args(args: argparse.Namespace, params: Params) -> None:
    from tools.stack.ports import ports_for

    try:
        ports_for(args.instance)
    except ValueError as exc:
        raise ConfigError(f"--instance: {exc}") from None
    realtime = getattr(args, "realtime", True)  # `up` always runs in real time
    in_process = getattr(args, "in_process", False)
    one_process = in_process or getattr(args, "mission", "") == "plant-demo"
    if one_process and (realtime or args.speed is not None):
        # the one-process flight has no clock to pace: it flies as fast as it can
        flag = "--realtime" if realtime else "--speed"
        what = "--in-process" if in_process else "the plant demo"
        raise ConfigError(f"{flag}: paces the stack's processes; {what} has none to pace")
    if args.speed is not None and not realtime:
        raise ConfigError(
            "--speed: paces real time; add --realtime (without it the stack runs in lockstep, "
            "as fast as the machine allows)"
        )
    if args.speed is None:
        args.speed = 1.0
    if args.speed <= 0:
        raise ConfigError("--speed: must be > 0")
    _check_stack_files(params)


def _check_stack_files(params: Params) -> None:
    """A signing key or Zenoh config file that cannot be used ends the command with one line."""
    from links.signing import SigningKeyError, read_key

    st = params.stack
    if st.signing_key_file:
        try:
            read_key(Path(st.signing_key_file))
        except SigningKeyError as exc:
            raise ConfigError(f"stack.signing_key_file: {exc}") from None
    if st.zenoh_config_file:
        import zenoh

        try:
            zenoh.Config.from_file(st.zenoh_config_file)
        except zenoh.ZError as exc:
            # zenoh's message, without the source location it appends
            first = (str(exc).splitlines() or ["unreadable"])[0].split(" at /")[0]
            raise ConfigError(f"stack.zenoh_config_file: {first}") from None


def _cmd_keygen(args: argparse.Namespace, params: Params) -> int:
    from links.signing import SigningKeyError, write_key_file

    try:
        write_key_file(args.file, args.passphrase, args.force)
    except (SigningKeyError, OSError) as exc:
        print(f"awe-sitl: error: keygen: {exc}", file=sys.stderr)
        return 2
    print(
        f"awe-sitl keygen: wrote {args.file} (mode 0600). Use it with\n"
        f"  awe-sitl up --set stack.signing_key_file={args.file}\n"
        f"  MAVProxy: signing key $(cat {args.file})\n"
        f"  pymavlink: conn.setup_signing(links.signing.read_key(Path({str(args.file)!r})))",
        file=sys.stderr,
    )
    return 0


def wind_window_warning(params: Params) -> str | None:
    """Why a pumping mission in this wind will not take off, or None: the supervisor takes off
    only while the ground station's wind is inside [cut_in_wind, cut_out_wind], and waits on
    the pad otherwise (right for a real station, whose wind changes; a steady simulated wind
    never comes in)."""
    from groundstation.supervisor import wind_in_window

    w, s = params.wind, params.supervisor
    if wind_in_window(w.speed, params):
        return None
    side, name = ("below", "cut_in_wind") if w.speed < s.cut_in_wind else ("above", "cut_out_wind")
    return (
        f"the wind, {w.speed:g} m/s, is {side} the operating window {s.cut_in_wind:g}-"
        f"{s.cut_out_wind:g} m/s: the drone waits on the pad (until --max-time) unless "
        f"turbulence or a gust brings the wind into it; --set supervisor.{name}=... widens it"
    )


def _cmd_run(args: argparse.Namespace, params: Params) -> int:
    # each path imports only what it flies: the stack's components start sooner when this
    # process is not importing the whole in-process flight (numba) beside them
    from tools.run_folder import create_run_folder, write_json

    out = create_run_folder(args.out, args.mission, params)
    progress = not args.quiet
    if progress:
        print(f"awe-sitl: run folder {out}", file=sys.stderr)
    if args.mission == "pumping" and (warning := wind_window_warning(params)):
        print(f"awe-sitl: warning: {warning}", file=sys.stderr)
    status = 0
    if args.mission == "plant-demo":
        from tools.missions.plant_demo import run_plant_demo

        summary = run_plant_demo(params, out, progress=progress)
    elif args.in_process:
        from tools.closed_loop import run_in_process

        mission = make_mission(args.mission, params, progress, args.max_time)
        summary = run_in_process(params, mission, out)
    else:
        from tools.stack.stack_run import run_stack

        mission_args = ["--mission", args.mission, "--max-time", repr(args.max_time)]
        summary, result = run_stack(
            out, mission_args, args.instance, args.realtime, args.speed, progress
        )
        if not result.ok:
            print(f"awe-sitl: error: {result.reason}", file=sys.stderr)
            status = 130 if result.interrupted else 1
    if args.mission != "plant-demo":
        from tools.run_report import finish_run

        finish_run(out, summary, params)  # scores.json, the scores in the summary, the figures
    summary["run_folder"] = str(out)
    write_json(out / "summary.json", summary)
    if args.json:
        print(json.dumps(json.loads((out / "summary.json").read_text())))
    elif progress:
        print(summary_table(json.loads((out / "summary.json").read_text())), file=sys.stderr)
    if status == 0 and summary.get("completed") is False:
        # scripted mission tests and CI jobs read the exit status: a mission that crashed or
        # was given up is a failed run (its folder and summary are written all the same)
        print(f"awe-sitl: the mission did not complete: {summary.get('failure')}", file=sys.stderr)
        status = 1
    return status


def _cmd_up(args: argparse.Namespace, params: Params) -> int:
    from tools.run_folder import create_run_folder
    from tools.stack.ports import ports_for
    from tools.stack.stack_run import run_stack

    out = create_run_folder(args.out, "up", params)
    ports = ports_for(args.instance)
    print(
        f"awe-sitl up: the stack runs at {args.speed:g}x real time (run folder {out}).\n"
        f"  ground stations: listen on udp {params.stack.host}:{ports.gcs} (QGroundControl, "
        f"MAVProxy); APIs: udp {params.stack.host}:{ports.api} (MAVSDK, pymavlink)\n"
        "  Ctrl-C stops it.",
        file=sys.stderr,
    )
    _, result = run_stack(
        out, ["--mission", "operator"], args.instance, True, args.speed, not args.quiet
    )
    if result.interrupted:
        print("awe-sitl up: stopped", file=sys.stderr)
        return 0
    print(f"awe-sitl: error: {result.reason}", file=sys.stderr)
    return 1


def component_body(name: str) -> Callable[..., None]:
    """The run function of component ``name``, importing its module alone: the four processes
    start on the same cores, and only the simulator needs numba (0.3 s of CPU)."""
    if name == "sim":
        from tools.stack.sim_process import run_sim

        return run_sim
    if name == "firmware":
        from tools.stack.firmware_process import run_firmware

        return run_firmware
    if name == "supervisor":
        from tools.stack.supervisor_process import run_supervisor

        return run_supervisor
    if name == "winch":
        from tools.stack.winch_process import run_winch

        return run_winch
    raise ValueError(f"no component {name!r}")


def _cmd_component(args: argparse.Namespace, params: Params) -> int:
    from tools.stack.component import ComponentContext, run_component

    out = args.out if args.out is not None else Path(".")
    ctx = ComponentContext.make(args.command, params, args.instance, out, args.realtime, args.speed)
    body = component_body(args.command)
    if args.command == "supervisor":
        mission = make_mission(args.mission, params, True, args.max_time)
        return run_component(ctx, lambda: body(ctx, mission))
    return run_component(ctx, lambda: body(ctx))


def summary_table(summary: dict) -> str:
    """The summary as an aligned two-column table for the terminal; a list of records (phases,
    cycles, commands) as a table of its own after it."""

    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"  # no 1.19e+03
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        if isinstance(v, dict):
            return ", ".join(f"{k} {fmt(x)}" for k, x in v.items())
        return "-" if v is None else str(v)

    records = {
        k: v
        for k, v in summary.items()
        if isinstance(v, list) and v and all(isinstance(r, dict) for r in v)
    }
    rows = {k: v for k, v in summary.items() if k != "scores" and k not in records}
    width = max((len(k) for k in rows), default=0)
    lines = [f"  {k:<{width}}  {fmt(v)}" for k, v in rows.items()]
    for name, items in records.items():
        lines.append(f"  {name}")
        lines += ["    " + line for line in _records_table(items, fmt)]
    scores = summary.get("scores") or {}
    if scores:
        lines.append("  scores (0 good .. 1 bad; > 1 fails)")
        w = max(len(k) for k in scores)
        for name, s in scores.items():
            lines.append(f"    {name:<{w}}  {fmt(s['score']):>6}  (value {fmt(s['value'])})")
    return "\n".join(lines)


def _records_table(items: list[dict], fmt) -> list[str]:
    """Records as aligned lines: one per record under a header of their keys when they have
    fewer keys than there are records (the phases), else one per key with a column per record
    (the cycles, numbered from 1)."""
    keys = list(dict.fromkeys(k for r in items for k in r))
    if len(keys) <= len(items):
        cells = [keys] + [[fmt(r.get(k)) for k in keys] for r in items]
    else:
        cells = [["", *(str(i) for i in range(1, len(items) + 1))]]
        cells += [[k, *(fmt(r.get(k)) for r in items)] for k in keys]
    widths = [max(len(row[c]) for row in cells) for c in range(len(cells[0]))]
    return [
        "  ".join(
            cell.ljust(w) if c == 0 else cell.rjust(w)
            for c, (cell, w) in enumerate(zip(row, widths, strict=True))
        ).rstrip()
        for row in cells
    ]


def _cmd_steering(args: argparse.Namespace, params: Params) -> int:
    from tools.run_folder import create_run_folder
    from tools.steering import steering_command

    out = create_run_folder(args.out, "steering", params)
    steering_command(params, out, args.json)
    if args.json:
        print(json.dumps(json.loads((out / "steering.json").read_text())))
    else:
        print(f"awe-sitl: steering analysis written to {out}", file=sys.stderr)
    return 0


def _cmd_traction_limit(args: argparse.Namespace, params: Params) -> int:
    from tools.run_folder import create_run_folder
    from tools.traction_limit import (
        ANALYSIS_JSON,
        DEFAULT_ELEVATION_DEG,
        check_conditions,
        check_tethered,
        flown_traction,
        traction_limit_command,
    )

    elevation = DEFAULT_ELEVATION_DEG if args.elevation is None else args.elevation
    try:
        check_conditions(params.wind.speed, math.radians(elevation))
        check_tethered(params)
        flown = flown_traction(args.sweep) if args.sweep is not None else None
    except ValueError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    out = create_run_folder(args.out, "traction-limit", params)
    traction_limit_command(params, out, args.json, elevation, flown)
    if args.json:
        print(json.dumps(json.loads((out / ANALYSIS_JSON).read_text())))
    else:
        print(f"awe-sitl: traction limit written to {out}", file=sys.stderr)
    return 0


def _cmd_calibration(args: argparse.Namespace, params: Params) -> int:
    from tools.calibration import CALIBRATION_JSON, calibration_command, find_runs
    from tools.run_folder import new_output_folder

    try:
        runs, skipped = find_runs(args.runs)
    except ValueError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    for note in skipped:
        print(f"awe-sitl: calibration: left out {note}", file=sys.stderr)
    out = new_output_folder(args.out, "calibration")
    calibration_command(runs, out, args.json, skipped)
    if args.json:
        print((out / CALIBRATION_JSON).read_text(), end="")
    else:
        print(f"awe-sitl: calibration of {len(runs)} runs written to {out}", file=sys.stderr)
    return 0


def _cmd_aero_tables(args: argparse.Namespace, params: Params) -> int:
    from sim.aero_tables import load_aero_tables
    from tools.aero_tables import plot_tables
    from tools.run_folder import create_run_folder

    out = create_run_folder(args.out, "aero-tables", params)
    tables = load_aero_tables(params.aero.table_file or None)
    plot_tables(tables, out / "aero_coefficients.png")
    print(f"awe-sitl: coefficient plot written to {out / 'aero_coefficients.png'}", file=sys.stderr)
    return 0


def _cmd_log(args: argparse.Namespace, params: Params) -> int:
    from tools.run_log import log_command

    try:
        return log_command(args.run, args.csv, args.out, args.tlog)
    except FileNotFoundError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2


def _cmd_plot(args: argparse.Namespace, params: Params) -> int:
    from tools.run_figures import plot_run

    try:
        written = plot_run(args.run, args.out)
    except FileNotFoundError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    print(f"awe-sitl: {len(written)} figures written to {written[0].parent}", file=sys.stderr)
    return 0


def _cmd_sweep(args: argparse.Namespace, params: Params) -> int:
    from tools.sweep_command import sweep_command

    return sweep_command(args, params)


def _cmd_compare(args: argparse.Namespace, params: Params) -> int:
    from tools.compare_command import compare_command

    return compare_command(args, params)


def main(argv: Sequence[str] | None = None) -> int:
    # Ctrl-C stops a run even when a shell started us in the background (which ignores SIGINT, and
    # an ignored signal stays ignored across exec): the launcher and its tests rely on it
    signal.signal(signal.SIGINT, signal.default_int_handler)
    args = build_parser().parse_args(argv)
    overrides = list(getattr(args, "overrides", []))
    overrides += [f"faults.{text}" for text in getattr(args, "faults", [])]
    for option, key in (("strategy", "supervisor.strategy"), ("cycles", "supervisor.cycles"),
                        ("wind", "wind.speed")):  # fmt: skip
        value = getattr(args, option, None)
        if value is not None:
            overrides.append(f"{key}={value}")
    try:
        params = load_params(getattr(args, "config", None), overrides)
        Schedule.from_params(params)
        if hasattr(args, "instance"):
            _check_stack_args(args, params)
        if getattr(args, "max_time", None) is not None and not args.max_time > 0.0:
            raise ConfigError(f"--max-time: must be > 0 s, got {args.max_time:g}")
        if getattr(args, "out", None) is not None:
            from tools.run_folder import check_output_folder

            check_output_folder(args.out)
    except ConfigError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    if args.command == "params":
        if args.mavlink:
            from links.param_names import param_names_markdown

            sys.stdout.write(param_names_markdown())
        else:
            sys.stdout.write(params_markdown() if args.markdown else params_to_toml(params))
        return 0
    handlers = {
        "run": _cmd_run,
        "up": _cmd_up,
        "steering": _cmd_steering,
        "traction-limit": _cmd_traction_limit,
        "calibration": _cmd_calibration,
        "aero-tables": _cmd_aero_tables,
        "log": _cmd_log,
        "plot": _cmd_plot,
        "sweep": _cmd_sweep,
        "compare": _cmd_compare,
        "keygen": _cmd_keygen,
    }
    handlers.update(dict.fromkeys(COMPONENT_HELP, _cmd_component))
    try:
        return handlers[args.command](args, params)
    except ConfigError as exc:  # a command's own option checks (sweep, compare)
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("awe-sitl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
