"""The ``awe-sitl`` command."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from awe_core.params import ConfigError, Params, load_params, params_markdown, params_to_toml
from awe_core.schedule import Schedule

MISSIONS = ("hover-demo", "plant-demo", "pumping")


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
    if with_out:
        p.add_argument("--out", type=Path, help="output folder (default runs/<date>-<time>-<job>)")
        p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="awe-sitl",
        description="Software-in-the-loop flight stack of a pumping airborne-wind-energy drone.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a job and write a run folder")
    run.add_argument("--mission", choices=MISSIONS, default="hover-demo")
    run.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _common(run)
    steering = sub.add_parser("steering", help="steering-authority analysis (paper section 3)")
    _common(steering)
    params = sub.add_parser("params", help="print the effective parameter tree as TOML")
    params.add_argument(
        "--markdown", action="store_true", help="print the parameter reference table instead"
    )
    _common(params, with_out=False)
    tables = sub.add_parser("aero-tables", help="plot the aerodynamic coefficient tables")
    _common(tables)
    return parser


def _cmd_run(args: argparse.Namespace, params: Params) -> int:
    from tools.missions.hover_demo import run_hover_demo
    from tools.missions.plant_demo import run_plant_demo
    from tools.missions.pumping import run_pumping
    from tools.run_folder import create_run_folder, write_json

    out = create_run_folder(args.out, args.mission, params)
    if not args.quiet:
        print(f"awe-sitl: run folder {out}", file=sys.stderr)
    job = {"hover-demo": run_hover_demo, "plant-demo": run_plant_demo, "pumping": run_pumping}[
        args.mission
    ]
    summary = job(params, out, progress=not args.quiet)
    summary["run_folder"] = str(out)
    write_json(out / "summary.json", summary)
    if args.json:
        print(json.dumps(json.loads((out / "summary.json").read_text())))
    elif not args.quiet:
        print(summary_table(json.loads((out / "summary.json").read_text())), file=sys.stderr)
    return 0


def summary_table(summary: dict) -> str:
    """The summary as an aligned two-column table for the terminal."""

    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return "-" if v is None else str(v)

    width = max(len(k) for k in summary)
    return "\n".join(f"  {k:<{width}}  {fmt(v)}" for k, v in summary.items())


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


def _cmd_aero_tables(args: argparse.Namespace, params: Params) -> int:
    from sim.aero_tables import load_aero_tables
    from tools.aero_tables import plot_tables
    from tools.run_folder import create_run_folder

    out = create_run_folder(args.out, "aero-tables", params)
    tables = load_aero_tables(params.aero.table_file or None)
    plot_tables(tables, out / "aero_coefficients.png")
    print(f"awe-sitl: coefficient plot written to {out / 'aero_coefficients.png'}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        params = load_params(args.config, args.overrides)
        Schedule.from_params(params)
    except ConfigError as exc:
        print(f"awe-sitl: error: {exc}", file=sys.stderr)
        return 2
    if args.command == "params":
        sys.stdout.write(params_markdown() if args.markdown else params_to_toml(params))
        return 0
    handlers = {"run": _cmd_run, "steering": _cmd_steering, "aero-tables": _cmd_aero_tables}
    try:
        return handlers[args.command](args, params)
    except KeyboardInterrupt:
        print("awe-sitl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
