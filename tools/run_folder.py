"""Run folders: one per run, holding the effective parameter tree, the logs, the summary and plots."""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from awe_core.params import ConfigError, Params, params_to_toml


def create_run_folder(out: Path | None, job: str, params: Params) -> Path:
    """Make the run folder (``out`` or ``runs/<date>-<time>-<job>``) and write params.toml into it."""
    out = new_output_folder(out, job)
    (out / "params.toml").write_text(params_to_toml(params))
    return out


def new_output_folder(out: Path | None, job: str) -> Path:
    """Make the folder ``out`` (or ``runs/<date>-<time>-<job>``, numbered if it exists)."""
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}-{job}"
        n = 1
        while out.exists():
            n += 1
            out = Path("runs") / f"{stamp}-{job}-{n}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot make the folder ({exc.strerror})") from None
    return out


def check_output_folder(out: Path) -> None:
    """Refuses, before any work, an ``--out`` that cannot become a folder: a file in its way, or
    a folder on the way that this process may not write into (nothing is created here)."""
    existing = out.absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise ConfigError(f"--out {out}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out}: {existing} is not writable")


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write JSON atomically (temporary file, then rename), non-finite floats as null."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_json_safe(data), indent=2) + "\n")
    tmp.replace(path)


def per_second(rate_hz: float) -> int:
    """Rows of a log written at ``rate_hz`` [Hz] in one simulated second: the flush interval of a
    process's log, so that a killed process loses at most its last second."""
    return max(1, round(rate_hz))


class TimeSeriesLog:
    """A CSV time-series log written row by row and flushed every ``flush_every`` rows, so a crash
    loses at most that many rows. Use as a context manager.

    The rows wait as numbers and are formatted together at each flush: the same file, and the
    formatting runs with its code hot instead of once in every step of a busy loop."""

    def __init__(self, path: Path, columns: Sequence[str], flush_every: int = 100) -> None:
        self.path = path
        self.columns = list(columns)
        self.flush_every = flush_every
        self._file: TextIO = path.open("w", newline="")
        csv.writer(self._file).writerow(self.columns)
        self._file.flush()  # the header at once: a component killed early leaves a readable log
        self._format = ",".join(["%.9g"] * len(self.columns)) + "\r\n"
        self._pending: list[tuple[float, ...]] = []
        self._rows = 0

    def write(self, row: Sequence[float]) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"log row has {len(row)} values, expected {len(self.columns)}")
        self._pending.append(tuple(row))
        self._rows += 1
        if self._rows % self.flush_every == 0:
            self.flush()

    def flush(self) -> None:
        """Write the waiting rows and hand them to the operating system. A stop signal raised in
        here leaves every row written once: before the rows leave ``_pending`` they are still
        waiting for close(), and nothing checks for signals between that and the write."""
        fmt = self._format
        text = "".join([fmt % row for row in self._pending])
        self._pending = []
        self._file.write(text)
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self) -> TimeSeriesLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: Path) -> dict[str, list[float]]:
    """Columns of a TimeSeriesLog CSV as lists of floats."""
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        cols: dict[str, list[float]] = {name: [] for name in header}
        for row in reader:
            for name, value in zip(header, row, strict=True):
                cols[name].append(float(value))
    return cols


#: The per-component logs of a run (each written by the component that knows the values) and the
#: merged log.csv the plots read.
COMPONENT_LOGS = ("plant.csv", "flight.csv", "mission.csv")


def merge_run_logs(folder: Path) -> Path | None:
    """Join flight.csv and mission.csv onto plant.csv into log.csv: each plant row takes the last
    flight and mission rows at or before its time (in lockstep the flight rows have the plant's
    instants; in real time the components' clocks differ). Returns log.csv's path, or None when a
    log is missing or has no header (its component died before writing)."""
    paths = [folder / name for name in COMPONENT_LOGS]
    if not all(p.exists() for p in paths):
        return None
    tables = []
    for path in paths:
        # the logs hold plain numbers (no quoting): lines and commas are the CSV's rows and
        # fields, and the merged rows are made of the logged text itself (~10x faster than csv)
        with path.open(newline="") as f:
            lines = f.read().splitlines()
        if not lines:
            return None
        tables.append((lines[0].split(","), [line for line in lines[1:] if line]))
    (hp, plant_rows), *others = tables
    columns = list(hp)
    joins = []
    for header, rows in others:
        keep = [i for i, c in enumerate(header) if i > 0 and c not in columns]
        columns += [header[i] for i in keep]
        whole = keep == list(range(1, len(header)))
        joins.append((keep, whole, [float(r.split(",", 1)[0]) for r in rows], rows))
    out = folder / "log.csv"
    with out.open("w", newline="") as fo:
        fo.write(",".join(columns) + "\r\n")
        at = [-1] * len(joins)
        tails = [""] * len(joins)  # ",field,..." of each join's current row
        for row in plant_rows:
            t = float(row.split(",", 1)[0])
            merged = row
            for n, (keep, whole, times, rows) in enumerate(joins):
                i = at[n]
                while i + 1 < len(times) and times[i + 1] <= t + 1e-7:
                    i += 1
                if i < 0:
                    break
                if i != at[n]:
                    at[n] = i
                    if whole:  # every field after t: the row's own text
                        tails[n] = rows[i][rows[i].index(",") :]
                    else:
                        fields = rows[i].split(",")
                        tails[n] = "".join("," + fields[j] for j in keep)
                merged += tails[n]
            else:
                fo.write(merged + "\r\n")
    return out
