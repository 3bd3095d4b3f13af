"""The run log: one Parquet file per run (``log.parquet``), the whole system's time series on the
plant's log instants, with a schema defined once here (docs/workbench.md is generated from it).

It is built after the run from the merged ``log.csv`` (tools.run_folder.merge_run_logs: the plant's,
the flight software's and the mission's rows joined as-of the plant's times), for the in-process
runner and the multi-process stack alike, so it depends only on the logged values, never on the
path that flew the run. Derived columns (time in phase, apparent wind) are computed from logged
columns. The file's metadata holds the parameter tree (``params.toml`` as written into the run
folder) and each field's unit and description.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from firmware_py.flight_node import FLIGHT_COLUMNS
from groundstation.supervisor import Phase
from sim.simulator import PLANT_COLUMNS
from tools.missions.mission import MISSION_COLUMNS
from tools.run_folder import merge_run_logs, new_output_folder

#: Bumped whenever a column is renamed, removed or changes meaning (appending is compatible).
SCHEMA_VERSION = 1
RUN_LOG = "log.parquet"
META_PARAMS = b"awe_sitl.params_toml"
META_VERSION = b"awe_sitl.schema_version"


@dataclass(frozen=True)
class LogColumn:
    """One column of the run log: its name, Arrow type (``float64`` or ``int32``), unit, the
    component that logs it (plant, flight, mission) or ``derived``, and what it means."""

    name: str
    kind: str
    unit: str
    source: str
    description: str


def _c(name: str, unit: str, source: str, description: str, kind: str = "float64") -> LogColumn:
    return LogColumn(name, kind, unit, source, description)


_P, _F, _M, _D = "plant", "flight", "mission", "derived"
_I = "int32"

#: The run log's columns, in file order: the plant's, then the flight software's, then the
#: mission's (each as its component logs them), then the derived ones.
SCHEMA: tuple[LogColumn, ...] = (
    _c("t", "s", _P, "simulated time"),
    _c("x", "m", _P, "position of the CG in F (x_F downwind)"),
    _c("y", "m", _P, "position in F (y_F)"),
    _c("z", "m", _P, "position in F (z_F up): height above the ground station"),
    _c("vx", "m/s", _P, "velocity in F"),
    _c("vy", "m/s", _P, "velocity in F"),
    _c("vz", "m/s", _P, "velocity in F"),
    _c("roll_h", "rad", _P, "attitude, hover Euler set (ZYX): roll"),
    _c("pitch_h", "rad", _P, "attitude, hover Euler set: pitch"),
    _c("yaw_h", "rad", _P, "attitude, hover Euler set: yaw"),
    _c("heading_f", "rad", _P, "attitude, free-flight Euler set (XYZ): heading"),
    _c("pitch_f", "rad", _P, "attitude, free-flight Euler set: pitch"),
    _c("roll_f", "rad", _P, "attitude, free-flight Euler set: roll"),
    _c("p", "rad/s", _P, "body rate about x_B"),
    _c("q", "rad/s", _P, "body rate about y_B"),
    _c("r", "rad/s", _P, "body rate about z_B"),
    _c("rotor1_rpm", "rpm", _P, "rotor 1 speed"),
    _c("rotor2_rpm", "rpm", _P, "rotor 2 speed"),
    _c("rotor3_rpm", "rpm", _P, "rotor 3 speed"),
    _c("rotor4_rpm", "rpm", _P, "rotor 4 speed"),
    _c("airspeed", "m/s", _P, "apparent wind speed |v_a| at the drone"),
    _c("alpha", "rad", _P, "angle of attack"),
    _c("beta", "rad", _P, "side-slip angle"),
    _c("cL", "-", _P, "lumped lift coefficient at (alpha, beta)"),
    _c("cD", "-", _P, "lumped drag coefficient, tether drag included"),
    _c("elevation", "rad", _P, "elevation of the CG seen from the ground station"),
    _c("azimuth", "rad", _P, "azimuth of the CG (0 downwind)"),
    _c("tether_length", "m", _P, "unstretched tether length L"),
    _c("distance", "m", _P, "ground station to attachment point d"),
    _c("tether_force", "N", _P, "tether force"),
    _c("reel_speed", "m/s", _P, "reel speed r_w lambda' (> 0 reels out)"),
    _c("winch_torque", "N m", _P, "machine torque after the drive limits (> 0 brakes reel-out)"),
    _c("winch_power", "W", _P, "winch power T lambda' (> 0 generating)"),
    _c("winch_energy", "J", _P, "mechanical energy at the winch: the integral of winch_power"),
    _c("rotor_power", "W", _P, "shaft power the motors give the rotors"),
    _c("ground_normal", "N", _P, "ground contact normal force (> 0 on the ground)"),
    _c("wind_x", "m/s", _P, "wind velocity at the drone in F"),
    _c("wind_y", "m/s", _P, "wind velocity at the drone in F"),
    _c("wind_z", "m/s", _P, "wind velocity at the drone in F"),
    _c("elongation", "-", _P, "relative tether elongation (d - L) / L"),
    _c("tether_intact", "-", _P, "1 while the tether holds, 0 once broken (faults)", _I),
    _c("mode", "-", _F, "flight mode (firmware_py.modes.FlightMode)", _I),
    _c("x_ref", "m", _F, "position set-point in F (hover; NaN x, y in free flight)"),
    _c("y_ref", "m", _F, "position set-point in F"),
    _c("z_ref", "m", _F, "position set-point in F (free flight: altitude)"),
    _c("roll_h_ref", "rad", _F, "attitude reference, hover set (taut tether: 0, 0, nu_ref)"),
    _c("pitch_h_ref", "rad", _F, "attitude reference, hover set"),
    _c("yaw_h_ref", "rad", _F, "attitude reference, hover set"),
    _c("p_ref", "rad/s", _F, "rate-loop reference about x_B"),
    _c("q_ref", "rad/s", _F, "rate-loop reference about y_B"),
    _c("r_ref", "rad/s", _F, "rate-loop reference about z_B"),
    _c("thrust", "N", _F, "total thrust the allocation delivers"),
    _c("rotor1_cmd_rpm", "rpm", _F, "rotor 1 speed command"),
    _c("rotor2_cmd_rpm", "rpm", _F, "rotor 2 speed command"),
    _c("rotor3_cmd_rpm", "rpm", _F, "rotor 3 speed command"),
    _c("rotor4_cmd_rpm", "rpm", _F, "rotor 4 speed command"),
    _c("surface_x", "-", _F, "control surface command, moment about x_B (normalised)"),
    _c("surface_y", "-", _F, "control surface command, moment about y_B (normalised)"),
    _c("surface_z", "-", _F, "control surface command, moment about z_B (normalised)"),
    _c("moment_scale", "-", _F, "share of the asked moment the allocation delivers"),
    _c("transition_angle", "rad", _F, "pitch angle of the transition manoeuvre"),
    _c("waypoint", "-", _F, "free-flight waypoint index", _I),
    _c("nu", "rad", _F, "velocity angle nu in the tether frame L (taut tether)"),
    _c("nu_ref", "rad", _F, "velocity angle reference (taut tether)"),
    _c("landed", "-", _F, "1 when the flight software detects the drone landed", _I),
    _c("moment_x", "N m", _F, "control moment the rate loop asks about x_B"),
    _c("moment_y", "N m", _F, "control moment about y_B"),
    _c("moment_z", "N m", _F, "control moment about z_B"),
    _c("vx_ref", "m/s", _F, "hover cascade velocity set-point in F (held outside hover)"),
    _c("vy_ref", "m/s", _F, "hover cascade velocity set-point in F"),
    _c("vz_ref", "m/s", _F, "hover cascade velocity set-point in F"),
    _c(
        "half_figures",
        "-",
        _F,
        "figure-of-eight counter: side switches since the pattern began",
        _I,
    ),
    _c("phase", "-", _M, "mission phase (pumping: groundstation.supervisor.Phase)", _I),
    _c("gates", "-", _M, "gate mask satisfied at this update (groundstation.supervisor.Gate)", _I),
    _c("cycle", "-", _M, "pumping cycle counter (1-based; 0 before the first traction)", _I),
    _c("winch_mode", "-", _M, "winch controller mode (groundstation.supervisor.WinchMode)", _I),
    _c("station_wind", "m/s", _M, "wind speed at the ground station's anemometer"),
    _c(
        "station_gust",
        "m/s",
        _M,
        "supervisor's gust estimate: mean + 2 sd of station_wind over supervisor.gust_window, "
        "from the wind before the run on (NaN: no supervisor)",
    ),
    _c("time_in_phase", "s", _D, "time since the current phase began (from the phase column)"),
    _c("apparent_wind_x", "m/s", _D, "apparent wind in F: wind - velocity"),
    _c("apparent_wind_y", "m/s", _D, "apparent wind in F"),
    _c("apparent_wind_z", "m/s", _D, "apparent wind in F"),
)
COLUMNS: dict[str, LogColumn] = {c.name: c for c in SCHEMA}


def component_columns() -> tuple[str, ...]:
    """The merged log's columns as the components define them (plant, flight, mission)."""
    names = list(PLANT_COLUMNS)
    for cols in (FLIGHT_COLUMNS, MISSION_COLUMNS):
        names += [c for c in cols[1:] if c not in names]
    return tuple(names)


def arrow_schema(params_toml: str = "") -> pa.Schema:
    """The Arrow schema of the run log, with units and descriptions as field metadata and the
    parameter tree and schema version as file metadata."""
    fields = [
        pa.field(
            c.name,
            pa.float64() if c.kind == "float64" else pa.int32(),
            metadata={"unit": c.unit, "source": c.source, "description": c.description},
        )
        for c in SCHEMA
    ]
    meta = {META_PARAMS: params_toml.encode(), META_VERSION: str(SCHEMA_VERSION).encode()}
    return pa.schema(fields, metadata=meta)


def time_in_phase(t: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Time since the phase last changed [s] at each row (0 on the first row of a phase)."""
    if len(t) == 0:
        return np.zeros(0)
    change = np.r_[True, phase[1:] != phase[:-1]]
    start_index = np.maximum.accumulate(np.where(change, np.arange(len(t)), 0))
    return t - t[start_index]


def phase_records(t: np.ndarray, phase: np.ndarray) -> list[dict[str, Any]]:
    """The phases of a logged run as the summary lists them (name, start_s, end_s; the last one
    open, end_s None): what a run whose supervisor died before writing its summary still tells."""
    if len(t) == 0:
        return []
    starts = np.flatnonzero(np.r_[True, phase[1:] != phase[:-1]])
    ends = [*(float(t[i]) for i in starts[1:]), None]
    return [
        {"name": Phase(int(phase[i])).name, "start_s": float(t[i]), "end_s": end}
        for i, end in zip(starts, ends, strict=True)
    ]


def recovered_summary(folder: Path) -> dict[str, Any]:
    """What the mission log ``folder/mission.csv`` tells of a run without a summary: its phases
    and its simulated duration (empty when there is no mission log)."""
    path = folder / "mission.csv"
    if not path.exists():
        return {}
    cols = _read_csv_columns(path)
    if not cols or len(cols["t"]) == 0:
        return {}
    return {
        "phases": phase_records(cols["t"], cols["phase"]),
        "duration_s": float(cols["t"][-1]),
    }


def derive(columns: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The derived columns from the logged ones."""
    return {
        "time_in_phase": time_in_phase(columns["t"], columns["phase"]),
        "apparent_wind_x": columns["wind_x"] - columns["vx"],
        "apparent_wind_y": columns["wind_y"] - columns["vy"],
        "apparent_wind_z": columns["wind_z"] - columns["vz"],
    }


def _read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as f:
        first = f.readline().rstrip("\r\n")
    if not first:  # not even a header: its component died before it wrote one
        return {}
    header = first.split(",")
    # Arrow's reader parses in C on both cores with a correctly rounded string-to-double (the
    # same values as float(): ~2x faster than np.loadtxt). A component killed mid-write can
    # leave a short last row: only the complete ones are kept. "nan" is a number, not a null.
    table = pa_csv.read_csv(
        path,
        parse_options=pa_csv.ParseOptions(invalid_row_handler=lambda row: "skip"),
        convert_options=pa_csv.ConvertOptions(
            column_types=dict.fromkeys(header, pa.float64()),
            null_values=[],
            strings_can_be_null=False,
        ),
    )
    return {name: table.column(name).to_numpy() for name in header}


def build_run_log(folder: Path) -> Path | None:
    """Write ``folder/log.parquet`` from ``folder/log.csv`` and ``params.toml``; returns its path,
    or None when there is no merged log. Raises ValueError when the merged log's columns are not
    the schema's (a component's columns changed without the schema)."""
    merged = folder / "log.csv"
    if not merged.exists():
        return None
    cols = _read_csv_columns(merged)
    logged = [c.name for c in SCHEMA if c.source != _D]
    if list(cols) != logged:
        missing = sorted(set(logged) - set(cols))
        extra = sorted(set(cols) - set(logged))
        raise ValueError(
            f"log.csv does not match the run-log schema: missing {missing}, extra {extra}"
        )
    cols.update(derive(cols))
    params_path = folder / "params.toml"
    schema = arrow_schema(params_path.read_text() if params_path.exists() else "")
    arrays = [
        pa.array(cols[c.name], pa.float64())
        if c.kind == "float64"
        else pa.array(np.rint(cols[c.name]).astype(np.int32), pa.int32())
        for c in SCHEMA
    ]
    out = folder / RUN_LOG
    # dictionary pages only for the integer columns: on the floats they cost most of the write
    # time and made the file larger (7.2 against 5.8 MB for the default mission)
    ints = [c.name for c in SCHEMA if c.kind != "float64"]
    table = pa.Table.from_arrays(arrays, schema=schema)
    pq.write_table(table, out, compression="zstd", use_dictionary=ints)
    return out


def finish_run_logs(folder: Path) -> Path | None:
    """After a run, in-process or across processes: merge the component logs into log.csv and
    build log.parquet from it. Returns the Parquet log's path (None when a log is missing)."""
    if merge_run_logs(folder) is None:
        return None
    return build_run_log(folder)


def find_run_log(run: Path) -> Path:
    """The run log of ``run`` (a run folder or the file itself)."""
    path = run / RUN_LOG if run.is_dir() else run
    if not path.exists():
        raise FileNotFoundError(f"{path}: no run log (is {run} a run folder of a finished run?)")
    return path


def read_run_log(run: Path) -> dict[str, np.ndarray]:
    """The run log's columns as NumPy arrays (float64 or int32), in schema order."""
    table = pq.read_table(find_run_log(run))
    return {name: table.column(name).to_numpy() for name in table.column_names}


def read_run_params_toml(run: Path) -> str:
    """The parameter tree stored in the run log's metadata (TOML text)."""
    meta = pq.read_schema(find_run_log(run)).metadata or {}
    return meta.get(META_PARAMS, b"").decode()


def write_csv(run: Path, out: TextIO) -> int:
    """Export the run log as CSV (header, then one row per instant; floats with 17 significant
    digits so the export reads back exactly). Returns the number of rows."""
    table = pq.read_table(find_run_log(run))
    columns = [table.column(n).to_pylist() for n in table.column_names]
    w = csv.writer(out, lineterminator="\n")
    w.writerow(table.column_names)
    for row in zip(*columns, strict=True):
        w.writerow([repr(v) if isinstance(v, float) and math.isfinite(v) else v for v in row])
    return table.num_rows


def schema_markdown() -> str:
    """The schema as the Markdown table in docs/workbench.md (a test checks the docs)."""
    lines = [
        f"Schema version {SCHEMA_VERSION}. Types: `float64` unless marked `int32`.",
        "",
        "| column | type | unit | from | meaning |",
        "|---|---|---|---|---|",
    ]
    for c in SCHEMA:
        lines.append(f"| `{c.name}` | {c.kind} | {c.unit} | {c.source} | {c.description} |")
    return "\n".join(lines) + "\n"


def log_command(run: Path, as_csv: bool, out: Path | None, as_tlog: bool = False) -> int:
    """``awe-sitl log RUN [--csv | --tlog] [--out DIR]``: the run log's shape, or its CSV export
    (to stdout, or DIR/log_export.csv with --out), or its MAVLink telemetry log (log.tlog in the
    run folder, or in DIR with --out; tools/run_tlog.py)."""
    path = find_run_log(run)
    if as_tlog:
        from tools.run_figures import is_pumping_run, run_params
        from tools.run_tlog import write_tlog

        folder = path.parent if out is None else new_output_folder(out, "log")
        log = read_run_log(path)
        # the frames are stamped from when the run began (its parameter file was written then)
        began = path.parent / "params.toml"
        start = began.stat().st_mtime if began.exists() else path.stat().st_mtime - log["t"][-1]
        target = folder / "log.tlog"
        n = write_tlog(log, run_params(path), is_pumping_run(log, path), target, start)
        print(f"awe-sitl: {n} MAVLink messages written to {target}", file=sys.stderr)
        return 0
    if as_csv:
        if out is None:
            write_csv(path, sys.stdout)
        else:
            out = new_output_folder(out, "log")
            with (out / "log_export.csv").open("w", newline="") as f:
                n = write_csv(path, f)
            print(f"awe-sitl: {n} rows written to {out / 'log_export.csv'}", file=sys.stderr)
        return 0
    meta = pq.read_metadata(path)
    t = pq.read_table(path, columns=["t"]).column("t").to_numpy()
    info = {
        "file": str(path),
        "rows": meta.num_rows,
        "columns": meta.num_columns,
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "schema_version": int((meta.metadata or {}).get(META_VERSION, b"0")),
    }
    print(json.dumps(info))
    return 0
