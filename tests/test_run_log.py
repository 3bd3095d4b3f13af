"""The run log (issue 7): a finished run's log.parquet matches the schema defined in tools/run_log.py,
which docs/workbench.md prints; it carries the parameter tree; `awe-sitl log RUN --csv` exports it
value for value; the scores and the figures come from it."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil

from awe_core.params import params_from_dict, params_to_dict
from tests.conftest import make_params
from tools.closed_loop import run_in_process
from tools.missions.pumping import PumpingMission
from tools.run_folder import TimeSeriesLog, create_run_folder
from tools.run_log import (
    SCHEMA,
    component_columns,
    read_run_log,
    recovered_summary,
    schema_markdown,
    time_in_phase,
    write_csv,
)
from tools.run_tlog import RATES
from tools.scoring import scores_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs" / "workbench.md"
OVERRIDES = (
    "supervisor.strategy=rotation",
    "supervisor.start_distance=150",
    "supervisor.start_elevation=0.52",
    "tethered.loops=up",
)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A short pumping flight in-process (take-off and the way to the start point)."""
    out = tmp_path_factory.mktemp("run")
    params = make_params(*OVERRIDES, "wind.turbulence_intensity=0.05")
    create_run_folder(out, "pumping", params)
    run_in_process(params, PumpingMission(params, False, 12.0), out)
    return out


def test_the_file_has_the_documented_schema(run):
    table = pq.read_table(run / "log.parquet")
    assert table.column_names == [c.name for c in SCHEMA]
    for column, f in zip(SCHEMA, table.schema, strict=True):
        assert f.type == (pa.float64() if column.kind == "float64" else pa.int32()), f.name
        assert f.metadata[b"unit"].decode() == column.unit
        assert f.metadata[b"description"].decode() == column.description
    assert table.num_rows == len(pq.read_table(run / "log.parquet", columns=["t"]))
    # every row of the merged CSV, on the plant's 50 Hz instants
    t = table.column("t").to_numpy()
    assert np.allclose(np.diff(t), 0.02)
    with (run / "log.csv").open() as f:
        assert table.num_rows == sum(1 for _ in f) - 1


def test_the_schema_is_the_components_columns_plus_the_derived_ones():
    logged = tuple(c.name for c in SCHEMA if c.source != "derived")
    assert logged == component_columns()
    assert len({c.name for c in SCHEMA}) == len(SCHEMA)


def test_the_docs_print_the_schema_and_the_score_table():
    text = DOCS.read_text()
    assert schema_markdown() in text, "regenerate: python -m tools.workbench_docs"
    assert scores_markdown() in text, "regenerate: python -m tools.workbench_docs"


def test_the_parameter_tree_is_in_the_metadata(run):
    meta = pq.read_schema(run / "log.parquet").metadata
    stored = params_from_dict(tomllib.loads(meta[b"awe_sitl.params_toml"].decode()))
    assert params_to_dict(stored) == params_to_dict(
        make_params(*OVERRIDES, "wind.turbulence_intensity=0.05")
    )


def test_the_logged_columns_are_the_merged_logs_values(run):
    log = read_run_log(run)
    with (run / "log.csv").open() as f:
        rows = list(csv.reader(f))
    merged = np.array(rows[1:], dtype=float)
    for i, name in enumerate(rows[0]):
        assert np.array_equal(log[name], merged[:, i], equal_nan=True), name


def test_derived_columns(run):
    log = read_run_log(run)
    assert np.allclose(log["apparent_wind_x"], log["wind_x"] - log["vx"])
    # turbulence on: the apparent wind's magnitude is the plant's airspeed
    va = np.sqrt(
        log["apparent_wind_x"] ** 2 + log["apparent_wind_y"] ** 2 + log["apparent_wind_z"] ** 2
    )
    assert np.allclose(va, log["airspeed"], rtol=1e-6, atol=1e-6)
    change = np.flatnonzero(np.diff(log["phase"])) + 1
    assert len(change) >= 2  # IDLE -> TAKEOFF -> HOVER_TO_START
    assert np.all(log["time_in_phase"][change] == 0.0)
    assert log["time_in_phase"][change[1] - 1] == pytest.approx(
        log["t"][change[1] - 1] - log["t"][change[0]]
    )


def test_time_in_phase():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    assert time_in_phase(t, np.array([0, 0, 1, 1, 0])).tolist() == [0.0, 0.5, 0.0, 0.5, 0.0]


def test_csv_export_reads_back_exactly(run, tmp_path):
    buf = io.StringIO()
    n = write_csv(run, buf)
    rows = list(csv.reader(io.StringIO(buf.getvalue())))
    log = read_run_log(run)
    assert rows[0] == list(log) and len(rows) - 1 == n == len(log["t"])
    for i, name in enumerate(rows[0]):
        values = np.array([float(r[i]) for r in rows[1:]])
        assert np.array_equal(values, log[name], equal_nan=True), name
    # and through the command
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "log", str(run), "--csv", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "log_export.csv").read_text() == buf.getvalue()
    info = subprocess.run(
        [sys.executable, "-m", "tools.cli", "log", str(run)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert json.loads(info.stdout)["rows"] == n


def test_log_of_a_folder_without_a_run_log_is_a_clear_error(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "log", str(tmp_path), "--csv"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2 and "no run log" in proc.stderr


def test_control_moments_are_logged(run):
    log = read_run_log(run)
    hover = log["mode"] == 1
    assert hover.any()
    # the rate loop asks for moments while it hovers: not all zero
    assert np.abs(np.c_[log["moment_x"], log["moment_y"], log["moment_z"]][hover]).max() > 0.0


def test_a_mission_log_cut_short_still_tells_its_phases(tmp_path):
    """A supervisor killed early: its mission log has the header at once (flushed on open), and
    what it holds, up to a last row cut mid-write, gives the recovered summary; a log with no
    header at all gives an empty one instead of an error."""
    log = TimeSeriesLog(tmp_path / "mission.csv", ["t", "phase", "gates", "cycle", "winch_mode"])
    assert (tmp_path / "mission.csv").read_text().startswith("t,phase,")  # before any row
    assert recovered_summary(tmp_path) == {}
    for k in range(6):
        log.write([0.04 * k, 0.0 if k < 3 else 1.0, 0.0, 0.0, 0.0])
    log.close()
    with (tmp_path / "mission.csv").open("a") as f:
        f.write("0.24,1")  # the row it was writing when it died
    got = recovered_summary(tmp_path)
    assert got["duration_s"] == pytest.approx(0.2)
    assert [p["name"] for p in got["phases"]] == ["IDLE", "TAKEOFF"]
    (tmp_path / "mission.csv").write_text("")
    assert recovered_summary(tmp_path) == {}


def test_the_tlog_export_is_the_log_as_ground_tools_read_it(run, tmp_path):
    """``awe-sitl log RUN --tlog``: pymavlink reads every frame; the streams at the ground
    link's rates over the log's duration; each frame stamped with the run's start plus its
    simulated time; the position the log's (the lockstep test compares it with the live link's
    ground.tlog, tests/test_stack.py)."""
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "log", str(run), "--tlog", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    log = read_run_log(run)
    duration = float(log["t"][-1])
    tlog = mavutil.mavlink_connection(str(tmp_path / "log.tlog"), dialect="development")
    seen: dict[str, list] = {}
    first_stamp = None
    while (m := tlog.recv_match()) is not None:
        assert m.get_type() != "BAD_DATA"
        seen.setdefault(m.get_type(), []).append(m)
        if m.get_type() == "GLOBAL_POSITION_INT":
            first_stamp = tlog.timestamp if first_stamp is None else first_stamp
            at = np.flatnonzero(np.isclose(log["t"], m.time_boot_ms / 1000.0))[0]
            assert m.relative_alt == round(log["z"][at] * 1000.0)
            last_stamp, last_ms = tlog.timestamp, m.time_boot_ms
    for kind, rate in RATES.items():
        count = len(seen[kind]) / (7 if kind == "NAMED_VALUE_FLOAT" else 1)
        changes = 10 if kind == "HEARTBEAT" else 0  # and one at each change of mode shown
        assert abs(count - rate * duration) <= 2 + changes, kind
    assert (last_stamp - first_stamp) == pytest.approx(last_ms / 1000.0, abs=1e-3)
    assert [m.text for m in seen["STATUSTEXT"]][:2] == [
        "Phase IDLE (cycle 0)",
        "Phase TAKEOFF (cycle 0)",
    ]
    both = subprocess.run(
        [sys.executable, "-m", "tools.cli", "log", str(run), "--tlog", "--csv"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert both.returncode == 2 and "not allowed with" in both.stderr
