"""Run folders: one per run, holding the effective parameter tree, the logs, the summary and plots."""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from awe_core.params import Params, params_to_toml


def create_run_folder(out: Path | None, job: str, params: Params) -> Path:
    """Make the run folder (``out`` or ``runs/<date>-<time>-<job>``) and write params.toml into it."""
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}-{job}"
        n = 1
        while out.exists():
            n += 1
            out = Path("runs") / f"{stamp}-{job}-{n}"
    out.mkdir(parents=True, exist_ok=True)
    (out / "params.toml").write_text(params_to_toml(params))
    return out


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


class TimeSeriesLog:
    """A CSV time-series log written row by row and flushed every ``flush_every`` rows, so a crash
    loses at most that many rows. Use as a context manager."""

    def __init__(self, path: Path, columns: Sequence[str], flush_every: int = 100) -> None:
        self.path = path
        self.columns = list(columns)
        self.flush_every = flush_every
        self._file: TextIO = path.open("w", newline="")
        csv.writer(self._file).writerow(self.columns)
        self._format = ",".join(["%.9g"] * len(self.columns)) + "\r\n"
        self._rows = 0

    def write(self, row: Sequence[float]) -> None:
        if len(row) != len(self.columns):
            raise ValueError(f"log row has {len(row)} values, expected {len(self.columns)}")
        self._file.write(self._format % tuple(row))
        self._rows += 1
        if self._rows % self.flush_every == 0:
            self._file.flush()

    def close(self) -> None:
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
    """Join plant.csv and flight.csv (rows at the same log instants) with mission.csv (the last
    mission row at or before each instant) into log.csv; returns its path.

    Stops at the shortest of the logs (a component that died early ends the merged log); None
    when a log is missing or has no header (its component died before writing)."""
    plant, flight, mission = (folder / name for name in COMPONENT_LOGS)
    if not all(p.exists() for p in (plant, flight, mission)):
        return None
    with (
        plant.open(newline="") as fp,
        flight.open(newline="") as ff,
        mission.open(newline="") as fm,
    ):
        rp, rf, rm = csv.reader(fp), csv.reader(ff), csv.reader(fm)
        hp, hf, hm = next(rp, None), next(rf, None), next(rm, None)
        if hp is None or hf is None or hm is None:
            return None
        columns = hp + [c for c in hf[1:] if c not in hp] + [c for c in hm[1:] if c not in hp]
        f_keep = [i for i, c in enumerate(hf) if i > 0 and c not in hp]
        m_keep = [i for i, c in enumerate(hm) if i > 0 and c not in hp and c not in hf]
        mission_rows = [(float(r[0]), [r[i] for i in m_keep]) for r in rm if r]
        out = folder / "log.csv"
        with out.open("w", newline="") as fo:
            w = csv.writer(fo, lineterminator="\r\n")
            w.writerow(columns)
            j = -1
            for row_p, row_f in zip(rp, rf, strict=False):
                t = float(row_p[0])
                if abs(float(row_f[0]) - t) > 1e-7:
                    raise ValueError(f"{flight.name}: row at t = {row_f[0]} s, plant at {t} s")
                while j + 1 < len(mission_rows) and mission_rows[j + 1][0] <= t + 1e-7:
                    j += 1
                if j < 0:
                    continue
                w.writerow(row_p + [row_f[i] for i in f_keep] + mission_rows[j][1])
    return out
